//! Bifurcation (loss of ellipticity) analysis of a 2D tangent (docs/method.md §7; dissertation
//! §3.2, eqs. 3.89–3.94).
//!
//! A weak discontinuity with normal n = (cos θ, sin θ) can form when the acoustic (localization)
//! tensor Q_jk = n_i C_ijkl n_l is singular. C is the Voigt tangent `[xx, yy, xy]` with
//! engineering shear and only minor symmetry, so `C_ijkl = C[I(ij)][I(kl)]` with I(11)=0, I(22)=1,
//! I(12)=I(21)=2 and no extra factors; both off-diagonal Voigt terms enter Q.
//!
//! Every entry of Q is a quadratic form in (cos θ, sin θ), i.e. `p0 + pc cos 2θ + ps sin 2θ`, so
//! det Q(θ) is exactly the trigonometric polynomial
//! `a0 + a2 cos 2θ + b2 sin 2θ + a4 cos 4θ + b4 sin 4θ` ([`DetQFourier`]). Its minimum over θ is
//! found without sampling: the stationary points are the real roots of a quartic in
//! t = tan(θ − θs), isolated by the derivative cascade (roots of P'' bracket those of P', which
//! bracket those of P) and refined by bracketed Newton. This is allocation-free and has no
//! iteration that can fail to converge, which matters because it runs after every step for every
//! linked point.
//!
//! The localization criterion compares with the initial tangent C0: we take
//! r = min_θ det Q(θ)/det Q0(θ) (the minimum of the *ratio*; for an isotropic C0 this equals
//! min det Q / const). det Q0 > 0 for every θ is required. The ratio of two trigonometric
//! polynomials is minimized exactly by Dinkelbach's iteration: r ← det Q(θ_r)/det Q0(θ_r) with
//! θ_r the exact minimizer of det Q − r det Q0; r decreases monotonically (superlinearly) to the
//! minimum ratio, because min_θ (det Q − r det Q0) < 0 exactly while r is above it.
use std::f64::consts::{FRAC_PI_2, FRAC_PI_8, PI};

use crate::voigt::Tangent;

/// Invalid input to the bifurcation analysis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BifurcationError {
    /// A tangent entry is NaN or infinite (`row`, `col` are 1-based Voigt indices).
    #[error("tangent {label}[{row}][{col}] = {value}: expected a finite number")]
    NonFinite { label: &'static str, row: usize, col: usize, value: f64 },
    /// The initial tangent loses ellipticity itself, so det Q/det Q0 is undefined.
    #[error(
        "initial tangent C0 is not strongly elliptic: det Q0 = {det_min} at θ = {theta_deg}°; \
         expected det Q0(θ) > 0 for every θ"
    )]
    InitialNotElliptic { det_min: f64, theta_deg: f64 },
    /// The curve step is not a usable angle.
    #[error("step_deg = {value}: expected a finite angle in [{MIN_STEP_DEG}°, 180°]")]
    InvalidStep { value: f64 },
    /// The localization tolerance is not a finite number.
    #[error("localization tolerance = {value}: expected a finite number")]
    InvalidTolerance { value: f64 },
}

/// Smallest curve step: 1.8·10^6 samples (29 MB) is more than any plot needs.
pub const MIN_STEP_DEG: f64 = 1e-4;

/// det Q(θ) below this multiple of its rounding scale counts as constant (isotropic C).
const CONSTANT_TOL: f64 = 64.0 * f64::EPSILON;

/// Acoustic tensor Q_jk = n_i C_ijkl n_l for n = (cos θ, sin θ); C need not be symmetric.
///
/// Pure formula: non-finite entries propagate (validation is done by the searching functions).
pub fn acoustic_tensor(c: &Tangent, theta: f64) -> [[f64; 2]; 2] {
    let (s, co) = theta.sin_cos();
    let (cc, cs, ss) = (co * co, co * s, s * s);
    [
        [c[(0, 0)] * cc + (c[(0, 2)] + c[(2, 0)]) * cs + c[(2, 2)] * ss, c[(0, 2)] * cc + (c[(0, 1)] + c[(2, 2)]) * cs + c[(2, 1)] * ss],
        [c[(2, 0)] * cc + (c[(2, 2)] + c[(1, 0)]) * cs + c[(1, 2)] * ss, c[(2, 2)] * cc + (c[(1, 2)] + c[(2, 1)]) * cs + c[(1, 1)] * ss],
    ]
}

/// det Q(θ) of [`acoustic_tensor`].
pub fn det_q(c: &Tangent, theta: f64) -> f64 {
    let q = acoustic_tensor(c, theta);
    q[0][0] * q[1][1] - q[0][1] * q[1][0]
}

/// det Q(θ) = a0 + a2 cos 2θ + b2 sin 2θ + a4 cos 4θ + b4 sin 4θ, derived exactly from C.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetQFourier {
    pub a0: f64,
    pub a2: f64,
    pub b2: f64,
    pub a4: f64,
    pub b4: f64,
    /// Magnitude of the products that formed the coefficients: their rounding is ~ε·scale.
    scale: f64,
}

/// `α c² + β cs + γ s²` as `(p0, pc, ps)` of `p0 + pc cos 2θ + ps sin 2θ`.
fn quadratic_form(alpha: f64, beta: f64, gamma: f64) -> [f64; 3] {
    [0.5 * (alpha + gamma), 0.5 * (alpha - gamma), 0.5 * beta]
}

/// Fourier coefficients `[a0, a2, b2, a4, b4]` of the product of two `(p0, pc, ps)` forms, using
/// cos²2θ = (1 + cos 4θ)/2, sin²2θ = (1 − cos 4θ)/2, cos 2θ sin 2θ = sin 4θ/2.
fn product(p: [f64; 3], r: [f64; 3]) -> [f64; 5] {
    [p[0] * r[0] + 0.5 * (p[1] * r[1] + p[2] * r[2]), p[0] * r[1] + p[1] * r[0], p[0] * r[2] + p[2] * r[0], 0.5 * (p[1] * r[1] - p[2] * r[2]), 0.5 * (p[1] * r[2] + p[2] * r[1])]
}

fn abs_sum(p: [f64; 3]) -> f64 {
    p.iter().map(|v| v.abs()).sum()
}

impl DetQFourier {
    /// Coefficients of det Q for the tangent `c` (entries as in [`acoustic_tensor`]).
    pub fn from_tangent(c: &Tangent) -> Self {
        let q11 = quadratic_form(c[(0, 0)], c[(0, 2)] + c[(2, 0)], c[(2, 2)]);
        let q22 = quadratic_form(c[(2, 2)], c[(1, 2)] + c[(2, 1)], c[(1, 1)]);
        let q12 = quadratic_form(c[(0, 2)], c[(0, 1)] + c[(2, 2)], c[(2, 1)]);
        let q21 = quadratic_form(c[(2, 0)], c[(2, 2)] + c[(1, 0)], c[(1, 2)]);
        let d = product(q11, q22);
        let o = product(q12, q21);
        DetQFourier { a0: d[0] - o[0], a2: d[1] - o[1], b2: d[2] - o[2], a4: d[3] - o[3], b4: d[4] - o[4], scale: abs_sum(q11) * abs_sum(q22) + abs_sum(q12) * abs_sum(q21) }
    }

    /// det Q(θ).
    pub fn eval(&self, theta: f64) -> f64 {
        let (s2, c2) = (2.0 * theta).sin_cos();
        let (s4, c4) = (4.0 * theta).sin_cos();
        self.a0 + self.a2 * c2 + self.b2 * s2 + self.a4 * c4 + self.b4 * s4
    }

    /// d det Q / dθ.
    fn slope(&self, theta: f64) -> f64 {
        let (s2, c2) = (2.0 * theta).sin_cos();
        let (s4, c4) = (4.0 * theta).sin_cos();
        2.0 * (self.b2 * c2 - self.a2 * s2) + 4.0 * (self.b4 * c4 - self.a4 * s4)
    }

    /// `self − r·other` (used by the ratio minimization).
    fn minus_scaled(&self, r: f64, other: &DetQFourier) -> Self {
        DetQFourier {
            a0: self.a0 - r * other.a0,
            a2: self.a2 - r * other.a2,
            b2: self.b2 - r * other.b2,
            a4: self.a4 - r * other.a4,
            b4: self.b4 - r * other.b4,
            scale: self.scale + r.abs() * other.scale,
        }
    }

    /// Exact global minimum `(θ in [0, π), det Q(θ))`; θ = 0 when det Q is constant within rounding.
    pub fn minimum(&self) -> (f64, f64) {
        let amplitude = self.a2.abs() + self.b2.abs() + self.a4.abs() + self.b4.abs();
        if amplitude <= CONSTANT_TOL * self.scale {
            return (0.0, self.eval(0.0));
        }
        // Put the point t = ∞ of the substitution where the slope is steepest: the quartic's
        // leading coefficient is then that slope, so it never degenerates (a non-constant
        // degree-2 trigonometric slope cannot vanish at 8 equally spaced angles) and the roots
        // stay bounded.
        let mut theta_inf = 0.0;
        let mut steepest = -1.0;
        for j in 0..8 {
            let theta = j as f64 * FRAC_PI_8;
            let slope = self.slope(theta).abs();
            if slope > steepest {
                steepest = slope;
                theta_inf = theta;
            }
        }
        let shift = theta_inf - FRAC_PI_2;
        let mut roots = [0.0; 4];
        let count = real_roots_quartic(&self.stationary_polynomial(shift), &mut roots);
        let mut best = (theta_inf, self.eval(theta_inf));
        for &t in &roots[..count] {
            let theta = shift + t.atan();
            let value = self.eval(theta);
            if value < best.1 {
                best = (theta, value);
            }
        }
        (normalize_angle(best.0), best.1)
    }

    /// Coefficients `[p0..p4]` (ascending) of P(t) = ½ (d det Q/dθ)(θs + atan t)·(1 + t²)², whose
    /// real roots are the stationary points; from the Weierstrass substitution with
    /// φ = 2(θ − θs), t = tan(φ/2): cos φ = (1 − t²)/(1 + t²), sin φ = 2t/(1 + t²).
    fn stationary_polynomial(&self, shift: f64) -> [f64; 5] {
        let (s2, c2) = (2.0 * shift).sin_cos();
        let (s4, c4) = (4.0 * shift).sin_cos();
        let a2 = self.a2 * c2 + self.b2 * s2;
        let b2 = self.b2 * c2 - self.a2 * s2;
        let a4 = self.a4 * c4 + self.b4 * s4;
        let b4 = self.b4 * c4 - self.a4 * s4;
        [b2 + 2.0 * b4, -2.0 * a2 - 8.0 * a4, -12.0 * b4, -2.0 * a2 + 8.0 * a4, -b2 + 2.0 * b4]
    }
}

/// Maps an angle to [0, π) (a normal and its opposite describe the same band).
fn normalize_angle(theta: f64) -> f64 {
    let t = theta.rem_euclid(PI);
    if t >= PI {
        0.0
    } else {
        t
    }
}

/// Value and derivative of the polynomial with ascending coefficients `p` at `x` (Horner).
fn horner(p: &[f64], x: f64) -> (f64, f64) {
    let mut value = 0.0;
    let mut deriv = 0.0;
    for &coef in p.iter().rev() {
        deriv = deriv * x + value;
        value = value * x + coef;
    }
    (value, deriv)
}

/// All real roots of the quartic `p` (p[4] ≠ 0), ascending, written into `out`; returns their count.
fn real_roots_quartic(p: &[f64; 5], out: &mut [f64; 4]) -> usize {
    // Cauchy bound; by Gauss–Lucas it also bounds the roots of every derivative.
    let bound = 1.0 + p[..4].iter().map(|v| (v / p[4]).abs()).fold(0.0, f64::max);
    let d1 = [p[1], 2.0 * p[2], 3.0 * p[3], 4.0 * p[4]];
    let d2 = [2.0 * p[2], 6.0 * p[3], 12.0 * p[4]];
    let mut breaks2 = [0.0; 2];
    let n2 = real_roots_quadratic(&d2, &mut breaks2);
    let mut breaks1 = [0.0; 3];
    let n1 = roots_between(&d1, &breaks2[..n2], bound, &mut breaks1);
    roots_between(p, &breaks1[..n1], bound, out)
}

/// Real roots of `c0 + c1 x + c2 x²` (c2 ≠ 0), ascending, in the cancellation-free form.
fn real_roots_quadratic(c: &[f64; 3], out: &mut [f64; 2]) -> usize {
    let disc = c[1] * c[1] - 4.0 * c[2] * c[0];
    if disc < 0.0 {
        return 0;
    }
    let q = -0.5 * (c[1] + c[1].signum() * disc.sqrt());
    let (r1, r2) = if q == 0.0 { (0.0, 0.0) } else { (q / c[2], c[0] / q) };
    *out = [r1.min(r2), r1.max(r2)];
    2
}

/// Roots of `p` on [−bound, bound], given the ascending roots `breaks` of p′ (so p is monotone
/// between consecutive breaks and each interval holds at most one root).
fn roots_between(p: &[f64], breaks: &[f64], bound: f64, out: &mut [f64]) -> usize {
    let mut count = 0;
    let mut lo = -bound;
    for i in 0..=breaks.len() {
        let hi = if i < breaks.len() { breaks[i].clamp(-bound, bound) } else { bound };
        if let Some(root) = bracketed_root(p, lo, hi) {
            out[count] = root;
            count += 1;
        }
        lo = hi;
    }
    count
}

/// The root of `p` in [lo, hi] if p changes sign there: Newton steps kept inside the bracket,
/// bisection otherwise, until the step is at rounding level.
fn bracketed_root(p: &[f64], mut lo: f64, mut hi: f64) -> Option<f64> {
    let f_lo = horner(p, lo).0;
    let f_hi = horner(p, hi).0;
    if f_lo == 0.0 {
        return Some(lo);
    }
    if f_hi == 0.0 {
        return Some(hi);
    }
    if (f_lo < 0.0) == (f_hi < 0.0) {
        return None;
    }
    let mut x = 0.5 * (lo + hi);
    for _ in 0..200 {
        let (f, df) = horner(p, x);
        if f == 0.0 {
            return Some(x);
        }
        if (f < 0.0) == (f_lo < 0.0) {
            lo = x;
        } else {
            hi = x;
        }
        let newton = x - f / df;
        let next = if newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        if (next - x).abs() <= 2.0 * f64::EPSILON * x.abs().max(1.0) || next == lo || next == hi {
            return Some(next);
        }
        x = next;
    }
    Some(x)
}

/// Checks that every entry of `c` is finite.
fn validate(c: &Tangent, label: &'static str) -> Result<(), BifurcationError> {
    for row in 0..3 {
        for col in 0..3 {
            let value = c[(row, col)];
            if !value.is_finite() {
                return Err(BifurcationError::NonFinite { label, row: row + 1, col: col + 1, value });
            }
        }
    }
    Ok(())
}

/// Minimum of det Q over the band normal angle, with the band geometry for outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetQMin {
    /// min_θ det Q(θ).
    pub det_min: f64,
    /// Minimizing normal angle θ in [0, π) (radians).
    pub theta_min: f64,
    /// Band normal n = (cos θ, sin θ).
    pub normal: [f64; 2],
    /// Band (crack) direction angle θ + π/2, mapped to [0, π) (radians).
    pub band_angle: f64,
    /// Unit vector along the band, (cos, sin) of `band_angle`.
    pub band_direction: [f64; 2],
}

impl DetQMin {
    fn at(theta: f64, det_min: f64) -> Self {
        let band_angle = normalize_angle(theta + FRAC_PI_2);
        DetQMin { det_min, theta_min: theta, normal: [theta.cos(), theta.sin()], band_angle, band_direction: [band_angle.cos(), band_angle.sin()] }
    }

    /// `theta_min` in degrees.
    pub fn theta_min_deg(&self) -> f64 {
        self.theta_min.to_degrees()
    }

    /// `band_angle` in degrees.
    pub fn band_angle_deg(&self) -> f64 {
        self.band_angle.to_degrees()
    }
}

/// Exact minimum of det Q(θ) over θ ∈ [0, π) (no sampling).
pub fn det_q_minimum(c: &Tangent) -> Result<DetQMin, BifurcationError> {
    validate(c, "C")?;
    let (theta, det) = DetQFourier::from_tangent(c).minimum();
    Ok(DetQMin::at(theta, det))
}

/// `(θ in degrees, det Q)` for θ = 0, step, 2·step, … < 180°, for plotting.
pub fn det_q_curve(c: &Tangent, step_deg: f64) -> Result<Vec<(f64, f64)>, BifurcationError> {
    validate(c, "C")?;
    if !(step_deg.is_finite() && (MIN_STEP_DEG..=180.0).contains(&step_deg)) {
        return Err(BifurcationError::InvalidStep { value: step_deg });
    }
    // Count from the quotient so that rounding never adds a sample at 180° (≡ 0°).
    let count = (180.0 / step_deg * (1.0 - 4.0 * f64::EPSILON)).ceil() as usize;
    Ok((0..count)
        .map(|k| {
            let deg = k as f64 * step_deg;
            (deg, det_q(c, deg.to_radians()))
        })
        .collect())
}

/// min_θ det Q(θ)/det Q0(θ) and where it is attained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalizationRatio {
    /// min_θ det Q/det Q0 (1 for an unchanged tangent, ≤ 0 once ellipticity is lost).
    pub ratio: f64,
    /// Minimizing normal angle in [0, π) (radians).
    pub theta: f64,
}

/// Exact min_θ det Q(θ)/det Q0(θ) for the current tangent `c` and the initial tangent `c0`
/// (Dinkelbach's iteration, see the module docs). Errors if C0 is not strongly elliptic, i.e. if
/// min det Q0 is not positive beyond its rounding.
pub fn localization_ratio(c: &Tangent, c0: &Tangent) -> Result<LocalizationRatio, BifurcationError> {
    validate(c, "C")?;
    validate(c0, "C0")?;
    let f = DetQFourier::from_tangent(c);
    let f0 = DetQFourier::from_tangent(c0);
    let (theta0, det0_min) = f0.minimum();
    if det0_min <= CONSTANT_TOL * f0.scale {
        return Err(BifurcationError::InitialNotElliptic { det_min: det0_min, theta_deg: theta0.to_degrees() });
    }
    let ratio_at = |theta: f64| f.eval(theta) / f0.eval(theta);
    let mut theta = f.minimum().0;
    let mut ratio = ratio_at(theta);
    // Superlinear and monotone; the cap only guards against rounding-level cycling.
    for _ in 0..64 {
        let (next_theta, _) = f.minus_scaled(ratio, &f0).minimum();
        let next = ratio_at(next_theta);
        if next >= ratio {
            break;
        }
        let converged = ratio - next <= 4.0 * f64::EPSILON * ratio.abs();
        (theta, ratio) = (next_theta, next);
        if converged {
            break;
        }
    }
    Ok(LocalizationRatio { ratio, theta })
}

/// The localization criterion: min det Q/det Q0 ≤ tolerance.
pub fn is_localized(ratio: f64, tolerance: f64) -> bool {
    ratio <= tolerance
}

/// The `[localization]` settings of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalizationCheck {
    /// det Q ratio that counts as localized.
    pub tolerance: f64,
}

/// Everything one point's check produces (the columns of `bifurcation.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Localization {
    /// Minimum of det Q itself.
    pub minimum: DetQMin,
    /// Minimum of det Q/det Q0.
    pub ratio: LocalizationRatio,
    /// `ratio.ratio ≤ tolerance`.
    pub localized: bool,
}

impl LocalizationCheck {
    /// Validated settings.
    pub fn new(tolerance: f64) -> Result<Self, BifurcationError> {
        if tolerance.is_finite() {
            Ok(LocalizationCheck { tolerance })
        } else {
            Err(BifurcationError::InvalidTolerance { value: tolerance })
        }
    }

    /// Bifurcation check of the current tangent `c` against the initial tangent `c0`.
    pub fn evaluate(&self, c: &Tangent, c0: &Tangent) -> Result<Localization, BifurcationError> {
        let minimum = det_q_minimum(c)?;
        let ratio = localization_ratio(c, c0)?;
        Ok(Localization { minimum, ratio, localized: is_localized(ratio.ratio, self.tolerance) })
    }
}
