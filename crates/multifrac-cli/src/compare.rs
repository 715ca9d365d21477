//! `multifrac compare RUN_A RUN_B … [--labels A,B,…] --out DIR`: several finished runs of
//! the same specimen side by side (FE² against a direct numerical simulation of the same
//! microstructure). Writes `DIR/load_displacement_compare.png/.svg` (all curves on one chart)
//! and `DIR/compare.json`; prints a table. The first run is the reference of every relative
//! difference.
//!
//! Per run, from its results directory: `summary.json` (status, steps, wall seconds, global
//! DOFs, linked points), `load_displacement.csv` (peak load, its displacement, the secant
//! stiffness of the first step; whether the load fell after its maximum) and, for FE² runs, the DOFs of one RVE from the point count
//! of a watched RVE's `vtk/rve_*.vtu` (2 per node; null when no RVE was watched).
use crate::api::{Error, Result};
use crate::input::BadInput;
use crate::output::out;
use multifrac_plot::PlotError;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// What one run contributes to the comparison.
struct RunFacts {
    label: String,
    dir: PathBuf,
    status: String,
    steps_completed: u64,
    wall_seconds: f64,
    dofs_global: u64,
    linked_points: u64,
    rve_dofs: Option<u64>,
    curve: Vec<(f64, f64)>,
    peak_load: f64,
    displacement_at_peak: f64,
    /// The load fell after its maximum: a true peak, not the end of a still-rising curve.
    peak_reached: bool,
    initial_stiffness: f64,
}

impl RunFacts {
    /// Global DOFs plus one RVE's DOFs per linked point (what the run solves per step).
    fn dofs_total(&self) -> Option<u64> {
        match (self.linked_points, self.rve_dofs) {
            (0, _) => Some(self.dofs_global),
            (n, Some(r)) => Some(self.dofs_global + n * r),
            (_, None) => None,
        }
    }
}

/// A required field of `summary.json`.
fn field<'a>(s: &'a Value, path: &Path, key: &str) -> Result<&'a Value, BadInput> {
    s.get(key).ok_or_else(|| BadInput::in_file(path.display(), format!("key `{key}` missing (expected a multifrac summary.json)")))
}

fn number(s: &Value, path: &Path, key: &str) -> Result<f64, BadInput> {
    field(s, path, key)?.as_f64().ok_or_else(|| BadInput::in_file(path.display(), format!("`{key}`: expected a number")))
}

fn count(s: &Value, path: &Path, key: &str) -> Result<u64, BadInput> {
    field(s, path, key)?.as_u64().ok_or_else(|| BadInput::in_file(path.display(), format!("`{key}`: expected a non-negative integer")))
}

/// DOFs of one RVE: twice the node count of the first `vtk/rve_*.vtu` (by name), read with
/// the solver's VTU reader.
fn rve_dofs(dir: &Path) -> Result<Option<u64>, BadInput> {
    let vtk = dir.join("vtk");
    let Ok(entries) = std::fs::read_dir(&vtk) else { return Ok(None) };
    let mut files: Vec<PathBuf> =
        entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("rve_") && n.ends_with(".vtu"))).collect();
    files.sort();
    let Some(file) = files.first() else { return Ok(None) };
    let mesh = multifrac::io::read_vtu(file).map_err(BadInput::from)?;
    Ok(Some(2 * mesh.mesh.num_nodes() as u64))
}

/// Reads one results directory.
fn read_run(label: String, dir: &Path) -> Result<RunFacts, BadInput> {
    if !dir.is_dir() {
        return Err(BadInput::in_file(dir.display(), "not a results directory"));
    }
    let path = dir.join(multifrac::io::layout::SUMMARY);
    let text = std::fs::read_to_string(&path).map_err(|e| BadInput::in_file(path.display(), format!("cannot read ({e}); is the run finished?")))?;
    let s: Value = serde_json::from_str(&text).map_err(|e| BadInput::at_line(path.display(), e.line(), e))?;
    // summary.json of a run under way, or of one that ended on an error, has no results to compare.
    match s.get("status").and_then(Value::as_str) {
        Some("running") => {
            let pid = s.get("pid").map_or(String::from("?"), |p| p.to_string());
            return Err(BadInput::in_file(path.display(), format!("the run is still under way (status \"running\", process {pid}): expected a finished run")));
        }
        Some("failed") => {
            let error = s.get("error").and_then(Value::as_str).unwrap_or("unknown error");
            return Err(BadInput::in_file(path.display(), format!("the run ended on an error ({error}): expected a finished run")));
        }
        _ => {}
    }
    let curve = multifrac_plot::read_load_curve(dir).map_err(|e| match e {
        PlotError::Io { path, source } => BadInput::in_file(path.display(), source),
        PlotError::Csv { path, line, message } => BadInput::at_line(path.display(), line, message),
        e => BadInput::in_file(dir.display(), e),
    })?;
    let peak = curve.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1)).filter(|p| p.1 > 0.0);
    let Some((displacement_at_peak, peak_load)) = peak else {
        return Err(BadInput::in_file(dir.join(multifrac::io::layout::LOAD_DISPLACEMENT.file).display(), "no step with a non-zero load"));
    };
    // Secant stiffness of the first step with a non-zero displacement (before any damage
    // has had time to grow much: the elastic stiffness of the discretization).
    let peak_reached = curve.iter().skip_while(|p| p.0 < displacement_at_peak).any(|p| p.1 < peak_load);
    let initial_stiffness = curve.iter().find(|p| p.0 > 0.0).map(|p| p.1 / p.0).unwrap_or(f64::NAN);
    let linked_points = count(&s, &path, "linked_points")?;
    Ok(RunFacts {
        status: field(&s, &path, "status")?.as_str().unwrap_or("unknown").to_string(),
        steps_completed: count(&s, &path, "steps_completed")?,
        wall_seconds: number(&s, &path, "wall_seconds")?,
        dofs_global: count(&s, &path, "dofs")?,
        rve_dofs: if linked_points > 0 { rve_dofs(dir)? } else { None },
        linked_points,
        label,
        dir: dir.to_path_buf(),
        curve,
        peak_load,
        displacement_at_peak,
        peak_reached,
        initial_stiffness,
    })
}

/// `(b − a) / a`.
fn rel(a: f64, b: f64) -> f64 {
    (b - a) / a
}

/// Largest |load gap| between two curves over their common pre-peak displacement range
/// (0, min of the two peak displacements], relative to the reference peak; `a` is linearly
/// interpolated at the points of `b`.
fn pre_peak_gap(a: &RunFacts, b: &RunFacts) -> f64 {
    let end = a.displacement_at_peak.min(b.displacement_at_peak);
    let interp = |x: f64| -> Option<f64> {
        a.curve.windows(2).find(|w| w[0].0 <= x && x <= w[1].0 && w[1].0 > w[0].0).map(|w| w[0].1 + (w[1].1 - w[0].1) * (x - w[0].0) / (w[1].0 - w[0].0))
    };
    b.curve.iter().filter(|p| p.0 > 0.0 && p.0 <= end).filter_map(|p| interp(p.0).map(|ya| (p.1 - ya).abs())).fold(0.0, f64::max) / a.peak_load
}

pub fn compare(runs: &[PathBuf], labels: Option<&str>, out: &Path) -> Result<()> {
    if runs.len() < 2 {
        return Err(BadInput::arguments(format!("{} results directory given: expected at least two to compare", runs.len())).into());
    }
    let labels: Vec<String> = match labels {
        Some(l) => {
            let v: Vec<String> = l.split(',').map(|s| s.trim().to_string()).collect();
            if v.len() != runs.len() || v.iter().any(|s| s.is_empty()) {
                return Err(BadInput::flag(format!("--labels {l}"), format!("expected {} non-empty comma-separated labels, one per results directory", runs.len())).into());
            }
            v
        }
        None => runs.iter().map(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| d.display().to_string())).collect(),
    };
    let facts: Vec<RunFacts> = labels.into_iter().zip(runs).map(|(l, d)| read_run(l, d)).collect::<Result<_, _>>()?;
    std::fs::create_dir_all(out).map_err(|e| BadInput::flag(format!("--out {}", out.display()), format!("cannot create the directory ({e}): expected a writable directory")))?;
    let curves: Vec<(String, Vec<(f64, f64)>)> = facts.iter().map(|f| (f.label.clone(), f.curve.clone())).collect();
    let fig = multifrac_plot::plot_load_comparison(&out.join("load_displacement_compare"), &curves).map_err(Error::Plot)?;
    let reference = &facts[0];
    let run_json: Vec<Value> = facts
        .iter()
        .map(|f| {
            json!({
                "label": f.label,
                "dir": f.dir.display().to_string(),
                "status": f.status,
                "steps_completed": f.steps_completed,
                "peak_load": f.peak_load,
                "displacement_at_peak": f.displacement_at_peak,
                "peak_reached": f.peak_reached,
                "initial_stiffness": f.initial_stiffness,
                "wall_seconds": f.wall_seconds,
                "dofs_global": f.dofs_global,
                "linked_points": f.linked_points,
                "rve_dofs": f.rve_dofs,
                "dofs_total": f.dofs_total(),
            })
        })
        .collect();
    let diffs: Vec<Value> = facts[1..]
        .iter()
        .map(|f| {
            json!({
                "label": f.label,
                "peak_load_rel": rel(reference.peak_load, f.peak_load),
                "displacement_at_peak_rel": rel(reference.displacement_at_peak, f.displacement_at_peak),
                "initial_stiffness_rel": rel(reference.initial_stiffness, f.initial_stiffness),
                "pre_peak_max_gap_rel": pre_peak_gap(reference, f),
                "wall_ratio": f.wall_seconds / reference.wall_seconds,
                "dofs_total_ratio": match (reference.dofs_total(), f.dofs_total()) {
                    (Some(a), Some(b)) if a > 0 => Some(b as f64 / a as f64),
                    _ => None,
                },
            })
        })
        .collect();
    let doc = json!({
        "reference": reference.label,
        "runs": run_json,
        "differences": diffs,
        "figure": { "png": fig.png.display().to_string(), "svg": fig.svg.display().to_string() },
    });
    let path = out.join("compare.json");
    std::fs::write(&path, format!("{doc:#}")).map_err(|source| Error::Io { path: path.clone(), source })?;
    out!("{:<12} {:>12} {:>10} {:>12} {:>10} {:>10} {:>22}", "run", "peak load", "at disp.", "init. stiff.", "wall s", "DOFs", "status")?;
    for f in &facts {
        let dofs = match f.dofs_total() {
            Some(d) if f.linked_points > 0 => format!("{d} ({}+{}×{})", f.dofs_global, f.linked_points, f.rve_dofs.unwrap_or(0)),
            Some(d) => d.to_string(),
            None => format!("{}+{}×?", f.dofs_global, f.linked_points),
        };
        let peak = format!("{:.5}{}", f.peak_load, if f.peak_reached { "" } else { "*" });
        out!("{:<12} {:>12} {:>10.4} {:>12.5} {:>10.1} {:>10} {:>22}", f.label, peak, f.displacement_at_peak, f.initial_stiffness, f.wall_seconds, dofs, f.status)?;
    }
    for f in &facts[1..] {
        out!(
            "{} vs {}: peak load {:+.2} %, initial stiffness {:+.2} %, largest pre-peak load gap {:.2} % of the {} peak",
            f.label,
            reference.label,
            100.0 * rel(reference.peak_load, f.peak_load),
            100.0 * rel(reference.initial_stiffness, f.initial_stiffness),
            100.0 * pre_peak_gap(reference, f),
            reference.label
        )?;
    }
    if facts.iter().any(|f| !f.peak_reached) {
        out!("* the load had not fallen after its largest value: the run ended before (or at) its peak")?;
    }
    if facts.iter().any(|f| f.linked_points > 0 && f.rve_dofs.is_none()) {
        eprintln!("note: RVE DOFs unknown for runs without a watched RVE (add [output] watch = [ELEMENT]); dofs_total is null there");
    }
    eprintln!("multifrac compare: wrote {}, {}, {}", path.display(), fig.png.display(), fig.svg.display());
    Ok(())
}
