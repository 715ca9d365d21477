//! Evaluate (trial) / commit / revert semantics of an RVE material point.
mod common_rve;
use common_rve::{debonding_definition, max_damage, tight_newton};
use multifrac::homogenize::{Rve, TangentMethod};
use multifrac::voigt::Strain;

/// The debonding RVE pulled along x to ε̄_xx = 4.5e-3 in committed steps (interface points
/// past the peak, damage ≈ 0.4), with the given tangent method.
fn loaded(method: TangentMethod) -> Rve {
    let mut rve = debonding_definition().instantiate();
    rve.set_newton(tight_newton());
    rve.set_tangent_method(method);
    for i in 1..=9 {
        let e = Strain::new(5e-4 * i as f64, 0.0, 0.0);
        rve.evaluate(&e, 1.0).unwrap();
        rve.commit(&e);
    }
    assert!(max_damage(&rve) > 0.3, "setup must be damaged, max damage {}", max_damage(&rve));
    rve
}

fn close(a: &Strain, b: &Strain, tol: f64) -> bool {
    (a - b).norm() <= tol * b.norm().max(f64::MIN_POSITIVE)
}

/// Source: the material-point contract of `Rve` (evaluate gives a trial state; commit or revert
/// it): every evaluate starts from the committed state, so earlier uncommitted evaluations
/// leave no trace, and revert returns to it.
/// Setup: two identical damaged RVEs; A evaluates ε̄_a (more opening, more damage) then ε̄_b,
/// B evaluates ε̄_b only; then A reverts and evaluates ε̄_b again.
/// Expected: identical stress and tangent, and after revert the committed state is unchanged.
/// Tolerance 1e-12 relative: the same Newton iterations from the same state; only the initial
/// guess bookkeeping could differ, and the solves are converged to 1e-13.
#[test]
fn trial_is_always_from_the_committed_state_and_revert_restores_it() {
    let (mut a, mut b) = (loaded(TangentMethod::Condensation), loaded(TangentMethod::Condensation));
    let before = a.committed_state();
    let (ea, eb) = (Strain::new(6.5e-3, 0.5e-3, 1e-3), Strain::new(4.0e-3, -0.2e-3, 0.3e-3));
    a.evaluate(&ea, 1.0).unwrap();
    let ra = a.evaluate(&eb, 1.0).unwrap();
    let rb = b.evaluate(&eb, 1.0).unwrap();
    assert!(close(&ra.stress, &rb.stress, 1e-12), "{} vs {}", ra.stress, rb.stress);
    assert!((ra.tangent - rb.tangent).norm() <= 1e-12 * rb.tangent.norm());
    a.evaluate(&ea, 1.0).unwrap();
    a.revert();
    let after = a.committed_state();
    assert_eq!(before.0, after.0, "committed displacements changed by revert");
    assert_eq!(before.1, after.1, "committed history changed by revert");
    assert_eq!((before.2, before.3), (after.2, after.3));
    let rc = a.evaluate(&eb, 1.0).unwrap();
    assert!(close(&rc.stress, &rb.stress, 1e-12), "after revert {} vs {}", rc.stress, rb.stress);
}

/// Source: probing solves copies of the committed state and must neither commit nor alter the
/// trial state it returns (docs/method.md §6, probing).
/// Setup: damaged RVE. (1) evaluate ε̄ with probing, then with condensation: same stress as a
/// condensation-only RVE. (2) Two RVEs follow the same path (load to ε̄₁, commit, unload to
/// ε̄₂), one evaluating with probing, one with condensation: the committed states and the
/// unloading stress (which depends on the damage committed at ε̄₁) must agree.
/// Expected: equal stresses and committed states. Tolerance 1e-12 relative (same solves, only
/// round-off of the restored state).
#[test]
fn probing_leaves_the_state_untouched() {
    let mut p = loaded(TangentMethod::Probing { size: 1e-7 });
    let mut c = loaded(TangentMethod::Condensation);
    let e = Strain::new(5.2e-3, 0.1e-3, 0.4e-3);
    let sp = p.evaluate(&e, 1.0).unwrap().stress;
    p.set_tangent_method(TangentMethod::Condensation);
    let sp2 = p.evaluate(&e, 1.0).unwrap().stress;
    let sc = c.evaluate(&e, 1.0).unwrap().stress;
    assert!(close(&sp, &sc, 1e-12) && close(&sp2, &sc, 1e-12), "probing {sp}, then condensation {sp2}, condensation only {sc}");

    let mut p = loaded(TangentMethod::Probing { size: 1e-7 });
    let mut c = loaded(TangentMethod::Condensation);
    let (e1, e2) = (Strain::new(6.0e-3, 0.0, 0.0), Strain::new(2.0e-3, 0.0, 0.0));
    for rve in [&mut p, &mut c] {
        rve.evaluate(&e1, 1.0).unwrap();
        rve.commit(&e1);
    }
    let (stp, stc) = (p.committed_state(), c.committed_state());
    let du = stp.0.iter().zip(&stc.0).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let umax = stc.0.iter().map(|x| x.abs()).fold(0.0, f64::max);
    assert!(du <= 1e-12 * umax, "committed displacements differ by {du} (max |u| {umax})");
    let dh = stp.1.iter().zip(&stc.1).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let hmax = stc.1.iter().map(|x| x.abs()).fold(0.0, f64::max);
    assert!(dh <= 1e-12 * hmax, "committed history differs by {dh} (max {hmax})");
    assert_eq!(stp.2, stc.2, "committed time");
    let (s2p, s2c) = (p.evaluate(&e2, 1.0).unwrap().stress, c.evaluate(&e2, 1.0).unwrap().stress);
    assert!(close(&s2p, &s2c, 1e-12), "unloading after a probed commit {s2p} vs {s2c}");
}
