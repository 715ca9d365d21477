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
//! **Seams only where the material can crack.** Inside the cell an edge carries a cohesive
//! element by the phases of its two triangles: matrix–matrix (set `Cohesive`), matrix–particle
//! (`Adhesive`), particle–particle only when the particles crack (`ParticleCohesive`, the
//! preprocessor's `particle_particle`). A border edge pair is treated the same way, by the
//! phases ([`Phases`]) of the triangle on the Right (Top) edge and of its partner on the Left
//! (Bottom) edge: a seam of that interface type ([`Interface`]), or, for two particle
//! triangles of a cell whose particles do not crack, no seam: the two edges are *tied*, each
//! Right (Top) node moving with its Left (Bottom) partner as `u(x⁺) = u(x⁻) + ε̄·(x⁺ − x⁻)`, as
//! under plain periodic BCs. A particle cut by the border is then whole across it, as in the
//! tiling of the material (where those two nodes are one node).
//!
//! Tied nodes form classes (a particle over a box corner ties its four corner copies: the
//! Right–Left pairs and the Top–Bottom pairs chain). Each class has one free *root* (its lowest
//! node index) and every other member moves with the root as `u_root + ε̄·(s_x Lx, s_y Ly)`, its
//! integer period shift `s` from the root: the tie machinery holds one level of slaves only.
//! Mixed nodes need nothing else: a node that is tied on one side and carries a seam on the
//! other (the end of a particle–particle stretch of the border where a matrix–particle stretch
//! begins, or a box corner whose Right edge is tied and whose Top edge is a seam) is a slave
//! like any tied node, and the seam element just uses it — its motion is that of the node it is
//! merged with in the tiling. A ghost whose Left (Bottom) node is tied moves with that node's
//! root, its lever the period plus the node's own shift.
//!
//! No other node is tied: the duplicates a crack leaves on the border are independent, as in the
//! tiling. The only rigid motion left is the translation (the only rigid motion of a torus; a
//! rotation opens the seams), removed by prescribing one *anchor* node at `ε̄·(x − origin)`.
//! The total internal force of the cell vanishes (every element's forces sum to zero), and every
//! free node (with its ghosts and tied images) is in equilibrium, so the anchor's reaction is
//! zero at equilibrium for every ε̄: σ̄ and C* do not depend on which node is the anchor.
//!
//! The anchor must not be the master of a ghost nor in a tie class: the strain modes carry on a
//! ghost (a tied node) only its offset from its master, which is its whole prescribed motion
//! only when the master is free.
use crate::mesh::{Cell, Mesh};
use crate::periodic::{PeriodicError, PeriodicTies};
use std::collections::BTreeMap;

/// Name of the element set of the matrix–matrix seams (of every seam when the cell has no
/// particles).
pub const SEAM_SET: &str = "BorderCohesive";

/// Element set of the RVE mesh holding the particle triangles (the preprocessor's `Phase2`);
/// every other triangle is matrix.
pub const PARTICLE_SET: &str = "Phase2";

/// Element set of the particle–particle cohesive elements: when it is in the mesh and not
/// empty the particles crack, and particle–particle border edges get seams.
pub const PARTICLE_COHESIVE_SET: &str = "ParticleCohesive";

/// The interface a border edge pair forms, as the cohesive sets inside the cell name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Interface {
    /// Matrix on both sides (inside the cell: set `Cohesive`).
    MatrixMatrix,
    /// Matrix on one side, particle on the other (`Adhesive`).
    MatrixParticle,
    /// Particle on both sides (`ParticleCohesive`; a seam only when the particles crack).
    ParticleParticle,
}

impl Interface {
    /// All three, in the order their laws are appended to a cell.
    pub const ALL: [Interface; 3] = [Interface::MatrixMatrix, Interface::MatrixParticle, Interface::ParticleParticle];

    /// Index into [`Interface::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Element set of the seams of this interface (in the cell with `border_cohesive`, and
    /// between the tiles of a tiling).
    pub fn seam_set(self) -> &'static str {
        match self {
            Interface::MatrixMatrix => SEAM_SET,
            Interface::MatrixParticle => "BorderAdhesive",
            Interface::ParticleParticle => "BorderParticleCohesive",
        }
    }

    /// Element set of this interface's cohesive elements inside the cell (whose `[assign]` law
    /// the seams take by default).
    pub fn cell_set(self) -> &'static str {
        match self {
            Interface::MatrixMatrix => "Cohesive",
            Interface::MatrixParticle => "Adhesive",
            Interface::ParticleParticle => PARTICLE_COHESIVE_SET,
        }
    }

    /// For messages: "matrix–matrix" etc.
    pub fn name(self) -> &'static str {
        match self {
            Interface::MatrixMatrix => "matrix–matrix",
            Interface::MatrixParticle => "matrix–particle",
            Interface::ParticleParticle => "particle–particle",
        }
    }
}

/// Which triangles are particles, and whether particles crack: what decides the interface of a
/// border edge pair.
#[derive(Debug, Clone, PartialEq)]
pub struct Phases {
    /// Per cell of the mesh: whether it is a particle triangle.
    pub particle: Vec<bool>,
    /// Whether particle–particle edges carry cohesive elements (then they get seams too).
    pub particles_crack: bool,
}

impl Phases {
    /// From the RVE mesh's element sets: triangles in [`PARTICLE_SET`] are particles, the
    /// rest matrix; particles crack when [`PARTICLE_COHESIVE_SET`] is there and not empty. A
    /// mesh without `Phase2` is all matrix: every border edge pair gets a matrix–matrix seam.
    pub fn from_sets(mesh: &Mesh) -> Phases {
        let mut particle = vec![false; mesh.num_cells()];
        for &c in mesh.element_set(PARTICLE_SET).unwrap_or(&[]) {
            if let Some(p) = particle.get_mut(c) {
                *p = matches!(mesh.cells[c], Cell::Tri3(_));
            }
        }
        let particles_crack = mesh.element_set(PARTICLE_COHESIVE_SET).is_some_and(|s| !s.is_empty());
        Phases { particle, particles_crack }
    }

    /// Every triangle matrix: a seam on every border edge pair.
    pub fn all_matrix(mesh: &Mesh) -> Phases {
        Phases { particle: vec![false; mesh.num_cells()], particles_crack: false }
    }

    fn interface(&self, a: usize, b: usize) -> Interface {
        let p = |c: usize| self.particle.get(c).copied().unwrap_or(false);
        match (p(a), p(b)) {
            (false, false) => Interface::MatrixMatrix,
            (true, true) => Interface::ParticleParticle,
            _ => Interface::MatrixParticle,
        }
    }
}

/// The image of a Left or Bottom node on the opposite side.
#[derive(Debug, Clone, PartialEq)]
pub struct Ghost {
    /// The Left/Bottom node of which the ghost is the image.
    pub of: usize,
    /// 0: image across the Right edge (`+Lx`), 1: across the Top edge (`+Ly`).
    pub axis: usize,
    /// The free node the ghost moves with: `of`, or the root of `of`'s tie class.
    pub master: usize,
    /// Image position `x_of + period`.
    pub position: [f64; 2],
    /// The ghost's offset from its master per unit ε̄: the period `(Lx, 0)` or `(0, Ly)`, plus
    /// the shift of `of` from its root when `of` is tied.
    pub lever: [f64; 2],
}

/// A Right (Top) node tied to its Left (Bottom) partner by a particle–particle edge pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImagePair {
    /// The node on the Right (Top) edge.
    pub plus: usize,
    /// Its partner on the Left (Bottom) edge, at `x_plus − period`.
    pub minus: usize,
    /// 0: Right–Left, 1: Top–Bottom.
    pub axis: usize,
}

/// A tied node of the cell: it moves as `u_master + ε̄·lever`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tie {
    pub node: usize,
    /// The free root of its class.
    pub master: usize,
    /// `x_node − x_master`, as whole periods.
    pub lever: [f64; 2],
}

/// Ghost nodes, seam cells and ties of one mesh. Node indices below `num_nodes` are the
/// mesh's own; ghost `g` is node `num_nodes + g` of the mesh after [`BorderSeams::add_to`].
#[derive(Debug, Clone, PartialEq)]
pub struct BorderSeams {
    pub num_nodes: usize,
    pub ghosts: Vec<Ghost>,
    /// `Cohesive4` node lists: bottom face on the Right (Top) edge's own nodes, top face on the
    /// ghosts of the matching Left (Bottom) edge; the normal points out of the cell (+x on Right,
    /// +y on Top), node 3 faces node 0.
    pub cells: Vec<[usize; 4]>,
    /// The interface of each seam cell.
    pub kinds: Vec<Interface>,
    /// The node pairs of the tied (particle–particle) edge pairs, each pair once.
    pub pairs: Vec<ImagePair>,
    /// Every tied node that is not the root of its class.
    pub ties: Vec<Tie>,
    /// Every node of a tie class (roots included), sorted.
    pub tied: Vec<usize>,
}

/// A triangle edge on one side of the bounding box: its two nodes ordered along the side, and
/// the triangle it belongs to.
#[derive(Debug, Clone, Copy)]
struct SideEdge {
    nodes: [usize; 2],
    cell: usize,
}

/// Finds the border edges of `mesh` (bounding box `lo`–`hi`), pairs every Right edge with the
/// Left edge at the same heights and every Top edge with the Bottom edge at the same abscissae
/// (to 1e-9 of the cell size, as [`crate::periodic::periodic_ties`]), and, by the interface
/// their triangles form (`phases`, see the module notes), builds one seam per pair and one
/// ghost per distinct Left (Bottom) node of a seam, or ties the two edges' nodes. A border edge
/// without partner is an error naming its nodes.
pub fn border_seams(mesh: &Mesh, lo: [f64; 2], hi: [f64; 2], phases: &Phases) -> Result<BorderSeams, PeriodicError> {
    let size = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let tol = 1e-9 * size;
    let period = [hi[0] - lo[0], hi[1] - lo[1]];
    // Edges used by one triangle only (border edges, and crack faces inside the cell), with
    // the (last) triangle that uses them.
    let mut count: BTreeMap<[usize; 2], (usize, usize)> = BTreeMap::new();
    for (c, cell) in mesh.cells.iter().enumerate() {
        if let Cell::Tri3(t) = cell {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let e = count.entry([a.min(b), a.max(b)]).or_insert((0, c));
                *e = (e.0 + 1, c);
            }
        }
    }
    let on = |v: f64, at: f64| (v - at).abs() <= tol;
    // sides[axis][0] = minus side (Left/Bottom), [1] = plus side (Right/Top).
    let mut sides: [[Vec<SideEdge>; 2]; 2] = Default::default();
    for (&[a, b], &(n, cell)) in &count {
        if n != 1 {
            continue;
        }
        let (pa, pb) = (mesh.nodes[a], mesh.nodes[b]);
        for axis in 0..2 {
            let along = 1 - axis;
            for (s, at) in [lo[axis], hi[axis]].into_iter().enumerate() {
                if on(pa[axis], at) && on(pb[axis], at) {
                    let nodes = if pa[along] <= pb[along] { [a, b] } else { [b, a] };
                    sides[axis][s].push(SideEdge { nodes, cell });
                }
            }
        }
    }
    // Ghosts as (axis, Left/Bottom node); masters and levers are resolved once the ties are known.
    let mut ghost_keys: Vec<(usize, usize)> = Vec::new();
    let mut ghost_of: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    let mut cells = Vec::new();
    let mut kinds = Vec::new();
    let mut pairs: Vec<ImagePair> = Vec::new();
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
            i += 1;
            j += 1;
            let kind = phases.interface(ep.cell, em.cell);
            if kind == Interface::ParticleParticle && !phases.particles_crack {
                for k in 0..2 {
                    let pair = ImagePair { plus: ep.nodes[k], minus: em.nodes[k], axis };
                    if !pairs.contains(&pair) {
                        pairs.push(pair);
                    }
                }
                continue;
            }
            let mut ghost = |of: usize| -> usize {
                *ghost_of.entry((axis, of)).or_insert_with(|| {
                    ghost_keys.push((axis, of));
                    n0 + ghost_keys.len() - 1
                })
            };
            let (g_lo, g_hi) = (ghost(em.nodes[0]), ghost(em.nodes[1]));
            let [p_lo, p_hi] = ep.nodes;
            // Right: bottom face traversed downwards, so n = (−t_y, t_x) = +x; Top: along +x,
            // so n = +y. Node 2 faces node 1, node 3 faces node 0.
            cells.push(if axis == 0 { [p_hi, p_lo, g_lo, g_hi] } else { [p_lo, p_hi, g_hi, g_lo] });
            kinds.push(kind);
        }
    }
    let classes = tie_classes(n0, &pairs);
    let lever_of = |shift: [i64; 2]| [shift[0] as f64 * period[0], shift[1] as f64 * period[1]];
    let ghosts = ghost_keys
        .iter()
        .map(|&(axis, of)| {
            let p = mesh.nodes[of];
            let mut step = [0.0; 2];
            step[axis] = period[axis];
            let position = [p[0] + step[0], p[1] + step[1]];
            match classes[of] {
                // An untied node: the ghost's lever is the period itself.
                None => Ghost { of, axis, master: of, position, lever: step },
                Some((root, shift)) => {
                    let mut s = shift;
                    s[axis] += 1;
                    Ghost { of, axis, master: root, position, lever: lever_of(s) }
                }
            }
        })
        .collect();
    let mut ties = Vec::new();
    let mut tied = Vec::new();
    for (node, class) in classes.iter().enumerate() {
        if let Some((root, shift)) = *class {
            tied.push(node);
            if root != node {
                ties.push(Tie { node, master: root, lever: lever_of(shift) });
            }
        }
    }
    Ok(BorderSeams { num_nodes: n0, ghosts, cells, kinds, pairs, ties, tied })
}

/// Tie classes of `n` nodes joined by `pairs` (`x_plus = x_minus + period along axis`): for
/// every node of a class its root (the lowest index of the class) and its shift from it in
/// whole periods, `x_node = x_root + shift·period`. The shifts are consistent around any cycle
/// because they follow the positions, which close exactly.
fn tie_classes(n: usize, pairs: &[ImagePair]) -> Vec<Option<(usize, [i64; 2])>> {
    let mut adjacent: Vec<Vec<(usize, [i64; 2])>> = vec![Vec::new(); n];
    for p in pairs {
        let mut e = [0i64; 2];
        e[p.axis] = 1;
        adjacent[p.minus].push((p.plus, e));
        adjacent[p.plus].push((p.minus, [-e[0], -e[1]]));
    }
    let mut class: Vec<Option<(usize, [i64; 2])>> = vec![None; n];
    for root in 0..n {
        if class[root].is_some() || adjacent[root].is_empty() {
            continue;
        }
        class[root] = Some((root, [0, 0]));
        let mut stack = vec![root];
        while let Some(v) = stack.pop() {
            let (_, s) = class[v].expect("visited");
            for &(w, e) in &adjacent[v] {
                if class[w].is_none() {
                    class[w] = Some((root, [s[0] + e[0], s[1] + e[1]]));
                    stack.push(w);
                }
            }
        }
    }
    class
}

impl BorderSeams {
    /// Whether mesh node `n` is the master of a ghost.
    pub fn is_master(&self, n: usize) -> bool {
        self.ghosts.iter().any(|g| g.master == n)
    }

    /// Whether mesh node `n` is in a tie class (tied, or the root of tied nodes).
    pub fn is_tied(&self, n: usize) -> bool {
        self.tied.binary_search(&n).is_ok()
    }

    /// Whether `n` can be the anchor: one of the mesh's own nodes, used by a triangle, neither
    /// the master of a ghost nor in a tie class (see the module notes).
    pub fn can_anchor(&self, mesh: &Mesh, n: usize) -> bool {
        n < self.num_nodes && !self.is_master(n) && !self.is_tied(n) && mesh.cells.iter().any(|c| matches!(c, Cell::Tri3(t) if t.contains(&n)))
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
        for &n in &self.tied {
            used[n] = false;
        }
        let d2 = |n: usize| (mesh.nodes[n][0] - origin[0]).powi(2) + (mesh.nodes[n][1] - origin[1]).powi(2);
        (0..self.num_nodes).filter(|&n| used[n]).min_by(|&a, &b| d2(a).total_cmp(&d2(b)).then(a.cmp(&b)))
    }

    /// The interfaces that have seams, in [`Interface::ALL`] order.
    pub fn interfaces(&self) -> Vec<Interface> {
        Interface::ALL.into_iter().filter(|k| self.kinds.contains(k)).collect()
    }

    /// Appends the ghost nodes and seam cells to `mesh` (the mesh the seams were built from):
    /// node and cell labels continue after the largest existing ones, and the seams of each
    /// interface form its element set ([`Interface::seam_set`]; [`SEAM_SET`] always, the others
    /// when they have seams). Returns the indices of the seam cells, in [`Self::cells`] order.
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
        for kind in Interface::ALL {
            let members: Vec<usize> = indices.iter().zip(&self.kinds).filter(|(_, &k)| k == kind).map(|(&c, _)| c).collect();
            if kind == Interface::MatrixMatrix || !members.is_empty() {
                mesh.element_sets.insert(kind.seam_set().to_string(), members);
            }
        }
        indices
    }

    /// Ties of the mesh after [`BorderSeams::add_to`]: every ghost moves with its master plus
    /// `ε̄·lever`, every tied node with its class root plus `ε̄·lever`, and `anchor` is
    /// prescribed at `ε̄·(x − origin)`; no other node is tied.
    pub fn ties(&self, mesh: &Mesh, anchor: usize, origin: [f64; 2]) -> PeriodicTies {
        let mut node_map: Vec<usize> = (0..self.num_nodes + self.ghosts.len()).collect();
        let p = mesh.nodes[anchor];
        let mut levers = vec![(anchor, [p[0] - origin[0], p[1] - origin[1]])];
        for (g, ghost) in self.ghosts.iter().enumerate() {
            node_map[self.num_nodes + g] = ghost.master;
            levers.push((self.num_nodes + g, ghost.lever));
        }
        for t in &self.ties {
            node_map[t.node] = t.master;
            levers.push((t.node, t.lever));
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
        let s = border_seams(&m, [0.0, 0.0], [1.0, 1.0], &Phases::all_matrix(&m)).unwrap();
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

    /// The 2 × 2 grid with the triangles `particles` in the set `Phase2`.
    fn with_particles(particles: &[usize]) -> Mesh {
        let mut m = unit_square_grid(2);
        m.element_sets.insert(PARTICLE_SET.into(), particles.to_vec());
        m
    }

    /// Setup: every triangle a particle, no `ParticleCohesive`. Expected: no seam and no ghost;
    /// Right nodes 2, 5, 8 tied to Left 0, 3, 6 and Top 6, 7, 8 to Bottom 0, 1, 2; the four
    /// corners chain into one class with root 0 (8 = 0 + (1, 1)), {3, 5} and {1, 7} are classes;
    /// tied nodes cannot anchor, the centre anchors. With a non-empty `ParticleCohesive` the
    /// same mesh gets the 4 seams of the all-matrix case, of type particle–particle.
    #[test]
    fn particle_particle_border_edges_are_tied_and_corners_chain() {
        let m = with_particles(&(0..8).collect::<Vec<_>>());
        let s = border_seams(&m, [0.0, 0.0], [1.0, 1.0], &Phases::from_sets(&m)).unwrap();
        assert!(s.cells.is_empty() && s.ghosts.is_empty());
        let ties: Vec<(usize, usize, [f64; 2])> = s.ties.iter().map(|t| (t.node, t.master, t.lever)).collect();
        assert_eq!(ties, vec![(2, 0, [1.0, 0.0]), (5, 3, [1.0, 0.0]), (6, 0, [0.0, 1.0]), (7, 1, [0.0, 1.0]), (8, 0, [1.0, 1.0])]);
        assert_eq!(s.tied, vec![0, 1, 2, 3, 5, 6, 7, 8]);
        assert!(!s.can_anchor(&m, 0) && !s.can_anchor(&m, 3) && s.can_anchor(&m, 4));
        assert_eq!(s.default_anchor(&m, [0.5, 0.5]), Some(4));
        let t = s.ties(&m, 4, [0.5, 0.5]);
        assert_eq!(t.node_map, vec![0, 1, 0, 3, 4, 3, 0, 1, 0]);
        assert_eq!(t.levers.len(), 1 + 5);

        let mut cracking = m.clone();
        cracking.element_sets.insert(PARTICLE_COHESIVE_SET.into(), vec![0]);
        let s = border_seams(&cracking, [0.0, 0.0], [1.0, 1.0], &Phases::from_sets(&cracking)).unwrap();
        let plain = border_seams(&m, [0.0, 0.0], [1.0, 1.0], &Phases::all_matrix(&m)).unwrap();
        assert_eq!((s.cells.clone(), s.ghosts.clone()), (plain.cells, plain.ghosts));
        assert!(s.kinds.iter().all(|&k| k == Interface::ParticleParticle) && s.ties.is_empty());
    }

    /// Setup: the top row of squares (triangles 4–7) particles, the bottom row matrix. Expected:
    /// Right lower pair matrix–matrix (seam [5, 2, g(0), g(3)]), Right upper pair tied (5 → 3,
    /// 8 → 6, lever (1, 0)), both Top pairs matrix–particle (particle on the Top edge, matrix on
    /// the Bottom edge). Node 5 is tied (upper pair) *and* the own node of the lower seam, and
    /// the corner 8 is tied (Right) and on a Top seam: both stay slaves of their roots, the seams
    /// use them as they are. The ghost of the tied root 3 moves with 3 itself.
    #[test]
    fn a_node_tied_on_one_side_keeps_its_seam_on_the_other() {
        let m = with_particles(&[4, 5, 6, 7]);
        let s = border_seams(&m, [0.0, 0.0], [1.0, 1.0], &Phases::from_sets(&m)).unwrap();
        assert_eq!(s.cells, vec![[5, 2, 9, 10], [6, 7, 12, 11], [7, 8, 13, 12]]);
        assert_eq!(s.kinds, vec![Interface::MatrixMatrix, Interface::MatrixParticle, Interface::MatrixParticle]);
        let ties: Vec<(usize, usize, [f64; 2])> = s.ties.iter().map(|t| (t.node, t.master, t.lever)).collect();
        assert_eq!(ties, vec![(5, 3, [1.0, 0.0]), (8, 6, [1.0, 0.0])]);
        let ghosts: Vec<(usize, usize, [f64; 2])> = s.ghosts.iter().map(|g| (g.of, g.master, g.lever)).collect();
        assert_eq!(ghosts, vec![(0, 0, [1.0, 0.0]), (3, 3, [1.0, 0.0]), (0, 0, [0.0, 1.0]), (1, 1, [0.0, 1.0]), (2, 2, [0.0, 1.0])]);
        let mut mesh = m.clone();
        s.add_to(&mut mesh);
        assert_eq!(mesh.element_sets[SEAM_SET], vec![8]);
        assert_eq!(mesh.element_sets["BorderAdhesive"], vec![9, 10]);
        assert!(!mesh.element_sets.contains_key("BorderParticleCohesive"));
        let t = s.ties(&mesh, 4, [0.5, 0.5]);
        assert_eq!(t.node_map, vec![0, 1, 2, 3, 4, 3, 6, 7, 6, 0, 3, 0, 1, 2]);
    }

    /// Setup: the left column of squares (triangles 0, 1, 4, 5) particles. The Top–Bottom pair
    /// on the left is tied, so the corner 6 is a slave of 0 with shift (0, 1); the Right upper
    /// pair is matrix (Right) – particle (Left), whose ghost of 6 must then move with 0 and the
    /// lever (1, 1): u_ghost = u_6 + ε̄·(1, 0) = u_0 + ε̄·(1, 1). Expected: that ghost at (1, 1).
    #[test]
    fn a_ghost_of_a_tied_node_moves_with_its_root() {
        let m = with_particles(&[0, 1, 4, 5]);
        let s = border_seams(&m, [0.0, 0.0], [1.0, 1.0], &Phases::from_sets(&m)).unwrap();
        let g = s.ghosts.iter().find(|g| g.of == 6 && g.axis == 0).expect("ghost of the corner across the Right edge");
        assert_eq!((g.master, g.lever, g.position), (0, [1.0, 1.0], [1.0, 1.0]));
        assert!(s.ties.iter().any(|t| (t.node, t.master, t.lever) == (6, 0, [0.0, 1.0])));
        assert_eq!(s.kinds, vec![Interface::MatrixParticle, Interface::MatrixParticle, Interface::MatrixMatrix]);
    }

    #[test]
    fn an_edge_without_partner_is_named() {
        let mut m = unit_square_grid(2);
        m.nodes[7][0] = 0.4; // Top middle moved: the Top edges no longer match the Bottom ones
        let e = border_seams(&m, [0.0, 0.0], [1.0, 1.0], &Phases::all_matrix(&m)).unwrap_err().to_string();
        assert!(e.contains("border edge from node 7 at (0, 1) to node 8 at (0.4, 1) on the Top edge has no partner on the Bottom edge"), "{e}");
    }
}
