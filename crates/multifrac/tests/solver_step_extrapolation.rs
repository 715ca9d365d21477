//! Step extrapolation (`Model::set_step_extrapolation`): each step of `Model::advance` starts
//! from the committed state moved by the last step's increment scaled to the new step length.
//!
//! Exactness property checked: for a linear elastic body under proportional loading (prescribed
//! displacements and forces both ∝ t) the solution is u(t) = t·u(1), so the extrapolated start
//! of every step after the first *is* the solution up to round-off, whatever the step lengths:
//! Newton takes 0 iterations there (relative residual ~1e-15 against the 1e-8 tolerance),
//! against 1 from the committed state. The converged states with and without extrapolation
//! must agree to round-off (1e-12 relative: a linear solve's error for this well-conditioned
//! 160-DOF strip is ~1e-14), and a state saved and restored carries the increment, so the
//! restored model takes the same start (0 iterations, bit-identical displacements). The
//! sub-steps of a step that failed from the extrapolated start start from committed states.
mod common;
use multifrac::dof::dof;
use multifrac::material::BulkLaw;
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::Plane;

/// Unequal step lengths, so that the scaling by Δt/Δt_prev is exercised.
const STEPS: [f64; 4] = [0.1, 0.25, 0.05, 0.4];

/// Elastic strip clamped on the left, the right edge pulled by a prescribed u_x and a vertical
/// force at its top corner, both at fraction `t` of their end values.
fn strip(extrapolate: bool) -> Model {
    let mesh = common::rectangle(8, 4, 0.0, 0.0, 4.0, 1.0);
    let roles = vec![CellRole::Bulk(0); mesh.num_cells()];
    let mut model =
        Model::new(ModelSpec { mesh, plane: Plane::Stress, thickness: 1.0, bulk_laws: vec![BulkLaw::elastic(1000.0, 0.3).unwrap()], cohesive_laws: vec![], roles }, None).unwrap();
    model.set_step_extrapolation(extrapolate);
    model
}

fn load(model: &mut Model, t: f64) {
    let (left, right) = (model.mesh().node_sets["Left"].clone(), model.mesh().node_sets["Right"].clone());
    for &n in &left {
        model.prescribe(dof(n, 0), 0.0);
        model.prescribe(dof(n, 1), 0.0);
    }
    for &n in &right {
        model.prescribe(dof(n, 0), 0.02 * t);
    }
    let top = *right.iter().max_by(|a, b| model.mesh().nodes[**a][1].total_cmp(&model.mesh().nodes[**b][1])).unwrap();
    let mut f = vec![0.0; model.num_dofs()];
    f[dof(top, 1)] = 5.0 * t;
    model.set_external_forces(&f);
}

/// Runs `STEPS` from `model`'s current time on; returns each step's Newton iterations.
fn run(model: &mut Model, steps: &[f64]) -> Vec<usize> {
    let mut t = model.time();
    steps
        .iter()
        .map(|&dt| {
            t += dt;
            load(model, t);
            model.advance(dt, &NewtonSettings::default(), None).unwrap().iterations
        })
        .collect()
}

fn max_rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / scale
}

#[test]
fn a_linear_proportional_run_needs_no_iteration_after_its_first_step() {
    let (mut plain, mut extrapolated) = (strip(false), strip(true));
    assert_eq!(run(&mut plain, &STEPS), vec![1, 1, 1, 1]);
    assert_eq!(run(&mut extrapolated, &STEPS), vec![1, 0, 0, 0]);
    let d = max_rel_diff(plain.u(), extrapolated.u());
    assert!(d < 1e-12, "extrapolated and plain runs differ by {d:e}");
    assert!(plain.previous_step().is_none(), "the increment is only kept with extrapolation on");
    let prev = extrapolated.previous_step().expect("the last step's increment");
    assert_eq!(prev.dt, 0.4);
}

#[test]
fn a_restored_state_starts_its_next_step_from_the_saved_increment() {
    let mut uninterrupted = strip(true);
    run(&mut uninterrupted, &STEPS[..2]);
    let saved = uninterrupted.save_state();
    assert_eq!(saved.previous_dt, 0.25);
    let mut restored = strip(true);
    assert!(restored.restore_saved_state(&saved));
    assert_eq!(run(&mut uninterrupted, &STEPS[2..]), vec![0, 0]);
    assert_eq!(run(&mut restored, &STEPS[2..]), vec![0, 0]);
    assert_eq!(uninterrupted.u(), restored.u(), "restored run differs from the uninterrupted one");

    // A model with extrapolation off keeps no increment, even from a state that has one.
    let mut plain = strip(false);
    assert!(plain.restore_saved_state(&saved));
    assert!(plain.previous_step().is_none());

    // Without the saved increment the restored model starts from its committed state.
    let mut forgotten = strip(true);
    assert!(forgotten.restore_saved_state(&multifrac::model::ModelState { previous_du: Vec::new(), previous_dt: 0.0, ..saved }));
    assert_eq!(run(&mut forgotten, &STEPS[2..3]), vec![1]);
}

/// Source: `Model::advance`'s rule that after a failed attempt the cut-back sub-steps start
/// from committed states. Setup: after a loading step, a hold step (loads unchanged) with Newton
/// allowed no iteration (`max_iterations = 0`), so an attempt converges only if its start
/// already is the solution. Expected: the extrapolated start (the loading increment once more)
/// fails; the two half steps start from the committed state, which solves the hold step
/// (linear elastic, nothing changes): 0 iterations, 1 cut-back, 2 sub-steps, displacements
/// exactly the committed ones. Were the sub-steps extrapolated too, each would fail again and
/// the step would end in an error after `max_cutbacks` halvings.
#[test]
fn the_sub_steps_of_a_failed_extrapolated_step_start_from_committed_states() {
    let mut model = strip(true);
    run(&mut model, &STEPS[..1]);
    let committed = model.u().to_vec();
    let no_iteration = NewtonSettings { max_iterations: 0, ..NewtonSettings::default() };
    let info = model.advance(0.2, &no_iteration, None).expect("the committed start solves the hold step");
    assert_eq!((info.iterations, info.cutbacks, info.substeps), (0, 1, 2));
    assert_eq!(model.u(), &committed[..]);
}
