//! Independent mesh checks shared by the integration tests (written from the definitions,
//! not from the library's own bookkeeping).
#![allow(dead_code)]
use multifrac::mesh::{Cell, Mesh};
use std::collections::HashMap;

pub fn tri_area(m: &Mesh, t: [usize; 3]) -> f64 {
    m.signed_area(t)
}

pub fn tris(m: &Mesh) -> Vec<(usize, [usize; 3])> {
    m.cells.iter().enumerate().filter_map(|(i, c)| if let Cell::Tri3(t) = c { Some((i, *t)) } else { None }).collect()
}

pub fn cohesives(m: &Mesh) -> Vec<(usize, [usize; 4])> {
    m.cells.iter().enumerate().filter_map(|(i, c)| if let Cell::Cohesive4(t) = c { Some((i, *t)) } else { None }).collect()
}

/// Map from undirected edge to the triangles using it.
pub fn edge_map(m: &Mesh) -> HashMap<(usize, usize), Vec<usize>> {
    let mut e: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (i, t) in tris(m) {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            e.entry((a.min(b), a.max(b))).or_default().push(i);
        }
    }
    e
}

/// Conforming triangulation check: all triangles CCW with positive area, every edge used by
/// one (boundary) or two (interior) triangles, and with opposite orientations when shared.
pub fn assert_conforming(m: &Mesh) {
    for (i, t) in tris(m) {
        assert!(tri_area(m, t) > 0.0, "triangle {i} is not counter-clockwise");
    }
    let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
    for (_, t) in tris(m) {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &directed {
        assert_eq!(n, 1, "directed edge {a}->{b} used {n} times (overlap or fold)");
    }
    for (&(a, b), ts) in &edge_map(m) {
        assert!(ts.len() <= 2, "edge {a}-{b} shared by {} triangles", ts.len());
    }
}

/// Boundary edges of the triangles must lie on the rectangle [x0,x1]×[y0,y1] (no holes or
/// hanging nodes inside).
pub fn assert_boundary_on_rect(m: &Mesh, r: [f64; 4], tol: f64) {
    for (&(a, b), ts) in &edge_map(m) {
        if ts.len() == 1 {
            let (p, q) = (m.nodes[a], m.nodes[b]);
            let on = |x: f64, y: f64| (x - r[0]).abs() < tol || (x - r[2]).abs() < tol || (y - r[1]).abs() < tol || (y - r[3]).abs() < tol;
            let mid = [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0];
            assert!(on(mid[0], mid[1]), "boundary edge {a}-{b} at ({:?},{:?}) is inside the domain", p, q);
        }
    }
}

/// Merges nodes with identical coordinates, dropping cohesive cells: returns a triangle mesh.
pub fn merge_coincident(m: &Mesh) -> Mesh {
    let mut key: HashMap<(u64, u64), usize> = HashMap::new();
    let mut map = vec![0; m.nodes.len()];
    let mut nodes = Vec::new();
    for (i, p) in m.nodes.iter().enumerate() {
        let k = (p[0].to_bits(), p[1].to_bits());
        map[i] = *key.entry(k).or_insert_with(|| {
            nodes.push(*p);
            nodes.len() - 1
        });
    }
    let cells: Vec<Cell> = tris(m).into_iter().map(|(_, t)| Cell::Tri3(t.map(|v| map[v]))).collect();
    Mesh { node_labels: (1..=nodes.len() as u64).collect(), cell_labels: (1..=cells.len() as u64).collect(), nodes, cells, ..Default::default() }
}

pub fn total_area(m: &Mesh) -> f64 {
    tris(m).into_iter().map(|(_, t)| tri_area(m, t)).sum()
}

pub fn set_area(m: &Mesh, name: &str) -> f64 {
    m.element_set(name)
        .unwrap_or(&[])
        .iter()
        .map(|&e| match m.cells[e] {
            Cell::Tri3(t) => tri_area(m, t),
            _ => 0.0,
        })
        .sum()
}
