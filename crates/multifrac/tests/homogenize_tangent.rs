//! The homogenized tangent C*: static condensation against probing and against central finite
//! differences of σ̄(ε̄) by full nonlinear re-solves.
mod common_rve;
use common_rve::{debonding_definition, inclusion_cell, inclusion_roles, load_past_debonding, max_damage, rel_diff, tight_newton, unit};
use multifrac::homogenize::{Rve, RveDefinition, TangentMethod};
use multifrac::material::BulkLaw;
use multifrac::model::ModelSpec;
use multifrac::voigt::{Plane, Strain, Tangent};

/// The debonding RVE loaded along x to ε̄_xx = 4.5e-3 in committed steps (interface points at
/// the poles past the peak), and a trial strain beyond it with all three components.
fn damaged() -> (Rve, Strain) {
    let mut rve = debonding_definition().instantiate();
    rve.set_newton(tight_newton());
    let e = load_past_debonding(&mut rve);
    (rve, e)
}

/// Central differences (σ̄(ε̄ + h e_k) − σ̄(ε̄ − h e_k))/2h, each a full nonlinear solve from the
/// committed state (evaluate never commits).
fn central_difference(rve: &mut Rve, e: &Strain, h: f64) -> Tangent {
    let mut c = Tangent::zeros();
    for k in 0..3 {
        let sp = rve.evaluate(&(e + h * unit(k)), 1.0).unwrap().stress;
        let sm = rve.evaluate(&(e - h * unit(k)), 1.0).unwrap().stress;
        c.set_column(k, &((sp - sm) / (2.0 * h)));
    }
    c
}

/// Source: for a linear RVE σ̄ is linear in ε̄, so the probes' forward differences are exact and
/// equal the condensed derivative of the reactions.
/// Setup: (a) stiff circular inclusion, perfectly bonded; (b) the debonding RVE below the
/// interface strength (its cohesive law is linear there: K0 in tension = penalty in
/// compression). Probe size 1e-7 at |ε̄| ≈ 1e-3.
/// Expected: |C_probe − C_cond| ≤ 1e-8 |C|: the solves are linear (one Newton iteration, residual
/// at round-off ≈ 1e-15 |σ̄|), and round-off divided by h/|ε̄| = 1e-4 stays ≈ 1e-11.
#[test]
fn condensation_equals_probing_for_an_elastic_rve() {
    let mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, false);
    let roles = inclusion_roles(&mesh);
    let laws = vec![BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()];
    let bonded = RveDefinition::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 1.0, bulk_laws: laws, cohesive_laws: vec![], roles }).unwrap();
    let strain = Strain::new(1e-3, -0.3e-3, 0.5e-3);
    for (name, def) in [("bonded", bonded), ("cohesive, elastic range", debonding_definition())] {
        let mut rve = def.instantiate();
        let cond = rve.evaluate(&strain, 1.0).unwrap().tangent;
        assert_eq!(max_damage(&rve), 0.0, "{name}: must stay elastic");
        rve.set_tangent_method(TangentMethod::Probing { size: 1e-7 });
        let probe = rve.evaluate(&strain, 1.0).unwrap().tangent;
        let d = rel_diff(&probe, &cond);
        eprintln!("{name}: |C_probe - C_cond|/|C| = {d:.3e}");
        assert!(d <= 1e-8, "{name}: probing {probe} vs condensation {cond}");
    }
}

/// Source: probing is a forward difference of σ̄(ε̄) from the committed state, so for a smooth
/// nonlinear response its error is (h/2)·∂²σ̄/∂ε̄² + O(h²): linear in h, towards the exact
/// derivative, which condensation computes.
/// Setup: damaged debonding RVE (max interface damage ≈ 0.7 at the trial strain; its C* is far
/// from the elastic one), probe sizes h = 8, 4, 2, 1 × 1e-6.
/// Expected: each halving of h halves the difference: ratio in [1.8, 2.2] (the O(h²) term and
/// round-off, ≈ 1e-13·|σ̄|/h, are two orders below the linear term at these h).
#[test]
fn probing_approaches_condensation_linearly_for_a_damaged_rve() {
    let (mut rve, e) = damaged();
    let elastic = debonding_definition().instantiate().evaluate(&Strain::new(1e-4, 0.0, 0.0), 1.0).unwrap().tangent;
    let cond = rve.evaluate(&e, 1.0).unwrap().tangent;
    assert!(max_damage(&rve) > 0.5, "setup must be damaged: {}", max_damage(&rve));
    assert!(rel_diff(&cond, &elastic) > 0.1, "damaged tangent {cond} close to the elastic {elastic}");
    let mut diffs = Vec::new();
    for h in [8e-6, 4e-6, 2e-6, 1e-6] {
        rve.set_tangent_method(TangentMethod::Probing { size: h });
        let probe = rve.evaluate(&e, 1.0).unwrap().tangent;
        diffs.push(rel_diff(&probe, &cond));
    }
    eprintln!("damaged: |C_probe - C_cond|/|C| for h = 8,4,2,1e-6: {:?}", diffs.iter().map(|d| format!("{d:.3e}")).collect::<Vec<_>>());
    for w in diffs.windows(2) {
        let ratio = w[0] / w[1];
        assert!((1.8..=2.2).contains(&ratio), "not first order: {diffs:?}");
    }
}

/// Source: central finite differences of σ̄(ε̄) by full nonlinear re-solves from the committed
/// state; their error is O(h²), so they converge to the consistent tangent quadratically.
/// Setup: damaged debonding RVE as above, h = 1e-5 and 1e-6 (no interface point changes between
/// loading, unloading or elastic within ±h of this trial strain, so σ̄ is smooth there).
/// Expected: |C_FD − C_cond| ≤ 1e-7 |C| at h = 1e-6 (truncation ≈ 1e-9 extrapolated from the
/// O(h²) rate; round-off ≈ 1e-13·|σ̄|/h ≈ 1e-9), and the error at h = 1e-5 is 50–200× larger
/// (second order: 100×).
#[test]
fn condensation_matches_central_differences_of_nonlinear_solves() {
    let (mut rve, e) = damaged();
    let cond = rve.evaluate(&e, 1.0).unwrap().tangent;
    let err = [1e-5, 1e-6].map(|h| rel_diff(&central_difference(&mut rve, &e, h), &cond));
    eprintln!("damaged: |C_FD - C_cond|/|C| for h = 1e-5, 1e-6: {:?}; C_cond = {cond}", err.map(|d| format!("{d:.3e}")));
    assert!(err[1] <= 1e-7, "condensation {cond} vs central differences: {err:?}");
    assert!((50.0..=200.0).contains(&(err[0] / err[1])), "not second order: {err:?}");
}
