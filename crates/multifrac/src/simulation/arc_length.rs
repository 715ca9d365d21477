//! Arc-length control of single-scale runs: the reference load f̂ (the `[[load]]` entries) is
//! scaled by a load factor λ that is an unknown of each step, so the run follows the equilibrium
//! path through limit points (the peak) and snap-backs (where the displacement decreases).
//!
//! **Constraint.** Crisfield's cylindrical arc length (M. A. Crisfield, "A fast
//! incremental/iterative solution procedure that handles 'snap-through'", Computers & Structures
//! 13, 1981; "An arc-length method including line searches and accelerations", IJNME 19, 1983):
//! every step satisfies ‖Δw‖² = Δl² with no load term (ψ = 0), solved per Newton iteration as a
//! quadratic in the load-factor correction. The norm is taken, by default, over the
//! **openings of the cohesive interfaces** — Δw = the increments of u_top − u_bottom at every
//! cohesive node pair — rather than over all DOFs: the "local" arc length of G. A. May and Y. Duan
//! (IJNME 40, 1997) and the relative-displacement control of M. G. D. Geers (IJNME 46, 1999).
//!
//! *Why this choice.* With one crack, the global displacement norm is dominated by the elastic
//! bulk, whose displacements retrace their rise after a snap-back peak: in that norm the path
//! turns back by nearly 180° there, and the sphere around the peak state meets it close to where
//! it came from. Measured on the snap-back strip of `tests/arc_length_strip.rs` (L = 5× the
//! snap-back length): the all-DOF norm stops at the peak (step 51, Newton not converged after 25
//! iterations on each of 6 halved arcs), the opening norm follows the closed form to 5 % of the
//! peak in 105 steps without a cut-back. The crack openings grow monotonically along the whole
//! path — up to the peak, down the snap-back branch and along the tail — so a sphere in that
//! norm meets the path once ahead, and the angle criterion below picks it.
//! A dissipation-based constraint (Gutiérrez, Commun. Numer. Meth. Engng 20, 2004; Verhoosel,
//! Remmers and Gutiérrez, IJNME 77, 2009) is linear in the unknowns (no root to choose), but it is singular on an
//! undamaged state (no energy is released before damage starts), so it needs a second control
//! for the rise to the peak and a switch; the opening norm handles both phases with one
//! constraint. Without cohesive elements (or `norm = "displacements"`) the norm is over all free
//! DOFs, Crisfield's original form.
//!
//! **Roots.** Of the two roots of the quadratic, the one whose new increment makes the smaller
//! angle with the increment before the iteration (the larger dot product in the norm) is taken
//! (Crisfield 1981); a negative discriminant takes the vertex −b/(2a), the point of least
//! constraint violation, and iterates on. The predictor's sign follows the previous converged
//! increment: sign(Δw_prev · w(K⁻¹f̂)) (Feng, Perić and Owen, Computers & Structures 58, 1996),
//! which turns λ down at a limit point without tracking the sign of det K.
//!
//! **Indirect displacement control** ([`ArcNorm::Relative`]): the constraint is linear instead,
//! w(u₀ + Δu) − w(u₀) = Δw with w = g·u a relative displacement (a crack-mouth opening: the
//! mean displacement of one node set minus another's along a direction), so w grows by Δw > 0
//! every step and λ follows — what experimentalists do when they run a notched beam on its CMOD
//! (the "indirect displacement control" of de Borst, Computers & Structures 25, 1987). Each
//! iteration solves g·(Δu + δu_r + r·δu_f) = Δw for r; no root to choose, and the path cannot
//! reverse while the controlled opening keeps growing, which it does along every branch of a
//! single crack. The step rules below apply with Δw in place of the arc.
//!
//! **Elastic unloading is refused.** Past the peak a second equilibrium branch exists: every
//! interface unloads along its secant and the load falls back to the origin. An arc can meet it
//! (measured on the cell of `examples/rve_tension`, all-DOF norm: at step 85 the path turned onto
//! it, no crack opened). Once a step has released energy (damage grew), a later step that lowers
//! the load while releasing none — ½ f̂·(λ₀Δu − Δλ u₀) ≤ 1e-9 of the stored energy, the energy
//! balance of Gutiérrez (2004) for laws that unload along the secant — is refused and retried on
//! a halved arc (`tests/cli_arc_length.rs`).
//!
//! **Limits (measured).** Where many interfaces reach their strength together — that uniformly
//! stressed cell, cohesive elements on every matrix edge, pulled by a reference traction on
//! `Right` — arc length does not get far past the peak: with the opening norm the arc stays at
//! its pre-peak size while Newton takes ≈ 5 iterations per step (400 steps reach 2.1e-4 mm at
//! 3.075 N); with the all-DOF norm the guard above keeps the path off the unloading branch but
//! the arc, halved whenever the unloading root comes up, stays small (400 steps reach 3.0e-4 mm
//! at 3.079 N, the peak 3.084 N). Controlling the relative displacement of `Right` and `Left`
//! instead follows it to 0.138 N at 0.032 mm (301 steps, 20 cut-backs — no better than the
//! committed displacement control of that cell, 200 steps and 16 cut-backs, most of them at
//! crack onset). A full switch to dissipation control past the peak (Verhoosel et al. 2009) was
//! tried and not kept: on Petersson's beam its predictor, nearly singular right after the peak,
//! jumped to a compressive equilibrium.
//!
//! **Steps.** The first step has Δλ = `increment`, which fixes the first arc Δl. After a
//! converged step the arc is scaled by √(target/iterations), clamped to [½, 2] (Crisfield's
//! rule), and capped so that the next |Δλ| stays below `increment` (the curve is resolved at
//! least as finely in load as before the peak); a step that fails is retried on a halved arc up
//! to `max_cutbacks` times. The history is rate-independent (rate-dependent laws are refused),
//! so λ is also the run's `time`.
use super::{timed, Clocks, CurvePoint, Progress, RunError, RunOutput, Simulation, Status, StepWork, Summary};
use crate::material::{BulkLaw, CohesiveLaw};
use crate::mesh::Cell;
use crate::model::{CellRole, Model, StepInfo};
use crate::solver::{NewtonSettings, Singularity, SolverError};
use std::time::Instant;

/// The norm the arc is measured in, or the indirect displacement control that replaces it.
#[derive(Debug, Clone, PartialEq)]
pub enum ArcNorm {
    /// Openings u_top − u_bottom of every cohesive node pair (all free DOFs without cohesive cells).
    Openings,
    /// All free DOFs (Crisfield's original cylindrical arc length).
    Displacements,
    /// Indirect displacement control: a relative displacement (e.g. the crack-mouth opening)
    /// grows by the step's increment — a linear constraint instead of the arc.
    Relative(RelativeDisplacement),
}

/// w = (mean u of `to` − mean u of `from`)·`direction`, the controlled quantity of
/// [`ArcNorm::Relative`] (a CMOD: `from`/`to` the two lips of the notch mouth, `direction` across it).
#[derive(Debug, Clone, PartialEq)]
pub struct RelativeDisplacement {
    pub from: Vec<usize>,
    pub to: Vec<usize>,
    /// Unit vector.
    pub direction: [f64; 2],
}

/// Controls of an arc-length run (`[arc_length]`).
#[derive(Debug, Clone, PartialEq)]
pub struct ArcLengthSettings {
    /// Load-factor increment of the first step (fraction of the reference load); also the
    /// largest |Δλ| of a step.
    pub increment: f64,
    /// After the peak, the run ends when |load| < this fraction of the peak.
    pub stop_load_fraction: f64,
    /// Newton iterations aimed at per step (the arc grows after easier steps, shrinks after harder ones).
    pub target_iterations: usize,
    pub norm: ArcNorm,
}

impl Default for ArcLengthSettings {
    fn default() -> Self {
        ArcLengthSettings { increment: 0.02, stop_load_fraction: 0.05, target_iterations: 5, norm: ArcNorm::Openings }
    }
}

/// Where the load–displacement curve of an arc-length run is read: the first `[[load]]` node set
/// and the unit direction of its reference force.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadMeasure {
    pub set: String,
    pub nodes: Vec<usize>,
    pub direction: [f64; 2],
}

/// Why a run cannot go under arc-length control.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArcLengthError {
    #[error("arc-length control is for single-scale runs: the model has {count} two-way linked RVE points")]
    LinkedPoints { count: usize },
    #[error("arc-length control needs rate-independent materials: a viscoelastic bulk law is assigned")]
    ViscoelasticBulk,
    #[error("arc-length control needs rate-independent materials: an Allen–Searcy (viscoelastic) cohesive law is assigned")]
    AllenSearcyCohesive,
    #[error("arc-length control is for single-scale runs: an RVE pool of {points} points is attached")]
    PoolAttached { points: usize },
    #[error("under arc-length control [[bc]] entries are fixed supports: set {set} has {component} = {value}")]
    RampedSupport { set: String, component: &'static str, value: f64 },
    #[error("checkpoints are not supported under arc-length control")]
    Checkpoints,
    #[error("arc length: increment = {0}: expected a finite load-factor increment > 0")]
    Increment(f64),
    #[error("arc length: stop_load_fraction = {0}: expected a fraction in [0, 1)")]
    StopLoadFraction(f64),
    #[error("arc length: target iterations = 0: expected at least 1")]
    TargetIterations,
    #[error("arc length: steps = 0: expected at least 1")]
    NoSteps,
    #[error("arc-length control needs a [[load]] reference load")]
    NoReferenceLoad,
    #[error("arc-length control needs a finite reference load: DOF {dof} (node index {}, {}) is {value}", dof / 2, ["x", "y"][dof % 2])]
    NonFiniteReferenceLoad { dof: usize, value: f64 },
    #[error("arc-length control needs a non-zero reference load on free DOFs: the reference force on set {set} along the load direction is {reference}")]
    ReferenceLoad { set: String, reference: f64 },
    #[error("relative displacement control needs two non-empty node sets: the `{0}` set is empty")]
    EmptyRelativeSet(&'static str),
}

/// Why a model cannot run under arc length, or `None`: external (RVE) points, or a rate-dependent
/// law (viscoelastic bulk, Allen–Searcy), whose response depends on a time step λ does not give.
pub fn arc_length_obstacle(model: &Model) -> Option<ArcLengthError> {
    if model.num_external() > 0 {
        return Some(ArcLengthError::LinkedPoints { count: model.num_external() });
    }
    if model.bulk_laws().iter().any(|l| matches!(l, BulkLaw::Viscoelastic(_))) {
        return Some(ArcLengthError::ViscoelasticBulk);
    }
    if model.cohesive_laws().iter().any(|l| matches!(l, CohesiveLaw::AllenSearcy(_))) {
        return Some(ArcLengthError::AllenSearcyCohesive);
    }
    None
}

/// Released energy below this fraction of the stored energy counts as none (elastic unloading).
const UNLOADING_TOLERANCE: f64 = 1e-9;

/// How a step is sized.
#[derive(Debug, Clone, Copy)]
enum Spec {
    /// The first step: this load-factor increment (it fixes the arc).
    First(f64),
    /// Later steps: this arc radius.
    Arc(f64),
}

/// Reports a curve point; under indirect control (`relative` = g) with the controlled w = g·u.
fn curve_point(out: &mut dyn RunOutput, p: &CurvePoint, relative: Option<&[f64]>, u: &[f64]) -> Result<(), RunError> {
    match relative {
        Some(g) => out.relative_curve_point(p, dotv(g, u)),
        None => out.curve_point(p),
    }
}

/// The state of the path following between steps.
struct Path {
    /// Reference load with the prescribed DOFs zeroed.
    fhat: Vec<f64>,
    /// DOF pairs (top, bottom) whose differences form the norm; empty: all free DOFs.
    pairs: Vec<(usize, usize)>,
    /// Indirect control: the functional g with w = g·u (then `pairs` is unused).
    relative: Option<Vec<f64>>,
    /// The last converged step released energy (damage grew).
    dissipating: bool,
    free: Vec<bool>,
    lambda: f64,
    /// Arc radius of the next step (`None` before the first).
    arc: Option<f64>,
    /// Increment of the last converged step.
    previous: Option<(Vec<f64>, f64)>,
}

impl Path {
    /// Energy released by the step (Δu, Δλ) from the committed `u0` at the current λ: external
    /// work minus the change of stored energy, ½ f̂·(λ₀Δu − Δλ u₀) for laws that unload along the
    /// secant (Gutiérrez 2004; exact for ours at fixed damage, the contact penalty included).
    fn released(&self, u0: &[f64], du: &[f64], dlam: f64) -> f64 {
        0.5 * (self.lambda * dotv(&self.fhat, du) - dlam * dotv(&self.fhat, u0))
    }

    /// Energy stored at the committed state, ½ λ f̂·u₀.
    fn stored(&self, u0: &[f64]) -> f64 {
        0.5 * self.lambda * dotv(&self.fhat, u0)
    }

    fn dot(&self, a: &[f64], b: &[f64]) -> f64 {
        if self.pairs.is_empty() {
            a.iter().zip(b).zip(&self.free).filter(|(_, f)| **f).map(|((x, y), _)| x * y).sum()
        } else {
            self.pairs.iter().map(|&(t, s)| (a[t] - a[s]) * (b[t] - b[s])).sum()
        }
    }

    /// One step as `spec` says. On success the
    /// trial state is left in the model (not committed); returns the iterations, the increment
    /// (Δu, Δλ) and the arc used.
    fn attempt(&self, model: &mut Model, spec: Spec, newton: &NewtonSettings) -> Result<(usize, Vec<f64>, f64, f64), SolverError> {
        let n = model.num_dofs();
        let u0 = model.committed_u().to_vec();
        let mut rhs = vec![0.0; n];
        let f0: Vec<f64> = self.fhat.iter().map(|v| v * self.lambda).collect();
        model.assemble_residual(1.0, &f0, &mut rhs)?;
        let mut uf = self.fhat.clone();
        model.factorize_and_solve(&mut [&mut uf])?;
        let uf_norm = self.dot(&uf, &uf).sqrt();
        if !(uf_norm > 0.0 && uf_norm.is_finite()) {
            return Err(SolverError::Singular(Singularity::ArcLengthNoIncrement));
        }
        // Indirect control: the "arc" is the increment of w = g·u, and w must grow.
        if let Some(g) = &self.relative {
            let gf = dotv(g, &uf);
            let (dlam, dw) = match spec {
                Spec::First(d) => (d, d * gf),
                Spec::Arc(a) => (a / gf, a),
            };
            if !(dw > 0.0 && dlam.is_finite()) {
                return Err(SolverError::Singular(Singularity::ArcLengthNoOpening { rate: gf }));
            }
            return self.iterate(model, &u0, uf, dlam, dw, newton);
        }
        let (dlam, arc) = match spec {
            Spec::First(d) => (d, d * uf_norm),
            Spec::Arc(a) => {
                let sign = match &self.previous {
                    Some((du, dl)) => {
                        let d = self.dot(du, &uf);
                        if d != 0.0 {
                            d.signum()
                        } else {
                            dl.signum()
                        }
                    }
                    None => 1.0,
                };
                (sign * a / uf_norm, a)
            }
        };
        self.iterate(model, &u0, uf, dlam, arc, newton)
    }

    /// Newton from the predictor (Δu, Δλ) = (dlam·uf, dlam) on the constraint of size `arc`
    /// (the arc radius, or the increment of the relative displacement under indirect control).
    fn iterate(&self, model: &mut Model, u0: &[f64], uf: Vec<f64>, mut dlam: f64, arc: f64, newton: &NewtonSettings) -> Result<(usize, Vec<f64>, f64, f64), SolverError> {
        let n = model.num_dofs();
        let mut rhs = vec![0.0; n];
        let mut du: Vec<f64> = uf.iter().map(|v| v * dlam).collect();
        let mut u = u0.to_vec();
        for it in 0..=newton.max_iterations {
            for d in 0..n {
                u[d] = u0[d] + du[d];
            }
            model.set_initial_guess(&u);
            let f: Vec<f64> = self.fhat.iter().map(|v| v * (self.lambda + dlam)).collect();
            let rel = model.assemble_residual(1.0, &f, &mut rhs)?;
            if !rel.is_finite() {
                return Err(SolverError::NonFinite("residual"));
            }
            if rel <= newton.residual_tol || rel == 0.0 {
                return Ok((it, du, dlam, arc));
            }
            if it == newton.max_iterations {
                return Err(SolverError::NotConverged { iterations: it, residual: rel });
            }
            let mut ur = rhs.clone();
            let mut uf = self.fhat.clone();
            model.factorize_and_solve(&mut [&mut ur, &mut uf])?;
            let w: Vec<f64> = du.iter().zip(&ur).map(|(a, b)| a + b).collect();
            let r = match &self.relative {
                // g·(du + ur + r·uf) = arc: linear.
                Some(g) => (arc - dotv(g, &w)) / dotv(g, &uf),
                None => self.root(&du, &w, &uf, arc),
            };
            if !r.is_finite() {
                return Err(SolverError::NonFinite("arc-length constraint"));
            }
            for d in 0..n {
                du[d] = w[d] + r * uf[d];
            }
            dlam += r;
        }
        unreachable!("the loop returns at max_iterations")
    }

    /// The load-factor correction r with ‖w + r·uf‖ = arc (w = du + ur): of the quadratic's two
    /// roots the one whose increment keeps closest to the direction of `du` (Crisfield 1981); the
    /// vertex −b/(2a) when there is no real root.
    fn root(&self, du: &[f64], w: &[f64], uf: &[f64], arc: f64) -> f64 {
        // ‖w + r·uf‖² = arc²: a r² + b r + c = 0.
        let a = self.dot(uf, uf);
        let b = 2.0 * self.dot(uf, w);
        let c = self.dot(w, w) - arc * arc;
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            let q = -0.5 * (b + b.signum() * disc.sqrt());
            let roots = if q != 0.0 { [q / a, c / q] } else { [0.0, 0.0] };
            // The root whose increment keeps closest to the direction of the current one.
            let score = |r: f64| self.dot(du, w) + r * self.dot(du, uf);
            if score(roots[0]) >= score(roots[1]) {
                roots[0]
            } else {
                roots[1]
            }
        } else {
            -b / (2.0 * a)
        }
    }
}

fn dotv(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// DOF pairs (top, bottom) of every active cohesive element's facing nodes (1–4, 2–3), x and y,
/// each pair once.
fn opening_pairs(model: &Model) -> Vec<(usize, usize)> {
    let mut pairs = std::collections::BTreeSet::new();
    for (c, cell) in model.mesh().cells.iter().enumerate() {
        if let (Cell::Cohesive4(n), CellRole::Cohesive(_), true) = (cell, model.roles()[c], model.active()[c]) {
            for (bottom, top) in [(n[0], n[3]), (n[1], n[2])] {
                for comp in 0..2 {
                    pairs.insert((2 * top + comp, 2 * bottom + comp));
                }
            }
        }
    }
    pairs.into_iter().collect()
}

impl Simulation {
    /// The run under arc-length control (see the module documentation).
    pub(super) fn run_arc_length(&mut self, arc: ArcLengthSettings, out: &mut dyn RunOutput, progress: &mut dyn FnMut(&Progress)) -> Result<Summary, RunError> {
        let start = Instant::now();
        let s = self.settings.clone();
        if let Some(why) = arc_length_obstacle(&self.model) {
            return Err(why.into());
        }
        if let Some(pool) = &self.pool {
            return Err(ArcLengthError::PoolAttached { points: pool.infos().len() }.into());
        }
        if let Some(bc) = self.dirichlet.iter().find(|d| d.end_value != 0.0) {
            return Err(ArcLengthError::RampedSupport { set: bc.set.clone(), component: ["ux", "uy"][bc.component], value: bc.end_value }.into());
        }
        if s.resume || s.checkpoint_every.is_some() {
            return Err(ArcLengthError::Checkpoints.into());
        }
        if !(arc.increment > 0.0 && arc.increment.is_finite()) {
            return Err(ArcLengthError::Increment(arc.increment).into());
        }
        if !(0.0..1.0).contains(&arc.stop_load_fraction) {
            return Err(ArcLengthError::StopLoadFraction(arc.stop_load_fraction).into());
        }
        if arc.target_iterations == 0 {
            return Err(ArcLengthError::TargetIterations.into());
        }
        if s.steps == 0 {
            return Err(ArcLengthError::NoSteps.into());
        }
        let measure = self.load_measure.clone().ok_or(ArcLengthError::NoReferenceLoad)?;
        for bc in &self.dirichlet {
            for &n in &bc.nodes {
                self.model.prescribe(2 * n + bc.component, 0.0);
            }
        }
        let free: Vec<bool> = (0..self.model.num_dofs()).map(|d| !self.model.constraints().is_fixed(d)).collect();
        let fhat: Vec<f64> = self.forces_end.iter().zip(&free).map(|(f, &free)| if free { *f } else { 0.0 }).collect();
        if let Some((dof, &value)) = fhat.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ArcLengthError::NonFiniteReferenceLoad { dof, value }.into());
        }
        let reference: f64 = (0..fhat.len() / 2).map(|n| fhat[2 * n] * measure.direction[0] + fhat[2 * n + 1] * measure.direction[1]).sum();
        if reference == 0.0 || !reference.is_finite() {
            return Err(ArcLengthError::ReferenceLoad { set: measure.set.clone(), reference }.into());
        }
        let (pairs, relative) = match &arc.norm {
            ArcNorm::Openings => (opening_pairs(&self.model), None),
            ArcNorm::Displacements => (Vec::new(), None),
            ArcNorm::Relative(r) => {
                let mut g = vec![0.0; self.model.num_dofs()];
                for (nodes, sign, name) in [(&r.from, -1.0, "from"), (&r.to, 1.0, "to")] {
                    if nodes.is_empty() {
                        return Err(ArcLengthError::EmptyRelativeSet(name).into());
                    }
                    for &node in nodes {
                        for c in 0..2 {
                            g[2 * node + c] += sign * r.direction[c] / nodes.len() as f64;
                        }
                    }
                }
                (Vec::new(), Some(g))
            }
        };
        let mut path = Path { fhat, pairs, relative, dissipating: false, free, lambda: 0.0, arc: None, previous: None };
        let displacement =
            |m: &Model| measure.nodes.iter().map(|&n| m.u()[2 * n] * measure.direction[0] + m.u()[2 * n + 1] * measure.direction[1]).sum::<f64>() / measure.nodes.len() as f64;

        let mut summary = Summary::starting(self.model.num_dofs(), 0);
        let mut clocks = Clocks::default();
        // Under indirect control the curve also records the controlled w = g·u.
        if path.relative.is_some() {
            out.records_relative_displacement();
        }
        out.start()?;
        // Under arc length λ may fall: the frame series is indexed by the step number.
        timed(&mut clocks.vtu, || out.global_frame(0, 0.0, &self.model))?;
        curve_point(out, &CurvePoint { step: 0, time: 0.0, displacement: 0.0, load: 0.0 }, path.relative.as_deref(), self.model.u())?;
        timed(&mut clocks.csv, || out.end_step(0))?;
        let mut arc_cap = f64::INFINITY;
        for step in 1..=s.steps {
            let mut info = StepInfo::default();
            // The first step has no arc yet: its cut-backs halve the load increment instead.
            let mut spec = match path.arc {
                None => Spec::First(arc.increment),
                Some(a) => Spec::Arc(a),
            };
            let advanced = loop {
                let attempt = timed(&mut clocks.advance, || path.attempt(&mut self.model, spec, &s.newton)).and_then(|ok| {
                    // Past the peak, a step that releases no energy while the load falls is elastic
                    // unloading — the other equilibrium branch, which the arc can also meet:
                    // refused, and retried on a shorter arc.
                    let released = path.released(self.model.committed_u(), &ok.1, ok.2);
                    if path.dissipating && ok.2 < 0.0 && released <= UNLOADING_TOLERANCE * path.stored(self.model.committed_u()).abs() {
                        return Err(SolverError::Singular(Singularity::ElasticUnloading));
                    }
                    Ok(ok)
                });
                match attempt {
                    Ok(ok) => break Ok(ok),
                    Err(e) => {
                        self.model.revert_trial();
                        if info.cutbacks >= s.newton.max_cutbacks {
                            break Err(e);
                        }
                        info.cutbacks += 1;
                        spec = match spec {
                            Spec::First(d) => Spec::First(0.5 * d),
                            Spec::Arc(a) => Spec::Arc(0.5 * a),
                        };
                    }
                }
            };
            let (iterations, du, dlam, used) = match advanced {
                Ok(v) => v,
                Err(e) => {
                    summary.status = Status::NotConverged;
                    summary.messages.push(format!("step {step} (λ = {:.6}): {e} after {} arc cut-backs", path.lambda, info.cutbacks));
                    break;
                }
            };
            if path.relative.is_none() {
                let released = path.released(self.model.committed_u(), &du, dlam);
                path.dissipating = released > UNLOADING_TOLERANCE * path.stored(self.model.committed_u()).abs();
            }
            path.lambda += dlam;
            let f: Vec<f64> = path.fhat.iter().map(|v| v * path.lambda).collect();
            self.model.set_external_forces(&f);
            // Without RVE points committing cannot fail; if it did, the step would not be taken.
            if let Err(e) = self.model.commit_trial(dlam) {
                summary.status = Status::NotConverged;
                summary.messages.push(format!("step {step} (λ = {:.6}): {e}", path.lambda));
                break;
            }
            info.iterations = iterations;
            info.substeps = 1;
            // Next arc: Crisfield's √(target/iterations), within [½, 2], no growth after a cut-back,
            // and capped so that |Δλ| stays below the first increment.
            let mut factor = (arc.target_iterations as f64 / iterations.max(1) as f64).sqrt().clamp(0.5, 2.0);
            if info.cutbacks > 0 {
                factor = factor.min(1.0);
            }
            if dlam != 0.0 {
                arc_cap = used * arc.increment / dlam.abs();
            }
            path.arc = Some((used * factor).min(arc_cap.max(used * 0.5)));
            path.previous = Some((du, dlam));

            summary.steps_completed = step;
            summary.iterations.push(iterations);
            summary.cutbacks += info.cutbacks;
            let load = path.lambda * reference;
            if load.abs() > summary.peak_load.abs() {
                summary.peak_load = load;
            }
            let lam = path.lambda;
            curve_point(out, &CurvePoint { step, time: lam, displacement: displacement(&self.model), load }, path.relative.as_deref(), self.model.u())?;
            out.step_work(&StepWork { step, time: lam, iterations, cutbacks: info.cutbacks, rve: None })?;
            let below = load.abs() < arc.stop_load_fraction * summary.peak_load.abs();
            if step % s.vtk_every.max(1) == 0 || step == s.steps || below {
                timed(&mut clocks.vtu, || out.global_frame(step, step as f64, &self.model))?;
            }
            timed(&mut clocks.csv, || out.end_step(step))?;
            progress(&Progress { step, steps: s.steps, time: lam, info, load, eliminated_total: 0, rves: 0 });
            if below {
                summary.messages.push(format!("step {step}: load {load:.4e} below {} of the peak {:.4e}", arc.stop_load_fraction, summary.peak_load));
                break;
            }
        }
        if summary.status == Status::Completed && summary.messages.is_empty() {
            summary.messages.push(format!("arc length: the step limit ({}) was reached", s.steps));
        }
        summary.peak_load = summary.peak_load.abs();
        summary.wall_seconds = start.elapsed().as_secs_f64();
        summary.timing = clocks.timing(summary.wall_seconds, None, None);
        out.summary(&summary)?;
        Ok(summary)
    }
}
