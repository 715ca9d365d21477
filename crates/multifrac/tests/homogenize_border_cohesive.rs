//! Periodic RVE cells with cohesive seams across the border (`border_cohesive`,
//! crate::seams): the cell is one tile of its tiling (C* and σ̄ of the cell equal those of its
//! 2 × 2 tiling, virgin and damaged), cracks cross the border (a weak line meeting the Top and
//! Bottom edges separates the cell completely), the series-spring closed form of a homogeneous
//! cell, independence of the anchor node, and the errors.
mod common_rve;
use common_rve::{inclusion_cell, inclusion_roles, rel_diff, tight_newton};
use multifrac::homogenize::{BoundaryCondition, Rve, RveDefinition, SeamLaws};
use multifrac::material::{BulkLaw, CohesiveLaw, RateIndependent, Softening};
use multifrac::mesh::{Cell, Mesh};
use multifrac::model::{CellRole, ModelSpec};
use multifrac::seams::{border_seams, Interface, Phases};
use multifrac::voigt::{isotropic_tangent, Plane, Strain, Tangent};

fn bilinear(sigma_c: f64, g_c: f64, k0: f64) -> CohesiveLaw {
    CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Bilinear, sigma_c, g_c, k0, 1.0, k0).unwrap())
}

/// Structured `nx × ny` grid on `[0, lx] × [0, ly]` (each square split along its rising
/// diagonal). With `weak = Some(i)` the vertical grid line `x = lx·i/nx` (0 < i < nx) is a crack
/// path: its nodes, including the two on the Bottom and Top edges, are duplicated (left copy for
/// the squares left of it, right copy for those right of it) and joined by COH2D4 elements with
/// bottom face on the left copies and normal +x. Element sets `Bulk`, `Weak`.
fn grid_cell(nx: usize, ny: usize, lx: f64, ly: f64, weak: Option<usize>) -> Mesh {
    let mut m = Mesh::default();
    // Index of the left and right copy of each grid point (the same node off the weak line).
    let mut index = Vec::with_capacity((nx + 1) * (ny + 1));
    for j in 0..=ny {
        for i in 0..=nx {
            let x = [lx * i as f64 / nx as f64, ly * j as f64 / ny as f64];
            m.nodes.push(x);
            let left = m.nodes.len() - 1;
            if weak == Some(i) {
                m.nodes.push(x);
            }
            index.push([left, m.nodes.len() - 1]);
        }
    }
    // Node at grid point (i, j) as seen from the square in column `square`.
    let node = |i: usize, j: usize, square: usize| index[j * (nx + 1) + i][usize::from(weak == Some(i) && square == i)];
    let mut bulk = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let q = [node(i, j, i), node(i + 1, j, i), node(i + 1, j + 1, i), node(i, j + 1, i)];
            for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                m.cells.push(Cell::Tri3(t));
                bulk.push(m.cells.len() - 1);
            }
        }
    }
    let mut weak_cells = Vec::new();
    if let Some(i) = weak {
        for j in 0..ny {
            let (l0, l1, r0, r1) = (index[j * (nx + 1) + i][0], index[(j + 1) * (nx + 1) + i][0], index[j * (nx + 1) + i][1], index[(j + 1) * (nx + 1) + i][1]);
            m.cells.push(Cell::Cohesive4([l1, l0, r0, r1]));
            weak_cells.push(m.cells.len() - 1);
        }
    }
    m.node_labels = (1..=m.nodes.len() as u64).collect();
    m.cell_labels = (1..=m.cells.len() as u64).collect();
    m.element_sets.insert("Bulk".into(), bulk);
    m.element_sets.insert("Weak".into(), weak_cells);
    m
}

/// Roles of [`grid_cell`]: bulk law 0, cohesive law 0 on the weak line.
fn grid_roles(m: &Mesh) -> Vec<CellRole> {
    m.cells.iter().map(|c| if matches!(c, Cell::Tri3(_)) { CellRole::Bulk(0) } else { CellRole::Cohesive(0) }).collect()
}

/// The `nt × nt` tiling of `cell` built here, independently of crate::seams: shifted copies
/// of the cell (no node shared between tiles) and, on every edge between two tiles, a COH2D4
/// with cohesive law `law` whose bottom face is the left (lower) tile's edge and whose top face
/// is the matching edge of the right (upper) tile, found by coordinates.
fn tiling(cell: &Mesh, roles: &[CellRole], nt: usize, law: usize) -> (Mesh, Vec<CellRole>) {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &cell.nodes {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let period = [hi[0] - lo[0], hi[1] - lo[1]];
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    // Triangle edges on each side of the cell, nodes ordered along the side: [axis][minus/plus].
    let mut sides: [[Vec<[usize; 2]>; 2]; 2] = Default::default();
    for c in &cell.cells {
        if let Cell::Tri3(t) = c {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                for axis in 0..2 {
                    for (s, at) in [lo[axis], hi[axis]].into_iter().enumerate() {
                        if close(cell.nodes[a][axis], at) && close(cell.nodes[b][axis], at) {
                            let along = 1 - axis;
                            sides[axis][s].push(if cell.nodes[a][along] < cell.nodes[b][along] { [a, b] } else { [b, a] });
                        }
                    }
                }
            }
        }
    }
    let n = cell.nodes.len();
    let tile = |p: usize, q: usize| (q * nt + p) * n;
    let mut m = Mesh::default();
    let mut r = Vec::new();
    for q in 0..nt {
        for p in 0..nt {
            m.nodes.extend(cell.nodes.iter().map(|x| [x[0] + p as f64 * period[0], x[1] + q as f64 * period[1]]));
            let base = tile(p, q);
            m.cells.extend(cell.cells.iter().map(|c| match c {
                Cell::Tri3(t) => Cell::Tri3(t.map(|i| i + base)),
                Cell::Cohesive4(t) => Cell::Cohesive4(t.map(|i| i + base)),
            }));
            r.extend_from_slice(roles);
        }
    }
    for (axis, [minus, plus]) in sides.iter().enumerate() {
        let along = 1 - axis;
        for q in 0..nt {
            for p in 0..nt - 1 {
                // Lower tile `a` and its neighbour `b` along `axis`.
                let (a, b) = if axis == 0 { (tile(p, q), tile(p + 1, q)) } else { (tile(q, p), tile(q, p + 1)) };
                for e in plus {
                    let f = minus
                        .iter()
                        .find(|f| close(cell.nodes[f[0]][along], cell.nodes[e[0]][along]) && close(cell.nodes[f[1]][along], cell.nodes[e[1]][along]))
                        .expect("the cell's opposite sides match");
                    let (e0, e1, f0, f1) = (a + e[0], a + e[1], b + f[0], b + f[1]);
                    m.cells.push(Cell::Cohesive4(if axis == 0 { [e1, e0, f0, f1] } else { [e0, e1, f1, f0] }));
                    r.push(CellRole::Cohesive(law));
                }
            }
        }
    }
    m.node_labels = (1..=m.nodes.len() as u64).collect();
    m.cell_labels = (1..=m.cells.len() as u64).collect();
    (m, r)
}

/// `|σ_a − σ_b|` relative to `scale`, and `|C_a − C_b| / |C_b|`, of two responses.
fn compare(a: &Rve, b: &Rve, scale: f64) -> (f64, f64) {
    let (ra, rb) = (a.last_response().unwrap(), b.last_response().unwrap());
    ((ra.stress - rb.stress).norm() / scale, rel_diff(&ra.tangent, &rb.tangent))
}

/// `|C_a − C_b| / |C_b|` of the first evaluation at `e` of both RVEs.
fn compare_fresh(a: &mut Rve, b: &mut Rve, e: &Strain) -> f64 {
    let ra = a.evaluate(e, 1.0).unwrap_or_else(|err| panic!("cell at {e:?}: {err}"));
    let rb = b.evaluate(e, 1.0).unwrap_or_else(|err| panic!("tiling at {e:?}: {err}"));
    rel_diff(&ra.tangent, &rb.tangent)
}

/// Largest damage of the cells in `cells`.
fn damage_of(rve: &Rve, cells: &[usize]) -> f64 {
    cells.iter().map(|&c| rve.model().outputs()[c].damage).fold(0.0, f64::max)
}

/// Source: docs/method.md §5 — with cohesive seams across its border the periodic cell is one
/// tile of its tiling; in the N × N tiling (cohesive elements on every inter-tile edge and seams
/// on its own border) the cell-periodic field is an equilibrium state, and the solution of both
/// problems is unique here, so σ̄ and C* per unit volume are the cell's.
/// Setup: (1) the debonding inclusion cell of common_rve (unit cell, stiff inclusion E = 10 in a
/// matrix E = 1, bilinear interface σ_c = 0.01, G_c = 2.5e-5, K0 = 100) with the interface law
/// on the border, ε̄ up to (5, 1, 2)·1e-3; (2) a 6 × 6 grid cell (E = 1, ν = 0.25) with a weak
/// vertical line (bilinear σ_c = 0.02, G_c = 4e-4, K0 = 100) that meets the Top and Bottom
/// edges, border law σ_c = 0.03, G_c = 1e-3, ε̄ up to (20, 35, 5)·1e-3, so that the weak line
/// opens under ε̄_xx and the Top/Bottom seams themselves soften under ε̄_yy (softening slopes
/// ≤ 0.5, below the bulk stiffness: no snap-back under strain control). Each against its 2 × 2
/// tiling built in this file. Virgin (ε̄ = 0) and then 10 committed steps along the path, tight
/// Newton; damage asserted > 0.3 on the inner cohesive elements, > 0.1 on the seams in case 2.
/// Expected: C* and σ̄ equal to 1e-10 relative at every step (the problems are the same; the
/// difference is solver round-off amplified by the conditioning). C* is taken from a second
/// evaluation at the converged state: the first one condenses with the factors of the last
/// Newton iterate, whose O(last correction) error differs between the two problems (printed).
#[test]
fn the_cell_has_the_tangent_and_stress_of_its_2x2_tiling_virgin_and_damaged() {
    let interface = bilinear(0.01, 2.5e-5, 100.0);
    let inclusion_mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, true);
    let inclusion = (
        inclusion_roles(&inclusion_mesh),
        inclusion_mesh,
        vec![BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()],
        interface.clone(),
        interface,
        Strain::new(5e-4, 1e-4, 2e-4),
    );
    let grid_mesh = grid_cell(6, 6, 1.0, 1.0, Some(3));
    let grid =
        (grid_roles(&grid_mesh), grid_mesh, vec![BulkLaw::elastic(1.0, 0.25).unwrap()], bilinear(0.02, 4e-4, 100.0), bilinear(0.03, 1e-3, 100.0), Strain::new(2e-3, 3.5e-3, 5e-4));
    for (case, (roles, mesh, bulk, inner, border, step)) in [inclusion, grid].into_iter().enumerate() {
        let cell = RveDefinition::new(ModelSpec {
            mesh: mesh.clone(),
            plane: Plane::Strain,
            thickness: 1.0,
            bulk_laws: bulk.clone(),
            cohesive_laws: vec![inner.clone()],
            roles: roles.clone(),
        })
        .unwrap()
        .with_border_cohesive(border.clone())
        .unwrap();
        let (tiled_mesh, tiled_roles) = tiling(&mesh, &roles, 2, 1);
        let tiled = RveDefinition::new(ModelSpec {
            mesh: tiled_mesh,
            plane: Plane::Strain,
            thickness: 1.0,
            bulk_laws: bulk,
            cohesive_laws: vec![inner, border.clone()],
            roles: tiled_roles,
        })
        .unwrap()
        .with_border_cohesive(border)
        .unwrap();
        assert!((tiled.area() - 4.0 * cell.area()).abs() < 1e-12 * tiled.area());
        let (mut a, mut b) = (cell.instantiate(), tiled.instantiate());
        a.set_newton(tight_newton());
        b.set_newton(tight_newton());
        let mut worst: (f64, f64) = (0.0, 0.0);
        let mut worst_first = 0.0f64;
        for k in 0..=10 {
            let e = k as f64 * step;
            // The second evaluation starts from the converged trial state, so Newton stops at
            // once and condensation factorizes the converged tangent instead of reusing the last
            // iterate's factors (whose difference, ≈ 1e-9 here, is not the same in both problems).
            let first = compare_fresh(&mut a, &mut b, &e);
            worst_first = worst_first.max(first);
            let (ra, _) = (a.evaluate(&e, 1.0).unwrap(), b.evaluate(&e, 1.0).unwrap());
            let scale = (ra.tangent.norm() * e.norm()).max(f64::MIN_POSITIVE);
            let (ds, dc) = compare(&a, &b, scale);
            assert!(ds <= 1e-10 && dc <= 1e-10, "case {case} step {k}: |Δσ̄|/|σ̄| = {ds:e}, |ΔC*|/|C*| = {dc:e}\ncell {}\ntiling {}", ra.tangent, b.last_response().unwrap().tangent);
            // The volume average of the bulk stress is σ̄ too (the seams have no area and the
            // tractions on the border are periodic): divergence theorem, to solver round-off.
            assert!((a.volume_average_stress() - a.boundary_stress()).norm() <= 1e-9 * scale.max(1e-300), "case {case} step {k}");
            worst = (worst.0.max(ds), worst.1.max(dc));
            a.commit(&e);
            b.commit(&e);
        }
        let seams = &cell.border_cohesive().unwrap().cells;
        let inner_cells: Vec<usize> = (0..cell.mesh().num_cells()).filter(|c| matches!(cell.mesh().cells[*c], Cell::Cohesive4(_)) && !seams.contains(c)).collect();
        let (d_inner, d_seams) = (damage_of(&a, &inner_cells), damage_of(&a, seams));
        eprintln!(
            "case {case}: max damage inner {d_inner:.3}, seams {d_seams:.3}; worst |Δσ̄| {:.2e}, |ΔC*| {:.2e} (first evaluation, reused factors: {worst_first:.2e})",
            worst.0, worst.1
        );
        assert!(d_inner > 0.3, "case {case}: inner cohesive elements not damaged ({d_inner})");
        if case == 1 {
            assert!(d_seams > 0.1, "seams not damaged ({d_seams})");
        }
    }
}

/// Plane-strain isotropic compliance and the closed-form C* of a homogeneous cell with
/// isotropic cohesive lines (stiffness `kv` per length on the vertical lines, `kh` on the
/// horizontal ones, each in series per period) — see the derivation in the header of
/// `a_homogeneous_cell_with_elastic_seams_has_the_series_spring_tangent`.
fn series_spring(e: f64, nu: f64, lx: f64, ly: f64, kv: f64, kh: f64) -> Tangent {
    let s = isotropic_tangent(Plane::Strain, e, nu).try_inverse().unwrap();
    let d = Tangent::from_diagonal(&Strain::new(1.0 / (kv * lx), 1.0 / (kh * ly), 1.0 / (kv * lx) + 1.0 / (kh * ly)));
    (s + d).try_inverse().unwrap()
}

/// Source: closed form, derived here. A homogeneous cell `Lx × Ly` whose only cohesive
/// elements are the seams (isotropic stiffness K per length: bilinear law below its strength,
/// β = 1, penalty = K0) is the tiling of a plate cut by straight lines x = i·Lx and y = j·Ly into
/// springs. A uniform stress σ is in equilibrium with traction σ·n continuous across the lines;
/// the bulk strains by Sσ, and the lines jump by [u]_v = σ·e_x/K and [u]_h = σ·e_y/K. With a
/// rigid rotation ω the field u = (Sσ + W)x + Σ jumps is periodic with macro strain ε̄ iff
/// Lx(Sσ + W)e_x + [u]_v = Lx ε̄ e_x and Ly(Sσ + W)e_y + [u]_h = Ly ε̄ e_y, i.e. ε̄ = Sσ + Dσ
/// with D = diag(1/(K Lx), 1/(K Ly), 1/(K Lx) + 1/(K Ly)) (the shear rows fix ω): C* = (S + D)⁻¹.
/// The fields are piecewise linear, so the CST/COH2D4 discretization is exact.
/// Setup: 4 × 2 grid on 1 × 0.5 (Lx ≠ Ly, so the diagonal of D is not isotropic), E = 7,
/// ν = 0.3, plane strain, K = 50 and K = 1e6 (the stiff-seam limit C* → C: |C* − C|/|C| ≈
/// |C|·|D| ≈ 9.4 × 3e-6 ≈ 3e-5 there, asserted below 1e-4), ε̄ = (1, −0.4, 0.6)·1e-3 (openings
/// ≪ δ₀ = σ_c/K).
/// Expected: C* and σ̄ = C*ε̄ to 1e-10 relative (one linear solve; round-off × conditioning
/// K/E ≤ 1e6 stays below 1e-10 in the norm).
#[test]
fn a_homogeneous_cell_with_elastic_seams_has_the_series_spring_tangent() {
    let (e_mod, nu, lx, ly) = (7.0, 0.3, 1.0, 0.5);
    let mesh = grid_cell(4, 2, lx, ly, None);
    let roles = grid_roles(&mesh);
    for k in [50.0, 1e6] {
        let law = bilinear(1.0, 1.0, k);
        let def = RveDefinition::new(ModelSpec {
            mesh: mesh.clone(),
            plane: Plane::Strain,
            thickness: 1.0,
            bulk_laws: vec![BulkLaw::elastic(e_mod, nu).unwrap()],
            cohesive_laws: vec![],
            roles: roles.clone(),
        })
        .unwrap()
        .with_border_cohesive(law)
        .unwrap();
        let mut rve = def.instantiate();
        let e = Strain::new(1e-3, -0.4e-3, 0.6e-3);
        let r = rve.evaluate(&e, 1.0).unwrap();
        let expected = series_spring(e_mod, nu, lx, ly, k, k);
        let (dc, ds) = (rel_diff(&r.tangent, &expected), (r.stress - expected * e).norm() / (expected * e).norm());
        eprintln!("K = {k}: |ΔC*|/|C*| = {dc:.2e}, |Δσ̄|/|σ̄| = {ds:.2e}");
        assert!(dc < 1e-10 && ds < 1e-10, "K = {k}: C* {} expected {expected}", r.tangent);
        if k > 1e5 {
            let bulk = isotropic_tangent(Plane::Strain, e_mod, nu);
            assert!(rel_diff(&r.tangent, &bulk) < 1e-4, "stiff seams: C* {} vs bulk {bulk}", r.tangent);
        }
    }
}

/// Source: docs/method.md §5 (cracks may cross the border of a `border_cohesive` cell) and the
/// closed form of the test above for the fully separated state. Setup: 8 × 8 unit grid cell,
/// stiff bulk (E = 100, ν = 0.2, plane strain), the only weak path the vertical line x = 0.5
/// (bilinear σ_c = 0.1, G_c = 0.005, K0 = 1e3: δ_f = 2G_c/σ_c = 0.1, softening slope ≈ 1 ≪ E, so
/// strain control does not snap back), which meets the Top and Bottom edges; border law strong
/// (σ_c = 10, G_c = 1, K0 = 1e3: the bulk stress stays ≤ σ_c/100). ε̄_xx driven to 0.12 in 24
/// committed steps, beyond complete separation (opening ≈ ε̄_xx·Lx > δ_f).
/// The same mesh and loading with plain periodic ties and with the affine BC.
/// Expected, with border_cohesive: virgin C* equal to the series-spring closed form (weak line and
/// seams in series, 1e-10); at the end every weak element fully damaged, C11 ≤ 1e-3 of virgin
/// (left: the regularization 1e-8·K0 of separated points), and C22 = 1/(S22 + 1/(K_b Ly)) of the
/// separated cell (σ_xx increments vanish; plane strain S22 = (1 − ν²)/E) to 1e-6 — within 7 % of
/// virgin (λ + 2μ against E/(1 − ν²): 0.9375 for ν = 0.2). With plain periodic ties and with the
/// affine BC the crack's ends are held closed at the border (all duplicates there move together
/// or sit on ε̄·x), so C11 stays above 0.05 of virgin (stress locking).
#[test]
fn a_crack_crosses_the_border_only_with_border_cohesive() {
    let (e_mod, nu) = (100.0, 0.2);
    let mesh = grid_cell(8, 8, 1.0, 1.0, Some(4));
    let roles = grid_roles(&mesh);
    let weak_law = bilinear(0.1, 0.005, 1e3);
    let base = || {
        RveDefinition::new(ModelSpec {
            mesh: mesh.clone(),
            plane: Plane::Strain,
            thickness: 1.0,
            bulk_laws: vec![BulkLaw::elastic(e_mod, nu).unwrap()],
            cohesive_laws: vec![weak_law.clone()],
            roles: roles.clone(),
        })
        .unwrap()
    };
    let seamed = base().with_border_cohesive(bilinear(10.0, 1.0, 1e3)).unwrap();
    let drive = |def: &RveDefinition| -> (Tangent, Tangent, Rve) {
        let mut rve = def.instantiate();
        let virgin = rve.evaluate(&Strain::zeros(), 1.0).unwrap().tangent;
        for k in 1..=24 {
            let e = Strain::new(0.005 * k as f64, 0.0, 0.0);
            rve.evaluate(&e, 1.0).unwrap_or_else(|err| panic!("step {k}: {err}"));
            rve.commit(&e);
        }
        let end = rve.evaluate(&Strain::new(0.12, 0.0, 0.0), 1.0).unwrap().tangent;
        (virgin, end, rve)
    };
    let (virgin, end, rve) = drive(&seamed);
    let closed = series_spring(e_mod, nu, 1.0, 1.0, 1.0 / (1.0 / 1e3 + 1.0 / 1e3), 1e3);
    assert!(rel_diff(&virgin, &closed) < 1e-10, "virgin C* {virgin} vs series springs {closed}");
    let weak = &seamed.mesh().element_sets["Weak"];
    let least = weak.iter().map(|&c| rve.model().outputs()[c].damage).fold(1.0, f64::min);
    assert!(least >= 1.0 - 1e-12, "weak line not fully separated (least damage {least})");
    let c22_separated = 1.0 / ((1.0 - nu * nu) / e_mod + 1.0 / 1e3);
    let (r11, r22) = (end[(0, 0)] / virgin[(0, 0)], end[(1, 1)] / virgin[(1, 1)]);
    eprintln!(
        "border_cohesive: C11 {:.4e} → {:.4e} (ratio {r11:.2e}), C22 {:.4} → {:.4} (ratio {r22:.4}, separated closed form {c22_separated:.4})",
        virgin[(0, 0)],
        end[(0, 0)],
        virgin[(1, 1)],
        end[(1, 1)]
    );
    assert!(r11 <= 1e-3, "C11 ratio {r11}");
    assert!((end[(1, 1)] - c22_separated).abs() <= 1e-6 * c22_separated && r22 > 0.93, "C22 {} vs {c22_separated}", end[(1, 1)]);
    for (name, def) in [("periodic", base().with_boundary_condition(BoundaryCondition::Periodic).unwrap()), ("affine", base())] {
        let (v, end, _) = drive(&def);
        let r11 = end[(0, 0)] / v[(0, 0)];
        eprintln!("{name}: C11 {:.4e} → {:.4e} (ratio {r11:.3}), C22 ratio {:.3}", v[(0, 0)], end[(0, 0)], end[(1, 1)] / v[(1, 1)]);
        assert!(r11 > 0.05, "{name}: C11 ratio {r11}: the crack should be locked at the border");
    }
}

/// Source: crate::seams — the total internal force of the cell is zero and every free node
/// (with its ghosts) is in equilibrium, so the anchor's reaction vanishes and σ̄, C* do not
/// depend on which node removes the translation. Setup: the debonding inclusion cell with the
/// interface law on the border, loaded in 9 committed steps along (5, 1, 2)·1e-4 into debonding;
/// then a trial at (4.8, 1.0, 1.9)·1e-3. Anchors: the default (the node closest to the centre),
/// the top-right corner (own node of a Right and a Top seam), a Right-edge node, and an interior
/// matrix node; tight Newton, C* from a second evaluation at the converged state (see the tiling
/// test). Expected: σ̄ and C* equal to 1e-10 relative for all anchors (same problem, solver
/// round-off); the anchor's reaction below 1e-10 of the force scale |σ̄|·L; damage > 0.1. A Left
/// node (the master of a ghost) and an index past the mesh are refused, naming the node.
#[test]
fn the_anchor_node_does_not_change_stress_or_tangent() {
    let mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, true);
    let roles = inclusion_roles(&mesh);
    let law = bilinear(0.01, 2.5e-5, 100.0);
    let base = || {
        RveDefinition::new(ModelSpec {
            mesh: mesh.clone(),
            plane: Plane::Strain,
            thickness: 1.0,
            bulk_laws: vec![BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()],
            cohesive_laws: vec![law.clone()],
            roles: roles.clone(),
        })
        .unwrap()
    };
    let closest = |x: [f64; 2]| {
        (0..mesh.num_nodes()).min_by(|&a, &b| {
            let d = |n: usize| (mesh.nodes[n][0] - x[0]).hypot(mesh.nodes[n][1] - x[1]);
            d(a).total_cmp(&d(b))
        })
    };
    let (corner, right, interior, left) = (closest([0.5, 0.5]).unwrap(), closest([0.5, 0.1]).unwrap(), closest([0.3, -0.35]).unwrap(), closest([-0.5, 0.1]).unwrap());
    assert!((mesh.nodes[right][0] - 0.5).abs() < 1e-12 && (mesh.nodes[interior][0] - 0.5).abs() > 0.05 && (mesh.nodes[interior][1] + 0.5).abs() > 0.05);
    let defs = [
        base().with_border_cohesive(law.clone()).unwrap(),
        base().with_border_cohesive_anchored(law.clone(), corner).unwrap(),
        base().with_border_cohesive_anchored(law.clone(), right).unwrap(),
        base().with_border_cohesive_anchored(law.clone(), interior).unwrap(),
    ];
    let anchors: Vec<usize> = defs.iter().map(|d| d.border_cohesive().unwrap().anchor).collect();
    assert_eq!(anchors[1..], [corner, right, interior]);
    assert!(!anchors[1..].contains(&anchors[0]));
    let trial = Strain::new(4.8e-3, 1.0e-3, 1.9e-3);
    let results: Vec<(f64, Rve)> = defs
        .iter()
        .map(|d| {
            let mut rve = d.instantiate();
            rve.set_newton(tight_newton());
            for k in 1..=9 {
                let e = k as f64 * Strain::new(5e-4, 1e-4, 2e-4);
                rve.evaluate(&e, 1.0).unwrap();
                rve.commit(&e);
            }
            rve.evaluate(&trial, 1.0).unwrap();
            rve.evaluate(&trial, 1.0).unwrap();
            let a = d.border_cohesive().unwrap().anchor;
            let f = rve.model().f_int();
            (f[2 * a].hypot(f[2 * a + 1]) / rve.last_response().unwrap().stress.norm(), rve)
        })
        .collect();
    let scale = results[0].1.last_response().unwrap().stress.norm();
    for (k, (reaction, rve)) in results.iter().enumerate() {
        let (ds, dc) = compare(rve, &results[0].1, scale);
        eprintln!("anchor {}: |Δσ̄| {ds:.2e}, |ΔC*| {dc:.2e}, anchor reaction / |σ̄| {reaction:.2e}", anchors[k]);
        assert!(ds <= 1e-10 && dc <= 1e-10 && *reaction <= 1e-10, "anchor {}: {ds:e} {dc:e} {reaction:e}", anchors[k]);
    }
    let damage = results[0].1.model().outputs().iter().map(|o| o.damage).fold(0.0, f64::max);
    assert!(damage > 0.1, "not damaged ({damage})");
    let err = base().with_border_cohesive_anchored(law.clone(), left).err().expect("a master cannot anchor").to_string();
    assert!(err.contains(&format!("node {} cannot be the anchor", left + 1)), "{err}");
    let err = base().with_border_cohesive_anchored(law, mesh.num_nodes()).err().expect("out of range").to_string();
    assert!(err.contains("is not a node of the mesh"), "{err}");
}

/// Source: the API contract of crate::seams / RveDefinition::with_border_cohesive (located,
/// typed errors; exact bookkeeping). Setup: a 4 × 4 unit grid cell, with and without one Top
/// node moved off its Bottom partner's abscissa. Expected: the moved mesh is refused with the
/// first unmatched edge (the Bottom edge under the moved node) named by node labels and
/// coordinates; on the good mesh the seams get the
/// law appended (index 0 here: the cell has no other cohesive law), 8 seam cells labelled 33–40
/// in the set `BorderCohesive` with role Cohesive(0), 10 ghosts (5 Left, 5 Bottom nodes) labelled
/// 26–35; `Periodic` keeps the seams, `Affine`, a second `with_border_cohesive` and a mesh that
/// already has a set of that name (case-insensitive) are refused.
#[test]
fn seam_bookkeeping_and_errors() {
    let law = bilinear(1.0, 1.0, 50.0);
    let elastic = || vec![BulkLaw::elastic(1.0, 0.3).unwrap()];
    let mut moved = grid_cell(4, 4, 1.0, 1.0, None);
    let top = (0..moved.num_nodes()).find(|&n| moved.nodes[n] == [0.5, 1.0]).unwrap();
    moved.nodes[top][0] = 0.55;
    let roles = grid_roles(&moved);
    let err = RveDefinition::new(ModelSpec { mesh: moved, plane: Plane::Strain, thickness: 1.0, bulk_laws: elastic(), cohesive_laws: vec![], roles })
        .unwrap()
        .with_border_cohesive(law.clone())
        .err()
        .expect("refused")
        .to_string();
    // The first unpaired edge in order along the side is the Bottom one under the moved node.
    assert!(err.contains("border edge from node 2 at (0.25, 0) to node 3 at (0.5, 0) on the Bottom edge has no partner on the Top edge"), "{err}");

    let mesh = grid_cell(4, 4, 1.0, 1.0, None);
    let roles = grid_roles(&mesh);
    let def = RveDefinition::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 1.0, bulk_laws: elastic(), cohesive_laws: vec![], roles })
        .unwrap()
        .with_border_cohesive(law.clone())
        .unwrap();
    let b = def.border_cohesive().unwrap().clone();
    assert_eq!((b.laws.clone(), def.spec().cohesive_laws.len(), &def.spec().cohesive_laws[0]), (vec![(Interface::MatrixMatrix, 0)], 1, &law));
    assert_eq!(b.cells, (32..40).collect::<Vec<_>>());
    assert_eq!(def.mesh().element_sets["BorderCohesive"], b.cells);
    assert!(b.cells.iter().all(|&c| def.spec().roles[c] == CellRole::Cohesive(0) && matches!(def.mesh().cells[c], Cell::Cohesive4(_))));
    assert_eq!(def.mesh().cell_labels[32..], (33..=40).collect::<Vec<u64>>()[..]);
    assert_eq!(b.ghosts, (25..35).collect::<Vec<_>>());
    assert_eq!(def.mesh().node_labels[25..], (26..=35).collect::<Vec<u64>>()[..]);
    assert_eq!(def.boundary_condition(), BoundaryCondition::Periodic);
    let def = def.with_boundary_condition(BoundaryCondition::Periodic).unwrap();
    assert!(def.border_cohesive().is_some());
    let err = def.clone().with_boundary_condition(BoundaryCondition::Affine).err().expect("affine refused").to_string();
    assert!(err.contains("need the periodic boundary condition"), "{err}");
    let err = def.with_border_cohesive(law.clone()).err().expect("twice refused").to_string();
    assert!(err.contains("already has cohesive seams"), "{err}");
    let mut named = grid_cell(4, 4, 1.0, 1.0, None);
    named.element_sets.insert("bordercohesive".into(), vec![0]);
    let roles = grid_roles(&named);
    let err = RveDefinition::new(ModelSpec { mesh: named, plane: Plane::Strain, thickness: 1.0, bulk_laws: elastic(), cohesive_laws: vec![], roles })
        .unwrap()
        .with_border_cohesive(law)
        .err()
        .expect("set name taken")
        .to_string();
    assert!(err.contains("already has an element set `BorderCohesive`"), "{err}");
}

/// Source: issue 30 — the main job's cell (examples/meshes/rve_circle_periodic.inp, one circle
/// that does not touch the border) must keep the seams it had before seams followed the phases,
/// so the main job's results stay as they were. Expected: the cell has particles (a non-empty
/// Phase2), and the seams by phases are exactly those of a seam on every border edge pair
/// (same cells, ghosts, order), all matrix–matrix, nothing tied; its 2 × 2 tiling merges no node.
#[test]
fn the_main_jobs_cell_keeps_a_matrix_seam_on_every_border_edge() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/meshes/rve_circle_periodic.inp");
    let mesh = multifrac::io::read_mesh(&path).unwrap().mesh;
    assert!(mesh.element_set("Phase2").is_some_and(|s| !s.is_empty()));
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &mesh.nodes {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let phased = border_seams(&mesh, lo, hi, &Phases::from_sets(&mesh)).unwrap();
    let plain = border_seams(&mesh, lo, hi, &Phases::all_matrix(&mesh)).unwrap();
    assert!(!phased.cells.is_empty());
    assert_eq!(phased, plain);
    assert!(phased.kinds.iter().all(|&k| k == Interface::MatrixMatrix) && phased.ties.is_empty() && phased.pairs.is_empty());
    let tiled = multifrac::tiling::tile_periodic_cell(&mesh, 2, 2).unwrap();
    assert_eq!(tiled.num_nodes(), 4 * mesh.num_nodes());
    assert!(!tiled.element_sets.contains_key("BorderAdhesive"));
}

/// Source: issue 30 / docs/method.md — particle–particle border edge pairs of a cell whose
/// particles do not crack are tied, u(x⁺) = u(x⁻) + ε̄·(x⁺ − x⁻), "as under plain periodic BCs".
/// Setup: the debonding inclusion cell of common_rve (its own inner interface law, bilinear
/// σ_c = 0.01) with every triangle in `Phase2`, so that every border pair is particle–particle:
/// `with_border_seams` puts no seam and ties the whole border (the four corners one class),
/// against the same cell under `bc = "periodic"` (edge ties, corners on ε̄·x). ε̄ up to
/// (5, 1, 2)·1e-3 in 10 committed steps, damaging the inner interface. Expected: no seam, the
/// 17 Right/Top/corner nodes of the 32 on the border tied (the rest are the class roots); σ̄ and C* equal to 1e-10 at every step (the same
/// periodic problem; the two differ only in which node holds the translation). And a cell that
/// has seams of an interface without a law is refused, naming the interface and its sets.
#[test]
fn tied_particle_borders_are_plain_periodic_and_a_missing_law_is_named() {
    let interface = bilinear(0.01, 2.5e-5, 100.0);
    let mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, true);
    let roles = inclusion_roles(&mesh);
    let spec = |mesh: Mesh| ModelSpec {
        mesh,
        plane: Plane::Strain,
        thickness: 1.0,
        bulk_laws: vec![BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()],
        cohesive_laws: vec![interface.clone()],
        roles: roles.clone(),
    };
    let mut all_particles = mesh.clone();
    let triangles: Vec<usize> = (0..mesh.num_cells()).filter(|&c| matches!(mesh.cells[c], Cell::Tri3(_))).collect();
    all_particles.element_sets.insert("Phase2".into(), triangles);
    let tied = RveDefinition::new(spec(all_particles)).unwrap().with_border_seams(SeamLaws::default()).unwrap();
    let plain = RveDefinition::new(spec(mesh.clone())).unwrap().with_boundary_condition(BoundaryCondition::Periodic).unwrap();
    let b = tied.border_cohesive().unwrap();
    let on_border = (0..mesh.num_nodes()).filter(|&n| mesh.nodes[n].iter().any(|&x| (x.abs() - 0.5).abs() < 1e-12)).count();
    // The slaves: the Right and Top nodes between the corners and three of the four corners
    // (the Left/Bottom nodes and one corner are the roots): (n − 2) + (n − 2) + 3 of the 4(n − 1)
    // border nodes, n = 9 per side.
    assert!(b.cells.is_empty() && b.ghosts.is_empty() && b.laws.is_empty());
    assert_eq!((b.tied.len(), on_border), (7 + 7 + 3, 32));
    let (mut a, mut p) = (tied.instantiate(), plain.instantiate());
    a.set_newton(tight_newton());
    p.set_newton(tight_newton());
    let step = Strain::new(5e-4, 1e-4, 2e-4);
    let mut worst: f64 = 0.0;
    for k in 0..=10 {
        let e = k as f64 * step;
        compare_fresh(&mut a, &mut p, &e);
        let ra = a.evaluate(&e, 1.0).unwrap();
        p.evaluate(&e, 1.0).unwrap();
        let scale = (ra.tangent.norm() * e.norm()).max(f64::MIN_POSITIVE);
        let (ds, dc) = compare(&a, &p, scale);
        assert!(ds <= 1e-10 && dc <= 1e-10, "step {k}: |Δσ̄| {ds:e}, |ΔC*| {dc:e}");
        worst = worst.max(ds).max(dc);
        a.commit(&e);
        p.commit(&e);
    }
    let interface_cells = &mesh.element_sets["Interface"];
    let damage = damage_of(&a, interface_cells);
    eprintln!("{} border nodes tied of {on_border}; worst difference {worst:.2e}; interface damage {damage:.3}", b.tied.len());
    assert!(damage > 0.3, "interface not damaged ({damage})");

    let err = RveDefinition::new(spec(mesh)).unwrap().with_border_seams(SeamLaws::default()).err().expect("no law for the seams").to_string();
    assert!(
        err.contains("border edge pairs are matrix–matrix interfaces (seams in the set `BorderCohesive`; inside the cell the set `Cohesive`), but no law is given for them"),
        "{err}"
    );
}
