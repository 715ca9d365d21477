//! The `nx × ny` tiling of a periodic cell: the direct numerical simulation (DNS) specimen an
//! FE² run with that cell as its RVE stands for. Shifted copies of the cell, no node shared
//! between tiles, and on every edge between two neighbouring tiles a cohesive element — the
//! seams of `border_cohesive` (see [`crate::seams`]), whose ghost nodes are here the real
//! nodes of the neighbouring tile. A periodic RVE with `border_cohesive` is exactly one tile of
//! this tiling repeated without end, so the tiling differs from FE² only by what its finite
//! size and outer boundary add.
use crate::mesh::{Cell, Mesh};
use crate::periodic::PeriodicError;
use crate::seams::{border_seams, SEAM_SET};
use std::collections::BTreeMap;

/// Node sets of the tiling's outer sides (every node on the side, duplicates included).
pub const SIDE_SETS: [&str; 4] = ["Left", "Right", "Bottom", "Top"];

/// Node set of the tiling's bottom-left corner: the nodes at the block's lowest x and y.
pub const CORNER_SET: &str = "Corner";

/// Tiles `cell` (a periodic mesh: opposite edges meshed alike, as for `bc = "periodic"`)
/// `nx` times along x and `ny` times along y. Tile `(i, j)` is the cell shifted by
/// `(i·Lx, j·Ly)`; its cells keep their element-set names (so one `[assign]` serves cell and
/// tiling), the inter-tile cohesive elements form the set [`SEAM_SET`] (as in the cell with
/// `border_cohesive`), and the node sets are the block's [`SIDE_SETS`] and [`CORNER_SET`].
/// The cell's own node sets are dropped (their meaning does not survive the tiling). Labels
/// are renumbered 1, 2, … in tile order.
pub fn tile_periodic_cell(cell: &Mesh, nx: usize, ny: usize) -> Result<Mesh, PeriodicError> {
    if nx == 0 || ny == 0 {
        return Err(PeriodicError::NoTiles { nx, ny });
    }
    let (lo, hi) = triangle_box(cell).ok_or(PeriodicError::EmptyCell)?;
    let seams = border_seams(cell, lo, hi)?;
    let period = [hi[0] - lo[0], hi[1] - lo[1]];
    let (n, c) = (cell.num_nodes(), cell.num_cells());
    let tile = |i: usize, j: usize| j * nx + i;
    let mut out = Mesh::default();
    for j in 0..ny {
        for i in 0..nx {
            let shift = [i as f64 * period[0], j as f64 * period[1]];
            out.nodes.extend(cell.nodes.iter().map(|p| [p[0] + shift[0], p[1] + shift[1]]));
            let base = tile(i, j) * n;
            out.cells.extend(cell.cells.iter().map(|cl| match cl {
                Cell::Tri3(t) => Cell::Tri3(t.map(|v| v + base)),
                Cell::Cohesive4(q) => Cell::Cohesive4(q.map(|v| v + base)),
            }));
        }
    }
    let mut sets: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (name, members) in &cell.element_sets {
        let all = (0..nx * ny).flat_map(|t| members.iter().map(move |&m| t * c + m)).collect();
        sets.insert(name.clone(), all);
    }
    // Seam `[own_hi, own_lo, ghost_lo, ghost_hi]` (Right edge) or `[own_lo, own_hi, ghost_hi,
    // ghost_lo]` (Top edge): own nodes in this tile, each ghost the master's node in the
    // neighbour to the right (above). Seams on the block's outer Right/Top sides have no
    // neighbour and are left out.
    let mut seam_cells = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            for s in &seams.cells {
                let ghost = s[2] - seams.num_nodes;
                let axis = usize::from(seams.ghosts[ghost].lever[1] != 0.0);
                let (ni, nj) = if axis == 0 { (i + 1, j) } else { (i, j + 1) };
                if ni >= nx || nj >= ny {
                    continue;
                }
                let (own, next) = (tile(i, j) * n, tile(ni, nj) * n);
                let map = |v: usize| if v < seams.num_nodes { own + v } else { next + seams.ghosts[v - seams.num_nodes].master };
                seam_cells.push(out.cells.len());
                out.cells.push(Cell::Cohesive4(s.map(map)));
            }
        }
    }
    sets.insert(SEAM_SET.to_string(), seam_cells);
    out.element_sets = sets;
    out.node_labels = (1..=out.nodes.len() as u64).collect();
    out.cell_labels = (1..=out.cells.len() as u64).collect();
    let block_lo = lo;
    let block_hi = [lo[0] + nx as f64 * period[0], lo[1] + ny as f64 * period[1]];
    let tol = 1e-9 * period[0].max(period[1]);
    let on = |v: f64, at: f64| (v - at).abs() <= tol;
    let used = used_by_triangles(&out);
    let side = |axis: usize, at: f64| (0..out.nodes.len()).filter(|&v| used[v] && on(out.nodes[v][axis], at)).collect::<Vec<_>>();
    let sides = [side(0, block_lo[0]), side(0, block_hi[0]), side(1, block_lo[1]), side(1, block_hi[1])];
    let corner: Vec<usize> = sides[0].iter().copied().filter(|&v| on(out.nodes[v][1], block_lo[1])).collect();
    for (name, nodes) in SIDE_SETS.iter().zip(sides) {
        out.node_sets.insert(name.to_string(), nodes);
    }
    out.node_sets.insert(CORNER_SET.to_string(), corner);
    Ok(out)
}

/// Bounding box of the nodes used by triangles (a mesh may carry unused nodes).
fn triangle_box(mesh: &Mesh) -> Option<([f64; 2], [f64; 2])> {
    let used = used_by_triangles(mesh);
    let mut b: Option<([f64; 2], [f64; 2])> = None;
    for (p, _) in mesh.nodes.iter().zip(&used).filter(|(_, &u)| u) {
        let (lo, hi) = b.get_or_insert((*p, *p));
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    b
}

fn used_by_triangles(mesh: &Mesh) -> Vec<bool> {
    let mut used = vec![false; mesh.num_nodes()];
    for cell in &mesh.cells {
        if let Cell::Tri3(t) = cell {
            t.iter().for_each(|&v| used[v] = true);
        }
    }
    used
}

#[cfg(test)]
mod tests {
    //! Source: the definitions above (exact counts and coordinates). Setup: the 2 × 2 unit grid
    //! (8 triangles, 9 nodes; 2 border edges per side) tiled 3 × 2.
    use super::*;
    use crate::element::CohesiveGeometry;
    use crate::mesh::unit_square_grid;

    /// Expected: 6 tiles × 9 nodes and 8 triangles; seams on the inner edges only: 2 per
    /// vertical tile interface ((3 − 1) × 2 interfaces) and 2 per horizontal one (3 × (2 − 1)):
    /// (2·2 + 3·1)·2 = 14; every seam's facing nodes coincide (the tiles touch) and its normal is
    /// +x or +y; Left holds the 3 Left nodes of each of the 2 tiles of column 0 (x = 0; tiles
    /// share no node, so y = 1 appears twice), Right likewise at x = 3, Top 3 nodes of each of the
    /// 3 top tiles at y = 2, Corner the single node at the origin; the cell's own set is
    /// repeated.
    #[test]
    fn a_grid_cell_tiles_with_seams_on_the_inner_edges() {
        let mut cell = unit_square_grid(2);
        cell.element_sets.insert("Matrix".into(), (0..cell.num_cells()).collect());
        let t = tile_periodic_cell(&cell, 3, 2).unwrap();
        assert_eq!((t.num_nodes(), t.element_sets["Matrix"].len()), (54, 48));
        let seams = &t.element_sets[SEAM_SET];
        assert_eq!(seams.len(), 14);
        for &s in seams {
            let Cell::Cohesive4(q) = t.cells[s] else { panic!("seam {s} is cohesive") };
            let x = q.map(|v| t.nodes[v]);
            assert_eq!((x[0], x[1]), (x[3], x[2]), "seam {s}: facing nodes coincide");
            let n = CohesiveGeometry::new(x).unwrap().normal;
            assert!(n == [1.0, 0.0] || n == [0.0, 1.0], "seam {s}: normal {n:?}");
        }
        let xs = |set: &str, k: usize| t.node_sets[set].iter().map(|&v| t.nodes[v][k]).collect::<Vec<_>>();
        assert!(xs("Left", 0).iter().all(|&x| x == 0.0) && xs("Left", 0).len() == 6);
        assert!(xs("Right", 0).iter().all(|&x| x == 3.0) && xs("Right", 0).len() == 6);
        assert!(xs("Top", 1).iter().all(|&y| y == 2.0) && xs("Top", 1).len() == 9);
        assert_eq!(t.node_sets[CORNER_SET].iter().map(|&v| t.nodes[v]).collect::<Vec<_>>(), vec![[0.0, 0.0]]);
        assert_eq!(t.node_labels.last(), Some(&54));
    }

    #[test]
    fn a_non_periodic_cell_or_an_empty_tiling_is_an_error() {
        let mut cell = unit_square_grid(2);
        assert!(tile_periodic_cell(&cell, 0, 2).unwrap_err().to_string().contains("at least one tile"));
        cell.nodes[7][0] = 0.4;
        assert!(tile_periodic_cell(&cell, 2, 2).unwrap_err().to_string().contains("has no partner"));
    }
}
