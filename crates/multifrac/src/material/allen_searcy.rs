//! Allen–Searcy viscoelastic cohesive law with power-law damage (eqs. 3.33–3.35):
//!
//! `T_i = (u_i/δ_i)/λ · (1 − α) · (σ_i^f + ∫₀ᵗ E^C(t−τ) λ̇ dτ)`, `λ = √((u_n/δ_n)² + (u_t/δ_t)²)`,
//! `α̇ = A λ^m` while λ̇ > 0 and α < 1.
//!
//! Time integration (instead of the printed approximations 3.54–3.56, which freeze the direction
//! u_i/λ and the damage rate at the start of the step and so are only first-order accurate and
//! lag a step behind at the first opening): λ is taken linear in time within the step, which makes
//! both the hereditary Prony integral (same recursion as the bulk law) and the damage increment
//! `Δα = ∫ A λ(τ)^m dτ = A·Δt·(λ₁^{m+1} − λ₀^{m+1})/((m+1)(λ₁ − λ₀))` exact for constant opening
//! rate, and second-order accurate in Δt otherwise; the direction u_i/λ is evaluated at the end of
//! the step (fully implicit), so the first step from λ = 0 uses the direction of the increment.
//!
//! Decisions on points the dissertation leaves open (docs/method.md §4, which also gives the reasons):
//! - **the growth switch is lagged one step**: damage grows over a step when λ increased over the
//!   last *committed* step (or λ is 0, from where any change is an increase), not when it
//!   increases within the step itself. Why: deciding the switch on the trial λ₁ > λ₀ makes the
//!   traction jump by ≈ A·Δt·λ₀^m·T between Newton iterates that straddle λ₁ = λ₀ (with m = 0.2
//!   the increment hardly depends on Δλ), so a point whose equilibrium sits at λ₁ = λ₀ has no
//!   solution and RVE Newton stagnates above any relative tolerance. With the switch fixed for
//!   the step the residual is a smooth function of the opening (the reference's explicit
//!   eq. 3.56 is smooth for the same reason), and the consistent tangent below is exact.
//!   Accuracy kept: the magnitude is still the exact integral above, so for monotone λ (every
//!   closed form of docs/method.md §10) nothing changes. Accuracy given up: at each reversal of λ̇
//!   one step of growth is added (loading → hold/unloading) or missed (unloading → loading), at
//!   most A·Δt·λ^m, i.e. O(Δt) at the reversal instants only;
//! - α is capped at 1 and a fully damaged interface carries no cohesive traction;
//! - only the opening part ⟨δ_n⟩ enters λ; interpenetration δ_n < 0 adds the contact traction
//!   `penalty·δ_n` to T_n (and `penalty` to ∂T_n/∂δ_n). The penalty is independent of damage, so
//!   it also acts on a fully damaged interface;
//! - **the magnitude σ_i^f + ∫E^C λ̇ dτ is floored at 0** (a tension-only interface): after an
//!   opening is undone, the hereditary integral at λ → 0 is negative (the Maxwell branches hold
//!   compressive memory), and with the direction u_i/λ flipping through λ = 0 the printed law
//!   would then give a traction that jumps by 2(1 − α)|r| there — a set-valued, friction-like
//!   response on which Newton cycles (measured: a compressed, sheared RVE crack stagnating at
//!   δ_t ≈ 1e-6). Floored, the traction is continuous: zero until E′λ exceeds that memory, then
//!   linear. The hereditary integrals themselves keep evolving with λ. On every monotone path
//!   (the closed forms) the magnitude is positive and nothing changes. σ^f > 0 keeps the
//!   law's own jump σ^f·u_i/λ at λ = 0;
//! - at λ = 0 exactly the direction is undefined: the cohesive traction is zero (a closed crack
//!   carries only the contact penalty, even when σ^f ≠ 0), and the tangent is the λ → 0 limit
//!   without σ^f, `(1 − α)·E′/δ_i` on the diagonal (zero when the memory r is negative, where the
//!   floored traction is flat), so that Newton can start from a closed crack.
use super::{check_param, CohesiveResponse, CohesiveStep, MaterialError, Prony};

/// Allen–Searcy law. History layout (length 3 + P): `[λ, α, g, h_1 … h_P]` with g = 1 when the
/// step that produced it increased λ (the lagged growth switch, see the module doc) and h_p the
/// hereditary integral of Prony term p driven by λ.
#[derive(Debug, Clone, PartialEq)]
pub struct AllenSearcy {
    delta: [f64; 2],
    sigma_f: [f64; 2],
    prony: Prony,
    a: f64,
    m: PowerMean,
    penalty: f64,
}

impl AllenSearcy {
    /// Validated law: δ_n, δ_t > 0; σ^f = [normal, tangential] ≥ 0; Prony E^C as for the bulk law;
    /// A ≥ 0; m ≥ 0; penalty ≥ 0 (errors name `delta_n`, `delta_t`, `sigma_f`, `E_inf`, `prony`,
    /// `A`, `m`, `penalty`).
    #[allow(clippy::too_many_arguments)]
    pub fn new(delta_n: f64, delta_t: f64, sigma_f: [f64; 2], e_inf: f64, prony: Vec<(f64, f64)>, a: f64, m: f64, penalty: f64) -> Result<AllenSearcy, MaterialError> {
        check_param("delta_n", delta_n, delta_n > 0.0, "a finite value > 0")?;
        check_param("delta_t", delta_t, delta_t > 0.0, "a finite value > 0")?;
        for s in sigma_f {
            check_param("sigma_f", s, s >= 0.0, "finite values >= 0 ([normal, tangential])")?;
        }
        let prony = Prony::new("E_inf", e_inf, "prony", prony)?;
        check_param("A", a, a >= 0.0, "a finite value >= 0")?;
        check_param("m", m, m >= 0.0, "a finite value >= 0")?;
        check_param("penalty", penalty, penalty >= 0.0, "a finite value >= 0")?;
        Ok(AllenSearcy { delta: [delta_n, delta_t], sigma_f, prony, a, m: PowerMean::new(m), penalty })
    }

    /// Initial normal stiffness E^C(0)/δ_n = (E_∞ + Σ E_i)/δ_n: the default contact penalty, so
    /// that the normal traction of a virgin interface has the same slope on both sides of
    /// δ_n = 0 for an instantaneous (Δt → 0) load. At a finite Δt the opening side's step
    /// stiffness is E′(Δt)/δ_n < E(0)/δ_n (Prony relaxation within the step), so a small kink
    /// remains. A non-finite result (bad parameters) is rejected by [`AllenSearcy::new`].
    pub fn initial_normal_stiffness(delta_n: f64, e_inf: f64, prony: &[(f64, f64)]) -> f64 {
        (e_inf + prony.iter().map(|t| t.0).sum::<f64>()) / delta_n
    }

    /// The cohesive relaxation modulus E^C(t).
    pub fn prony(&self) -> &Prony {
        &self.prony
    }

    /// Number of history values per integration point.
    pub fn history_len(&self) -> usize {
        HEREDITARY + self.prony.terms().len()
    }

    /// Damage α stored in a history buffer.
    pub fn damage(&self, history: &[f64]) -> f64 {
        history[1]
    }

    /// Traction and consistent tangent (including ∂α/∂λ) at opening `[δ_n, δ_t]`, `dt` (≥ 0)
    /// after the committed state, λ linear in time over the step. Writes the full trial history.
    pub fn update(&self, opening: [f64; 2], dt: f64, committed: &[f64], trial: &mut [f64]) -> CohesiveResponse {
        self.update_step(opening, &self.step(dt), committed, trial)
    }

    /// What [`AllenSearcy::update_step`] needs of a step of length `dt`.
    pub(super) fn step(&self, dt: f64) -> CohesiveStep {
        CohesiveStep { dt, prony: self.prony.step_coefficients(dt).collect() }
    }

    /// [`AllenSearcy::update`] with the step's Prony coefficients computed once for all points
    /// ([`super::CohesiveLaw::step`]).
    pub(super) fn update_step(&self, opening: [f64; 2], step: &CohesiveStep, committed: &[f64], trial: &mut [f64]) -> CohesiveResponse {
        debug_assert_eq!(committed.len(), self.history_len());
        debug_assert_eq!(trial.len(), self.history_len());
        debug_assert_eq!(step.prony.len(), self.prony.terms().len());
        let dt = step.dt.max(0.0);
        let (lam0, alpha0) = (committed[0], committed[1]);
        let v = [opening[0].max(0.0) / self.delta[0], opening[1] / self.delta[1]];
        // Not `hypot`: its overflow-safe scaling took 2.4 % of `bench_rve`'s samples (perf), and
        // v is an opening over δ, far from overflow. A huge or non-finite iterate gives a
        // non-finite λ either way, which Newton rejects.
        let lam1 = (v[0] * v[0] + v[1] * v[1]).sqrt();

        // Hereditary integral H₁ = E_inf·λ₁ + Σ h_p = E′·λ₁ + r, with r independent of the opening.
        let mut r = 0.0;
        let mut e_inc = self.prony.e_inf();
        for (p, &(decay, k)) in step.prony.iter().enumerate() {
            e_inc += k;
            let h0 = committed[HEREDITARY + p];
            trial[HEREDITARY + p] = decay * h0 + k * (lam1 - lam0);
            r += decay * h0 - k * lam0;
        }

        // Damage: exact integral of A λ^m for λ linear in the step, when the last committed step
        // increased λ (lagged switch, module doc).
        // A closed crack that stays closed does not damage (matters for m = 0, where λ^m = 1).
        let grows = (committed[2] > 0.5 || lam0 == 0.0) && (lam0 > 0.0 || lam1 > 0.0);
        let (alpha1, dalpha) = if alpha0 >= 1.0 {
            (1.0, 0.0)
        } else if grows && self.a > 0.0 && dt > 0.0 {
            let (q, dq) = self.m.mean(lam0, lam1);
            let alpha = alpha0 + self.a * dt * q;
            if alpha >= 1.0 {
                (1.0, 0.0)
            } else {
                (alpha, self.a * dt * dq)
            }
        } else {
            (alpha0, 0.0)
        };
        trial[0] = lam1;
        trial[1] = alpha1;
        trial[2] = if lam1 > lam0 { 1.0 } else { 0.0 };

        let mut traction = [0.0; 2];
        let mut tangent = [[0.0; 2]; 2];
        // ∂v_j/∂δ_j: the normal part only counts when the crack is open (right derivative at 0).
        let act = [if opening[0] >= 0.0 { 1.0 / self.delta[0] } else { 0.0 }, 1.0 / self.delta[1]];
        if alpha1 < 1.0 {
            let keep = 1.0 - alpha1;
            if lam1 > 0.0 {
                let dir = [v[0] / lam1, v[1] / lam1];
                let hered = e_inc * lam1 + r;
                let s = [self.sigma_f[0] + hered, self.sigma_f[1] + hered];
                for i in 0..2 {
                    if s[i] <= 0.0 {
                        continue; // tension-only magnitude (module doc): no traction, no stiffness
                    }
                    traction[i] = dir[i] * keep * s[i];
                    for j in 0..2 {
                        let kron = if i == j { 1.0 } else { 0.0 };
                        let ddir = (kron - dir[i] * dir[j]) / lam1;
                        tangent[i][j] = act[j] * (keep * (ddir * s[i] + dir[i] * e_inc * dir[j]) - dir[i] * s[i] * dalpha * dir[j]);
                    }
                }
            } else if r >= 0.0 {
                tangent[0][0] = keep * e_inc * act[0];
                tangent[1][1] = keep * e_inc * act[1];
            }
        }
        if opening[0] < 0.0 {
            traction[0] += self.penalty * opening[0];
            tangent[0][0] += self.penalty;
        }
        CohesiveResponse { traction, tangent, damage: alpha1 }
    }
}

/// Index of the first hereditary integral in the history (after λ, α and the growth switch).
const HEREDITARY: usize = 3;

/// Terms of the binomial series of [`PowerMean::mean`]: |r| < 0.1 there, so the 25th term is
/// below 1e-24 of the first, far below round-off.
const SERIES_TERMS: usize = 25;

/// The mean of λ^m over λ linear within a step, for one exponent m, with the coefficients of its
/// short-interval series computed once: an RVE assembly evaluates it at every cohesive point,
/// and building the binomial coefficients there took two divisions per term (computing them
/// once made an RVE step 0.05–0.07 of a factorization + solve cheaper, `bench_rve`).
#[derive(Debug, Clone, PartialEq)]
struct PowerMean {
    m: f64,
    /// Boxed: inline, the coefficients would make every cohesive law value 400 bytes.
    series: Box<PowerSeries>,
}

#[derive(Debug, Clone, PartialEq)]
struct PowerSeries {
    /// `C(m,k)/(k+1)`, the series of the mean in r = (λ₁ − λ₀)/λ₀.
    value: [f64; SERIES_TERMS],
    /// `k·C(m,k)/(k+1)`, the series of its derivative in r (shifted: entry k multiplies r^(k−1)).
    slope: [f64; SERIES_TERMS],
}

impl PowerMean {
    fn new(m: f64) -> PowerMean {
        let (mut value, mut slope) = ([0.0; SERIES_TERMS], [0.0; SERIES_TERMS]);
        let mut binom = 1.0;
        value[0] = 1.0;
        for k in 1..SERIES_TERMS {
            let kf = k as f64;
            binom *= (m - (kf - 1.0)) / kf;
            value[k] = binom / (kf + 1.0);
            slope[k] = kf * binom / (kf + 1.0);
        }
        PowerMean { m, series: Box::new(PowerSeries { value, slope }) }
    }

    /// Mean of λ^m over λ linear from `l0` to `l1` (both ≥ 0, either order), `(λ₁^{m+1} − λ₀^{m+1})/((m+1)(λ₁ − λ₀))`,
    /// and its derivative with respect to `l1`. For a short interval (|λ₁ − λ₀| below 0.1 λ₀)
    /// both come from the binomial series `Σ C(m,k) r^k/(k+1)` in r = (λ₁ − λ₀)/λ₀ (Horner's
    /// rule), which avoids the cancellation of the closed form and gives the λ₁ → λ₀ limit λ₀^m.
    fn mean(&self, l0: f64, l1: f64) -> (f64, f64) {
        let m = self.m;
        if l0 <= 0.0 {
            return (l1.powf(m) / (m + 1.0), m * l1.powf(m - 1.0) / (m + 1.0));
        }
        let d = l1 - l0;
        let r = d / l0;
        if r.abs() < 0.1 {
            let f = self.series.value.iter().rev().fold(0.0, |acc, c| acc * r + c);
            let fp = self.series.slope[1..].iter().rev().fold(0.0, |acc, c| acc * r + c);
            let l0m = l0.powf(m);
            (l0m * f, l0m / l0 * fp)
        } else {
            let q = (l1.powf(m + 1.0) - l0.powf(m + 1.0)) / ((m + 1.0) * d);
            (q, (l1.powf(m) - q) / d)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::PowerMean;

    /// The series branch of the λ^m mean (|r| < 0.1) against the closed form
    /// `(λ₁^{m+1} − λ₀^{m+1})/((m+1)(λ₁ − λ₀))` and its derivative `(λ₁^m − q)/(λ₁ − λ₀)`,
    /// evaluated where the closed form's cancellation is still small (|r| ≥ 0.02: relative
    /// round-off ≲ 1e-14 for the mean, ≲ 1e-13/m for the derivative); and the r → 0 limit λ₀^m,
    /// m·λ₀^(m−1)/2. Exponents from 0 (m = 0: the mean is 1) to the Table 5.2 value 0.2 and
    /// beyond; λ₀ away from 1 so that the scaling by λ₀^m is exercised.
    #[test]
    fn the_series_matches_the_closed_form_and_its_limit() {
        for m in [0.0, 0.2, 1.0, 2.5] {
            let law = PowerMean::new(m);
            let l0: f64 = 0.37;
            for r in [-0.0999, -0.05, -0.02, 0.02, 0.05, 0.0999] {
                let l1 = l0 * (1.0 + r);
                let (q, dq) = law.mean(l0, l1);
                let d = l1 - l0;
                let closed = (l1.powf(m + 1.0) - l0.powf(m + 1.0)) / ((m + 1.0) * d);
                let closed_slope = (l1.powf(m) - closed) / d;
                assert!((q - closed).abs() <= 1e-13 * closed.abs(), "m = {m}, r = {r}: {q} vs {closed}");
                assert!((dq - closed_slope).abs() <= 1e-11 * closed_slope.abs().max(1e-300) + 1e-14, "m = {m}, r = {r}: {dq} vs {closed_slope}");
            }
            let (q, dq) = law.mean(l0, l0);
            assert!((q - l0.powf(m)).abs() <= 1e-15 * l0.powf(m), "m = {m}: limit {q}");
            assert!((dq - 0.5 * m * l0.powf(m - 1.0)).abs() <= 1e-15 * l0.powf(m - 1.0), "m = {m}: slope limit {dq}");
        }
    }

    /// The closed-form branch (|r| ≥ 0.1, and from λ₀ = 0) against an independent evaluation:
    /// the mean of λ^m over λ linear from λ₀ to λ₁ by composite Simpson quadrature of
    /// `∫ λ^m dλ / (λ₁ − λ₀)` (4 000 intervals away from λ = 0, where λ^m is smooth: error
    /// ≲ 1e-13 relative), and its derivative in λ₁ by a central difference of the branch itself
    /// (h = 1e-6 λ₁: truncation ~1e-12, round-off ~1e-10 relative; bound 1e-8).
    #[test]
    fn the_closed_form_matches_quadrature_and_its_derivative() {
        let simpson = |m: f64, a: f64, b: f64| {
            let n = 4000;
            let h = (b - a) / n as f64;
            let f = |x: f64| x.powf(m);
            let inner: f64 = (1..n).map(|i| f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 }).sum();
            (f(a) + f(b) + inner) * h / 3.0 / (b - a)
        };
        for m in [0.2, 1.0, 2.5] {
            let law = PowerMean::new(m);
            for (l0, l1) in [(0.37, 0.5), (0.37, 0.2), (1.3, 2.9), (2.0, 0.4)] {
                let (q, dq) = law.mean(l0, l1);
                let quad = simpson(m, l0, l1);
                assert!((q - quad).abs() <= 1e-12 * quad, "m = {m}, {l0} → {l1}: {q} vs {quad}");
                let h = 1e-6 * l1;
                let fd = (law.mean(l0, l1 + h).0 - law.mean(l0, l1 - h).0) / (2.0 * h);
                assert!((dq - fd).abs() <= 1e-8 * fd.abs().max(1e-3), "m = {m}, {l0} → {l1}: {dq} vs {fd}");
            }
            let (q, _) = law.mean(0.0, 0.8);
            assert!((q - 0.8f64.powf(m) / (m + 1.0)).abs() <= 1e-15, "m = {m}: from λ₀ = 0");
        }
    }
}
