//! A material-point pool that fails while committing (the staggered FE² scheme solves its RVEs
//! in `commit`) is a failed attempt of the step: Model::advance reverts it and cuts the step
//! back, exactly as for a Newton failure, and never commits half a step.
mod common;
use multifrac::dof::dof;
use multifrac::material::BulkResponse;
use multifrac::model::{CellRole, Model, ModelSpec, PointPool};
use multifrac::solver::{NewtonSettings, PoolError, SolverError};
use multifrac::voigt::{isotropic_tangent, Plane, Strain};

/// Linear elastic points whose commit fails while `failures_left > 0`; counts reverts and the
/// time steps it was committed with.
struct FlakyPool {
    failures_left: usize,
    reverts: usize,
    committed_dts: Vec<f64>,
    trial_dt: f64,
}

impl PointPool for FlakyPool {
    fn evaluate(&mut self, strains: &[Strain], dt: f64, out: &mut [BulkResponse]) -> Result<(), PoolError> {
        let c = isotropic_tangent(Plane::Strain, 100.0, 0.25);
        self.trial_dt = dt;
        for (e, o) in strains.iter().zip(out.iter_mut()) {
            *o = BulkResponse { stress: c * e, szz: 0.0, tangent: c };
        }
        Ok(())
    }
    fn commit(&mut self) -> Result<(), PoolError> {
        if self.failures_left > 0 {
            self.failures_left -= 1;
            return Err(PoolError::Rve { element: 1, source: SolverError::NotConverged { iterations: 3, residual: 1e-3 } });
        }
        self.committed_dts.push(self.trial_dt);
        Ok(())
    }
    fn revert(&mut self) {
        self.reverts += 1;
    }
}

fn stretched_block() -> Model {
    let mesh = common::rectangle(2, 2, 0.0, 0.0, 1.0, 1.0);
    let roles: Vec<CellRole> = (0..mesh.num_cells()).map(CellRole::External).collect();
    let (left, right) = (mesh.node_sets["Left"].clone(), mesh.node_sets["Right"].clone());
    let mut model = Model::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 1.0, bulk_laws: vec![], cohesive_laws: vec![], roles }, None).unwrap();
    for &n in &left {
        model.prescribe(dof(n, 0), 0.0);
        model.prescribe(dof(n, 1), 0.0);
    }
    for &n in &right {
        model.prescribe(dof(n, 0), 1e-3);
    }
    model
}

// Source: Model::advance (a commit failure is reverted and cut back). Setup: a 2 × 2 block of linked
// linear points stretched by 1e-3 in one step of Δt = 1; the pool's commit fails once.
// Expected: the step succeeds with one cut-back, the pool was reverted once and committed exactly
// twice with Δt = 0.5 each (the two halves), and the model time is 1. With two failures allowed but
// no cut-back, the step fails with the pool's message and the committed time stays 0.
// Exact comparisons: only halvings of 1.0 are involved.
#[test]
fn a_failed_commit_is_reverted_and_cut_back() {
    let mut model = stretched_block();
    let mut pool = FlakyPool { failures_left: 1, reverts: 0, committed_dts: vec![], trial_dt: 0.0 };
    let info = model.advance(1.0, &NewtonSettings::default(), Some(&mut pool)).unwrap();
    assert_eq!(info.cutbacks, 1);
    assert_eq!(pool.reverts, 1);
    assert_eq!(pool.committed_dts, vec![0.5, 0.5]);
    assert_eq!(model.time(), 1.0);

    let mut model = stretched_block();
    let mut pool = FlakyPool { failures_left: 2, reverts: 0, committed_dts: vec![], trial_dt: 0.0 };
    let settings = NewtonSettings { max_cutbacks: 0, ..NewtonSettings::default() };
    let err = model.advance(1.0, &settings, Some(&mut pool)).unwrap_err();
    // The pool's error comes back typed, naming the element.
    assert!(matches!(&err, SolverError::Point(p) if matches!(**p, PoolError::Rve { element: 1, .. })), "{err}");
    assert!(err.to_string().contains("RVE of element 1"), "{err}");
    assert_eq!(model.time(), 0.0);
    assert!(pool.committed_dts.is_empty());
}
