//! Newton's assemblies build and scatter their element matrices only when the matrix is used
//! (model::Model::set_lazy_tangent): these tests check that this changes the work and nothing
//! else — every converged state, tangent, residual history and count is the one of the eager
//! assembly, bit for bit — and that the residual's force floor, which needs the matrix's
//! diagonal, is the assembled one where it decides convergence.
mod common_rve;
use common_rve::{damaging_definition, max_damage, periodic_damaging_definition};
use multifrac::dof::dof;
use multifrac::homogenize::{BoundaryCondition, Rve};
use multifrac::material::{CohesiveLaw, RateIndependent, Softening};
use multifrac::mesh::{Cell, Mesh};
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::{Plane, Strain};

/// A mixed, damaging strain path, step k.
fn path(k: usize) -> Strain {
    Strain::new(1e-3 * k as f64, -0.3e-3 * k as f64, 0.5e-3 * k as f64)
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Everything an evaluation leaves behind, as bits: response, trial displacements and history,
/// Newton's residual history, iterations and factorizations.
fn fingerprint(rve: &Rve, response: &multifrac::material::BulkResponse) -> Vec<Vec<u64>> {
    let r: Vec<f64> = response.stress.iter().chain(response.tangent.iter()).copied().chain([response.szz]).collect();
    let m = rve.model();
    let c = rve.last_cost().counts;
    vec![bits(&r), bits(m.u()), bits(m.history().trial_values()), bits(m.newton_residuals()), vec![c.newton_iterations as u64, c.factorizations as u64]]
}

// Source: the lazy assembly only moves when the element matrices are built and added into the
// global matrix (at first use instead of at every assembly), from the same material tangents by
// the same operations and in the same order, and builds the matrix for the force floor wherever
// a bound on its diagonal cannot show the floor below the forces; it never changes a value
// Newton computes. So with factor reuse on (as the FE² pool runs) the eager and the lazy RVE
// must agree exactly. Independent of the implementation: the eager run is the assembly as it was
// before (`set_lazy_tangent(false)`), and equality is of bits.
// Setup: the damaging cell under affine, periodic (with border seams) and minimal BC, each as
// two RVEs (lazy, eager) along the same 10-step path with the default Newton settings, committed
// after each step; interface damage must reach 0.2 or more, so steps soften and the reused
// iterations are both kept and undone.
// Expected: at every step the stress, szz, tangent, trial displacements, trial history, residual
// history, iteration and factorization counts bit-identical. And the lazy run did defer: on the
// periodic cell (whose condensation needs only the tie products and the last factors) the
// converged matrix stays unbuilt — `Model::tangent` is None after some step — while the eager
// run always has it; otherwise the equality would say nothing.
#[test]
fn the_lazy_tangent_changes_the_work_not_a_bit_of_the_results() {
    for (name, def) in [
        ("affine", damaging_definition()),
        ("periodic", periodic_damaging_definition()),
        ("minimal", damaging_definition().with_boundary_condition(BoundaryCondition::Minimal).unwrap()),
    ] {
        let (mut lazy, mut eager) = (def.instantiate(), def.instantiate());
        eager.set_lazy_tangent(false);
        let mut deferred = 0;
        for k in 1..=10 {
            let a = lazy.evaluate(&path(k), 0.1).unwrap();
            let b = eager.evaluate(&path(k), 0.1).unwrap();
            assert_eq!(fingerprint(&lazy, &a), fingerprint(&eager, &b), "{name}, step {k}");
            assert!(eager.model().tangent().is_some(), "{name}, step {k}: the eager assembly always holds its matrix");
            deferred += usize::from(lazy.model().tangent().is_none());
            lazy.commit(&path(k));
            eager.commit(&path(k));
        }
        let damage = max_damage(&lazy);
        assert!(damage >= 0.2, "{name}: interface damage {damage}, the path should soften the cell");
        if name == "periodic" {
            assert!(deferred > 0, "periodic: the converged matrix was scattered at every step, nothing was deferred");
        }
    }
}

/// Two unit squares (two CSTs each) joined along x = 1 by one cohesive element (normal +x).
fn two_blocks() -> Mesh {
    Mesh {
        nodes: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0]],
        node_labels: (1..=8).collect(),
        cells: vec![Cell::Tri3([0, 1, 2]), Cell::Tri3([0, 2, 3]), Cell::Tri3([4, 5, 6]), Cell::Tri3([4, 6, 7]), Cell::Cohesive4([2, 1, 4, 7])],
        cell_labels: (1..=5).collect(),
        ..Default::default()
    }
}

// Source: Model::residual measures the residual against max(|f_ext|, |f_int|, floor) with
// floor = 1e-6 × mean |K_ii| (free DOFs) × |u|; where the body carries no force the floor decides
// when Newton stops, so a lazy assembly must give it the diagonal of the matrix it did not
// scatter. Setup: two blocks joined by a bilinear interface (δ_final = 2G/σ = 0.05); step 1 pulls
// the right block (all its nodes prescribed) 0.2 along x, separating the interface completely;
// step 2 frees three of its nodes and pulls the fourth 0.1 further, so the block follows as a rigid
// body and carries no force. Solved lazy and eager with a tolerance of 1e-10.
// Expected: the setup is floor-dominated — at the converged state of step 2,
// 1e-6 × diagonal scale × |u| (the scale from the eager matrix, Pattern::diagonal_scale)
// exceeds |f_int| — and both runs have bit-identical residual histories and displacements: a
// floor from a wrong or missing diagonal would move every relative residual of step 2.
#[test]
fn the_force_floor_of_a_separated_body_is_the_assembled_one() {
    let law = CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Bilinear, 2.0, 0.05, 500.0, 1.0, 800.0).unwrap());
    let run = |lazy: bool| -> (Vec<u64>, Vec<u64>, Model) {
        let roles = vec![CellRole::Bulk(0), CellRole::Bulk(0), CellRole::Bulk(0), CellRole::Bulk(0), CellRole::Cohesive(0)];
        let spec = ModelSpec {
            mesh: two_blocks(),
            plane: Plane::Strain,
            thickness: 0.5,
            bulk_laws: vec![multifrac::material::BulkLaw::elastic(1.0e5, 0.25).unwrap()],
            cohesive_laws: vec![law.clone()],
            roles,
        };
        let mut m = Model::new(spec, None).unwrap();
        m.set_lazy_tangent(lazy);
        let settings = NewtonSettings { max_iterations: 30, residual_tol: 1e-10, max_cutbacks: 4 };
        for n in 0..8 {
            m.prescribe(dof(n, 0), if n >= 4 { 0.2 } else { 0.0 });
            m.prescribe(dof(n, 1), 0.0);
        }
        m.advance(1.0, &settings, None).unwrap();
        for n in [4, 6, 7] {
            m.release(dof(n, 0));
            m.release(dof(n, 1));
        }
        m.prescribe(dof(5, 0), 0.3);
        m.advance(1.0, &settings, None).unwrap();
        (bits(m.newton_residuals()), bits(m.u()), m)
    };
    let (res_lazy, u_lazy, _) = run(true);
    let (res_eager, u_eager, mut m) = run(false);
    assert!(res_eager.len() >= 2, "step 2 should iterate: residuals {:?}", res_eager.iter().map(|b| f64::from_bits(*b)).collect::<Vec<_>>());
    m.assemble(1.0, &mut None).unwrap();
    let scale = m.pattern().diagonal_scale(m.tangent().unwrap(), m.constraints());
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (floor, f_int) = (1e-6 * scale * norm(m.u()), norm(m.f_int()));
    assert!(floor > f_int, "the separated block should carry less force ({f_int:e}) than the floor ({floor:e})");
    assert_eq!(res_lazy, res_eager, "residual histories");
    assert_eq!(u_lazy, u_eager, "displacements");
}
