//! Specimen templates for the global scale: structured triangle meshes of tension, shear,
//! three- and four-point bending specimens, with node sets for supports, load and pin and an
//! element band around mid-span (the elements to link to RVEs).
//!
//! The grid is a tensor product whose lines include every feature coordinate (supports, load
//! points, notch edges, band edges), each interval divided evenly into pieces ≤ `element_size`,
//! so all named points are nodes and the band and notch are meshed exactly. Quads are split
//! along alternating diagonals (a symmetric "union-jack" pattern).
use crate::error::{check, check_positive, invalid, BadValue, Param, PreError, Range, Scope};
use crate::geometry::Rect;
use crate::mesher::{mesh_geometry_with_border_points, Geometry, MeshConfig, PARTICLE_SET};
use crate::sets::add_boundary_sets;
use multifrac::mesh::{Cell, Mesh};
use std::collections::BTreeMap;

/// A bottom notch at mid-span.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Notch {
    pub width: f64,
    pub depth: f64,
}

/// Specimen geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Specimen {
    /// Square or rectangle pulled in x: `Supports` = `Left` (ux = 0), `Pin` = `BottomLeft`
    /// (uy = 0), `Load` = `Right`.
    Tension { width: f64, height: f64 },
    /// Block sheared in x: `Supports` = `Bottom` (fixed), `Load` = `Top`, `Pin` = `BottomLeft`.
    Shear { width: f64, height: f64 },
    /// Beam of length `span + 2·overhang`: supports at the bottom at `overhang` and
    /// `overhang + span`, load at the top at mid-span, `Pin` = `SupportLeft`.
    ThreePointBending { span: f64, height: f64, overhang: f64, notch: Option<Notch> },
    /// Beam of length `w`, height `h`, supports at distance `a` from each end, two load points
    /// `b` apart centred on the top (`Load`, `LoadLeft`, `LoadRight`), `Pin` = `SupportLeft`.
    FourPointBending { w: f64, h: f64, a: f64, b: f64 },
}

/// How the specimen is triangulated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TemplateMesh {
    /// Tensor-product grid, union-jack split (exact band and notch).
    Structured,
    /// Constrained Delaunay (the RVE mesher) with this growth rate; the notch is cut out
    /// exactly, the band is the elements whose centroid lies in it.
    Delaunay { growth_rate: f64 },
}

/// Template parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct TemplateConfig {
    pub specimen: Specimen,
    /// Largest grid spacing.
    pub element_size: f64,
    /// Width of the mid-span band (element set `band_set`, the rest in `Far`); `None` = no band.
    pub band_width: Option<f64>,
    /// Name of the band element set (default `Midline`).
    pub band_set: String,
    /// Default structured.
    pub mesh: TemplateMesh,
}

impl TemplateConfig {
    pub fn new(specimen: Specimen, element_size: f64) -> Self {
        TemplateConfig { specimen, element_size, band_width: None, band_set: "Midline".into(), mesh: TemplateMesh::Structured }
    }
}

/// Name of the element set with all elements of a bending beam.
pub const BEAM_SET: &str = "Beam";
/// Name of the element set with all elements of a tension/shear specimen.
pub const SPECIMEN_SET: &str = "Specimen";
/// Elements outside the band.
pub const FAR_SET: &str = "Far";

/// Builds the specimen mesh.
pub fn build_specimen(cfg: &TemplateConfig) -> Result<Mesh, PreError> {
    let p = |name| Param::new(Scope::Template, name);
    check_positive(p("element_size"), cfg.element_size)?;
    let (len, hgt, mid) = match cfg.specimen {
        Specimen::Tension { width, height } | Specimen::Shear { width, height } => {
            check_positive(p("width"), width)?;
            check_positive(p("height"), height)?;
            (width, height, 0.5 * width)
        }
        Specimen::ThreePointBending { span, height, overhang, notch } => {
            check_positive(p("span"), span)?;
            check_positive(p("height"), height)?;
            check(p("overhang"), overhang, Range::at_least(0.0))?;
            if let Some(n) = notch {
                check(p("notch_width"), n.width, Range::open(0.0, span).hi_is("span"))?;
                check(p("notch_depth"), n.depth, Range::open(0.0, height).hi_is("height"))?;
            }
            (span + 2.0 * overhang, height, overhang + 0.5 * span)
        }
        Specimen::FourPointBending { w, h, a, b } => {
            check_positive(p("w"), w)?;
            check_positive(p("h"), h)?;
            check(p("a"), a, Range { hi_closed: false, ..Range::closed(0.0, 0.5 * w) }.hi_is("w/2"))?;
            check(p("b"), b, Range::open(0.0, w - 2.0 * a).hi_is("w − 2a"))?;
            (w, h, 0.5 * w)
        }
    };
    let mut xs = vec![0.0, len, mid];
    let mut ys = vec![0.0, hgt];
    if let Some(bw) = cfg.band_width {
        check(p("band_width"), bw, Range { hi_closed: true, ..Range::open(0.0, len) }.hi_is("the specimen length"))?;
        xs.extend([(mid - 0.5 * bw).max(0.0), (mid + 0.5 * bw).min(len)]);
    }
    let mut notch_box = None;
    match cfg.specimen {
        Specimen::ThreePointBending { span, overhang, notch, .. } => {
            xs.extend([overhang, overhang + span]);
            if let Some(n) = notch {
                xs.extend([mid - 0.5 * n.width, mid + 0.5 * n.width]);
                ys.push(n.depth);
                notch_box = Some(Rect { x0: mid - 0.5 * n.width, y0: 0.0, x1: mid + 0.5 * n.width, y1: n.depth });
            }
        }
        Specimen::FourPointBending { w, a, b, .. } => xs.extend([a, w - a, mid - 0.5 * b, mid + 0.5 * b]),
        _ => {}
    }
    let rect = Rect::new(len, hgt);
    let mut mesh = match cfg.mesh {
        TemplateMesh::Structured => tensor_mesh(&grid_lines(xs, cfg.element_size), &grid_lines(ys, cfg.element_size), notch_box.as_ref()),
        TemplateMesh::Delaunay { growth_rate } => delaunay_mesh(&rect, &xs, notch_box.as_ref(), cfg.element_size, growth_rate)?,
    };
    let tol = 1e-9 * len.max(hgt);
    add_boundary_sets(&mut mesh, &rect, tol);
    let node_at =
        |m: &Mesh, x: f64, y: f64| -> Vec<usize> { m.nodes.iter().enumerate().filter(|(_, p)| (p[0] - x).abs() <= tol && (p[1] - y).abs() <= tol).map(|(i, _)| i).collect() };
    let all: Vec<usize> = (0..mesh.cells.len()).collect();
    let mut ns: Vec<(&str, Vec<usize>)> = Vec::new();
    match cfg.specimen {
        Specimen::Tension { .. } => {
            ns.push(("Supports", mesh.node_sets["Left"].clone()));
            ns.push(("Pin", mesh.node_sets["BottomLeft"].clone()));
            ns.push(("Load", mesh.node_sets["Right"].clone()));
            mesh.element_sets.insert(SPECIMEN_SET.into(), all);
        }
        Specimen::Shear { .. } => {
            ns.push(("Supports", mesh.node_sets["Bottom"].clone()));
            ns.push(("Pin", mesh.node_sets["BottomLeft"].clone()));
            ns.push(("Load", mesh.node_sets["Top"].clone()));
            mesh.element_sets.insert(SPECIMEN_SET.into(), all);
        }
        Specimen::ThreePointBending { span, overhang, .. } => {
            let (l, r) = (node_at(&mesh, overhang, 0.0), node_at(&mesh, overhang + span, 0.0));
            ns.push(("Supports", [l.clone(), r.clone()].concat()));
            ns.push(("Pin", l.clone()));
            ns.push(("SupportLeft", l));
            ns.push(("SupportRight", r));
            ns.push(("Load", node_at(&mesh, mid, hgt)));
            mesh.element_sets.insert(BEAM_SET.into(), all);
        }
        Specimen::FourPointBending { w, a, b, .. } => {
            let (l, r) = (node_at(&mesh, a, 0.0), node_at(&mesh, w - a, 0.0));
            let (ll, lr) = (node_at(&mesh, mid - 0.5 * b, hgt), node_at(&mesh, mid + 0.5 * b, hgt));
            ns.push(("Supports", [l.clone(), r.clone()].concat()));
            ns.push(("Pin", l.clone()));
            ns.push(("SupportLeft", l));
            ns.push(("SupportRight", r));
            ns.push(("Load", [ll.clone(), lr.clone()].concat()));
            ns.push(("LoadLeft", ll));
            ns.push(("LoadRight", lr));
            mesh.element_sets.insert(BEAM_SET.into(), all);
        }
    }
    for (k, mut v) in ns {
        v.sort_unstable();
        v.dedup();
        mesh.node_sets.insert(k.into(), v);
    }
    if let Some(bw) = cfg.band_width {
        let (mut band, mut far) = (Vec::new(), Vec::new());
        for (e, c) in mesh.cells.iter().enumerate() {
            let xc = c.nodes().iter().map(|&v| mesh.nodes[v][0]).sum::<f64>() / 3.0;
            if (xc - mid).abs() < 0.5 * bw { &mut band } else { &mut far }.push(e);
        }
        // An empty set cannot be written; a band narrower than the grid holds no centroid.
        if band.is_empty() {
            return Err(invalid(p("band_width"), BadValue::BandHoldsNoElement { band_width: bw, spacing: cfg.element_size }));
        }
        mesh.element_sets.insert(cfg.band_set.clone(), band);
        if !far.is_empty() {
            mesh.element_sets.insert(FAR_SET.into(), far);
        }
    }
    Ok(mesh)
}

/// Delaunay mesh of the specimen: feature abscissae become nodes on bottom and top, the
/// notch is meshed as an inclusion and removed.
fn delaunay_mesh(rect: &Rect, xs: &[f64], notch: Option<&Rect>, h: f64, growth_rate: f64) -> Result<Mesh, PreError> {
    let mut cfg = MeshConfig::new(h);
    cfg.growth_rate = growth_rate;
    cfg.min_boundary_segments = 4;
    let particles = notch.map(|n| vec![vec![[n.x0, n.y0], [n.x1, n.y0], [n.x1, n.y1], [n.x0, n.y1]]]).unwrap_or_default();
    let extra: Vec<[f64; 2]> = xs.iter().flat_map(|&x| [[x, rect.y0], [x, rect.y1]]).collect();
    let (full, _) = mesh_geometry_with_border_points(&Geometry { rect: *rect, particles }, &cfg, &extra)?;
    let hole: std::collections::HashSet<usize> = full.element_set(PARTICLE_SET).unwrap_or(&[]).iter().copied().collect();
    let mut map = vec![usize::MAX; full.nodes.len()];
    let mut nodes = Vec::new();
    let mut cells = Vec::new();
    for (e, c) in full.cells.iter().enumerate() {
        if hole.contains(&e) {
            continue;
        }
        let mut t = [0usize; 3];
        for (k, &v) in c.nodes().iter().enumerate().take(3) {
            if map[v] == usize::MAX {
                map[v] = nodes.len();
                nodes.push(full.nodes[v]);
            }
            t[k] = map[v];
        }
        cells.push(Cell::Tri3(t));
    }
    Ok(Mesh {
        node_labels: (1..=nodes.len() as u64).collect(),
        cell_labels: (1..=cells.len() as u64).collect(),
        nodes,
        cells,
        node_sets: BTreeMap::new(),
        element_sets: BTreeMap::new(),
    })
}

/// Sorted breakpoints, each interval split evenly into pieces no longer than `h`.
fn grid_lines(mut b: Vec<f64>, h: f64) -> Vec<f64> {
    b.sort_by(f64::total_cmp);
    let span = b[b.len() - 1] - b[0];
    b.dedup_by(|x, y| (*x - *y).abs() <= 1e-12 * span);
    let mut out = vec![b[0]];
    for w in b.windows(2) {
        let n = (((w[1] - w[0]) / h).ceil() as usize).max(1);
        for k in 1..=n {
            out.push(w[0] + (w[1] - w[0]) * k as f64 / n as f64);
        }
    }
    out
}

/// Union-jack triangulation of the grid, without cells whose centre lies in `hole`.
fn tensor_mesh(xs: &[f64], ys: &[f64], hole: Option<&Rect>) -> Mesh {
    let (nx, ny) = (xs.len(), ys.len());
    let id = |i: usize, j: usize| j * nx + i;
    let mut used = vec![usize::MAX; nx * ny];
    let mut tris: Vec<[usize; 3]> = Vec::new();
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            let c = [0.5 * (xs[i] + xs[i + 1]), 0.5 * (ys[j] + ys[j + 1])];
            if hole.is_some_and(|h| c[0] > h.x0 && c[0] < h.x1 && c[1] > h.y0 && c[1] < h.y1) {
                continue;
            }
            let (a, b, cc, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                tris.push([a, b, cc]);
                tris.push([a, cc, d]);
            } else {
                tris.push([a, b, d]);
                tris.push([b, cc, d]);
            }
        }
    }
    let mut nodes = Vec::new();
    for t in tris.iter_mut() {
        for v in t.iter_mut() {
            if used[*v] == usize::MAX {
                used[*v] = nodes.len();
                nodes.push([xs[*v % nx], ys[*v / nx]]);
            }
            *v = used[*v];
        }
    }
    let cells: Vec<Cell> = tris.into_iter().map(Cell::Tri3).collect();
    Mesh {
        node_labels: (1..=nodes.len() as u64).collect(),
        cell_labels: (1..=cells.len() as u64).collect(),
        nodes,
        cells,
        node_sets: BTreeMap::new(),
        element_sets: BTreeMap::new(),
    }
}
