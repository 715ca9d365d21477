//! Specimens whose mid-span band holds the actual microstructure (for a direct numerical
//! simulation, DNS, of what an FE² run links to RVEs): the band is tiled with square cells of
//! side `cell_size`, one centred particle per cell (the chapter-5 cell of the RVE), meshed
//! with the conforming mesher, and joined to the structured template grid outside.
//!
//! The outside grid is the one the FE² run uses (same [`TemplateConfig`]), so both runs share
//! the far field exactly. Where the band mesh puts more nodes on the band's vertical sides
//! than the grid has, each outside triangle on that side is split into a fan from its
//! opposite corner, so the mesh is conforming without hanging nodes.
//!
//! Sets: `Phase1` (band matrix), `Phase2` (particles), the band set (all band triangles), the
//! template's other sets (`Far`, `Beam`, …) and node sets (`Supports`, `Load`, `Pin`, …).
//! Cohesive insertion (zone `Phase1` by default) gives `Cohesive` and `Adhesive`; interfaces
//! between the band and the outside grid go to [`BAND_EDGE_SET`], so a run can choose whether
//! a crack may run along the band's border.
use crate::cohesive::{insert_cohesive, CohesiveConfig, CohesiveReport, COHESIVE_SET};
use crate::error::{check_positive, invalid, BadValue, InputMeshProblem, Param, PreError, Scope};
use crate::generate::{single_particle, Microstructure, Particle, SingleCell};
use crate::geometry::{Point, Rect};
use crate::mesher::{mesh_geometry_with_border_points, Geometry, MeshConfig, MATRIX_SET, PARTICLE_SET};
use crate::sets::add_boundary_sets;
use crate::templates::{build_specimen, Specimen, TemplateConfig, TemplateMesh};
use multifrac::mesh::{Cell, Mesh};
use std::collections::{BTreeMap, HashMap};

/// Element set of the interfaces between the band and the outside grid.
pub const BAND_EDGE_SET: &str = "BandEdge";

/// A specimen with a microstructure band.
#[derive(Debug, Clone, PartialEq)]
pub struct BandConfig {
    /// Specimen and grid outside the band: structured, `band_width` set, no notch.
    pub template: TemplateConfig,
    /// Side of the square cell; must divide the band width and the specimen height.
    pub cell_size: f64,
    /// Particle area fraction of each cell.
    pub fraction: f64,
    /// Particle shape (the cell of `kind = "single"` RVEs).
    pub shape: SingleCell,
    /// Mesher settings inside the band (use the RVE's, so both resolve the cell alike).
    pub mesh: MeshConfig,
    /// Interface insertion; `None` = a plain two-phase mesh.
    pub cohesive: Option<CohesiveConfig>,
}

/// What [`build_band_specimen`] made.
#[derive(Debug, Clone, PartialEq)]
pub struct BandReport {
    /// Cells across the band and along its height.
    pub cells: [usize; 2],
    /// The band rectangle.
    pub band: Rect,
    /// The particles placed (one per cell).
    pub particles: Vec<Particle>,
    /// Triangles of the band mesh.
    pub band_triangles: usize,
    /// Outside triangles split into fans at the band's sides.
    pub split_outside: usize,
    pub cohesive: Option<CohesiveReport>,
    /// Interfaces moved from `Cohesive` to [`BAND_EDGE_SET`].
    pub band_edge: usize,
}

/// Builds the specimen with its band meshed as tiled cells.
pub fn build_band_specimen(cfg: &BandConfig) -> Result<(Mesh, BandReport), PreError> {
    cfg.mesh.validate()?;
    let template_param = |name| Param::new(Scope::Template, name);
    check_positive(Param::new(Scope::Band, "cell_size"), cfg.cell_size)?;
    if cfg.template.mesh != TemplateMesh::Structured {
        return Err(invalid(template_param("mesh"), BadValue::UnstructuredBandTemplate));
    }
    let bw = cfg.template.band_width.ok_or_else(|| invalid(template_param("band_width"), BadValue::NoBandWidth))?;
    if let Specimen::ThreePointBending { notch: Some(n), .. } = cfg.template.specimen {
        return Err(invalid(template_param("notch_width"), BadValue::NotchInBand { width: n.width, depth: n.depth }));
    }
    let cell = single_particle(cfg.cell_size, cfg.fraction, cfg.shape).map_err(|e| e.rescoped(Scope::Single, Scope::Band))?;
    let template = build_specimen(&cfg.template)?;
    let band_cells = template.element_set(&cfg.template.band_set).ok_or_else(|| PreError::MissingSet(cfg.template.band_set.clone()))?;
    let mut in_band = vec![false; template.cells.len()];
    for &e in band_cells {
        in_band[e] = true;
    }
    let band_nodes: Vec<Point> = band_cells.iter().flat_map(|&e| template.cells[e].nodes().iter().map(|&v| template.nodes[v]).collect::<Vec<_>>()).collect();
    let b = crate::geometry::bbox(&band_nodes);
    let band = Rect { x0: b[0], y0: b[1], x1: b[2], y1: b[3] };
    let cells = match (tile_count(band.width(), cfg.cell_size), tile_count(band.height(), cfg.cell_size)) {
        (Some(nx), Some(ny)) => [nx, ny],
        _ => return Err(invalid(Param::new(Scope::Band, "cell_size"), BadValue::NotADivisor { cell_size: cfg.cell_size, width: bw, height: band.height() })),
    };
    let p0 = cell.particles[0];
    let particles: Vec<Particle> = (0..cells[1])
        .flat_map(|j| (0..cells[0]).map(move |i| (i, j)))
        .map(|(i, j)| Particle { center: [band.x0 + p0.center[0] + i as f64 * cfg.cell_size, band.y0 + p0.center[1] + j as f64 * cfg.cell_size], ..p0 })
        .collect();
    let micro = Microstructure { rect: band, particles: particles.clone() };
    let geo = Geometry::from_microstructure(&micro, &cfg.mesh);
    // Grid nodes on the band outline must be band-mesh nodes (supports, load, grid lines).
    let on_outline = |p: &Point| (p[0] == band.x0 || p[0] == band.x1 || p[1] == band.y0 || p[1] == band.y1) && band.contains(*p);
    let extra: Vec<Point> = band_nodes.iter().copied().filter(|p| on_outline(p)).collect();
    let (bm, _) = mesh_geometry_with_border_points(&geo, &cfg.mesh, &extra)?;
    let spec = crate::sets::bounding_rect(&template);
    let tol = 1e-9 * spec.width().max(spec.height());
    let (mut mesh, split_outside) = join(&template, &in_band, &bm, &band, &cfg.template.band_set, tol)?;
    add_boundary_sets(&mut mesh, &spec, tol);
    let band_triangles = bm.cells.len();
    let (mesh, cohesive, band_edge) = match &cfg.cohesive {
        Some(c) => {
            let (mut m, r) = insert_cohesive(&mesh, c)?;
            let moved = split_band_edge(&mut m, &cfg.template.band_set);
            (m, Some(r), moved)
        }
        None => (mesh, None, 0),
    };
    Ok((mesh, BandReport { cells, band, particles, band_triangles, split_outside, cohesive, band_edge }))
}

/// Number of cells of side `c` in `len`, if `c` divides it.
fn tile_count(len: f64, c: f64) -> Option<usize> {
    let n = (len / c).round();
    (n >= 1.0 && (n * c - len).abs() <= 1e-6 * c).then_some(n as usize)
}

/// Outside template cells plus the band mesh, conforming: grid nodes on the band outline are
/// merged with the band nodes there, and outside triangles with band nodes inside their
/// side on the outline become fans. Returns the mesh and the number of split triangles.
fn join(t: &Mesh, in_band: &[bool], bm: &Mesh, band: &Rect, band_set: &str, tol: f64) -> Result<(Mesh, usize), PreError> {
    let outline: Vec<usize> = (0..bm.nodes.len()).filter(|&i| near_outline(&bm.nodes[i], band, tol)).collect();
    // The band node at a grid node on the outline (the grid nodes were inserted there).
    let on_band = |p: Point| -> Option<usize> {
        if !near_outline(&p, band, tol) {
            return None;
        }
        outline.iter().copied().find(|&i| (bm.nodes[i][0] - p[0]).abs() <= tol && (bm.nodes[i][1] - p[1]).abs() <= tol)
    };
    // Band-mesh nodes on each vertical side, sorted by y (candidates for fans).
    let side = |x: f64| -> Vec<(f64, usize)> {
        let mut v: Vec<(f64, usize)> = bm.nodes.iter().enumerate().filter(|(_, p)| (p[0] - x).abs() <= tol).map(|(i, p)| (p[1], i)).collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let sides = [(band.x0, side(band.x0)), (band.x1, side(band.x1))];
    let mut nodes = bm.nodes.clone();
    let mut map = vec![usize::MAX; t.nodes.len()];
    let mut map_node = |v: usize, nodes: &mut Vec<Point>| -> usize {
        if map[v] == usize::MAX {
            let p = t.nodes[v];
            map[v] = match on_band(p) {
                Some(i) => i,
                None => {
                    nodes.push(p);
                    nodes.len() - 1
                }
            };
        }
        map[v]
    };
    let mut cells: Vec<Cell> = bm.cells.clone();
    // Template cell → its new cells.
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); t.cells.len()];
    let mut split = 0;
    for (e, c) in t.cells.iter().enumerate() {
        if in_band[e] {
            continue;
        }
        let Cell::Tri3(tri) = c else { return Err(PreError::InvalidMesh(InputMeshProblem::NotATriangle { label: t.cell_labels[e] })) };
        let tri = tri.map(|v| map_node(v, &mut nodes));
        let fan = (0..3).find_map(|k| {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            sides.iter().find_map(|(x, list)| {
                let (pa, pb) = (nodes[a], nodes[b]);
                if (pa[0] - x).abs() > tol || (pb[0] - x).abs() > tol {
                    return None;
                }
                let (lo, hi) = (pa[1].min(pb[1]), pa[1].max(pb[1]));
                let mut mid: Vec<usize> = list.iter().filter(|(y, _)| *y > lo + tol && *y < hi - tol).map(|&(_, i)| i).collect();
                if pa[1] > pb[1] {
                    mid.reverse();
                }
                (!mid.is_empty()).then_some((k, mid))
            })
        });
        match fan {
            None => {
                children[e].push(cells.len());
                cells.push(Cell::Tri3(tri));
            }
            Some((k, mid)) => {
                split += 1;
                let apex = tri[(k + 2) % 3];
                let chain: Vec<usize> = std::iter::once(tri[k]).chain(mid).chain(std::iter::once(tri[(k + 1) % 3])).collect();
                for w in chain.windows(2) {
                    children[e].push(cells.len());
                    cells.push(Cell::Tri3([w[0], w[1], apex]));
                }
            }
        }
    }
    let band_ids: Vec<usize> = (0..bm.cells.len()).collect();
    let mut element_sets = BTreeMap::new();
    for (name, set) in &t.element_sets {
        if name == band_set {
            continue;
        }
        let mut s: Vec<usize> = Vec::new();
        if set.iter().any(|&e| in_band[e]) {
            s.extend(&band_ids);
        }
        s.extend(set.iter().flat_map(|&e| children[e].iter().copied()));
        s.sort_unstable();
        element_sets.insert(name.clone(), s);
    }
    element_sets.insert(band_set.to_string(), band_ids);
    for name in [MATRIX_SET, PARTICLE_SET] {
        if let Some(s) = bm.element_set(name) {
            element_sets.insert(name.to_string(), s.to_vec());
        }
    }
    let mut node_sets = BTreeMap::new();
    for (name, set) in &t.node_sets {
        let mut s = Vec::with_capacity(set.len());
        for &v in set {
            let p = t.nodes[v];
            let i = match on_band(p) {
                Some(i) => i,
                None if map[v] != usize::MAX => map[v],
                _ => return Err(PreError::InvalidMesh(InputMeshProblem::NodeSetInBand { set: name.clone(), at: p })),
            };
            s.push(i);
        }
        s.sort_unstable();
        s.dedup();
        node_sets.insert(name.clone(), s);
    }
    let mesh = Mesh { node_labels: (1..=nodes.len() as u64).collect(), cell_labels: (1..=cells.len() as u64).collect(), nodes, cells, node_sets, element_sets };
    Ok((mesh, split))
}

fn near_outline(p: &Point, r: &Rect, tol: f64) -> bool {
    let inside = p[0] >= r.x0 - tol && p[0] <= r.x1 + tol && p[1] >= r.y0 - tol && p[1] <= r.y1 + tol;
    inside && ((p[0] - r.x0).abs() <= tol || (p[0] - r.x1).abs() <= tol || (p[1] - r.y0).abs() <= tol || (p[1] - r.y1).abs() <= tol)
}

/// Moves the `Cohesive` elements with a triangle outside the band on one side into
/// [`BAND_EDGE_SET`]; returns how many.
fn split_band_edge(mesh: &mut Mesh, band_set: &str) -> usize {
    let mut band = vec![false; mesh.cells.len()];
    for &e in mesh.element_set(band_set).unwrap_or(&[]) {
        band[e] = true;
    }
    // Owner triangles of each edge (after insertion, faces of a cohesive element are edges
    // of exactly one triangle each).
    let mut owner: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (e, c) in mesh.cells.iter().enumerate() {
        if let Cell::Tri3(t) = c {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                owner.entry((a.min(b), a.max(b))).or_default().push(e);
            }
        }
    }
    let Some(coh) = mesh.element_sets.get(COHESIVE_SET).cloned() else { return 0 };
    let outside_face = |a: usize, b: usize| owner.get(&(a.min(b), a.max(b))).is_some_and(|v| v.iter().any(|&e| !band[e]));
    let (edge, keep): (Vec<usize>, Vec<usize>) = coh.into_iter().partition(|&e| match mesh.cells[e] {
        Cell::Cohesive4([b0, b1, t1, t0]) => outside_face(b0, b1) || outside_face(t0, t1),
        Cell::Tri3(_) => false,
    });
    let n = edge.len();
    if n > 0 {
        mesh.element_sets.insert(COHESIVE_SET.to_string(), keep);
        mesh.element_sets.insert(BAND_EDGE_SET.to_string(), edge);
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cohesive::ADHESIVE_SET;
    use crate::geometry::contains;
    use std::f64::consts::PI;

    /// The comparison beam of examples/fe2_vs_dns, reduced: span 100, height 25, overhang 5,
    /// grid 5, band 5 wide → one column of 5 cells of side 5.
    fn cfg(cell: f64, band: f64, grid: f64) -> BandConfig {
        let mut template = TemplateConfig::new(Specimen::ThreePointBending { span: 100.0, height: 25.0, overhang: 5.0, notch: None }, grid);
        template.band_width = Some(band);
        let mut mesh = MeshConfig::new(cell / 2.5);
        mesh.growth_rate = 1.7;
        mesh.min_boundary_segments = 12;
        BandConfig { template, cell_size: cell, fraction: 0.2, shape: SingleCell::Circle, mesh, cohesive: None }
    }

    fn tri(m: &Mesh, e: usize) -> [usize; 3] {
        match m.cells[e] {
            Cell::Tri3(t) => t,
            Cell::Cohesive4(_) => panic!("element {e} is cohesive"),
        }
    }

    fn centroid(m: &Mesh, t: [usize; 3]) -> Point {
        let p = t.map(|i| m.nodes[i]);
        [(p[0][0] + p[1][0] + p[2][0]) / 3.0, (p[0][1] + p[1][1] + p[2][1]) / 3.0]
    }

    /// Conformity by counting (source: a triangulation of a polygon has every interior edge
    /// in exactly two triangles and every boundary edge in one; a hanging node leaves an
    /// edge in one triangle off the outline). Setup: 2 × 10 cells of side 2.5 in a band 5
    /// wide, grid 2.5, band mesh max size 1 (two or more band nodes per grid edge on the
    /// sides, so fans are needed). Expected: triangle areas sum to the specimen area 110 × 25
    /// (overlaps or holes would change it; tolerance 1e-9 relative is rounding), no edge in
    /// three triangles, single-use edges only on the outline, all triangles counter-clockwise.
    #[test]
    fn joined_mesh_is_conforming() {
        let (m, r) = build_band_specimen(&cfg(2.5, 5.0, 2.5)).unwrap();
        assert_eq!(r.cells, [2, 10]);
        assert!(r.split_outside > 0, "the band mesh is finer than the grid: fans expected");
        let mut area = 0.0;
        let mut uses: HashMap<(usize, usize), usize> = HashMap::new();
        for e in 0..m.cells.len() {
            let t = tri(&m, e);
            let a = m.signed_area(t);
            assert!(a > 0.0, "element {e} is not counter-clockwise (area {a})");
            area += a;
            for k in 0..3 {
                let (p, q) = (t[k], t[(k + 1) % 3]);
                *uses.entry((p.min(q), p.max(q))).or_default() += 1;
            }
        }
        assert!((area - 110.0 * 25.0).abs() < 1e-9 * 2750.0, "area {area}");
        let outline = Rect::new(110.0, 25.0);
        for (&(p, q), &n) in &uses {
            assert!(n <= 2, "edge used {n} times");
            if n == 1 {
                assert!(
                    near_outline(&m.nodes[p], &outline, 1e-9) && near_outline(&m.nodes[q], &outline, 1e-9),
                    "free edge {:?}–{:?} inside the specimen (hanging node)",
                    m.nodes[p],
                    m.nodes[q]
                );
            }
        }
    }

    /// Tiling and phases (source: the cell definition — one centred particle per cell of
    /// area fraction φ; the mesher's polygon has the circle's exact area and is a set of
    /// constraint edges, so the Phase2 triangles of each cell fill it exactly). Setup: as in
    /// the conformity test, φ = 0.2. Expected: 20 particles, centres at the cell centres;
    /// per cell the Phase2 area is φ·c² = 1.25 to 1e-9 relative (rounding: exact only if the
    /// boundary is conforming, a jagged boundary would be off by a triangle fraction);
    /// Phase2 centroids inside their particle polygon, Phase1 centroids outside all; Phase1
    /// ∪ Phase2 = the band set, inside the band rectangle; Far holds the rest.
    #[test]
    fn cells_tiled_phases_right() {
        let c = cfg(2.5, 5.0, 2.5);
        let (m, r) = build_band_specimen(&c).unwrap();
        assert_eq!(r.particles.len(), 20);
        let band = r.band;
        assert_eq!([band.x0, band.x1, band.y0, band.y1], [52.5, 57.5, 0.0, 25.0]);
        let polys = Geometry::from_microstructure(&Microstructure { rect: band, particles: r.particles.clone() }, &c.mesh).particles;
        let mut per_cell = vec![0.0; 20];
        for (k, p) in r.particles.iter().enumerate() {
            let (i, j) = (k % 2, k / 2);
            assert!((p.center[0] - (52.5 + 2.5 * (i as f64 + 0.5))).abs() < 1e-12 && (p.center[1] - 2.5 * (j as f64 + 0.5)).abs() < 1e-12);
        }
        let cell_of = |x: Point| ((x[0] - 52.5) / 2.5).floor() as usize + 2 * (x[1] / 2.5).floor() as usize;
        for &e in m.element_set(PARTICLE_SET).unwrap() {
            let x = centroid(&m, tri(&m, e));
            let k = cell_of(x);
            assert!(contains(&polys[k], x), "Phase2 element {e} outside particle {k}");
            per_cell[k] += m.signed_area(tri(&m, e));
        }
        for a in per_cell {
            assert!((a - 0.2 * 6.25).abs() < 1e-9, "particle area {a}, expected {}", 0.2 * 6.25);
        }
        let matrix = m.element_set(MATRIX_SET).unwrap();
        for &e in matrix {
            let x = centroid(&m, tri(&m, e));
            assert!(band.contains(x) && !polys.iter().any(|p| contains(p, x)), "Phase1 element {e} at {x:?}");
        }
        let mut phases: Vec<usize> = [matrix, m.element_set(PARTICLE_SET).unwrap()].concat();
        phases.sort_unstable();
        assert_eq!(phases, m.element_set("Midline").unwrap());
        let far = m.element_set("Far").unwrap();
        assert_eq!(far.len() + phases.len(), m.cells.len());
        assert!(far.iter().all(|&e| {
            let x = centroid(&m, tri(&m, e))[0];
            x < band.x0 || x > band.x1
        }));
        assert_eq!(m.element_set("Beam").unwrap().len(), m.cells.len());
        // The particle radius is the cell's: π r² = φ c².
        assert!((PI * r.particles[0].a.powi(2) - 1.25).abs() < 1e-12);
    }

    /// Cohesive only in the band (source: Algorithm 1 with zone Phase1 = band matrix; the
    /// outside grid is not in the zone). Setup: reduced beam, one column of 5 cells of side
    /// 5, grid 5. Expected: every interface node in the band rectangle; Adhesive present (one
    /// ring per particle); `BandEdge` interfaces have both faces on x = 52.5 or x = 57.5;
    /// node sets at the template points: Load at (55, 25), Supports at (5, 0) and (105, 0),
    /// with every copy of a split node included.
    #[test]
    fn cohesive_only_in_band_and_node_sets_kept() {
        let mut c = cfg(5.0, 5.0, 5.0);
        c.cohesive = Some(CohesiveConfig::default());
        let (m, r) = build_band_specimen(&c).unwrap();
        assert_eq!(r.cells, [1, 5]);
        let rep = r.cohesive.unwrap();
        assert!(rep.cohesive > 0 && rep.adhesive > 0);
        assert!(r.band_edge > 0);
        let band = r.band;
        let mut n_coh = 0;
        for cell in &m.cells {
            if let Cell::Cohesive4(q) = cell {
                n_coh += 1;
                for &v in q {
                    let p = m.nodes[v];
                    assert!(p[0] >= band.x0 - 1e-9 && p[0] <= band.x1 + 1e-9, "interface node at {p:?} outside the band");
                }
            }
        }
        assert_eq!(n_coh, rep.cohesive + rep.adhesive);
        assert_eq!(m.element_set(COHESIVE_SET).unwrap().len() + r.band_edge, rep.cohesive);
        assert!(m.element_set(ADHESIVE_SET).unwrap().len() == rep.adhesive);
        for &e in m.element_set(BAND_EDGE_SET).unwrap() {
            let Cell::Cohesive4(q) = m.cells[e] else { panic!() };
            let xs = q.map(|v| m.nodes[v][0]);
            assert!(xs.iter().all(|x| (x - 52.5).abs() < 1e-9) || xs.iter().all(|x| (x - 57.5).abs() < 1e-9), "band edge interface at x = {xs:?}");
        }
        let at = |set: &str| -> Vec<Point> { m.node_set(set).unwrap().iter().map(|&v| m.nodes[v]).collect() };
        let load = at("Load");
        assert!(load.len() > 1, "the load point lies on the cracking band: all its copies are in Load");
        assert!(load.iter().all(|p| (p[0] - 55.0).abs() < 1e-9 && (p[1] - 25.0).abs() < 1e-9));
        let sup = at("Supports");
        assert_eq!(sup.len(), 2);
        assert!(sup.contains(&[5.0, 0.0]) && sup.contains(&[105.0, 0.0]));
    }

    /// Bad input names its key: a cell that does not divide the band, a template without a
    /// band.
    #[test]
    fn bad_cell_size_and_missing_band_are_located() {
        let key = |e: &PreError| match e {
            PreError::InvalidValue { param, .. } => param.to_string(),
            e => panic!("expected InvalidValue, got {e}"),
        };
        let e = build_band_specimen(&cfg(2.0, 5.0, 2.5)).unwrap_err();
        assert_eq!(key(&e), "band.cell_size", "{e}");
        let mut c = cfg(2.5, 5.0, 2.5);
        c.template.band_width = None;
        let e = build_band_specimen(&c).unwrap_err();
        assert_eq!(key(&e), "template.band_width", "{e}");
        let mut c = cfg(2.5, 5.0, 2.5);
        c.fraction = 0.9;
        let e = build_band_specimen(&c).unwrap_err();
        assert_eq!(key(&e), "band.fraction", "{e}");
    }
}
