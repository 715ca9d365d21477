//! Element-level verification of the CST + COH2D4 assembly.
use multifrac::dof::dof;
use multifrac::material::{AllenSearcy, BulkLaw, CohesiveLaw, RateIndependent, Softening};
use multifrac::mesh::{Cell, Mesh};
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::Plane;

/// Two unit squares (two CSTs each) joined along x = 1 by one COH2D4 whose bottom face is the
/// left square's edge from (1,1) to (1,0), so its normal points +x (from left to right).
fn two_blocks(height: f64) -> Mesh {
    let mut m = Mesh::default();
    let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, height], [0.0, height], [1.0, 0.0], [2.0, 0.0], [2.0, height], [1.0, height]];
    m.nodes = pts.to_vec();
    m.node_labels = (1..=8).collect();
    m.cells = vec![Cell::Tri3([0, 1, 2]), Cell::Tri3([0, 2, 3]), Cell::Tri3([4, 5, 6]), Cell::Tri3([4, 6, 7]), Cell::Cohesive4([2, 1, 4, 7])];
    m.cell_labels = (1..=5).collect();
    m
}

fn model(law: CohesiveLaw, height: f64) -> Model {
    let mesh = two_blocks(height);
    let roles = vec![CellRole::Bulk(0), CellRole::Bulk(0), CellRole::Bulk(0), CellRole::Bulk(0), CellRole::Cohesive(0)];
    Model::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 0.5, bulk_laws: vec![BulkLaw::elastic(1.0e5, 0.25).unwrap()], cohesive_laws: vec![law], roles }, None).unwrap()
}

fn laws() -> Vec<(&'static str, CohesiveLaw)> {
    vec![
        ("bilinear", CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Bilinear, 2.0, 0.05, 500.0, 1.3, 800.0).unwrap())),
        ("exponential", CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Exponential, 2.0, 0.05, 500.0, 0.7, 800.0).unwrap())),
        ("allen_searcy", CohesiveLaw::AllenSearcy(AllenSearcy::new(0.02, 0.03, [0.1, 0.05], 300.0, vec![(200.0, 0.5), (100.0, 5.0)], 0.5, 0.4, 900.0).unwrap())),
    ]
}

/// Central finite-difference check of the assembled tangent of a model made of CSTs and one
/// cohesive element, at a committed damaged state and a mixed-mode trial displacement.
/// Expected: K_ij = ∂f_int,i/∂u_j. Tolerance 1e-5 relative to max|K| with step 1e-7 × the
/// opening scale (central differences: O(h²) truncation, round-off ~1e-9/h).
#[test]
fn assembled_tangent_matches_finite_differences() {
    for (name, law) in laws() {
        let mut m = model(law, 1.0);
        // Committed step: open the interface partly (Newton-free: prescribe every DOF).
        let open = |m: &mut Model, a: f64| {
            for n in 0..8 {
                let right = n >= 4;
                m.prescribe(dof(n, 0), if right { a * (1.0 + 0.1 * n as f64) } else { 0.0 });
                m.prescribe(dof(n, 1), if right { 0.6 * a * (n as f64 - 5.0) } else { 0.0 });
            }
        };
        open(&mut m, 0.004);
        m.advance(0.1, &NewtonSettings::default(), None).unwrap();
        open(&mut m, 0.006);
        m.advance(0.1, &NewtonSettings::default(), None).unwrap();
        // Trial state beyond the committed one.
        let base: Vec<f64> = (0..16).map(|d| m.committed_u()[d] * 1.3 + 1e-4 * (d as f64 - 7.0)).collect();
        let eval = |m: &mut Model, u: &[f64]| -> Vec<f64> {
            m.set_trial_displacement(u);
            m.assemble(0.1, &mut None).unwrap();
            m.f_int().to_vec()
        };
        let _ = eval(&mut m, &base);
        let k = m.tangent().expect("fresh tangent").to_vec();
        let pattern = m.pattern().clone();
        let kmax = k.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let h = 1e-7;
        for j in 0..16 {
            let mut up = base.clone();
            up[j] += h;
            let mut um = base.clone();
            um[j] -= h;
            let fp = eval(&mut m, &up);
            let fm = eval(&mut m, &um);
            let mut e = vec![0.0; 16];
            e[j] = 1.0;
            let mut col = vec![0.0; 16];
            pattern.multiply(&k, &e, &mut col);
            for i in 0..16 {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                assert!((fd - col[i]).abs() <= 1e-5 * kmax, "{name}: K[{i}][{j}] = {} vs FD {fd}", col[i]);
            }
        }
    }
}

/// Two blocks pulled apart under displacement control (left face fixed in x, one node pinned
/// in y, right face displaced in x): the reaction per unit interface area must equal the
/// law's normal traction at the element's opening at every step (pure mode I; Lobatto points
/// see the same opening). The law is driven independently through the same openings.
/// Tolerance 1e-8 relative to σ_c: limited by the Newton residual tolerance.
#[test]
fn reaction_per_width_equals_law_traction() {
    let height = 0.8;
    for (name, law) in laws() {
        let mut m = model(law.clone(), height);
        let dt = 0.05;
        let mut hist = vec![0.0; law.history_len()];
        let mut trial = hist.clone();
        for step in 1..=60 {
            let a = 0.0015 * step as f64;
            for n in [0, 3] {
                m.prescribe(dof(n, 0), 0.0);
            }
            m.prescribe(dof(0, 1), 0.0);
            m.prescribe(dof(5, 1), 0.0);
            for n in [5, 6] {
                m.prescribe(dof(n, 0), a);
            }
            m.advance(dt, &NewtonSettings { residual_tol: 1e-11, ..Default::default() }, None).unwrap_or_else(|e| panic!("{name}: step {step}: {e}"));
            let reaction: f64 = [5, 6].iter().map(|&n| m.f_int()[dof(n, 0)]).sum();
            let opening = m.u()[dof(4, 0)] - m.u()[dof(1, 0)];
            let r = law.update([opening, 0.0], dt, &hist, &mut trial);
            hist.copy_from_slice(&trial);
            let t = reaction / (height * 0.5);
            assert!((t - r.traction[0]).abs() <= 1e-8 * 2.0, "{name}: step {step}: reaction/area {t} vs law {}", r.traction[0]);
            assert!((m.outputs()[4].traction[0] - r.traction[0]).abs() <= 1e-8 * 2.0);
        }
    }
}

/// A block left floating behind fully separated interfaces: after the bilinear interface has
/// opened past δ_f = 2G_c/σ_c, the right block's BCs are released. Its equilibrium is trivial
/// (no force acts on it) but its tangent is zero; the tangent-only regularization of separated
/// cohesive points keeps the factorization regular, so the step converges and the residual is
/// exact (the regularization never enters the internal forces: the reaction stays 0).
#[test]
fn floating_block_behind_separated_interface_still_solves() {
    let law = CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Bilinear, 2.0, 0.05, 500.0, 1.0, 800.0).unwrap());
    let mut m = model(law, 1.0);
    for n in [0, 3] {
        m.prescribe(dof(n, 0), 0.0);
        m.prescribe(dof(n, 1), 0.0);
    }
    for n in [5, 6] {
        m.prescribe(dof(n, 0), 0.2);
        m.prescribe(dof(n, 1), 0.0);
    }
    m.advance(1.0, &NewtonSettings::default(), None).unwrap();
    assert_eq!(m.outputs()[4].damage, 1.0);
    for n in [5, 6] {
        m.release(dof(n, 0));
        m.release(dof(n, 1));
    }
    // Stretch the left block so that Newton has to solve the whole system.
    for n in [0, 3] {
        m.prescribe(dof(n, 0), -0.01);
    }
    let info = m.advance(1.0, &NewtonSettings::default(), None).expect("floating block must not make the tangent singular");
    assert!(info.iterations <= 2);
    let reaction: f64 = [0, 3].iter().map(|&n| m.f_int()[dof(n, 0)]).sum();
    assert!(reaction.abs() < 1e-9, "separated interface transmits {reaction}");
}

/// Source: the definitions of [`CohesiveGeometry::opening`] and
/// [`CohesiveGeometry::add_point_matrix`] (δ = R·Σ±w_p(u_top − u_bot), K_e += weight·Rᵀ-rotated
/// D on the pair couplings). Setup: a slanted element, both integration rules, a non-symmetric D.
/// Expected: the point operator G reproduces the opening (G·u = opening(u)) and the point matrix
/// (weight·Gᵀ·D·G = add_point_matrix) to round-off (1e-14 of the entries' scale: a handful of
/// products of O(1) numbers). The rank update of held factors builds its columns from G.
#[test]
fn point_operator_gives_the_opening_and_the_point_matrix() {
    use multifrac::element::{CohesiveGeometry, CohesiveIntegration};
    let g = CohesiveGeometry::new([[0.1, 0.2], [0.9, 0.7], [0.9, 0.7], [0.1, 0.2]]).unwrap();
    let u: [f64; 8] = std::array::from_fn(|k| 0.3 * (k as f64 - 3.5) + 0.05 * (k * k) as f64);
    let d = [[2.0, -0.7], [0.4, 1.3]];
    for rule in [CohesiveIntegration::Lobatto, CohesiveIntegration::Gauss] {
        for w in rule.points() {
            let op = g.point_operator(w);
            let opening = g.opening(&u, w);
            for i in 0..2 {
                let by_op: f64 = (0..8).map(|k| op[i][k] * u[k]).sum();
                assert!((by_op - opening[i]).abs() <= 1e-14, "{rule:?} opening {i}: {by_op} vs {}", opening[i]);
            }
            let mut k_e = [0.0; 64];
            g.add_point_matrix(w, 0.37, &d, &mut k_e);
            for r in 0..8 {
                for c in 0..8 {
                    let by_op: f64 = 0.37 * (0..2).map(|a| (0..2).map(|b| op[a][r] * d[a][b] * op[b][c]).sum::<f64>()).sum::<f64>();
                    assert!((by_op - k_e[8 * r + c]).abs() <= 1e-14, "{rule:?} K[{r}][{c}]: {by_op} vs {}", k_e[8 * r + c]);
                }
            }
        }
    }
}
