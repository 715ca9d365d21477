//! Periodic seams only where the material can crack (issue 30): a periodic cell whose border
//! cuts particles, with `border_cohesive`, is one tile of the tiling of *its material* — the
//! particles whole across the tile borders (no cohesive element between two particle triangles
//! of neighbouring tiles, their nodes one node), matrix–matrix seams with the `Cohesive` law and
//! matrix–particle seams with the `Adhesive` law — and `multifrac tile` builds that tiling.
//!
//! The cell is made here, not read from the repository: the preprocessor's periodic mesher
//! (multifrac_pre::mesher, `periodic = true`) on a unit square with three circular particles
//! that the border cuts (one across Left/Right, one across Bottom/Top, one over the corners, as
//! `Geometry::from_microstructure` clips periodic images) and a small rectangular particle whose
//! edge lies on the Top edge with matrix across the border (in a geometrically periodic cell the
//! two sides of a border edge are otherwise always the same phase), and the preprocessor's cohesive
//! insertion (cracking zone Phase1: `Cohesive` on every matrix edge, `Adhesive` on every
//! particle boundary, no `ParticleCohesive`).
//!
//! The reference tiling is built in this file, independently of multifrac::seams and
//! multifrac::tiling: shifted copies of the cell; across every tile border, two particle
//! triangles' edges are joined by merging their nodes (found by position), every other edge pair
//! by a COH2D4 with the law of the interface its two triangles form.
mod common;
use common::{bin, tmpdir};
use multifrac::homogenize::{Rve, RveDefinition, SeamLaws};
use multifrac::material::{BulkLaw, CohesiveLaw, RateIndependent, Softening};
use multifrac::mesh::{Cell, Mesh};
use multifrac::model::{CellRole, ModelSpec};
use multifrac::seams::{border_seams, Interface, Phases};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::{Plane, Strain, Tangent};
use multifrac_pre::cohesive::{insert_cohesive, CohesiveConfig};
use multifrac_pre::geometry::{clip_to_rect, Rect};
use multifrac_pre::mesher::{mesh_geometry, Geometry, MeshConfig};
use std::collections::BTreeMap;

fn bilinear(sigma_c: f64, g_c: f64, k0: f64) -> CohesiveLaw {
    CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Bilinear, sigma_c, g_c, k0, 1.0, k0).unwrap())
}

/// Matrix–matrix and matrix–particle laws: different strengths, so that giving a seam the
/// wrong one shows in C* once the seams soften.
fn cohesive_law() -> CohesiveLaw {
    bilinear(0.006, 2e-5, 100.0)
}
fn adhesive_law() -> CohesiveLaw {
    bilinear(0.004, 1.5e-5, 80.0)
}

/// The unit periodic cell whose border cuts three particles, with cohesive elements (see the
/// file header; element sets Phase1, Phase2, Cohesive, Adhesive) or, `inner = false`, without
/// (Phase1, Phase2: matrix and particles share their nodes, so every point where a particle
/// boundary meets the border is a node tied across the border on its particle side and
/// carrying a seam on its matrix side).
fn cut_cell_with(inner: bool) -> Mesh {
    let r = Rect::new(1.0, 1.0);
    let circle = |c: [f64; 2], radius: f64| -> Vec<[f64; 2]> {
        (0..20).map(|k| std::f64::consts::TAU * k as f64 / 20.0).map(|t| [c[0] + radius * t.cos(), c[1] + radius * t.sin()]).collect()
    };
    // Centres and radii; every periodic image that overlaps the cell gives a clipped piece.
    let discs = [([0.0, 0.45], 0.22), ([0.6, 0.0], 0.2), ([0.0, 0.0], 0.14)];
    let mut particles = Vec::new();
    for (c, radius) in discs {
        for dx in [-1.0, 0.0, 1.0] {
            for dy in [-1.0, 0.0, 1.0] {
                let piece = clip_to_rect(&circle([c[0] + dx, c[1] + dy], radius), &r);
                if piece.len() >= 3 {
                    particles.push(piece);
                }
            }
        }
    }
    // A particle whose edge runs along the Top edge, with matrix across the border (its image
    // below the Bottom edge does not overlap the cell): matrix–particle border edges.
    particles.push(vec![[0.2, 0.88], [0.32, 0.88], [0.32, 1.0], [0.2, 1.0]]);
    let cfg = MeshConfig { periodic: true, min_boundary_segments: 8, ..MeshConfig::new(0.14) };
    let (mesh, _) = mesh_geometry(&Geometry { rect: r, particles }, &cfg).expect("meshes");
    if !inner {
        return mesh;
    }
    let (mesh, report) = insert_cohesive(&mesh, &CohesiveConfig::default()).expect("cohesive insertion");
    assert!(report.cohesive > 0 && report.adhesive > 0 && report.particle_cohesive == 0, "{report:?}");
    mesh
}

/// [`cut_cell_with`] with the cohesive elements.
fn cut_cell() -> Mesh {
    cut_cell_with(true)
}

/// Roles by element sets, as an `[assign]` would give them: Phase1 → matrix (bulk 0), Phase2 →
/// particle (bulk 1), `Cohesive`/`BorderCohesive` → cohesive law 0, `Adhesive`/`BorderAdhesive`
/// → cohesive law 1. Every cell must be in exactly one of them.
fn roles_by_sets(mesh: &Mesh) -> Vec<CellRole> {
    let by_set = [
        ("Phase1", CellRole::Bulk(0)),
        ("Phase2", CellRole::Bulk(1)),
        ("Cohesive", CellRole::Cohesive(0)),
        ("BorderCohesive", CellRole::Cohesive(0)),
        ("Adhesive", CellRole::Cohesive(1)),
        ("BorderAdhesive", CellRole::Cohesive(1)),
    ];
    let mut roles = vec![None; mesh.num_cells()];
    for (set, role) in by_set {
        for &c in mesh.element_set(set).unwrap_or(&[]) {
            assert!(roles[c].is_none(), "cell {c} in two sets");
            roles[c] = Some(role);
        }
    }
    roles.into_iter().enumerate().map(|(c, r)| r.unwrap_or_else(|| panic!("cell {c} in no set"))).collect()
}

/// The RVE of `mesh` (roles by sets) with seams on its own border: `Cohesive` law on
/// matrix–matrix, `Adhesive` law on matrix–particle pairs. The seam sets a tiling carries
/// between its tiles are renamed first (their cells keep their roles), since the seams of the
/// tiling's own border take those names.
fn seamed_rve(mut mesh: Mesh) -> RveDefinition {
    let roles = roles_by_sets(&mesh);
    for k in Interface::ALL {
        if let Some(cells) = mesh.element_sets.remove(k.seam_set()) {
            mesh.element_sets.insert(format!("Inner{}", k.seam_set()), cells);
        }
    }
    let spec = ModelSpec {
        mesh,
        plane: Plane::Strain,
        thickness: 1.0,
        bulk_laws: vec![BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()],
        cohesive_laws: vec![cohesive_law(), adhesive_law()],
        roles,
    };
    RveDefinition::new(spec).unwrap().with_border_seams(SeamLaws::default().with(Interface::MatrixMatrix, cohesive_law()).with(Interface::MatrixParticle, adhesive_law())).unwrap()
}

/// Per axis, per side (minus, plus): border edges with whether their triangle is a particle.
type Sides = [[Vec<([usize; 2], bool)>; 2]; 2];

/// Triangle edges on each side of the unit box, `[axis][minus/plus]`: (nodes ordered along the
/// side, whether the triangle is a particle).
fn side_edges(mesh: &Mesh, particle: &[bool]) -> Sides {
    let mut sides: Sides = Default::default();
    for (c, cell) in mesh.cells.iter().enumerate() {
        if let Cell::Tri3(t) = cell {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                for (axis, side) in sides.iter_mut().enumerate() {
                    for (s, at) in [0.0, 1.0].into_iter().enumerate() {
                        if (mesh.nodes[a][axis] - at).abs() < 1e-12 && (mesh.nodes[b][axis] - at).abs() < 1e-12 {
                            let along = 1 - axis;
                            let e = if mesh.nodes[a][along] < mesh.nodes[b][along] { [a, b] } else { [b, a] };
                            side[s].push((e, particle[c]));
                        }
                    }
                }
            }
        }
    }
    sides
}

/// The reference 2 × 2 tiling of the unit `cell` (see the file header), with element sets
/// Phase1, Phase2, Cohesive and Adhesive (the inter-tile elements in the latter two by their
/// interface), nodes compacted after the merges.
fn whole_particle_tiling(cell: &Mesh) -> Mesh {
    let particle: Vec<bool> = (0..cell.num_cells()).map(|c| cell.element_set("Phase2").unwrap().contains(&c)).collect();
    let sides = side_edges(cell, &particle);
    let n = cell.num_nodes();
    let tile = |p: usize, q: usize| (q * 2 + p) * n;
    let mut nodes = Vec::new();
    let mut cells = Vec::new();
    let mut sets: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for q in 0..2 {
        for p in 0..2 {
            let base = tile(p, q);
            nodes.extend(cell.nodes.iter().map(|x| [x[0] + p as f64, x[1] + q as f64]));
            for (name, members) in &cell.element_sets {
                sets.entry(name.clone()).or_default().extend(members.iter().map(|&m| cells.len() + m));
            }
            cells.extend(cell.cells.iter().map(|c| match c {
                Cell::Tri3(t) => Cell::Tri3(t.map(|i| i + base)),
                Cell::Cohesive4(t) => Cell::Cohesive4(t.map(|i| i + base)),
            }));
        }
    }
    let mut merge: Vec<usize> = (0..nodes.len()).collect();
    fn root(m: &[usize], mut v: usize) -> usize {
        while m[v] != v {
            v = m[v];
        }
        v
    }
    for (axis, [minus, plus]) in sides.iter().enumerate() {
        let along = 1 - axis;
        for q in 0..2 {
            // Lower tile `a` and its neighbour `b` along `axis` (one inner border per row/column).
            let (a, b) = if axis == 0 { (tile(0, q), tile(1, q)) } else { (tile(q, 0), tile(q, 1)) };
            for &(e, pe) in plus {
                let &(f, pf) =
                    minus.iter().find(|(f, _)| (0..2).all(|k| (cell.nodes[f[k]][along] - cell.nodes[e[k]][along]).abs() < 1e-12)).expect("the cell's opposite sides match");
                let (e0, e1, f0, f1) = (a + e[0], a + e[1], b + f[0], b + f[1]);
                if pe && pf {
                    for (x, y) in [(e0, f0), (e1, f1)] {
                        let (rx, ry) = (root(&merge, x), root(&merge, y));
                        merge[rx.max(ry)] = rx.min(ry);
                    }
                } else {
                    let set = if pe || pf { "Adhesive" } else { "Cohesive" };
                    sets.entry(set.to_string()).or_default().push(cells.len());
                    cells.push(Cell::Cohesive4(if axis == 0 { [e1, e0, f0, f1] } else { [e0, e1, f1, f0] }));
                }
            }
        }
    }
    let mut index = vec![usize::MAX; nodes.len()];
    let mut m = Mesh::default();
    for v in 0..nodes.len() {
        if root(&merge, v) == v {
            index[v] = m.nodes.len();
            m.nodes.push(nodes[v]);
        }
    }
    let map = |v: usize| index[root(&merge, v)];
    m.cells = cells
        .into_iter()
        .map(|c| match c {
            Cell::Tri3(t) => Cell::Tri3(t.map(map)),
            Cell::Cohesive4(t) => Cell::Cohesive4(t.map(map)),
        })
        .collect();
    m.element_sets = sets;
    m.node_labels = (1..=m.nodes.len() as u64).collect();
    m.cell_labels = (1..=m.cells.len() as u64).collect();
    m
}

/// Edges of the particle triangles of `mesh` (node pairs, sorted).
fn particle_edges(mesh: &Mesh) -> std::collections::BTreeSet<[usize; 2]> {
    let particle: Vec<bool> = (0..mesh.num_cells()).map(|c| mesh.element_set("Phase2").is_some_and(|s| s.contains(&c))).collect();
    let mut on_particle = std::collections::BTreeSet::new();
    for (c, cell) in mesh.cells.iter().enumerate() {
        if let (Cell::Tri3(t), true) = (cell, particle[c]) {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                on_particle.insert([a.min(b), a.max(b)]);
            }
        }
    }
    on_particle
}

/// Cohesive elements of `mesh` both of whose faces lie on particle triangles (a seam through a
/// particle): a face lies on a triangle that has both its nodes.
fn faces_inside_particles(mesh: &Mesh) -> usize {
    let on_particle = particle_edges(mesh);
    let face = |a: usize, b: usize| on_particle.contains(&[a.min(b), a.max(b)]);
    mesh.cells.iter().filter(|c| matches!(c, Cell::Cohesive4(q) if face(q[0], q[1]) && face(q[2], q[3]))).count()
}

/// Seams of a cell (`seams` of `mesh`) both of whose faces lie on particle triangles: the own
/// face on the Right (Top) edge, the ghost face on the Left (Bottom) nodes the ghosts image.
fn seams_inside_particles(mesh: &Mesh, seams: &multifrac::seams::BorderSeams) -> usize {
    let on_particle = particle_edges(mesh);
    let of = |v: usize| if v < seams.num_nodes { v } else { seams.ghosts[v - seams.num_nodes].of };
    let face = |a: usize, b: usize| on_particle.contains(&[of(a).min(of(b)), of(a).max(of(b))]);
    seams.cells.iter().filter(|q| face(q[0], q[1]) && face(q[2], q[3])).count()
}

fn tight() -> NewtonSettings {
    NewtonSettings { max_iterations: 40, residual_tol: 1e-12, ..NewtonSettings::default() }
}

/// C* of the second evaluation at `e` (the converged state: see
/// homogenize_border_cohesive.rs on why not the first).
fn tangent_at(rve: &mut Rve, e: &Strain) -> Tangent {
    rve.evaluate(e, 1.0).unwrap_or_else(|err| panic!("{err} at {e:?}"));
    rve.evaluate(e, 1.0).unwrap().tangent
}

fn rel(a: &Tangent, b: &Tangent) -> f64 {
    (a - b).norm() / b.norm()
}

/// Largest damage over the cohesive cells.
fn max_damage(rve: &Rve) -> f64 {
    rve.model().outputs().iter().map(|o| o.damage).fold(0.0, f64::max)
}

/// Source: issue 30 and docs/method.md ("Cohesive seams across the periodic border"): a cell
/// with seams only where the material cracks (matrix–matrix `Cohesive` law, matrix–particle
/// `Adhesive` law, particle–particle border nodes tied to their images) is one tile of the
/// tiling of its material, so under the same periodic BC and strain history its σ̄ and C*
/// equal those of the 2 × 2 tiling built in this file (particles whole across tiles), virgin
/// and damaged; `multifrac tile` of the cell is that tiling.
/// Setup: the cut cell of this file (E = 1 / 10 matrix / particle, bilinear cohesive σ_c =
/// 0.006, adhesive σ_c = 0.004); ε̄ in 7 committed steps of (6, 2, 3)·1e-4, tight Newton (residual 1e-12).
/// Expected: the border cuts particles (the old all-seams construction puts seams through them,
/// counted > 0; the new one none, in the cell and in `multifrac tile`'s 2 × 2 block); C* of the
/// cell, of the reference tiling and of `multifrac tile`'s tiling equal to 1e-6 relative at every
/// step (the criterion; the problems are the same, so the difference is solver round-off,
/// ~1e-10, far below), with damage > 0.5 reached on the cohesive elements; and the old
/// construction's virgin C* differs from the reference by more than 1e-6, so the comparison can
/// tell the two materials apart.
#[test]
fn a_cell_cut_by_its_border_is_one_tile_of_its_material() {
    one_tile_of_its_material(cut_cell(), "cohesive", 0.5, false);
}

/// Source and expected as [`a_cell_cut_by_its_border_is_one_tile_of_its_material`], on the same
/// cell without inner cohesive elements: matrix and particle triangles share nodes, so the
/// nodes where a particle boundary meets the border are tied to their images (particle side)
/// and are the own nodes of a matrix–matrix seam or the masters of its ghosts (matrix side) —
/// the mixed case of docs/method.md — and the corner particle ties all four corners. Only the
/// seams can damage here (> 0.2 asserted).
#[test]
fn a_cell_with_nodes_tied_on_one_side_and_seamed_on_the_other_is_one_tile() {
    one_tile_of_its_material(cut_cell_with(false), "no inner cohesive", 0.2, true);
}

/// The checks of the two tests above on `cell` (`what` names it); `min_damage`: the damage the
/// strain history must reach; `mixed`: whether some seam node (own, or a ghost's master) must
/// be in a tie class.
fn one_tile_of_its_material(cell: Mesh, what: &str, min_damage: f64, mixed: bool) {
    eprintln!("{what}:");
    let reference = whole_particle_tiling(&cell);
    // The old construction: a seam on every border edge pair.
    let old = border_seams(&cell, [0.0, 0.0], [1.0, 1.0], &Phases::all_matrix(&cell)).unwrap();
    let new = border_seams(&cell, [0.0, 0.0], [1.0, 1.0], &Phases::from_sets(&cell)).unwrap();
    let (inside_old, inside_new) = (seams_inside_particles(&cell, &old), seams_inside_particles(&cell, &new));
    eprintln!(
        "cell: {} nodes, {} cells; old seams {} ({inside_old} inside particles), new seams {} ({} matrix–particle), {} tied nodes",
        cell.num_nodes(),
        cell.num_cells(),
        old.cells.len(),
        new.cells.len(),
        new.kinds.iter().filter(|&&k| k == Interface::MatrixParticle).count(),
        new.ties.len()
    );
    let n = new.num_nodes;
    let seam_nodes = new.cells.iter().flatten().map(|&v| if v < n { v } else { new.ghosts[v - n].master });
    let tied_in_seams = seam_nodes.filter(|&v| new.is_tied(v)).count();
    eprintln!("seam nodes in a tie class: {tied_in_seams}");
    assert_eq!(tied_in_seams > 0, mixed, "{tied_in_seams} seam nodes tied");
    assert!(inside_old > 0, "the border cuts no particle");
    assert_eq!(inside_new, 0);
    assert_eq!(faces_inside_particles(&reference), 0);

    // `multifrac tile` of the cell, through the binary.
    let dir = tmpdir(&format!("seams-cut-particles-{}", what.replace(' ', "-")));
    multifrac::io::write_inp_file(&dir.join("cell.inp"), &cell, Plane::Strain).unwrap();
    let o = bin().args(["tile", dir.join("cell.inp").to_str().unwrap(), "--nx", "2", "--ny", "2", "--out", dir.join("block.inp").to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let block = multifrac::io::read_mesh(&dir.join("block.inp")).unwrap().mesh;
    assert_eq!(faces_inside_particles(&block), 0, "multifrac tile put a seam through a particle");
    assert_eq!((block.num_nodes(), block.num_cells()), (reference.num_nodes(), reference.num_cells()), "tile vs reference tiling");

    let mut rves: Vec<Rve> = [seamed_rve(cell.clone()), seamed_rve(reference), seamed_rve(block)]
        .iter()
        .map(|d| {
            let mut r = d.instantiate();
            r.set_newton(tight());
            r
        })
        .collect();
    let step = Strain::new(6e-4, 2e-4, 3e-4);
    let mut worst = [0.0f64; 2];
    for k in 0..=7 {
        let e = k as f64 * step;
        let c: Vec<Tangent> = rves.iter_mut().map(|r| tangent_at(r, &e)).collect();
        let (d_cell, d_tile) = (rel(&c[0], &c[1]), rel(&c[2], &c[1]));
        eprintln!("step {k}: |C_cell − C_ref|/|C_ref| = {d_cell:.2e}, |C_tile − C_ref| = {d_tile:.2e}, C11 {:.6}, damage {:.3}", c[1][(0, 0)], max_damage(&rves[0]));
        assert!(d_cell <= 1e-6 && d_tile <= 1e-6, "step {k}: cell {d_cell:e}, tile {d_tile:e}\ncell {}\nreference {}", c[0], c[1]);
        worst = [worst[0].max(d_cell), worst[1].max(d_tile)];
        for r in rves.iter_mut() {
            r.commit(&e);
        }
    }
    let damage = max_damage(&rves[0]);
    eprintln!("worst: cell {:.2e}, tile {:.2e}; max damage {damage:.3}", worst[0], worst[1]);
    assert!(damage > min_damage, "the history did not damage the cell ({damage})");

    // The old construction, for contrast: a seam on every border edge pair, the matrix–matrix
    // law also where the border runs through a particle (what `border_cohesive = "czm"` built).
    // With the particle set renamed after the roles are taken, every triangle counts as matrix.
    let roles = roles_by_sets(&cell);
    let mut unphased = cell.clone();
    let particles = unphased.element_sets.remove("Phase2").unwrap();
    unphased.element_sets.insert("Particles".into(), particles);
    let plain = RveDefinition::new(ModelSpec {
        mesh: unphased,
        plane: Plane::Strain,
        thickness: 1.0,
        bulk_laws: vec![BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()],
        cohesive_laws: vec![cohesive_law(), adhesive_law()],
        roles,
    })
    .unwrap();
    let plain = plain.with_border_cohesive(cohesive_law()).unwrap();
    assert_eq!(plain.border_cohesive().unwrap().cells.len(), old.cells.len());
    let mut all_seams = plain.instantiate();
    let mut fresh = seamed_rve(whole_particle_tiling(&cell)).instantiate();
    let d_old = rel(&tangent_at(&mut all_seams, &Strain::zeros()), &tangent_at(&mut fresh, &Strain::zeros()));
    eprintln!("old construction, virgin: |C_old − C_ref|/|C_ref| = {d_old:.2e}");
    assert!(d_old > 1e-6, "the old construction is indistinguishable ({d_old:e})");
}

/// `multifrac homogenize FILE` → parsed JSON (exit 0 asserted).
fn homogenize(path: &std::path::Path) -> serde_json::Value {
    let o = bin().arg("homogenize").arg(path).output().unwrap();
    assert!(o.status.success(), "{}: {}", path.display(), String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Source: the `border_cohesive` forms (README, "RVE files"; docs/method.md): a table names
/// each interface's law, `true` takes the laws `[assign]` gives `Cohesive` and `Adhesive`, a
/// material name puts that law on every seam. Setup: the cut cell of this file as `cell.inp`,
/// `[assign]` Cohesive = "c" (σ_c 0.006, K0 100), Adhesive = "a" (σ_c 0.004, K0 80).
/// Expected: the table form and `true` give the same C* (the same laws in the same order, so
/// bit for bit) and equal to the library's cell with those laws (1e-12: the same problem,
/// assembled from a mesh read back exactly); the JSON counts seams by interface (some
/// matrix–particle, none particle–particle) and the tied nodes (some: the border cuts
/// particles); `border_cohesive = "c"` (law c on the matrix–particle seams too, stiffer there)
/// gives another C*, by more than 1e-6.
#[test]
fn border_cohesive_as_a_table_as_true_and_as_a_name() {
    let cell = cut_cell();
    let dir = tmpdir("seams-cut-particles-forms");
    multifrac::io::write_inp_file(&dir.join("cell.inp"), &cell, Plane::Strain).unwrap();
    let write = |name: &str, value: &str| {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(
            &path,
            format!(
                "mesh = \"cell.inp\"\nplane = \"strain\"\nbc = \"periodic\"\nborder_cohesive = {value}\n\
                 [materials.matrix]\nmodel = \"elastic\"\nE = 1.0\nnu = 0.3\n\
                 [materials.particle]\nmodel = \"elastic\"\nE = 10.0\nnu = 0.2\n\
                 [materials.c]\nmodel = \"bilinear\"\nsigma_c = 0.006\nG_c = 2e-5\nK0 = 100.0\n\
                 [materials.a]\nmodel = \"bilinear\"\nsigma_c = 0.004\nG_c = 1.5e-5\nK0 = 80.0\n\
                 [assign]\nPhase1 = \"matrix\"\nPhase2 = \"particle\"\nCohesive = \"c\"\nAdhesive = \"a\"\n"
            ),
        )
        .unwrap();
        path
    };
    let c_of = |v: &serde_json::Value| Tangent::from_fn(|i, j| v["C"][i][j].as_f64().unwrap());
    let table = homogenize(&write("table", "{ Cohesive = \"c\", Adhesive = \"a\" }"));
    let assign = homogenize(&write("assign", "true"));
    let name = homogenize(&write("name", "\"c\""));
    assert_eq!(table["C"], assign["C"]);
    let b = &table["border_cohesive"];
    let count = |k: &str| b[k].as_u64().unwrap();
    eprintln!("{b}");
    assert!(count("matrix_particle") > 0 && count("tied_nodes") > 0 && count("particle_particle") == 0, "{b}");
    assert_eq!(count("seams"), count("matrix_matrix") + count("matrix_particle"));
    let mut rve = seamed_rve(cell).instantiate();
    let library = tangent_at(&mut rve, &Strain::zeros());
    let d_lib = rel(&c_of(&table), &library);
    let d_name = rel(&c_of(&name), &c_of(&table));
    eprintln!("table vs library {d_lib:.2e}; name vs table {d_name:.2e}");
    assert!(d_lib < 1e-12, "CLI {} vs library {library}", c_of(&table));
    assert!(d_name > 1e-6, "one law everywhere is indistinguishable ({d_name:e})");
}
