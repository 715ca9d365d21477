//! The incremental run: time stepping with ramped boundary conditions (fixed or adaptive step
//! size) or arc-length control ([`arc_length`]), FE² localization and element elimination, stop
//! criteria and checkpoints. The loop reports what it computes to a [`RunOutput`] ([`output`]);
//! it knows no file names — [`ResultsDir`] writes the results directory (README, "Outputs of a
//! run").
pub mod arc_length;
pub mod output;
use crate::bifurcation::{det_q_curve, BifurcationError, LocalizationCheck};
use crate::checkpoint::{Checkpoint, CheckpointError, CheckpointPart};
use crate::dof::dof;
use crate::material::BulkResponse;
use crate::model::{Model, PointPool, StepInfo};
use crate::multiscale::{LinkedPool, PointInfo, RveCost};
use crate::solver::{NewtonSettings, PoolError, SolverError};
use crate::voigt::Strain;
pub use arc_length::{arc_length_obstacle, ArcLengthError, ArcLengthSettings, ArcNorm, LoadMeasure, RelativeDisplacement};
pub use output::{BifurcationRecord, CurvePoint, DetQCurve, Elimination, OutputCursor, ResultsDir, RunOutput, RveWork, StepWork, StoredCheckpoint, TangentRecord};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// A prescribed displacement component on a node set, ramped linearly from 0 at t = 0 to
/// `end_value` at the end time.
#[derive(Debug, Clone, PartialEq)]
pub struct Dirichlet {
    /// Node set name (for messages).
    pub set: String,
    /// Nodes (0-based).
    pub nodes: Vec<usize>,
    /// 0 = x, 1 = y.
    pub component: usize,
    /// Value at the end time.
    pub end_value: f64,
}

/// When to stop a run that eliminates elements.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StopCriteria {
    /// Stop when at least this many elements are eliminated in one step.
    pub after_simultaneous: Option<usize>,
    /// Stop when the elements eliminated in one step cover at least this fraction of the area
    /// of the two-way linked elements. Unlike an element count it means the same on every mesh
    /// of one specimen: the same crack advance removes four times as many elements on a mesh
    /// twice as fine (measured: 2 elements on the main job's mesh, 12 on one twice as fine).
    pub after_simultaneous_fraction: Option<f64>,
    /// Stop when, after the peak, |load| falls below this fraction of the peak.
    pub below_peak_fraction: Option<f64>,
}

/// How the load is applied.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Control {
    /// `[[bc]]` values and `[[load]]` forces ramp linearly with time (the default).
    #[default]
    Time,
    /// The `[[load]]` forces are a reference load scaled by the load factor of an arc-length
    /// constraint; `[[bc]]` entries are fixed supports (single scale, rate-independent laws).
    ArcLength(ArcLengthSettings),
}

/// Adaptive step size under time control: after a step that converged in at most
/// `easy_iterations` Newton iterations without cut-backs Δt grows by `grow`, after one that
/// needed more than `hard_iterations` or a cut-back it shrinks by `shrink`, always within
/// [`min_dt`, `max_dt`]; a step that fails after its cut-backs is retried from the last
/// converged state with Δt below the shortest sub-step those cut-backs tried (× `shrink`), while
/// Δt > `min_dt`. `steps` then bounds the number of steps. A resumed run restarts at
/// `initial_dt` (checkpoints do not carry the step size).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveSteps {
    /// Δt of the first step.
    pub initial_dt: f64,
    pub min_dt: f64,
    pub max_dt: f64,
    pub easy_iterations: usize,
    pub hard_iterations: usize,
    pub grow: f64,
    pub shrink: f64,
    /// After the peak, end the run (completed) when |load| < this fraction of the peak.
    pub stop_load_fraction: Option<f64>,
}

/// Run controls.
#[derive(Debug, Clone)]
pub struct RunSettings {
    pub end_time: f64,
    pub steps: usize,
    /// Time stepping (default) or arc length.
    pub control: Control,
    /// Adaptive time-step size (time control only; `None`: Δt = end_time/steps, halved on failure).
    pub adaptive: Option<AdaptiveSteps>,
    pub newton: NewtonSettings,
    pub localization: Option<LocalizationCheck>,
    pub stop: StopCriteria,
    /// The results directory that [`Simulation::run`] writes ([`ResultsDir`]);
    /// [`Simulation::run_with`] reports to its own [`RunOutput`] instead.
    pub out_dir: PathBuf,
    /// A global frame every this many steps (and at the last step, and at every step that
    /// eliminates elements).
    pub vtk_every: usize,
    /// Macro element labels whose RVEs are written as VTU and whose det Q(θ) curves are kept.
    pub watch: Vec<u64>,
    /// Take a checkpoint every this many steps.
    pub checkpoint_every: Option<usize>,
    /// Continue from the output's checkpoint (`checkpoint.bin` of the results directory).
    pub resume: bool,
    /// Hash of the inputs, stored in checkpoints so a foreign one is refused.
    pub config_hash: u64,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Completed,
    StoppedGlobalFailure,
    NotConverged,
}

impl Status {
    /// Spelling in `summary.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Completed => "completed",
            Status::StoppedGlobalFailure => "stopped_global_failure",
            Status::NotConverged => "not_converged",
        }
    }
}

/// What `summary.json` holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub status: Status,
    pub steps_completed: usize,
    pub peak_load: f64,
    pub eliminated: Vec<u64>,
    pub first_localization_step: Option<usize>,
    pub wall_seconds: f64,
    pub iterations: Vec<usize>,
    pub cutbacks: usize,
    pub dofs: usize,
    pub linked_points: usize,
    pub messages: Vec<String>,
    pub timing: RunTiming,
    /// How a distributed RVE pool shared its work (`None` in-process).
    pub distribution: Option<crate::multiscale::Distribution>,
}

impl Summary {
    /// The summary of a run that has not taken a step yet.
    pub(crate) fn starting(dofs: usize, linked_points: usize) -> Summary {
        Summary {
            status: Status::Completed,
            steps_completed: 0,
            peak_load: 0.0,
            eliminated: Vec::new(),
            first_localization_step: None,
            wall_seconds: 0.0,
            iterations: Vec::new(),
            cutbacks: 0,
            dofs,
            linked_points,
            messages: Vec::new(),
            timing: RunTiming::default(),
            distribution: None,
        }
    }
}

/// Where the wall time of a run went (`summary.json` → `"timing"`, seconds). The wall parts
/// (`global_solve`, `rve_pool`, `localization`, `vtu`, `csv`, `checkpoint`) are disjoint
/// intervals of the run, so their sum never exceeds `total`; the RVE sums are thread time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunTiming {
    /// Wall time of the run (= `wall_seconds`).
    pub total: f64,
    /// Global Newton outside the RVE pool: macro assembly, factorization and solve.
    pub global_solve: f64,
    /// Wall time inside the RVE pool's evaluate, commit and revert calls.
    pub rve_pool: f64,
    /// RVE nonlinear solves summed over points (thread time, all ranks; `None` without RVEs).
    pub rve_solve_summed: Option<f64>,
    /// RVE tangents summed over points (thread time, all ranks; `None` without RVEs).
    pub rve_tangent_summed: Option<f64>,
    /// Number of RVE evaluations in those sums.
    pub rve_evaluations: Option<usize>,
    /// RVE evaluations that failed (a point taken as failed), summed (thread time).
    pub rve_failed_summed: Option<f64>,
    /// RVE Newton iterations of the run, all points, failed evaluations included.
    pub rve_newton_iterations: Option<usize>,
    /// Numeric factorizations of RVE tangents of the run (Newton and condensation).
    pub rve_factorizations: Option<usize>,
    /// Bifurcation checks and elimination, without the RVE VTU written for eliminated points.
    pub localization: f64,
    /// Global and RVE frames (VTU/PVD files of a [`ResultsDir`]).
    pub vtu: f64,
    /// Ending each step at the output (a [`ResultsDir`] flushes its buffered CSV rows).
    pub csv: f64,
    /// Writing checkpoints.
    pub checkpoint: f64,
}

/// The pool handed to the global Newton, timed: every call's wall time is added to `wall`.
struct TimedPool<'a> {
    inner: &'a mut dyn PointPool,
    wall: &'a mut Duration,
}

impl PointPool for TimedPool<'_> {
    fn evaluate(&mut self, strains: &[Strain], dt: f64, out: &mut [BulkResponse]) -> Result<(), PoolError> {
        let t = Instant::now();
        let r = self.inner.evaluate(strains, dt, out);
        *self.wall += t.elapsed();
        r
    }

    fn commit(&mut self) -> Result<(), PoolError> {
        let t = Instant::now();
        let r = self.inner.commit();
        *self.wall += t.elapsed();
        r
    }

    fn revert(&mut self) {
        let t = Instant::now();
        self.inner.revert();
        *self.wall += t.elapsed();
    }
}

/// Wall-time accumulators of one run (see [`RunTiming`]).
#[derive(Default)]
struct Clocks {
    advance: Duration,
    rve_pool: Duration,
    localization: Duration,
    vtu: Duration,
    csv: Duration,
    checkpoint: Duration,
}

impl Clocks {
    /// The run's [`RunTiming`]: the global solve is the time in `Model::advance` less the pool
    /// calls inside it; the RVE sums are the pool's cost accrued since `before`.
    fn timing(&self, total: f64, before: Option<RveCost>, after: Option<RveCost>) -> RunTiming {
        let cost = after.map(|a| a.since(&before.unwrap_or_default()));
        RunTiming {
            total,
            global_solve: self.advance.saturating_sub(self.rve_pool).as_secs_f64(),
            rve_pool: self.rve_pool.as_secs_f64(),
            rve_solve_summed: cost.map(|c| c.solve.as_secs_f64()),
            rve_tangent_summed: cost.map(|c| c.tangent.as_secs_f64()),
            rve_evaluations: cost.map(|c| c.evaluations),
            rve_failed_summed: cost.map(|c| c.failed.as_secs_f64()),
            rve_newton_iterations: cost.map(|c| c.counts.newton_iterations),
            rve_factorizations: cost.map(|c| c.counts.factorizations),
            localization: self.localization.as_secs_f64(),
            vtu: self.vtu.as_secs_f64(),
            csv: self.csv.as_secs_f64(),
            checkpoint: self.checkpoint.as_secs_f64(),
        }
    }
}

/// Runs `f`, adding its wall time to `slot`.
fn timed<T>(slot: &mut Duration, f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let r = f();
    *slot += t.elapsed();
    r
}

/// Progress report after each step.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    pub step: usize,
    pub steps: usize,
    pub time: f64,
    pub info: StepInfo,
    pub load: f64,
    pub eliminated_total: usize,
    pub rves: usize,
}

/// Why a run could not be carried out. A step that does not converge is not an error: the run
/// ends with [`Status::NotConverged`] and its summary.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("cannot write {path}: {source}")]
    Io { path: String, source: std::io::Error },
    /// Writing a VTU or `.pvd` file, or reading the `.pvd` index back on resume.
    #[error("{0}")]
    Mesh(#[from] crate::mesh::MeshError),
    /// Time control needs at least one step over a positive, finite end time.
    #[error("steps = {steps}, time = {end_time}: expected steps ≥ 1 and a finite end time > 0")]
    InvalidSteps { steps: usize, end_time: f64 },
    /// The checkpoint does not record one length per CSV file of the results directory.
    #[error("{path}: the checkpoint's output cursor is damaged: it records {found} CSV file lengths, the results directory has {expected} CSV files")]
    CheckpointCursor { path: String, found: usize, expected: usize },
    #[error("{0}")]
    ArcLength(#[from] ArcLengthError),
    #[error("{0}")]
    Checkpoint(#[from] CheckpointError),
    /// A result was reported to a [`ResultsDir`] before its `start` or `resume` (a caller
    /// driving the output itself out of order).
    #[error("results directory: a record came before the run's start or resume")]
    OutputNotOpen,
    /// The RVE pool failed outside a solve (saving or restoring states, writing an RVE).
    #[error("{0}")]
    Pool(#[from] PoolError),
    /// The bifurcation check of a linked point could not be evaluated (a non-finite tangent, or
    /// an initial tangent that is not strongly elliptic): skipping it would leave a point that
    /// can never be eliminated, so the run ends.
    #[error("step {step}: bifurcation check of element {element} failed: {source}")]
    Bifurcation { step: usize, element: u64, source: BifurcationError },
}

/// A configured run.
pub struct Simulation {
    pub model: Model,
    pub pool: Option<Box<dyn LinkedPool>>,
    pub dirichlet: Vec<Dirichlet>,
    /// External nodal forces at the end time (full DOF vector); under arc length, the reference
    /// load that the load factor scales.
    pub forces_end: Vec<f64>,
    /// The first `[[load]]` node set and its direction: where an arc-length run reads its
    /// load–displacement curve.
    pub load_measure: Option<LoadMeasure>,
    pub settings: RunSettings,
}

/// What a user can do about a step that failed after its cut-backs, with the relative residuals
/// of its last global Newton attempt (the start included).
fn not_converged_hint(residuals: &[f64], adaptive: bool) -> String {
    let history: Vec<String> = residuals.iter().map(|r| format!("{r:.2e}")).collect();
    let keys = if adaptive {
        "[time_step] min_dt (smaller), [solver] rve_max_cutbacks or rve_max_iterations"
    } else {
        "[time_step] adaptive = true (retries the step with a shorter Δt), [solver] max_cutbacks, rve_max_cutbacks or rve_max_iterations"
    };
    format!("last global Newton residuals [{}]; keys that may help: {keys} (README: When a run stops early)", history.join(", "))
}

/// The elements eliminated in one step: how many, and the fraction of the two-way linked area
/// they cover.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Eliminated {
    count: usize,
    area_fraction: f64,
}

/// Whether a time-controlled run ends after `step` (at committed time `time`), setting the status
/// and message: too many elements eliminated at once, the load below `[time_step]
/// stop_load_fraction` of the peak, the end time reached (adaptive steps), the load below
/// `stop.below_peak_fraction` of the peak after an elimination, or the step limit reached before
/// the end time (adaptive steps).
fn ends_after(s: &RunSettings, step: usize, load: f64, eliminated_now: &Eliminated, reached_end: bool, time: f64, summary: &mut Summary) -> bool {
    let count = eliminated_now.count;
    if let Some(k) = s.stop.after_simultaneous {
        if count >= k {
            summary.status = Status::StoppedGlobalFailure;
            summary.messages.push(format!("step {step}: {count} elements eliminated at once (limit {k})"));
            return true;
        }
    }
    if let Some(f) = s.stop.after_simultaneous_fraction {
        if count > 0 && eliminated_now.area_fraction >= f {
            summary.status = Status::StoppedGlobalFailure;
            summary.messages.push(format!("step {step}: {count} elements eliminated at once, {:.4} of the linked area (limit {f})", eliminated_now.area_fraction));
            return true;
        }
    }
    if let Some(fr) = s.adaptive.and_then(|a| a.stop_load_fraction) {
        if load.abs() < fr * summary.peak_load.abs() {
            summary.messages.push(format!("step {step}: load {load:.4e} below {fr} of the peak {:.4e} ([time_step] stop_load_fraction)", summary.peak_load));
            return true;
        }
    }
    if reached_end {
        return true;
    }
    if let Some(fr) = s.stop.below_peak_fraction {
        if summary.peak_load != 0.0 && load.abs() < fr * summary.peak_load.abs() && !summary.eliminated.is_empty() {
            summary.status = Status::StoppedGlobalFailure;
            summary.messages.push(format!("step {step}: load {load:.4e} below {fr} of the peak {:.4e}", summary.peak_load));
            return true;
        }
    }
    if step == s.steps && s.adaptive.is_some() {
        summary.status = Status::NotConverged;
        summary.messages.push(format!("step {step}: the step limit was reached at t = {time:.6}, before the end time {}", s.end_time));
        return true;
    }
    false
}

impl Simulation {
    /// The node set and component whose reactions form the load–displacement curve: the first
    /// non-zero prescribed displacement.
    fn load_bc(&self) -> Option<&Dirichlet> {
        self.dirichlet.iter().find(|d| d.end_value != 0.0)
    }

    /// Runs all steps into the results directory `settings.out_dir`, calling `progress` after
    /// each converged step.
    pub fn run(&mut self, progress: &mut dyn FnMut(&Progress)) -> Result<Summary, RunError> {
        let mut out = ResultsDir::new(&self.settings.out_dir);
        let result = self.run_with(&mut out, progress);
        if let Err(e) = &result {
            // A run that ends on an error (a full disk, a failed bifurcation check) says so in
            // summary.json instead of leaving "running" there.
            out.failed(e);
        }
        result
    }

    /// Runs all steps, reporting every record to `out` and calling `progress` after each
    /// converged step.
    pub fn run_with(&mut self, out: &mut dyn RunOutput, progress: &mut dyn FnMut(&Progress)) -> Result<Summary, RunError> {
        if let Control::ArcLength(arc) = self.settings.control.clone() {
            return self.run_arc_length(arc, out, progress);
        }
        let start = Instant::now();
        let s = self.settings.clone();
        if s.steps == 0 || !(s.end_time > 0.0 && s.end_time.is_finite()) {
            return Err(RunError::InvalidSteps { steps: s.steps, end_time: s.end_time });
        }
        let dt = s.end_time / s.steps as f64;
        let mut summary = Summary::starting(self.model.num_dofs(), self.pool.as_ref().map_or(0, |p| p.infos().len()));
        let mut clocks = Clocks::default();
        let cost_before = self.pool.as_ref().and_then(|p| p.rve_cost());
        let mut cost_last_step = cost_before;
        let load_dofs: Vec<usize> = self.load_bc().map(|b| b.nodes.iter().map(|&n| dof(n, b.component)).collect()).unwrap_or_default();
        let load_end = self.load_bc().map_or(0.0, |b| b.end_value);
        let first_step = if s.resume {
            let StoredCheckpoint { checkpoint: ck, location } = out.load_checkpoint(s.config_hash)?;
            self.restore(&ck, &location, &mut summary)?;
            out.resume(&OutputCursor { csv_lengths: ck.csv_lengths, rve_series: ck.rve_series }, ck.model.time)?;
            ck.step + 1
        } else {
            out.start()?;
            timed(&mut clocks.vtu, || out.global_frame(0, 0.0, &self.model))?;
            out.curve_point(&CurvePoint { step: 0, time: 0.0, displacement: 0.0, load: 0.0 })?;
            // Step 0 of the tangents is the virgin C* of every linked point: the baseline against
            // which softening (and its anisotropy) is read.
            for p in self.pool.as_ref().map(|p| p.infos()).unwrap_or_default() {
                out.tangent(&TangentRecord { step: 0, time: 0.0, element: p.label, tangent: p.initial_tangent })?;
            }
            timed(&mut clocks.csv, || out.end_step(0))?;
            1
        };
        // Adaptive step size: the next Δt, and the committed time it starts from.
        let mut dt_next = s.adaptive.map_or(dt, |a| a.initial_dt.clamp(a.min_dt, a.max_dt));
        for step in first_step..=s.steps {
            let (info, t, frac) = match self.take_step(step, dt, &mut dt_next, &mut clocks) {
                Ok(v) => v,
                Err((e, t)) => {
                    summary.status = Status::NotConverged;
                    summary.messages.push(format!("step {step} (t = {t:.6}): {e}"));
                    summary.messages.push(not_converged_hint(self.model.newton_residuals(), s.adaptive.is_some()));
                    break;
                }
            };
            summary.steps_completed = step;
            summary.iterations.push(info.iterations);
            summary.cutbacks += info.cutbacks;
            let load = self.model.reaction(&load_dofs);
            if load.abs() > summary.peak_load.abs() {
                summary.peak_load = load;
            }
            out.curve_point(&CurvePoint { step, time: t, displacement: frac * load_end, load })?;
            let cost_now = self.pool.as_ref().and_then(|p| p.rve_cost());
            let rve = cost_now.zip(cost_last_step).map(|(now, last)| {
                let c = now.since(&last);
                RveWork { evaluations: c.evaluations, newton_iterations: c.counts.newton_iterations, factorizations: c.counts.factorizations }
            });
            cost_last_step = cost_now;
            out.step_work(&StepWork { step, time: t, iterations: info.iterations, cutbacks: info.cutbacks, rve })?;
            let (started, vtu_before) = (Instant::now(), clocks.vtu);
            let newly = self.localize_and_eliminate(out, step, t, &mut summary, &mut clocks.vtu)?;
            clocks.localization += started.elapsed().saturating_sub(clocks.vtu - vtu_before);
            let reached_end = s.adaptive.is_some() && self.model.time() >= s.end_time * (1.0 - 1e-12);
            let last = step == s.steps || reached_end;
            if step % s.vtk_every.max(1) == 0 || last || !newly.is_empty() {
                timed(&mut clocks.vtu, || out.global_frame(step, t, &self.model))?;
            }
            timed(&mut clocks.csv, || out.end_step(step))?;
            if s.checkpoint_every.is_some_and(|k| k > 0 && step % k == 0) {
                timed(&mut clocks.checkpoint, || -> Result<(), RunError> {
                    let ck = self.checkpoint(&*out, step, &summary)?;
                    out.save_checkpoint(&ck)
                })?;
            }
            progress(&Progress { step, steps: s.steps, time: t, info, load, eliminated_total: summary.eliminated.len(), rves: summary.linked_points - summary.eliminated.len() });
            let eliminated_now = Eliminated { count: newly.len(), area_fraction: self.linked_area_fraction(&newly) };
            if ends_after(&s, step, load, &eliminated_now, reached_end, self.model.time(), &mut summary) {
                break;
            }
        }
        summary.peak_load = summary.peak_load.abs();
        summary.wall_seconds = start.elapsed().as_secs_f64();
        summary.timing = clocks.timing(summary.wall_seconds, cost_before, self.pool.as_ref().and_then(|p| p.rve_cost()));
        summary.distribution = self.pool.as_ref().and_then(|p| p.distribution());
        out.summary(&summary)?;
        Ok(summary)
    }

    /// The fraction of the two-way linked elements' area that the elements `labels` cover.
    fn linked_area_fraction(&self, labels: &[u64]) -> f64 {
        let Some(pool) = self.pool.as_ref() else { return 0.0 };
        let infos = pool.infos();
        let area = |p: &PointInfo| self.model.cell_area(p.cell).abs();
        let total: f64 = infos.iter().map(area).sum();
        let gone: f64 = infos.iter().filter(|p| labels.contains(&p.label)).map(area).sum();
        if total > 0.0 {
            gone / total
        } else {
            0.0
        }
    }

    /// Ramps the prescribed displacements and external forces to fraction `frac` of their end values.
    fn apply_loads(&mut self, frac: f64) {
        for bc in &self.dirichlet {
            for &n in &bc.nodes {
                self.model.prescribe(dof(n, bc.component), frac * bc.end_value);
            }
        }
        let f: Vec<f64> = self.forces_end.iter().map(|v| v * frac).collect();
        self.model.set_external_forces(&f);
    }

    /// Step `step` under time control: Δt = `dt`, or under adaptive stepping `dt_next` (updated
    /// for the next step by the easy/hard rules). Returns the step's work, its end time and load
    /// fraction, or the solver error and the time it failed at.
    fn take_step(&mut self, step: usize, dt: f64, dt_next: &mut f64, clocks: &mut Clocks) -> Result<(StepInfo, f64, f64), (SolverError, f64)> {
        let (end_time, adaptive, newton) = (self.settings.end_time, self.settings.adaptive, self.settings.newton);
        let mut retries = 0usize;
        let (mut info, t, frac) = loop {
            let (t, h) = match adaptive {
                None => (step as f64 * dt, dt),
                Some(_) => {
                    // The step that reaches the end time lands on it exactly.
                    let t0 = self.model.time();
                    if t0 + *dt_next >= end_time * (1.0 - 1e-12) {
                        (end_time, end_time - t0)
                    } else {
                        (t0 + *dt_next, *dt_next)
                    }
                }
            };
            let frac = t / end_time;
            self.apply_loads(frac);
            match self.advance_timed(h, clocks) {
                Ok(info) => break (info, t, frac),
                // A failed step (its converged sub-steps stay committed) is retried from the
                // committed time, shorter than the shortest sub-step its cut-backs tried, while
                // the bound allows.
                Err(e) => match adaptive {
                    Some(a) if *dt_next > a.min_dt => {
                        retries += 1;
                        *dt_next = (*dt_next * 0.5f64.powi(newton.max_cutbacks as i32) * a.shrink).max(a.min_dt);
                    }
                    Some(_) => return Err((e, t)),
                    // Fixed steps: the rest of the step in sub-steps of the shortest length its
                    // cut-backs tried, each with cut-backs of its own, instead of ending a run that
                    // shorter steps could finish.
                    None => match self.finish_in_substeps(t, dt * 0.5f64.powi(newton.max_cutbacks as i32 + 1), clocks) {
                        Ok(rest) => break (StepInfo { iterations: rest.iterations, cutbacks: rest.cutbacks + newton.max_cutbacks + 1, substeps: rest.substeps }, t, frac),
                        Err(e) => return Err((e, t)),
                    },
                },
            }
        };
        if let Some(a) = adaptive {
            info.cutbacks += retries;
            *dt_next = if info.cutbacks == 0 && info.iterations <= a.easy_iterations {
                (*dt_next * a.grow).min(a.max_dt)
            } else if info.cutbacks > 0 || info.iterations > a.hard_iterations {
                (*dt_next * a.shrink).max(a.min_dt)
            } else {
                *dt_next
            };
        }
        Ok((info, t, frac))
    }

    /// [`Model::advance`] by `h` under the run's Newton settings, its wall time and the RVE
    /// pool's booked into `clocks`.
    fn advance_timed(&mut self, h: f64, clocks: &mut Clocks) -> Result<StepInfo, SolverError> {
        let newton = self.settings.newton;
        let mut timed_pool = self.pool.as_mut().map(|p| TimedPool { inner: p.as_mut() as &mut dyn PointPool, wall: &mut clocks.rve_pool });
        let pool = timed_pool.as_mut().map(|p| p as &mut dyn PointPool);
        timed(&mut clocks.advance, || self.model.advance(h, &newton, pool))
    }

    /// Advances from the committed time to `t_end` in sub-steps of length `h` (the last one
    /// shorter), each with the configured cut-backs; the loads follow the time. The deeper
    /// retry of a fixed step whose own cut-backs failed: it reaches Δt/2^(2·max_cutbacks + 1).
    fn finish_in_substeps(&mut self, t_end: f64, h: f64, clocks: &mut Clocks) -> Result<StepInfo, SolverError> {
        let end_time = self.settings.end_time;
        let mut info = StepInfo::default();
        while self.model.time() < t_end * (1.0 - 1e-12) {
            let t0 = self.model.time();
            let t1 = if t0 + h >= t_end * (1.0 - 1e-12) { t_end } else { t0 + h };
            self.apply_loads(t1 / end_time);
            let sub = self.advance_timed(t1 - t0, clocks)?;
            info.iterations += sub.iterations;
            info.cutbacks += sub.cutbacks;
            info.substeps += sub.substeps;
        }
        Ok(info)
    }

    /// Reports the tangent and bifurcation check of every live linked point, eliminates the
    /// cells of the localized ones, and drops prescribed BCs on nodes left without elements.
    /// The RVE frames it reports are timed into `vtu`.
    fn localize_and_eliminate(&mut self, out: &mut dyn RunOutput, step: usize, t: f64, summary: &mut Summary, vtu: &mut Duration) -> Result<Vec<u64>, RunError> {
        let Some(pool) = self.pool.as_mut() else { return Ok(Vec::new()) };
        let infos = pool.infos();
        for p in infos.iter().filter(|p| !p.localized) {
            out.tangent(&TangentRecord { step, time: t, element: p.label, tangent: p.committed.tangent })?;
        }
        let every = self.settings.vtk_every.max(1);
        let Some(check) = self.settings.localization else { return Ok(Vec::new()) };
        let mut newly = Vec::new();
        for (i, p) in infos.iter().enumerate().filter(|(_, p)| !p.localized) {
            let failed = |source| RunError::Bifurcation { step, element: p.label, source };
            let loc = check.evaluate(&p.committed.tangent, &p.initial_tangent).map_err(failed)?;
            out.bifurcation(&BifurcationRecord {
                step,
                time: t,
                element: p.label,
                det_min: loc.minimum.det_min,
                theta_min_deg: loc.minimum.theta_min_deg(),
                det_ratio: loc.ratio.ratio,
            })?;
            let watched = self.settings.watch.contains(&p.label);
            if loc.localized || (watched && step.is_multiple_of(every)) {
                out.det_q_curve(&DetQCurve { step, time: t, element: p.label, samples: det_q_curve(&p.committed.tangent, 1.0).map_err(failed)? })?;
            }
            if loc.localized {
                newly.push(i);
            }
        }
        let mut labels = Vec::new();
        for &i in &newly {
            pool.mark_localized(i);
            let (cell, label) = (infos[i].cell, infos[i].label);
            timed(vtu, || out.rve_frame(step, t, label, pool.as_mut(), i))?;
            let orphans = self.model.eliminate(cell);
            for bc in &mut self.dirichlet {
                let before = bc.nodes.len();
                bc.nodes.retain(|n| !orphans.contains(n));
                if bc.nodes.len() != before {
                    summary.messages.push(format!(
                        "step {step}: prescribed {} on set {} dropped on {} node(s) left without elements",
                        ["ux", "uy"][bc.component],
                        bc.set,
                        before - bc.nodes.len()
                    ));
                }
            }
            out.elimination(&Elimination { step, time: t, element: label })?;
            summary.eliminated.push(label);
            labels.push(label);
        }
        if !labels.is_empty() && summary.first_localization_step.is_none() {
            summary.first_localization_step = Some(step);
        }
        if step.is_multiple_of(every) {
            for (i, p) in infos.iter().enumerate().filter(|(_, p)| self.settings.watch.contains(&p.label) && !p.localized) {
                timed(vtu, || out.rve_frame(step, t, p.label, pool.as_mut(), i))?;
            }
        }
        Ok(labels)
    }

    /// The state after `step` as a checkpoint; `out` tells where its outputs stand.
    fn checkpoint(&mut self, out: &dyn RunOutput, step: usize, summary: &Summary) -> Result<Checkpoint, RunError> {
        let cursor = out.cursor()?;
        let points = match self.pool.as_mut() {
            Some(p) => Some(p.save_states()?),
            None => None,
        };
        Ok(Checkpoint {
            config_hash: self.settings.config_hash,
            step,
            model: self.model.save_state(),
            dirichlet_nodes: self.dirichlet.iter().map(|d| d.nodes.clone()).collect(),
            points,
            peak_load: summary.peak_load,
            eliminated: summary.eliminated.clone(),
            first_localization_step: summary.first_localization_step,
            iterations: summary.iterations.clone(),
            cutbacks: summary.cutbacks,
            messages: summary.messages.clone(),
            csv_lengths: cursor.csv_lengths,
            rve_series: cursor.rve_series,
        })
    }

    /// Puts the model, the pool, the BCs and the summary back to a checkpoint read from `location`.
    fn restore(&mut self, ck: &Checkpoint, location: &str, summary: &mut Summary) -> Result<(), RunError> {
        let mismatch = |part: CheckpointPart| RunError::Checkpoint(CheckpointError::Mismatch { path: location.to_string(), part });
        if !self.model.restore_saved_state(&ck.model) {
            return Err(mismatch(CheckpointPart::GlobalModel));
        }
        if ck.dirichlet_nodes.len() != self.dirichlet.len() {
            return Err(mismatch(CheckpointPart::BoundaryConditions));
        }
        for (bc, nodes) in self.dirichlet.iter_mut().zip(&ck.dirichlet_nodes) {
            bc.nodes = nodes.clone();
        }
        match (self.pool.as_mut(), &ck.points) {
            (Some(pool), Some(states)) => {
                pool.restore_states(states).map_err(|source| RunError::Checkpoint(CheckpointError::Points { path: location.to_string(), source: Box::new(source) }))?
            }
            (None, None) => {}
            _ => return Err(mismatch(CheckpointPart::LinkedPoints)),
        }
        summary.steps_completed = ck.step;
        summary.peak_load = ck.peak_load;
        summary.eliminated = ck.eliminated.clone();
        summary.first_localization_step = ck.first_localization_step;
        summary.iterations = ck.iterations.clone();
        summary.cutbacks = ck.cutbacks;
        summary.messages = ck.messages.clone();
        Ok(())
    }
}
