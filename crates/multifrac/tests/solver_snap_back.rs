//! Newton through a snap-back: where the tangent is indefinite along the Newton direction, the
//! solve takes a shifted (Levenberg–Marquardt) descent direction of the incremental energy
//! (`model::newton`, `Model::shifted_descent`) instead of halving a step that cannot lower it.
use multifrac::dof::dof;
use multifrac::material::{BulkLaw, CohesiveLaw, RateIndependent, Softening};
use multifrac::mesh::{Cell, Mesh};
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::Plane;

/// Bar half length, bulk modulus and the bilinear interface (δ₀ = σ_c/K0 = 1e-3,
/// δ_f = 2G_c/σ_c = 0.02).
const HALF: f64 = 5.0;
const E: f64 = 100.0;
const SIGMA_C: f64 = 1.0;
const G_C: f64 = 0.01;
const K0: f64 = 1000.0;

/// Two blocks `[0, HALF] × [0, 1]` and `[HALF, 2·HALF] × [0, 1]` (two CSTs each) joined at
/// x = HALF by one cohesive element (normal +x).
fn bar() -> Model {
    let h = HALF;
    let mesh = Mesh {
        nodes: vec![[0.0, 0.0], [h, 0.0], [h, 1.0], [0.0, 1.0], [h, 0.0], [2.0 * h, 0.0], [2.0 * h, 1.0], [h, 1.0]],
        node_labels: (1..=8).collect(),
        cells: vec![Cell::Tri3([0, 1, 2]), Cell::Tri3([0, 2, 3]), Cell::Tri3([4, 5, 6]), Cell::Tri3([4, 6, 7]), Cell::Cohesive4([2, 1, 4, 7])],
        cell_labels: (1..=5).collect(),
        ..Default::default()
    };
    let law = RateIndependent::new(Softening::Bilinear, SIGMA_C, G_C, K0, 1.0, K0).unwrap();
    let roles = vec![CellRole::Bulk(0), CellRole::Bulk(0), CellRole::Bulk(0), CellRole::Bulk(0), CellRole::Cohesive(0)];
    let spec =
        ModelSpec { mesh, plane: Plane::Stress, thickness: 1.0, bulk_laws: vec![BulkLaw::elastic(E, 0.0).unwrap()], cohesive_laws: vec![CohesiveLaw::RateIndependent(law)], roles };
    let mut m = Model::new(spec, None).unwrap();
    for n in [0, 3] {
        m.prescribe(dof(n, 0), 0.0);
    }
    m.prescribe(dof(0, 1), 0.0);
    m.prescribe(dof(5, 1), 0.0);
    m
}

/// Pulls the right end to `u` in one step without cut-backs.
fn pull(m: &mut Model, u: f64) -> Result<(), multifrac::solver::SolverError> {
    for n in [5, 6] {
        m.prescribe(dof(n, 0), u);
    }
    let settings = NewtonSettings { max_iterations: 50, residual_tol: 1e-10, max_cutbacks: 0 };
    m.advance(1.0, &settings, None).map(|_| ())
}

// Source: the 1D bar with a softening interface (Bažant & Cedolin, Stability of Structures, §12.1;
// Crisfield vol. 1 §9.5): end displacement u = σ·L/E + δ(σ). On the linear softening branch
// δ = δ_f − (δ_f − δ₀)σ/σ_c, so du/dσ = L/E − (δ_f − δ₀)/σ_c, positive here (0.1 − 0.019): the
// response snaps back, and for u above the peak's u_p = σ_c·L/E + δ₀ = 0.101 the only equilibrium is
// the separated bar, σ = 0 and opening δ = u (u > δ_f). Setup: plane stress, ν = 0 (the CSTs hold the
// uniform uniaxial field exactly), the right end pulled to 0.1 (elastic, σ = u/(L/E + 1/K0) = 0.990),
// then to 0.11 in one step; no cut-back.
// Expected: the second step converges to the separated bar: damage 1, the end reaction below 1e-6 of
// σ_c (the tolerance 1e-10 is relative to the forces of the separated state, at most a few σ_c), the
// opening 0.11 to 1e-9 (the unloaded bulk carries no strain). Halving the indefinite Newton step on
// |R| — the solve before the shifted direction — stalls here: the energy has no minimum near the
// start, only the separated one a hundred times δ₀ away.
#[test]
fn newton_follows_a_snap_back_to_the_separated_bar() {
    let mut m = bar();
    pull(&mut m, 0.1).unwrap();
    let sigma = m.reaction(&[dof(5, 0), dof(6, 0)]);
    let elastic = 0.1 / (2.0 * HALF / E + 1.0 / K0);
    assert!((sigma - elastic).abs() < 1e-8 * elastic, "elastic step: reaction {sigma}, expected {elastic}");

    pull(&mut m, 0.11).expect("the step past the snap-back converges");
    let reaction = m.reaction(&[dof(5, 0), dof(6, 0)]);
    assert!(reaction.abs() < 1e-6 * SIGMA_C, "separated bar carries {reaction}");
    let damage = m.outputs().iter().map(|o| o.damage).fold(0.0, f64::max);
    assert_eq!(damage, 1.0, "interface damage");
    let u = m.u();
    for (left, right) in [(1, 4), (2, 7)] {
        let opening = u[dof(right, 0)] - u[dof(left, 0)];
        assert!((opening - 0.11).abs() < 1e-9, "opening {opening}, expected 0.11");
    }
}
