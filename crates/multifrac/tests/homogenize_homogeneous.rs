//! A homogeneous RVE must return its own material: homogenized stress and tangent.
mod common;
mod common_rve;
use common_rve::rel_diff;
use multifrac::homogenize::{RveDefinition, TangentMethod};
use multifrac::material::BulkLaw;
use multifrac::model::{CellRole, ModelSpec};
use multifrac::voigt::{isotropic_tangent, Plane, Strain, Tangent};

/// Source: affine BC u = ε̄·x (dissertation eq. 3.2) on a homogeneous body has the exact
/// solution u = ε̄·x everywhere (constant stress is in equilibrium), which CST elements contain;
/// so σ̄ = C ε̄ and C* = C exactly, on any mesh.
/// Setup: distorted 7×6 mesh of [−0.3, 1.9] × [0.1, 1.6] (off-centre, so the origin handling is
/// exercised), thickness 0.8; plane strain and plane stress (E = 3000, ν = 0.27) and a
/// non-symmetric anisotropic C (positive definite symmetric part), ε̄ with all three components.
/// Expected: C* (condensation and probing) = C, volume-average σ̄ = boundary-reaction σ̄ = C ε̄.
/// Tolerance 1e-10 relative to |C|: the linear solve of ~100 DOFs is exact up to round-off
/// (~1e-14); probing divides the stress round-off by h/|ε̄| = 1e-4, still far below 1e-10.
#[test]
fn homogeneous_rve_returns_the_input_material() {
    let mut mesh = common::rectangle(7, 6, -0.3, 0.1, 2.2, 1.5);
    common::distort(&mut mesh, 0.25, 0.22, 11);
    let aniso = Tangent::new(9000.0, 2500.0, 400.0, 2100.0, 6000.0, -300.0, 650.0, -150.0, 2000.0);
    let cases = [
        (Plane::Strain, BulkLaw::elastic(3000.0, 0.27).unwrap(), isotropic_tangent(Plane::Strain, 3000.0, 0.27)),
        (Plane::Stress, BulkLaw::elastic(3000.0, 0.27).unwrap(), isotropic_tangent(Plane::Stress, 3000.0, 0.27)),
        (Plane::Strain, BulkLaw::anisotropic(aniso).unwrap(), aniso),
    ];
    let strain = Strain::new(1.2e-3, -0.7e-3, 0.9e-3);
    for (plane, law, c) in cases {
        let roles = vec![CellRole::Bulk(0); mesh.num_cells()];
        let def = RveDefinition::new(ModelSpec { mesh: mesh.clone(), plane, thickness: 0.8, bulk_laws: vec![law], cohesive_laws: vec![], roles }).unwrap();
        assert!((def.area() - 2.2 * 1.5).abs() < 1e-12, "area {}", def.area());
        let mut rve = def.instantiate();
        let r = rve.evaluate(&strain, 1.0).unwrap();
        let expected = c * strain;
        let (vol, bnd) = (rve.volume_average_stress(), rve.boundary_stress());
        let scale = expected.norm();
        assert!((vol - expected).norm() <= 1e-10 * scale, "{plane:?}: volume average {vol} vs {expected}");
        assert!((bnd - expected).norm() <= 1e-10 * scale, "{plane:?}: boundary {bnd} vs {expected}");
        assert!((vol - bnd).norm() <= 1e-10 * scale, "{plane:?}: volume {vol} vs boundary {bnd}");
        assert!((r.stress - expected).norm() <= 1e-10 * scale);
        assert!(rel_diff(&r.tangent, &c) <= 1e-10, "{plane:?}: condensed C* {} vs C {c}", r.tangent);
        rve.set_tangent_method(TangentMethod::Probing { size: TangentMethod::DEFAULT_PROBE });
        let p = rve.evaluate(&strain, 1.0).unwrap();
        assert!(rel_diff(&p.tangent, &c) <= 1e-10, "{plane:?}: probed C* {} vs C {c}", p.tangent);
    }
}
