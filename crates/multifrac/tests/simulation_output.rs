//! The stepping loop talks to its output only through `RunOutput` (issue #16): an in-memory sink
//! sees every record in the order the loop's documented rules give, the results directory holds
//! the files of the README's "Outputs of a run", a run resumed from a checkpoint reports what the
//! uninterrupted run reported, and each typed `RunError` comes from its trigger.
//!
//! Sources of the expectations (none is read off program output):
//! - Order and content of the records: the rules documented on `RunSettings` and in the README
//!   table — step 0 holds the initial frame, the origin of the curve and the virgin C* of every
//!   linked point; every converged step one curve point and one work row, the tangent and
//!   bifurcation check of every live linked point, det Q(θ) of watched points every `vtk_every`
//!   steps and of a point when it localizes, an RVE frame of every eliminated point and of
//!   watched points every `vtk_every` steps, a global frame every `vtk_every` steps, at the last
//!   step and at a step that eliminates; a localized point is no longer reported afterwards.
//! - The scripted points are linear elastic (plane strain, E = 100, ν = 0.25) and report, from
//!   a chosen step on, a committed C* scaled by 1e-3: det Q is quadratic in C, so its ratio to
//!   the virgin det Q is 1e-6 ≤ the 0.01 tolerance — localized; the other points keep ratio 1.
//! - Load before the elimination: a 1 × 1 square stretched to ux = 1e-3 on Right (Left ux = 0,
//!   one corner uy = 0) is in uniaxial stress; plane strain gives σxx = E/(1 − ν²)·εxx, so the
//!   reaction is E/(1 − ν²)·ux(t)·height; the CST represents the uniform state exactly, so only
//!   round-off is left (1e-9 relative).
//! - File names and CSV headers: the README's "Outputs of a run" and DESIGN.md §4, typed here as
//!   literals (not taken from `io::layout`).
mod common;
use multifrac::bifurcation::LocalizationCheck;
use multifrac::checkpoint::Checkpoint;
use multifrac::dof::dof;
use multifrac::material::{AllenSearcy, BulkLaw, BulkResponse, CohesiveLaw, Viscoelastic};
use multifrac::mesh::Mesh;
use multifrac::model::{CellRole, Model, ModelSpec, PointPool};
use multifrac::multiscale::{LinkedPool, PointInfo, PointState};
use multifrac::simulation::{
    ArcLengthError, ArcLengthSettings, ArcNorm, BifurcationRecord, Control, CurvePoint, DetQCurve, Dirichlet, Elimination, LoadMeasure, OutputCursor, RelativeDisplacement,
    ResultsDir, RunError, RunOutput, RunSettings, Simulation, Status, StepWork, StoredCheckpoint, Summary, TangentRecord,
};
use multifrac::solver::{NewtonSettings, PoolError};
use multifrac::voigt::{isotropic_tangent, Plane, Strain, Tangent};
use std::path::{Path, PathBuf};

const E: f64 = 100.0;
const NU: f64 = 0.25;
const PULL: f64 = 1e-3;
const STEPS: usize = 5;
/// Points are labelled 100, 101, … in pool order (point i sits on cell i).
const LABEL0: u64 = 100;
/// The point that localizes, and from which step on.
const LOCALIZING: usize = 0;
const LOCALIZES_AT: usize = 3;
/// A watched point (it never localizes).
const WATCHED: usize = 5;
const VTK_EVERY: usize = 2;

/// Everything a sink is told, in order (frames and records reduced to what identifies them).
#[derive(Debug, Clone, PartialEq)]
enum Event {
    Start,
    Resume { cursor: OutputCursor, time: f64 },
    Curve(CurvePoint),
    Work(StepWork),
    Tangent { step: usize, element: u64, tangent: Tangent },
    Bifurcation { step: usize, element: u64, det_ratio: f64 },
    DetQ { step: usize, element: u64 },
    Elimination(Elimination),
    GlobalFrame { step: usize, time: f64 },
    RveFrame { step: usize, element: u64 },
    EndStep(usize),
    Checkpoint(usize),
    Summary { status: Status, steps_completed: usize },
}

/// An in-memory sink: its cursor is the number of events so far; it keeps every checkpoint and
/// resumes from `resume_from`.
#[derive(Default)]
struct Memory {
    events: Vec<Event>,
    checkpoints: Vec<Checkpoint>,
    resume_from: Option<Checkpoint>,
    summary: Option<Summary>,
}

impl RunOutput for Memory {
    fn start(&mut self) -> Result<(), RunError> {
        self.events.push(Event::Start);
        Ok(())
    }
    fn load_checkpoint(&mut self, _config_hash: u64) -> Result<StoredCheckpoint, RunError> {
        Ok(StoredCheckpoint { checkpoint: self.resume_from.clone().expect("a checkpoint to resume from"), location: "memory".into() })
    }
    fn resume(&mut self, cursor: &OutputCursor, time: f64) -> Result<(), RunError> {
        self.events.truncate(cursor.csv_lengths[0] as usize);
        self.events.push(Event::Resume { cursor: cursor.clone(), time });
        Ok(())
    }
    fn curve_point(&mut self, p: &CurvePoint) -> Result<(), RunError> {
        self.events.push(Event::Curve(*p));
        Ok(())
    }
    fn step_work(&mut self, w: &StepWork) -> Result<(), RunError> {
        self.events.push(Event::Work(*w));
        Ok(())
    }
    fn tangent(&mut self, r: &TangentRecord) -> Result<(), RunError> {
        self.events.push(Event::Tangent { step: r.step, element: r.element, tangent: r.tangent });
        Ok(())
    }
    fn bifurcation(&mut self, r: &BifurcationRecord) -> Result<(), RunError> {
        self.events.push(Event::Bifurcation { step: r.step, element: r.element, det_ratio: r.det_ratio });
        Ok(())
    }
    fn det_q_curve(&mut self, c: &DetQCurve) -> Result<(), RunError> {
        assert!(!c.samples.is_empty(), "an empty det Q curve at step {}", c.step);
        self.events.push(Event::DetQ { step: c.step, element: c.element });
        Ok(())
    }
    fn elimination(&mut self, e: &Elimination) -> Result<(), RunError> {
        self.events.push(Event::Elimination(*e));
        Ok(())
    }
    fn global_frame(&mut self, step: usize, time: f64, _model: &Model) -> Result<(), RunError> {
        self.events.push(Event::GlobalFrame { step, time });
        Ok(())
    }
    fn rve_frame(&mut self, step: usize, _time: f64, element: u64, _pool: &mut dyn LinkedPool, _index: usize) -> Result<(), RunError> {
        self.events.push(Event::RveFrame { step, element });
        Ok(())
    }
    fn end_step(&mut self, step: usize) -> Result<(), RunError> {
        self.events.push(Event::EndStep(step));
        Ok(())
    }
    fn cursor(&self) -> Result<OutputCursor, RunError> {
        Ok(OutputCursor { csv_lengths: vec![self.events.len() as u64], rve_series: Vec::new() })
    }
    fn save_checkpoint(&mut self, checkpoint: &Checkpoint) -> Result<(), RunError> {
        self.events.push(Event::Checkpoint(checkpoint.step));
        self.checkpoints.push(checkpoint.clone());
        Ok(())
    }
    fn summary(&mut self, summary: &Summary) -> Result<(), RunError> {
        self.events.push(Event::Summary { status: summary.status, steps_completed: summary.steps_completed });
        self.summary = Some(summary.clone());
        Ok(())
    }
}

fn elastic() -> Tangent {
    isotropic_tangent(Plane::Strain, E, NU)
}

/// Linear elastic points; point `LOCALIZING` reports C*·1e-3 from its `LOCALIZES_AT`-th commit on.
struct Scripted {
    trial: Vec<BulkResponse>,
    committed: Vec<BulkResponse>,
    localized: Vec<bool>,
    commits: usize,
}

impl Scripted {
    fn new(n: usize) -> Scripted {
        let zero = BulkResponse { stress: Strain::zeros(), szz: 0.0, tangent: elastic() };
        Scripted { trial: vec![zero; n], committed: vec![zero; n], localized: vec![false; n], commits: 0 }
    }
}

impl PointPool for Scripted {
    fn evaluate(&mut self, strains: &[Strain], _dt: f64, out: &mut [BulkResponse]) -> Result<(), PoolError> {
        let c = elastic();
        for ((e, o), t) in strains.iter().zip(out.iter_mut()).zip(self.trial.iter_mut()) {
            *o = BulkResponse { stress: c * e, szz: 0.0, tangent: c };
            *t = *o;
        }
        Ok(())
    }
    fn commit(&mut self) -> Result<(), PoolError> {
        self.committed.clone_from(&self.trial);
        self.commits += 1;
        Ok(())
    }
    fn revert(&mut self) {}
}

impl LinkedPool for Scripted {
    fn infos(&self) -> Vec<PointInfo> {
        (0..self.committed.len())
            .map(|i| {
                let mut committed = self.committed[i];
                if i == LOCALIZING && self.commits >= LOCALIZES_AT {
                    committed.tangent = elastic() * 1e-3;
                }
                PointInfo { cell: i, label: LABEL0 + i as u64, localized: self.localized[i], committed, initial_tangent: elastic() }
            })
            .collect()
    }
    fn mark_localized(&mut self, i: usize) {
        self.localized[i] = true;
    }
    fn write_rve_vtu(&mut self, i: usize, path: &Path) -> Result<(), PoolError> {
        std::fs::write(path, format!("point {i}"))
            .map_err(|source| PoolError::Output { element: i as u64, source: multifrac::mesh::MeshError::Io { path: path.display().to_string(), source } })
    }
    fn save_states(&mut self) -> Result<Vec<PointState>, PoolError> {
        Ok(Vec::new())
    }
    fn restore_states(&mut self, _states: &[PointState]) -> Result<(), PoolError> {
        Ok(())
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac-simulation-output-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn settings(out_dir: &Path) -> RunSettings {
    RunSettings {
        end_time: 1.0,
        steps: STEPS,
        control: Control::Time,
        adaptive: None,
        newton: NewtonSettings::default(),
        localization: None,
        stop: Default::default(),
        out_dir: out_dir.to_path_buf(),
        vtk_every: VTK_EVERY,
        watch: Vec::new(),
        checkpoint_every: None,
        resume: false,
        config_hash: 7,
    }
}

/// The 1 × 1 square of 2 × 2 × 2 triangles.
fn mesh() -> Mesh {
    common::rectangle(2, 2, 0.0, 0.0, 1.0, 1.0)
}

/// The square: Left ux = 0, the bottom-left corner uy = 0, Right pulled to ux = `PULL`; every
/// cell is a linked point (`linked`) or elastic bulk.
fn square(linked: bool, out_dir: &Path) -> Simulation {
    let mesh = mesh();
    let n = mesh.num_cells();
    let (left, right) = (mesh.node_sets["Left"].clone(), mesh.node_sets["Right"].clone());
    let corner = vec![left[0]];
    let roles: Vec<CellRole> = (0..n).map(|c| if linked { CellRole::External(c) } else { CellRole::Bulk(0) }).collect();
    let bulk = if linked { vec![] } else { vec![BulkLaw::elastic(E, NU).unwrap()] };
    let model = Model::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 1.0, bulk_laws: bulk, cohesive_laws: vec![], roles }, None).unwrap();
    let dirichlet = vec![
        Dirichlet { set: "Left".into(), nodes: left, component: 0, end_value: 0.0 },
        Dirichlet { set: "Corner".into(), nodes: corner, component: 1, end_value: 0.0 },
        Dirichlet { set: "Right".into(), nodes: right, component: 0, end_value: PULL },
    ];
    let forces_end = vec![0.0; model.num_dofs()];
    let pool: Option<Box<dyn LinkedPool>> = if linked { Some(Box::new(Scripted::new(n))) } else { None };
    let mut settings = settings(out_dir);
    if linked {
        settings.localization = Some(LocalizationCheck::new(0.01).unwrap());
        settings.watch = vec![LABEL0 + WATCHED as u64];
    }
    Simulation { model, pool, dirichlet, forces_end, load_measure: None, settings }
}

/// The events the documented rules give for the linked square (8 points, see the header).
fn expected_linked_events() -> Vec<Event> {
    let n = 8;
    let label = |i: usize| LABEL0 + i as u64;
    let dt = 1.0 / STEPS as f64;
    let mut ev = vec![Event::Start, Event::GlobalFrame { step: 0, time: 0.0 }, Event::Curve(CurvePoint { step: 0, time: 0.0, displacement: 0.0, load: 0.0 })];
    ev.extend((0..n).map(|i| Event::Tangent { step: 0, element: label(i), tangent: elastic() }));
    ev.push(Event::EndStep(0));
    for step in 1..=STEPS {
        let t = step as f64 * dt;
        ev.push(Event::Curve(CurvePoint { step, time: t, displacement: f64::NAN, load: f64::NAN }));
        ev.push(Event::Work(StepWork { step, time: t, iterations: usize::MAX, cutbacks: 0, rve: None }));
        let live: Vec<usize> = (0..n).filter(|&i| !(i == LOCALIZING && step > LOCALIZES_AT)).collect();
        let localizes = |i: usize| i == LOCALIZING && step == LOCALIZES_AT;
        let softened = |i: usize| i == LOCALIZING && step >= LOCALIZES_AT;
        ev.extend(live.iter().map(|&i| Event::Tangent { step, element: label(i), tangent: if softened(i) { elastic() * 1e-3 } else { elastic() } }));
        for &i in &live {
            ev.push(Event::Bifurcation { step, element: label(i), det_ratio: if softened(i) { 1e-6 } else { 1.0 } });
            if localizes(i) || (i == WATCHED && step % VTK_EVERY == 0) {
                ev.push(Event::DetQ { step, element: label(i) });
            }
        }
        let eliminates = live.iter().any(|&i| localizes(i));
        if eliminates {
            ev.push(Event::RveFrame { step, element: label(LOCALIZING) });
            ev.push(Event::Elimination(Elimination { step, time: t, element: label(LOCALIZING) }));
        }
        if step % VTK_EVERY == 0 {
            ev.push(Event::RveFrame { step, element: label(WATCHED) });
        }
        if step % VTK_EVERY == 0 || step == STEPS || eliminates {
            ev.push(Event::GlobalFrame { step, time: t });
        }
        ev.push(Event::EndStep(step));
    }
    ev.push(Event::Summary { status: Status::Completed, steps_completed: STEPS });
    ev
}

/// Compares events; in curve points and work rows of steps ≥ 1 the NaN / MAX placeholders of
/// `expected` are filled from `actual` (checked separately), all other fields must be equal.
fn assert_events(actual: &[Event], expected: &[Event]) {
    let fill = |e: &Event, a: &Event| match (e, a) {
        (Event::Curve(x), Event::Curve(y)) if x.load.is_nan() => Event::Curve(CurvePoint { displacement: y.displacement, load: y.load, ..*x }),
        (Event::Work(x), Event::Work(y)) if x.iterations == usize::MAX => Event::Work(StepWork { iterations: y.iterations, ..*x }),
        _ => e.clone(),
    };
    for (k, (a, e)) in actual.iter().zip(expected).enumerate() {
        let e = fill(e, a);
        assert!(*a == e || approx(a, &e), "event {k}: got {a:?}, expected {e:?}\nall events: {actual:#?}");
    }
    assert_eq!(actual.len(), expected.len(), "number of events; all events: {actual:#?}");
}

/// det Q ratios and tangents equal up to round-off (1e-12 relative: the ratio of two determinants
/// of the same tangent is 1 to a few ulps, 1e-6 for the scaled one).
fn approx(a: &Event, e: &Event) -> bool {
    match (a, e) {
        (Event::Bifurcation { step: s1, element: l1, det_ratio: r1 }, Event::Bifurcation { step: s2, element: l2, det_ratio: r2 }) => {
            s1 == s2 && l1 == l2 && (r1 - r2).abs() <= 1e-12 * r2.abs()
        }
        _ => false,
    }
}

#[test]
fn the_loop_reports_every_step_and_frame_to_the_sink_in_order() {
    let dir = scratch("order");
    let mut sim = square(true, &dir);
    let mut out = Memory::default();
    let mut progressed = Vec::new();
    let summary = sim.run_with(&mut out, &mut |p| progressed.push(p.step)).unwrap();
    assert_events(&out.events, &expected_linked_events());
    assert_eq!(progressed, (1..=STEPS).collect::<Vec<_>>());
    assert_eq!(summary.eliminated, vec![LABEL0 + LOCALIZING as u64]);
    assert_eq!(summary.first_localization_step, Some(LOCALIZES_AT));
    assert_eq!(out.summary.as_ref(), Some(&summary));
    // Curve points before the elimination: uniaxial stress (header).
    for e in &out.events {
        if let Event::Curve(p) = e {
            let u = PULL * p.time;
            assert!((p.displacement - u).abs() <= 1e-15, "step {}: displacement {} vs {u}", p.step, p.displacement);
            if p.step < LOCALIZES_AT {
                let load = E / (1.0 - NU * NU) * u;
                assert!((p.load - load).abs() <= 1e-9 * load.abs().max(1e-300), "step {}: load {} vs {load}", p.step, p.load);
            }
        }
    }
    assert!(!dir.exists(), "the in-memory run wrote into settings.out_dir");
}

/// The README's CSV rows of `file` in `dir` (header checked, returned split).
fn csv(dir: &Path, file: &str, header: &str) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(header), "{file} header");
    lines.map(|l| l.split(',').map(str::to_string).collect()).collect()
}

fn pvd_files(path: &Path) -> Vec<String> {
    multifrac::io::read_pvd(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).into_iter().map(|(_, f)| f).collect()
}

#[test]
fn the_results_directory_holds_the_documented_files() {
    let dir = scratch("files");
    let mut sim = square(true, &dir);
    sim.run(&mut |_| {}).unwrap();
    let (n, eliminated, watched) = (8, LABEL0 + LOCALIZING as u64, LABEL0 + WATCHED as u64);

    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["steps_completed"], STEPS);
    assert_eq!(summary["eliminated"], serde_json::json!([eliminated]));
    assert_eq!(summary["first_localization_step"], LOCALIZES_AT);
    assert!(summary["peak_load"].as_f64().unwrap() > 0.0 && summary["wall_seconds"].is_number());
    for key in [
        "total",
        "global_solve",
        "rve_pool",
        "rve_solve_summed",
        "rve_tangent_summed",
        "rve_failed_summed",
        "localization",
        "vtu",
        "csv",
        "checkpoint",
        "rve_evaluations",
        "rve_newton_iterations",
        "rve_factorizations",
    ] {
        assert!(summary["timing"].get(key).is_some(), "summary.json timing lacks {key}");
    }

    let curve = csv(&dir, "load_displacement.csv", "step,time,displacement,load");
    assert_eq!(curve.iter().map(|r| r[0].parse::<usize>().unwrap()).collect::<Vec<_>>(), (0..=STEPS).collect::<Vec<_>>());
    // Every live point each step, the virgin C* at step 0; the eliminated point not after its step.
    let tangents = csv(&dir, "tangents.csv", "step,time,element,C11,C12,C13,C21,C22,C23,C31,C32,C33");
    assert_eq!(tangents.len(), n * (LOCALIZES_AT + 1) + (n - 1) * (STEPS - LOCALIZES_AT));
    assert!(tangents.iter().all(|r| r.len() == 12));
    let bifurcation = csv(&dir, "bifurcation.csv", "step,time,element,det_min,theta_min_deg,det_ratio");
    assert_eq!(bifurcation.len(), n * LOCALIZES_AT + (n - 1) * (STEPS - LOCALIZES_AT));
    let curves = csv(&dir, "bifurcation_curves.csv", "step,time,element,theta_deg,detQ");
    let mut curve_keys: Vec<(String, String)> = curves.iter().map(|r| (r[0].clone(), r[2].clone())).collect();
    curve_keys.dedup();
    assert_eq!(curve_keys, [(2, watched), (3, eliminated), (4, watched)].map(|(s, l)| (s.to_string(), l.to_string())));
    let elim = csv(&dir, "eliminated.csv", "step,time,element");
    assert_eq!(elim.len(), 1);
    assert_eq!((elim[0][0].as_str(), elim[0][2].as_str()), (LOCALIZES_AT.to_string().as_str(), eliminated.to_string().as_str()));
    let work = csv(&dir, "solver_steps.csv", "step,time,global_iterations,cutbacks,rve_evaluations,rve_newton_iterations,rve_factorizations");
    assert_eq!(work.len(), STEPS);
    // This pool cannot tell its RVE cost: the RVE fields are empty.
    assert!(work.iter().all(|r| r[4..].iter().all(String::is_empty)), "{work:?}");

    let global: Vec<String> = [0, 2, 3, 4, 5].iter().map(|s| format!("vtk/global_{s:05}.vtu")).collect();
    assert_eq!(pvd_files(&dir.join("global.pvd")), global);
    for f in &global {
        assert!(multifrac::io::read_vtu(&dir.join(f)).is_ok(), "{f} is not a readable VTU");
    }
    let rve_watched = vec![format!("vtk/rve_{watched}_00002.vtu"), format!("vtk/rve_{watched}_00004.vtu")];
    assert_eq!(pvd_files(&dir.join(format!("rve_{watched}.pvd"))), rve_watched);
    assert_eq!(pvd_files(&dir.join(format!("rve_{eliminated}.pvd"))), vec![format!("vtk/rve_{eliminated}_00003.vtu")]);
    for f in rve_watched.iter().chain([&format!("vtk/rve_{eliminated}_00003.vtu")]) {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    assert!(!dir.join("checkpoint.bin").exists(), "no checkpoint was asked for");
}

/// Summary without its wall times (a resumed run takes other times).
fn untimed(s: &Summary) -> Summary {
    Summary { wall_seconds: 0.0, timing: Default::default(), ..s.clone() }
}

#[test]
fn a_run_resumed_from_a_checkpoint_reports_what_the_uninterrupted_run_reported() {
    let dir = scratch("resume");
    let with_checkpoints = |resume: bool| {
        let mut sim = square(false, &dir);
        sim.settings.steps = 6;
        sim.settings.checkpoint_every = Some(2);
        sim.settings.resume = resume;
        sim
    };
    let mut full = Memory::default();
    with_checkpoints(false).run_with(&mut full, &mut |_| {}).unwrap();
    assert_eq!(full.checkpoints.iter().map(|c| c.step).collect::<Vec<_>>(), vec![2, 4, 6]);

    // Continue from the step-4 checkpoint, with the events the sink held when it was taken.
    let ck = full.checkpoints[1].clone();
    let mut resumed = Memory { events: full.events[..ck.csv_lengths[0] as usize].to_vec(), resume_from: Some(ck.clone()), ..Memory::default() };
    with_checkpoints(true).run_with(&mut resumed, &mut |_| {}).unwrap();
    let k = ck.csv_lengths[0] as usize;
    assert_eq!(resumed.events[k], Event::Resume { cursor: OutputCursor { csv_lengths: vec![k as u64], rve_series: vec![] }, time: ck.model.time });
    // The cursor was taken before the checkpoint was saved: in its place the full run has the
    // checkpoint's own event. Bit for bit: f64 fields compare with ==.
    let mut continued = resumed.events.clone();
    continued[k] = Event::Checkpoint(ck.step);
    assert_eq!(continued, full.events);
    assert_eq!(untimed(resumed.summary.as_ref().unwrap()), untimed(full.summary.as_ref().unwrap()));
    assert!(!dir.exists());
}

#[test]
fn steps_and_time_are_checked() {
    for (steps, end_time) in [(0, 1.0), (5, 0.0), (5, -1.0), (5, f64::NAN), (5, f64::INFINITY)] {
        let dir = scratch("steps");
        let mut sim = square(false, &dir);
        sim.settings.steps = steps;
        sim.settings.end_time = end_time;
        let err = sim.run_with(&mut Memory::default(), &mut |_| {}).unwrap_err();
        assert!(matches!(err, RunError::InvalidSteps { steps: s, end_time: t } if s == steps && (t == end_time || t.is_nan() && end_time.is_nan())), "{err}");
        assert!(err.to_string().contains(&format!("steps = {steps}")) && err.to_string().contains(&format!("time = {end_time}")), "{err}");
    }
}

#[test]
fn a_checkpoint_with_a_damaged_output_cursor_is_refused() {
    let dir = scratch("cursor");
    let mut sim = square(false, &dir);
    sim.settings.checkpoint_every = Some(1);
    sim.settings.steps = 1;
    sim.run(&mut |_| {}).unwrap();
    let path = dir.join("checkpoint.bin");
    let mut ck = Checkpoint::read(&path, 7).unwrap();
    // The README lists six CSV files; drop one length.
    assert_eq!(ck.csv_lengths.len(), 6);
    ck.csv_lengths.pop();
    ck.write(&path).unwrap();
    let mut sim = square(false, &dir);
    sim.settings.resume = true;
    let err = sim.run(&mut |_| {}).unwrap_err();
    assert!(matches!(&err, RunError::CheckpointCursor { found: 5, expected: 6, path: p } if p.ends_with("checkpoint.bin")), "{err}");
    assert!(err.to_string().contains("5 CSV file lengths") && err.to_string().contains("6 CSV files"), "{err}");
}

/// The square under arc length: fixed supports, reference force 1 on Right along x.
fn arc_square(dir: &Path) -> Simulation {
    let mut sim = square(false, dir);
    sim.dirichlet.pop();
    let right = mesh().node_sets["Right"].clone();
    for &n in &right {
        sim.forces_end[dof(n, 0)] = 1.0 / right.len() as f64;
    }
    sim.load_measure = Some(LoadMeasure { set: "Right".into(), nodes: right, direction: [1.0, 0.0] });
    sim.settings.control = Control::ArcLength(ArcLengthSettings { norm: ArcNorm::Displacements, ..Default::default() });
    sim
}

fn arc_error(sim: &mut Simulation) -> ArcLengthError {
    match sim.run_with(&mut Memory::default(), &mut |_| {}) {
        Err(RunError::ArcLength(e)) => e,
        other => panic!("expected an arc-length error, got {:?}", other.map(|s| s.status)),
    }
}

fn set_arc(sim: &mut Simulation, f: impl FnOnce(&mut ArcLengthSettings)) {
    let Control::ArcLength(a) = &mut sim.settings.control else { unreachable!("arc_square is under arc length") };
    f(a);
}

#[test]
fn each_arc_length_error_comes_from_its_trigger() {
    let dir = scratch("arc");
    // The untouched case runs: the triggers below are what makes each fail.
    let ok = arc_square(&dir).run_with(&mut Memory::default(), &mut |_| {}).unwrap();
    assert!(ok.steps_completed > 0);

    let mut linked = square(true, &dir);
    linked.pool = None;
    linked.settings.control = arc_square(&dir).settings.control;
    assert_eq!(arc_error(&mut linked), ArcLengthError::LinkedPoints { count: 8 });

    let with_laws = |bulk: BulkLaw, cohesive: Vec<CohesiveLaw>| {
        let mut sim = arc_square(&dir);
        let mesh = mesh();
        let roles = vec![CellRole::Bulk(0); mesh.num_cells()];
        sim.model = Model::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 1.0, bulk_laws: vec![bulk], cohesive_laws: cohesive, roles }, None).unwrap();
        sim
    };
    let viscoelastic = BulkLaw::Viscoelastic(Viscoelastic::new(E, vec![(E, 1.0)], NU).unwrap());
    assert_eq!(arc_error(&mut with_laws(viscoelastic, vec![])), ArcLengthError::ViscoelasticBulk);
    let allen_searcy = CohesiveLaw::AllenSearcy(AllenSearcy::new(1.0, 1.0, [0.0, 0.0], 1.0, vec![(2.0, 0.5)], 1.0, 1.0, 1e3).unwrap());
    assert_eq!(arc_error(&mut with_laws(BulkLaw::elastic(E, NU).unwrap(), vec![allen_searcy])), ArcLengthError::AllenSearcyCohesive);

    let mut pooled = arc_square(&dir);
    pooled.pool = Some(Box::new(Scripted::new(0)));
    assert_eq!(arc_error(&mut pooled), ArcLengthError::PoolAttached { points: 0 });

    let mut ramped = arc_square(&dir);
    ramped.dirichlet[0].end_value = 0.5;
    let e = arc_error(&mut ramped);
    assert_eq!(e, ArcLengthError::RampedSupport { set: "Left".into(), component: "ux", value: 0.5 });
    assert!(e.to_string().contains("set Left has ux = 0.5"), "{e}");

    for (every, resume) in [(Some(1), false), (None, true)] {
        let mut sim = arc_square(&dir);
        (sim.settings.checkpoint_every, sim.settings.resume) = (every, resume);
        assert_eq!(arc_error(&mut sim), ArcLengthError::Checkpoints);
    }

    for bad in [0.0, -0.1, f64::INFINITY] {
        let mut sim = arc_square(&dir);
        set_arc(&mut sim, |a| a.increment = bad);
        assert_eq!(arc_error(&mut sim), ArcLengthError::Increment(bad));
    }
    let mut sim = arc_square(&dir);
    set_arc(&mut sim, |a| a.increment = f64::NAN);
    assert!(matches!(arc_error(&mut sim), ArcLengthError::Increment(v) if v.is_nan()));
    for bad in [1.0, -0.01] {
        let mut sim = arc_square(&dir);
        set_arc(&mut sim, |a| a.stop_load_fraction = bad);
        let e = arc_error(&mut sim);
        assert_eq!(e, ArcLengthError::StopLoadFraction(bad));
        assert!(e.to_string().contains(&format!("stop_load_fraction = {bad}")), "{e}");
    }
    let mut sim = arc_square(&dir);
    set_arc(&mut sim, |a| a.target_iterations = 0);
    assert_eq!(arc_error(&mut sim), ArcLengthError::TargetIterations);
    let mut sim = arc_square(&dir);
    sim.settings.steps = 0;
    assert_eq!(arc_error(&mut sim), ArcLengthError::NoSteps);

    let mut sim = arc_square(&dir);
    sim.load_measure = None;
    assert_eq!(arc_error(&mut sim), ArcLengthError::NoReferenceLoad);
    // A NaN force on a free DOF (x of a Right node, which is not supported).
    let mut sim = arc_square(&dir);
    let free = dof(mesh().node_sets["Right"][1], 0);
    sim.forces_end[free] = f64::NAN;
    assert!(matches!(arc_error(&mut sim), ArcLengthError::NonFiniteReferenceLoad { dof, value } if dof == free && value.is_nan()));
    // The force acts across the load direction only: no reference along it.
    let mut sim = arc_square(&dir);
    sim.load_measure.as_mut().unwrap().direction = [0.0, 1.0];
    assert_eq!(arc_error(&mut sim), ArcLengthError::ReferenceLoad { set: "Right".into(), reference: 0.0 });

    let top = mesh().node_sets["Top"].clone();
    for (from, to, which) in [(vec![], top.clone(), "from"), (top, vec![], "to")] {
        let mut sim = arc_square(&dir);
        set_arc(&mut sim, |a| a.norm = ArcNorm::Relative(RelativeDisplacement { from, to, direction: [1.0, 0.0] }));
        assert_eq!(arc_error(&mut sim), ArcLengthError::EmptyRelativeSet(which));
    }
    assert!(!dir.exists());
}

// Source: the RunOutput contract (simulation/output.rs) — a record needs an open results
// directory, and a library call out of order is an error of the call, never a panic.
// Setup: a fresh ResultsDir in a temporary directory, no start or resume.
// Expected: a curve point, an end of step and the cursor are each RunError::OutputNotOpen, and
// nothing is written into the directory.
#[test]
fn a_record_before_start_is_an_error_not_a_panic() {
    let dir = std::env::temp_dir().join(format!("multifrac_output_not_open_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut out = ResultsDir::new(&dir);
    let point = CurvePoint { step: 1, time: 0.1, displacement: 0.0, load: 0.0 };
    assert!(matches!(out.curve_point(&point), Err(RunError::OutputNotOpen)));
    assert!(matches!(out.end_step(1), Err(RunError::OutputNotOpen)));
    assert!(matches!(out.cursor(), Err(RunError::OutputNotOpen)));
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "nothing written before start");
    std::fs::remove_dir_all(&dir).unwrap();
}
