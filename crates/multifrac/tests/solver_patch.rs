//! Patch tests and equilibrium of the single-scale solver.
mod common;
use multifrac::dof::dof;
use multifrac::material::BulkLaw;
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::{isotropic_tangent, Plane, Strain, Tangent};

fn solve_affine(plane: Plane, law: BulkLaw, strain: Strain) -> (Model, Tangent) {
    let mut mesh = common::rectangle(6, 5, -1.0, 0.5, 3.0, 2.0);
    common::distort(&mut mesh, 0.4, 0.22, 7);
    let c = law.initial_tangent(plane);
    let roles = vec![CellRole::Bulk(0); mesh.num_cells()];
    let boundary: Vec<usize> = ["Left", "Right", "Bottom", "Top"].iter().flat_map(|s| mesh.node_sets[*s].clone()).collect();
    let nodes = mesh.nodes.clone();
    let mut model = Model::new(ModelSpec { mesh, plane, thickness: 0.7, bulk_laws: vec![law], cohesive_laws: vec![], roles }, None).unwrap();
    for n in boundary {
        let [x, y] = nodes[n];
        model.prescribe(dof(n, 0), strain[0] * x + 0.5 * strain[2] * y);
        model.prescribe(dof(n, 1), 0.5 * strain[2] * x + strain[1] * y);
    }
    let info = model.advance(1.0, &NewtonSettings::default(), None).unwrap();
    assert!(info.iterations <= 2, "linear problem took {} iterations", info.iterations);
    (model, c)
}

/// Patch test (Irons): an affine displacement u = ε·x on the boundary of a distorted mesh must
/// be reproduced exactly inside by CST elements, which represent constant strain exactly.
/// Expected: every element strain = ε, stress = C ε. Tolerance 1e-12 relative: only round-off
/// of a well-conditioned 60-DOF solve.
#[test]
fn patch_test_plane_strain_stress_and_anisotropic() {
    let eps = Strain::new(1.3e-3, -0.4e-3, 0.9e-3);
    let aniso = Tangent::new(9000.0, 2500.0, 400.0, 2500.0, 6000.0, -300.0, 400.0, -300.0, 2000.0);
    for (plane, law) in
        [(Plane::Strain, BulkLaw::elastic(5000.0, 0.3).unwrap()), (Plane::Stress, BulkLaw::elastic(5000.0, 0.3).unwrap()), (Plane::Strain, BulkLaw::anisotropic(aniso).unwrap())]
    {
        let (model, c) = solve_affine(plane, law, eps);
        let sigma = c * eps;
        for out in model.outputs() {
            assert!((out.strain - eps).norm() <= 1e-12 * eps.norm(), "{plane:?}: strain {:?}", out.strain);
            assert!((out.stress - sigma).norm() <= 1e-12 * sigma.norm(), "{plane:?}: stress {:?}", out.stress);
        }
        if let (Plane::Strain, BulkLaw::Elastic { nu, .. }) = (plane, &model.bulk_laws()[0]) {
            let szz = nu * (sigma[0] + sigma[1]);
            assert!(model.outputs().iter().all(|o| (o.szz - szz).abs() < 1e-9 * sigma.norm()));
        }
    }
}

/// Plane stress vs plane strain switch: the in-plane stiffness must follow the closed forms
/// E/(1−ν²)[[1,ν,0],[ν,1,0],[0,0,(1−ν)/2]] and E/((1+ν)(1−2ν))[[1−ν,ν,0],…].
#[test]
fn plane_switch_matches_closed_forms() {
    let (e, nu) = (200.0, 0.25);
    let ps = isotropic_tangent(Plane::Stress, e, nu);
    let pe = isotropic_tangent(Plane::Strain, e, nu);
    assert!((ps[(0, 0)] - e / (1.0 - nu * nu)).abs() < 1e-12);
    assert!((ps[(0, 1)] - e * nu / (1.0 - nu * nu)).abs() < 1e-12);
    assert!((pe[(0, 0)] - e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu))).abs() < 1e-12);
    assert!((pe[(2, 2)] - e / (2.0 * (1.0 + nu))).abs() < 1e-12);
    assert!((ps[(2, 2)] - pe[(2, 2)]).abs() < 1e-12);
}
