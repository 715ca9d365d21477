//! Cohesive seams across the border of a periodic RVE (`border_cohesive`): the geometry of
//! the ghost nodes and seam elements that make a periodic cell exactly one tile of its tiling,
//! so that cracks may cross the border.
//!
//! Why ghost nodes: in the infinite tiling of a cell with cohesive elements between the tiles,
//! the element joining the Right edge of a tile to the Left edge of its right neighbour has the
//! tile's own Right nodes on one face and the neighbour's Left nodes on the other; for a
//! periodic field the neighbour's node moves as `u(x⁻) + ε̄·(x⁺ − x⁻)`. A ghost node is exactly
//! that node: the image of a Left (Bottom) node at `x⁺ = x⁻ + Lx e_x` (`x⁻ + Ly e_y`), tied to
//! it with the lever `x⁺ − x⁻`, i.e. with the existing tie machinery (slave = master + ε̄·lever).
//! Condensation of C* and the stress average (modes · f_int / V) therefore need no new code:
//! the reaction on a ghost is the seam traction force, and the levers are the periods.
//! The seam opening `u_ghost − u_own = u(x⁻) + ε̄·(x⁺ − x⁻) − u(x⁺)` is zero for a periodic
//! field and the crack opening across the border otherwise.
//!
//! No other node is tied: the duplicates a crack leaves on the border are independent, as in the
//! tiling. The only rigid motion left is the translation (the only rigid motion of a torus; a
//! rotation opens the seams), removed by prescribing one *anchor* node at `ε̄·(x − origin)`.
//! The total internal force of the cell vanishes (every element's forces sum to zero), and every
//! free node (with its ghosts) is in equilibrium, so the anchor's reaction is zero at
//! equilibrium for every ε̄: σ̄ and C* do not depend on which node is the anchor.
//!
//! The anchor must not be the master of a ghost: the strain modes carry on a ghost only its
//! offset from its master, which is the ghost's whole prescribed motion only when the master
//! is free.
use crate::mesh::{Cell, Mesh};
use crate::periodic::{PeriodicError, PeriodicTies};
use std::collections::BTreeMap;

/// Name of the element set of the seam cells.
pub const SEAM_SET: &str = "BorderCohesive";

/// The image of a Left or Bottom node on the opposite side.
#[derive(Debug, Clone, PartialEq)]
pub struct Ghost {
    /// The Left/Bottom node the ghost moves with.
    pub master: usize,
    /// Image position `x_master + lever`.
    pub position: [f64; 2],
    /// `x_ghost − x_master`: the period `(Lx, 0)` or `(0, Ly)`.
    pub lever: [f64; 2],
}

/// Ghost nodes and seam cells of one mesh. Node indices below `num_nodes` are the mesh's own;
/// ghost `g` is node `num_nodes + g` of the mesh after [`BorderSeams::add_to`].
#[derive(Debug, Clone, PartialEq)]
pub struct BorderSeams {
    pub num_nodes: usize,
    pub ghosts: Vec<Ghost>,
    /// `Cohesive4` node lists: bottom face on the Right (Top) edge's own nodes, top face on the
    /// ghosts of the matching Left (Bottom) edge; the normal points out of the cell (+x on Right,
    /// +y on Top), node 3 faces node 0.
    pub cells: Vec<[usize; 4]>,
}

/// A triangle edge on one side of the bounding box: its two nodes ordered along the side.
#[derive(Debug, Clone, Copy)]
struct SideEdge {
    nodes: [usize; 2],
}

/// Finds the border edges of `mesh` (bounding box `lo`–`hi`), pairs every Right edge with the
/// Left edge at the same heights and every Top edge with the Bottom edge at the same abscissae
/// (to 1e-9 of the cell size, as [`crate::periodic::periodic_ties`]), and builds one ghost per
/// distinct Left (Bottom) node of a paired edge and one seam per pair. A border edge without
/// partner is an error naming its nodes.
pub fn border_seams(mesh: &Mesh, lo: [f64; 2], hi: [f64; 2]) -> Result<BorderSeams, PeriodicError> {
    let size = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let tol = 1e-9 * size;
    let period = [hi[0] - lo[0], hi[1] - lo[1]];
    // Edges used by one triangle only (border edges, and crack faces inside the cell).
    let mut count: BTreeMap<[usize; 2], usize> = BTreeMap::new();
    for cell in &mesh.cells {
        if let Cell::Tri3(t) = cell {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *count.entry([a.min(b), a.max(b)]).or_insert(0) += 1;
            }
        }
    }
    let on = |v: f64, at: f64| (v - at).abs() <= tol;
    // sides[axis][0] = minus side (Left/Bottom), [1] = plus side (Right/Top).
    let mut sides: [[Vec<SideEdge>; 2]; 2] = Default::default();
    for (&[a, b], &n) in &count {
        if n != 1 {
            continue;
        }
        let (pa, pb) = (mesh.nodes[a], mesh.nodes[b]);
        for axis in 0..2 {
            let along = 1 - axis;
            for (s, at) in [lo[axis], hi[axis]].into_iter().enumerate() {
                if on(pa[axis], at) && on(pb[axis], at) {
                    let nodes = if pa[along] <= pb[along] { [a, b] } else { [b, a] };
                    sides[axis][s].push(SideEdge { nodes });
                }
            }
        }
    }
    let mut ghosts: Vec<Ghost> = Vec::new();
    let mut ghost_of: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    let mut cells = Vec::new();
    let n0 = mesh.num_nodes();
    for axis in 0..2 {
        let along = 1 - axis;
        let key = |e: &SideEdge| (mesh.nodes[e.nodes[0]][along], mesh.nodes[e.nodes[1]][along]);
        for side in sides[axis].iter_mut() {
            side.sort_by(|a, b| key(a).0.total_cmp(&key(b).0).then(key(a).1.total_cmp(&key(b).1)).then(a.nodes.cmp(&b.nodes)));
        }
        let names = [["Left", "Right"], ["Bottom", "Top"]][axis];
        let what = ["heights", "abscissae"][axis];
        let unmatched = |e: &SideEdge, s: usize| {
            let label = |n: usize| mesh.node_labels.get(n).copied().unwrap_or(n as u64 + 1);
            PeriodicError::UnpairedEdge {
                from: label(e.nodes[0]),
                from_at: mesh.nodes[e.nodes[0]],
                to: label(e.nodes[1]),
                to_at: mesh.nodes[e.nodes[1]],
                side: names[s],
                other: names[1 - s],
                along: what,
            }
        };
        let (minus, plus) = (&sides[axis][0], &sides[axis][1]);
        let (mut i, mut j) = (0, 0);
        while i < minus.len() || j < plus.len() {
            let (em, ep) = match (minus.get(i), plus.get(j)) {
                (Some(em), Some(ep)) => (em, ep),
                (Some(em), None) => return Err(unmatched(em, 0)),
                (None, Some(ep)) => return Err(unmatched(ep, 1)),
                (None, None) => unreachable!("loop condition"),
            };
            let (km, kp) = (key(em), key(ep));
            if (km.0 - kp.0).abs() > tol || (km.1 - kp.1).abs() > tol {
                let minus_first = ((km.0 - kp.0).abs() > tol && km.0 < kp.0) || ((km.0 - kp.0).abs() <= tol && km.1 < kp.1);
                return Err(if minus_first { unmatched(em, 0) } else { unmatched(ep, 1) });
            }
            let mut ghost = |master: usize| -> usize {
                *ghost_of.entry((axis, master)).or_insert_with(|| {
                    let mut lever = [0.0; 2];
                    lever[axis] = period[axis];
                    let p = mesh.nodes[master];
                    ghosts.push(Ghost { master, position: [p[0] + lever[0], p[1] + lever[1]], lever });
                    n0 + ghosts.len() - 1
                })
            };
            let (g_lo, g_hi) = (ghost(em.nodes[0]), ghost(em.nodes[1]));
            let [p_lo, p_hi] = ep.nodes;
            // Right: bottom face traversed downwards, so n = (−t_y, t_x) = +x; Top: along +x,
            // so n = +y. Node 2 faces node 1, node 3 faces node 0.
            cells.push(if axis == 0 { [p_hi, p_lo, g_lo, g_hi] } else { [p_lo, p_hi, g_hi, g_lo] });
            i += 1;
            j += 1;
        }
    }
    Ok(BorderSeams { num_nodes: n0, ghosts, cells })
}

impl BorderSeams {
    /// Whether mesh node `n` is the master of a ghost.
    pub fn is_master(&self, n: usize) -> bool {
        self.ghosts.iter().any(|g| g.master == n)
    }

    /// Whether `n` can be the anchor: one of the mesh's own nodes, used by a triangle, and not
    /// the master of a ghost (see the module notes).
    pub fn can_anchor(&self, mesh: &Mesh, n: usize) -> bool {
        n < self.num_nodes && !self.is_master(n) && mesh.cells.iter().any(|c| matches!(c, Cell::Tri3(t) if t.contains(&n)))
    }

    /// The default anchor: the admissible node closest to `origin` (the box centre), the lowest
    /// index among equally close ones; `None` if no node is admissible.
    pub fn default_anchor(&self, mesh: &Mesh, origin: [f64; 2]) -> Option<usize> {
        let mut used = vec![false; self.num_nodes];
        for cell in &mesh.cells {
            if let Cell::Tri3(t) = cell {
                for &n in t {
                    used[n] = true;
                }
            }
        }
        for g in &self.ghosts {
            used[g.master] = false;
        }
        let d2 = |n: usize| (mesh.nodes[n][0] - origin[0]).powi(2) + (mesh.nodes[n][1] - origin[1]).powi(2);
        (0..self.num_nodes).filter(|&n| used[n]).min_by(|&a, &b| d2(a).total_cmp(&d2(b)).then(a.cmp(&b)))
    }

    /// Appends the ghost nodes and seam cells to `mesh` (the mesh the seams were built from):
    /// node and cell labels continue after the largest existing ones, and the seams form the
    /// element set [`SEAM_SET`]. Returns the indices of the seam cells.
    pub fn add_to(&self, mesh: &mut Mesh) -> Vec<usize> {
        assert_eq!(mesh.num_nodes(), self.num_nodes, "seams belong to this mesh");
        let pad = |labels: &mut Vec<u64>, n: usize| {
            let start = labels.len();
            labels.extend((start..n).map(|i| i as u64 + 1));
        };
        pad(&mut mesh.node_labels, mesh.nodes.len());
        pad(&mut mesh.cell_labels, mesh.cells.len());
        let next_node = mesh.node_labels.iter().copied().max().unwrap_or(0);
        for (g, ghost) in self.ghosts.iter().enumerate() {
            mesh.nodes.push(ghost.position);
            mesh.node_labels.push(next_node + 1 + g as u64);
        }
        let next_cell = mesh.cell_labels.iter().copied().max().unwrap_or(0);
        let first = mesh.cells.len();
        for (k, &c) in self.cells.iter().enumerate() {
            mesh.cells.push(Cell::Cohesive4(c));
            mesh.cell_labels.push(next_cell + 1 + k as u64);
        }
        let indices: Vec<usize> = (first..mesh.cells.len()).collect();
        mesh.element_sets.insert(SEAM_SET.to_string(), indices.clone());
        indices
    }

    /// Ties of the mesh after [`BorderSeams::add_to`]: every ghost moves with its master plus
    /// `ε̄·lever`, and `anchor` is prescribed at `ε̄·(x − origin)`; no other node is tied.
    pub fn ties(&self, mesh: &Mesh, anchor: usize, origin: [f64; 2]) -> PeriodicTies {
        let mut node_map: Vec<usize> = (0..self.num_nodes + self.ghosts.len()).collect();
        let p = mesh.nodes[anchor];
        let mut levers = vec![(anchor, [p[0] - origin[0], p[1] - origin[1]])];
        for (g, ghost) in self.ghosts.iter().enumerate() {
            node_map[self.num_nodes + g] = ghost.master;
            levers.push((self.num_nodes + g, ghost.lever));
        }
        PeriodicTies { node_map, levers }
    }
}

#[cfg(test)]
mod tests {
    //! Source: the definitions above (exact index and coordinate identities). Setup: a 2 × 2
    //! unit grid (nodes 0–8 row by row), and the same grid with one Top node moved.
    use super::*;
    use crate::element::CohesiveGeometry;
    use crate::mesh::unit_square_grid;

    /// Expected: 2 seams per side pair (4 cells), ghosts of Left nodes 0, 3, 6 at x + 1 and of
    /// Bottom nodes 0, 1, 2 at y + 1 (6 ghosts; corner 0 has both); every seam's facing nodes
    /// coincide and its normal points out of the cell; labels continue after 9 nodes / 8 cells.
    #[test]
    fn seams_join_right_and_top_edges_to_the_ghosts_of_left_and_bottom() {
        let mut m = unit_square_grid(2);
        let s = border_seams(&m, [0.0, 0.0], [1.0, 1.0]).unwrap();
        let masters: Vec<(usize, [f64; 2])> = s.ghosts.iter().map(|g| (g.master, g.position)).collect();
        assert_eq!(masters, vec![(0, [1.0, 0.0]), (3, [1.0, 0.5]), (6, [1.0, 1.0]), (0, [0.0, 1.0]), (1, [0.5, 1.0]), (2, [1.0, 1.0])]);
        assert_eq!(s.cells, vec![[5, 2, 9, 10], [8, 5, 10, 11], [6, 7, 13, 12], [7, 8, 14, 13]]);
        let cells = s.add_to(&mut m);
        assert_eq!(cells, vec![8, 9, 10, 11]);
        assert_eq!(m.node_labels[9..], [10, 11, 12, 13, 14, 15]);
        assert_eq!(m.cell_labels[8..], [9, 10, 11, 12]);
        for (k, &c) in cells.iter().enumerate() {
            let Cell::Cohesive4(n) = m.cells[c] else { panic!("seam is cohesive") };
            let x = n.map(|i| m.nodes[i]);
            assert_eq!((x[0], x[1]), (x[3], x[2]), "seam {k}: facing nodes coincide");
            let g = CohesiveGeometry::new(x).unwrap();
            assert_eq!(g.normal, if k < 2 { [1.0, 0.0] } else { [0.0, 1.0] }, "seam {k}");
        }
        let t = s.ties(&m, 4, [0.5, 0.5]);
        assert_eq!(t.node_map[9..], [0, 3, 6, 0, 1, 2]);
        assert_eq!(t.levers[0], (4, [0.0, 0.0]));
        assert_eq!(t.levers[1], (9, [1.0, 0.0]));
        assert_eq!(t.levers[4], (12, [0.0, 1.0]));
        // Masters cannot anchor; the centre is the default.
        assert!(!s.can_anchor(&m, 0) && !s.can_anchor(&m, 1) && s.can_anchor(&m, 8) && !s.can_anchor(&m, 9));
        assert_eq!(s.default_anchor(&m, [0.5, 0.5]), Some(4));
    }

    #[test]
    fn an_edge_without_partner_is_named() {
        let mut m = unit_square_grid(2);
        m.nodes[7][0] = 0.4; // Top middle moved: the Top edges no longer match the Bottom ones
        let e = border_seams(&m, [0.0, 0.0], [1.0, 1.0]).unwrap_err().to_string();
        assert!(e.contains("border edge from node 7 at (0, 1) to node 8 at (0.4, 1) on the Top edge has no partner on the Bottom edge"), "{e}");
    }
}
