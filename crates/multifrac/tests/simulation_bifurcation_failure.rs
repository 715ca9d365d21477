//! A bifurcation check that cannot be evaluated ends the run with a typed error (issue #16): it
//! used to be logged and skipped, which left a point that could never be eliminated.
//!
//! Source of the expectation: the localization ratio min det Q / det Q₀ needs a strongly
//! elliptic initial tangent (bifurcation.rs, `InitialNotElliptic`); a zero initial tangent has
//! det Q₀ = 0 for every direction, so the first check (step 1) must fail, naming the element.
//! The step itself converges (the points are linear elastic), but its records end at the failed
//! check: the complete steps written so far (step 0) are kept, step 1 is in no file (a reader
//! never sees half a step, issue 34), and summary.json says "failed" with the error.
mod common;
use multifrac::bifurcation::{BifurcationError, LocalizationCheck};
use multifrac::dof::dof;
use multifrac::material::BulkResponse;
use multifrac::model::{CellRole, Model, ModelSpec, PointPool};
use multifrac::multiscale::{LinkedPool, PointInfo, PointState};
use multifrac::simulation::{Control, Dirichlet, RunError, RunSettings, Simulation};
use multifrac::solver::{NewtonSettings, PoolError};
use multifrac::voigt::{isotropic_tangent, Plane, Strain, Tangent};
use std::path::Path;

/// Linear elastic points that report a zero initial tangent.
struct DegenerateInitialPool {
    committed: Vec<BulkResponse>,
    trial: Vec<BulkResponse>,
}

impl PointPool for DegenerateInitialPool {
    fn evaluate(&mut self, strains: &[Strain], _dt: f64, out: &mut [BulkResponse]) -> Result<(), PoolError> {
        let c = isotropic_tangent(Plane::Strain, 100.0, 0.25);
        for ((e, o), t) in strains.iter().zip(out.iter_mut()).zip(self.trial.iter_mut()) {
            *o = BulkResponse { stress: c * e, szz: 0.0, tangent: c };
            *t = *o;
        }
        Ok(())
    }
    fn commit(&mut self) -> Result<(), PoolError> {
        self.committed.clone_from(&self.trial);
        Ok(())
    }
    fn revert(&mut self) {}
}

impl LinkedPool for DegenerateInitialPool {
    fn infos(&self) -> Vec<PointInfo> {
        self.committed.iter().enumerate().map(|(i, r)| PointInfo { cell: i, label: 100 + i as u64, localized: false, committed: *r, initial_tangent: Tangent::zeros() }).collect()
    }
    fn mark_localized(&mut self, _i: usize) {}
    fn write_rve_vtu(&mut self, _i: usize, _path: &Path) -> Result<(), PoolError> {
        Ok(())
    }
    fn save_states(&mut self) -> Result<Vec<PointState>, PoolError> {
        Ok(Vec::new())
    }
    fn restore_states(&mut self, _states: &[PointState]) -> Result<(), PoolError> {
        Ok(())
    }
}

#[test]
fn a_bifurcation_check_that_fails_ends_the_run_and_keeps_its_results() {
    let dir = std::env::temp_dir().join(format!("multifrac-bifurcation-failure-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mesh = common::rectangle(2, 2, 0.0, 0.0, 1.0, 1.0);
    let n = mesh.num_cells();
    let roles: Vec<CellRole> = (0..n).map(CellRole::External).collect();
    let (left, right) = (mesh.node_sets["Left"].clone(), mesh.node_sets["Right"].clone());
    let mut model = Model::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 1.0, bulk_laws: vec![], cohesive_laws: vec![], roles }, None).unwrap();
    for &node in &left {
        model.prescribe(dof(node, 1), 0.0);
    }
    let dirichlet =
        vec![Dirichlet { set: "Left".into(), nodes: left, component: 0, end_value: 0.0 }, Dirichlet { set: "Right".into(), nodes: right, component: 0, end_value: 1e-3 }];
    let forces_end = vec![0.0; 2 * model.mesh().nodes.len()];
    let zero = BulkResponse { stress: Strain::zeros(), szz: 0.0, tangent: Tangent::zeros() };
    let pool = DegenerateInitialPool { committed: vec![zero; n], trial: vec![zero; n] };
    let settings = RunSettings {
        end_time: 1.0,
        steps: 2,
        control: Control::Time,
        adaptive: None,
        newton: NewtonSettings::default(),
        localization: Some(LocalizationCheck::new(0.01).unwrap()),
        stop: Default::default(),
        out_dir: dir.clone(),
        vtk_every: 1000,
        watch: Vec::new(),
        checkpoint_every: None,
        resume: false,
        config_hash: 0,
    };
    let mut sim = Simulation { model, pool: Some(Box::new(pool)), dirichlet, forces_end, load_measure: None, settings };
    let err = sim.run(&mut |_| {}).unwrap_err();
    assert!(matches!(err, RunError::Bifurcation { step: 1, element: 100, source: BifurcationError::InitialNotElliptic { .. } }), "{err}");
    assert!(err.to_string().contains("element 100"), "{err}");
    let rows = std::fs::read_to_string(dir.join("load_displacement.csv")).unwrap();
    assert_eq!(rows.lines().count(), 2, "header and step 0 expected:\n{rows}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "failed", "{summary}");
    assert_eq!(summary["steps_completed"], 0, "{summary}");
    assert!(summary["error"].as_str().unwrap().contains("element 100"), "{summary}");
}
