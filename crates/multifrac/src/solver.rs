//! Sparse linear solves (faer) with symbolic reuse, and Newton settings/errors.
use crate::assembly::Pattern;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::cholesky::LltRef;
use faer::sparse::linalg::solvers::Lu;
use faer::{Conj, MatMut, Par};
use std::sync::Arc;

/// Why a solve or a step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// Newton did not reach the tolerance.
    #[error("Newton did not converge after {iterations} iterations (relative residual {residual:.3e})")]
    NotConverged { iterations: usize, residual: f64 },
    /// The tangent could not be factorized.
    #[error("the tangent matrix is singular or could not be factorized ({0})")]
    Singular(String),
    /// NaN or infinity appeared in the residual or the solution.
    #[error("non-finite values in the {0}")]
    NonFinite(&'static str),
    /// A material point (e.g. an RVE) failed.
    #[error("material point failed: {0}")]
    Point(Box<PoolError>),
}

/// Why a pool of material points (the FE² RVEs) failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoolError {
    /// The RVE of a macro element did not solve.
    #[error("RVE of element {element}: {source}")]
    Rve { element: u64, source: SolverError },
    /// The model has points evaluated by a pool but was given none.
    #[error("model has external points but no pool")]
    Missing,
    /// Saved states that do not fit the pool (checkpoints).
    #[error("{0}")]
    State(String),
    /// An RVE's VTU file could not be written.
    #[error("{0}")]
    Output(String),
    /// A rank of a distributed pool failed or sent a malformed message (the text names it).
    #[error("{0}")]
    Distributed(String),
}

/// A distributed pool's messages arrive as text that already names the rank.
impl From<String> for PoolError {
    fn from(message: String) -> PoolError {
        PoolError::Distributed(message)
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

enum Factor {
    /// Values of the Cholesky factor in the pattern's symbolic structure.
    Llt(Vec<f64>),
    /// Boxed: the LU holds its factors inline, many times the Cholesky variant's size.
    Lu(Box<Lu<usize, f64>>),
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
}

impl LinearSolver {
    /// Solver for matrices in `pattern`.
    pub fn new(pattern: Arc<Pattern>) -> LinearSolver {
        LinearSolver { pattern, factor: None, use_lu: false, scratch: None }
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
        let mat = self.pattern.matrix(values);
        if !self.use_lu && self.pattern.is_symmetric(values, 1e-12) {
            if let Some(sym) = self.pattern.symbolic_llt() {
                let mut l = match self.factor.take() {
                    Some(Factor::Llt(v)) if v.len() == sym.len_val() => v,
                    _ => vec![0.0; sym.len_val()],
                };
                let req = sym.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()).or(sym.solve_in_place_scratch::<f64>(1, Par::Seq));
                let mem = match &mut self.scratch {
                    Some((have, mem)) if *have == req => mem,
                    slot => &mut slot.insert((req, MemBuffer::new(req))).1,
                };
                let ok = sym.factorize_numeric_llt(&mut l, mat, faer::Side::Lower, Default::default(), Par::Seq, MemStack::new(mem), Default::default()).is_ok();
                if ok {
                    self.factor = Some(Factor::Llt(l));
                    return Ok(());
                }
            }
        }
        self.use_lu = true;
        let sym = self.pattern.symbolic_lu().ok_or_else(|| SolverError::Singular("symbolic LU failed".into()))?;
        let lu = Lu::try_new_with_symbolic(sym.clone(), mat).map_err(|e| SolverError::Singular(format!("{e:?}")))?;
        self.factor = Some(Factor::Lu(Box::new(lu)));
        Ok(())
    }

    /// Solves `K x = rhs` in place with the last factorization.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        let n = rhs.len();
        let view = MatMut::from_column_major_slice_mut(rhs, n, 1);
        match &self.factor {
            Some(Factor::Llt(l)) => {
                let sym = self.pattern.symbolic_llt().ok_or_else(|| SolverError::Singular("no symbolic factorization".into()))?;
                let (_, mem) = self.scratch.as_mut().ok_or_else(|| SolverError::Singular("no factorization workspace".into()))?;
                LltRef::new(sym, l).solve_in_place_with_conj(Conj::No, view, Par::Seq, MemStack::new(mem));
            }
            Some(Factor::Lu(f)) => f.solve_in_place(view),
            None => return Err(SolverError::Singular("no factorization".into())),
        }
        if rhs.iter().any(|v| !v.is_finite()) {
            return Err(SolverError::NonFinite("solution"));
        }
        Ok(())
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

    /// Drops the numeric factors (memory) but keeps the shared symbolic analysis.
    pub fn release(&mut self) {
        self.factor = None;
    }
}

/// Makes every sparse factorization single-threaded. Used when many RVEs are solved in
/// parallel: nesting faer's threads inside the pool's would oversubscribe the cores.
pub fn sequential_factorizations() {
    faer::set_global_parallelism(faer::Par::Seq);
}
