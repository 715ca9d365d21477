//! RVE test support, independent of the preprocessor: a structured square cell with one
//! circular inclusion (optionally debonding through cohesive elements on the interface),
//! classical bounds of two-phase composites, and small matrix helpers.
#![allow(dead_code)]
use multifrac::element::{CohesiveGeometry, CohesiveIntegration};
use multifrac::homogenize::{BoundaryCondition, Rve, RveDefinition};
use multifrac::material::{AllenSearcy, BulkLaw, CohesiveLaw, RateIndependent, Softening};
use multifrac::mesh::{Cell, Mesh};
use multifrac::model::{CellRole, ModelSpec};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::{Plane, Strain, Tangent};
use std::f64::consts::FRAC_PI_2;
use std::f64::consts::FRAC_PI_4;

/// Square cell `[-half, half]²` with a circular inclusion of radius `radius` at the centre.
///
/// Layout (an "O-grid"): a structured `m × m` core square of half-size `0.55·radius`, `n_in`
/// rings blending the core boundary into the circle, and `n_out` rings blending the circle into
/// the cell boundary; the circle has `4m` equally spaced vertices. With `cohesive`, the circle
/// nodes are duplicated (inclusion side / matrix side) and joined by COH2D4 elements whose
/// normal points out of the inclusion, so a positive normal opening is debonding.
///
/// Element sets: `Inclusion`, `Matrix`, `Interface` (empty without `cohesive`). Node sets:
/// `Left`, `Right`, `Bottom`, `Top` (cell boundary).
pub fn inclusion_cell(half: f64, radius: f64, m: usize, n_in: usize, n_out: usize, cohesive: bool) -> Mesh {
    let mut mesh = Mesh::default();
    let a = 0.55 * radius;
    let p = 4 * m;
    // Core grid.
    let core = |i: usize, j: usize| j * (m + 1) + i;
    for j in 0..=m {
        for i in 0..=m {
            mesh.nodes.push([-a + 2.0 * a * i as f64 / m as f64, -a + 2.0 * a * j as f64 / m as f64]);
        }
    }
    // Perimeter index k = side·m + j, s = −1 + 2j/m; side 0 is x = +a, sides follow CCW.
    let side_s = |k: usize| (k / m, -1.0 + 2.0 * (k % m) as f64 / m as f64);
    let core_perimeter = |k: usize| {
        let (side, j) = (k / m, k % m);
        match side {
            0 => core(m, j),
            1 => core(m - j, m),
            2 => core(0, m - j),
            _ => core(j, 0),
        }
    };
    let square_point = |k: usize, h: f64| {
        let (side, s) = side_s(k);
        let (x, y) = (h, h * s);
        match side {
            0 => [x, y],
            1 => [-y, x],
            2 => [-x, -y],
            _ => [y, -x],
        }
    };
    let circle_point = |k: usize| {
        let (side, s) = side_s(k);
        let theta = side as f64 * FRAC_PI_2 + FRAC_PI_4 * s;
        [radius * theta.cos(), radius * theta.sin()]
    };
    let blend = |p0: [f64; 2], p1: [f64; 2], t: f64| [(1.0 - t) * p0[0] + t * p1[0], (1.0 - t) * p0[1] + t * p1[1]];
    // Ring levels: level 0 = core boundary, level n_in = circle (inclusion side),
    // then the matrix levels n_in (matrix side of the circle) .. n_in + n_out (cell boundary).
    let mut inner_levels: Vec<Vec<usize>> = vec![(0..p).map(core_perimeter).collect()];
    for l in 1..=n_in {
        let t = l as f64 / n_in as f64;
        inner_levels.push((0..p).map(|k| push(&mut mesh, blend(square_point(k, a), circle_point(k), t))).collect());
    }
    let circle_inclusion = inner_levels[n_in].clone();
    let circle_matrix: Vec<usize> = if cohesive {
        circle_inclusion
            .iter()
            .map(|&n| {
                let x = mesh.nodes[n];
                push(&mut mesh, x)
            })
            .collect()
    } else {
        circle_inclusion.clone()
    };
    let mut outer_levels = vec![circle_matrix.clone()];
    for l in 1..=n_out {
        let t = l as f64 / n_out as f64;
        outer_levels.push((0..p).map(|k| push(&mut mesh, blend(circle_point(k), square_point(k, half), t))).collect());
    }
    mesh.node_labels = (1..=mesh.nodes.len() as u64).collect();

    let mut inclusion = Vec::new();
    let mut matrix = Vec::new();
    let mut interface = Vec::new();
    for j in 0..m {
        for i in 0..m {
            let (q0, q1, q2, q3) = (core(i, j), core(i + 1, j), core(i + 1, j + 1), core(i, j + 1));
            let tris = if (i + j) % 2 == 0 { [[q0, q1, q2], [q0, q2, q3]] } else { [[q0, q1, q3], [q1, q2, q3]] };
            for t in tris {
                inclusion.push(push_triangle(&mut mesh, t));
            }
        }
    }
    for (levels, set) in [(&inner_levels, &mut inclusion), (&outer_levels, &mut matrix)] {
        for l in 0..levels.len() - 1 {
            for k in 0..p {
                let k1 = (k + 1) % p;
                let (q0, q1, q2, q3) = (levels[l][k], levels[l][k1], levels[l + 1][k1], levels[l + 1][k]);
                let tris = if (k % m + l).is_multiple_of(2) { [[q0, q1, q2], [q0, q2, q3]] } else { [[q0, q1, q3], [q1, q2, q3]] };
                for t in tris {
                    set.push(push_triangle(&mut mesh, t));
                }
            }
        }
    }
    if cohesive {
        for k in 0..p {
            let k1 = (k + 1) % p;
            // Bottom face on the inclusion, traversed clockwise so that n = (−t_y, t_x) points
            // outwards; node 3 faces node 0, node 2 faces node 1.
            mesh.cells.push(Cell::Cohesive4([circle_inclusion[k1], circle_inclusion[k], circle_matrix[k], circle_matrix[k1]]));
            interface.push(mesh.cells.len() - 1);
        }
    }
    mesh.cell_labels = (1..=mesh.cells.len() as u64).collect();
    let on = |f: &dyn Fn([f64; 2]) -> bool| -> Vec<usize> { (0..mesh.nodes.len()).filter(|&n| f(mesh.nodes[n])).collect() };
    let tol = 1e-12 * half;
    let sets = [
        ("Left", on(&|x| (x[0] + half).abs() < tol)),
        ("Right", on(&|x| (x[0] - half).abs() < tol)),
        ("Bottom", on(&|x| (x[1] + half).abs() < tol)),
        ("Top", on(&|x| (x[1] - half).abs() < tol)),
    ];
    for (name, nodes) in sets {
        mesh.node_sets.insert(name.into(), nodes);
    }
    mesh.element_sets.insert("Inclusion".into(), inclusion);
    mesh.element_sets.insert("Matrix".into(), matrix);
    mesh.element_sets.insert("Interface".into(), interface);
    mesh
}

fn push(mesh: &mut Mesh, x: [f64; 2]) -> usize {
    mesh.nodes.push(x);
    mesh.nodes.len() - 1
}

/// Adds a triangle, reordered counter-clockwise; returns its cell index.
fn push_triangle(mesh: &mut Mesh, t: [usize; 3]) -> usize {
    let t = if mesh.signed_area(t) > 0.0 { t } else { [t[0], t[2], t[1]] };
    mesh.cells.push(Cell::Tri3(t));
    mesh.cells.len() - 1
}

/// Roles for [`inclusion_cell`]: bulk law 0 in the matrix, bulk law 1 in the inclusion,
/// cohesive law 0 on the interface.
pub fn inclusion_roles(mesh: &Mesh) -> Vec<CellRole> {
    let mut roles = vec![CellRole::Bulk(0); mesh.num_cells()];
    for &c in &mesh.element_sets["Inclusion"] {
        roles[c] = CellRole::Bulk(1);
    }
    for &c in &mesh.element_sets["Interface"] {
        roles[c] = CellRole::Cohesive(0);
    }
    roles
}

/// 2D bulk (plane-strain k = λ + μ, or the 2D k = E/(2(1−ν)) of plane stress) and shear modulus
/// of a plane isotropic tangent.
pub fn bulk_shear(c: &Tangent) -> (f64, f64) {
    (0.5 * (c[(0, 0)] + c[(0, 1)]), c[(2, 2)])
}

/// 2D Hashin–Shtrikman formula with phase `r` as reference and phase `o` of
/// fraction `f_o`: returns (k*, μ*). The softer reference gives the lower bound, the stiffer the
/// upper one.
pub fn hashin_shtrikman(reference: (f64, f64), other: (f64, f64), f_o: f64) -> (f64, f64) {
    let ((k1, m1), (k2, m2)) = (reference, other);
    let k = k1 + f_o / (1.0 / (k2 - k1) + (1.0 - f_o) / (k1 + m1));
    let mu = m1 + f_o / (1.0 / (m2 - m1) + (1.0 - f_o) * (k1 + 2.0 * m1) / (2.0 * m1 * (k1 + m1)));
    (k, mu)
}

/// Smallest eigenvalue of the symmetric part of `a` (a ≥ 0 as a quadratic form iff it is ≥ 0).
pub fn min_sym_eig(a: &Tangent) -> f64 {
    (0.5 * (a + a.transpose())).symmetric_eigenvalues().min()
}

/// `|a − b| / |b|` in the Frobenius norm.
pub fn rel_diff(a: &Tangent, b: &Tangent) -> f64 {
    (a - b).norm() / b.norm()
}

/// Unit macro strain `e_k` (engineering shear for k = 2).
pub fn unit(k: usize) -> Strain {
    let mut e = Strain::zeros();
    e[k] = 1.0;
    e
}

/// Opening `[δ_n, δ_t]` of cohesive cell `c` at its integration point `p` for the RVE's current
/// displacements (recomputed from the element geometry, independently of the assembly).
pub fn cohesive_opening(rve: &Rve, c: usize, p: usize) -> [f64; 2] {
    let model = rve.model();
    let nodes = model.mesh().cells[c].nodes();
    let x: [[f64; 2]; 4] = std::array::from_fn(|i| model.mesh().nodes[nodes[i]]);
    let u: [f64; 8] = std::array::from_fn(|i| model.u()[2 * nodes[i / 2] + i % 2]);
    let geometry = CohesiveGeometry::new(x).expect("cohesive element of the test mesh has a length");
    geometry.opening(&u, CohesiveIntegration::Lobatto.points()[p])
}

/// Integration weight (length share × thickness) of one Lobatto point of cohesive cell `c`.
pub fn cohesive_weight(rve: &Rve, c: usize) -> f64 {
    let model = rve.model();
    let nodes = model.mesh().cells[c].nodes();
    let (a, b) = (model.mesh().nodes[nodes[0]], model.mesh().nodes[nodes[1]]);
    0.5 * ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt() * model.thickness()
}

/// Stiff circular inclusion (E = 10, ν = 0.2) in a matrix (E = 1, ν = 0.3), plane strain, on
/// the unit cell with radius 0.25, bonded by bilinear rate-independent cohesive elements
/// (σ_c = 0.01, G_c = 2.5e-5, K0 = 100, β = 1, penalty 100). Pulled along x, the interface
/// reaches its strength at the poles θ = 0, π near ε̄_xx ≈ 4e-3 and debonds gradually.
pub fn debonding_definition() -> RveDefinition {
    let mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, true);
    let roles = inclusion_roles(&mesh);
    let bulk = vec![BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()];
    let law = RateIndependent::new(Softening::Bilinear, 0.01, 2.5e-5, 100.0, 1.0, 100.0).unwrap();
    RveDefinition::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 1.0, bulk_laws: bulk, cohesive_laws: vec![CohesiveLaw::RateIndependent(law)], roles }).unwrap()
}

/// The O-grid inclusion cell with an Allen–Searcy interface around the particle (the main
/// job's law scaled to a unit cell: E^C(t) = 0.5 + 0.5e^{−t}, δ = 0.01, A = 2, m = 0.2, the
/// default penalty E^C(0)/δ_n), matrix E = 1, particle E = 0.4, ν = 0.2.
pub fn damaging_definition() -> RveDefinition {
    let mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, true);
    let roles = inclusion_roles(&mesh);
    let bulk = vec![BulkLaw::elastic(1.0, 0.2).unwrap(), BulkLaw::elastic(0.4, 0.2).unwrap()];
    let prony = vec![(0.5, 1.0)];
    let penalty = AllenSearcy::initial_normal_stiffness(0.01, 0.5, &prony);
    let law = AllenSearcy::new(0.01, 0.01, [0.0, 0.0], 0.5, prony, 2.0, 0.2, penalty).unwrap();
    RveDefinition::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 1.0, bulk_laws: bulk, cohesive_laws: vec![CohesiveLaw::AllenSearcy(law)], roles }).unwrap()
}

/// [`damaging_definition`] with periodic BC and Allen–Searcy seams across the border, the same
/// law as the interface (the main job's kind of cell: tied DOFs, condensation through the tie
/// modes).
pub fn periodic_damaging_definition() -> RveDefinition {
    let prony = vec![(0.5, 1.0)];
    let law = AllenSearcy::new(0.01, 0.01, [0.0, 0.0], 0.5, prony.clone(), 2.0, 0.2, AllenSearcy::initial_normal_stiffness(0.01, 0.5, &prony)).unwrap();
    damaging_definition().with_boundary_condition(BoundaryCondition::Periodic).and_then(|d| d.with_border_cohesive(CohesiveLaw::AllenSearcy(law))).unwrap()
}

/// Tight Newton settings: the tangent comparisons divide stress errors by small strain
/// differences, so the solves are converged far below the default tolerance.
pub fn tight_newton() -> NewtonSettings {
    NewtonSettings { max_iterations: 40, residual_tol: 1e-13, max_cutbacks: 8 }
}

/// Largest damage over the cohesive cells of the last evaluation.
pub fn max_damage(rve: &Rve) -> f64 {
    rve.model().outputs().iter().map(|o| o.damage).fold(0.0, f64::max)
}

/// Loads `rve` (built from [`debonding_definition`]) along x to ε̄_xx = 4.5e-3 in nine committed
/// steps, past the interface strength at the poles, and returns the mixed trial strain beyond
/// it at which the damaged-RVE tangent tests evaluate.
pub fn load_past_debonding(rve: &mut Rve) -> Strain {
    for i in 1..=9 {
        let e = Strain::new(5e-4 * i as f64, 0.0, 0.0);
        rve.evaluate(&e, 1.0).unwrap();
        rve.commit(&e);
    }
    Strain::new(4.8e-3, 0.2e-3, 0.3e-3)
}

/// Loads `rve` (of [`debonding_definition`] under any BC) past debonding with `load` (which
/// returns the trial strain beyond it; [`load_past_debonding`] for the periodic BC) and checks
/// its condensed C* against central differences of full nonlinear re-solves at h = 4e-6 and
/// 1e-6: interface damaged (max damage > 0.05, else nothing nonlinear is tested),
/// |C_FD − C_cond| ≤ 1e-6 |C| at h = 1e-6, and the ratio of the two errors in [10, 22] (second
/// order: 16; the band allows round-off ≈ 1e-13|σ̄|/h at 1e-6). `label` names the BC.
pub fn check_damaged_condensation_is_second_order(rve: &mut Rve, label: &str, load: impl FnOnce(&mut Rve) -> Strain) {
    rve.set_newton(tight_newton());
    let e = load(rve);
    let cond = rve.evaluate(&e, 1.0).unwrap().tangent;
    let damage = max_damage(rve);
    assert!(damage > 0.05, "{label}: interface not damaged ({damage})");
    let fd = |rve: &mut Rve, h: f64| {
        let mut c = Tangent::zeros();
        for k in 0..3 {
            let sp = rve.evaluate(&(e + h * unit(k)), 1.0).unwrap().stress;
            let sm = rve.evaluate(&(e - h * unit(k)), 1.0).unwrap().stress;
            c.set_column(k, &((sp - sm) / (2.0 * h)));
        }
        c
    };
    let err = [4e-6, 1e-6].map(|h| rel_diff(&fd(rve, h), &cond));
    eprintln!("{label} damaged (max damage {damage:.3}): |C_FD − C_cond|/|C| = {err:?}");
    assert!(err[1] <= 1e-6, "{label}: condensation {cond}: {err:?}");
    assert!((10.0..=22.0).contains(&(err[0] / err[1])), "{label}: not second order: {err:?}");
}
