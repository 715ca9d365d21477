//! Probing at the default settings really re-solves the RVE: the probe tangent of a damaged RVE
//! must be the equilibrium derivative of σ̄, not the stiffer response of a boundary layer whose
//! interior was left where the trial solve put it.
mod common_rve;
use common_rve::{debonding_definition, load_past_debonding, max_damage, rel_diff};
use multifrac::homogenize::TangentMethod;
use multifrac::voigt::Tangent;

/// Source: a probe ε̄ + h·e_k started from the converged trial solution moves only the boundary
/// DOFs; if its Newton accepted that start at iteration 0 (perturbation below the residual
/// floor) the probe would return the "frozen interior" derivative g_jᵀ K g_k / V (g_k the
/// affine boundary modes, K the converged tangent) instead of the condensed
/// g_jᵀ K (g_k + x_k) / V.
/// Setup: debonding RVE loaded along x in nine committed steps to ε̄_xx = 4.5e-3 (interface
/// past its peak), trial ε̄ = (4.8, 0.2, 0.3)e-3, DEFAULT Newton settings (residual 1e-8) and
/// the default probe size 1e-7, as `multifrac run` uses them.
/// Expected: |C_probe − C_cond| ≤ 1e-2 |C_cond|: the probe's error is dominated by the Newton
/// tolerance, ≈ 1e-8 |σ̄| / h ≈ 1e-8 · |ε̄| / h ≈ 5e-4 relative; the frozen-interior derivative
/// is ≥ 10 % away from C_cond (checked here), so the bound separates the two.
#[test]
fn default_probes_reach_equilibrium_on_a_damaged_rve() {
    let def = debonding_definition();
    let mut rve = def.instantiate();
    let e = load_past_debonding(&mut rve);
    // Eager assemblies (bit for bit the lazy ones) keep the converged state's matrix built for
    // `frozen_interior_tangent`: the condensation itself no longer needs it.
    rve.set_lazy_tangent(false);
    let cond = rve.evaluate(&e, 1.0).unwrap().tangent;
    assert!(max_damage(&rve) > 0.5, "setup must be damaged: {}", max_damage(&rve));
    let frozen = frozen_interior_tangent(&rve, &def);
    rve.set_tangent_method(TangentMethod::Probing { size: TangentMethod::DEFAULT_PROBE });
    let probe = rve.evaluate(&e, 1.0).unwrap().tangent;
    let (d_probe, d_frozen) = (rel_diff(&probe, &cond), rel_diff(&frozen, &cond));
    eprintln!("|C_probe - C_cond|/|C| = {d_probe:.3e}, |C_frozen - C_cond|/|C| = {d_frozen:.3e}");
    assert!(d_frozen >= 0.1, "the frozen-interior tangent {frozen} does not differ from {cond}: the test could not tell");
    assert!(d_probe <= 1e-2, "probing {probe} vs condensation {cond}");
}

/// g_jᵀ K g_k / V from the converged tangent of the last evaluation (the reactions' derivative
/// with the interior held fixed).
fn frozen_interior_tangent(rve: &multifrac::homogenize::Rve, def: &multifrac::homogenize::RveDefinition) -> Tangent {
    let model = rve.model();
    let values = model.tangent().expect("the converged tangent is still unmodified after condensation");
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &model.mesh().nodes {
        for i in 0..2 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    let n = model.num_dofs();
    let mut modes = vec![vec![0.0; n]; 3];
    for &node in def.boundary() {
        let (x, y) = (model.mesh().nodes[node][0] - c[0], model.mesh().nodes[node][1] - c[1]);
        modes[0][2 * node] = x;
        modes[1][2 * node + 1] = y;
        modes[2][2 * node] = 0.5 * y;
        modes[2][2 * node + 1] = 0.5 * x;
    }
    let volume = def.area() * def.spec().thickness;
    let mut t = Tangent::zeros();
    let mut kg = vec![0.0; n];
    for k in 0..3 {
        model.pattern().multiply(values, &modes[k], &mut kg);
        for j in 0..3 {
            t[(j, k)] = modes[j].iter().zip(&kg).map(|(a, b)| a * b).sum::<f64>() / volume;
        }
    }
    t
}
