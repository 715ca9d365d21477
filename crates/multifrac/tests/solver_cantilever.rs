//! Cantilever against Timoshenko's exact plane-stress solution, convergence rate and
//! reaction equilibrium.
//!
//! Source: Timoshenko & Goodier, Theory of Elasticity, §21 (cantilever with parabolic end
//! shear), in the form of Augarde & Deeks (2008); signs re-derived symbolically (sympy) so
//! that the displacement field, Hooke's law and the stresses agree:
//!   u_x = −P y/(6EI)·[(6L − 3x)x + (2+ν)(y² − D²/4)]
//!   u_y =  P/(6EI)·[3ν y²(L − x) + (4+5ν)D²x/4 + (3L − x)x²]
//!   σ_xx = −P(L − x)y/I, σ_yy = 0, τ_xy = P/(2I)(D²/4 − y²),  I = D³/12 (unit thickness).
//! Setup: clamped end x = 0 takes the exact displacements; the end x = L carries the exact
//! parabolic shear traction (total force P); top and bottom are free.
//! Expected: tip deflection u_y(L, 0) = PL³/(3EI) + (4+5ν)PL/(2ED).
mod common;
use multifrac::dof::dof;
use multifrac::material::BulkLaw;
use multifrac::mesh::Mesh;
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::Plane;

const L: f64 = 8.0;
const D: f64 = 1.0;
const P: f64 = 1.0;
const E: f64 = 1000.0;
const NU: f64 = 0.3;

fn exact_u(x: f64, y: f64) -> [f64; 2] {
    let i = D.powi(3) / 12.0;
    [
        -P * y / (6.0 * E * i) * ((6.0 * L - 3.0 * x) * x + (2.0 + NU) * (y * y - D * D / 4.0)),
        P / (6.0 * E * i) * (3.0 * NU * y * y * (L - x) + (4.0 + 5.0 * NU) * D * D * x / 4.0 + (3.0 * L - x) * x * x),
    ]
}

fn shear_traction(y: f64) -> f64 {
    let i = D.powi(3) / 12.0;
    P / (2.0 * i) * (D * D / 4.0 - y * y)
}

/// Solves on an nx × ny mesh; returns (tip deflection, sum of y-reactions at the clamp, applied force).
fn solve(nx: usize, ny: usize) -> (f64, f64, f64) {
    let mesh: Mesh = common::rectangle(nx, ny, 0.0, -D / 2.0, L, D);
    let roles = vec![CellRole::Bulk(0); mesh.num_cells()];
    let left = mesh.node_sets["Left"].clone();
    let right = mesh.node_sets["Right"].clone();
    let nodes = mesh.nodes.clone();
    let mut model =
        Model::new(ModelSpec { mesh, plane: Plane::Stress, thickness: 1.0, bulk_laws: vec![BulkLaw::elastic(E, NU).unwrap()], cohesive_laws: vec![], roles }, None).unwrap();
    for &n in &left {
        let u = exact_u(nodes[n][0], nodes[n][1]);
        model.prescribe(dof(n, 0), u[0]);
        model.prescribe(dof(n, 1), u[1]);
    }
    // Consistent nodal forces of the parabolic traction on the right edge (2-point Gauss is exact
    // for the quadratic traction times linear shape functions).
    let mut f = vec![0.0; model.num_dofs()];
    let mut edge = right.clone();
    edge.sort_by(|a, b| nodes[*a][1].partial_cmp(&nodes[*b][1]).unwrap());
    for w in edge.windows(2) {
        let (ya, yb) = (nodes[w[0]][1], nodes[w[1]][1]);
        let h = yb - ya;
        for g in [-1.0 / 3f64.sqrt(), 1.0 / 3f64.sqrt()] {
            let s = 0.5 * (1.0 + g);
            let t = shear_traction(ya + s * h) * 0.5 * h;
            f[dof(w[0], 1)] += (1.0 - s) * t;
            f[dof(w[1], 1)] += s * t;
        }
    }
    let applied: f64 = f.iter().sum();
    model.set_external_forces(&f);
    model.advance(1.0, &NewtonSettings::default(), None).unwrap();
    let mid = right.iter().copied().find(|&n| nodes[n][1].abs() < 1e-12).unwrap();
    let reaction: f64 = left.iter().map(|&n| model.f_int()[dof(n, 1)]).sum();
    (model.u()[dof(mid, 1)], reaction, applied)
}

/// Convergence of the tip deflection. Expected: error → 0 at rate 2 in the element size for
/// CST (energy-norm rate 1, displacement rate 2). Assert the finest error < 1.5 % and the
/// observed rate between the last two meshes within [1.7, 2.3] (asymptotic range reached for
/// these sizes; CST in bending converges slowly, hence the loose absolute bound).
#[test]
fn tip_deflection_converges_to_timoshenko() {
    let i = D.powi(3) / 12.0;
    let exact = P * L.powi(3) / (3.0 * E * i) + (4.0 + 5.0 * NU) * P * L / (2.0 * E * D);
    assert!((exact_u(L, 0.0)[1] - exact).abs() < 1e-12 * exact);
    let sizes = [(16, 2), (32, 4), (64, 8), (128, 16)];
    let errors: Vec<f64> = sizes.iter().map(|&(nx, ny)| (solve(nx, ny).0 - exact).abs() / exact).collect();
    let rates: Vec<f64> = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
    eprintln!("relative errors {errors:?}, rates {rates:?}");
    assert!(errors[3] < 0.015, "finest error {}", errors[3]);
    let r = rates[rates.len() - 1];
    assert!((1.7..=2.3).contains(&r), "observed rate {r}");
}

/// Equilibrium: the clamp reactions balance the applied end shear. Expected Σ R_y = P (the
/// internal force at the clamp equals the reaction); tolerance 1e-10 relative (round-off only:
/// the Newton residual of a linear solve is ~1e-14).
#[test]
fn reactions_balance_applied_load() {
    let (_, reaction, applied) = solve(40, 6);
    assert!((applied - P).abs() < 1e-12, "applied {applied}");
    assert!((reaction + applied).abs() <= 1e-10 * applied, "reaction {reaction} vs applied {applied}");
}
