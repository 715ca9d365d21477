//! Newton solution of a step: the driver with cut-back, the line search, the
//! residual and its force floor, factorization and the reuse of held factors.
use super::rank_update::update_below;
use super::{Model, PointPool, PreviousStep, SolveCounts};
use crate::dof::dof;
use crate::solver::{NewtonSettings, SolverError, SolverUsage};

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

/// First Levenberg–Marquardt shift tried, relative to the mean free diagonal of the tangent
/// ([`Model::shifted_descent`]); each failed one is multiplied by [`SHIFT_GROWTH`].
const FIRST_SHIFT: f64 = 1e-3;

/// Growth of the shift between trials.
const SHIFT_GROWTH: f64 = 10.0;

/// Most shifts tried in one iteration, growing tenfold from a tenth of the last one used (the
/// first from 1e-4 to 1e3 of the diagonal scale, where the direction is nearly steepest descent).
const SHIFT_TRIALS: usize = 8;

/// A step the line search cuts below this fraction of its direction makes the next iteration
/// shifted ([`next_shift`]).
const SHIFT_BELOW_STEP: f64 = 0.1;

/// A step at least this long lowers the shift tenfold.
const UNSHIFT_FROM_STEP: f64 = 0.5;

/// Below this relative shift the iterations are plain Newton again (quadratic convergence).
const LEAST_SHIFT: f64 = 1e-7;

/// The shift the next iteration starts from, after a step of length `alpha` along a direction
/// of shift `used` (`None`: Newton's). A Levenberg–Marquardt trust region driven by the line
/// search: a cut below [`SHIFT_BELOW_STEP`] means the direction was far too long (measured on
/// the fibre RVE past its peak: the slope at the full Newton step was 10³–10⁷ times the start's
/// and reversed, the regula falsi took 1e-8–0.3 of it, and 50 iterations crept from 1.0 to
/// 0.3), typically along the nearly singular modes of a separating interface; the shift bounds
/// those modes and leaves the stiff ones near Newton. Long steps lower it until plain Newton
/// returns. A step that is neither keeps it.
fn next_shift(used: Option<f64>, alpha: f64) -> Option<f64> {
    if alpha < SHIFT_BELOW_STEP {
        return Some(used.map_or(FIRST_SHIFT, |mu| mu * SHIFT_GROWTH));
    }
    let mu = used?;
    if alpha < UNSHIFT_FROM_STEP {
        Some(mu)
    } else {
        Some(mu / SHIFT_GROWTH).filter(|&m| m >= LEAST_SHIFT)
    }
}

/// Most halvings of a Newton step in the backtracking line search.
pub const LINE_SEARCH_HALVINGS: usize = 4;

/// Most regula-falsi steps of the slope line search.
pub const LINE_SEARCH_SECANTS: usize = 6;

/// Slope reduction that ends the line search: |R(α)·du| ≤ this × R(0)·du (Crisfield's 0.8 is
/// the usual loose value; a tighter one finds contact kinks more exactly at little cost).
pub const LINE_SEARCH_SLOPE: f64 = 0.25;

/// The residual reduction a Newton iteration on reused factors must reach to be kept
/// ([`Model::set_reuse_factors`]). Measured on RVE steps: 2.5e-3–7e-3 where the old factors are
/// a good iteration matrix, 0.8 after an interface separated (`homogenize_bc_minimal.rs`).
pub(super) const REUSE_CONTRACTION: f64 = 0.1;

/// Start residual above which a solve asked to reuse the held factors does so. From a smaller
/// one, one full iteration usually meets the tolerance on its own (measured on RVE steps: full
/// iterations take 1e-4–3e-4 to ~1e-10), and an iteration on old factors (tenfold to a
/// thousandfold) would leave a second one to do: measured on the main job, reusing at every
/// start cost 10 % more RVE iterations than it saved in factorizations.
pub(super) const REUSE_ABOVE: f64 = 1e-3;

/// Whether an iteration on reused factors that gained less than [`REUSE_CONTRACTION`] is kept
/// all the same: it halved the residual and took it below [`REUSE_ABOVE`], into the range where
/// the next, full, iteration converges on its own — the job the reused factors were for.
///
/// Why: with the second-order RVE predictor (`homogenize::StepIncrement`) a step can start
/// just above `REUSE_ABOVE` (1.2e-3–2e-3 on `bench_rve`'s periodic cell), where the old
/// factors gain 4–9× (to 2e-4–3.5e-4). Undone, that iteration cost an evaluation and left the
/// full one to start from the predictor, land at 1e-8–3e-8 and, having factorized above the
/// bound of `rank_update::update_below`, factorize a second time. The separated interface
/// that `REUSE_CONTRACTION` guards against contracts by 0.8 at best, far from halving.
fn reached_full_newton_range(rel0: f64, rel: f64) -> bool {
    rel <= 0.5 * rel0 && rel <= REUSE_ABOVE
}

/// External forces at fraction `s` of the way from `start` to `end`.
pub(super) fn forces_at(start: &[f64], end: &[f64], s: f64) -> Vec<f64> {
    start.iter().zip(end).map(|(a, b)| a + s * (b - a)).collect()
}

/// Whether `du` descends the incremental energy at the iterate of residual `r0` (slope
/// `−r0·du < 0`); false for a non-finite slope.
fn descends(r0: &[f64], du: &[f64]) -> bool {
    dot(r0, du) > 0.0
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(super) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl Model {
    /// Advances the model by `dt`: prescribed DOFs and external forces move linearly from their
    /// committed values to the targets. On non-convergence the step is halved (sub-steps are
    /// committed as they converge) up to `settings.max_cutbacks` times. With step extrapolation
    /// on ([`Model::set_step_extrapolation`]) Newton starts from the last step's increment, until
    /// the first failed attempt of this call; the cut-back sub-steps start from committed states.
    pub fn advance(&mut self, dt: f64, settings: &NewtonSettings, mut pool: Option<&mut dyn PointPool>) -> Result<StepInfo, SolverError> {
        let start_u: Vec<f64> = self.u_committed.clone();
        let start_f = self.f_ext_committed.clone();
        let end_f = self.f_ext_target.clone();
        let mut info = StepInfo::default();
        let (mut done, mut h, mut extrapolate) = (0.0f64, 1.0f64, true);
        while done < 1.0 - 1e-12 {
            let s = (done + h).min(1.0);
            let sub_dt = (s - done) * dt;
            if extrapolate {
                self.extrapolate_free_dofs(sub_dt);
            }
            self.move_prescribed_to(&start_u, s);
            let f_s = forces_at(&start_f, &end_f, s);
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
                    // The shorter sub-steps start as they did before extrapolation existed. Not
                    // retried at full length from the committed state: measured on the fibre
                    // beam's localization step, such a retry failed too (the RVEs hold the factors
                    // of the failed attempt, so it is not the old path) and cost a third more.
                    extrapolate = false;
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

    /// Whether [`Model::advance`] starts each step's Newton iterations from the committed state
    /// moved by the last committed step's displacement change, scaled to the new step length
    /// (linear extrapolation in time, as Abaqus does by default), instead of from the committed
    /// state itself. Off by default; the CLI turns it on (`[solver] extrapolate`).
    ///
    /// Why: from the committed state the first iteration of a step evaluates every point at its
    /// committed strain wherever no prescribed DOF moves, so an FE² run solves each RVE there,
    /// a time step later, before the first correction; in the fibre beam's softening steps
    /// that solve was the most expensive of the step (8–20 RVE iterations). Measured on the main
    /// job: 20 % fewer RVE evaluations and 26 % fewer RVE iterations, same results within the
    /// tolerance (BENCHMARKS.md). For a linear response under proportional loading the
    /// extrapolated start is the solution. Like any start it does not enter the converged
    /// state (the residual decides); the sub-steps of a step that failed from it start from
    /// committed states, as before ([`Model::advance`]).
    pub fn set_step_extrapolation(&mut self, on: bool) {
        self.step_extrapolation = on;
        if !on {
            self.previous_step = None;
        }
    }

    /// The increment of the last committed step, when step extrapolation is on (checkpoints).
    pub fn previous_step(&self) -> Option<&PreviousStep> {
        self.previous_step.as_ref()
    }

    /// Moves the free DOFs to the committed state plus the last step's increment scaled to a
    /// step of length `dt` (step extrapolation); tied slaves follow. Nothing without a previous
    /// step or with extrapolation off.
    fn extrapolate_free_dofs(&mut self, dt: f64) {
        let Some(prev) = self.previous_step.as_ref().filter(|p| self.step_extrapolation && p.dt > 0.0) else { return };
        let r = dt / prev.dt;
        for (d, (u, (uc, du))) in self.u.iter_mut().zip(self.u_committed.iter().zip(&prev.du)).enumerate() {
            if !self.constraints.is_fixed(d) {
                *u = uc + r * du;
            }
        }
        self.apply_ties();
    }

    /// Accepts the trial state of a converged step of length `dt`.
    pub(super) fn commit_step(&mut self, dt: f64, pool: &mut Option<&mut dyn PointPool>) -> Result<(), SolverError> {
        if let Some(p) = pool.as_deref_mut() {
            p.commit()?;
        }
        self.history.commit();
        if self.step_extrapolation && dt > 0.0 {
            let prev = self.previous_step.get_or_insert_with(|| PreviousStep { du: Vec::new(), dt });
            prev.du.clear();
            prev.du.extend(self.u.iter().zip(&self.u_committed).map(|(u, uc)| u - uc));
            prev.dt = dt;
        }
        self.u_committed.copy_from_slice(&self.u);
        self.f_ext_committed.copy_from_slice(&self.f_ext_target);
        self.time += dt;
        Ok(())
    }

    /// Discards the trial state.
    pub(super) fn revert_step(&mut self, pool: &mut Option<&mut dyn PointPool>) {
        if let Some(p) = pool.as_deref_mut() {
            p.revert();
        }
        self.history.revert();
        self.u.copy_from_slice(&self.u_committed);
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

    /// Accepts the trial state left by [`Model::solve_trial`] at fraction 1 as the end of a step
    /// of length `dt`.
    pub fn commit_trial(&mut self, dt: f64) -> Result<(), SolverError> {
        self.commit_step(dt, &mut None)
    }

    /// Free-DOF residual `f_ext − f_int` into `rhs`; returns its norm relative to the load level.
    pub(super) fn residual(&mut self, f_ext: &[f64], rhs: &mut [f64]) -> f64 {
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
        // With the element matrices held unbuilt (`Model::evaluate_cells`) a bound on the scale
        // shows when the floor cannot be the largest, so that the matrix is only built where
        // the floor decides: the maximum is the same either way.
        let (load, u_norm) = (norm(f_ext).max(norm(&self.f_int)), norm(&self.u));
        let floor = if self.matrix_pending && 1e-6 * self.held_scale_bound() * u_norm <= load {
            0.0
        } else {
            self.scatter_tangent();
            1e-6 * self.pattern.diagonal_scale(&self.values, &self.constraints) * u_norm
        };
        let fref = load.max(floor);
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
    pub(super) fn newton(&mut self, dt: f64, f_ext: &[f64], settings: &NewtonSettings, pool: &mut Option<&mut dyn PointPool>) -> Result<usize, SolverError> {
        let n = self.num_dofs();
        let mut rhs = vec![0.0; n];
        self.factor_fresh = false;
        self.evaluate_cells(dt, pool)?;
        let mut rel = self.residual(f_ext, &mut rhs);
        let reuse = self.reuse_next && self.reuse_factors && self.solver.has_factors() && pool.is_none() && rel > REUSE_ABOVE;
        self.rank_update = None;
        // The relative residual of the iterate whose tangent this solve factorized last.
        let mut factored_at: Option<f64> = None;
        // The relative Levenberg–Marquardt shift of the last shifted iteration of this solve, and
        // the one the next iteration starts from when the last step was cut short (`next_shift`).
        let mut shift = FIRST_SHIFT;
        let mut active_shift: Option<f64> = None;
        self.newton_residuals.clear();
        for it in 0..=settings.max_iterations {
            self.newton_residuals.push(rel);
            if !rel.is_finite() {
                return Err(SolverError::NonFinite("residual"));
            }
            if rel <= settings.residual_tol || rel == 0.0 {
                return Ok(it);
            }
            if it == settings.max_iterations {
                break;
            }
            self.counts.newton_iterations += 1;
            let reused = it == 0 && reuse;
            // After a full iteration from near the solution, its factors corrected for the points
            // whose tangent jumped (`rank_update`) instead of a new factorization.
            let updated = !reused
                && self.reuse_factors
                && self.rank_updates
                && pool.is_none()
                && factored_at.is_some_and(|r| r <= update_below(settings.residual_tol))
                && self.update_held_factors()?;
            let can_shift = pool.is_none() && self.mean.is_none() && !reused && !updated;
            // The shift this iteration starts from, when the last step was cut short.
            let shifting = active_shift.filter(|_| can_shift);
            if updated {
                self.counts.rank_updates += 1;
            } else if shifting.is_some() {
                self.prepare_newton_matrix();
                factored_at = None;
            } else if !reused {
                self.factorize_tangent()?;
                factored_at = Some(rel);
            }
            let (u0, r0, rel0) = (self.u.clone(), rhs.clone(), rel);
            let mut du = rhs.clone();
            // The shift of this iteration's direction (`None`: the Newton direction).
            let mut used_shift = None;
            if let Some(mu) = shifting {
                used_shift = self.shifted_descent(&r0, &mut du, mu * SHIFT_GROWTH)?;
                if used_shift.is_none() {
                    self.factorize_tangent()?;
                }
            }
            if used_shift.is_none() {
                self.solve_held(&mut rhs)?;
                if let Some(m) = &self.mean {
                    m.project_step(&self.u, &mut rhs, &self.constraints)?;
                }
                du.copy_from_slice(&rhs);
                if can_shift && !descends(&r0, &du) {
                    used_shift = self.shifted_descent(&r0, &mut du, shift)?;
                    if used_shift.is_none() {
                        du.copy_from_slice(&rhs);
                    }
                    factored_at = None;
                }
            }
            if let Some(mu) = used_shift {
                shift = mu;
            }
            let alpha;
            (rel, alpha) = if pool.is_none() { self.line_search(&du, &r0, rel, dt, f_ext, &mut rhs)? } else { (self.try_step(&u0, &du, 1.0, dt, f_ext, &mut rhs, pool)?.0, 1.0) };
            if can_shift {
                active_shift = next_shift(used_shift, alpha);
            }
            let kept = rel <= REUSE_CONTRACTION * rel0 || (reused && reached_full_newton_range(rel0, rel));
            if (reused || updated) && !kept {
                // The previous factors did not gain an order of magnitude: the tangent changed
                // too much over the step (softening, separation). Back to the start, on with
                // full Newton: a softening step can have several equilibria, and the iterates'
                // path picks one, so such a step takes the full-Newton path it always took.
                rel = self.try_step(&u0, &du, 0.0, dt, f_ext, &mut rhs, pool)?.0;
                self.rank_update = None;
                factored_at = None;
            }
        }
        Err(SolverError::NotConverged { iterations: settings.max_iterations, residual: rel })
    }

    /// Moves the free DOFs to `u0 + alpha·du` (tied slaves follow), assembles, and returns the
    /// relative residual (residual left in `rhs`) and the directional derivative `rhs·du`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn try_step(
        &mut self,
        u0: &[f64],
        du: &[f64],
        alpha: f64,
        dt: f64,
        f_ext: &[f64],
        rhs: &mut [f64],
        pool: &mut Option<&mut dyn PointPool>,
    ) -> Result<(f64, f64), SolverError> {
        for d in 0..self.num_dofs() {
            if !self.constraints.is_fixed(d) {
                self.u[d] = u0[d] + alpha * du[d];
            }
        }
        self.apply_ties();
        self.evaluate_cells(dt, pool)?;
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
    /// the slope within [0, 1]. Where R(0)·du ≤ 0 — an indefinite tangent, which
    /// [`Model::shifted_descent`] leaves only under the average-strain constraint, on reused or
    /// corrected factors, or when no shift helped — the slope says nothing and the step is
    /// halved while |R| does not decrease.
    pub(super) fn line_search(&mut self, du: &[f64], r0: &[f64], rel0: f64, dt: f64, f_ext: &[f64], rhs: &mut [f64]) -> Result<(f64, f64), SolverError> {
        let u0 = self.u.clone();
        let g0: f64 = r0.iter().zip(du).map(|(r, d)| r * d).sum();
        let (rel1, g1) = self.try_step(&u0, du, 1.0, dt, f_ext, rhs, &mut None)?;
        if g0 > 0.0 && g0.is_finite() && rel1.is_finite() {
            if g1 >= -LINE_SEARCH_SLOPE * g0 {
                return Ok((rel1, 1.0));
            }
            let (mut lo, mut hi) = ((0.0, g0), (1.0, g1));
            let (mut rel, mut alpha) = (rel1, 1.0);
            for _ in 0..LINE_SEARCH_SECANTS {
                let a = hi.0 - hi.1 * (hi.0 - lo.0) / (hi.1 - lo.1);
                let (r, g) = self.try_step(&u0, du, a, dt, f_ext, rhs, &mut None)?;
                (rel, alpha) = (r, a);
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
            return Ok((rel, alpha));
        }
        let (mut alpha, mut rel) = (1.0, rel1);
        for _ in 0..LINE_SEARCH_HALVINGS {
            if rel.is_finite() && rel < rel0 {
                break;
            }
            alpha *= 0.5;
            rel = self.try_step(&u0, du, alpha, dt, f_ext, rhs, &mut None)?.0;
        }
        Ok((rel, alpha))
    }

    /// A descent direction of the step's incremental energy where the Newton direction is none
    /// (`r0·du ≤ 0`: the tangent is indefinite along it, as on a softening interface past its
    /// peak): `du = (K + μ·k̄·I)⁻¹ r0`, with k̄ the mean free diagonal of K and the relative shift
    /// μ the smallest of `start/10, start, 10·start, …` that makes the matrix positive definite
    /// (Cholesky succeeds) and `r0·du > 0`. Returns μ.
    ///
    /// Why a shift (Levenberg–Marquardt, a trust region in the energy norm) and not the
    /// halvings of the indefinite Newton step that this replaces: the Newton step of an
    /// indefinite tangent heads for a saddle or a maximum of the incremental energy Π, whose
    /// slope along it is `−r0·du ≥ 0`, so no step length lowers Π, and halving it on |R| found
    /// residual minima that are not equilibria — measured: RVE Newton cycling between 1e-2 and
    /// 0.8 on the fibre beam, stalling at 0.2 with a rate-independent law past the peak. A
    /// positive definite matrix makes `du` a descent direction of Π, the slope line search then
    /// minimizes Π along it, and the iterates go down to a stable equilibrium (a local minimum
    /// of Π) — after a micro snap-back, the branch the cell jumps to. The shifted factors are
    /// not the tangent: they are never reused, corrected or used for condensation.
    /// A non-symmetric tangent (no Cholesky) takes the first shift with `r0·du > 0`. `None`
    /// when none of the [`SHIFT_TRIALS`] shifts gives one (`du` is then undefined, and the
    /// caller goes on along the Newton direction).
    fn shifted_descent(&mut self, r0: &[f64], du: &mut [f64], start: f64) -> Result<Option<f64>, SolverError> {
        let scale = self.pattern.diagonal_scale(&self.values, &self.constraints);
        let symmetric = self.pattern.is_symmetric(&self.values, 1e-12);
        let mut shifted = self.values.clone();
        self.factor_fresh = false;
        self.factored = None;
        self.rank_update = None;
        let mut mu = start / SHIFT_GROWTH;
        for _ in 0..SHIFT_TRIALS {
            shifted.copy_from_slice(&self.values);
            self.pattern.shift_free_diagonal(&mut shifted, &self.constraints, mu * scale);
            self.counts.factorizations += 1;
            let factored = if symmetric { self.solver.factorize_if_positive_definite(&shifted)? } else { self.solver.factorize(&shifted).is_ok() };
            if factored {
                du.copy_from_slice(r0);
                self.solver.solve_in_place(du)?;
                if descends(r0, du) {
                    return Ok(Some(mu));
                }
            }
            mu *= SHIFT_GROWTH;
        }
        Ok(None)
    }

    /// The assembled tangent with its Dirichlet rows applied in `values`, not factorized: the
    /// matrix [`Model::shifted_descent`] shifts.
    fn prepare_newton_matrix(&mut self) {
        self.scatter_tangent();
        self.pattern.apply_dirichlet(&mut self.values, &self.constraints);
        self.tangent_fresh = false;
    }

    /// Numeric factorization of the assembled tangent with its Dirichlet rows applied.
    pub(super) fn factorize_tangent(&mut self) -> Result<(), SolverError> {
        self.scatter_tangent();
        self.pattern.apply_dirichlet(&mut self.values, &self.constraints);
        self.tangent_fresh = false;
        self.counts.factorizations += 1;
        self.keep_factored_tangents();
        // The copy's buffer is taken (so a failed factorization leaves none) and reused, not
        // reallocated at every factorization.
        let mut copy = self.factored.take();
        self.solver.factorize(&self.values)?;
        if let Some(m) = self.mean.as_mut() {
            m.factorized(&mut self.solver, &self.constraints)?;
        }
        if self.reuse_factors {
            copy.get_or_insert_with(Vec::new).clone_from(&self.values);
            self.factored = copy;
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
    /// where the old factors do not lower the residual tenfold (`REUSE_CONTRACTION`) — nor halve
    /// it into the range of full Newton (`reached_full_newton_range`) — the iteration is undone. The matrix
    /// that was factored is kept ([`Model::factored_tangent`]) so that a saved state can carry
    /// it: without it a restarted or moved RVE would take another first iteration and its
    /// results would differ in the last bits.
    pub fn set_reuse_factors(&mut self, on: bool) {
        self.reuse_factors = on;
        if !on {
            self.factored = None;
        }
    }

    /// Whether, with factor reuse on ([`Model::set_reuse_factors`]), a Newton iteration after a
    /// full one from near the solution may run on its factors corrected by the low-rank change
    /// of the cohesive points whose tangent jumped, instead of a new factorization (on by
    /// default; `model::rank_update` says when and why; off for comparisons).
    pub fn set_rank_updates(&mut self, on: bool) {
        self.rank_updates = on;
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
        self.rank_update = None;
        self.factored_tangents = None;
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

    /// True once the linear solver has switched to LU for good ([`crate::solver::LinearSolver::uses_lu`]).
    pub fn solver_uses_lu(&self) -> bool {
        self.solver.uses_lu()
    }

    /// Restores the LU/Cholesky choice of a saved state ([`crate::solver::LinearSolver::set_use_lu`]).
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

    // Primitives of the path-following controls (`simulation::arc_length`): the control owns
    // the load factor and the constraint, the model evaluates, factorizes and commits.
    // Single-scale models only (no external points).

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
                return Err(SolverError::Usage(SolverUsage::StaleAssembly));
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
            self.solve_held(r)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    // Source: the trust-region rule of `next_shift` (its doc). A cut step starts shifting at
    // FIRST_SHIFT, or grows the shift in use tenfold; a full step lowers it tenfold until it is
    // below LEAST_SHIFT, where plain Newton (None) returns; a step in between keeps it; a Newton
    // step that was not cut stays Newton. Exact: the rule is a few comparisons and one product.
    #[test]
    fn the_shift_grows_on_cut_steps_and_fades_on_full_ones() {
        assert_eq!(next_shift(None, 1.0), None);
        assert_eq!(next_shift(None, 0.3), None);
        assert_eq!(next_shift(None, 0.05), Some(FIRST_SHIFT));
        assert_eq!(next_shift(Some(1e-2), 0.05), Some(1e-2 * SHIFT_GROWTH));
        assert_eq!(next_shift(Some(1e-2), 0.3), Some(1e-2));
        assert_eq!(next_shift(Some(1e-2), 1.0), Some(1e-2 / SHIFT_GROWTH));
        assert_eq!(next_shift(Some(5e-7), 1.0), None);
    }
}
