//! Voigt notation `[xx, yy, xy]` with engineering shear (γ_xy = 2ε_xy).
use nalgebra::{Matrix3, Vector3};

/// Strain `[ε_xx, ε_yy, γ_xy]`.
pub type Strain = Vector3<f64>;
/// Stress `[σ_xx, σ_yy, σ_xy]`.
pub type Stress = Vector3<f64>;
/// Tangent `∂σ/∂ε` in Voigt form; only minor symmetry is assumed (it may be non-symmetric).
pub type Tangent = Matrix3<f64>;

/// 2D idealization of the out-of-plane direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plane {
    /// ε_zz = 0, σ_zz = ν(σ_xx + σ_yy) for isotropic laws.
    Strain,
    /// σ_zz = 0.
    Stress,
}

impl Plane {
    /// Parses the config spelling (`"strain"` or `"stress"`).
    pub fn from_name(name: &str) -> Option<Plane> {
        match name {
            "strain" => Some(Plane::Strain),
            "stress" => Some(Plane::Stress),
            _ => None,
        }
    }
}

/// Isotropic elastic tangent for Young's modulus `e` and Poisson's ratio `nu`.
pub fn isotropic_tangent(plane: Plane, e: f64, nu: f64) -> Tangent {
    match plane {
        Plane::Strain => {
            let f = e / ((1.0 + nu) * (1.0 - 2.0 * nu));
            Matrix3::new(f * (1.0 - nu), f * nu, 0.0, f * nu, f * (1.0 - nu), 0.0, 0.0, 0.0, e / (2.0 * (1.0 + nu)))
        }
        Plane::Stress => {
            let f = e / (1.0 - nu * nu);
            Matrix3::new(f, f * nu, 0.0, f * nu, f, 0.0, 0.0, 0.0, e / (2.0 * (1.0 + nu)))
        }
    }
}

/// In-plane bulk and shear moduli of the isotropic part of `c` (orthogonal projection on the
/// isotropic tensors): k = (C11 + C22 + C12 + C21)/4, μ = [(C11 + C22 − C12 − C21)/4 + C33]/2.
/// They are the reference's eqs. 4.10–4.11 evaluated on the response to the three strain modes:
/// σ_xx + σ_yy = 2k(ε_xx + ε_yy) under the volumetric mode and μ the mean of the two
/// deviatoric ratios (pure shear along the axes and at 45°).
pub fn isotropic_moduli(c: &Tangent) -> (f64, f64) {
    let k = 0.25 * (c[(0, 0)] + c[(1, 1)] + c[(0, 1)] + c[(1, 0)]);
    let mu = 0.5 * (0.25 * (c[(0, 0)] + c[(1, 1)] - c[(0, 1)] - c[(1, 0)]) + c[(2, 2)]);
    (k, mu)
}

/// The isotropic in-plane tangent of bulk modulus `k` and shear modulus `mu`:
/// C11 = C22 = k + μ, C12 = C21 = k − μ, C33 = μ. The same form holds in plane strain
/// (k = λ + μ) and plane stress (k = E/(2(1 − ν))), and it stays finite when damage drives k
/// or μ to zero, where (E, ν) are undefined.
pub fn isotropic_from_moduli(k: f64, mu: f64) -> Tangent {
    Matrix3::new(k + mu, k - mu, 0.0, k - mu, k + mu, 0.0, 0.0, 0.0, mu)
}

/// Out-of-plane stress of an isotropic material: ν(σ_xx + σ_yy) in plane strain, 0 in plane stress.
pub fn sigma_zz(plane: Plane, nu: f64, stress: &Stress) -> f64 {
    match plane {
        Plane::Strain => nu * (stress[0] + stress[1]),
        Plane::Stress => 0.0,
    }
}

/// Strain energy density increment `σ : Δε` in Voigt form (engineering shear makes it a plain dot product).
pub fn work(stress: &Stress, dstrain: &Strain) -> f64 {
    stress.dot(dstrain)
}
