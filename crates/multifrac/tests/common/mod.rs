//! Test support: small structured meshes built independently of the preprocessor.
#![allow(dead_code)]
use multifrac::mesh::{Cell, Mesh};

/// Structured `nx × ny` rectangle `[x0, x0+lx] × [y0, y0+ly]`, each quad split into two
/// counter-clockwise triangles (diagonals alternating to avoid a preferred direction).
/// Node sets: Left, Right, Bottom, Top, All; element set All.
pub fn rectangle(nx: usize, ny: usize, x0: f64, y0: f64, lx: f64, ly: f64) -> Mesh {
    let mut m = Mesh::default();
    let id = |i: usize, j: usize| j * (nx + 1) + i;
    for j in 0..=ny {
        for i in 0..=nx {
            m.nodes.push([x0 + lx * i as f64 / nx as f64, y0 + ly * j as f64 / ny as f64]);
            m.node_labels.push(m.nodes.len() as u64);
        }
    }
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                m.cells.push(Cell::Tri3([a, b, c]));
                m.cells.push(Cell::Tri3([a, c, d]));
            } else {
                m.cells.push(Cell::Tri3([a, b, d]));
                m.cells.push(Cell::Tri3([b, c, d]));
            }
        }
    }
    m.cell_labels = (1..=m.cells.len() as u64).collect();
    let sel = |f: &dyn Fn(usize, usize) -> bool| -> Vec<usize> {
        let mut v = Vec::new();
        for j in 0..=ny {
            for i in 0..=nx {
                if f(i, j) {
                    v.push(id(i, j));
                }
            }
        }
        v.sort();
        v
    };
    m.node_sets.insert("Left".into(), sel(&|i, _| i == 0));
    m.node_sets.insert("Right".into(), sel(&|i, _| i == nx));
    m.node_sets.insert("Bottom".into(), sel(&|_, j| j == 0));
    m.node_sets.insert("Top".into(), sel(&|_, j| j == ny));
    m.node_sets.insert("All".into(), (0..m.nodes.len()).collect());
    m.element_sets.insert("All".into(), (0..m.cells.len()).collect());
    m
}

/// Moves interior nodes of `m` pseudo-randomly by up to `amount` × the local spacing `h`
/// (deterministic LCG), keeping triangles valid for amount < 0.25.
pub fn distort(m: &mut Mesh, h: f64, amount: f64, seed: u64) {
    let boundary: std::collections::BTreeSet<usize> = ["Left", "Right", "Bottom", "Top"].iter().flat_map(|s| m.node_sets[*s].clone()).collect();
    let mut state = seed;
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for (i, p) in m.nodes.iter_mut().enumerate() {
        let (dx, dy) = (next(), next());
        if !boundary.contains(&i) {
            p[0] += amount * h * dx;
            p[1] += amount * h * dy;
        }
    }
}
