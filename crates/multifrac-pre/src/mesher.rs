//! Conforming triangle mesher: constrained Delaunay triangulation (spade) of the RVE with
//! every particle boundary as constraint edges, Delaunay-refined to a minimum angle, and graded
//! by a size field `h(x) = min(h_max, h_i + (g − 1)·d_i(x))` that grows with rate `g` away from
//! each particle boundary (`h_i` its boundary segment length, `d_i` the graph distance).
//! Before meshing, the particle outlines are conditioned ([`condition_particles`]) so that no
//! two constraint edges meet below the angle target: refinement cannot split an input angle,
//! so this is what makes the minimum angle hold for every triangle.
//! With `periodic`, opposite edges get nodes at the same positions (`crate::periodic_border`):
//! the mesh is rebuilt with every border node mirrored until refinement adds none.
use crate::error::{check, check_integer, check_positive, MeshingFailure, Param, PreError, Range, Scope};
use crate::geometry::{bbox, clip_to_rect, contains, cut_sharp_vertices, flatten_border_contacts, make_ccw, perimeter, polygon_distance, resample, signed_area, Point, Rect};
use crate::periodic_border::{pair_border_vertices, BorderSides};
use multifrac::mesh::{Cell, Mesh};
use spade::{AngleLimit, ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation};
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};

/// Name of the matrix element set.
pub const MATRIX_SET: &str = "Phase1";
/// Name of the particle element set.
pub const PARTICLE_SET: &str = "Phase2";

/// Largest accepted `min_boundary_segments` (more would only exhaust memory).
pub const MAX_BOUNDARY_SEGMENTS: usize = 100_000;

/// Mesher parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshConfig {
    /// Largest allowed edge length.
    pub max_size: f64,
    /// Size growth per unit distance away from particle boundaries, in (1, 2).
    pub growth_rate: f64,
    /// Minimum angle the refinement enforces, in [20°, 33°].
    pub min_angle_deg: f64,
    /// Each particle boundary gets at least this many segments (≥ 3).
    pub min_boundary_segments: usize,
    /// Give opposite edges nodes at the same positions, so that the mesh can carry periodic
    /// boundary conditions ([`multifrac::periodic`]).
    pub periodic: bool,
}

impl MeshConfig {
    /// Defaults: growth 1.3, 25° minimum angle, 24 segments per particle, not periodic.
    pub fn new(max_size: f64) -> Self {
        MeshConfig { max_size, growth_rate: 1.3, min_angle_deg: 25.0, min_boundary_segments: 24, periodic: false }
    }

    /// Checks every key; the error names it (`mesh.<key>`).
    pub fn validate(&self) -> Result<(), PreError> {
        let p = |name| Param::new(Scope::Mesh, name);
        check_positive(p("max_size"), self.max_size)?;
        check(p("growth_rate"), self.growth_rate, Range::open(1.0, 2.0))?;
        check(p("min_angle_deg"), self.min_angle_deg, Range::closed(20.0, 33.0))?;
        check_integer(p("min_boundary_segments"), self.min_boundary_segments as u64, 3, Some(MAX_BOUNDARY_SEGMENTS as u64))
    }
}

/// What to mesh: a rectangle and disjoint particle polygons inside it (edges on the border
/// allowed, e.g. particles clipped by the RVE border).
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    pub rect: Rect,
    pub particles: Vec<Vec<Point>>,
}

impl Geometry {
    /// Polygons of generated particles with `max(24, min_segments, ⌈perimeter / max_size⌉)`
    /// vertices each (24 keeps the area-preserving polygon within the packing margin); a
    /// particle crossing the border gives the pieces of its periodic images clipped to the RVE.
    pub fn from_microstructure(m: &crate::generate::Microstructure, cfg: &MeshConfig) -> Self {
        let r = m.rect;
        let mut particles = Vec::new();
        for p in &m.particles {
            let n = ((p.perimeter() / cfg.max_size).ceil() as usize).max(cfg.min_boundary_segments).max(24);
            let poly = p.polygon(n);
            let b = bbox(&poly);
            if b[0] >= r.x0 && b[1] >= r.y0 && b[2] <= r.x1 && b[3] <= r.y1 {
                particles.push(poly);
                continue;
            }
            for o in crate::generate::IMAGE_OFFSETS {
                let (dx, dy) = (o[0] * r.width(), o[1] * r.height());
                if b[2] + dx <= r.x0 || b[0] + dx >= r.x1 || b[3] + dy <= r.y0 || b[1] + dy >= r.y1 {
                    continue;
                }
                let shifted: Vec<Point> = poly.iter().map(|q| [q[0] + dx, q[1] + dy]).collect();
                let piece = clip_to_rect(&shifted, &r);
                if piece.len() >= 3 {
                    particles.push(piece);
                }
            }
        }
        Geometry { rect: r, particles }
    }
}

/// Quality figures of a mesh ("size" is the longest edge of a triangle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshStats {
    pub num_nodes: usize,
    pub num_triangles: usize,
    pub min_angle_deg: f64,
    pub mean_angle_deg: f64,
    /// Mean over triangles of each triangle's smallest angle (the mean of all angles is 60°).
    pub mean_min_angle_deg: f64,
    pub min_size: f64,
    pub mean_size: f64,
    pub max_size: f64,
    /// Largest and mean ratio of the sizes of two edge-adjacent triangles (triangles whose
    /// edges have the same end coordinates, so duplicated nodes count as shared).
    pub max_neighbour_ratio: f64,
    pub mean_neighbour_ratio: f64,
    /// Changes made to the particle geometry before meshing (zero when the stats are
    /// computed from a mesh alone, [`mesh_stats`]).
    pub conditioning: ConditionReport,
}

/// Angles (degrees) of a triangle.
pub fn triangle_angles(p: [Point; 3]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for i in 0..3 {
        let (a, b, c) = (p[i], p[(i + 1) % 3], p[(i + 2) % 3]);
        let u = [b[0] - a[0], b[1] - a[1]];
        let v = [c[0] - a[0], c[1] - a[1]];
        let cr = u[0] * v[1] - u[1] * v[0];
        let dt = u[0] * v[0] + u[1] * v[1];
        out[i] = cr.abs().atan2(dt).to_degrees();
    }
    out
}

/// Longest edge of a triangle.
pub fn triangle_size(p: [Point; 3]) -> f64 {
    (0..3).map(|i| dist(p[i], p[(i + 1) % 3])).fold(0.0, f64::max)
}

fn dist(a: Point, b: Point) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Stats of the `Tri3` cells of a mesh.
pub fn mesh_stats(mesh: &Mesh) -> MeshStats {
    let (mut amin, mut asum, mut smin, mut ssum, mut smax, mut n) = (f64::MAX, 0.0, f64::MAX, 0.0, 0.0f64, 0usize);
    let mut tmin_sum = 0.0;
    for c in &mesh.cells {
        if let Cell::Tri3(t) = c {
            let p = t.map(|i| mesh.nodes[i]);
            let angles = triangle_angles(p);
            for a in angles {
                amin = amin.min(a);
                asum += a;
            }
            tmin_sum += angles.iter().copied().fold(180.0, f64::min);
            let s = triangle_size(p);
            smin = smin.min(s);
            smax = smax.max(s);
            ssum += s;
            n += 1;
        }
    }
    let nf = n.max(1) as f64;
    let (rmax, rsum, nr) = neighbour_ratios(mesh);
    MeshStats {
        num_nodes: mesh.num_nodes(),
        num_triangles: n,
        min_angle_deg: amin,
        mean_angle_deg: asum / (3.0 * nf),
        mean_min_angle_deg: tmin_sum / nf,
        min_size: smin,
        mean_size: ssum / nf,
        max_size: smax,
        max_neighbour_ratio: rmax,
        mean_neighbour_ratio: if nr > 0 { rsum / nr as f64 } else { 1.0 },
        conditioning: ConditionReport::default(),
    }
}

/// Max, sum and count of the size ratio (larger / smaller) over pairs of `Tri3` cells that
/// share an edge, edges matched by end coordinates.
fn neighbour_ratios(mesh: &Mesh) -> (f64, f64, usize) {
    // (edge key, triangle size) for every triangle edge, sorted so shared edges are adjacent.
    let mut edges: Vec<([u64; 4], f64)> = Vec::with_capacity(3 * mesh.cells.len());
    for c in &mesh.cells {
        if let Cell::Tri3(t) = c {
            let p = t.map(|i| mesh.nodes[i]);
            let s = triangle_size(p);
            for k in 0..3 {
                let (a, b) = (p[k], p[(k + 1) % 3]);
                let (a, b) = if (a[0], a[1]) < (b[0], b[1]) { (a, b) } else { (b, a) };
                edges.push(([a[0].to_bits(), a[1].to_bits(), b[0].to_bits(), b[1].to_bits()], s));
            }
        }
    }
    edges.sort_unstable_by_key(|x| x.0);
    let (mut rmax, mut rsum, mut n) = (1.0f64, 0.0, 0usize);
    for w in edges.windows(2) {
        if w[0].0 == w[1].0 {
            let r = w[0].1.max(w[1].1) / w[0].1.min(w[1].1);
            rmax = rmax.max(r);
            rsum += r;
            n += 1;
        }
    }
    (rmax, rsum, n)
}

type Cdt = ConstrainedDelaunayTriangulation<Point2<f64>>;

/// Meshes the geometry. Triangles are labelled `Phase1` (matrix) and `Phase2` (inside a
/// particle); nodes and cells get labels 1..=N in order.
pub fn mesh_geometry(geo: &Geometry, cfg: &MeshConfig) -> Result<(Mesh, MeshStats), PreError> {
    mesh_geometry_with_border_points(geo, cfg, &[])
}

/// [`mesh_geometry`] with extra points on the rectangle border that must become nodes
/// (supports and load points of specimen templates).
pub fn mesh_geometry_with_border_points(geo: &Geometry, cfg: &MeshConfig, extra: &[Point]) -> Result<(Mesh, MeshStats), PreError> {
    cfg.validate()?;
    let r = geo.rect;
    check_positive(Param::new(Scope::Rect, "width"), r.width())?;
    check_positive(Param::new(Scope::Rect, "height"), r.height())?;
    let tol = 1e-9 * r.width().max(r.height());
    let mut polys: Vec<Vec<Point>> = Vec::with_capacity(geo.particles.len());
    let mut conditioned: Vec<Vec<Point>> = Vec::with_capacity(geo.particles.len());
    let mut border_pts: Vec<Point> = vec![[r.x0, r.y0], [r.x1, r.y0], [r.x1, r.y1], [r.x0, r.y1]];
    border_pts.extend(extra.iter().copied().filter(|p| on_border(p, &r)));
    for (k, poly) in geo.particles.iter().enumerate() {
        if poly.len() < 3 {
            return Err(PreError::Mesh(MeshingFailure::TooFewVertices { particle: k + 1, vertices: poly.len() }));
        }
        let mut poly: Vec<Point> = poly.clone();
        make_ccw(&mut poly);
        // Snap vertices onto the border within tolerance so border constraints are collinear.
        for p in poly.iter_mut() {
            if p[0] < r.x0 - tol || p[0] > r.x1 + tol || p[1] < r.y0 - tol || p[1] > r.y1 + tol {
                return Err(PreError::Mesh(MeshingFailure::VertexOutside { particle: k + 1, at: *p }));
            }
            for (axis, lo, hi) in [(0, r.x0, r.x1), (1, r.y0, r.y1)] {
                if (p[axis] - lo).abs() <= tol {
                    p[axis] = lo;
                } else if (p[axis] - hi).abs() <= tol {
                    p[axis] = hi;
                }
            }
        }
        conditioned.push(poly);
    }
    let (conditioned, ids, mut report) = condition_particles_indexed(conditioned, &r, cfg)?;
    for poly in conditioned {
        let h = boundary_segment(&poly, cfg);
        polys.push(resample(&poly, h));
    }
    if cfg.periodic {
        let (paired, unpaired) = pair_border_vertices(&mut polys, &r);
        report.border_vertices_paired = paired;
        report.border_vertices_unpaired = unpaired;
    }
    for poly in &polys {
        border_pts.extend(poly.iter().copied().filter(|p| on_border(p, &r)));
    }
    if !cfg.periodic {
        return triangulate(&r, &polys, &ids, &border_pts, cfg, report);
    }
    // Refinement splits border segments where it needs to, on one edge only; mirror every
    // border node onto the opposite edge and mesh again until the edges match (the mirrored
    // points pre-split the other edge; 4 passes for a generated 100-fibre RVE, 7 for the
    // 1024² bench image).
    let crossings: Vec<Point> = polys.iter().flatten().copied().filter(|p| on_border(p, &r)).collect();
    let fixed = BorderSides::of(&r, &crossings, tol);
    let mut sides = BorderSides::of(&r, &border_pts, tol).mirrored(&fixed, tol);
    for _pass in 0..PERIODIC_PASSES {
        let (mesh, stats) = triangulate(&r, &polys, &ids, &sides.points(&r), cfg, report)?;
        let found = BorderSides::of(&r, &mesh.nodes, tol);
        if found.is_periodic(tol) {
            return Ok((mesh, stats));
        }
        sides = found.mirrored(&fixed, tol);
    }
    Err(PreError::Mesh(MeshingFailure::PeriodicBorderUnmatched { passes: PERIODIC_PASSES }))
}

/// Refinement passes (Delaunay refinement, then the size field's added vertices) before the
/// mesher gives up on the graded size field.
const REFINEMENT_PASSES: usize = 60;

/// Meshing passes a periodic mesh may take before giving up.
const PERIODIC_PASSES: usize = 12;

/// Constrained Delaunay triangulation of the border points and conditioned particle outlines,
/// refined to the minimum angle and the graded size field. `ids[k]` is the input index of
/// `polys[k]` (for errors that name particles).
fn triangulate(r: &Rect, polys: &[Vec<Point>], ids: &[usize], border_pts: &[Point], cfg: &MeshConfig, report: ConditionReport) -> Result<(Mesh, MeshStats), PreError> {
    let tol = 1e-9 * r.width().max(r.height());
    let mut cdt = Cdt::new();
    let ins = |cdt: &mut Cdt, p: Point| cdt.insert(Point2::new(p[0], p[1])).map_err(|reason| PreError::Mesh(MeshingFailure::Insertion { at: p, reason }));
    // Border: corners, particle vertices on it and a division at max_size, sorted per side.
    let mut border = border_loop(r, border_pts, cfg.max_size);
    border.dedup_by(|a, b| dist(*a, *b) <= tol);
    // Initial size at each inserted vertex (particle boundary: its segment length).
    let mut h0: Vec<(usize, f64)> = Vec::new();
    let bh: Vec<_> = border.iter().map(|&p| ins(&mut cdt, p)).collect::<Result<_, _>>()?;
    for i in 0..bh.len() {
        let (a, b) = (bh[i], bh[(i + 1) % bh.len()]);
        if a != b {
            cdt.add_constraint(a, b);
        }
    }
    for (k, poly) in polys.iter().enumerate() {
        let h = perimeter(poly) / poly.len() as f64;
        let hs: Vec<_> = poly.iter().map(|&p| ins(&mut cdt, p)).collect::<Result<_, _>>()?;
        for &v in &hs {
            h0.push((v.index(), h));
        }
        for i in 0..hs.len() {
            let (a, b) = (hs[i], hs[(i + 1) % hs.len()]);
            if a == b || cdt.exists_constraint(a, b) {
                continue;
            }
            if !cdt.can_add_constraint(a, b) {
                let p = poly[i];
                // The other particle: the nearest one to this vertex.
                let other = (0..polys.len()).filter(|&j| j != k).min_by(|&x, &y| vertex_distance(p, &polys[x]).total_cmp(&vertex_distance(p, &polys[y])));
                return Err(match other {
                    Some(j) => PreError::ParticlesTooClose { a: ids[k] + 1, b: ids[j] + 1, at: p, what: "have crossing boundaries".into(), gap: String::new() },
                    None => PreError::Mesh(MeshingFailure::CrossesBorder { particle: ids[k] + 1, at: p }),
                });
            }
            cdt.add_constraint(a, b);
        }
    }
    let hmin = h0.iter().map(|x| x.1).fold(cfg.max_size, f64::min);
    let max_area = 0.5 * cfg.max_size * cfg.max_size * (3f64).sqrt() / 2.0;
    let params = || {
        RefinementParameters::<f64>::new()
            .with_angle_limit(AngleLimit::from_deg(cfg.min_angle_deg))
            .with_max_allowed_area(max_area)
            .with_min_required_area(1e-6 * hmin * hmin)
            .with_max_additional_vertices(50_000_000)
    };
    let g = cfg.growth_rate - 1.0;
    for _pass in 0..REFINEMENT_PASSES {
        let res = cdt.refine(params());
        if !res.refinement_complete {
            return Err(PreError::Mesh(MeshingFailure::RefinementIncomplete));
        }
        let h = size_field(&cdt, &h0, cfg.max_size, g);
        let mut add: Vec<Point> = Vec::new();
        for f in cdt.inner_faces() {
            let vs = f.vertices();
            let p = vs.map(|v| {
                let q = v.position();
                [q.x, q.y]
            });
            let target = vs.iter().map(|v| h[v.fix().index()]).fold(f64::MAX, f64::min);
            if triangle_size(p) > target * 1.0001 {
                add.push([(p[0][0] + p[1][0] + p[2][0]) / 3.0, (p[0][1] + p[1][1] + p[2][1]) / 3.0]);
            }
        }
        if add.is_empty() {
            let (mesh, mut stats) = extract(&cdt, polys);
            if stats.min_angle_deg < cfg.min_angle_deg - 1e-6 {
                return Err(angle_failure(&mesh, polys, ids, cfg, stats.min_angle_deg));
            }
            stats.conditioning = report;
            return Ok((mesh, stats));
        }
        for p in add {
            ins(&mut cdt, p)?;
        }
    }
    Err(PreError::Mesh(MeshingFailure::SizeFieldNotMet { passes: REFINEMENT_PASSES }))
}

/// Target boundary segment length of a particle: `min(max_size, perimeter / min_segments)`.
fn boundary_segment(poly: &[Point], cfg: &MeshConfig) -> f64 {
    cfg.max_size.min(perimeter(poly) / cfg.min_boundary_segments as f64)
}

/// Smallest angle the conditioned geometry has between two constraint edges: 5° above the
/// refinement target, so Delaunay refinement can meet the target at every input corner.
pub fn input_angle_bound(cfg: &MeshConfig) -> f64 {
    cfg.min_angle_deg + 5.0
}

/// Snap distance to the border, as a fraction of the particle's boundary segment length: a
/// vertex closer than this would force triangles far below the local size.
pub const BORDER_SNAP_FRACTION: f64 = 0.1;

/// What [`condition_particles`] changed in the particle geometry before meshing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConditionReport {
    /// Input vertices no longer in the outline (snapped or flattened onto the border, or cut
    /// at a sharp corner).
    pub vertices_moved: usize,
    /// Particles removed because conditioning left no area (a cap grazing the border).
    pub particles_dropped: usize,
    /// Total particle area after conditioning minus before.
    pub area_change: f64,
    /// Periodic meshes: particle vertices on the border moved along it onto their partner on
    /// the opposite edge (the two crossings of a particle and its periodic image).
    pub border_vertices_paired: usize,
    /// Periodic meshes: particle vertices on the border with no partner on the opposite edge
    /// (the microstructure is not periodic there; the opposite edge gets a matrix node).
    pub border_vertices_unpaired: usize,
}

/// Makes every input angle of the geometry ≥ [`input_angle_bound`], so that every triangle
/// can meet `mesh.min_angle_deg`: vertices within [`BORDER_SNAP_FRACTION`] of a segment length
/// from the border are put onto it, shallow border contacts are flattened
/// ([`flatten_border_contacts`]) and sharp corners cut ([`cut_sharp_vertices`]). Polygons must be
/// counter-clockwise and inside `r`. Fails when a conditioned particle crosses another one.
pub fn condition_particles(polys: Vec<Vec<Point>>, r: &Rect, cfg: &MeshConfig) -> Result<(Vec<Vec<Point>>, ConditionReport), PreError> {
    condition_particles_indexed(polys, r, cfg).map(|(p, _, rep)| (p, rep))
}

/// Conditioned outlines, the input index of each, and the report.
type Conditioned = (Vec<Vec<Point>>, Vec<usize>, ConditionReport);

/// [`condition_particles`] that also returns, for each output polygon, the index of its input
/// polygon (particles may be dropped).
fn condition_particles_indexed(polys: Vec<Vec<Point>>, r: &Rect, cfg: &MeshConfig) -> Result<Conditioned, PreError> {
    let phi = input_angle_bound(cfg);
    let mut report = ConditionReport::default();
    let mut out: Vec<Vec<Point>> = Vec::with_capacity(polys.len());
    let mut ids: Vec<usize> = Vec::with_capacity(polys.len());
    for (k, poly) in polys.into_iter().enumerate() {
        let a0 = signed_area(&poly);
        let snap = BORDER_SNAP_FRACTION * boundary_segment(&poly, cfg);
        let mut p = poly.clone();
        for q in p.iter_mut() {
            for (axis, lo, hi) in [(0, r.x0, r.x1), (1, r.y0, r.y1)] {
                if q[axis] != lo && (q[axis] - lo).abs() < snap {
                    q[axis] = lo;
                } else if q[axis] != hi && (q[axis] - hi).abs() < snap {
                    q[axis] = hi;
                }
            }
        }
        flatten_border_contacts(&mut p, r, phi);
        let mut p = cut_sharp_vertices(&p, phi, boundary_segment(&poly, cfg));
        p.dedup_by(|a, b| dist(*a, *b) <= 1e-12 * r.width().max(r.height()));
        while p.len() > 1 && dist(p[0], p[p.len() - 1]) <= 1e-12 * r.width().max(r.height()) {
            p.pop();
        }
        let kept: std::collections::HashSet<[u64; 2]> = p.iter().map(|q| q.map(f64::to_bits)).collect();
        report.vertices_moved += poly.iter().filter(|q| !kept.contains(&q.map(f64::to_bits))).count();
        let a1 = if p.len() >= 3 { signed_area(&p) } else { 0.0 };
        if a1 <= 1e-12 * r.area() {
            report.particles_dropped += 1;
            report.area_change -= a0;
            continue;
        }
        report.area_change += a1 - a0;
        out.push(p);
        ids.push(k);
    }
    let boxes: Vec<[f64; 4]> = out.iter().map(|p| bbox(p)).collect();
    for i in 0..out.len() {
        for j in i + 1..out.len() {
            let (a, b) = (boxes[i], boxes[j]);
            if a[0] > b[2] || b[0] > a[2] || a[1] > b[3] || b[1] > a[3] {
                continue;
            }
            if polygon_distance(&out[i], &out[j]) == 0.0 {
                return Err(PreError::ParticlesTooClose {
                    a: ids[i] + 1,
                    b: ids[j] + 1,
                    at: closest_point(&out[i], &out[j]),
                    what: "touch or overlap (after their outlines were conditioned for the mesh)".into(),
                    gap: String::new(),
                });
            }
        }
    }
    Ok((out, ids, report))
}

/// Distance from a point to a polygon's outline.
fn vertex_distance(p: Point, poly: &[Point]) -> f64 {
    (0..poly.len()).map(|i| crate::geometry::point_segment_distance(p, poly[i], poly[(i + 1) % poly.len()])).fold(f64::INFINITY, f64::min)
}

/// Where two outlines come closest: the vertex of either that is nearest the other outline.
fn closest_point(a: &[Point], b: &[Point]) -> Point {
    let best = |p: &[Point], q: &[Point]| p.iter().map(|&v| (vertex_distance(v, q), v)).min_by(|x, y| x.0.total_cmp(&y.0));
    match (best(a, b), best(b, a)) {
        (Some(x), Some(y)) => {
            if x.0 <= y.0 {
                x.1
            } else {
                y.1
            }
        }
        (Some(x), None) | (None, Some(x)) => x.1,
        (None, None) => [0.0, 0.0],
    }
}

/// The error for a mesh whose worst triangle is below the angle target: where it is, and the
/// two particles it sits between when they are within two boundary segments of each other
/// there (the usual cause: particles touching or nearly touching).
fn angle_failure(mesh: &Mesh, polys: &[Vec<Point>], ids: &[usize], cfg: &MeshConfig, min_angle: f64) -> PreError {
    let mut worst = (f64::INFINITY, [0.0, 0.0]);
    for c in &mesh.cells {
        if let Cell::Tri3(t) = c {
            let p = t.map(|i| mesh.nodes[i]);
            let a = triangle_angles(p).iter().copied().fold(180.0, f64::min);
            if a < worst.0 {
                worst = (a, [(p[0][0] + p[1][0] + p[2][0]) / 3.0, (p[0][1] + p[1][1] + p[2][1]) / 3.0]);
            }
        }
    }
    let at = worst.1;
    let mut near: Vec<(f64, usize)> = (0..polys.len()).map(|k| (vertex_distance(at, &polys[k]), k)).collect();
    near.sort_by(|x, y| x.0.total_cmp(&y.0));
    if near.len() >= 2 {
        let (a, b) = (near[0].1, near[1].1);
        let d = polygon_distance(&polys[a], &polys[b]);
        let reach = 2.0 * boundary_segment(&polys[a], cfg).max(boundary_segment(&polys[b], cfg));
        if near[1].0 <= reach {
            return PreError::ParticlesTooClose {
                a: ids[a].min(ids[b]) + 1,
                b: ids[a].max(ids[b]) + 1,
                at,
                what: format!("are {d:.3e} apart, too close to mesh with angles ≥ mesh.min_angle_deg = {} (a triangle between them has {min_angle:.2}°)", cfg.min_angle_deg),
                gap: String::new(),
            };
        }
    }
    PreError::Mesh(MeshingFailure::SmallAngle { at, angle_deg: min_angle, min_angle_deg: cfg.min_angle_deg })
}

fn on_border(p: &Point, r: &Rect) -> bool {
    p[0] == r.x0 || p[0] == r.x1 || p[1] == r.y0 || p[1] == r.y1
}

/// Counter-clockwise border loop through the given border points plus an even division.
fn border_loop(r: &Rect, pts: &[Point], h: f64) -> Vec<Point> {
    let mut sides: [Vec<f64>; 4] = Default::default();
    // Parameter along each side: bottom x↑, right y↑, top x↓, left y↓ (stored as − to sort).
    let mut put = |p: &Point| {
        if p[1] == r.y0 {
            sides[0].push(p[0]);
        }
        if p[0] == r.x1 {
            sides[1].push(p[1]);
        }
        if p[1] == r.y1 {
            sides[2].push(-p[0]);
        }
        if p[0] == r.x0 {
            sides[3].push(-p[1]);
        }
    };
    for p in pts {
        put(p);
    }
    for (s, (a, b)) in [(r.x0, r.x1), (r.y0, r.y1), (-r.x1, -r.x0), (-r.y1, -r.y0)].into_iter().enumerate() {
        let n = (((b - a) / h).ceil() as usize).max(1);
        // Only add the division where no particle point is closer than h/3 (avoids slivers).
        let existing = sides[s].clone();
        for k in 0..=n {
            let t = a + (b - a) * k as f64 / n as f64;
            if k == 0 || k == n || existing.iter().all(|e| (e - t).abs() > h / 3.0) {
                sides[s].push(t);
            }
        }
        sides[s].sort_by(f64::total_cmp);
        sides[s].dedup();
    }
    let mut out = Vec::new();
    for (s, ts) in sides.iter().enumerate() {
        for &t in &ts[..ts.len() - 1] {
            out.push(match s {
                0 => [t, r.y0],
                1 => [r.x1, t],
                2 => [-t, r.y1],
                _ => [r.x0, -t],
            });
        }
    }
    out
}

/// Graph-distance size field: Dijkstra from the particle boundary vertices with edge cost
/// `g·|uv|`, capped at `hmax`.
fn size_field(cdt: &Cdt, h0: &[(usize, f64)], hmax: f64, g: f64) -> Vec<f64> {
    let n = cdt.num_vertices();
    let mut h = vec![hmax; n];
    let mut heap = BinaryHeap::new();
    for &(v, s) in h0 {
        if s < h[v] {
            h[v] = s;
        }
    }
    for (v, &s) in h.iter().enumerate() {
        if s < hmax {
            heap.push(Reverse((OrdF(s), v)));
        }
    }
    while let Some(Reverse((OrdF(s), v))) = heap.pop() {
        if s > h[v] {
            continue;
        }
        let vh = cdt.vertex(spade::handles::FixedVertexHandle::from_index(v));
        for e in vh.out_edges() {
            let w = e.to();
            let (a, b) = (vh.position(), w.position());
            let cand = s + g * ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
            let wi = w.fix().index();
            if cand < h[wi] {
                h[wi] = cand;
                heap.push(Reverse((OrdF(cand), wi)));
            }
        }
    }
    h
}

/// Total order wrapper for finite sizes in the heap.
#[derive(Debug, Clone, Copy, PartialEq)]
struct OrdF(f64);
impl Eq for OrdF {}
impl PartialOrd for OrdF {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for OrdF {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// Converts the triangulation to a labelled [`Mesh`].
fn extract(cdt: &Cdt, polys: &[Vec<Point>]) -> (Mesh, MeshStats) {
    let nodes: Vec<Point> = cdt.vertices().map(|v| [v.position().x, v.position().y]).collect();
    let boxes: Vec<[f64; 4]> = polys.iter().map(|p| bbox(p)).collect();
    let mut cells = Vec::with_capacity(cdt.num_inner_faces());
    let (mut matrix, mut particle) = (Vec::new(), Vec::new());
    for f in cdt.inner_faces() {
        let mut t = f.vertices().map(|v| v.fix().index());
        let p = t.map(|i| nodes[i]);
        if (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]) < 0.0 {
            t.swap(1, 2);
        }
        let c = [(p[0][0] + p[1][0] + p[2][0]) / 3.0, (p[0][1] + p[1][1] + p[2][1]) / 3.0];
        let inside = polys.iter().zip(&boxes).any(|(poly, b)| c[0] >= b[0] && c[0] <= b[2] && c[1] >= b[1] && c[1] <= b[3] && contains(poly, c));
        if inside { &mut particle } else { &mut matrix }.push(cells.len());
        cells.push(Cell::Tri3(t));
    }
    let mut element_sets = BTreeMap::new();
    element_sets.insert(MATRIX_SET.to_string(), matrix);
    if !particle.is_empty() {
        element_sets.insert(PARTICLE_SET.to_string(), particle);
    }
    let mesh = Mesh { node_labels: (1..=nodes.len() as u64).collect(), cell_labels: (1..=cells.len() as u64).collect(), nodes, cells, node_sets: BTreeMap::new(), element_sets };
    let stats = mesh_stats(&mesh);
    (mesh, stats)
}
