//! The exact det Q minimum, its Fourier form and the localization ratio against brute-force
//! sampling of the direct formula (a fine sample is a good test oracle).
use multifrac::bifurcation::{det_q, det_q_minimum, localization_ratio, DetQFourier};
use multifrac::voigt::{isotropic_tangent, Plane, Tangent};
use nalgebra::Matrix3;
use std::f64::consts::PI;

/// Deterministic 64-bit LCG (Knuth's MMIX constants), uniform in [−1, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    fn matrix(&mut self) -> Tangent {
        Matrix3::from_fn(|_, _| self.next())
    }
}

/// Magnitude scale of det Q for `c`: (Σ|C_ij|)².
fn det_scale(c: &Tangent) -> f64 {
    c.abs().sum().powi(2)
}

/// Tangents of several kinds: general non-symmetric, symmetric positive definite, orthotropic,
/// near-isotropic (det Q almost constant), isotropic minus a rank-one softening term (damage-like),
/// and a J2-like shear-free tangent (exact double zeros).
fn tangents(rng: &mut Lcg, count: usize) -> Vec<Tangent> {
    (0..count)
        .map(|k| match k % 6 {
            0 => rng.matrix() * 10.0,
            1 => {
                let a = rng.matrix();
                a.transpose() * a + Matrix3::identity() * 0.1
            }
            2 => Matrix3::new(1.0 + rng.next().abs() * 9.0, rng.next(), 0.0, rng.next(), 1.0 + rng.next().abs() * 9.0, 0.0, 0.0, 0.0, 0.2 + rng.next().abs()),
            3 => isotropic_tangent(Plane::Strain, 1.0, 0.3) + rng.matrix() * 1e-7,
            4 => {
                let v = rng.matrix().column(0).into_owned();
                isotropic_tangent(Plane::Stress, 1.0, 0.25) - v * v.transpose() * (0.5 + rng.next().abs())
            }
            _ => {
                let (l, m) = (rng.next().abs() + 0.1, rng.next().abs() + 0.1);
                Matrix3::new(l + m, l + m, 0.0, l + m, l + m, 0.0, 0.0, 0.0, m) + rng.matrix() * 1e-3
            }
        })
        .collect()
}

/// Minimum of `f` over θ = k·0.001°, k = 0 … 179 999.
fn sampled_min(f: impl Fn(f64) -> f64) -> (f64, f64) {
    let mut best = (0.0, f64::INFINITY);
    for k in 0..180_000 {
        let theta = (k as f64 * 0.001).to_radians();
        let v = f(theta);
        if v < best.1 {
            best = (theta, v);
        }
    }
    best
}

// Source: det Q is an exact trigonometric polynomial a0 + a2 cos2θ + b2 sin2θ + a4 cos4θ + b4 sin4θ
// (each Q entry is a quadratic form in cos θ, sin θ); the direct 2×2 determinant is the oracle.
// Setup: 120 seeded random tangents of all kinds (including non-symmetric), 50 random angles each,
// also outside [0, π).
// Expected: Fourier value = det_q. Tolerance: 1e-12·(Σ|C|)² — both sides round O(10) products of
// entries bounded by Σ|C|.
#[test]
fn fourier_coefficients_reproduce_det_q() {
    let mut rng = Lcg(7);
    for c in tangents(&mut rng, 120) {
        let f = DetQFourier::from_tangent(&c);
        for _ in 0..50 {
            let theta = rng.next() * 4.0 * PI;
            let (a, b) = (f.eval(theta), det_q(&c, theta));
            assert!((a - b).abs() <= 1e-12 * det_scale(&c), "θ={theta}: {a} vs {b}");
        }
    }
}

// Source: the minimum of a smooth function is bounded by its samples: with spacing h = 0.001° the
// sampled minimum exceeds the true one by at most max|f''|·h²/8 ≤ 16·(Σ|coef|)·h²/8 ≈ 6e-10·scale.
// Setup: 120 seeded random tangents (6 kinds, see `tangents`), det Q sampled directly (det_q).
// Expected: exact ≤ sampled + rounding, and sampled − exact ≤ 1e-9·(Σ|C|)²; det_q at the reported
// angle equals det_min; θ in [0, π); normal and band direction are unit and orthogonal.
// Tolerance: 1e-9 relative from the sampling bound above; 1e-12 for rounding-only identities.
#[test]
fn exact_minimum_matches_fine_sampling() {
    let mut rng = Lcg(2024);
    for (k, c) in tangents(&mut rng, 120).iter().enumerate() {
        let min = det_q_minimum(c).unwrap();
        let (theta_s, sampled) = sampled_min(|t| det_q(c, t));
        let scale = det_scale(c);
        assert!(min.det_min <= sampled + 1e-12 * scale, "case {k}: exact {} > sampled {sampled}", min.det_min);
        assert!(sampled - min.det_min <= 1e-9 * scale, "case {k}: exact {} at {}°, sampled {sampled} at {}°", min.det_min, min.theta_min_deg(), theta_s.to_degrees());
        assert!((det_q(c, min.theta_min) - min.det_min).abs() <= 1e-12 * scale);
        assert!((0.0..PI).contains(&min.theta_min) && (0.0..PI).contains(&min.band_angle));
        let (n, b) = (min.normal, min.band_direction);
        assert!((n[0] * b[0] + n[1] * b[1]).abs() < 1e-15 && (n[0].hypot(n[1]) - 1.0).abs() < 1e-15);
    }
}

// Source: r = min_θ det Q(θ)/det Q0(θ), sampled as the oracle; for an isotropic C0 (det Q0 = μ(λ+2μ))
// it is min det Q/μ(λ+2μ) at the same angle.
// Setup: 60 seeded random C against symmetric positive definite C0 = AᵀA + I (strongly elliptic),
// and 30 against an isotropic C0.
// Expected: exact ≤ sampled + rounding and sampled − exact ≤ 1e-9·max|r| (sampling bound as above;
// det Q0 ≥ its minimum keeps r'' of the order of max|r|); isotropic case equal to 1e-12 relative.
#[test]
fn localization_ratio_matches_sampling() {
    let mut rng = Lcg(99);
    for (k, c) in tangents(&mut rng, 60).iter().enumerate() {
        let a = rng.matrix();
        let c0 = a.transpose() * a + Matrix3::identity();
        let r = localization_ratio(c, &c0).unwrap();
        let ratio = |t: f64| det_q(c, t) / det_q(&c0, t);
        let (_, sampled) = sampled_min(ratio);
        let max_abs = (0..360).map(|j| ratio(j as f64 * PI / 360.0).abs()).fold(0.0, f64::max);
        assert!(r.ratio <= sampled + 1e-12 * max_abs, "case {k}: {} > {sampled}", r.ratio);
        assert!(sampled - r.ratio <= 1e-9 * max_abs, "case {k}: {} vs {sampled}", r.ratio);
        assert!((ratio(r.theta) - r.ratio).abs() <= 1e-12 * max_abs);
    }
    let c0 = isotropic_tangent(Plane::Strain, 1.0, 0.3);
    let det0 = det_q(&c0, 0.0);
    for c in tangents(&mut rng, 30) {
        let r = localization_ratio(&c, &c0).unwrap();
        let min = det_q_minimum(&c).unwrap();
        assert!((r.ratio - min.det_min / det0).abs() <= 1e-12 * det_scale(&c) / det0);
    }
}
