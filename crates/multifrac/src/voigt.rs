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
