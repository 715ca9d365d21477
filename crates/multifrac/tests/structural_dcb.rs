//! Double cantilever beam with a cohesive interface against the LEFM beam-theory envelope.
//!
//! Source: LEFM beam theory of the DCB: elastic branch δ = 8Pa³/(bh³E), propagation
//! P = √(G b²h³E/(12a²)), hence P²δ = 8(G b²h³E/12)^(3/2)/(bh³E) on the propagation branch,
//! independent of the crack length and of any crack-length correction. The elastic branch uses
//! corrected beam theory a → a + χh with χ = 0.64 (Kanninen 1973, Int. J. Fracture 9: arm on an
//! elastic foundation; shear adds < 0.3 % at a = 8h).
//! Setup: plane stress, E = 1e4, ν = 0.3, b = 1; two arms of height h = 1 over 0 ≤ x ≤ 18,
//! pre-crack 0 ≤ x ≤ a0 = 8 (free faces), exponential cohesive law (σ_c = 10, G_c = 0.1,
//! K0 = 1e5) on 8 < x ≤ 18. The arm ends at x = 0 on the crack faces are pulled apart by ±δ/2;
//! both copies of the node (18, h) are fixed (the symmetry plane, no reaction by symmetry).
//! Mesh: CST 0.125 × 0.125 (8 rows per arm) up to x = 14, then 0.25 long.
//! Expected: G = G_c + σ_c²/(2K0) (the whole work of separation) in the envelope.
//! Tolerances: CST with 8 rows per arm is 2–4 % too stiff in bending (a refinement series
//! 8/12/16 rows moves χ from 0.58 to 0.66), which enters the compliance directly: 4 % on the
//! elastic branch. On the propagation branch (crack grown more than 2h, the process zone of
//! l_ch = EG_c/σ_c² = 10h is then fully developed) P²δ ∝ √(EI) carries half of that stiffness
//! error, and the crack advances node pair by node pair (a ±1.5 % saw-tooth): 4 % on P²δ, and
//! P²δ varies by less than 4 % along the branch while P itself falls by more than 15 %.
mod common_struct;
use common_struct::{split_grid, uniform, Split};
use multifrac::dof::dof;
use multifrac::material::{BulkLaw, CohesiveLaw, RateIndependent, Softening};
use multifrac::mesh::Cell;
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::Plane;

const H: f64 = 1.0;
const A0: f64 = 8.0;
const E: f64 = 1e4;
const G_C: f64 = 0.1;
const SIGMA_C: f64 = 10.0;
const K0: f64 = 1e5;
const CHI: f64 = 0.64;

#[test]
fn cohesive_dcb_follows_lefm_elastic_and_propagation_branches() {
    let rows = 8;
    let mut xs = uniform(14.0, 112);
    xs.extend(uniform(4.0, 16).iter().skip(1).map(|x| x + 14.0));
    let length = *xs.last().unwrap();
    let g = split_grid(&xs, &uniform(2.0 * H, 2 * rows), Split::Horizontal(rows), |x| x > A0);
    let end = g.nodes_at([0.0, H], 1e-9);
    let top = end.iter().copied().find(|&n| g.far_copy[n]).unwrap();
    let bottom = end.iter().copied().find(|&n| !g.far_copy[n]).unwrap();
    let fixed = g.nodes_at([length, H], 1e-9);
    let mesh = g.mesh;
    let roles = mesh.cells.iter().map(|c| if matches!(c, Cell::Tri3(_)) { CellRole::Bulk(0) } else { CellRole::Cohesive(0) }).collect();
    let law = CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Exponential, SIGMA_C, G_C, K0, 1.0, K0).unwrap());
    let mut model =
        Model::new(ModelSpec { mesh, plane: Plane::Stress, thickness: 1.0, bulk_laws: vec![BulkLaw::elastic(E, 0.3).unwrap()], cohesive_laws: vec![law], roles }, None).unwrap();
    for &n in &fixed {
        model.prescribe(dof(n, 0), 0.0);
        model.prescribe(dof(n, 1), 0.0);
    }
    let i = H.powi(3); // b h³ with b = 1
    let g_total = G_C + SIGMA_C * SIGMA_C / (2.0 * K0);
    let envelope = 8.0 * (g_total * i * E / 12.0).powf(1.5) / (i * E);
    let mut curve = Vec::new();
    for k in 1..=48 {
        let d = 0.025 * k as f64;
        model.prescribe(dof(top, 1), d / 2.0);
        model.prescribe(dof(bottom, 1), -d / 2.0);
        model.advance(1.0, &NewtonSettings::default(), None).unwrap_or_else(|e| panic!("δ = {d}: {e}"));
        let p = model.reaction(&[dof(top, 1)]);
        assert!((p + model.reaction(&[dof(bottom, 1)])).abs() < 1e-6 * p, "the arm loads balance");
        curve.push((d, p));
    }

    // Elastic branch: the first step is below the strength everywhere.
    let (d1, p1) = curve[0];
    let cbt = 8.0 * (A0 + CHI * H).powi(3) / (i * E);
    println!("compliance {:.5} vs corrected beam theory {cbt:.5} (simple: {:.5})", d1 / p1, 8.0 * A0.powi(3) / (i * E));
    assert!((d1 / p1 / cbt - 1.0).abs() < 0.04, "elastic compliance {} vs {cbt}", d1 / p1);

    // Propagation branch: effective crack length (from the secant compliance) beyond a0 + χh + 2h.
    let branch: Vec<(f64, f64)> = curve.iter().copied().filter(|&(d, p)| (d / p * i * E / 8.0).cbrt() > A0 + CHI * H + 2.0).collect();
    assert!(branch.len() >= 10, "the crack propagated: {} points on the branch", branch.len());
    let ratios: Vec<f64> = branch.iter().map(|&(d, p)| p * p * d / envelope).collect();
    println!("P²δ / LEFM over {} points: {ratios:.4?}", ratios.len());
    for (r, (d, p)) in ratios.iter().zip(&branch) {
        assert!((r - 1.0).abs() < 0.04, "δ = {d}: P = {p}, P²δ/LEFM = {r}");
    }
    let (lo, hi) = ratios.iter().fold((f64::MAX, f64::MIN), |(a, b), &r| (a.min(r), b.max(r)));
    assert!(hi / lo < 1.04, "P²δ constant along the branch: {lo}..{hi}");
    assert!(branch.last().unwrap().1 < 0.85 * branch[0].1, "the load falls along the branch");
}
