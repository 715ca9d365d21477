//! The RVE solve's predictor (homogenize::Rve::initial_guess) and its cost counters
//! (Rve::last_cost): the start of Newton is the last converged state moved by its condensed
//! response ∂u/∂ε̄ (plus, at the first evaluation of a step, the second-order terms of the step
//! before: `homogenize::StepIncrement`), and the first step's start from the state at rest.
mod common_rve;
use common_rve::{damaging_definition, inclusion_cell, inclusion_roles, max_damage};
use multifrac::homogenize::{Rve, RveDefinition};
use multifrac::material::BulkLaw;
use multifrac::model::ModelSpec;
use multifrac::voigt::{Plane, Strain, Stress};

/// The O-grid inclusion cell, stiff matrix and soft particle, no cohesive elements.
fn elastic_definition() -> RveDefinition {
    let mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, false);
    let roles = inclusion_roles(&mesh);
    RveDefinition::new(ModelSpec {
        mesh,
        plane: Plane::Strain,
        thickness: 1.0,
        bulk_laws: vec![BulkLaw::elastic(1.0, 0.2).unwrap(), BulkLaw::elastic(0.4, 0.3).unwrap()],
        cohesive_laws: vec![],
        roles,
    })
    .unwrap()
}

/// A mixed strain path, step k.
fn path(k: usize) -> Strain {
    Strain::new(1e-3 * k as f64, -0.3e-3 * k as f64, 0.5e-3 * k as f64)
}

/// The damaging cell after `steps` committed steps of the mixed path.
fn damaging_after(steps: usize) -> Rve {
    let mut rve = damaging_definition().instantiate();
    for k in 1..=steps {
        rve.evaluate(&path(k), 0.1).unwrap();
        rve.commit(&path(k));
    }
    rve
}

/// Forgets the linearized states by restoring the committed state: the next start is the
/// committed displacement plus the affine field (what the solver did before the predictor).
fn forget_linearization(rve: &mut Rve) {
    let (u, h, t, e) = rve.committed_state();
    assert!(rve.restore_committed_state(&u, &h, t, e));
}

// Source: linearity. For a linear elastic cell u(ε̄) = u(ε̄₀) + (∂u/∂ε̄)(ε̄ − ε̄₀) exactly, and the
// condensation's responses are ∂u/∂ε̄, so the predicted start is the solution.
// Setup: the elastic inclusion cell along a mixed strain path, 6 steps, then a second
// evaluation within the last step (a global iteration) at a different strain.
// Expected: the first step, started from the affine field (a heterogeneous cell's solution is not
// affine), iterates; every later evaluation needs no Newton iteration (the start's residual is
// round-off, below the 1e-8 tolerance) and one factorization, the condensation's.
#[test]
fn elastic_cell_is_solved_by_the_predictor_alone() {
    let mut rve = elastic_definition().instantiate();
    for k in 1..=6 {
        rve.evaluate(&path(k), 0.1).unwrap();
        let c = rve.last_cost().counts;
        if k == 1 {
            assert!(c.newton_iterations >= 1, "the affine start of a heterogeneous cell is not its solution");
        } else {
            assert_eq!((c.newton_iterations, c.factorizations), (0, 1), "step {k}: {c:?}");
        }
        rve.commit(&path(k));
    }
    rve.evaluate(&(path(6) + Strain::new(2e-4, 1e-4, -3e-4)), 0.1).unwrap();
    assert_eq!(rve.last_cost().counts.newton_iterations, 0);
}

// Source: homogenize::Rve::initial_guess — every assembly integrates the laws from the committed
// history, so the start cannot enter the converged state.
// Setup: two copies of the damaging cell along the same 10-step path (interface damage grows to
// 0.66 measured): one starts each solve from the predictor, the other from the committed state plus
// the affine field (its linearizations dropped before every step). Tolerance 1e-12.
// Expected: the same homogenized stress at every step to 1e-8 relative (both states converged to
// 1e-12 of the force scale; 1e-8 leaves room for the conditioning of a softening cell), and
// fewer RVE Newton iterations with the predictor (measured 27 against 30 over the path at this tight tolerance).
#[test]
fn predictor_changes_the_iterations_not_the_solution() {
    let def = damaging_definition();
    let (mut with, mut without) = (def.instantiate(), def.instantiate());
    let tight = multifrac::solver::NewtonSettings { max_iterations: 40, residual_tol: 1e-12, max_cutbacks: 8 };
    with.set_newton(tight);
    without.set_newton(tight);
    // Iterations of the start alone: every iteration full (the reused first iteration of
    // homogenize_factor_reuse.rs would count iterations of another kind in both).
    with.set_reuse_factors(false);
    without.set_reuse_factors(false);
    let (mut its_with, mut its_without) = (0, 0);
    for k in 1..=10 {
        forget_linearization(&mut without);
        let a: Stress = with.evaluate(&path(k), 0.1).unwrap().stress;
        let b: Stress = without.evaluate(&path(k), 0.1).unwrap().stress;
        its_with += with.last_cost().counts.newton_iterations;
        its_without += without.last_cost().counts.newton_iterations;
        assert!((a - b).norm() <= 1e-8 * b.norm(), "step {k}: {a:?} vs {b:?}");
        with.commit(&path(k));
        without.commit(&path(k));
    }
    let damage = max_damage(&with);
    assert!(damage > 0.2 && damage < 0.95, "interface damage {damage}: the path should soften without separating");
    assert!(its_with < its_without, "predictor {its_with} iterations, affine start {its_without}");
}

// Source: nested coupling — the second global iteration of a step moves ε̄ by the global Newton
// correction, small against the step; from the last trial plus its response the start's residual
// is of second order in that move.
// Setup: the damaging cell after 8 steps; the 9th step evaluated, then re-evaluated at ε̄ moved by
// 1e-3 of the step's strain change (a converging global iteration), tolerance 1e-8.
// Expected: at most one Newton iteration for the re-evaluation (quadratic: a start error ~1e-6
// relative is squared past the tolerance in one iteration). Factorizations: a step's first
// evaluation starts on the factors held (homogenize_factor_reuse.rs: max(n − 1, 1) for n
// iterations); a re-evaluation within the step iterates in full, so as many factorizations as
// iterations, or one when Newton takes none (the condensation's own). Measured: 2 iterations for
// the step, none for the re-evaluation.
#[test]
fn a_global_iteration_costs_at_most_one_rve_iteration() {
    let mut rve = damaging_after(8);
    rve.evaluate(&path(9), 0.1).unwrap();
    let first = rve.last_cost().counts;
    assert!(first.newton_iterations >= 1, "a damaging step iterates: {first:?}");
    assert_eq!(first.factorizations, first.newton_iterations.saturating_sub(1).max(1), "{first:?}");
    let moved = path(9) + (path(9) - path(8)) * 1e-3;
    rve.evaluate(&moved, 0.1).unwrap();
    let again = rve.last_cost().counts;
    assert!(again.newton_iterations <= 1, "{again:?}");
    assert_eq!(again.factorizations, again.newton_iterations.max(1), "{again:?}");
}

// Source: linearity, as above — and `Rve::linearize_at_rest`: a cell at rest (zero strain, no
// load) is in equilibrium, so its solve there takes no iteration and its condensed responses are
// ∂u/∂ε̄ of the committed state itself.
// Setup: the elastic inclusion cell solved at rest for its initial tangent, then the first step
// of the mixed path.
// Expected: the initial tangent equals a plain evaluation's at zero strain to 1e-12 relative (the
// same solve); the first step then needs no Newton iteration (where the plain evaluation at zero
// strain, reverted, leaves the affine start, which iterates: the test above).
#[test]
fn the_rest_state_predicts_the_first_step() {
    let def = elastic_definition();
    let mut rve = def.instantiate();
    let at_rest = rve.linearize_at_rest(0.1).unwrap().tangent;
    let plain = def.instantiate().evaluate(&Strain::zeros(), 0.1).unwrap().tangent;
    assert!((at_rest - plain).norm() <= 1e-12 * plain.norm(), "{at_rest} vs {plain}");
    assert!(rve.committed_linearization().is_some());
    rve.evaluate(&path(1), 0.1).unwrap();
    assert_eq!(rve.last_cost().counts.newton_iterations, 0, "{:?}", rve.last_cost().counts);
}

// Source: `Rve::linearize_at_rest` keeps a linearization only of a state in equilibrium at its
// committed strain a time step on; a damaged viscoelastic cell is not (its tractions relax over
// the step at fixed strain, so Newton iterates) and must keep its committed predictor and state.
// Setup: the damaging cell after 4 committed steps, then solved "at rest" at its committed strain.
// Expected: that solve iterates; the committed linearization and the committed state are the
// ones from before, bit for bit.
#[test]
fn a_state_not_at_rest_keeps_its_predictor() {
    let mut rve = damaging_after(4);
    let (predictor, state) = (rve.committed_linearization().cloned(), rve.committed_state());
    assert!(predictor.as_ref().is_some_and(|l| l.step.is_some()));
    rve.linearize_at_rest(0.1).unwrap();
    assert!(rve.last_cost().counts.newton_iterations >= 1, "the relaxing cell iterates: {:?}", rve.last_cost().counts);
    assert_eq!(rve.committed_linearization().cloned(), predictor);
    let after = rve.committed_state();
    assert!(after.0 == state.0 && after.1 == state.1 && after.2 == state.2 && after.3 == state.3);
}
