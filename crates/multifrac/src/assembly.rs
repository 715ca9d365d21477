//! Fixed-pattern sparse assembly. The CSC pattern over all DOFs is computed once per mesh from
//! the connectivity (eliminated elements keep their slots, so the pattern and its symbolic
//! factorization never change); each element owns a precomputed list of value slots.
//! Dirichlet DOFs are imposed by zeroing their rows and columns and putting a scaled one on the
//! diagonal, which keeps the pattern fixed too.
//!
//! A pattern may carry a node map (periodic ties: a slave node moves with its master): cells
//! then assemble into the rows and columns of the mapped nodes, so the assembled matrix is the
//! reduced `PᵀKP` directly, and slave nodes keep only their diagonal (they are constrained).
use crate::dof::{dof, Constraints};
use crate::mesh::Mesh;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering};
use faer::sparse::linalg::solvers::SymbolicLu;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use std::sync::OnceLock;

/// Sparsity pattern, element slot map and lazily computed symbolic factorizations, shared by
/// every system on the same mesh (e.g. all RVEs of one RVE mesh).
pub struct Pattern {
    symbolic: SymbolicSparseColMat<usize>,
    slot_offsets: Vec<usize>,
    slots: Vec<u32>,
    diagonal: Vec<usize>,
    /// Per cell, how many entries of its element matrix land on a diagonal slot.
    diagonal_entries: Vec<u8>,
    transpose: Vec<u32>,
    llt: OnceLock<Option<SymbolicCholesky<usize>>>,
    lu: OnceLock<Option<SymbolicLu<usize>>>,
    /// Node → node whose DOFs it assembles into (`None`: every node into its own).
    node_map: Option<Vec<usize>>,
}

impl std::fmt::Debug for Pattern {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Pattern {{ dofs: {}, nnz: {} }}", self.num_dofs(), self.nnz())
    }
}

impl Pattern {
    /// Pattern of all cells of `mesh` (2 DOFs per node). Built in flat arrays with one
    /// adjacency search per node pair (not per matrix entry): at 1e6 DOFs this phase was as
    /// costly as the assembly itself.
    pub fn new(mesh: &Mesh) -> Pattern {
        Pattern::build(mesh, None)
    }

    /// Pattern in which node `n` assembles into the DOFs of node `map[n]` (a map with
    /// `map[map[n]] == map[n]`, one entry per node).
    pub fn with_node_map(mesh: &Mesh, map: Vec<usize>) -> Pattern {
        assert_eq!(map.len(), mesh.num_nodes(), "one node-map entry per node");
        Pattern::build(mesh, Some(map))
    }

    fn build(mesh: &Mesh, node_map: Option<Vec<usize>>) -> Pattern {
        let n_nodes = mesh.num_nodes();
        let mapped = |n: usize| node_map.as_ref().map_or(n, |m| m[n]);
        let (adj_ptr, adj) = node_adjacency(mesh, &mapped);
        let adjacency = |a: usize| &adj[adj_ptr[a]..adj_ptr[a + 1]];
        // Position of node `a` in the (sorted) adjacency of node `b`.
        let position = |a: usize, b: usize| -> usize { adjacency(b).binary_search(&(a as u32)).expect("adjacency is symmetric") };
        let n = 2 * n_nodes;
        let nnz = 4 * adj.len();
        let mut col_ptr = Vec::with_capacity(n + 1);
        col_ptr.push(0usize);
        let mut row_idx = Vec::with_capacity(nnz);
        for a in 0..n_nodes {
            for _component in 0..2 {
                for &r in adjacency(a) {
                    row_idx.push(2 * r as usize);
                    row_idx.push(2 * r as usize + 1);
                }
                col_ptr.push(row_idx.len());
            }
        }
        // Value index of (row node a comp i, column node b comp j) is
        // col_ptr[dof(b, j)] + 2·position(a, b) + i.
        let mut slot_offsets = Vec::with_capacity(mesh.num_cells() + 1);
        slot_offsets.push(0);
        for cell in &mesh.cells {
            slot_offsets.push(slot_offsets.last().copied().unwrap_or(0) + 4 * cell.nodes().len().pow(2));
        }
        let mut slots = vec![0u32; slot_offsets.last().copied().unwrap_or(0)];
        for (c, cell) in mesh.cells.iter().enumerate() {
            let mut buf = [0usize; 4];
            let nodes = mapped_nodes(cell.nodes(), &mapped, &mut buf);
            let nd = 2 * nodes.len();
            let block = &mut slots[slot_offsets[c]..slot_offsets[c + 1]];
            for (lb, &b) in nodes.iter().enumerate() {
                let (col0, stride) = (col_ptr[dof(b, 0)], col_ptr[dof(b, 1)] - col_ptr[dof(b, 0)]);
                for (la, &a) in nodes.iter().enumerate() {
                    let value = col0 + 2 * position(a, b);
                    for i in 0..2 {
                        for j in 0..2 {
                            block[(2 * la + i) * nd + 2 * lb + j] = (value + i + j * stride) as u32;
                        }
                    }
                }
            }
        }
        let mut diagonal = vec![0usize; n];
        let mut transpose = vec![0u32; nnz];
        for b in 0..n_nodes {
            for (p, &a) in adjacency(b).iter().enumerate() {
                let a = a as usize;
                let q = position(b, a);
                for j in 0..2 {
                    for i in 0..2 {
                        transpose[col_ptr[dof(b, j)] + 2 * p + i] = (col_ptr[dof(a, i)] + 2 * q + j) as u32;
                    }
                }
                if a == b {
                    for j in 0..2 {
                        diagonal[dof(b, j)] = col_ptr[dof(b, j)] + 2 * p + j;
                    }
                }
            }
        }
        let mut on_diagonal = vec![false; nnz];
        for &s in &diagonal {
            on_diagonal[s] = true;
        }
        let diagonal_entries = (0..mesh.num_cells()).map(|c| slots[slot_offsets[c]..slot_offsets[c + 1]].iter().filter(|&&s| on_diagonal[s as usize]).count() as u8).collect();
        let symbolic = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        Pattern { symbolic, slot_offsets, slots, diagonal, diagonal_entries, transpose, llt: OnceLock::new(), lu: OnceLock::new(), node_map }
    }

    /// The node map, if the pattern was built with one.
    pub fn node_map(&self) -> Option<&[usize]> {
        self.node_map.as_deref()
    }

    /// Number of DOFs.
    pub fn num_dofs(&self) -> usize {
        self.symbolic.nrows()
    }

    /// Number of stored values.
    pub fn nnz(&self) -> usize {
        self.symbolic.row_idx().len()
    }

    /// Value slots of cell `c`, row-major over its element DOFs.
    #[inline]
    pub fn cell_slots(&self, c: usize) -> &[u32] {
        &self.slots[self.slot_offsets[c]..self.slot_offsets[c + 1]]
    }

    /// Matrix view of `values` in this pattern.
    pub fn matrix<'a>(&'a self, values: &'a [f64]) -> SparseColMatRef<'a, usize, f64> {
        SparseColMatRef::new(self.symbolic.as_ref(), values)
    }

    /// True if `values` form a symmetric matrix (to a relative tolerance).
    pub fn is_symmetric(&self, values: &[f64], rel_tol: f64) -> bool {
        let scale = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let tol = rel_tol * scale;
        values.iter().zip(&self.transpose).all(|(v, &t)| (v - values[t as usize]).abs() <= tol)
    }

    /// `y = K x` (all DOFs).
    pub fn multiply(&self, values: &[f64], x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        let (col_ptr, row_idx) = (self.symbolic.col_ptr(), self.symbolic.row_idx());
        for col in 0..self.num_dofs() {
            let xc = x[col];
            if xc == 0.0 {
                continue;
            }
            for k in col_ptr[col]..col_ptr[col + 1] {
                y[row_idx[k]] += values[k] * xc;
            }
        }
    }

    /// Mean |K_ii| over the free DOFs (1 when there is none or it is 0): the stiffness scale.
    pub fn diagonal_scale(&self, values: &[f64], constraints: &Constraints) -> f64 {
        let fixed = constraints.mask();
        let (mut sum, mut count) = (0.0, 0usize);
        for d in 0..self.num_dofs() {
            if !fixed[d] {
                sum += values[self.diagonal[d]].abs();
                count += 1;
            }
        }
        if count > 0 && sum > 0.0 {
            sum / count as f64
        } else {
            1.0
        }
    }

    /// Adds `shift` to the diagonal entries of the free DOFs (the Levenberg–Marquardt shift of
    /// a Newton matrix, `model::newton`).
    pub fn shift_free_diagonal(&self, values: &mut [f64], constraints: &Constraints, shift: f64) {
        let fixed = constraints.mask();
        for d in 0..self.num_dofs() {
            if !fixed[d] {
                values[self.diagonal[d]] += shift;
            }
        }
    }

    /// How many entries of cell `c`'s element matrix land on a diagonal slot (its diagonal, and
    /// more where a node map folds two of its nodes onto one).
    #[inline]
    pub fn cell_diagonal_entries(&self, c: usize) -> usize {
        self.diagonal_entries[c] as usize
    }

    /// Zeroes rows and columns of prescribed DOFs and puts the stiffness scale on their
    /// diagonal (keeps the factorization well scaled).
    pub fn apply_dirichlet(&self, values: &mut [f64], constraints: &Constraints) {
        let (col_ptr, row_idx) = (self.symbolic.col_ptr(), self.symbolic.row_idx());
        let fixed = constraints.mask();
        let scale = self.diagonal_scale(values, constraints);
        for col in 0..self.num_dofs() {
            let col_fixed = fixed[col];
            for k in col_ptr[col]..col_ptr[col + 1] {
                if col_fixed || fixed[row_idx[k]] {
                    values[k] = 0.0;
                }
            }
            if col_fixed {
                values[self.diagonal[col]] = scale;
            }
        }
    }

    /// Symbolic Cholesky of the pattern (AMD ordering), computed once (`None` if faer refused
    /// it). Supernodal is forced: faer's flop heuristic picks the simplicial kernel for RVE-sized
    /// FE matrices, which measured about 2× slower here (bench_rve).
    pub fn symbolic_llt(&self) -> Option<&SymbolicCholesky<usize>> {
        self.llt
            .get_or_init(|| {
                let params = CholeskySymbolicParams { supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL, ..Default::default() };
                factorize_symbolic_cholesky(self.symbolic.as_ref(), faer::Side::Lower, SymmetricOrdering::Amd, params).ok()
            })
            .as_ref()
    }

    /// Symbolic LU of the pattern, computed once (`None` if faer refused it).
    pub fn symbolic_lu(&self) -> Option<&SymbolicLu<usize>> {
        self.lu.get_or_init(|| SymbolicLu::try_new(self.symbolic.as_ref()).ok()).as_ref()
    }
}

/// Adds a dense element matrix (row-major, `nd × nd`) into `values` through the cell's slots.
#[inline]
pub fn scatter_matrix(values: &mut [f64], slots: &[u32], k_e: &[f64]) {
    for (s, k) in slots.iter().zip(k_e) {
        values[*s as usize] += k;
    }
}

/// Adds an element vector into the global vector at the cell's node DOFs.
#[inline]
pub fn scatter_vector(global: &mut [f64], nodes: &[usize], f_e: &[f64]) {
    for (a, &node) in nodes.iter().enumerate() {
        global[dof(node, 0)] += f_e[2 * a];
        global[dof(node, 1)] += f_e[2 * a + 1];
    }
}

/// A cell's nodes (at most 4) through `mapped`, in `buf`.
#[inline]
fn mapped_nodes<'a>(nodes: &[usize], mapped: &dyn Fn(usize) -> usize, buf: &'a mut [usize; 4]) -> &'a [usize] {
    for (b, &n) in buf.iter_mut().zip(nodes) {
        *b = mapped(n);
    }
    &buf[..nodes.len()]
}

/// Node adjacency of `mesh` with cell nodes taken through `mapped` (each node with itself and
/// every node it shares a cell with), sorted and unique, as compressed rows
/// `(row pointers, neighbours)`.
fn node_adjacency(mesh: &Mesh, mapped: &dyn Fn(usize) -> usize) -> (Vec<usize>, Vec<u32>) {
    let n_nodes = mesh.num_nodes();
    // start[a + 1] counts node a itself plus its entries from every cell, then is summed up.
    let mut start = vec![1usize; n_nodes + 1];
    start[0] = 0;
    for cell in &mesh.cells {
        let nodes = cell.nodes();
        for &a in nodes {
            start[mapped(a) + 1] += nodes.len() - 1;
        }
    }
    for a in 0..n_nodes {
        start[a + 1] += start[a];
    }
    let mut raw = vec![0u32; start[n_nodes]];
    let mut fill: Vec<usize> = start[..n_nodes].to_vec();
    for (a, f) in fill.iter_mut().enumerate() {
        raw[*f] = a as u32;
        *f += 1;
    }
    for cell in &mesh.cells {
        let mut buf = [0usize; 4];
        let nodes = mapped_nodes(cell.nodes(), mapped, &mut buf);
        for &a in nodes.iter() {
            for &b in nodes.iter() {
                if a != b {
                    raw[fill[a]] = b as u32;
                    fill[a] += 1;
                }
            }
        }
    }
    // Sort and deduplicate each node's list, compacting in place (the write position never
    // passes the read position). `fill` ends each list: a cell naming a node twice fills less
    // than was counted.
    let mut ptr = Vec::with_capacity(n_nodes + 1);
    ptr.push(0);
    let mut write = 0;
    for a in 0..n_nodes {
        raw[start[a]..fill[a]].sort_unstable();
        let first = write;
        for k in start[a]..fill[a] {
            if write == first || raw[write - 1] != raw[k] {
                raw[write] = raw[k];
                write += 1;
            }
        }
        ptr.push(write);
    }
    raw.truncate(write);
    (ptr, raw)
}

#[cfg(test)]
mod tests {
    //! Source: definition of the CSC pattern (identity check, no closed form needed).
    //! Setup: two triangles and a cohesive element sharing nodes (3- and 4-node cells, a node
    //! shared by all three cells, a node in only one).
    //! Expected: every slot of every cell addresses the entry (row DOF, column DOF) of its
    //! element DOFs; `transpose` maps (r, c) to (c, r); `diagonal` addresses (d, d); rows are
    //! sorted and unique within each column. Exact integer identities, no tolerance.
    use super::*;
    use crate::mesh::Cell;

    #[test]
    fn slots_transpose_and_diagonal_address_the_right_entries() {
        let mesh = Mesh {
            nodes: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0], [2.0, 0.5]],
            cells: vec![Cell::Tri3([0, 1, 2]), Cell::Tri3([0, 2, 3]), Cell::Cohesive4([1, 4, 5, 2]), Cell::Tri3([4, 6, 5])],
            ..Mesh::default()
        };
        let p = Pattern::new(&mesh);
        let (col_ptr, row_idx) = (p.symbolic.col_ptr(), p.symbolic.row_idx());
        let column_of = |k: usize| (0..p.num_dofs()).find(|&c| col_ptr[c] <= k && k < col_ptr[c + 1]).unwrap();
        for c in 0..p.num_dofs() {
            assert!(row_idx[col_ptr[c]..col_ptr[c + 1]].windows(2).all(|w| w[0] < w[1]), "column {c}");
        }
        for (c, cell) in mesh.cells.iter().enumerate() {
            let nodes = cell.nodes();
            let nd = 2 * nodes.len();
            let slots = p.cell_slots(c);
            assert_eq!(slots.len(), nd * nd);
            for r in 0..nd {
                for s in 0..nd {
                    let k = slots[r * nd + s] as usize;
                    assert_eq!(row_idx[k], dof(nodes[r / 2], r % 2), "cell {c} ({r}, {s})");
                    assert_eq!(column_of(k), dof(nodes[s / 2], s % 2), "cell {c} ({r}, {s})");
                }
            }
        }
        for k in 0..p.nnz() {
            let t = p.transpose[k] as usize;
            assert_eq!((row_idx[t], column_of(t)), (column_of(k), row_idx[k]), "entry {k}");
        }
        for d in 0..p.num_dofs() {
            assert_eq!((row_idx[p.diagonal[d]], column_of(p.diagonal[d])), (d, d));
        }
        // Node 6 only meets nodes 4 and 5: its columns hold exactly 3 nodes × 2 rows.
        assert_eq!(col_ptr[dof(6, 0) + 1] - col_ptr[dof(6, 0)], 6);
    }
}
