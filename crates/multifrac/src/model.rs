//! A finite element model: mesh, materials, constraints, history and element status, and the
//! Newton solution of one time step with cut-back.
use crate::assembly::{scatter_matrix, scatter_vector, Pattern};
use crate::dof::{dof, Constraints};
use crate::element::{CohesiveGeometry, CohesiveIntegration, CstGeometry};
use crate::material::{BulkLaw, BulkResponse, CohesiveLaw};
use crate::mesh::{Cell, Mesh};
use crate::solver::{LinearSolver, NewtonSettings, PoolError, SolverError};
use crate::state::HistoryStore;
use crate::voigt::{Plane, Strain, Stress};
use rayon::prelude::*;
use std::sync::Arc;

pub mod mean_strain;
use mean_strain::MeanStrain;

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
    #[error("element {label}: {what}")]
    Element { label: u64, what: String },
    #[error("{0}")]
    Invalid(String),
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

/// Committed state of a model (checkpoints), see [`Model::save_state`].
#[derive(Debug, Clone, PartialEq)]
pub struct ModelState {
    pub u: Vec<f64>,
    pub history: Vec<f64>,
    pub active: Vec<bool>,
    pub fixed: Vec<bool>,
    pub target: Vec<f64>,
    pub f_ext: Vec<f64>,
    pub time: f64,
}

/// Linear-algebra work a model has done since it was built: what an RVE evaluation costs in
/// units that do not depend on the machine's load (`summary.json` → `timing`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SolveCounts {
    /// Newton iterations (one linear solve each), converged or not.
    pub newton_iterations: usize,
    /// Numeric factorizations of the tangent (Newton iterations and condensations).
    pub factorizations: usize,
}

impl std::ops::Add for SolveCounts {
    type Output = SolveCounts;
    fn add(self, other: SolveCounts) -> SolveCounts {
        SolveCounts { newton_iterations: self.newton_iterations + other.newton_iterations, factorizations: self.factorizations + other.factorizations }
    }
}

impl std::ops::Sub for SolveCounts {
    type Output = SolveCounts;
    fn sub(self, earlier: SolveCounts) -> SolveCounts {
        SolveCounts { newton_iterations: self.newton_iterations - earlier.newton_iterations, factorizations: self.factorizations - earlier.factorizations }
    }
}

/// The homogenization products of [`Model::condense`].
#[derive(Debug, Clone, PartialEq)]
pub struct Condensation {
    /// `gᵀ K g` condensed onto the modes: `matrix[j][k]` is the force on mode j per unit mode k.
    pub matrix: Vec<Vec<f64>>,
    /// `response[k]`: displacement of the free DOFs per unit of mode k with the free DOFs in
    /// equilibrium (0 at prescribed DOFs and tied slaves), the linearized response of the
    /// converged state to the modes.
    pub response: Vec<Vec<f64>>,
}

/// Statistics of one converged step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepInfo {
    /// Newton iterations summed over the sub-steps.
    pub iterations: usize,
    /// Number of step halvings.
    pub cutbacks: usize,
    /// Number of sub-steps taken.
    pub substeps: usize,
}

/// Relative size of the tangent-only stiffness of cohesive points (see
/// `Model::cohesive_regularization`): small enough not to slow Newton measurably, large enough
/// to keep the factorization regular.
pub const TANGENT_REGULARIZATION: f64 = 1e-8;

/// Most halvings of a Newton step in the backtracking line search.
pub const LINE_SEARCH_HALVINGS: usize = 4;

/// Most regula-falsi steps of the slope line search.
pub const LINE_SEARCH_SECANTS: usize = 6;

/// Slope reduction that ends the line search: |R(α)·du| ≤ this × R(0)·du (Crisfield's 0.8 is
/// the usual loose value; a tighter one finds contact kinks more exactly at little cost).
pub const LINE_SEARCH_SLOPE: f64 = 0.25;

/// Cells per parallel block of element kernels (bounds the kernel buffer to a few MB).
const BLOCK: usize = 8192;

/// Fewest cells per parallel task of element kernels. An RVE (about a thousand cells) then
/// assembles on its own thread: its pool already runs RVEs in parallel, and splitting their
/// small assemblies across threads only moved their data between caches (bench/scaling.sh).
const KERNEL_MIN_CELLS: usize = 1024;

/// The residual reduction a Newton iteration on reused factors must reach to be kept
/// ([`Model::set_reuse_factors`]). Measured on RVE steps: 2.5e-3–7e-3 where the old factors are
/// a good iteration matrix, 0.8 after an interface separated (`homogenize_bc_minimal.rs`).
const REUSE_CONTRACTION: f64 = 0.1;

/// A 2D finite element model.
pub struct Model {
    pub mesh: Mesh,
    pub plane: Plane,
    pub thickness: f64,
    pub bulk_laws: Vec<BulkLaw>,
    pub cohesive_laws: Vec<CohesiveLaw>,
    pub integration: CohesiveIntegration,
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
    pub u: Vec<f64>,
    u_committed: Vec<f64>,
    constraints: Constraints,
    /// Target values of prescribed DOFs at the end of the current step.
    target: Vec<f64>,
    f_ext_committed: Vec<f64>,
    f_ext_target: Vec<f64>,
    /// Internal forces of the last evaluation (reactions at prescribed DOFs).
    pub f_int: Vec<f64>,
    outputs: Vec<CellOutput>,
    /// Element matrices and forces of one block of cells, reused by every assembly.
    kernel_matrices: Vec<f64>,
    kernel_forces: Vec<f64>,
    pattern: Arc<Pattern>,
    solver: LinearSolver,
    values: Vec<f64>,
    /// True while `values` hold the unmodified tangent of the current state.
    tangent_fresh: bool,
    /// True when the solver holds a factorization computed in the current Newton solve (the
    /// tangent of the last iterate, which condensation may reuse).
    factor_fresh: bool,
    /// Committed time.
    pub time: f64,
    /// Periodic ties `(slave, master)` from the pattern's node map: a slave node moves with its
    /// master plus an offset, which is what `target` holds for its (prescribed) DOFs.
    ties: Vec<(usize, usize)>,
    /// Slave − master offsets of the current sub-step, per tie and component.
    tie_offsets: Vec<[f64; 2]>,
    /// With ties, the modes to condense on and their products with the unreduced tangent.
    tie_modes: Option<TieModes>,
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
}

/// Condensation modes `g` of a tied model with `K g` and `Kᵀ g` over the unreduced DOFs,
/// accumulated at every assembly (the assembled matrix is the reduced `PᵀKP`, which cannot
/// give them).
struct TieModes {
    modes: Vec<Vec<f64>>,
    k_g: Vec<Vec<f64>>,
    kt_g: Vec<Vec<f64>>,
}

impl Model {
    /// Builds a model; `roles[c]` says what cell `c` is. `pattern` may be shared with other
    /// models on the same mesh (pass `None` to compute it).
    pub fn new(
        mesh: Mesh,
        plane: Plane,
        thickness: f64,
        bulk_laws: Vec<BulkLaw>,
        cohesive_laws: Vec<CohesiveLaw>,
        roles: Vec<CellRole>,
        pattern: Option<Arc<Pattern>>,
    ) -> Result<Model, ModelError> {
        if roles.len() != mesh.num_cells() {
            return Err(ModelError::Invalid(format!("{} roles for {} cells", roles.len(), mesh.num_cells())));
        }
        if !(thickness > 0.0 && thickness.is_finite()) {
            return Err(ModelError::Invalid(format!("thickness = {thickness}: expected a finite value > 0")));
        }
        let mut geometry = Vec::with_capacity(mesh.num_cells());
        let mut lengths = Vec::with_capacity(mesh.num_cells());
        let mut num_external = 0;
        for (c, (cell, role)) in mesh.cells.iter().zip(&roles).enumerate() {
            let label = mesh.cell_labels.get(c).copied().unwrap_or(c as u64 + 1);
            let err = |what: &str| ModelError::Element { label, what: what.to_string() };
            match (cell, role) {
                (Cell::Tri3(n), CellRole::Bulk(_) | CellRole::External(_)) => {
                    let g = CstGeometry::new(n.map(|i| mesh.nodes[i])).ok_or_else(|| err("triangle has zero area"))?;
                    if g.area < 0.0 {
                        return Err(err("triangle is clockwise (expected counter-clockwise)"));
                    }
                    geometry.push(Geometry::Tri(g));
                    match role {
                        CellRole::Bulk(l) => lengths.push(bulk_laws.get(*l).ok_or_else(|| err("unknown bulk law"))?.history_len()),
                        _ => {
                            num_external += 1;
                            lengths.push(0)
                        }
                    }
                }
                (Cell::Cohesive4(n), CellRole::Cohesive(l)) => {
                    let g = CohesiveGeometry::new(n.map(|i| mesh.nodes[i])).ok_or_else(|| err("cohesive element has zero length"))?;
                    geometry.push(Geometry::Coh(g));
                    lengths.push(2 * cohesive_laws.get(*l).ok_or_else(|| err("unknown cohesive law"))?.history_len());
                }
                (Cell::Tri3(_), CellRole::Cohesive(_)) => return Err(err("a triangle was assigned a cohesive law")),
                (Cell::Cohesive4(_), _) => return Err(err("a cohesive element was assigned a bulk material")),
            }
        }
        let pattern = pattern.unwrap_or_else(|| Arc::new(Pattern::new(&mesh)));
        let n = 2 * mesh.num_nodes();
        if pattern.num_dofs() != n {
            return Err(ModelError::Invalid("shared pattern belongs to another mesh".into()));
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
            kernel_forces: vec![0.0; BLOCK.min(cells.max(1)) * 8],
            solver: LinearSolver::new(pattern.clone()),
            values: vec![0.0; pattern.nnz()],
            pattern,
            tangent_fresh: false,
            factor_fresh: false,
            time: 0.0,
            tie_offsets: vec![[0.0; 2]; ties.len()],
            factored: None,
            reuse_factors: false,
            reuse_next: false,
            ties,
            tie_modes: None,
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
    /// were applied; `None` once a solve has modified them. Lets a caller factorize outside
    /// Newton, e.g. to time the phases of a solve separately.
    pub fn tangent(&self) -> Option<&[f64]> {
        self.tangent_fresh.then_some(self.values.as_slice())
    }

    /// Whether each cell takes part in the solution.
    pub fn active(&self) -> &[bool] {
        &self.active
    }

    /// Area of triangle `c` (0 for cohesive cells).
    pub fn cell_area(&self, c: usize) -> f64 {
        match self.geometry[c] {
            Geometry::Tri(g) => g.area,
            Geometry::Coh(_) => 0.0,
        }
    }

    /// Prescribes `dof` with the value it must reach at the end of the next step; for a DOF of
    /// a tied (slave) node, the value is its offset from its master.
    pub fn prescribe(&mut self, dof: usize, end_value: f64) {
        self.constraints.fix(dof);
        self.target[dof] = end_value;
    }

    /// Modes to condense on in a tied model (see [`Model::condense`]); their tangent products
    /// are accumulated from the next assembly on.
    pub fn set_condensation_modes(&mut self, modes: Vec<Vec<f64>>) {
        let zeros = vec![vec![0.0; self.num_dofs()]; modes.len()];
        self.tie_modes = Some(TieModes { modes, k_g: zeros.clone(), kt_g: zeros });
    }

    /// Constrains the model's boundary average strain ([`mean_strain`]; the minimal kinematic RVE
    /// boundary condition). Newton, the residual and [`Model::condense`] honour it; the
    /// path-following primitives ([`Model::factorize_and_solve`]) do not.
    pub(crate) fn set_mean_strain_constraint(&mut self, constraint: MeanStrain) {
        self.mean = Some(constraint);
    }

    /// The constrained average strain at the end of the next step (no-op without the constraint).
    pub(crate) fn prescribe_mean_strain(&mut self, strain: &Strain) {
        if let Some(m) = self.mean.as_mut() {
            m.set_strain(strain);
        }
    }

    /// The forces conjugate to the constrained average strain, `Hᵀλ` with λ the multiplier of the
    /// last evaluation (see [`mean_strain`]); `None` without the constraint.
    pub(crate) fn mean_strain_forces(&self) -> Option<Stress> {
        let m = self.mean.as_ref()?;
        let unbalanced: Vec<f64> = self.f_int.iter().zip(&self.f_ext_target).map(|(i, e)| i - e).collect();
        Some(m.per_mode().transpose() * m.multiplier(&unbalanced, &self.constraints))
    }

    /// Offsets of the ties at fraction `s` of the step that starts from `start_u`, and the
    /// slave displacements that follow from them.
    fn ramp_ties(&mut self, start_u: &[f64], s: f64) {
        for (t, &(slave, master)) in self.ties.iter().enumerate() {
            for comp in 0..2 {
                let (ds, dm) = (dof(slave, comp), dof(master, comp));
                let start = start_u[ds] - start_u[dm];
                self.tie_offsets[t][comp] = start + s * (self.target[ds] - start);
            }
        }
        self.apply_ties();
    }

    /// Moves every slave node with its master.
    fn apply_ties(&mut self) {
        for (t, &(slave, master)) in self.ties.iter().enumerate() {
            for comp in 0..2 {
                self.u[dof(slave, comp)] = self.u[dof(master, comp)] + self.tie_offsets[t][comp];
            }
        }
    }

    /// Releases a prescribed DOF (it becomes free from the next step on).
    pub fn release(&mut self, dof: usize) {
        self.constraints.release(dof);
    }

    /// The prescribed-DOF mask.
    pub fn constraints(&self) -> &Constraints {
        &self.constraints
    }

    /// External nodal forces to be reached at the end of the next step (full DOF vector).
    pub fn set_external_forces(&mut self, f: &[f64]) {
        self.f_ext_target.copy_from_slice(f);
    }

    /// Removes cell `c` from the solution (connectivity and pattern unchanged). Nodes left
    /// without any active cell are fixed at their current displacement; returns those nodes.
    pub fn eliminate(&mut self, c: usize) -> Vec<usize> {
        self.active[c] = false;
        let mut orphans = Vec::new();
        for &node in self.mesh.cells[c].nodes() {
            let still_used = self.mesh.cells.iter().enumerate().any(|(k, cell)| self.active[k] && cell.nodes().contains(&node));
            if !still_used {
                orphans.push(node);
            }
        }
        for &node in &orphans {
            for comp in 0..2 {
                let d = dof(node, comp);
                self.constraints.fix(d);
                self.target[d] = self.u_committed[d];
            }
        }
        orphans
    }

    /// Accepts the trial state of a converged step of length `dt`.
    fn commit_step(&mut self, dt: f64, pool: &mut Option<&mut dyn PointPool>) -> Result<(), SolverError> {
        if let Some(p) = pool.as_deref_mut() {
            p.commit()?;
        }
        self.history.commit();
        self.u_committed.copy_from_slice(&self.u);
        self.f_ext_committed.copy_from_slice(&self.f_ext_target);
        self.time += dt;
        Ok(())
    }

    /// Discards the trial state.
    fn revert_step(&mut self, pool: &mut Option<&mut dyn PointPool>) {
        if let Some(p) = pool.as_deref_mut() {
            p.revert();
        }
        self.history.revert();
        self.u.copy_from_slice(&self.u_committed);
    }

    /// Advances the model by `dt`: prescribed DOFs and external forces move linearly from their
    /// committed values to the targets. On non-convergence the step is halved (sub-steps are
    /// committed as they converge) up to `settings.max_cutbacks` times.
    pub fn advance(&mut self, dt: f64, settings: &NewtonSettings, mut pool: Option<&mut dyn PointPool>) -> Result<StepInfo, SolverError> {
        let start_u: Vec<f64> = self.u_committed.clone();
        let start_f = self.f_ext_committed.clone();
        let end_f = self.f_ext_target.clone();
        let mut info = StepInfo::default();
        let (mut done, mut h) = (0.0f64, 1.0f64);
        while done < 1.0 - 1e-12 {
            let s = (done + h).min(1.0);
            self.move_prescribed_to(&start_u, s);
            let f_s = forces_at(&start_f, &end_f, s);
            let sub_dt = (s - done) * dt;
            // A pool that fails while committing (the staggered scheme solves its RVEs there) is
            // a failed attempt like a Newton failure: reverted and cut back, never half-committed.
            let attempt = self.newton(sub_dt, &f_s, settings, &mut pool).and_then(|it| {
                self.f_ext_target.copy_from_slice(&f_s);
                self.commit_step(sub_dt, &mut pool).map(|()| it)
            });
            match attempt {
                Ok(it) => {
                    info.iterations += it;
                    info.substeps += 1;
                    done = s;
                }
                Err(e) => {
                    self.revert_step(&mut pool);
                    if info.cutbacks >= settings.max_cutbacks {
                        self.f_ext_target.copy_from_slice(&end_f);
                        return Err(e);
                    }
                    info.cutbacks += 1;
                    h *= 0.5;
                }
            }
        }
        self.f_ext_target.copy_from_slice(&end_f);
        Ok(info)
    }

    /// Solves the step of length `dt` from the committed state with the prescribed DOFs (and tie
    /// offsets) at fraction `s` of the way to their targets, starting Newton from the current
    /// `u`, **without committing**: the trial state is left in place for the caller (an RVE's
    /// continuation in its macro strain, see `homogenize::Rve`). No cut-back: the caller chooses
    /// the fractions. External forces are taken at the committed level plus `s` of the change.
    ///
    /// With `reuse_held_factors` (and reuse on, [`Model::set_reuse_factors`]) the first iteration
    /// runs on the factors the solver holds instead of the start's tangent.
    pub fn solve_trial(&mut self, s: f64, dt: f64, settings: &NewtonSettings, reuse_held_factors: bool) -> Result<usize, SolverError> {
        let start_u = self.u_committed.clone();
        self.move_prescribed_to(&start_u, s);
        let f_s = forces_at(&self.f_ext_committed, &self.f_ext_target, s);
        self.reuse_next = reuse_held_factors;
        let result = self.newton(dt, &f_s, settings, &mut None);
        self.reuse_next = false;
        result
    }

    /// Prescribed DOFs and tie offsets at fraction `s` of the way from `start_u` to their targets.
    fn move_prescribed_to(&mut self, start_u: &[f64], s: f64) {
        for (d, &start) in start_u.iter().enumerate() {
            if self.constraints.is_fixed(d) {
                self.u[d] = start + s * (self.target[d] - start);
            }
        }
        self.ramp_ties(start_u, s);
        if let Some(m) = self.mean.as_mut() {
            m.ramp(start_u, s);
            m.make_feasible(&mut self.u, &self.constraints);
        }
    }

    /// Accepts the trial state left by [`Model::solve_trial`] at fraction 1 as the end of a step
    /// of length `dt`.
    pub fn commit_trial(&mut self, dt: f64) -> Result<(), SolverError> {
        self.commit_step(dt, &mut None)
    }

    /// Free-DOF residual `f_ext − f_int` into `rhs`; returns its norm relative to the load level.
    fn residual(&self, f_ext: &[f64], rhs: &mut [f64]) -> f64 {
        let mut r2 = 0.0;
        for d in 0..rhs.len() {
            rhs[d] = if self.constraints.is_fixed(d) { 0.0 } else { f_ext[d] - self.f_int[d] };
        }
        // A slave's forces act on its master (the reduced system PᵀKP).
        for &(slave, master) in &self.ties {
            for comp in 0..2 {
                let dm = dof(master, comp);
                if !self.constraints.is_fixed(dm) {
                    rhs[dm] += f_ext[dof(slave, comp)] - self.f_int[dof(slave, comp)];
                }
            }
        }
        if let Some(m) = &self.mean {
            m.balance_residual(rhs, &self.constraints);
        }
        for r in rhs.iter() {
            r2 += r * r;
        }
        // The load level: the larger of the external forces and the internal forces, which hold
        // the reactions, so an RVE (no external force) is measured against its boundary forces.
        // Round-off in the residual is ~1e-16 × the element force contributions, which these
        // norms bound from below wherever the body carries force, so a tolerance ≥ 1e-13 cannot
        // stagnate on round-off there. Where it carries (almost) none — a fully separated crack —
        // a floor takes over: a millionth of the elastic force scale of the current displacement
        // (the round-off of |f_int| there is ~1e-16 of that scale, ten orders below the floor).
        // An assembly without the matrix still assembles its diagonal, so the scale is current.
        let floor = 1e-6 * self.pattern.diagonal_scale(&self.values, &self.constraints) * norm(&self.u);
        let fref = norm(f_ext).max(norm(&self.f_int)).max(floor);
        if fref > 0.0 {
            r2.sqrt() / fref
        } else {
            r2.sqrt()
        }
    }

    /// Newton iterations for the current targets; returns the iteration count. Converged only
    /// when the relative residual (see [`Model::residual`]) meets `settings.residual_tol`: no
    /// looser acceptance on small increments, so every accepted state is at the stated tolerance.
    ///
    /// Without external points the step length comes from [`Model::line_search`]: contact and
    /// saturating damage make the step problem piecewise smooth, and undamped Newton cycles
    /// there. With an RVE pool every residual costs a full set of RVE solves, so the global step
    /// stays undamped.
    fn newton(&mut self, dt: f64, f_ext: &[f64], settings: &NewtonSettings, pool: &mut Option<&mut dyn PointPool>) -> Result<usize, SolverError> {
        let n = self.num_dofs();
        let mut rhs = vec![0.0; n];
        self.factor_fresh = false;
        let reuse = self.reuse_next && self.reuse_factors && self.solver.has_factors() && pool.is_none();
        self.assemble_parts(dt, pool, !reuse)?;
        let mut rel = self.residual(f_ext, &mut rhs);
        self.newton_residuals.clear();
        for it in 0..=settings.max_iterations {
            self.newton_residuals.push(rel);
            if !rel.is_finite() {
                return Err(SolverError::NonFinite("residual"));
            }
            if rel <= settings.residual_tol || rel == 0.0 {
                if !self.tangent_fresh {
                    // Converged at a start assembled without its matrix: the caller
                    // (condensation) needs the tangent of this state.
                    self.assemble(dt, pool)?;
                }
                return Ok(it);
            }
            if it == settings.max_iterations {
                break;
            }
            self.counts.newton_iterations += 1;
            let reused = it == 0 && reuse;
            if !reused {
                self.factorize_tangent()?;
            }
            let (u0, r0, rel0) = (self.u.clone(), rhs.clone(), rel);
            self.solver.solve_in_place(&mut rhs)?;
            if let Some(m) = &self.mean {
                m.project_step(&self.u, &mut rhs, &self.constraints)?;
            }
            let du = rhs.clone();
            rel = if pool.is_none() { self.line_search(&du, &r0, rel, dt, f_ext, &mut rhs)? } else { self.try_step(&u0, &du, 1.0, dt, f_ext, &mut rhs, pool)?.0 };
            let kept = rel <= REUSE_CONTRACTION * rel0;
            if reused && !kept {
                // The previous factors did not gain an order of magnitude: the tangent changed
                // too much over the step (softening, separation). Back to the start, on with
                // full Newton: a softening step can have several equilibria, and the iterates'
                // path picks one, so such a step takes the full-Newton path it always took.
                rel = self.try_step(&u0, &vec![0.0; n], 0.0, dt, f_ext, &mut rhs, pool)?.0;
            }
        }
        Err(SolverError::NotConverged { iterations: settings.max_iterations, residual: rel })
    }

    /// Moves the free DOFs to `u0 + alpha·du` (tied slaves follow), assembles, and returns the
    /// relative residual (residual left in `rhs`) and the directional derivative `rhs·du`.
    #[allow(clippy::too_many_arguments)]
    fn try_step(&mut self, u0: &[f64], du: &[f64], alpha: f64, dt: f64, f_ext: &[f64], rhs: &mut [f64], pool: &mut Option<&mut dyn PointPool>) -> Result<(f64, f64), SolverError> {
        for d in 0..self.num_dofs() {
            if !self.constraints.is_fixed(d) {
                self.u[d] = u0[d] + alpha * du[d];
            }
        }
        self.apply_ties();
        self.assemble(dt, pool)?;
        let rel = self.residual(f_ext, rhs);
        Ok((rel, rhs.iter().zip(du).map(|(r, d)| r * d).sum()))
    }

    /// Step length along the Newton direction `du` (residual `r0`, relative `rel0` at the start)
    /// for a model without external points; returns the new relative residual.
    ///
    /// The step problems of our laws derive from an incremental energy Π (elastic and
    /// viscoelastic bulk, contact penalty, cohesive tractions g(λ)·u_i/λ with δ_n = δ_t), whose
    /// slope along the step is −R(α)·du. Contact switches and fully damaged interfaces make Π
    /// only piecewise smooth: a full Newton step then overshoots the kink, and backtracking on
    /// |R| stalls at tiny steps (measured: an RVE crack closing in compression crept from 1e-5
    /// to 5e-6 over 16 iterations). So the step is chosen where the slope vanishes — Crisfield's
    /// line search (Non-linear Finite Element Analysis of Solids and Structures, vol. 1, §9.3):
    /// accept when |R(α)·du| ≤ [`LINE_SEARCH_SLOPE`]·R(0)·du, otherwise Illinois regula falsi on
    /// the slope within [0, 1]. Where R(0)·du ≤ 0 (an indefinite, softening tangent) the slope
    /// says nothing and the step is halved while |R| does not decrease.
    fn line_search(&mut self, du: &[f64], r0: &[f64], rel0: f64, dt: f64, f_ext: &[f64], rhs: &mut [f64]) -> Result<f64, SolverError> {
        let u0 = self.u.clone();
        let g0: f64 = r0.iter().zip(du).map(|(r, d)| r * d).sum();
        let (rel1, g1) = self.try_step(&u0, du, 1.0, dt, f_ext, rhs, &mut None)?;
        if g0 > 0.0 && g0.is_finite() && rel1.is_finite() {
            if g1 >= -LINE_SEARCH_SLOPE * g0 {
                return Ok(rel1);
            }
            let (mut lo, mut hi) = ((0.0, g0), (1.0, g1));
            let mut rel = rel1;
            for _ in 0..LINE_SEARCH_SECANTS {
                let a = hi.0 - hi.1 * (hi.0 - lo.0) / (hi.1 - lo.1);
                let (r, g) = self.try_step(&u0, du, a, dt, f_ext, rhs, &mut None)?;
                rel = r;
                if g.abs() <= LINE_SEARCH_SLOPE * g0 || !r.is_finite() {
                    break;
                }
                if g < 0.0 {
                    hi = (a, g);
                    lo.1 *= 0.5;
                } else {
                    lo = (a, g);
                    hi.1 *= 0.5;
                }
            }
            return Ok(rel);
        }
        let (mut alpha, mut rel) = (1.0, rel1);
        for _ in 0..LINE_SEARCH_HALVINGS {
            if rel.is_finite() && rel < rel0 {
                break;
            }
            alpha *= 0.5;
            rel = self.try_step(&u0, du, alpha, dt, f_ext, rhs, &mut None)?.0;
        }
        Ok(rel)
    }

    /// Evaluates every active cell at the current `u`: internal forces, tangent values and cell
    /// outputs. Element kernels run in parallel blocks; the scatter is sequential in cell order,
    /// so results do not depend on the thread count.
    pub fn assemble(&mut self, dt: f64, pool: &mut Option<&mut dyn PointPool>) -> Result<(), SolverError> {
        self.assemble_parts(dt, pool, true)
    }

    /// [`Model::assemble`], with the tangent matrix only if `matrix` (otherwise only its
    /// diagonal, which the residual's force floor needs): a Newton iteration that reuses the
    /// previous factors needs only the residual of its start, and scattering the element
    /// matrices is about a quarter of an RVE assembly (measured with `perf`).
    fn assemble_parts(&mut self, dt: f64, pool: &mut Option<&mut dyn PointPool>, matrix: bool) -> Result<(), SolverError> {
        let mut external = vec![BulkResponse { stress: Stress::zeros(), szz: 0.0, tangent: Default::default() }; self.num_external];
        if self.num_external > 0 {
            let strains: Vec<Strain> = (0..self.mesh.num_cells())
                .filter_map(|c| match (self.roles[c], self.geometry[c]) {
                    (CellRole::External(p), Geometry::Tri(g)) => Some((p, g.strain(&self.element_u3(c)))),
                    _ => None,
                })
                .fold(vec![Strain::zeros(); self.num_external], |mut v, (p, e)| {
                    v[p] = e;
                    v
                });
            let pool = pool.as_deref_mut().ok_or(PoolError::Missing)?;
            pool.evaluate(&strains, dt, &mut external)?;
        }
        if matrix {
            self.values.fill(0.0);
            if let Some(t) = self.tie_modes.as_mut() {
                t.k_g.iter_mut().chain(t.kt_g.iter_mut()).for_each(|v| v.fill(0.0));
            }
        } else {
            self.pattern.zero_diagonal(&mut self.values);
        }
        self.f_int.fill(0.0);
        let ncells = self.mesh.num_cells();
        let (kbuf, fbuf) = (&mut self.kernel_matrices, &mut self.kernel_forces);
        let (committed, mut trial, hist_offsets) = self.history.trial_chunks();
        let ctx = KernelContext {
            mesh: &self.mesh,
            u: &self.u,
            plane: self.plane,
            thickness: self.thickness,
            bulk: &self.bulk_laws,
            cohesive: &self.cohesive_laws,
            integration: self.integration,
            regularization: &self.cohesive_regularization,
            external: &external,
            dt,
        };
        for start in (0..ncells).step_by(BLOCK) {
            let end = (start + BLOCK).min(ncells);
            let block_trial = &mut trial[start..end];
            kbuf.par_chunks_mut(64)
                .zip(fbuf.par_chunks_mut(8))
                .zip(block_trial.par_iter_mut())
                .zip(self.outputs[start..end].par_iter_mut())
                .enumerate()
                .with_min_len(KERNEL_MIN_CELLS)
                .for_each(|(i, (((k, f), tr), out))| {
                    let c = start + i;
                    if self.active[c] {
                        let comm = &committed[hist_offsets[c]..hist_offsets[c + 1]];
                        ctx.kernel(c, self.roles[c], &self.geometry[c], comm, tr, k, f, out);
                    }
                });
            for c in start..end {
                if !self.active[c] {
                    continue;
                }
                let i = c - start;
                let nodes = self.mesh.cells[c].nodes();
                let nd = 2 * nodes.len();
                scatter_vector(&mut self.f_int, nodes, &fbuf[8 * i..8 * i + nd]);
                let k_e = &kbuf[64 * i..64 * i + nd * nd];
                if !matrix {
                    self.pattern.scatter_diagonal(&mut self.values, c, k_e);
                    continue;
                }
                scatter_matrix(&mut self.values, self.pattern.cell_slots(c), k_e);
                if let Some(t) = self.tie_modes.as_mut() {
                    t.accumulate(nodes, k_e);
                }
            }
        }
        self.tangent_fresh = matrix;
        Ok(())
    }

    fn element_u3(&self, c: usize) -> [f64; 6] {
        let n = self.mesh.cells[c].nodes();
        std::array::from_fn(|k| self.u[dof(n[k / 2], k % 2)])
    }

    /// Condenses the tangent of the converged state onto `modes` (full DOF vectors that are
    /// non-zero only on prescribed DOFs): returns `M_jk = g_jᵀ K v_k` with `v_k = g_k + x_k`,
    /// `K_ff x_k = −K_fp g_k`: the derivative of the reactions projected on the modes, and the
    /// free-DOF responses `x_k` themselves (an RVE's predictor for its next solve).
    /// The couplings `K g` use the tangent of the converged state; the solves reuse the factors
    /// of the last Newton iterate when the step did iterate (docs/method.md §6: their difference is of
    /// the order of the last, quadratically small, Newton correction), and factorize the
    /// converged tangent otherwise.
    pub fn condense(&mut self, modes: &[Vec<f64>]) -> Result<Condensation, SolverError> {
        if !self.tangent_fresh {
            return Err(SolverError::Singular("condensation needs the tangent of the converged state".into()));
        }
        let n = self.num_dofs();
        let m = modes.len();
        if self.mean.is_some() {
            return self.condense_mean_strain(modes);
        }
        let (y, z) = match &self.tie_modes {
            Some(t) if !self.ties.is_empty() => {
                if t.modes.as_slice() != modes {
                    return Err(SolverError::Singular("a tied model condenses only on the modes given to set_condensation_modes".into()));
                }
                (t.k_g.clone(), t.kt_g.clone())
            }
            _ if !self.ties.is_empty() => return Err(SolverError::Singular("a tied model needs set_condensation_modes before condensing".into())),
            _ => {
                let mut y = vec![vec![0.0; n]; m];
                let mut z = vec![vec![0.0; n]; m];
                for k in 0..m {
                    self.pattern.multiply(&self.values, &modes[k], &mut y[k]);
                    self.pattern.multiply_transpose(&self.values, &modes[k], &mut z[k]);
                }
                (y, z)
            }
        };
        // Onto the reduced DOFs: a slave's rows act on its master.
        let reduce = |v: &[f64]| -> Vec<f64> {
            let mut r = v.to_vec();
            for &(slave, master) in &self.ties {
                for comp in 0..2 {
                    r[dof(master, comp)] += v[dof(slave, comp)];
                }
            }
            r
        };
        let (y_red, z_red): (Vec<Vec<f64>>, Vec<Vec<f64>>) = (y.iter().map(|v| reduce(v)).collect(), z.iter().map(|v| reduce(v)).collect());
        if !self.factor_fresh {
            self.factorize_tangent()?;
        }
        let mut matrix = vec![vec![0.0; m]; m];
        let mut response: Vec<Vec<f64>> = y_red.iter().map(|y| (0..n).map(|d| if self.constraints.is_fixed(d) { 0.0 } else { -y[d] }).collect()).collect();
        self.solver.solve_all_in_place(&mut response)?;
        for (k, x) in response.iter_mut().enumerate() {
            for j in 0..m {
                let direct: f64 = modes[j].iter().zip(&y[k]).map(|(a, b)| a * b).sum();
                let coupled: f64 = (0..n).filter(|&d| !self.constraints.is_fixed(d)).map(|d| x[d] * z_red[j][d]).sum();
                matrix[j][k] = direct + coupled;
            }
            for &(slave, _) in &self.ties {
                x[dof(slave, 0)] = 0.0;
                x[dof(slave, 1)] = 0.0;
            }
        }
        Ok(Condensation { matrix, response })
    }

    /// [`Model::condense`] under the average-strain constraint ([`MeanStrain::condense`]).
    fn condense_mean_strain(&mut self, modes: &[Vec<f64>]) -> Result<Condensation, SolverError> {
        if !self.ties.is_empty() || modes.len() != 3 {
            return Err(SolverError::Singular("the average-strain constraint condenses untied models onto the three strain modes".into()));
        }
        let k_g: Vec<Vec<f64>> = modes
            .iter()
            .map(|g| {
                let mut y = vec![0.0; self.num_dofs()];
                self.pattern.multiply(&self.values, g, &mut y);
                y
            })
            .collect();
        if !self.factor_fresh {
            self.factorize_tangent()?;
        }
        let mean = self.mean.as_ref().ok_or_else(|| SolverError::Singular("no average-strain constraint".into()))?;
        mean.condense(modes, &k_g, &mut self.solver, &self.constraints)
    }

    /// Numeric factorization of the assembled tangent with its Dirichlet rows applied.
    fn factorize_tangent(&mut self) -> Result<(), SolverError> {
        self.pattern.apply_dirichlet(&mut self.values, &self.constraints);
        self.tangent_fresh = false;
        self.counts.factorizations += 1;
        if self.reuse_factors {
            self.factored = None;
        }
        self.solver.factorize(&self.values)?;
        if let Some(m) = self.mean.as_mut() {
            m.factorized(&mut self.solver, &self.constraints)?;
        }
        if self.reuse_factors {
            self.factored = Some(self.values.clone());
        }
        self.factor_fresh = true;
        Ok(())
    }

    /// Lets the first iteration of a Newton solve that asks for it ([`Model::solve_trial`]) reuse
    /// the factors the solver holds from the previous solve (modified Newton) instead of
    /// factorizing the start's tangent. An RVE's steps are small changes of a converged state,
    /// whose last factors are a good iteration matrix: measured on the main job's cell, the
    /// first iteration then takes the predicted start's residual from 0.03–0.13 to 1e-4–3e-4,
    /// and the one full iteration after it to 1e-10, so a step costs one factorization instead
    /// of two (BENCHMARKS.md, `bench_rve`).
    /// Any iteration matrix leaves the converged state what it is (the residual decides), and
    /// where the old factors do not lower the residual tenfold ([`REUSE_CONTRACTION`]) the
    /// iteration is undone. The matrix
    /// that was factored is kept ([`Model::factored_tangent`]) so that a saved state can carry
    /// it: without it a restarted or moved RVE would take another first iteration and its
    /// results would differ in the last bits.
    pub fn set_reuse_factors(&mut self, on: bool) {
        self.reuse_factors = on;
        if !on {
            self.factored = None;
        }
    }

    /// The matrix (Dirichlet rows applied) of the factorization held, when factor reuse is on.
    pub fn factored_tangent(&self) -> Option<&[f64]> {
        self.factored.as_deref()
    }

    /// Factors `values` (a matrix saved from [`Model::factored_tangent`] of this model) into the
    /// solver, as the next Newton solve's first iteration matrix. Not counted as solve work: it
    /// rebuilds what a saved state had. `false` (nothing changed) if the length does not fit.
    pub fn restore_factored_tangent(&mut self, values: &[f64]) -> Result<bool, SolverError> {
        if values.len() != self.values.len() {
            return Ok(false);
        }
        self.solver.factorize(values)?;
        if let Some(m) = self.mean.as_mut() {
            m.factorized(&mut self.solver, &self.constraints)?;
        }
        self.factored = self.reuse_factors.then(|| values.to_vec());
        self.factor_fresh = false;
        Ok(true)
    }

    /// Newton iterations and factorizations done so far (monotonic).
    pub fn solve_counts(&self) -> SolveCounts {
        self.counts
    }

    /// True once the linear solver has switched to LU for good ([`LinearSolver::uses_lu`]).
    pub fn solver_uses_lu(&self) -> bool {
        self.solver.uses_lu()
    }

    /// Restores the LU/Cholesky choice of a saved state ([`LinearSolver::set_use_lu`]).
    pub fn set_solver_lu(&mut self, lu: bool) {
        self.solver.set_use_lu(lu);
    }

    /// Wall time of one numeric factorization of the current tangent plus one solve, the
    /// unit in which the cost of an RVE step is stated (benchmarks): assembles at the current
    /// state first (not timed), leaves `u` and the history untouched, counts the factorization,
    /// and puts back the factors held before (not timed), so the next solve's first iteration
    /// is the one it would have been without the measurement.
    pub fn time_factorization_and_solve(&mut self, dt: f64) -> Result<std::time::Duration, SolverError> {
        let held = self.factored.clone();
        self.assemble(dt, &mut None)?;
        let mut rhs = vec![0.0; self.num_dofs()];
        self.residual(&self.f_ext_target.clone(), &mut rhs);
        let start = std::time::Instant::now();
        self.factorize_tangent()?;
        self.solver.solve_in_place(&mut rhs)?;
        let elapsed = start.elapsed();
        if let Some(values) = held {
            self.restore_factored_tangent(&values)?;
        }
        Ok(elapsed)
    }

    /// Relative residual at every iteration of the last Newton solve, the start included.
    pub fn newton_residuals(&self) -> &[f64] {
        &self.newton_residuals
    }

    /// Committed history values (for checkpoints).
    pub fn history(&self) -> &HistoryStore {
        &self.history
    }

    /// Mutable history (for checkpoints and RVE snapshots).
    pub fn history_mut(&mut self) -> &mut HistoryStore {
        &mut self.history
    }

    /// Committed displacements.
    pub fn committed_u(&self) -> &[f64] {
        &self.u_committed
    }

    /// Overwrites the committed state (checkpoint restore, RVE snapshot restore).
    pub fn restore_state(&mut self, u: &[f64], history: &[f64], time: f64) -> bool {
        if u.len() != self.u.len() || !self.history.restore(history) {
            return false;
        }
        self.u.copy_from_slice(u);
        self.u_committed.copy_from_slice(u);
        self.time = time;
        self.factor_fresh = false;
        true
    }

    /// Restores a trial state saved from `u`, the trial history, the cell outputs and the
    /// internal forces (used after probe loadings). The tangent must be reassembled before use.
    pub fn restore_trial(&mut self, u: &[f64], history_trial: &[f64], outputs: &[CellOutput], f_int: &[f64]) {
        self.u.copy_from_slice(u);
        self.history.set_trial(history_trial);
        self.outputs.copy_from_slice(outputs);
        self.f_int.copy_from_slice(f_int);
        self.tangent_fresh = false;
        self.factor_fresh = false;
    }

    /// Sets the free DOFs of the current displacement (the Newton start of the next
    /// [`Model::advance`]); prescribed DOFs are left to `advance`.
    pub fn set_initial_guess(&mut self, u: &[f64]) {
        for (d, v) in u.iter().enumerate() {
            if !self.constraints.is_fixed(d) {
                self.u[d] = *v;
            }
        }
    }

    /// Everything a restart needs: committed displacements and history, element status,
    /// prescribed-DOF mask and targets, committed external forces, time.
    pub fn save_state(&self) -> ModelState {
        ModelState {
            u: self.u_committed.clone(),
            history: self.history.committed_values().to_vec(),
            active: self.active.clone(),
            fixed: self.constraints.mask().to_vec(),
            target: self.target.clone(),
            f_ext: self.f_ext_committed.clone(),
            time: self.time,
        }
    }

    /// Restores a [`ModelState`]; `false` (and nothing changed) if it belongs to another model.
    pub fn restore_saved_state(&mut self, s: &ModelState) -> bool {
        let n = self.num_dofs();
        if s.u.len() != n
            || s.target.len() != n
            || s.f_ext.len() != n
            || s.fixed.len() != n
            || s.active.len() != self.active.len()
            || s.history.len() != self.history.committed_values().len()
        {
            return false;
        }
        self.restore_state(&s.u, &s.history, s.time);
        self.active.copy_from_slice(&s.active);
        for (d, &f) in s.fixed.iter().enumerate() {
            if f {
                self.constraints.fix(d);
            } else {
                self.constraints.release(d);
            }
        }
        self.target.copy_from_slice(&s.target);
        self.f_ext_committed.copy_from_slice(&s.f_ext);
        self.f_ext_target.copy_from_slice(&s.f_ext);
        true
    }

    /// Internal work rate check helper: total stored/dissipated work is computed by callers.
    /// Sum of internal forces over `dofs` (a reaction).
    pub fn reaction(&self, dofs: &[usize]) -> f64 {
        dofs.iter().map(|&d| self.f_int[d]).sum()
    }
}

/// Primitives of the path-following controls (`simulation::arc_length`): the control owns
/// the load factor and the constraint, the model evaluates, factorizes and commits. Single-scale
/// models only (no external points).
impl Model {
    /// Evaluates every active cell at the current `u` and writes the free-DOF residual
    /// `f_ext − f_int` into `rhs`; returns its relative norm (as Newton measures it). The
    /// tangent of this state is then ready for [`Model::factorize_and_solve`].
    pub fn assemble_residual(&mut self, dt: f64, f_ext: &[f64], rhs: &mut [f64]) -> Result<f64, SolverError> {
        self.factor_fresh = false;
        self.assemble(dt, &mut None)?;
        Ok(self.residual(f_ext, rhs))
    }

    /// Factorizes the tangent of the last [`Model::assemble_residual`] and solves it in place for
    /// every right-hand side (entries at prescribed DOFs are zeroed first, so the solutions are
    /// zero there). One factorization, any number of back-substitutions.
    pub fn factorize_and_solve(&mut self, rhs: &mut [&mut [f64]]) -> Result<(), SolverError> {
        if !self.factor_fresh {
            if !self.tangent_fresh {
                return Err(SolverError::Singular("factorize_and_solve needs a fresh assembly".into()));
            }
            self.counts.newton_iterations += 1;
            self.factorize_tangent()?;
        }
        for r in rhs.iter_mut() {
            for (d, v) in r.iter_mut().enumerate() {
                if self.constraints.is_fixed(d) {
                    *v = 0.0;
                }
            }
            self.solver.solve_in_place(r)?;
            if r.iter().any(|v| !v.is_finite()) {
                return Err(SolverError::NonFinite("solution"));
            }
        }
        Ok(())
    }

    /// Discards the trial state: history and displacements back to the committed ones.
    pub fn revert_trial(&mut self) {
        self.revert_step(&mut None);
    }
}

impl TieModes {
    /// Adds one cell's `k_e g_e` and `k_eᵀ g_e` (`k_e` row-major over the cell's node DOFs).
    fn accumulate(&mut self, nodes: &[usize], k_e: &[f64]) {
        let nd = 2 * nodes.len();
        let gdof = |a: usize| dof(nodes[a / 2], a % 2);
        for ((g, kg), ktg) in self.modes.iter().zip(&mut self.k_g).zip(&mut self.kt_g) {
            if (0..nd).all(|a| g[gdof(a)] == 0.0) {
                continue;
            }
            for r in 0..nd {
                let (mut row, mut col) = (0.0, 0.0);
                for c in 0..nd {
                    row += k_e[r * nd + c] * g[gdof(c)];
                    col += k_e[c * nd + r] * g[gdof(c)];
                }
                kg[gdof(r)] += row;
                ktg[gdof(r)] += col;
            }
        }
    }
}

/// External forces at fraction `s` of the way from `start` to `end`.
fn forces_at(start: &[f64], end: &[f64], s: f64) -> Vec<f64> {
    start.iter().zip(end).map(|(a, b)| a + s * (b - a)).collect()
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Read-only data the element kernels need (shared across threads).
struct KernelContext<'a> {
    mesh: &'a Mesh,
    u: &'a [f64],
    plane: Plane,
    thickness: f64,
    bulk: &'a [BulkLaw],
    cohesive: &'a [CohesiveLaw],
    integration: CohesiveIntegration,
    regularization: &'a [f64],
    external: &'a [BulkResponse],
    dt: f64,
}

impl KernelContext<'_> {
    #[allow(clippy::too_many_arguments)]
    fn kernel(&self, c: usize, role: CellRole, geom: &Geometry, committed: &[f64], trial: &mut [f64], k: &mut [f64], f: &mut [f64], out: &mut CellOutput) {
        let nodes = self.mesh.cells[c].nodes();
        match (geom, role) {
            (Geometry::Tri(g), CellRole::Bulk(_) | CellRole::External(_)) => {
                let ue: [f64; 6] = std::array::from_fn(|i| self.u[dof(nodes[i / 2], i % 2)]);
                let strain = g.strain(&ue);
                let resp = match role {
                    CellRole::Bulk(l) => self.bulk[l].update(self.plane, &strain, self.dt, committed, trial),
                    CellRole::External(p) => self.external[p],
                    CellRole::Cohesive(_) => unreachable!("checked at construction"),
                };
                let (k36, f6): (&mut [f64; 36], &mut [f64; 6]) = ((&mut k[..36]).try_into().unwrap(), (&mut f[..6]).try_into().unwrap());
                g.kernel(self.thickness, &resp.stress, &resp.tangent, k36, f6);
                *out = CellOutput { strain, stress: resp.stress, szz: resp.szz, ..Default::default() };
            }
            (Geometry::Coh(g), CellRole::Cohesive(l)) => {
                let law = &self.cohesive[l];
                let ue: [f64; 8] = std::array::from_fn(|i| self.u[dof(nodes[i / 2], i % 2)]);
                let (k64, f8): (&mut [f64; 64], &mut [f64; 8]) = (k.try_into().unwrap(), f.try_into().unwrap());
                k64.fill(0.0);
                f8.fill(0.0);
                let hl = law.history_len();
                let weight = 0.5 * g.length * self.thickness;
                let mut o = CellOutput::default();
                for (p, w) in self.integration.points().into_iter().enumerate() {
                    let opening = g.opening(&ue, w);
                    let r = law.update(opening, self.dt, &committed[p * hl..(p + 1) * hl], &mut trial[p * hl..(p + 1) * hl]);
                    let mut tangent = r.tangent;
                    let reg = self.regularization[l];
                    for (i, row) in tangent.iter_mut().enumerate() {
                        if row[i].abs() < reg {
                            row[i] += reg;
                        }
                    }
                    g.add_point(w, weight, r.traction, &tangent, k64, f8);
                    o.damage = o.damage.max(r.damage);
                    for (i, (o_open, o_trac)) in o.opening.iter_mut().zip(o.traction.iter_mut()).enumerate() {
                        *o_open += 0.5 * opening[i];
                        *o_trac += 0.5 * r.traction[i];
                    }
                }
                *out = o;
            }
            _ => unreachable!("roles are checked against cell kinds at construction"),
        }
    }
}
