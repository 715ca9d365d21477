//! Rate-independent cohesive laws with irreversible damage for the classical quasi-brittle
//! benchmarks: bilinear (triangular) and linear–exponential softening.
//!
//! Mixed mode uses the effective opening `δ_eff = √(⟨δ_n⟩² + β²δ_t²)` and the traction
//! `T = (T_env(κ)/κ)·(⟨δ_n⟩, β²δ_t)` with κ = max over the history of δ_eff, so that unloading and
//! reloading follow the secant to the origin and the work of separation is the area under the
//! envelope T_env(δ_eff) in every mode mix.
//!
//! Envelopes (δ₀ = σ_c/K0 is the opening at the strength):
//! - bilinear: `K0·δ` up to δ₀, then linear to zero at `δ_f = 2G_c/σ_c`. The elastic part is
//!   *included* in G_c: the whole triangle (0,0)–(δ₀,σ_c)–(δ_f,0) has area G_c, which requires
//!   δ_f > δ₀, i.e. K0 > σ_c²/(2G_c);
//! - exponential: `K0·δ` up to δ₀, then `σ_c·exp(−σ_c(δ − δ₀)/G_c)`. Here G_c is the area of the
//!   softening tail alone, so the total work of separation is σ_c²/(2K0) + G_c.
//!
//! Interpenetration δ_n < 0 is resisted by `penalty·δ_n` on T_n, independent of damage.
use super::{check_param, CohesiveResponse, MaterialError};

/// Shape of the softening branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Softening {
    /// Linear to zero at 2G_c/σ_c (the elastic part is counted in G_c).
    Bilinear,
    /// Exponential decay with tail area G_c.
    Exponential,
}

/// Rate-independent cohesive law. History layout (length 1): `[κ]`, the largest effective opening
/// reached so far.
#[derive(Debug, Clone, PartialEq)]
pub struct RateIndependent {
    softening: Softening,
    sigma_c: f64,
    g_c: f64,
    k0: f64,
    beta: f64,
    penalty: f64,
}

impl RateIndependent {
    /// Validated law: σ_c, G_c, K0 > 0; β ≥ 0; penalty ≥ 0; for the bilinear shape also
    /// K0 > σ_c²/(2G_c) so that softening starts before the final opening (errors name `sigma_c`,
    /// `G_c`, `K0`, `beta`, `penalty`).
    pub fn new(softening: Softening, sigma_c: f64, g_c: f64, k0: f64, beta: f64, penalty: f64) -> Result<RateIndependent, MaterialError> {
        check_param("sigma_c", sigma_c, sigma_c > 0.0, "a finite value > 0")?;
        check_param("G_c", g_c, g_c > 0.0, "a finite value > 0")?;
        check_param("K0", k0, k0 > 0.0, "a finite value > 0")?;
        if softening == Softening::Bilinear {
            let k_min = sigma_c * sigma_c / (2.0 * g_c);
            check_param("K0", k0, k0 > k_min, &format!("a value > sigma_c^2/(2 G_c) = {k_min} for bilinear softening (elastic opening below 2 G_c/sigma_c)"))?;
        }
        check_param("beta", beta, beta >= 0.0, "a finite value >= 0")?;
        check_param("penalty", penalty, penalty >= 0.0, "a finite value >= 0")?;
        Ok(RateIndependent { softening, sigma_c, g_c, k0, beta, penalty })
    }

    /// Softening shape.
    pub fn softening(&self) -> Softening {
        self.softening
    }

    /// Opening at the strength, δ₀ = σ_c/K0.
    pub fn delta0(&self) -> f64 {
        self.sigma_c / self.k0
    }

    /// Number of history values per integration point.
    pub fn history_len(&self) -> usize {
        1
    }

    /// Damage `1 − (secant stiffness)/K0` from the history, in [0, 1].
    pub fn damage(&self, history: &[f64]) -> f64 {
        let kappa = history[0];
        if kappa <= self.delta0() {
            0.0
        } else {
            (1.0 - self.envelope(kappa).0 / (self.k0 * kappa)).clamp(0.0, 1.0)
        }
    }

    /// Envelope traction T_env(δ) and its slope for δ ≥ 0.
    pub fn envelope(&self, delta: f64) -> (f64, f64) {
        let d0 = self.delta0();
        if delta <= d0 {
            return (self.k0 * delta, self.k0);
        }
        match self.softening {
            Softening::Bilinear => {
                let df = 2.0 * self.g_c / self.sigma_c;
                if delta >= df {
                    (0.0, 0.0)
                } else {
                    let slope = -self.sigma_c / (df - d0);
                    (self.sigma_c + slope * (delta - d0), slope)
                }
            }
            Softening::Exponential => {
                let rate = self.sigma_c / self.g_c;
                let t = self.sigma_c * (-rate * (delta - d0)).exp();
                (t, -rate * t)
            }
        }
    }

    /// Traction and tangent at opening `[δ_n, δ_t]` (`dt` is unused: the law is rate
    /// independent). Consistent tangent on the loading branch, secant on unloading/reloading.
    pub fn update(&self, opening: [f64; 2], _dt: f64, committed: &[f64], trial: &mut [f64]) -> CohesiveResponse {
        let kappa0 = committed[0];
        let b2 = self.beta * self.beta;
        let w = [opening[0].max(0.0), b2 * opening[1]];
        let act = [if opening[0] >= 0.0 { 1.0 } else { 0.0 }, b2];
        let eff = (w[0] * w[0] + b2 * opening[1] * opening[1]).sqrt();
        let loading = eff > kappa0 && eff > self.delta0();
        let kappa = eff.max(kappa0);
        trial[0] = kappa;

        let mut traction = [0.0; 2];
        let mut tangent = [[0.0; 2]; 2];
        let (secant, dsecant) = if kappa <= self.delta0() {
            (self.k0, 0.0)
        } else {
            let (t, slope) = self.envelope(kappa);
            let s = t / kappa;
            (s, if loading { (slope - s) / kappa } else { 0.0 })
        };
        for i in 0..2 {
            traction[i] = secant * w[i];
            tangent[i][i] = secant * act[i];
            if dsecant != 0.0 {
                for j in 0..2 {
                    tangent[i][j] += w[i] * dsecant * w[j] / eff;
                }
            }
        }
        if opening[0] < 0.0 {
            traction[0] += self.penalty * opening[0];
            tangent[0][0] += self.penalty;
        }
        CohesiveResponse { traction, tangent, damage: self.damage(trial) }
    }
}
