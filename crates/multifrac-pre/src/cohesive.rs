//! Cohesive interface insertion (Algorithm 1 of the reference, generalized to any element set
//! as cracking zone): every zone triangle gets its own copies of its nodes, so no two zone
//! elements share a node, and one `Cohesive4` is placed on every edge shared by two triangles
//! of which at least one is in the zone.
//!
//! Node order follows COH2D4: `[b0, b1, t1, t0]` with `t0` at `b0` and `t1` at `b1`; `b0 → b1`
//! runs counter-clockwise around the *top* element, so the normal `n = (−t_y, t_x)` of
//! `t = (x_b1 − x_b0)/|…|` points from the bottom into the top element. Matrix–particle
//! interfaces have the particle at the bottom (normal out of the particle); otherwise the
//! element with the smaller index is the bottom.
use crate::error::{InputMeshProblem, PreError};
use crate::geometry::{Point, Rect};
use crate::mesher::{MATRIX_SET, PARTICLE_SET};
use multifrac::mesh::{Cell, Mesh};

/// Element set of matrix–matrix interfaces.
pub const COHESIVE_SET: &str = "Cohesive";
/// Element set of matrix–particle interfaces.
pub const ADHESIVE_SET: &str = "Adhesive";
/// Element set of particle–particle interfaces (only when particles are in the zone).
pub const PARTICLE_COHESIVE_SET: &str = "ParticleCohesive";

/// Which elements may crack.
#[derive(Debug, Clone, PartialEq)]
pub struct CohesiveConfig {
    /// Element sets forming the cracking zone (default `["Phase1"]`; add `Phase2` for
    /// particle–particle interfaces too).
    pub zone_sets: Vec<String>,
    /// Optional core: only zone elements whose centroid lies in this rectangle (the
    /// reference's "core width/height" CZw × CZh).
    pub core: Option<Rect>,
}

impl Default for CohesiveConfig {
    fn default() -> Self {
        CohesiveConfig { zone_sets: vec![MATRIX_SET.to_string()], core: None }
    }
}

/// Counts of what the insertion did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CohesiveReport {
    pub zone_elements: usize,
    pub nodes_before: usize,
    pub nodes_after: usize,
    pub cohesive: usize,
    pub adhesive: usize,
    pub particle_cohesive: usize,
}

/// Inserts interface elements. The input must hold only `Tri3` cells. Existing node sets
/// are carried over to every copy of their nodes; element sets keep their bulk cells.
pub fn insert_cohesive(mesh: &Mesh, cfg: &CohesiveConfig) -> Result<(Mesh, CohesiveReport), PreError> {
    let nc = mesh.cells.len();
    let mut tris = Vec::with_capacity(nc);
    for (i, c) in mesh.cells.iter().enumerate() {
        match c {
            Cell::Tri3(t) => tris.push(*t),
            Cell::Cohesive4(_) => return Err(PreError::InvalidMesh(InputMeshProblem::AlreadyCohesive { label: mesh.cell_labels.get(i).copied().unwrap_or(i as u64 + 1) })),
        }
    }
    let mut zone = vec![false; nc];
    for name in &cfg.zone_sets {
        let set = mesh.element_set(name).ok_or_else(|| PreError::MissingSet(name.clone()))?;
        for &e in set {
            if e >= nc {
                return Err(PreError::InvalidMesh(InputMeshProblem::SetIndexOutOfRange { set: name.clone(), index: e, cells: nc }));
            }
            zone[e] = true;
        }
    }
    if let Some(core) = cfg.core {
        for (e, z) in zone.iter_mut().enumerate() {
            let c = centroid3(tris[e].map(|i| mesh.nodes[i]));
            *z &= core.contains(c);
        }
    }
    let mut particle = vec![false; nc];
    if let Some(set) = mesh.element_set(PARTICLE_SET) {
        for &e in set {
            if e < nc {
                particle[e] = true;
            }
        }
    }
    // New node numbering: originals still used by non-zone elements, then one copy per
    // zone element corner (Algorithm 1, lines 1–9).
    let mut keep = vec![usize::MAX; mesh.nodes.len()];
    let mut nodes: Vec<Point> = Vec::new();
    let mut origin: Vec<usize> = Vec::new();
    for (e, t) in tris.iter().enumerate() {
        if !zone[e] {
            for &v in t {
                if keep[v] == usize::MAX {
                    keep[v] = usize::MAX - 1;
                }
            }
        }
    }
    for (v, k) in keep.iter_mut().enumerate() {
        if *k == usize::MAX - 1 {
            *k = nodes.len();
            nodes.push(mesh.nodes[v]);
            origin.push(v);
        }
    }
    let mut conn: Vec<[usize; 3]> = Vec::with_capacity(nc);
    for (e, t) in tris.iter().enumerate() {
        if zone[e] {
            conn.push(t.map(|v| {
                nodes.push(mesh.nodes[v]);
                origin.push(v);
                nodes.len() - 1
            }));
        } else {
            conn.push(t.map(|v| keep[v]));
        }
    }
    // Edges shared by two triangles (lines 10–20), found by sorting (a, b, element, local edge).
    let mut edges: Vec<(usize, usize, usize, usize)> = Vec::with_capacity(3 * nc);
    for (e, t) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edges.push((a.min(b), a.max(b), e, k));
        }
    }
    edges.sort_unstable();
    let mut cells: Vec<Cell> = conn.iter().map(|&t| Cell::Tri3(t)).collect();
    let mut cell_labels = mesh.cell_labels.clone();
    cell_labels.resize(nc, 0);
    let mut next_label = cell_labels.iter().copied().max().unwrap_or(0) + 1;
    let (mut coh, mut adh, mut pp) = (Vec::new(), Vec::new(), Vec::new());
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j].0 == edges[i].0 && edges[j].1 == edges[i].1 {
            j += 1;
        }
        if j - i > 2 {
            return Err(PreError::InvalidMesh(InputMeshProblem::NonManifoldEdge {
                a: mesh.node_labels.get(edges[i].0).copied().unwrap_or(0),
                b: mesh.node_labels.get(edges[i].1).copied().unwrap_or(0),
                triangles: j - i,
            }));
        }
        if j - i == 2 {
            let (e1, e2) = (edges[i].2, edges[i + 1].2);
            if zone[e1] || zone[e2] {
                let (bot, top) = match (particle[e1], particle[e2]) {
                    (true, false) => (edges[i], edges[i + 1]),
                    (false, true) => (edges[i + 1], edges[i]),
                    _ => (edges[i], edges[i + 1]),
                };
                let (tb, tt) = (bot.2, top.2);
                // Edge as traversed counter-clockwise by the top element: p → q.
                let (kp, kq) = (top.3, (top.3 + 1) % 3);
                let (p, q) = (tris[tt][kp], tris[tt][kq]);
                let local = |e: usize, v: usize| conn[e][tris[e].iter().position(|&x| x == v).unwrap_or(0)];
                let cell = Cell::Cohesive4([local(tb, p), local(tb, q), local(tt, q), local(tt, p)]);
                let set = match (particle[e1], particle[e2]) {
                    (false, false) => &mut coh,
                    (true, true) => &mut pp,
                    _ => &mut adh,
                };
                set.push(cells.len());
                cells.push(cell);
                cell_labels.push(next_label);
                next_label += 1;
            }
        }
        i = j;
    }
    let report = CohesiveReport {
        zone_elements: zone.iter().filter(|&&z| z).count(),
        nodes_before: mesh.nodes.len(),
        nodes_after: nodes.len(),
        cohesive: coh.len(),
        adhesive: adh.len(),
        particle_cohesive: pp.len(),
    };
    let mut element_sets = mesh.element_sets.clone();
    for (name, set) in [(COHESIVE_SET, coh), (ADHESIVE_SET, adh), (PARTICLE_COHESIVE_SET, pp)] {
        if !set.is_empty() {
            element_sets.insert(name.to_string(), set);
        }
    }
    // Carry node sets over to all copies.
    let mut copies: Vec<Vec<usize>> = vec![Vec::new(); mesh.nodes.len()];
    for (n, &o) in origin.iter().enumerate() {
        copies[o].push(n);
    }
    let node_sets = mesh
        .node_sets
        .iter()
        .map(|(k, v)| {
            let mut s: Vec<usize> = v.iter().filter(|&&o| o < copies.len()).flat_map(|&o| copies[o].iter().copied()).collect();
            s.sort_unstable();
            s.dedup();
            (k.clone(), s)
        })
        .collect();
    let out = Mesh { node_labels: (1..=nodes.len() as u64).collect(), nodes, cells, cell_labels, node_sets, element_sets };
    Ok((out, report))
}

fn centroid3(p: [Point; 3]) -> Point {
    [(p[0][0] + p[1][0] + p[2][0]) / 3.0, (p[0][1] + p[1][1] + p[2][1]) / 3.0]
}
