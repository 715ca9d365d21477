//! Minimal kinematic and uniform traction RVE boundary conditions (homogenize.rs,
//! model/mean_strain.rs): exactness on homogeneous cells, the ordering affine ⪰ periodic ⪰
//! minimal on heterogeneous periodic cells, minimal = traction, the multiplier as σ̄,
//! Hill–Mandel, and the consistent tangent under damage.
mod common;
mod common_rve;
use common_rve::{
    check_damaged_condensation_is_second_order, cohesive_opening, cohesive_weight, debonding_definition, inclusion_cell, inclusion_roles, max_damage, min_sym_eig, rel_diff,
    tight_newton,
};
use multifrac::dof::dof;
use multifrac::homogenize::{BoundaryCondition, Rve, RveDefinition, TangentMethod};
use multifrac::material::BulkLaw;
use multifrac::mesh::{Cell, Mesh};
use multifrac::model::{CellRole, ModelSpec};
use multifrac::voigt::{Plane, Strain, Stress, Tangent};

fn with(def: &RveDefinition, bc: BoundaryCondition) -> RveDefinition {
    def.clone().with_boundary_condition(bc).unwrap()
}

/// Virgin C* of `def` under `bc`: strain-driven (evaluate at ε̄ = 0), or for `Traction` the
/// stress-driven solve (unit stresses, inverse compliance).
fn virgin_tangent(def: &RveDefinition, bc: BoundaryCondition) -> Tangent {
    match bc {
        BoundaryCondition::Traction => {
            let mut r = def.stress_driven().unwrap();
            r.solve(&Stress::zeros(), 1.0).unwrap();
            r.tangent().unwrap()
        }
        _ => with(def, bc).instantiate().evaluate(&Strain::zeros(), 1.0).unwrap().tangent,
    }
}

/// Isotropic C in Voigt form written out from (E, ν) (Timoshenko & Goodier; plane strain with
/// λ = Eν/((1+ν)(1−2ν)), μ = E/(2(1+ν)); plane stress E/(1−ν²)·[1 ν 0; ν 1 0; 0 0 (1−ν)/2]).
fn isotropic(plane: Plane, e: f64, nu: f64) -> Tangent {
    match plane {
        Plane::Strain => {
            let (l, m) = (e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu)));
            Tangent::new(l + 2.0 * m, l, 0.0, l, l + 2.0 * m, 0.0, 0.0, 0.0, m)
        }
        Plane::Stress => {
            let f = e / (1.0 - nu * nu);
            Tangent::new(f, f * nu, 0.0, f * nu, f, 0.0, 0.0, 0.0, f * 0.5 * (1.0 - nu))
        }
    }
}

/// A two-phase periodic cell not in the repository: the unit square as an `n × n` structured
/// mesh with its interior nodes moved pseudo-randomly (boundary nodes stay, so opposite edges
/// still match), and `particles` discs of random centre and radius (LCG of `seed`) measured
/// with the periodic distance, so particles wrap across the border; triangles whose centroid
/// lies in a disc are phase 1.
fn random_periodic_cell(n: usize, particles: usize, seed: u64) -> (Mesh, Vec<CellRole>) {
    let mut mesh = common::rectangle(n, n, 0.0, 0.0, 1.0, 1.0);
    common::distort(&mut mesh, 1.0 / n as f64, 0.2, seed);
    let mut state = seed ^ 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let discs: Vec<([f64; 2], f64)> = (0..particles).map(|_| ([next(), next()], 0.1 + 0.12 * next())).collect();
    let periodic = |a: f64| a - a.round();
    let roles = mesh
        .cells
        .iter()
        .map(|c| {
            let Cell::Tri3(t) = c else { unreachable!("triangles only") };
            let x = [(0..3).map(|k| mesh.nodes[t[k]][0]).sum::<f64>() / 3.0, (0..3).map(|k| mesh.nodes[t[k]][1]).sum::<f64>() / 3.0];
            let inside = discs.iter().any(|(c, r)| periodic(x[0] - c[0]).hypot(periodic(x[1] - c[1])) < *r);
            CellRole::Bulk(usize::from(inside))
        })
        .collect();
    (mesh, roles)
}

/// Loads `rve` (the debonding cell under the minimal BC) along x to ε̄_xx = 5.5e-3 in 11
/// committed steps, past the interface strength at the poles (reached later than under the
/// periodic BC: damage appears at step 11, measured), and returns the mixed trial strain beyond.
fn load_past_debonding(rve: &mut Rve) -> Strain {
    for i in 1..=11 {
        let e = Strain::new(5e-4 * i as f64, 0.0, 0.0);
        rve.evaluate(&e, 1.0).unwrap();
        rve.commit(&e);
    }
    Strain::new(5.8e-3, 0.2e-3, 0.3e-3)
}

/// Outward area-normal share a_n of every node: half the length × outward normal of each
/// triangle edge on the box `lo`–`hi` it belongs to (the discrete ∫ N_n n dS).
fn area_normals(mesh: &Mesh, lo: [f64; 2], hi: [f64; 2]) -> Vec<[f64; 2]> {
    let mut a = vec![[0.0; 2]; mesh.num_nodes()];
    for cell in &mesh.cells {
        let Cell::Tri3(t) = cell else { continue };
        for k in 0..3 {
            let (p, q) = (t[k], t[(k + 1) % 3]);
            let (xp, xq) = (mesh.nodes[p], mesh.nodes[q]);
            for (axis, at, normal) in [(0, lo[0], -1.0), (0, hi[0], 1.0), (1, lo[1], -1.0), (1, hi[1], 1.0)] {
                if (xp[axis] - at).abs() < 1e-12 && (xq[axis] - at).abs() < 1e-12 {
                    let length = (xp[1 - axis] - xq[1 - axis]).abs();
                    a[p][axis] += 0.5 * length * normal;
                    a[q][axis] += 0.5 * length * normal;
                }
            }
        }
    }
    a
}

/// Source: a homogeneous body has the exact solution u = ε̄·x under every one of the four BCs
/// (constant stress is in equilibrium, its traction is uniform, the field is periodic and meets
/// the minimal constraint), which CST elements represent; so C* = C exactly on any mesh, written
/// out in [`isotropic`] for plane strain and plane stress, and an anisotropic C.
/// Setup: the O-grid inclusion cell with both phases one material (all four BCs) and a distorted
/// off-centre 7 × 6 rectangle (affine, minimal, traction: its edges do not pair), thickness 0.8.
/// Expected: C* = C to 1e-10 relative (one linear solve of ~1000 DOFs: round-off ≈ 1e-13);
/// under minimal also σ̄ (multiplier) = volume average = C ε̄ and u = ε̄·x at every node to 1e-10.
#[test]
fn homogeneous_rve_is_exact_under_every_boundary_condition() {
    let aniso = Tangent::new(120.0, 30.0, 5.0, 30.0, 80.0, -4.0, 5.0, -4.0, 25.0);
    let mut rect = common::rectangle(7, 6, -0.3, 0.1, 2.2, 1.5);
    common::distort(&mut rect, 0.25, 0.22, 11);
    let ogrid = inclusion_cell(0.5, 0.25, 8, 3, 6, false);
    let e = Strain::new(1.2e-3, -0.7e-3, 0.9e-3);
    for (plane, law, c) in [
        (Plane::Strain, BulkLaw::elastic(3000.0, 0.27).unwrap(), isotropic(Plane::Strain, 3000.0, 0.27)),
        (Plane::Stress, BulkLaw::elastic(3000.0, 0.27).unwrap(), isotropic(Plane::Stress, 3000.0, 0.27)),
        (Plane::Strain, BulkLaw::anisotropic(aniso).unwrap(), aniso),
    ] {
        let cells = [(ogrid.clone(), inclusion_roles(&ogrid), true), (rect.clone(), vec![CellRole::Bulk(0); rect.num_cells()], false)];
        for (mesh, roles, pairs) in cells {
            let def = RveDefinition::new(ModelSpec { mesh, plane, thickness: 0.8, bulk_laws: vec![law.clone(), law.clone()], cohesive_laws: vec![], roles }).unwrap();
            let bcs: &[BoundaryCondition] = if pairs {
                &[BoundaryCondition::Affine, BoundaryCondition::Periodic, BoundaryCondition::Minimal, BoundaryCondition::Traction]
            } else {
                &[BoundaryCondition::Affine, BoundaryCondition::Minimal, BoundaryCondition::Traction]
            };
            for &bc in bcs {
                let got = virgin_tangent(&def, bc);
                assert!(rel_diff(&got, &c) <= 1e-10, "{plane:?} {bc:?}: C* = {got} vs C = {c}");
            }
            let mut rve = with(&def, BoundaryCondition::Minimal).instantiate();
            let r = rve.evaluate(&e, 1.0).unwrap();
            let expected = c * e;
            assert!((r.stress - expected).norm() <= 1e-10 * expected.norm(), "{plane:?}: multiplier σ̄ {} vs C ε̄ {expected}", r.stress);
            assert!((rve.volume_average_stress() - expected).norm() <= 1e-10 * expected.norm());
            let m = rve.model();
            let worst = (0..m.mesh().num_nodes())
                .map(|n| {
                    // u − ε̄·x is a rigid translation at most (the pins hold it at the origin's value).
                    let (p, q) = (m.mesh().nodes[n], m.mesh().nodes[0]);
                    let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
                    let du = [m.u()[dof(n, 0)] - m.u()[dof(0, 0)], m.u()[dof(n, 1)] - m.u()[dof(0, 1)]];
                    (du[0] - e[0] * dx - 0.5 * e[2] * dy).abs().max((du[1] - 0.5 * e[2] * dx - e[1] * dy).abs())
                })
                .fold(0.0f64, f64::max);
            assert!(worst <= 1e-10 * e.norm(), "{plane:?}: fluctuation {worst}");
        }
    }
}

/// ε̄·(a − b)·ε̄ for the unit strains ε̄ along 26 directions (cube faces, edges and corners).
fn energy_gaps(a: &Tangent, b: &Tangent) -> Vec<f64> {
    let mut gaps = Vec::new();
    for i in -1..=1 {
        for j in -1..=1 {
            for k in -1..=1 {
                if (i, j, k) != (0, 0, 0) {
                    let e = Strain::new(i as f64, j as f64, k as f64).normalize();
                    gaps.push(e.dot(&((a - b) * e)));
                }
            }
        }
    }
    gaps
}

/// Source: minimum potential energy over nested admissible spaces (docs/method.md §5): the
/// affine fields ⊂ periodic fluctuations ⊂ fluctuations with zero boundary average, each with
/// the same boundary-average strain ε̄, so ε̄·C_aff·ε̄ ≥ ε̄·C_per·ε̄ ≥ ε̄·C_min·ε̄ for every ε̄ and
/// C_aff − C_per, C_per − C_min are positive semi-definite. The stress-driven traction C*
/// equals C_min: under a prescribed average strain the uniform-traction problem is the minimal
/// one (the multiplier is the traction), so the two codes solve one problem two ways.
/// Setup: the O-grid cell with a stiff (E ratio 10) and a soft (0.05) inclusion, and two random
/// periodic two-phase cells generated here (seeds 7 and 2024, 3 and 5 wrapping particles, E ratio
/// 8 and 0.1), plane strain.
/// Expected: smallest eigenvalue of each symmetric difference ≥ −1e-9 |C| (round-off), each
/// ordering strict somewhere (largest energy gap ≥ 1e-3 |C|, so the test can fail); the energy
/// gaps ≥ −1e-9 |C| along 26 directions; |C_traction − C_min| ≤ 1e-9 |C| (round-off of two solves).
#[test]
fn affine_is_stiffer_than_periodic_is_stiffer_than_minimal_equal_to_traction() {
    let ogrid = inclusion_cell(0.5, 0.25, 8, 3, 6, false);
    let mut cells: Vec<(String, Mesh, Vec<CellRole>, BulkLaw)> = vec![
        ("O-grid stiff".into(), ogrid.clone(), inclusion_roles(&ogrid), BulkLaw::elastic(10.0, 0.2).unwrap()),
        ("O-grid soft".into(), ogrid.clone(), inclusion_roles(&ogrid), BulkLaw::elastic(0.05, 0.2).unwrap()),
    ];
    for (seed, particles, law) in [(7, 3, BulkLaw::elastic(8.0, 0.25).unwrap()), (2024, 5, BulkLaw::elastic(0.1, 0.35).unwrap())] {
        let (mesh, roles) = random_periodic_cell(20, particles, seed);
        let fraction = roles.iter().filter(|r| **r == CellRole::Bulk(1)).count() as f64 / roles.len() as f64;
        assert!((0.1..0.7).contains(&fraction), "seed {seed}: particle fraction {fraction}");
        cells.push((format!("random seed {seed}"), mesh, roles, law));
    }
    for (name, mesh, roles, particle) in cells {
        let def = RveDefinition::new(ModelSpec {
            mesh,
            plane: Plane::Strain,
            thickness: 1.0,
            bulk_laws: vec![BulkLaw::elastic(1.0, 0.3).unwrap(), particle],
            cohesive_laws: vec![],
            roles,
        })
        .unwrap();
        let [aff, per, min, tra] =
            [BoundaryCondition::Affine, BoundaryCondition::Periodic, BoundaryCondition::Minimal, BoundaryCondition::Traction].map(|bc| virgin_tangent(&def, bc));
        let scale = aff.norm();
        for (pair, a, b) in [("affine − periodic", &aff, &per), ("periodic − minimal", &per, &min)] {
            let gaps = energy_gaps(a, b);
            let (lowest, largest) = (gaps.iter().copied().fold(f64::INFINITY, f64::min), gaps.iter().copied().fold(0.0, f64::max));
            eprintln!("{name}: {pair}: min eig {:.3e}, energy gaps in [{lowest:.3e}, {largest:.3e}] (|C| = {scale:.3e})", min_sym_eig(&(a - b)));
            assert!(min_sym_eig(&(a - b)) >= -1e-9 * scale, "{name}: {pair} not ⪰ 0: {a} vs {b}");
            assert!(lowest >= -1e-9 * scale, "{name}: {pair}: energy gap {lowest}");
            assert!(largest >= 1e-3 * scale, "{name}: {pair}: no gap ({largest}): {a} vs {b}");
        }
        assert!(rel_diff(&tra, &min) <= 1e-9, "{name}: traction {tra} vs minimal {min}");
    }
}

/// Source: the stationarity conditions of the constrained problem: every node carries the
/// uniform-traction force f_n = t·λ·a_n (a_n its share of the outward area-normal, zero inside),
/// the pins included, whose reactions vanish (the traction is self-equilibrated); hence
/// (1/V) Σ sym(f ⊗ x) = λ, and at equilibrium that equals the volume average (docs/method.md
/// §6, the same identity as for the reactions). Hill–Mandel: Σ f·u = λ·Fᵀu = V σ̄·ε̄ (Fᵀu = V ε̄ is the
/// constraint) and Σ f·u = Σ A t σ:ε + Σ w T·δ (element forces), so σ̄·ε̄ V = ⟨σ:ε⟩V + cohesive work.
/// Setup: elastic stiff inclusion; and the debonding cell loaded past the interface strength
/// (tight Newton), both under the minimal BC.
/// Expected: |f_n − t λ a_n| ≤ 1e-9 of the largest nodal force at every node; multiplier = force
/// moment = volume average to 1e-9 |σ̄| (Newton residual 1e-13 for the damaged cell, round-off
/// otherwise); Hill–Mandel to 1e-10 relative to Σ|terms|.
#[test]
fn minimal_stress_is_the_multiplier_and_satisfies_hill_mandel() {
    let mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, false);
    let roles = inclusion_roles(&mesh);
    let elastic = RveDefinition::new(ModelSpec {
        mesh,
        plane: Plane::Strain,
        thickness: 0.6,
        bulk_laws: vec![BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()],
        cohesive_laws: vec![],
        roles,
    })
    .unwrap();
    let mut cases: Vec<(&str, Rve, Strain)> = vec![("elastic", with(&elastic, BoundaryCondition::Minimal).instantiate(), Strain::new(1.1e-3, -0.6e-3, 0.8e-3))];
    let mut damaged = with(&debonding_definition(), BoundaryCondition::Minimal).instantiate();
    damaged.set_newton(tight_newton());
    let e = load_past_debonding(&mut damaged);
    cases.push(("damaged", damaged, e));
    for (name, mut rve, e) in cases {
        let sigma = rve.evaluate(&e, 1.0).unwrap().stress;
        let m = rve.model();
        let volume = (0..m.mesh().num_cells()).map(|c| m.cell_area(c)).sum::<f64>() * m.thickness();
        // Any origin: the boundary forces sum to zero.
        let (x0, y0) = (0.3, -0.2);
        let mut moment = Stress::zeros();
        let mut largest = 0.0f64;
        for n in 0..m.mesh().num_nodes() {
            let (f, p) = ([m.f_int()[dof(n, 0)], m.f_int()[dof(n, 1)]], m.mesh().nodes[n]);
            moment += Stress::new(f[0] * (p[0] - x0), f[1] * (p[1] - y0), 0.5 * (f[0] * (p[1] - y0) + f[1] * (p[0] - x0)));
            largest = largest.max(f[0].abs().max(f[1].abs()));
        }
        moment /= volume;
        let vol = rve.volume_average_stress();
        assert!((moment - sigma).norm() <= 1e-9 * sigma.norm(), "{name}: Σ sym(f⊗x)/V = {moment} vs multiplier {sigma}");
        assert!((vol - sigma).norm() <= 1e-9 * sigma.norm(), "{name}: volume average {vol} vs multiplier {sigma}");
        assert!((0..m.num_dofs()).any(|d| m.constraints().is_fixed(d)), "{name}: the pins are prescribed DOFs");
        let a = area_normals(m.mesh(), [-0.5, -0.5], [0.5, 0.5]);
        for (n, an) in a.iter().enumerate() {
            let t = [m.thickness() * (sigma[0] * an[0] + sigma[2] * an[1]), m.thickness() * (sigma[2] * an[0] + sigma[1] * an[1])];
            let off = (m.f_int()[dof(n, 0)] - t[0]).abs().max((m.f_int()[dof(n, 1)] - t[1]).abs());
            assert!(off <= 1e-9 * largest, "{name}: node {n} at {:?}: force off the uniform traction by {off} (largest {largest})", m.mesh().nodes[n]);
        }
        let mut terms = Vec::new();
        for (c, cell) in m.mesh().cells.iter().enumerate() {
            match cell {
                Cell::Tri3(_) => terms.push(m.cell_area(c) * m.thickness() * m.outputs()[c].stress.dot(&m.outputs()[c].strain)),
                Cell::Cohesive4(_) => {
                    let law = &m.cohesive_laws()[0];
                    let hl = law.history_len();
                    let history = m.history().committed(c);
                    for p in 0..2 {
                        let opening = cohesive_opening(&rve, c, p);
                        let mut scratch = vec![0.0; hl];
                        let t = law.update(opening, 1.0, &history[p * hl..(p + 1) * hl], &mut scratch).traction;
                        terms.push(cohesive_weight(&rve, c) * (t[0] * opening[0] + t[1] * opening[1]));
                    }
                }
            }
        }
        let micro: f64 = terms.iter().sum();
        let scale: f64 = terms.iter().map(|t| t.abs()).sum();
        let macro_work = volume * sigma.dot(&e);
        assert!((macro_work - micro).abs() <= 1e-10 * scale, "{name}: V σ̄·ε̄ = {macro_work} vs {micro}");
    }
}

/// Source: central finite differences of σ̄(ε̄) by full nonlinear re-solves converge to the
/// consistent tangent as O(h²) (as for the affine and periodic BCs in homogenize_tangent.rs and
/// homogenize_periodic.rs); for an elastic cell the probes' forward differences are exact.
/// Setup: the debonding RVE (bilinear cohesive interface) under the minimal BC, loaded along x in
/// committed steps past the interface strength, then a mixed trial strain; h = 4e-6 and 1e-6.
/// Elastic: stiff inclusion, probe 1e-7.
/// Expected: interface damaged (max damage > 0.05); |C_FD − C_cond| ≤ 1e-6 |C| at h = 1e-6 and an
/// error ratio in [10, 22] (second order: 16, the band allows round-off ≈ 1e-13|σ̄|/h); elastic
/// probing = condensation to 1e-8 (round-off / (h/|ε̄|)).
#[test]
fn minimal_condensation_is_the_consistent_tangent() {
    let def = RveDefinition::new(ModelSpec {
        mesh: inclusion_cell(0.5, 0.25, 8, 3, 6, false),
        plane: Plane::Strain,
        thickness: 1.0,
        bulk_laws: vec![BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()],
        cohesive_laws: vec![],
        roles: inclusion_roles(&inclusion_cell(0.5, 0.25, 8, 3, 6, false)),
    })
    .unwrap();
    let e = Strain::new(1e-3, -0.4e-3, 0.6e-3);
    let minimal = with(&def, BoundaryCondition::Minimal);
    let cond = minimal.instantiate().evaluate(&e, 1.0).unwrap().tangent;
    let mut probing = minimal.instantiate();
    probing.set_tangent_method(TangentMethod::Probing { size: 1e-7 });
    let probe = probing.evaluate(&e, 1.0).unwrap().tangent;
    assert!(rel_diff(&probe, &cond) < 1e-8, "probing {probe} vs condensation {cond}");

    let mut rve = with(&debonding_definition(), BoundaryCondition::Minimal).instantiate();
    check_damaged_condensation_is_second_order(&mut rve, "minimal", load_past_debonding);
}

/// Source: under a prescribed average strain the uniform-traction problem (eq. 3.1) is the
/// minimal kinematic one: its traction is the multiplier (module doc of homogenize.rs). So the
/// stress-driven traction solve (`StressDrivenRve`: boundary forces of t = σ·n, strain read from
/// the boundary integral) and the strain-driven minimal solve at that strain are one incremental
/// problem and must give the same σ̄ and the same consistent tangent, through damage.
/// Setup: the debonding cell (bilinear interface), tight Newton; stress path σ̄ = s·(1, 0.2, 0.1)
/// in 26 committed steps of Δs = 4e-4: elastic to step 21, the interface softens at steps 22–23
/// and is fully separated from step 24 (the matrix still carries the load, so stress control goes
/// on); the minimal RVE follows the measured ε̄ of every step.
/// Expected: interface fully damaged at the end; σ̄_minimal = applied σ̄ to 1e-10 relative (both
/// residuals 1e-13; measured ≤ 3e-14); C_minimal = C_traction to 1e-7 relative (the traction
/// tangent is refactorized at the converged state, the condensation reuses the last Newton
/// iterate's factors, which differ by the last, quadratically small correction; measured ≤ 1.5e-9).
#[test]
fn stress_driven_traction_equals_strain_driven_minimal_through_debonding() {
    let def = debonding_definition();
    let mut traction = def.stress_driven().unwrap();
    traction.set_newton(tight_newton());
    let mut minimal = with(&def, BoundaryCondition::Minimal).instantiate();
    minimal.set_newton(tight_newton());
    let (mut worst_stress, mut worst_tangent) = (0.0f64, 0.0f64);
    for k in 1..=26 {
        let s = 4e-4 * k as f64;
        let sigma = Stress::new(s, 0.2 * s, 0.1 * s);
        let e = traction.solve(&sigma, 1.0).unwrap_or_else(|err| panic!("stress step {k}: {err}"));
        let c_traction = traction.tangent().unwrap();
        traction.commit().unwrap();
        let r = minimal.evaluate(&e, 1.0).unwrap_or_else(|err| panic!("strain step {k} (ε̄ = {e}): {err}"));
        minimal.commit(&e);
        worst_stress = worst_stress.max((r.stress - sigma).norm() / sigma.norm());
        worst_tangent = worst_tangent.max(rel_diff(&r.tangent, &c_traction));
        assert!((r.stress - sigma).norm() <= 1e-10 * sigma.norm(), "step {k}: minimal σ̄ {} vs applied {sigma}", r.stress);
        assert!(rel_diff(&r.tangent, &c_traction) <= 1e-7, "step {k}: minimal C* {} vs traction {c_traction}", r.tangent);
    }
    let damage = traction.model().outputs().iter().map(|o| o.damage).fold(0.0, f64::max);
    eprintln!("traction vs minimal over 26 steps: σ̄ within {worst_stress:.2e}, C* within {worst_tangent:.2e}, max damage {damage:.3}");
    assert!(damage >= 0.999 && max_damage(&minimal) >= 0.999, "interface not separated ({damage})");
}

/// Source: the seams of `border_cohesive` join the border to its periodic images, which only the
/// periodic BC has (like the affine refusal in homogenize_border_cohesive.rs).
/// Setup: the O-grid cell with seams across its border. Expected: `Minimal`, `Traction` and the
/// stress-driven solve are refused with a message naming border_cohesive and the BC.
#[test]
fn border_cohesive_refuses_minimal_and_traction() {
    let mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, false);
    let roles = inclusion_roles(&mesh);
    let law = multifrac::material::CohesiveLaw::RateIndependent(
        multifrac::material::RateIndependent::new(multifrac::material::Softening::Bilinear, 0.01, 2.5e-5, 100.0, 1.0, 100.0).unwrap(),
    );
    let def = RveDefinition::new(ModelSpec {
        mesh,
        plane: Plane::Strain,
        thickness: 1.0,
        bulk_laws: vec![BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()],
        cohesive_laws: vec![],
        roles,
    })
    .unwrap()
    .with_border_cohesive(law)
    .unwrap();
    for bc in [BoundaryCondition::Minimal, BoundaryCondition::Traction] {
        let e = def.clone().with_boundary_condition(bc).err().expect("refused").to_string();
        assert!(e.contains("border_cohesive") && e.contains(&format!("not the {} one", bc.name())), "{e}");
    }
    let e = def.stress_driven().err().expect("refused").to_string();
    assert!(e.contains("border_cohesive") && e.contains("traction"), "{e}");
}

/// Source: the average strain is a boundary integral over the whole box (homogenize.rs,
/// `minimal_constraint`); with a gap on the boundary the uniform traction is not
/// self-equilibrated and σ̄ would depend on the pins. Setup: a 4 × 4 grid whose right column of
/// triangles is removed while its nodes stay (the bounding box keeps its Right side, now without
/// edges), and one whose triangles at the middle of the Bottom side are removed (a notch).
/// Expected: `Minimal` and the stress-driven solve refused with a message naming the side.
#[test]
fn a_box_side_without_edges_is_refused() {
    let cut = |remove: &dyn Fn([f64; 2]) -> bool, side: &str| {
        let mut mesh = common::rectangle(4, 4, 0.0, 0.0, 1.0, 1.0);
        let centroid = |c: &Cell| {
            let n = c.nodes();
            [n.iter().map(|&k| mesh.nodes[k][0]).sum::<f64>() / 3.0, n.iter().map(|&k| mesh.nodes[k][1]).sum::<f64>() / 3.0]
        };
        let keep: Vec<Cell> = mesh.cells.iter().copied().filter(|c| !remove(centroid(c))).collect();
        mesh.cells = keep;
        mesh.cell_labels = (1..=mesh.cells.len() as u64).collect();
        mesh.element_sets.clear();
        let roles = vec![CellRole::Bulk(0); mesh.num_cells()];
        let def = RveDefinition::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 1.0, bulk_laws: vec![BulkLaw::elastic(1.0, 0.3).unwrap()], cohesive_laws: vec![], roles })
            .unwrap();
        let e = def.clone().with_boundary_condition(BoundaryCondition::Minimal).err().expect("refused").to_string();
        assert!(e.contains(&format!("of the {side} side")) && e.contains("need the whole box boundary"), "{e}");
        let e = def.stress_driven().err().expect("refused").to_string();
        assert!(e.contains(&format!("of the {side} side")), "{e}");
    };
    cut(&|x| x[0] > 0.75, "Right");
    cut(&|x| x[1] < 0.25 && (0.25..0.75).contains(&x[0]), "Bottom");
}

/// Source: the material-point contract of `Rve` that checkpoints and the nested coupling rely
/// on: a trial state is always solved from the committed one (earlier trials and a revert leave
/// no trace), and an RVE restored from `committed_state` + `committed_linearization` continues
/// exactly as the uninterrupted one (the average-strain target is set again by every solve).
/// Setup: the debonding cell under the minimal BC loaded in 8 committed steps along x; copy A
/// is restored into a fresh RVE B; both then take the steps to 5.5e-3 (through damage onset),
/// A with an extra trial at a far strain and a revert before each.
/// Expected: identical stresses, tangents and Newton iteration counts (the same solves from the
/// same state; 1e-12 allows only round-off of the bookkeeping); damage reached (> 0.3).
#[test]
fn minimal_rve_reverts_and_restores_exactly() {
    let def = with(&debonding_definition(), BoundaryCondition::Minimal);
    let mut a = def.instantiate();
    a.set_newton(tight_newton());
    for i in 1..=8 {
        let e = Strain::new(5e-4 * i as f64, 0.0, 0.0);
        a.evaluate(&e, 1.0).unwrap();
        a.commit(&e);
    }
    let (u, history, time, strain) = a.committed_state();
    let mut b = def.instantiate();
    b.set_newton(tight_newton());
    assert!(b.restore_committed_state(&u, &history, time, strain));
    assert!(b.restore_committed_linearization(a.committed_linearization().cloned()));
    for i in 9..=11 {
        let e = Strain::new(5e-4 * i as f64, 0.0, 0.0);
        a.evaluate(&Strain::new(9e-3, 1e-3, -2e-3), 1.0).unwrap();
        a.revert();
        let (ra, rb) = (a.evaluate(&e, 1.0).unwrap(), b.evaluate(&e, 1.0).unwrap());
        assert!((ra.stress - rb.stress).norm() <= 1e-12 * rb.stress.norm(), "step {i}: {} vs {}", ra.stress, rb.stress);
        assert!(rel_diff(&ra.tangent, &rb.tangent) <= 1e-12, "step {i}: {} vs {}", ra.tangent, rb.tangent);
        assert_eq!(a.last_cost().counts.newton_iterations, b.last_cost().counts.newton_iterations, "step {i}");
        a.commit(&e);
        b.commit(&e);
    }
    assert!(max_damage(&b) > 0.3, "no damage ({})", max_damage(&b));
}
