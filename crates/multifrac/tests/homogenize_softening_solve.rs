//! RVE solves through softening (homogenize::Rve::solve_to / continue_to and the Allen–Searcy
//! law's lagged growth switch): Newton converges quadratically on a damaging RVE, continuation
//! reaches the same end state as a direct solve, and the condensed tangent after a continued
//! solve is the consistent one (central differences of full re-solves from the committed state).
mod common_rve;
use common_rve::{damaging_definition, max_damage};
use multifrac::homogenize::Rve;
use multifrac::solver::NewtonSettings;
use multifrac::voigt::{Strain, Tangent};

fn settings(max_iterations: usize, residual_tol: f64) -> NewtonSettings {
    NewtonSettings { max_iterations, residual_tol, max_cutbacks: 8 }
}

/// Uniaxial-x loading ε_xx = 1e-3·k in `steps` committed steps of Δt = 0.1.
fn load(rve: &mut Rve, steps: usize) {
    for k in 1..=steps {
        let e = Strain::new(1e-3 * k as f64, 0.0, 0.0);
        rve.evaluate(&e, 0.1).unwrap();
        rve.commit(&e);
    }
}

// Source: Newton's method on a smooth residual converges quadratically; the lagged growth switch and
// the tension-only magnitude make the RVE step residual smooth away from contact kinks.
// Setup: the damaging cell loaded 8 steps (interface damage ≈ 0.3–0.5), then a mixed step
// ε̄ = (9e-3, 1e-3, 1e-3) from that committed state, tolerance 1e-14.
// Expected: convergence within 8 iterations and, once the residual is below 1e-4, each iteration at
// least squares it up to a constant: r_{k+1} ≤ 10·r_k² (relative residuals, O(1) scale). The old
// switch stagnated near 1e-7 on such states (docs/method.md §4, the lagged growth switch).
#[test]
fn newton_converges_quadratically_on_a_softening_rve() {
    let def = damaging_definition();
    let mut rve = def.instantiate();
    rve.set_newton(settings(40, 1e-14));
    load(&mut rve, 8);
    let damage = max_damage(&rve);
    assert!(damage > 0.2 && damage < 0.95, "interface damage {damage}: not softening yet, or separated");
    rve.evaluate(&Strain::new(9e-3, 1e-3, 1e-3), 0.1).unwrap();
    assert_eq!(rve.last_continuation_solves(), 0, "the step converges directly");
    let r = rve.model().newton_residuals().to_vec();
    assert!(r.len() <= 9, "{} iterations: {r:?}", r.len() - 1);
    let asymptotic: Vec<&[f64]> = r.windows(2).filter(|w| w[0] < 1e-4).collect();
    assert!(!asymptotic.is_empty(), "{r:?}");
    for w in asymptotic {
        assert!(w[1] <= 10.0 * w[0] * w[0] || w[1] <= 1e-14, "not quadratic: {} → {} ({r:?})", w[0], w[1]);
    }
}

// Source: homogenize::Rve::solve_to — continuation fractions are trials of the same step from the
// committed history, so the end state is the single step's solution and the condensed tangent is its
// consistent tangent (derivative of σ̄ with respect to ε̄ of full re-solves).
// Setup: the damaging cell after 8 steps; the large mixed increment to ε̄ = (14e-3, 3e-3, 2e-3) solved
// directly with 40 iterations (tolerance 1e-14; 3 iterations from the predictor, measured), then again
// from the same start with Newton limited to one iteration fewer than that and tolerance 1e-12, which it
// cannot meet directly, so continuation runs (asserted); central differences h = 1e-7 of σ̄ over full re-solves from the committed
// state (40 iterations, tolerance 1e-14).
// Expected: stresses of the continued and the direct solve within 1e-9 relative (converged to 1e-12 and
// 1e-14 of the force scale of the step; the gap is their tolerance, not a path effect); C* within 1e-5
// of the FD tangent (FD truncation ~h²·C‴ and round-off 1e-14/h ≈ 1e-7, relative to |C*|).
#[test]
fn continued_solve_matches_the_direct_one_and_its_tangent_is_consistent() {
    let def = damaging_definition();
    let target = Strain::new(14e-3, 3e-3, 2e-3);
    let mut rve = def.instantiate();
    // Full Newton throughout: with reused factors the repeated solve would start on the direct
    // solve's factors (near its solution) and need fewer iterations than the direct one did.
    rve.set_reuse_factors(false);
    rve.set_newton(settings(40, 1e-14));
    load(&mut rve, 8);
    let direct = rve.evaluate(&target, 0.1).unwrap();
    let direct_iterations = rve.last_cost().counts.newton_iterations;
    assert!(direct_iterations >= 2, "the step should need Newton iterations: {direct_iterations}");
    rve.revert();

    rve.set_newton(settings(direct_iterations - 1, 1e-12));
    let continued = rve.evaluate(&target, 0.1).unwrap();
    assert!(rve.last_continuation_solves() > 0, "a limit below the direct solve's {direct_iterations} iterations should force continuation");
    assert!((continued.stress - direct.stress).norm() / direct.stress.norm() < 1e-9, "continued {:?} vs direct {:?}", continued.stress, direct.stress);
    rve.revert();

    rve.set_newton(settings(40, 1e-14));
    let h = 1e-7;
    let mut fd = Tangent::zeros();
    for k in 0..3 {
        let (mut up, mut dn) = (target, target);
        up[k] += h;
        dn[k] -= h;
        let sp = rve.evaluate(&up, 0.1).unwrap().stress;
        rve.revert();
        let sm = rve.evaluate(&dn, 0.1).unwrap().stress;
        rve.revert();
        fd.set_column(k, &((sp - sm) / (2.0 * h)));
    }
    let err = (continued.tangent - fd).norm() / fd.norm();
    assert!(err < 1e-5, "condensed tangent after continuation vs FD of re-solves: {err:.2e}\n{}\n{fd}", continued.tangent);
}
