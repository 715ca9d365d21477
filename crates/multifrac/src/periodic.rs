//! Periodic boundary conditions of a rectangular RVE: u(x⁺) − u(x⁻) = ε̄·(x⁺ − x⁻) between
//! opposite edges, corners on the affine field u = ε̄·x (which removes the rigid motions and
//! fixes the fluctuation there to zero).
//!
//! Ordering the mesh must satisfy: the nodes of the Left and Right edges sit at the same
//! heights, and those of the Bottom and Top edges at the same abscissae (to 1e-9 of the RVE
//! size), as `multifrac mesh` with `[mesh] periodic = true` or Gmsh `Periodic Curve` produce.
//!
//! Decision for cohesive duplicates (several nodes at one boundary position): every node at a
//! position moves as one with the paired position, i.e. a crack cannot open where it meets the
//! RVE boundary. The affine BC constrains them the same way (all of them sit on ε̄·x), so the two
//! boundary conditions differ only in what they impose along the edges.
use crate::mesh::Mesh;

/// Why the mesh cannot carry periodic boundary conditions (node labels as in the input).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PeriodicError {
    #[error("periodic boundary conditions: node {node} at ({}, {}) on the {side} edge has no partner on the {other} edge; opposite edges need nodes at the same positions (mesh it with `[mesh] periodic = true` in `multifrac mesh`, or with Gmsh `Periodic Curve`)", at[0], at[1])]
    UnpairedNode { node: u64, at: [f64; 2], side: &'static str, other: &'static str },
    #[error("periodic boundary conditions: border edge from node {from} at ({}, {}) to node {to} at ({}, {}) on the {side} edge has no partner on the {other} edge (no edge there between the same {along}); cohesive seams across the border need opposite edges meshed alike (mesh it with `[mesh] periodic = true` in `multifrac mesh`, or with Gmsh `Periodic Curve`)", from_at[0], from_at[1], to_at[0], to_at[1])]
    UnpairedEdge { from: u64, from_at: [f64; 2], to: u64, to_at: [f64; 2], side: &'static str, other: &'static str, along: &'static str },
    #[error("periodic boundary conditions: a tiling needs at least one tile along each axis, got {nx} × {ny}")]
    NoTiles { nx: usize, ny: usize },
    #[error("periodic boundary conditions: the cell has no triangles to tile")]
    EmptyCell,
}

/// The ties of a periodic RVE.
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodicTies {
    /// Node → the node it moves with (itself for masters, interior and corner nodes).
    pub node_map: Vec<usize>,
    /// Prescribed nodes with the vector ε̄ multiplies: corners `(node, x − origin)`; tied nodes
    /// `(node, x_node − x_master)`, their offset from the master per unit strain.
    pub levers: Vec<(usize, [f64; 2])>,
}

/// Pairs the edges of the RVE whose bounding box is `lo`–`hi`; positions are measured from
/// `origin` (the box centre).
pub fn periodic_ties(mesh: &Mesh, lo: [f64; 2], hi: [f64; 2], origin: [f64; 2]) -> Result<PeriodicTies, PeriodicError> {
    let size = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let tol = 1e-9 * size;
    let on = |v: f64, edge: f64| (v - edge).abs() <= tol;
    let mut node_map: Vec<usize> = (0..mesh.num_nodes()).collect();
    let mut levers = Vec::new();
    for (n, p) in mesh.nodes.iter().enumerate() {
        if (on(p[0], lo[0]) || on(p[0], hi[0])) && (on(p[1], lo[1]) || on(p[1], hi[1])) {
            levers.push((n, [p[0] - origin[0], p[1] - origin[1]]));
        }
    }
    // Axis 0: Left (x = lo) ↔ Right (x = hi), positions along y; axis 1: Bottom ↔ Top along x.
    for axis in 0..2 {
        let along = 1 - axis;
        let interior = |p: &[f64; 2]| p[along] > lo[along] + tol && p[along] < hi[along] - tol;
        let edge = |at: f64| -> Vec<Vec<usize>> {
            let mut nodes: Vec<usize> = (0..mesh.num_nodes()).filter(|&n| on(mesh.nodes[n][axis], at) && interior(&mesh.nodes[n])).collect();
            nodes.sort_by(|&a, &b| mesh.nodes[a][along].total_cmp(&mesh.nodes[b][along]).then(a.cmp(&b)));
            // Group coincident nodes (cohesive duplicates) by position.
            let mut groups: Vec<Vec<usize>> = Vec::new();
            for n in nodes {
                match groups.last_mut() {
                    Some(g) if (mesh.nodes[g[0]][along] - mesh.nodes[n][along]).abs() <= tol => g.push(n),
                    _ => groups.push(vec![n]),
                }
            }
            groups
        };
        let (minus, plus) = (edge(lo[axis]), edge(hi[axis]));
        let names = [["Left", "Right"], ["Bottom", "Top"]][axis];
        let unmatched = |g: &[usize], side: &'static str, other: &'static str| PeriodicError::UnpairedNode {
            node: mesh.node_labels.get(g[0]).copied().unwrap_or(g[0] as u64 + 1),
            at: mesh.nodes[g[0]],
            side,
            other,
        };
        let (mut i, mut j) = (0, 0);
        while i < minus.len() || j < plus.len() {
            let (gm, gp) = match (minus.get(i), plus.get(j)) {
                (Some(gm), Some(gp)) => (gm, gp),
                (Some(gm), None) => return Err(unmatched(gm, names[0], names[1])),
                (None, Some(gp)) => return Err(unmatched(gp, names[1], names[0])),
                (None, None) => unreachable!("loop condition"),
            };
            let (ym, yp) = (mesh.nodes[gm[0]][along], mesh.nodes[gp[0]][along]);
            if (ym - yp).abs() > tol {
                return Err(if ym < yp { unmatched(gm, names[0], names[1]) } else { unmatched(gp, names[1], names[0]) });
            }
            let master = gm[0];
            for &n in gm.iter().chain(gp).filter(|&&n| n != master) {
                node_map[n] = master;
                let (p, q) = (mesh.nodes[n], mesh.nodes[master]);
                levers.push((n, [p[0] - q[0], p[1] - q[1]]));
            }
            i += 1;
            j += 1;
        }
    }
    Ok(PeriodicTies { node_map, levers })
}

#[cfg(test)]
mod tests {
    //! Source: the definition above (exact integer/coordinate identities, no tolerance beyond
    //! the pairing tolerance). Setup: a 2 × 2 square grid with a duplicated node on the Right
    //! edge (as cohesive insertion makes), and a grid with one Top node moved.
    use super::*;
    use crate::mesh::unit_square_grid;

    #[test]
    fn edges_pair_by_position_and_duplicates_follow_their_position() {
        let mut m = unit_square_grid(2);
        m.nodes.push([1.0, 0.5]); // duplicate of node 5 (Right edge, middle)
        m.node_labels.push(100);
        let t = periodic_ties(&m, [0.0, 0.0], [1.0, 1.0], [0.5, 0.5]).unwrap();
        // Left middle (3) is the master of Right middle (5) and its duplicate (9).
        assert_eq!((t.node_map[5], t.node_map[9], t.node_map[3]), (3, 3, 3));
        // Bottom middle (1) masters Top middle (7); the centre (4) is free.
        assert_eq!((t.node_map[7], t.node_map[1], t.node_map[4]), (1, 1, 4));
        let lever = |n: usize| t.levers.iter().find(|l| l.0 == n).map(|l| l.1);
        assert_eq!(lever(5), Some([1.0, 0.0]));
        assert_eq!(lever(9), Some([1.0, 0.0]));
        assert_eq!(lever(7), Some([0.0, 1.0]));
        for (corner, x) in [(0, [-0.5, -0.5]), (2, [0.5, -0.5]), (6, [-0.5, 0.5]), (8, [0.5, 0.5])] {
            assert_eq!(lever(corner), Some(x));
            assert_eq!(t.node_map[corner], corner);
        }
        assert_eq!(t.levers.len(), 4 + 3);
    }

    #[test]
    fn a_node_without_partner_is_named() {
        let mut m = unit_square_grid(2);
        m.nodes[7][0] = 0.4; // Top middle moved off the Bottom middle's abscissa
        let e = periodic_ties(&m, [0.0, 0.0], [1.0, 1.0], [0.5, 0.5]).unwrap_err().to_string();
        assert!(e.contains("node 8 at (0.4, 1)") && e.contains("Top edge has no partner on the Bottom edge"), "{e}");
    }
}
