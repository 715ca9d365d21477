//! FE² coupling: the pool of RVEs attached to linked macro integration points, the two
//! coupling schemes, and the localization check that drives element elimination.
use crate::homogenize::{EvaluateCost, Linearization, Rve, RveDefinition, TangentMethod};
use crate::io::write_model_vtu;
use crate::material::BulkResponse;
use crate::model::{PointPool, SolveCounts};
use crate::solver::{NewtonSettings, PoolError, SavedPart};
use crate::voigt::{isotropic_from_moduli, isotropic_moduli, Strain, Tangent};
use rayon::prelude::*;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

/// How the macro and micro problems are coupled within a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coupling {
    /// Every global Newton iteration solves the RVEs and uses their stress and tangent;
    /// RVEs are committed only when the global step converges.
    Nested,
    /// The dissertation's scheme: the global step uses the previous step's C* (σ = σ_n +
    /// C*_n Δε); the RVEs are solved once with the converged global strains.
    Staggered,
}

/// The tangent the global model receives from a linked point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TangentForm {
    /// The RVE's homogenized C* as it is (anisotropic, eq. 3.100).
    #[default]
    Anisotropic,
    /// Its two-parameter isotropic fit (eqs. 4.9–4.15, `tangent = "isotropic"`): bulk and shear
    /// modulus from the RVE's response to the three strain modes ([`isotropic_moduli`]). The
    /// printed eq. 4.10 divides one increment's components, which is undefined when a component
    /// of the step's strain increment is zero (step 0, a point at rest) and depends on the
    /// loading direction; the modes give the unique projection, equal to eqs. 4.10–4.11 when
    /// the response is isotropic. Only the global model gets the fit: under nested coupling it
    /// is the Newton matrix (the RVE's σ̄ is exact, so the converged solution does not change,
    /// only the iterations); under staggered coupling it also makes the stress increment
    /// σ_n + C_iso Δε (eq. 4.9). `tangents.csv` and the bifurcation check keep the anisotropic
    /// C*: the fit discards the directional softening of a crack that the acoustic tensor
    /// detects (a single crack halves C11 but never drives μ* or k* to zero).
    Isotropic,
}

impl TangentForm {
    /// What the global model gets for an RVE tangent `c`.
    pub fn deliver(self, c: &Tangent) -> Tangent {
        match self {
            TangentForm::Anisotropic => *c,
            TangentForm::Isotropic => {
                let (k, mu) = isotropic_moduli(c);
                isotropic_from_moduli(k, mu)
            }
        }
    }
}

/// What the run driver needs to know of a linked point after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointInfo {
    /// Index of the macro cell.
    pub cell: usize,
    /// Label of the macro cell.
    pub label: u64,
    /// True once the point has localized.
    pub localized: bool,
    /// Response of the last committed step.
    pub committed: BulkResponse,
    /// Tangent of the virgin RVE.
    pub initial_tangent: Tangent,
}

/// Committed state of one linked point (checkpoints, transfer between MPI ranks).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PointState {
    pub u: Vec<f64>,
    pub history: Vec<f64>,
    pub time: f64,
    pub strain: Strain,
    pub committed: BulkResponse,
    pub localized: bool,
    /// The RVE's predictor at the committed state (bit-identical restarts).
    pub linearization: Option<Linearization>,
    /// The RVE solver has switched to LU for good; a fresh one would try Cholesky first and
    /// factor a symmetric tangent differently.
    pub lu: bool,
    /// The matrix of the factors the RVE holds, which its next solve's first iteration reuses
    /// ([`crate::model::Model::set_reuse_factors`]); `None` before its first factorization.
    pub factored: Option<Vec<f64>>,
}

/// A pool of linked points as the run driver uses it: the in-process [`RvePool`], or a pool
/// spread over MPI ranks. Point `i` is the model's external point `i`.
pub trait LinkedPool: PointPool {
    /// State summary of every point, in pool order.
    fn infos(&self) -> Vec<PointInfo>;
    /// Stops solving point `i` (its macro cell is eliminated).
    fn mark_localized(&mut self, i: usize);
    /// Writes the committed RVE of point `i` as VTU.
    fn write_rve_vtu(&mut self, i: usize, path: &Path) -> Result<(), PoolError>;
    /// Committed states of all points, in pool order.
    fn save_states(&mut self) -> Result<Vec<PointState>, PoolError>;
    /// Restores states saved by [`LinkedPool::save_states`].
    fn restore_states(&mut self, states: &[PointState]) -> Result<(), PoolError>;
    /// Summed cost of the RVE evaluations so far, all points (`None`: the pool cannot tell).
    fn rve_cost(&self) -> Option<RveCost> {
        None
    }
    /// How the points were spread over processes (`None`: an in-process pool).
    fn distribution(&self) -> Option<Distribution> {
        None
    }
}

/// How a pool spread over processes shared the RVE work (`summary.json` → `timing.mpi`), since
/// the pool was built (a resumed run counts from its restart).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Distribution {
    pub ranks: usize,
    /// Commits between balance checks (0: never rebalanced).
    pub rebalance_every: usize,
    /// Balance checks that moved points, and the points moved in all.
    pub rebalances: usize,
    pub moved_points: usize,
    /// RVE factorizations and RVE thread seconds (solve + tangent + failed) by rank, rank 0 first.
    pub factorizations_by_rank: Vec<usize>,
    pub thread_seconds_by_rank: Vec<f64>,
    /// Over the evaluate and commit rounds, each of which waits for its busiest rank: the summed
    /// busiest rank's work over the summed mean rank's, in factorizations and in thread seconds
    /// (1: every round perfectly balanced).
    pub rounds_busiest_over_mean: [f64; 2],
}

/// Cost of the RVE evaluations of a pool: [`Rve::last_cost`] summed over every evaluation of
/// every point. Points run in parallel, so the times are thread time (what one thread would
/// spend) and exceed the wall time of the pool calls on several threads; the counts are the
/// machine-independent measure.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RveCost {
    /// Nonlinear RVE solves at the macro strains.
    pub solve: Duration,
    /// Homogenized tangents (condensation or probing).
    pub tangent: Duration,
    /// Number of successful RVE evaluations summed in `solve` and `tangent`.
    pub evaluations: usize,
    /// Evaluations that failed (Newton gave up after its cut-backs), whole call.
    pub failed: Duration,
    /// RVE Newton iterations and factorizations of all evaluations, failed ones included.
    pub counts: SolveCounts,
}

/// What one point's evaluation cost, successful or failed.
enum PointCost {
    Skipped,
    Done(EvaluateCost),
    Failed(EvaluateCost),
}

impl RveCost {
    /// The cost accrued since `earlier` (a snapshot of the same pool).
    pub fn since(&self, earlier: &RveCost) -> RveCost {
        RveCost {
            solve: self.solve.saturating_sub(earlier.solve),
            tangent: self.tangent.saturating_sub(earlier.tangent),
            evaluations: self.evaluations.saturating_sub(earlier.evaluations),
            failed: self.failed.saturating_sub(earlier.failed),
            counts: self.counts - earlier.counts,
        }
    }

    fn add_point(&mut self, c: PointCost) {
        match c {
            PointCost::Skipped => {}
            PointCost::Done(t) => {
                self.solve += t.solve;
                self.tangent += t.tangent;
                self.evaluations += 1;
                self.counts = self.counts + t.counts;
            }
            PointCost::Failed(t) => {
                self.failed += t.solve;
                self.counts = self.counts + t.counts;
            }
        }
    }
}

/// The cost of two pools together (MPI: rank 0's and the other ranks').
impl std::ops::Add for RveCost {
    type Output = RveCost;
    fn add(self, o: RveCost) -> RveCost {
        RveCost {
            solve: self.solve + o.solve,
            tangent: self.tangent + o.tangent,
            evaluations: self.evaluations + o.evaluations,
            failed: self.failed + o.failed,
            counts: self.counts + o.counts,
        }
    }
}

/// One linked macro point: the macro cell it belongs to and its RVE.
pub struct LinkedPoint {
    /// Index of the macro cell.
    pub cell: usize,
    /// Label of the macro cell (for messages and outputs).
    pub label: u64,
    /// The RVE.
    pub rve: Rve,
    /// Tangent of the virgin RVE (reference for the localization ratio).
    pub initial_tangent: Tangent,
    /// Response of the last committed step.
    pub committed: BulkResponse,
    trial_strain: Strain,
    /// True once the point has localized (its cell is eliminated).
    pub localized: bool,
    /// RVE Newton iterations and factorizations of this point's evaluations so far, failed
    /// ones included (the MPI pool assigns points to ranks by them).
    pub counts: SolveCounts,
}

impl LinkedPoint {
    /// A point taking over a state saved by [`LinkedPoint::state`] elsewhere (a point moving to
    /// another MPI rank): a fresh RVE of `def` with the pool's settings, restored to `state`.
    /// Its counts start at zero.
    pub fn from_state(
        cell: usize,
        label: u64,
        def: &RveDefinition,
        method: TangentMethod,
        settings: NewtonSettings,
        initial_tangent: Tangent,
        state: &PointState,
    ) -> Result<LinkedPoint, PoolError> {
        let mut rve = def.instantiate();
        rve.set_tangent_method(method);
        rve.set_newton(settings);
        let mut p =
            LinkedPoint { cell, label, rve, initial_tangent, committed: state.committed, trial_strain: state.strain, localized: state.localized, counts: SolveCounts::default() };
        p.restore(state)?;
        Ok(p)
    }

    /// The committed state (checkpoints, moving the point to another MPI rank).
    pub fn state(&self) -> PointState {
        let (u, history, time, strain) = self.rve.committed_state();
        PointState {
            u,
            history,
            time,
            strain,
            committed: self.committed,
            localized: self.localized,
            linearization: self.rve.committed_linearization().cloned(),
            lu: self.rve.model().solver_uses_lu(),
            factored: self.rve.factored_tangent().map(<[f64]>::to_vec),
        }
    }

    /// Restores a state saved by [`LinkedPoint::state`].
    fn restore(&mut self, s: &PointState) -> Result<(), PoolError> {
        if !self.rve.restore_committed_state(&s.u, &s.history, s.time, s.strain) || !self.rve.restore_committed_linearization(s.linearization.clone()) {
            return Err(PoolError::State { element: self.label, part: SavedPart::Fields });
        }
        self.rve.set_solver_lu(s.lu);
        if let Some(values) = &s.factored {
            let fits = self.rve.restore_factored_tangent(values).map_err(|e| PoolError::Rve { element: self.label, source: e })?;
            if !fits {
                return Err(PoolError::State { element: self.label, part: SavedPart::Factors });
            }
        }
        self.committed = s.committed;
        self.localized = s.localized;
        self.trial_strain = s.strain;
        Ok(())
    }
}

/// The RVE pool: all linked points of a macro model, solved in parallel with rayon. Each point
/// is independent and reductions happen in point order, so results do not depend on the
/// number of threads.
pub struct RvePool {
    points: Vec<LinkedPoint>,
    coupling: Coupling,
    form: TangentForm,
    trial_dt: f64,
    cost: RveCost,
}

impl RvePool {
    /// One RVE per `(cell, label, definition)`; each starts virgin and its initial tangent is
    /// evaluated at zero strain with time step `dt0` (viscoelastic RVEs depend on it).
    pub fn new(links: Vec<(usize, u64, Arc<RveDefinition>)>, coupling: Coupling, method: TangentMethod, settings: NewtonSettings, dt0: f64) -> Result<RvePool, PoolError> {
        let points = links
            .into_par_iter()
            .map(|(cell, label, def)| {
                let mut rve = def.instantiate();
                rve.set_tangent_method(method);
                rve.set_newton(settings);
                let r = rve.linearize_at_rest(dt0).map_err(|source| PoolError::Rve { element: label, source })?;
                Ok(LinkedPoint {
                    cell,
                    label,
                    rve,
                    initial_tangent: r.tangent,
                    committed: BulkResponse { stress: r.stress, szz: r.szz, tangent: r.tangent },
                    trial_strain: Strain::zeros(),
                    localized: false,
                    counts: SolveCounts::default(),
                })
            })
            .collect::<Result<Vec<_>, PoolError>>()?;
        Ok(RvePool { points, coupling, form: TangentForm::Anisotropic, trial_dt: 0.0, cost: RveCost::default() })
    }

    /// The pool delivering `form` of its RVE tangents to the global model.
    pub fn with_tangent_form(mut self, form: TangentForm) -> RvePool {
        self.form = form;
        self
    }

    /// The linked points, in pool order (the order of the model's external points).
    pub fn points(&self) -> &[LinkedPoint] {
        &self.points
    }

    /// Mutable access (checkpoint restore).
    pub fn points_mut(&mut self) -> &mut [LinkedPoint] {
        &mut self.points
    }

    /// Replaces the points by `points` and returns the old ones (an MPI rank giving points to
    /// and taking points from others); the pool's cost totals stay.
    pub fn replace_points(&mut self, points: Vec<LinkedPoint>) -> Vec<LinkedPoint> {
        std::mem::replace(&mut self.points, points)
    }

    /// Coupling scheme.
    pub fn coupling(&self) -> Coupling {
        self.coupling
    }

    /// Evaluates every live point; the cost of each evaluation is added to the pool's
    /// [`RveCost`] in point order after the parallel loop. An RVE that cannot converge is a
    /// solver failure of this global iteration (the global step is cut back, or the run ends
    /// `not_converged`), never a localization: only the bifurcation criterion on a converged
    /// tangent localizes a point. The first failing point (in point order) is reported.
    fn solve_all(&mut self, strains: &[Strain], dt: f64) -> Result<Vec<BulkResponse>, PoolError> {
        let results: Vec<(Result<BulkResponse, PoolError>, PointCost)> = self
            .points
            .par_iter_mut()
            .zip(strains.par_iter())
            // One task per point: costs differ by point (the damaging ones iterate more) and
            // cluster along the point order, so rayon's default chunks of several points left a
            // thread idle (157 % CPU on 2 threads in bench/scaling.sh before this).
            .with_max_len(1)
            .map(|(p, e)| {
                p.trial_strain = *e;
                if p.localized {
                    return (Ok(p.committed), PointCost::Skipped);
                }
                match p.rve.evaluate(e, dt) {
                    Ok(r) => (Ok(r), PointCost::Done(p.rve.last_cost())),
                    Err(source) => (Err(PoolError::Rve { element: p.label, source }), PointCost::Failed(p.rve.last_cost())),
                }
            })
            .collect();
        let mut responses = Vec::with_capacity(results.len());
        let mut first_error = None;
        for ((r, cost), p) in results.into_iter().zip(self.points.iter_mut()) {
            if let PointCost::Done(c) | PointCost::Failed(c) = &cost {
                p.counts = p.counts + c.counts;
            }
            self.cost.add_point(cost);
            match r {
                Ok(r) => responses.push(r),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        match first_error {
            Some(e) => Err(e),
            None => Ok(responses),
        }
    }
}

impl PointPool for RvePool {
    fn evaluate(&mut self, strains: &[Strain], dt: f64, out: &mut [BulkResponse]) -> Result<(), PoolError> {
        self.trial_dt = dt;
        match self.coupling {
            Coupling::Nested => {
                let responses = self.solve_all(strains, dt)?;
                for (o, r) in out.iter_mut().zip(responses) {
                    *o = BulkResponse { tangent: self.form.deliver(&r.tangent), ..r };
                }
            }
            Coupling::Staggered => {
                for ((p, e), o) in self.points.iter_mut().zip(strains).zip(out.iter_mut()) {
                    p.trial_strain = *e;
                    let de = e - p.rve.committed_strain();
                    let c = self.form.deliver(&p.committed.tangent);
                    *o = BulkResponse { stress: p.committed.stress + c * de, szz: p.committed.szz, tangent: c };
                }
            }
        }
        Ok(())
    }

    fn commit(&mut self) -> Result<(), PoolError> {
        if self.coupling == Coupling::Staggered {
            let strains: Vec<Strain> = self.points.iter().map(|p| p.trial_strain).collect();
            self.solve_all(&strains, self.trial_dt)?;
        }
        for p in self.points.iter_mut().filter(|p| !p.localized) {
            if let Some(r) = p.rve.last_response() {
                p.committed = r;
            }
            let e = p.trial_strain;
            p.rve.commit(&e);
        }
        Ok(())
    }

    fn revert(&mut self) {
        for p in self.points.iter_mut().filter(|p| !p.localized) {
            p.rve.revert();
        }
    }
}

impl LinkedPool for RvePool {
    fn infos(&self) -> Vec<PointInfo> {
        self.points.iter().map(|p| PointInfo { cell: p.cell, label: p.label, localized: p.localized, committed: p.committed, initial_tangent: p.initial_tangent }).collect()
    }

    fn mark_localized(&mut self, i: usize) {
        self.points[i].localized = true;
    }

    fn write_rve_vtu(&mut self, i: usize, path: &Path) -> Result<(), PoolError> {
        write_model_vtu(path, self.points[i].rve.model(), false).map_err(|source| PoolError::Output { element: self.points[i].label, source })
    }

    fn save_states(&mut self) -> Result<Vec<PointState>, PoolError> {
        Ok(self.points.iter().map(LinkedPoint::state).collect())
    }

    fn restore_states(&mut self, states: &[PointState]) -> Result<(), PoolError> {
        if states.len() != self.points.len() {
            return Err(PoolError::StateCount { saved: states.len(), linked: self.points.len() });
        }
        self.points.iter_mut().zip(states).try_for_each(|(p, s)| p.restore(s))
    }

    fn rve_cost(&self) -> Option<RveCost> {
        Some(self.cost)
    }
}
