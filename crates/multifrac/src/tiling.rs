//! The `nx × ny` tiling of a periodic cell: the direct numerical simulation (DNS) specimen an
//! FE² run with that cell as its RVE stands for. Shifted copies of the cell and, on every edge
//! between two neighbouring tiles, what the cell's `border_cohesive` puts on its border (see
//! [`crate::seams`]): a cohesive element of the interface the two sides form (its ghost nodes
//! are here the real nodes of the neighbouring tile), or, between two particle triangles of a
//! cell whose particles do not crack, no element: the two tiles share those nodes, so a particle
//! cut by the cell border is whole across the tile border. A periodic RVE with `border_cohesive`
//! is exactly one tile of this tiling repeated without end, so the tiling differs from FE² only
//! by what its finite size and outer boundary add.
use crate::mesh::{Cell, Mesh};
use crate::periodic::PeriodicError;
use crate::seams::{border_seams, Interface, Phases};
use std::collections::BTreeMap;

/// Node sets of the tiling's outer sides (every node on the side, duplicates included).
pub const SIDE_SETS: [&str; 4] = ["Left", "Right", "Bottom", "Top"];

/// Node set of the tiling's bottom-left corner: the nodes at the block's lowest x and y.
pub const CORNER_SET: &str = "Corner";

/// Tiles `cell` (a periodic mesh: opposite edges meshed alike, as for `bc = "periodic"`)
/// `nx` times along x and `ny` times along y. Tile `(i, j)` is the cell shifted by
/// `(i·Lx, j·Ly)`; its cells keep their element-set names (so one `[assign]` serves cell and
/// tiling). Between two tiles, by the phases of the two triangles ([`Phases::from_sets`]: set
/// `Phase2` particles, the rest matrix): matrix–matrix edges get a cohesive element in the set
/// [`SEAM_SET`](crate::seams::SEAM_SET) (`BorderCohesive`, always present), matrix–particle edges one in
/// `BorderAdhesive`, particle–particle edges one in `BorderParticleCohesive` when the cell's
/// particles crack (set `ParticleCohesive`) and otherwise none: the nodes of the right (upper)
/// tile's edge are merged into those of the left (lower) tile's. The node sets are the block's
/// [`SIDE_SETS`] and [`CORNER_SET`]; the cell's own node sets are dropped (their meaning does
/// not survive the tiling). Nodes are numbered in tile order, merged ones left out; labels are
/// renumbered 1, 2, ….
pub fn tile_periodic_cell(cell: &Mesh, nx: usize, ny: usize) -> Result<Mesh, PeriodicError> {
    if nx == 0 || ny == 0 {
        return Err(PeriodicError::NoTiles { nx, ny });
    }
    let (lo, hi) = triangle_box(cell).ok_or(PeriodicError::EmptyCell)?;
    let seams = border_seams(cell, lo, hi, &Phases::from_sets(cell))?;
    let period = [hi[0] - lo[0], hi[1] - lo[1]];
    let (n, c) = (cell.num_nodes(), cell.num_cells());
    let tile = |i: usize, j: usize| j * nx + i;
    // Neighbour of tile (i, j) across its Right (axis 0) or Top (axis 1) edge, if in the block.
    let next = |i: usize, j: usize, axis: usize| {
        let (ni, nj) = if axis == 0 { (i + 1, j) } else { (i, j + 1) };
        (ni < nx && nj < ny).then(|| tile(ni, nj))
    };
    let mut nodes: Vec<[f64; 2]> = Vec::with_capacity(nx * ny * n);
    let mut cells: Vec<Cell> = Vec::with_capacity(nx * ny * (c + seams.cells.len()));
    for j in 0..ny {
        for i in 0..nx {
            let shift = [i as f64 * period[0], j as f64 * period[1]];
            nodes.extend(cell.nodes.iter().map(|p| [p[0] + shift[0], p[1] + shift[1]]));
            let base = tile(i, j) * n;
            cells.extend(cell.cells.iter().map(|cl| match cl {
                Cell::Tri3(t) => Cell::Tri3(t.map(|v| v + base)),
                Cell::Cohesive4(q) => Cell::Cohesive4(q.map(|v| v + base)),
            }));
        }
    }
    // Tied (particle–particle) edges: the Right (Top) node of a tile is the Left (Bottom) node
    // of its neighbour. `merged[v]` ends as the node v becomes: the lowest index of its class
    // (a particle over a tile corner joins the four corner copies into one class).
    let mut merged: Vec<usize> = (0..nodes.len()).collect();
    for j in 0..ny {
        for i in 0..nx {
            for p in &seams.pairs {
                if let Some(t) = next(i, j, p.axis) {
                    let (a, b) = (tile(i, j) * n + p.plus, t * n + p.minus);
                    union(&mut merged, a, b);
                }
            }
        }
    }
    for v in 0..merged.len() {
        merged[v] = find(&mut merged, v);
    }
    let mut sets: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (name, members) in &cell.element_sets {
        let all = (0..nx * ny).flat_map(|t| members.iter().map(move |&m| t * c + m)).collect();
        sets.insert(name.clone(), all);
    }
    // Seam `[own_hi, own_lo, ghost_lo, ghost_hi]` (Right edge) or `[own_lo, own_hi, ghost_hi,
    // ghost_lo]` (Top edge): own nodes in this tile, each ghost the node it is the image of in
    // the neighbour to the right (above). Seams on the block's outer Right/Top sides have no
    // neighbour and are left out.
    let mut seam_sets: [Vec<usize>; 3] = Default::default();
    for j in 0..ny {
        for i in 0..nx {
            for (s, kind) in seams.cells.iter().zip(&seams.kinds) {
                let Some(t) = next(i, j, seams.ghosts[s[2] - seams.num_nodes].axis) else { continue };
                let (own, other) = (tile(i, j) * n, t * n);
                let map = |v: usize| if v < seams.num_nodes { own + v } else { other + seams.ghosts[v - seams.num_nodes].of };
                seam_sets[kind.index()].push(cells.len());
                cells.push(Cell::Cohesive4(s.map(map)));
            }
        }
    }
    for kind in Interface::ALL {
        let members = std::mem::take(&mut seam_sets[kind.index()]);
        if kind == Interface::MatrixMatrix || !members.is_empty() {
            sets.insert(kind.seam_set().to_string(), members);
        }
    }
    // Renumber the nodes that remain (the merge targets), in order.
    let mut index = vec![usize::MAX; nodes.len()];
    let mut out = Mesh::default();
    for (v, p) in nodes.iter().enumerate() {
        if merged[v] == v {
            index[v] = out.nodes.len();
            out.nodes.push(*p);
        }
    }
    let renumber = |v: usize| index[merged[v]];
    out.cells = cells
        .into_iter()
        .map(|cl| match cl {
            Cell::Tri3(t) => Cell::Tri3(t.map(renumber)),
            Cell::Cohesive4(q) => Cell::Cohesive4(q.map(renumber)),
        })
        .collect();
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

/// Root of `v` in the merge forest (path halving).
fn find(parent: &mut [usize], mut v: usize) -> usize {
    while parent[v] != v {
        parent[v] = parent[parent[v]];
        v = parent[v];
    }
    v
}

/// Joins the classes of `a` and `b`; the lower root survives, so every class ends at its
/// lowest node (which keeps the tile order of the remaining nodes).
fn union(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        let (keep, drop) = (ra.min(rb), ra.max(rb));
        parent[drop] = keep;
    }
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
    use crate::seams::SEAM_SET;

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

    /// Setup: the 2 × 2 grid, (a) all particles (set `Phase2`), tiled 2 × 2; (b) its top row of
    /// squares particles, tiled 2 × 1. Expected: (a) a conforming 4 × 4 grid, 25 nodes (the
    /// 36 − 11 merged ones: 3 per inner vertical tile border and row of tiles, 3 per inner
    /// horizontal one and column, the block centre counted once), 32 triangles, no seam, the
    /// set `BorderCohesive` empty, 5 nodes on each side; (b) the upper Right–Left pair tied (2
    /// nodes merged: 16 nodes), one matrix–matrix seam between the tiles (the lower pair) and no
    /// `BorderAdhesive` (its pairs are on the block's outer Top/Bottom sides).
    #[test]
    fn particles_are_whole_across_tiles() {
        let mut cell = unit_square_grid(2);
        cell.element_sets.insert("Phase2".into(), (0..8).collect());
        let t = tile_periodic_cell(&cell, 2, 2).unwrap();
        assert_eq!((t.num_nodes(), t.num_cells(), t.element_sets[SEAM_SET].len()), (25, 32, 0));
        let mut xs: Vec<[f64; 2]> = t.nodes.clone();
        xs.sort_by(|a, b| a[1].total_cmp(&b[1]).then(a[0].total_cmp(&b[0])));
        xs.dedup();
        assert_eq!(xs.len(), 25, "no two nodes at one position");
        for set in SIDE_SETS {
            assert_eq!(t.node_sets[set].len(), 5, "{set}");
        }

        let mut cell = unit_square_grid(2);
        cell.element_sets.insert("Phase2".into(), vec![4, 5, 6, 7]);
        let t = tile_periodic_cell(&cell, 2, 1).unwrap();
        assert_eq!(t.num_nodes(), 16);
        assert_eq!(t.element_sets[SEAM_SET].len(), 1);
        assert!(!t.element_sets.contains_key("BorderAdhesive"));
        let Cell::Cohesive4(q) = t.cells[t.element_sets[SEAM_SET][0]] else { panic!("seam is cohesive") };
        assert_eq!(q.map(|v| t.nodes[v]), [[1.0, 0.5], [1.0, 0.0], [1.0, 0.0], [1.0, 0.5]]);
    }

    #[test]
    fn a_non_periodic_cell_or_an_empty_tiling_is_an_error() {
        let mut cell = unit_square_grid(2);
        assert!(tile_periodic_cell(&cell, 0, 2).unwrap_err().to_string().contains("at least one tile"));
        cell.nodes[7][0] = 0.4;
        assert!(tile_periodic_cell(&cell, 2, 2).unwrap_err().to_string().contains("has no partner"));
    }
}
