//! Sparse linear solves (faer) with symbolic reuse, and Newton settings/errors.
use crate::assembly::Pattern;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::linalg::cholesky::{LltRef, SymbolicCholeskyRaw};
use faer::sparse::linalg::solvers::Lu;
use faer::{Conj, MatMut, Par};
use std::sync::Arc;

/// Why a solve or a step failed.
#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    /// Newton did not reach the tolerance.
    #[error("Newton did not converge after {iterations} iterations (relative residual {residual:.3e})")]
    NotConverged { iterations: usize, residual: f64 },
    /// The tangent could not be factorized, or a matrix derived from it is singular.
    #[error("{0}")]
    Singular(Singularity),
    /// NaN or infinity appeared in the residual or the solution.
    #[error("non-finite values in the {0}")]
    NonFinite(&'static str),
    /// A material point (e.g. an RVE) failed.
    #[error("material point failed: {0}")]
    Point(Box<PoolError>),
    /// A solver operation called out of order: a programming error of the caller, not a
    /// property of the input.
    #[error("solver used out of order: {0}")]
    Usage(SolverUsage),
}

/// What turned out singular.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Singularity {
    #[error("the tangent matrix is singular or could not be factorized (symbolic LU failed)")]
    SymbolicLu,
    #[error("the tangent matrix is singular or could not be factorized (sparse LU: {0})")]
    Lu(LuFailure),
    #[error("the average-strain constraint's Schur complement FᵀK⁻¹F is singular")]
    MeanStrainSchur,
    #[error("the RVE's compliance under uniform traction is singular")]
    TractionCompliance,
    #[error("the reference load produces no increment in the arc-length norm (no cohesive opening moves)")]
    ArcLengthNoIncrement,
    #[error("the controlled relative displacement does not open under the reference load (dw/dλ = {rate:.3e})")]
    ArcLengthNoOpening { rate: f64 },
    #[error("the step unloads elastically (no energy released)")]
    ElasticUnloading,
}

/// Why faer's sparse LU gave up ([`faer::sparse::linalg::LuError`], kept as plain data so that
/// solver errors stay `Clone + PartialEq`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LuFailure {
    #[error("no pivot at step {0}")]
    NoPivot(usize),
    #[error("an index overflow")]
    IndexOverflow,
    #[error("out of memory")]
    OutOfMemory,
}

impl From<faer::sparse::linalg::LuError> for LuFailure {
    fn from(e: faer::sparse::linalg::LuError) -> LuFailure {
        use faer::sparse::{linalg::LuError, FaerError};
        match e {
            LuError::SymbolicSingular { index } => LuFailure::NoPivot(index),
            LuError::Generic(FaerError::IndexOverflow) => LuFailure::IndexOverflow,
            LuError::Generic(_) => LuFailure::OutOfMemory,
        }
    }
}

/// A solver operation called out of order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SolverUsage {
    #[error("no factorization")]
    NoFactorization,
    #[error("no symbolic factorization")]
    NoSymbolic,
    #[error("no factorization workspace")]
    NoWorkspace,
    #[error("{len} values are not whole columns of length {n}")]
    PartialColumns { len: usize, n: usize },
    #[error("right-hand sides of different lengths")]
    UnequalColumns,
    #[error("factorize_and_solve needs a fresh assembly")]
    StaleAssembly,
    #[error("condensation needs the tangent of the converged state")]
    StaleCondensation,
    #[error("a model condenses only on the modes given to set_condensation_modes")]
    OtherModes,
    #[error("condensation needs set_condensation_modes first")]
    NoModes,
    #[error("the average-strain constraint condenses untied models onto the three strain modes")]
    MeanStrainModes,
    #[error("no average-strain constraint")]
    NoMeanStrain,
    #[error("average-strain constraint: no factorization")]
    MeanStrainUnfactored,
}

/// Why a pool of material points (the FE² RVEs) failed.
#[derive(Debug, thiserror::Error)]
pub enum PoolError {
    /// The RVE of a macro element did not solve.
    #[error("RVE of element {element}: {source}")]
    Rve { element: u64, source: SolverError },
    /// The model has points evaluated by a pool but was given none.
    #[error("model has external points but no pool")]
    Missing,
    /// A saved RVE state (checkpoint, or a point moved between MPI ranks) that does not fit the
    /// RVE of its element.
    #[error("the saved RVE {part} of element {element} does not fit its mesh")]
    State { element: u64, part: SavedPart },
    /// A different number of saved states than the pool has points.
    #[error("{saved} saved points for {linked} linked points")]
    StateCount { saved: usize, linked: usize },
    /// The VTU file of an element's RVE could not be written (the error names the file).
    #[error("RVE of element {element}: {source}")]
    Output { element: u64, source: crate::mesh::MeshError },
    /// A pool spread over processes failed: a rank failed or sent a malformed message (the
    /// error, defined where the transport is, names the rank and the message).
    #[error("{0}")]
    Distributed(Box<dyn std::error::Error + Send + Sync>),
}

/// The part of a saved RVE state that does not fit ([`PoolError::State`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SavedPart {
    /// Displacements, history, committed strain or the predictor.
    Fields,
    /// The matrix of the held factors.
    Factors,
}

impl std::fmt::Display for SavedPart {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(match self {
            SavedPart::Fields => "state",
            SavedPart::Factors => "factored matrix",
        })
    }
}

impl From<PoolError> for SolverError {
    fn from(e: PoolError) -> SolverError {
        SolverError::Point(Box::new(e))
    }
}

/// Newton–Raphson controls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    /// Maximum iterations per attempt.
    pub max_iterations: usize,
    /// Residual tolerance relative to the force level of the step.
    pub residual_tol: f64,
    /// How many times a step may be halved before the run stops.
    pub max_cutbacks: usize,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        NewtonSettings { max_iterations: 25, residual_tol: 1e-8, max_cutbacks: 6 }
    }
}

/// Right-hand sides one triangular solve takes at once (the workspace is sized for them).
const SOLVE_COLUMNS: usize = 3;

enum Factor {
    /// Values of the Cholesky factor in the pattern's symbolic structure.
    Llt(Vec<f64>),
    /// Boxed: the LU holds its factors inline, many times the Cholesky variant's size.
    Lu(Box<Lu<usize, f64>>),
}

/// Solves `K X = B` in place of the columns of `columns` (each of length `n`) with the
/// supernodal Cholesky factor `l` of `P K Pᵀ` in faer's layout (per supernode, column-major:
/// its diagonal block's lower triangle over the rows of its pattern), `(forward, inverse)` the
/// fill-reducing permutation; `work` holds the permuted columns and the pattern rows.
///
/// Why not faer's own solve: it calls faer's general dense triangular solve and matrix product
/// once per supernode, and on the small supernodes of an RVE's 2D mesh (a few columns each,
/// hundreds of them) their set-up is most of the work: measured with perf on `bench_rve`'s
/// periodic cell, one back-substitution took a quarter of a numeric factorization. Here each
/// supernode is a dense triangular solve and a product with its pattern rows in plain loops,
/// gathering and scattering the pattern once, for [`SOLVE_COLUMNS`] columns at a time so that
/// every factor value loaded serves all of them.
fn supernodal_llt_solve(supernodes: &SymbolicSupernodalCholesky<usize>, l: &[f64], (forward, inverse): (&[usize], &[usize]), columns: &mut [f64], n: usize, work: &mut Vec<f64>) {
    let (begin, end) = (supernodes.supernode_begin(), supernodes.supernode_end());
    let (row_ptr, val_ptr, rows) = (supernodes.col_ptr_for_row_idx(), supernodes.col_ptr_for_val(), supernodes.row_idx());
    // Supernode s: first column, width, height (diagonal block + pattern, from its value
    // block), pattern rows, values.
    let supernode = |s: usize| {
        let (start, size) = (begin[s], end[s] - begin[s]);
        let height = (val_ptr[s + 1] - val_ptr[s]) / size;
        Supernode { start, size, height, pattern: &rows[row_ptr[s]..row_ptr[s] + height - size], values: &l[val_ptr[s]..val_ptr[s + 1]] }
    };
    let supernodes: Vec<Supernode> = (0..begin.len()).map(supernode).collect();
    let widest_pattern = supernodes.iter().map(|s| s.pattern.len()).max().unwrap_or(0);
    for block in columns.chunks_mut(SOLVE_COLUMNS * n) {
        let k = block.len() / n;
        work.resize(block.len() + SOLVE_COLUMNS * widest_pattern, 0.0);
        let (x, tmp) = work.split_at_mut(block.len());
        // Interleaved: x[i·k + c] is row i of column c, so that one factor value meets every
        // column in adjacent memory.
        for (c, b) in block.chunks(n).enumerate() {
            for (i, &f) in forward.iter().enumerate() {
                x[i * k + c] = b[f];
            }
        }
        match k {
            1 => solve_interleaved::<1>(&supernodes, x, tmp),
            2 => solve_interleaved::<2>(&supernodes, x, tmp),
            _ => solve_interleaved::<3>(&supernodes, x, tmp),
        }
        for (c, b) in block.chunks_mut(n).enumerate() {
            for (bi, &v) in b.iter_mut().zip(inverse) {
                *bi = x[v * k + c];
            }
        }
    }
}

/// One supernode of a factor ([`supernodal_llt_solve`]).
struct Supernode<'a> {
    start: usize,
    size: usize,
    height: usize,
    pattern: &'a [usize],
    values: &'a [f64],
}

/// `L Lᵀ x = b` for `K` interleaved columns `x` (row-major, `K` per row) with the supernodes of
/// `L`; `tmp` holds `K` values per pattern row of the widest supernode.
fn solve_interleaved<const K: usize>(supernodes: &[Supernode], x: &mut [f64], tmp: &mut [f64]) {
    const { assert!(K <= SOLVE_COLUMNS) };
    let row = |x: &[f64], i: usize| -> [f64; K] { std::array::from_fn(|c| x[i * K + c]) };
    // L y = b.
    for s in supernodes {
        let (top, p) = (s.start, s.pattern.len());
        let tmp = &mut tmp[..p * K];
        tmp.fill(0.0);
        for j in 0..s.size {
            let col = &s.values[j * s.height..(j + 1) * s.height];
            let yj: [f64; K] = std::array::from_fn(|c| x[(top + j) * K + c] / col[j]);
            x[(top + j) * K..(top + j + 1) * K].copy_from_slice(&yj);
            for (i, &lv) in col[j + 1..s.size].iter().enumerate() {
                let xi = &mut x[(top + j + 1 + i) * K..(top + j + 2 + i) * K];
                xi.iter_mut().zip(&yj).for_each(|(v, y)| *v -= lv * y);
            }
            for (t, &lv) in tmp.chunks_exact_mut(K).zip(&col[s.size..]) {
                t.iter_mut().zip(&yj).for_each(|(v, y)| *v += lv * y);
            }
        }
        for (t, &r) in tmp.chunks_exact(K).zip(s.pattern) {
            x[r * K..(r + 1) * K].iter_mut().zip(t).for_each(|(v, d)| *v -= d);
        }
    }
    // Lᵀ x = y, backwards; the pattern sum in two interleaved halves (even and odd rows) so
    // that the products pipeline instead of waiting on one running sum per column.
    for s in supernodes.iter().rev() {
        let (top, p) = (s.start, s.pattern.len());
        let tmp = &mut tmp[..p * K];
        for (t, &r) in tmp.chunks_exact_mut(K).zip(s.pattern) {
            t.copy_from_slice(&x[r * K..(r + 1) * K]);
        }
        for j in (0..s.size).rev() {
            let col = &s.values[j * s.height..(j + 1) * s.height];
            let (mut even, mut odd) = ([0.0; K], [0.0; K]);
            let pairs = col[s.size..].chunks_exact(2).zip(tmp.chunks_exact(2 * K));
            for (lv, t) in pairs {
                for c in 0..K {
                    even[c] += lv[0] * t[c];
                    odd[c] += lv[1] * t[K + c];
                }
            }
            if p % 2 == 1 {
                for c in 0..K {
                    even[c] += col[s.height - 1] * tmp[(p - 1) * K + c];
                }
            }
            let mut sum = row(x, top + j);
            for (i, &lv) in col[j + 1..s.size].iter().enumerate() {
                let xi = row(x, top + j + 1 + i);
                for c in 0..K {
                    sum[c] -= lv * xi[c];
                }
            }
            for c in 0..K {
                x[(top + j) * K + c] = (sum[c] - (even[c] + odd[c])) / col[j];
            }
        }
    }
}

/// Factorization of a matrix in a shared [`Pattern`]: Cholesky when symmetric positive definite,
/// LU otherwise. Once LU has been needed the solver stays on LU (softening tangents rarely turn
/// positive definite again, and a failed Cholesky costs a factorization).
pub struct LinearSolver {
    pattern: Arc<Pattern>,
    factor: Option<Factor>,
    use_lu: bool,
    /// Cholesky workspace, kept across factorizations: allocating it per call (hundreds of kB
    /// for an RVE, so mmap'd) made RVE solves 20 % slower on two threads than on one.
    scratch: Option<(StackReq, MemBuffer)>,
    /// Work space of [`supernodal_llt_solve`], kept across solves.
    solve_work: Vec<f64>,
}

impl LinearSolver {
    /// Solver for matrices in `pattern`.
    pub fn new(pattern: Arc<Pattern>) -> LinearSolver {
        LinearSolver { pattern, factor: None, use_lu: false, scratch: None, solve_work: Vec::new() }
    }

    /// The shared pattern.
    pub fn pattern(&self) -> &Arc<Pattern> {
        &self.pattern
    }

    /// Numeric factorization of `values` (Dirichlet rows already applied).
    pub fn factorize(&mut self, values: &[f64]) -> Result<(), SolverError> {
        if values.iter().any(|v| !v.is_finite()) {
            return Err(SolverError::NonFinite("tangent matrix"));
        }
        if !self.use_lu && self.try_cholesky(values) {
            return Ok(());
        }
        self.use_lu = true;
        let mat = self.pattern.matrix(values);
        let sym = self.pattern.symbolic_lu().ok_or(SolverError::Singular(Singularity::SymbolicLu))?;
        let lu = Lu::try_new_with_symbolic(sym.clone(), mat).map_err(|e| SolverError::Singular(Singularity::Lu(LuFailure::from(e))))?;
        self.factor = Some(Factor::Lu(Box::new(lu)));
        Ok(())
    }

    /// Cholesky factorization of `values` when the matrix is symmetric positive definite; `false`
    /// otherwise, with no factors held. Unlike [`LinearSolver::factorize`] it never switches the
    /// solver to LU: it is the positive-definiteness test of the shifted Newton matrix
    /// (`model::newton`), which must work on a solver that already uses LU for the tangent.
    pub fn factorize_if_positive_definite(&mut self, values: &[f64]) -> Result<bool, SolverError> {
        if values.iter().any(|v| !v.is_finite()) {
            return Err(SolverError::NonFinite("tangent matrix"));
        }
        let ok = self.try_cholesky(values);
        if !ok {
            self.factor = None;
        }
        Ok(ok)
    }

    /// Supernodal Cholesky of a symmetric `values` into `self.factor`; `false` when the matrix is
    /// not symmetric or not positive definite (the factor held before is then dropped).
    fn try_cholesky(&mut self, values: &[f64]) -> bool {
        if !self.pattern.is_symmetric(values, 1e-12) {
            return false;
        }
        let Some(sym) = self.pattern.symbolic_llt() else { return false };
        let mut l = match self.factor.take() {
            Some(Factor::Llt(v)) if v.len() == sym.len_val() => v,
            _ => vec![0.0; sym.len_val()],
        };
        let req = sym.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()).or(sym.solve_in_place_scratch::<f64>(SOLVE_COLUMNS, Par::Seq));
        let mem = match &mut self.scratch {
            Some((have, mem)) if *have == req => mem,
            slot => &mut slot.insert((req, MemBuffer::new(req))).1,
        };
        let mat = self.pattern.matrix(values);
        let ok = sym.factorize_numeric_llt(&mut l, mat, faer::Side::Lower, Default::default(), Par::Seq, MemStack::new(mem), Default::default()).is_ok();
        if ok {
            self.factor = Some(Factor::Llt(l));
        }
        ok
    }

    /// Solves `K x = rhs` in place with the last factorization.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        let n = rhs.len();
        self.solve_columns_in_place(rhs, n)
    }

    /// Solves `K X = B` in place for the right-hand sides stored one after the other in
    /// `columns` (each of length `n`). One call per `SOLVE_COLUMNS` columns: the blocked
    /// triangular solves cost little more than one column (the RVE condensation's three).
    pub fn solve_columns_in_place(&mut self, columns: &mut [f64], n: usize) -> Result<(), SolverError> {
        if n == 0 || !columns.len().is_multiple_of(n) {
            return Err(SolverError::Usage(SolverUsage::PartialColumns { len: columns.len(), n }));
        }
        match &self.factor {
            Some(Factor::Llt(l)) => {
                let sym = self.pattern.symbolic_llt().ok_or(SolverError::Usage(SolverUsage::NoSymbolic))?;
                match (sym.raw(), sym.perm()) {
                    (SymbolicCholeskyRaw::Supernodal(supernodes), Some(perm)) => supernodal_llt_solve(supernodes, l, perm.arrays(), columns, n, &mut self.solve_work),
                    _ => {
                        let (_, mem) = self.scratch.as_mut().ok_or(SolverError::Usage(SolverUsage::NoWorkspace))?;
                        for block in columns.chunks_mut(SOLVE_COLUMNS * n) {
                            let view = MatMut::from_column_major_slice_mut(block, n, block.len() / n);
                            LltRef::new(sym, l).solve_in_place_with_conj(Conj::No, view, Par::Seq, MemStack::new(mem));
                        }
                    }
                }
            }
            Some(Factor::Lu(f)) => {
                for block in columns.chunks_mut(SOLVE_COLUMNS * n) {
                    f.solve_in_place(MatMut::from_column_major_slice_mut(block, n, block.len() / n));
                }
            }
            None => return Err(SolverError::Usage(SolverUsage::NoFactorization)),
        }
        if columns.iter().any(|v| !v.is_finite()) {
            return Err(SolverError::NonFinite("solution"));
        }
        Ok(())
    }

    /// [`LinearSolver::solve_columns_in_place`] for right-hand sides held as separate vectors
    /// (all of the same length).
    pub fn solve_all_in_place(&mut self, rhs: &mut [Vec<f64>]) -> Result<(), SolverError> {
        let Some(n) = rhs.first().map(Vec::len) else { return Ok(()) };
        if rhs.iter().any(|r| r.len() != n) {
            return Err(SolverError::Usage(SolverUsage::UnequalColumns));
        }
        let mut columns: Vec<f64> = rhs.iter().flatten().copied().collect();
        self.solve_columns_in_place(&mut columns, n)?;
        for (r, c) in rhs.iter_mut().zip(columns.chunks(n)) {
            r.copy_from_slice(c);
        }
        Ok(())
    }

    /// True when factors are held (a Newton iteration may reuse them, see
    /// [`crate::model::Model::set_reuse_factors`]).
    pub fn has_factors(&self) -> bool {
        self.factor.is_some()
    }

    /// True once LU has been needed (the solver no longer tries Cholesky).
    pub fn uses_lu(&self) -> bool {
        self.use_lu
    }

    /// Sets the LU/Cholesky choice of a solver taking over a saved state (checkpoint restart,
    /// a point moving between MPI ranks): the choice changes the arithmetic of the next solve.
    pub fn set_use_lu(&mut self, lu: bool) {
        self.use_lu = lu;
    }
}

/// Makes every sparse factorization single-threaded. Used when many RVEs are solved in
/// parallel: nesting faer's threads inside the pool's would oversubscribe the cores.
pub fn sequential_factorizations() {
    faer::set_global_parallelism(faer::Par::Seq);
}

#[cfg(test)]
mod tests {
    //! Several right-hand sides at once ([`LinearSolver::solve_columns_in_place`]) against the
    //! definition of a solve: each column `x` must satisfy `K x = b` (checked through the
    //! pattern's own product, independent of the factorization) and equal the one-column solve.
    use super::*;
    use crate::assembly::scatter_matrix;
    use crate::mesh::{Cell, Mesh};

    /// Two triangles on the unit square (8 DOFs) with element matrices `I·diag + c·J`: SPD for
    /// `skew = 0`, unsymmetric (so LU) otherwise.
    fn system(skew: f64) -> (Arc<Pattern>, Vec<f64>) {
        let mesh = Mesh {
            nodes: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            node_labels: vec![1, 2, 3, 4],
            cells: vec![Cell::Tri3([0, 1, 2]), Cell::Tri3([0, 2, 3])],
            cell_labels: vec![1, 2],
            ..Default::default()
        };
        let pattern = Arc::new(Pattern::new(&mesh));
        let mut values = vec![0.0; pattern.nnz()];
        for c in 0..2 {
            let k: Vec<f64> = (0..36).map(|e| if e / 6 == e % 6 { 4.0 + (e / 6) as f64 } else { 0.3 + skew * (e / 6) as f64 * 0.1 }).collect();
            scatter_matrix(&mut values, pattern.cell_slots(c), &k);
        }
        (pattern, values)
    }

    // Expected: ‖K x − b‖ ≤ 1e-12 ‖b‖ for every column (round-off of an 8×8 system whose
    // condition number is ~10), and the block solve equal to the column-by-column solve to
    // 1e-13 relative (the same factors; blocked kernels may order the sums differently).
    // Five columns, more than one block of SOLVE_COLUMNS, for both Cholesky and LU.
    #[test]
    fn block_solves_match_column_solves() {
        for skew in [0.0, 1.0] {
            let (pattern, values) = system(skew);
            let n = pattern.num_dofs();
            let mut solver = LinearSolver::new(pattern.clone());
            solver.factorize(&values).unwrap();
            assert_eq!(solver.uses_lu(), skew != 0.0);
            let b: Vec<f64> = (0..5 * n).map(|i| ((i * 7 + 3) % 11) as f64 - 5.0).collect();
            let mut block = b.clone();
            solver.solve_columns_in_place(&mut block, n).unwrap();
            for (col, (x, rhs)) in block.chunks(n).zip(b.chunks(n)).enumerate() {
                let mut kx = vec![0.0; n];
                pattern.multiply(&values, x, &mut kx);
                let r: f64 = kx.iter().zip(rhs).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
                let bn: f64 = rhs.iter().map(|v| v * v).sum::<f64>().sqrt();
                assert!(r <= 1e-12 * bn, "skew {skew}, column {col}: residual {r:e}");
                let mut single = rhs.to_vec();
                solver.solve_in_place(&mut single).unwrap();
                let d: f64 = single.iter().zip(x).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                assert!(d <= 1e-13 * single.iter().map(|v| v.abs()).fold(0.0, f64::max), "skew {skew}, column {col}: {d:e}");
            }
            assert!(solver.solve_columns_in_place(&mut vec![0.0; n + 1], n).is_err(), "a partial column is refused");
        }
    }

    /// The supernodal solve ([`supernodal_llt_solve`]) against faer's own solve with the same
    /// factor, on a 2D mesh big enough for hundreds of supernodes of several columns (a 24×24
    /// grid of triangles, 1 250 DOFs, with element matrices `2·I` plus couplings, diagonally
    /// dominant per element so SPD) and three columns at once. Expected: equal to 1e-12
    /// relative (the same arithmetic in another summation order on a well-conditioned matrix),
    /// and ‖K x − b‖ ≤ 1e-11 ‖b‖ (round-off).
    #[test]
    fn the_supernodal_solve_matches_faers() {
        let m = 25;
        let nodes = (0..m * m).map(|i| [(i % m) as f64, (i / m) as f64]).collect::<Vec<_>>();
        let mut cells = Vec::new();
        for j in 0..m - 1 {
            for i in 0..m - 1 {
                let a = j * m + i;
                cells.push(Cell::Tri3([a, a + 1, a + m + 1]));
                cells.push(Cell::Tri3([a, a + m + 1, a + m]));
            }
        }
        let mesh = Mesh { node_labels: (1..=nodes.len() as u64).collect(), cell_labels: (1..=cells.len() as u64).collect(), nodes, cells, ..Default::default() };
        let pattern = Arc::new(Pattern::new(&mesh));
        let mut values = vec![0.0; pattern.nnz()];
        for c in 0..mesh.cells.len() {
            let k: Vec<f64> = (0..36)
                .map(|e| {
                    if e / 6 == e % 6 {
                        2.0
                    } else if (e / 6) % 2 == (e % 6) % 2 {
                        -0.35
                    } else {
                        0.05
                    }
                })
                .collect();
            scatter_matrix(&mut values, pattern.cell_slots(c), &k);
        }
        let n = pattern.num_dofs();
        let mut solver = LinearSolver::new(pattern.clone());
        solver.factorize(&values).unwrap();
        assert!(!solver.uses_lu(), "the test matrix is SPD");
        let sym = pattern.symbolic_llt().unwrap();
        let SymbolicCholeskyRaw::Supernodal(supernodes) = sym.raw() else { panic!("supernodal is forced") };
        let width = |s: usize| supernodes.supernode_end()[s] - supernodes.supernode_begin()[s];
        let widest = (0..supernodes.n_supernodes()).map(width).max().unwrap();
        assert!(supernodes.n_supernodes() > 50 && widest >= 4, "{} supernodes, widest {widest}", supernodes.n_supernodes());
        let b: Vec<f64> = (0..3 * n).map(|i| ((i * 7 + 3) % 11) as f64 - 5.0).collect();
        let mut ours = b.clone();
        solver.solve_columns_in_place(&mut ours, n).unwrap();
        let Some(Factor::Llt(l)) = &solver.factor else { panic!("a Cholesky factor") };
        let mut faers = b.clone();
        let (_, mem) = solver.scratch.as_mut().unwrap();
        LltRef::new(sym, l).solve_in_place_with_conj(Conj::No, MatMut::from_column_major_slice_mut(&mut faers, n, 3), Par::Seq, MemStack::new(mem));
        let scale = faers.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let d = ours.iter().zip(&faers).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(d <= 1e-12 * scale, "largest difference {d:e} of {scale:e}");
        for (x, rhs) in ours.chunks(n).zip(b.chunks(n)) {
            let mut kx = vec![0.0; n];
            pattern.multiply(&values, x, &mut kx);
            let r: f64 = kx.iter().zip(rhs).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
            let bn: f64 = rhs.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!(r <= 1e-11 * bn, "residual {r:e}");
        }
    }
}
