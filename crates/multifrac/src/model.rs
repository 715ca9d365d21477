//! A finite element model: mesh, materials, constraints, history and element status, and the
//! Newton solution of one time step with cut-back. The type and its construction live here;
//! each responsibility has its own module: `constraints` (prescribed DOFs, periodic ties,
//! external forces), `kernels` (element kernels and assembly), `newton` (the step driver,
//! line search, factorization and factor reuse), `condensation` (the homogenized tangent),
//! `state` (save and restore), `elimination` (element status) and [`mean_strain`] (the
//! minimal kinematic BC's constraint). The fields are private: the cached cell geometry, the
//! pattern and the factors stay consistent with the mesh and the displacements.
use crate::assembly::Pattern;
use crate::dof::{dof, Constraints};
use crate::element::{CohesiveGeometry, CohesiveIntegration, CstGeometry};
use crate::material::{BulkLaw, BulkResponse, CohesiveLaw};
use crate::mesh::{Cell, Mesh};
use crate::solver::{LinearSolver, PoolError};
use crate::state::HistoryStore;
use crate::voigt::{Plane, Strain, Stress};
use std::sync::Arc;

mod condensation;
mod constraints;
mod elimination;
#[cfg(test)]
mod fixtures;
mod kernels;
pub mod mean_strain;
mod newton;
mod rank_update;
mod state;

pub use condensation::Condensation;
use condensation::ModeProducts;
use kernels::BLOCK;
use mean_strain::MeanStrain;
pub use newton::{StepInfo, LINE_SEARCH_HALVINGS, LINE_SEARCH_SECANTS, LINE_SEARCH_SLOPE};
pub use state::ModelState;

/// What a cell is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellRole {
    /// Triangle with a local bulk law (index into [`Model::bulk_laws`]).
    Bulk(usize),
    /// Cohesive element with a local law (index into [`Model::cohesive_laws`]).
    Cohesive(usize),
    /// Triangle whose single integration point is evaluated by a [`PointPool`] (index of the point).
    External(usize),
}

/// Material points evaluated outside the model (the FE² RVE pool). The model calls
/// [`PointPool::evaluate`] once per Newton iteration with the strains of all its external
/// points, so the pool can solve them in parallel (threads or MPI ranks).
pub trait PointPool {
    /// Trial responses for `strains`, `dt` after the committed state.
    fn evaluate(&mut self, strains: &[Strain], dt: f64, out: &mut [BulkResponse]) -> Result<(), PoolError>;
    /// Accepts the last trial state.
    fn commit(&mut self) -> Result<(), PoolError>;
    /// Discards the trial state.
    fn revert(&mut self);
}

/// Errors building a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("element {label}: {problem}")]
    Element { label: u64, problem: ElementProblem },
    #[error("{roles} roles for {cells} cells")]
    RoleCount { roles: usize, cells: usize },
    #[error("thickness = {0}: expected a finite value > 0")]
    Thickness(f64),
    #[error("shared pattern belongs to another mesh")]
    ForeignPattern,
}

/// What a model is built from: the mesh, the 2D idealization, the laws and what each cell is
/// made of (`roles[c]` for cell `c`, indexing `bulk_laws` or `cohesive_laws`).
#[derive(Debug, Clone)]
pub struct ModelSpec {
    pub mesh: Mesh,
    pub plane: Plane,
    /// Out-of-plane thickness (> 0).
    pub thickness: f64,
    pub bulk_laws: Vec<BulkLaw>,
    pub cohesive_laws: Vec<CohesiveLaw>,
    pub roles: Vec<CellRole>,
}

/// What is wrong with one cell of a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ElementProblem {
    #[error("triangle has zero area")]
    ZeroArea,
    #[error("triangle is clockwise (expected counter-clockwise)")]
    Clockwise,
    #[error("unknown bulk law")]
    UnknownBulkLaw,
    #[error("cohesive element has zero length")]
    ZeroLength,
    #[error("unknown cohesive law")]
    UnknownCohesiveLaw,
    #[error("a triangle was assigned a cohesive law")]
    TriangleWithCohesiveLaw,
    #[error("a cohesive element was assigned a bulk material")]
    CohesiveWithBulkLaw,
}

/// Per-cell results of the last evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CellOutput {
    /// Strain (triangles).
    pub strain: Strain,
    /// Stress (triangles).
    pub stress: Stress,
    /// Out-of-plane stress (triangles, plane strain).
    pub szz: f64,
    /// Largest damage of the integration points (cohesive).
    pub damage: f64,
    /// Mean opening `[δ_n, δ_t]` (cohesive).
    pub opening: [f64; 2],
    /// Mean traction `[T_n, T_t]` (cohesive).
    pub traction: [f64; 2],
}

#[derive(Debug, Clone, Copy)]
enum Geometry {
    Tri(CstGeometry),
    Coh(CohesiveGeometry),
}

/// Linear-algebra work a model has done since it was built: what an RVE evaluation costs in
/// units that do not depend on the machine's load (`summary.json` → `timing`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SolveCounts {
    /// Newton iterations (one linear solve each), converged or not.
    pub newton_iterations: usize,
    /// Numeric factorizations of the tangent (Newton iterations and condensations).
    pub factorizations: usize,
    /// Newton iterations on held factors corrected for the points whose tangent jumped, in
    /// place of a factorization (`model::rank_update`).
    pub rank_updates: usize,
}

impl std::ops::Add for SolveCounts {
    type Output = SolveCounts;
    fn add(self, other: SolveCounts) -> SolveCounts {
        SolveCounts {
            newton_iterations: self.newton_iterations + other.newton_iterations,
            factorizations: self.factorizations + other.factorizations,
            rank_updates: self.rank_updates + other.rank_updates,
        }
    }
}

impl std::ops::Sub for SolveCounts {
    type Output = SolveCounts;
    fn sub(self, earlier: SolveCounts) -> SolveCounts {
        SolveCounts {
            newton_iterations: self.newton_iterations - earlier.newton_iterations,
            factorizations: self.factorizations - earlier.factorizations,
            rank_updates: self.rank_updates - earlier.rank_updates,
        }
    }
}

/// Relative size of the tangent-only stiffness of cohesive points (see
/// `Model::cohesive_regularization`): small enough not to slow Newton measurably, large enough
/// to keep the factorization regular.
pub const TANGENT_REGULARIZATION: f64 = 1e-8;

/// A 2D finite element model.
pub struct Model {
    mesh: Mesh,
    plane: Plane,
    thickness: f64,
    bulk_laws: Vec<BulkLaw>,
    cohesive_laws: Vec<CohesiveLaw>,
    integration: CohesiveIntegration,
    /// Diagonal stiffness added to the tangent (never the residual) of cohesive points whose own
    /// stiffness has dropped below it: a fully separated interface has none, and a triangle
    /// surrounded by such interfaces would make the tangent singular although its equilibrium
    /// is trivially met. [`TANGENT_REGULARIZATION`] × the law's initial stiffness, per law.
    cohesive_regularization: Vec<f64>,
    roles: Vec<CellRole>,
    geometry: Vec<Geometry>,
    active: Vec<bool>,
    history: HistoryStore,
    num_external: usize,
    /// Current (trial) displacements.
    u: Vec<f64>,
    u_committed: Vec<f64>,
    constraints: Constraints,
    /// Target values of prescribed DOFs at the end of the current step.
    target: Vec<f64>,
    f_ext_committed: Vec<f64>,
    f_ext_target: Vec<f64>,
    /// Internal forces of the last evaluation (reactions at prescribed DOFs).
    f_int: Vec<f64>,
    outputs: Vec<CellOutput>,
    /// Element matrices, material tangents ([`kernels::TANGENT_SLOTS`] per cell) and forces of
    /// one block of cells, reused by every assembly.
    kernel_matrices: Vec<f64>,
    kernel_tangents: Vec<f64>,
    kernel_forces: Vec<f64>,
    pattern: Arc<Pattern>,
    solver: LinearSolver,
    values: Vec<f64>,
    /// True while `values` hold the unmodified tangent of the current state (or will, once
    /// `matrix_pending` is scattered).
    tangent_fresh: bool,
    /// The last assembly kept only the material tangents of its element matrices in
    /// `kernel_tangents` ([`Model::scatter_tangent`] builds and scatters them on first use);
    /// `values` are logically that scatter. Only when one block holds every cell, see
    /// `Model::evaluate_cells`.
    matrix_pending: bool,
    /// Likewise for the condensation modes' products (`mode_products`, [`Model::build_mode_products`]).
    products_pending: bool,
    /// Newton may leave element matrices unbuilt ([`Model::set_lazy_tangent`]).
    lazy_tangent: bool,
    /// The last evaluation kept every cell's material tangents in `kernel_tangents` (one block
    /// holds every cell).
    tangents_held: bool,
    /// Those tangents (9 values per cell) at the last factorization, when they were held: which
    /// points' tangents jumped since is what [`rank_update`] corrects the factors for.
    factored_tangents: Option<Vec<f64>>,
    /// The correction of the held factors for the Newton iteration under way, if any.
    rank_update: Option<rank_update::RankUpdate>,
    /// With factor reuse on, Newton may iterate on updated factors ([`Model::set_rank_updates`]).
    rank_updates: bool,
    /// Σ over cells of (entries on a diagonal slot × the cell's entry bound) while
    /// `matrix_pending` ([`Model::held_scale_bound`]).
    held_bound: f64,
    /// True when the solver holds a factorization computed in the current Newton solve (the
    /// tangent of the last iterate, which condensation may reuse).
    factor_fresh: bool,
    /// Committed time.
    time: f64,
    /// Periodic ties `(slave, master)` from the pattern's node map: a slave node moves with its
    /// master plus an offset, which is what `target` holds for its (prescribed) DOFs.
    ties: Vec<(usize, usize)>,
    /// Slave − master offsets of the current sub-step, per tie and component.
    tie_offsets: Vec<[f64; 2]>,
    /// The modes to condense on (affine and periodic RVEs) and their products with the
    /// unreduced tangent, accumulated from the boundary cells.
    mode_products: Option<ModeProducts>,
    /// Relative residual at each iteration of the last Newton solve (convergence checks).
    newton_residuals: Vec<f64>,
    counts: SolveCounts,
    /// The average-strain constraint of the minimal kinematic RVE boundary condition
    /// ([`mean_strain`]), if any.
    mean: Option<MeanStrain>,
    /// With factor reuse on ([`Model::set_reuse_factors`]): the matrix (Dirichlet rows applied)
    /// of the factorization the solver holds, so that a saved state can carry it and a restored
    /// one factor it again bit for bit.
    factored: Option<Vec<f64>>,
    reuse_factors: bool,
    /// The Newton solve under way was asked to reuse the held factors ([`Model::solve_trial`]).
    reuse_next: bool,
    /// [`Model::advance`] starts each step from the last one's increment ([`Model::set_step_extrapolation`]).
    step_extrapolation: bool,
    /// With step extrapolation on: the displacement change of the last committed (sub-)step and
    /// its length.
    previous_step: Option<PreviousStep>,
}

/// Displacement change of the last committed step of [`Model::advance`] and the step's length:
/// the direction in which the next step starts ([`Model::set_step_extrapolation`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PreviousStep {
    pub du: Vec<f64>,
    pub dt: f64,
}

impl Model {
    /// Builds a model; `roles[c]` says what cell `c` is. `pattern` may be shared with other
    /// models on the same mesh (pass `None` to compute it).
    pub fn new(spec: ModelSpec, pattern: Option<Arc<Pattern>>) -> Result<Model, ModelError> {
        let ModelSpec { mesh, plane, thickness, bulk_laws, cohesive_laws, roles } = spec;
        if roles.len() != mesh.num_cells() {
            return Err(ModelError::RoleCount { roles: roles.len(), cells: mesh.num_cells() });
        }
        if !(thickness > 0.0 && thickness.is_finite()) {
            return Err(ModelError::Thickness(thickness));
        }
        let mut geometry = Vec::with_capacity(mesh.num_cells());
        let mut lengths = Vec::with_capacity(mesh.num_cells());
        let mut num_external = 0;
        for (c, (cell, role)) in mesh.cells.iter().zip(&roles).enumerate() {
            let label = mesh.cell_labels.get(c).copied().unwrap_or(c as u64 + 1);
            let err = |problem: ElementProblem| ModelError::Element { label, problem };
            match (cell, role) {
                (Cell::Tri3(n), CellRole::Bulk(_) | CellRole::External(_)) => {
                    let g = CstGeometry::new(n.map(|i| mesh.nodes[i])).ok_or_else(|| err(ElementProblem::ZeroArea))?;
                    if g.area < 0.0 {
                        return Err(err(ElementProblem::Clockwise));
                    }
                    geometry.push(Geometry::Tri(g));
                    match role {
                        CellRole::Bulk(l) => lengths.push(bulk_laws.get(*l).ok_or_else(|| err(ElementProblem::UnknownBulkLaw))?.history_len()),
                        _ => {
                            num_external += 1;
                            lengths.push(0)
                        }
                    }
                }
                (Cell::Cohesive4(n), CellRole::Cohesive(l)) => {
                    let g = CohesiveGeometry::new(n.map(|i| mesh.nodes[i])).ok_or_else(|| err(ElementProblem::ZeroLength))?;
                    geometry.push(Geometry::Coh(g));
                    lengths.push(2 * cohesive_laws.get(*l).ok_or_else(|| err(ElementProblem::UnknownCohesiveLaw))?.history_len());
                }
                (Cell::Tri3(_), CellRole::Cohesive(_)) => return Err(err(ElementProblem::TriangleWithCohesiveLaw)),
                (Cell::Cohesive4(_), _) => return Err(err(ElementProblem::CohesiveWithBulkLaw)),
            }
        }
        let pattern = pattern.unwrap_or_else(|| Arc::new(Pattern::new(&mesh)));
        let n = 2 * mesh.num_nodes();
        if pattern.num_dofs() != n {
            return Err(ModelError::ForeignPattern);
        }
        let cells = mesh.num_cells();
        let ties: Vec<(usize, usize)> = pattern.node_map().map(|m| m.iter().enumerate().filter(|(s, m)| s != *m).map(|(s, &m)| (s, m)).collect()).unwrap_or_default();
        let mut constraints = Constraints::new(n);
        for &(slave, _) in &ties {
            constraints.fix(dof(slave, 0));
            constraints.fix(dof(slave, 1));
        }
        let cohesive_regularization = cohesive_laws
            .iter()
            .map(|law| {
                let mut h = vec![0.0; law.history_len()];
                let zero = h.clone();
                let r = law.update([0.0, 0.0], 0.0, &zero, &mut h);
                TANGENT_REGULARIZATION * r.tangent[0][0].abs().max(r.tangent[1][1].abs())
            })
            .collect();
        Ok(Model {
            cohesive_regularization,
            plane,
            thickness,
            bulk_laws,
            cohesive_laws,
            integration: CohesiveIntegration::Lobatto,
            roles,
            geometry,
            active: vec![true; cells],
            history: HistoryStore::new(lengths),
            num_external,
            u: vec![0.0; n],
            u_committed: vec![0.0; n],
            constraints,
            target: vec![0.0; n],
            f_ext_committed: vec![0.0; n],
            f_ext_target: vec![0.0; n],
            f_int: vec![0.0; n],
            outputs: vec![CellOutput::default(); cells],
            kernel_matrices: vec![0.0; BLOCK.min(cells.max(1)) * 64],
            kernel_tangents: vec![0.0; BLOCK.min(cells.max(1)) * kernels::TANGENT_SLOTS],
            kernel_forces: vec![0.0; BLOCK.min(cells.max(1)) * 8],
            solver: LinearSolver::new(pattern.clone()),
            values: vec![0.0; pattern.nnz()],
            pattern,
            tangent_fresh: false,
            matrix_pending: false,
            products_pending: false,
            lazy_tangent: true,
            tangents_held: false,
            factored_tangents: None,
            rank_update: None,
            rank_updates: true,
            held_bound: 0.0,
            factor_fresh: false,
            time: 0.0,
            tie_offsets: vec![[0.0; 2]; ties.len()],
            factored: None,
            reuse_factors: false,
            reuse_next: false,
            step_extrapolation: false,
            previous_step: None,
            ties,
            mode_products: None,
            newton_residuals: Vec::new(),
            counts: SolveCounts::default(),
            mean: None,
            mesh,
        })
    }

    /// Number of DOFs.
    pub fn num_dofs(&self) -> usize {
        self.u.len()
    }

    /// Number of external (pool) points.
    pub fn num_external(&self) -> usize {
        self.num_external
    }

    /// The shared sparsity pattern.
    pub fn pattern(&self) -> &Arc<Pattern> {
        &self.pattern
    }

    /// Role of each cell.
    pub fn roles(&self) -> &[CellRole] {
        &self.roles
    }

    /// Cell results of the last evaluation.
    pub fn outputs(&self) -> &[CellOutput] {
        &self.outputs
    }

    /// Tangent values (in [`Model::pattern`]) of the last assembly before any Dirichlet rows
    /// were applied; `None` once a solve has modified them, or when the last assembly was one of
    /// Newton's whose matrix nothing needed, so it was never built (`Model::evaluate_cells`);
    /// [`Model::assemble`] always provides it. Lets a caller factorize outside Newton, e.g. to
    /// time the phases of a solve separately.
    pub fn tangent(&self) -> Option<&[f64]> {
        (self.tangent_fresh && !self.matrix_pending).then_some(self.values.as_slice())
    }

    /// Area of triangle `c` (0 for cohesive cells).
    pub fn cell_area(&self, c: usize) -> f64 {
        match self.geometry[c] {
            Geometry::Tri(g) => g.area,
            Geometry::Coh(_) => 0.0,
        }
    }

    /// The mesh (its geometry is cached per cell: read-only).
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// Out-of-plane thickness.
    pub fn thickness(&self) -> f64 {
        self.thickness
    }

    /// Bulk laws, indexed by [`CellRole::Bulk`].
    pub fn bulk_laws(&self) -> &[BulkLaw] {
        &self.bulk_laws
    }

    /// Cohesive laws, indexed by [`CellRole::Cohesive`].
    pub fn cohesive_laws(&self) -> &[CohesiveLaw] {
        &self.cohesive_laws
    }

    /// Current (trial) displacements.
    pub fn u(&self) -> &[f64] {
        &self.u
    }

    /// Internal forces of the last evaluation (reactions at prescribed DOFs).
    pub fn f_int(&self) -> &[f64] {
        &self.f_int
    }

    /// Committed time.
    pub fn time(&self) -> f64 {
        self.time
    }
}
