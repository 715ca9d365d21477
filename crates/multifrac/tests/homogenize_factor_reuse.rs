//! Modified-Newton first iteration of the RVE solves (model::Model::set_reuse_factors): each
//! solve starts on the factors the RVE holds from its previous solve instead of factorizing the
//! start's tangent. These tests check that the reuse changes the cost and not the solution, that
//! the cost identity it implies holds, and that a saved and restored RVE (checkpoint, MPI move)
//! iterates bit for bit as the uninterrupted one.
mod common_rve;
use common_rve::{damaging_definition, max_damage};
use multifrac::homogenize::{RveDefinition, TangentMethod};
use multifrac::material::BulkResponse;
use multifrac::model::PointPool;
use multifrac::multiscale::{Coupling, LinkedPool, RvePool};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::{Strain, Stress};
use std::sync::Arc;

/// A mixed strain path, step k.
fn path(k: usize) -> Strain {
    Strain::new(1e-3 * k as f64, -0.3e-3 * k as f64, 0.5e-3 * k as f64)
}

// Source: the residual decides convergence, not the iteration matrix (any matrix that lowers the
// residual leads to the same converged state of the step), and the algorithm of
// Model::newton with reuse: the first iteration of every solve after the first factorizes
// nothing when its start residual exceeds 1e-3 (model::newton::REUSE_ABOVE), each later
// iteration factorizes once unless it runs on those factors corrected by a rank update
// (model::rank_update, counted in `rank_updates`), and the condensation factorizes the converged
// tangent when no iteration of the solve factorized. So such a solve of n ≥ 1 iterations, u of
// them updated, costs max(n − 1 − u, 1) factorizations; a solve from a smaller start iterates
// in full, max(n − u, 1) (n = 0: one, the condensation's).
// Setup: two copies of the damaging cell along the same 10-step path, reuse on and off,
// tolerance 1e-12 (tight, so both converged states are within round-off of the step's
// solution); interface damage reaches 0.2–0.95.
// Expected: the same homogenized stress at every step to 1e-8 relative (as in
// homogenize_predictor.rs: both converged to 1e-12 of the force scale, 1e-8 leaves room for the
// conditioning of a softening cell); the factorization count of every step with reuse as above;
// fewer factorizations in all with reuse.
#[test]
fn reused_factors_change_the_cost_not_the_solution() {
    let def = damaging_definition();
    let (mut with, mut without) = (def.instantiate(), def.instantiate());
    without.set_reuse_factors(false);
    let tight = NewtonSettings { max_iterations: 40, residual_tol: 1e-12, max_cutbacks: 8 };
    with.set_newton(tight);
    without.set_newton(tight);
    let (mut facts_with, mut facts_without, mut reused_steps) = (0, 0, 0);
    for k in 1..=10 {
        let a: Stress = with.evaluate(&path(k), 0.1).unwrap().stress;
        let b: Stress = without.evaluate(&path(k), 0.1).unwrap().stress;
        assert!((a - b).norm() <= 1e-8 * b.norm(), "step {k}: {a:?} vs {b:?}");
        let c = with.last_cost().counts;
        if k > 1 && with.last_continuation_solves() == 0 {
            let start = with.model().newton_residuals()[0];
            let full = c.newton_iterations - c.rank_updates - usize::from(start > 1e-3);
            let expected = full.max(1);
            assert_eq!(c.factorizations, expected, "step {k}: start residual {start:e}, {c:?}");
            reused_steps += usize::from(start > 1e-3);
        }
        facts_with += c.factorizations;
        facts_without += without.last_cost().counts.factorizations;
        with.commit(&path(k));
        without.commit(&path(k));
    }
    let damage = max_damage(&with);
    assert!(damage > 0.2 && damage < 0.95, "interface damage {damage}: the path should soften without separating");
    assert!(reused_steps > 0, "some steps should start above the reuse threshold");
    assert!(facts_with < facts_without, "factorizations with reuse {facts_with}, without {facts_without}");
}

/// A one-point pool of the damaging cell (condensed tangent, nested coupling).
fn pool(def: &Arc<RveDefinition>) -> RvePool {
    RvePool::new(vec![(0, 7, def.clone())], Coupling::Nested, TangentMethod::Condensation, NewtonSettings::default(), 0.1).unwrap()
}

fn step(pool: &mut RvePool, k: usize) -> BulkResponse {
    let mut out = [BulkResponse { stress: Stress::zeros(), szz: 0.0, tangent: Default::default() }];
    pool.evaluate(&[path(k)], 0.1, &mut out).unwrap();
    pool.commit().unwrap();
    out[0]
}

fn bits(r: &BulkResponse) -> Vec<u64> {
    r.stress.iter().chain(r.tangent.iter()).chain([r.szz].iter()).map(|v| v.to_bits()).collect()
}

// Source: determinism — a restarted or moved RVE must produce the bits of the uninterrupted one
// (the checkpoint and MPI contracts, docs/cluster.md). With reuse, the next solve's first
// iteration runs on the factors held, so the saved state carries the matrix they were
// computed from (PointState::factored) and the restored point factors it again.
// Setup: a one-point pool stepped 5 times along the damaging path; its states saved and restored
// into a fresh pool; both stepped 3 more times. A third pool restored from the same states with
// the factors dropped.
// Expected: the restored pool's stress, szz and tangent bit-identical to the uninterrupted pool's
// at every step; the one without factors iterates from another matrix and differs in the bits
// (it is still a converged state: within 1e-6 relative of the stress, the tolerance 1e-8 with
// the conditioning of the cell).
#[test]
fn a_restored_rve_iterates_bit_for_bit() {
    let def = Arc::new(damaging_definition());
    let mut original = pool(&def);
    for k in 1..=5 {
        step(&mut original, k);
    }
    let states = original.save_states().unwrap();
    assert!(states[0].factored.is_some(), "a point that has solved holds factors");
    let (mut restored, mut refactored) = (pool(&def), pool(&def));
    restored.restore_states(&states).unwrap();
    let mut dropped = states.clone();
    dropped[0].factored = None;
    refactored.restore_states(&dropped).unwrap();
    let mut differs = false;
    for k in 6..=8 {
        let (a, b, c) = (step(&mut original, k), step(&mut restored, k), step(&mut refactored, k));
        assert_eq!(bits(&a), bits(&b), "step {k}");
        assert!((c.stress - a.stress).norm() <= 1e-6 * a.stress.norm(), "step {k}: {:?} vs {:?}", c.stress, a.stress);
        differs |= bits(&a) != bits(&c);
    }
    assert!(differs, "without the saved factors the first iterations differ, so the results should differ in the last bits");
}
