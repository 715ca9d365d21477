//! Constitutive laws as pure updates.
//!
//! Every law maps `(strain or opening, Δt, committed history) → (stress or traction, tangent,
//! trial history)`. History lives in caller-owned flat `f64` buffers of length
//! [`BulkLaw::history_len`] / [`CohesiveLaw::history_len`]; the caller commits trial into
//! committed after the step has converged, or discards it on a cut-back.
use crate::voigt::{isotropic_tangent, sigma_zz, Plane, Strain, Stress, Tangent};

pub mod allen_searcy;
pub mod drive;
pub mod rate_independent;
pub mod viscoelastic;

pub use allen_searcy::AllenSearcy;
pub use rate_independent::{RateIndependent, Softening};
pub use viscoelastic::Viscoelastic;

/// Invalid material parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MaterialError {
    /// A parameter outside its admissible range (or NaN).
    #[error("parameter `{key}` = {value}: expected {expected}")]
    InvalidParameter { key: String, value: f64, expected: String },
}

/// Checks that `value` is finite and satisfies `ok`, else names `key` and what was `expected`.
pub fn check_param(key: &str, value: f64, ok: bool, expected: &str) -> Result<f64, MaterialError> {
    if value.is_finite() && ok {
        Ok(value)
    } else {
        Err(MaterialError::InvalidParameter { key: key.to_string(), value, expected: expected.to_string() })
    }
}

/// Relaxation modulus `E(t) = E_inf + Σ E_i exp(−t/ρ_i)`, shared by the bulk and the cohesive
/// viscoelastic laws.
///
/// Each term p carries a hereditary integral `h_p(t) = ∫₀ᵗ E_p e^{−(t−τ)/ρ_p} ẋ(τ) dτ` of the
/// driving quantity x (a strain component or the cohesive λ). For x linear inside a step of
/// length Δt this integral advances exactly as `h_p ← e^{−Δt/ρ_p}·h_p + E_p·g(Δt/ρ_p)·Δx` with
/// `g(y) = (1 − e^{−y})/y` (Zocher et al., eqs. 3.43–3.46), and the total is
/// `H = E_inf·x + Σ h_p`.
#[derive(Debug, Clone, PartialEq)]
pub struct Prony {
    e_inf: f64,
    terms: Vec<(f64, f64)>,
}

impl Prony {
    /// Validates E_inf ≥ 0, every E_i > 0 and ρ_i > 0, and E(0) = E_inf + ΣE_i > 0.
    /// Errors name `e_inf_key` or `prony_key` (the config keys of the calling law).
    pub fn new(e_inf_key: &str, e_inf: f64, prony_key: &str, terms: Vec<(f64, f64)>) -> Result<Prony, MaterialError> {
        check_param(e_inf_key, e_inf, e_inf >= 0.0, "a finite value >= 0")?;
        for (i, &(e, rho)) in terms.iter().enumerate() {
            check_param(prony_key, e, e > 0.0, &format!("E_i > 0 (finite) in term {} ([E_i, rho_i])", i + 1))?;
            check_param(prony_key, rho, rho > 0.0, &format!("rho_i > 0 (finite) in term {} ([E_i, rho_i])", i + 1))?;
        }
        let e0 = e_inf + terms.iter().map(|t| t.0).sum::<f64>();
        check_param(e_inf_key, e0, e0 > 0.0, "E_inf + sum of E_i > 0 (the material must have stiffness)")?;
        Ok(Prony { e_inf, terms })
    }

    /// Long-time modulus E_inf.
    pub fn e_inf(&self) -> f64 {
        self.e_inf
    }

    /// Prony terms `(E_i, ρ_i)`.
    pub fn terms(&self) -> &[(f64, f64)] {
        &self.terms
    }

    /// Relaxation modulus E(t).
    pub fn modulus(&self, t: f64) -> f64 {
        self.e_inf + self.terms.iter().map(|&(e, rho)| e * (-t / rho).exp()).sum::<f64>()
    }

    /// Per term, for a step of length `dt` (≥ 0): `(e^{−Δt/ρ_p}, E_p·g(Δt/ρ_p))`, i.e. the decay
    /// of the old hereditary integral and the stiffness of the increment. The incremental modulus
    /// ∂H/∂x is `E′ = E_inf + Σ E_p·g(Δt/ρ_p)` (E(0) as dt → 0, E_inf as dt → ∞).
    pub fn step_coefficients(&self, dt: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let dt = dt.max(0.0);
        self.terms.iter().map(move |&(e, rho)| {
            let y = dt / rho;
            ((-y).exp(), e * relax_mean(y))
        })
    }
}

/// `g(y) = (1 − e^{−y})/y`, the mean of `e^{−s}` over `[0, y]`, with its limit 1 at y = 0.
fn relax_mean(y: f64) -> f64 {
    if y < 1e-8 {
        1.0 - 0.5 * y
    } else {
        -(-y).exp_m1() / y
    }
}

/// Result of a bulk update.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BulkResponse {
    /// In-plane stress.
    pub stress: Stress,
    /// Out-of-plane stress σ_zz (zero in plane stress).
    pub szz: f64,
    /// Consistent tangent ∂σ/∂ε for this step.
    pub tangent: Tangent,
}

/// Bulk (continuum) laws.
#[derive(Debug, Clone, PartialEq)]
pub enum BulkLaw {
    /// Isotropic linear elasticity.
    Elastic { e: f64, nu: f64 },
    /// Linear elasticity with a given 2D Voigt stiffness (already reduced to the plane; σ_zz is
    /// not known and reported as 0).
    AnisotropicElastic { c: Tangent },
    /// Isotropic Prony-series viscoelasticity with constant ν.
    Viscoelastic(Viscoelastic),
}

impl BulkLaw {
    /// Isotropic elastic law, validated (E > 0, −1 < ν < 0.5).
    pub fn elastic(e: f64, nu: f64) -> Result<BulkLaw, MaterialError> {
        check_param("E", e, e > 0.0, "a finite value > 0")?;
        check_param("nu", nu, nu > -1.0 && nu < 0.5, "a finite value in (-1, 0.5)")?;
        Ok(BulkLaw::Elastic { e, nu })
    }

    /// Anisotropic elastic law, validated (finite entries, positive definite symmetric part).
    pub fn anisotropic(c: Tangent) -> Result<BulkLaw, MaterialError> {
        for v in c.iter() {
            check_param("C", *v, true, "finite entries")?;
        }
        let sym = 0.5 * (c + c.transpose());
        let min_eig = sym.symmetric_eigenvalues().min();
        check_param("C", min_eig, min_eig > 0.0, "a positive definite matrix (smallest eigenvalue of its symmetric part > 0)")?;
        Ok(BulkLaw::AnisotropicElastic { c })
    }

    /// Number of history values per integration point.
    pub fn history_len(&self) -> usize {
        match self {
            BulkLaw::Elastic { .. } | BulkLaw::AnisotropicElastic { .. } => 0,
            BulkLaw::Viscoelastic(v) => v.history_len(),
        }
    }

    /// Tangent of the virgin material for an infinitely slow load (elastic) or the
    /// instantaneous response (viscoelastic, E(0)).
    pub fn initial_tangent(&self, plane: Plane) -> Tangent {
        match self {
            BulkLaw::Elastic { e, nu } => isotropic_tangent(plane, *e, *nu),
            BulkLaw::AnisotropicElastic { c } => *c,
            BulkLaw::Viscoelastic(v) => v.initial_tangent(plane),
        }
    }

    /// Stress and tangent at total strain `strain`, `dt` after the committed state.
    pub fn update(&self, plane: Plane, strain: &Strain, dt: f64, committed: &[f64], trial: &mut [f64]) -> BulkResponse {
        match self {
            BulkLaw::Elastic { e, nu } => {
                let tangent = isotropic_tangent(plane, *e, *nu);
                let stress = tangent * strain;
                BulkResponse { stress, szz: sigma_zz(plane, *nu, &stress), tangent }
            }
            BulkLaw::AnisotropicElastic { c } => BulkResponse { stress: c * strain, szz: 0.0, tangent: *c },
            BulkLaw::Viscoelastic(v) => v.update(plane, strain, dt, committed, trial),
        }
    }
}

/// Result of a cohesive update, in the local frame `[normal, tangential]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CohesiveResponse {
    /// Traction `[T_n, T_t]`.
    pub traction: [f64; 2],
    /// Tangent `∂T_i/∂δ_j`, row i = traction component.
    pub tangent: [[f64; 2]; 2],
    /// Damage in [0, 1] (1 = fully separated).
    pub damage: f64,
}

/// The time step of a cohesive update and the coefficients that depend on it alone
/// ([`CohesiveLaw::step`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CohesiveStep {
    dt: f64,
    /// [`Prony::step_coefficients`] of the law's relaxation modulus (empty without one).
    prony: Vec<(f64, f64)>,
}

/// Cohesive (traction–separation) laws.
#[derive(Debug, Clone, PartialEq)]
pub enum CohesiveLaw {
    /// Allen–Searcy viscoelastic law with power-law damage.
    AllenSearcy(AllenSearcy),
    /// Rate-independent bilinear or exponential softening.
    RateIndependent(RateIndependent),
}

impl CohesiveLaw {
    /// Number of history values per integration point.
    pub fn history_len(&self) -> usize {
        match self {
            CohesiveLaw::AllenSearcy(l) => l.history_len(),
            CohesiveLaw::RateIndependent(l) => l.history_len(),
        }
    }

    /// Traction and tangent at opening `[δ_n, δ_t]`, `dt` after the committed state.
    pub fn update(&self, opening: [f64; 2], dt: f64, committed: &[f64], trial: &mut [f64]) -> CohesiveResponse {
        self.update_step(opening, &self.step(dt), committed, trial)
    }

    /// What an update over a step of length `dt` needs that depends on `dt` alone (the Prony
    /// step coefficients, two exponentials per term): an assembly computes it once per law
    /// instead of at every integration point.
    pub(crate) fn step(&self, dt: f64) -> CohesiveStep {
        match self {
            CohesiveLaw::AllenSearcy(l) => l.step(dt),
            CohesiveLaw::RateIndependent(_) => CohesiveStep { dt, prony: Vec::new() },
        }
    }

    /// [`CohesiveLaw::update`] with the step's coefficients from [`CohesiveLaw::step`] of this law.
    pub(crate) fn update_step(&self, opening: [f64; 2], step: &CohesiveStep, committed: &[f64], trial: &mut [f64]) -> CohesiveResponse {
        match self {
            CohesiveLaw::AllenSearcy(l) => l.update_step(opening, step, committed, trial),
            CohesiveLaw::RateIndependent(l) => l.update(opening, step.dt, committed, trial),
        }
    }

    /// Damage stored in a (committed) history buffer.
    pub fn damage(&self, history: &[f64]) -> f64 {
        match self {
            CohesiveLaw::AllenSearcy(l) => l.damage(history),
            CohesiveLaw::RateIndependent(l) => l.damage(history),
        }
    }
}

/// Any law that can be assigned to an element set.
#[derive(Debug, Clone, PartialEq)]
pub enum Material {
    Bulk(BulkLaw),
    Cohesive(CohesiveLaw),
}
