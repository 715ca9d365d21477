//! RVE states through the checkpoint file: a pool restored from the decoded file iterates bit
//! for bit as the uninterrupted one, and states that do not fit the pool are typed errors
//! naming the element and the part that does not fit.
mod common_rve;
use common_rve::damaging_definition;
use multifrac::checkpoint::Checkpoint;
use multifrac::homogenize::{RveDefinition, TangentMethod};
use multifrac::material::BulkResponse;
use multifrac::model::{ModelState, PointPool};
use multifrac::multiscale::{Coupling, LinkedPool, PointState, RvePool};
use multifrac::solver::{NewtonSettings, PoolError, SavedPart};
use multifrac::voigt::{Strain, Stress};
use std::sync::Arc;

/// The inclusion cell with a damaging Allen–Searcy interface (common_rve).
fn definition() -> Arc<RveDefinition> {
    Arc::new(damaging_definition())
}

/// A one-point pool (macro element 7) of the cell.
fn pool(def: &Arc<RveDefinition>) -> RvePool {
    RvePool::new(vec![(0, 7, def.clone())], Coupling::Nested, TangentMethod::Condensation, NewtonSettings::default(), 0.1).unwrap()
}

/// Step `k` of a mixed strain path: the bits of the committed response.
fn step(pool: &mut RvePool, k: usize) -> Vec<u64> {
    let e = Strain::new(1e-3 * k as f64, -0.3e-3 * k as f64, 0.5e-3 * k as f64);
    let mut out = [BulkResponse { stress: Stress::zeros(), szz: 0.0, tangent: Default::default() }];
    pool.evaluate(&[e], 0.1, &mut out).unwrap();
    pool.commit().unwrap();
    out[0].stress.iter().chain(out[0].tangent.iter()).chain([&out[0].szz]).map(|v| v.to_bits()).collect()
}

fn saved(states: Vec<PointState>) -> Checkpoint {
    Checkpoint {
        config_hash: 1,
        step: 4,
        model: ModelState { u: vec![], history: vec![], active: vec![], fixed: vec![], target: vec![], f_ext: vec![], time: 0.4, previous_du: vec![], previous_dt: 0.0 },
        dirichlet_nodes: vec![],
        points: Some(states),
        peak_load: 0.0,
        eliminated: vec![],
        first_localization_step: None,
        iterations: vec![],
        cutbacks: 0,
        messages: vec![],
        csv_lengths: vec![],
        rve_series: vec![],
    }
}

// Source: the checkpoint contract (a restarted run equals the uninterrupted one bit for bit):
// the file must carry every part of the state the next solve depends on (displacements,
// history, predictor, the held factors' matrix, the LU choice).
// Setup: a pool stepped 4 times, its states written to a checkpoint file and read back into a
// fresh pool; both stepped 3 more times.
// Expected: the decoded states equal the saved ones, and every later response bit-identical.
#[test]
fn a_pool_restored_from_the_file_iterates_bit_for_bit() {
    let def = definition();
    let mut original = pool(&def);
    for k in 1..=4 {
        step(&mut original, k);
    }
    let states = original.save_states().unwrap();
    assert!(states[0].factored.is_some() && states[0].linearization.is_some(), "the state carries factors and a predictor");
    let path = std::env::temp_dir().join(format!("multifrac_checkpoint_codec_restore_{}.bin", std::process::id()));
    saved(states.clone()).write(&path).unwrap();
    let back = Checkpoint::read(&path, 1).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(back.points.as_ref(), Some(&states));
    let mut restored = pool(&def);
    restored.restore_states(back.points.as_ref().unwrap()).unwrap();
    for k in 5..=7 {
        assert_eq!(step(&mut restored, k), step(&mut original, k), "step {k}");
    }
}

// Source: the pool's contract (states that do not fit are refused with the element and the
// part named, never a panic). Setup: the states of a stepped one-point pool (a) twice,
// (b) with one displacement dropped, (c) with one value of the held factors' matrix dropped.
// Expected: (a) a count error 2 for 1, (b) element 7's state, (c) element 7's factored matrix.
#[test]
fn states_that_do_not_fit_are_typed_errors() {
    let def = definition();
    let mut p = pool(&def);
    step(&mut p, 1);
    let states = p.save_states().unwrap();

    let err = pool(&def).restore_states(&[states[0].clone(), states[0].clone()]).unwrap_err();
    assert!(matches!(err, PoolError::StateCount { saved: 2, linked: 1 }), "{err}");
    assert_eq!(err.to_string(), "2 saved points for 1 linked points");

    let mut short = states[0].clone();
    short.u.pop();
    let err = pool(&def).restore_states(&[short]).unwrap_err();
    assert!(matches!(err, PoolError::State { element: 7, part: SavedPart::Fields }), "{err}");
    assert_eq!(err.to_string(), "the saved RVE state of element 7 does not fit its mesh");

    let mut factors = states[0].clone();
    factors.factored.as_mut().unwrap().pop();
    let err = pool(&def).restore_states(&[factors]).unwrap_err();
    assert!(matches!(err, PoolError::State { element: 7, part: SavedPart::Factors }), "{err}");
    assert_eq!(err.to_string(), "the saved RVE factored matrix of element 7 does not fit its mesh");
}
