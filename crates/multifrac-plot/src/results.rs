//! Typed rows of the result files listed in the README ("Outputs of a run").
//! Each reader returns `Ok(None)` when its file is absent (figures are then skipped) and an
//! error naming the file and line when it is present but malformed.

use crate::csv::CsvTable;
use crate::PlotError;
use multifrac::io::layout;
use std::path::Path;

/// One row of `load_displacement.csv`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LoadStep {
    pub step: usize,
    pub time: f64,
    pub displacement: f64,
    pub load: f64,
}

/// One row of `tangents.csv`: C* row-major `[C11, C12, C13, C21, …, C33]`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TangentRow {
    pub time: f64,
    pub element: String,
    pub c: [f64; 9],
}

/// One row of `bifurcation.csv` (only the fields the figures use).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct BifurcationRow {
    pub time: f64,
    pub element: String,
    pub det_ratio: f64,
}

/// One row of `solver_steps.csv`: the solver work of one converged step; the RVE counts are
/// `None` where the run could not count them (empty fields: a single-scale run).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SolverStep {
    pub step: usize,
    pub global_iterations: usize,
    pub rve: Option<RveWork>,
}

/// RVE work of one step, summed over its points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RveWork {
    pub evaluations: usize,
    pub newton_iterations: usize,
    pub factorizations: usize,
}

/// One row of `eliminated.csv`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Elimination {
    pub step: usize,
    pub element: String,
}

/// One row of `bifurcation_curves.csv`: a sample of det Q(θ) at one step.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CurvePoint {
    pub step: usize,
    pub element: String,
    pub theta_deg: f64,
    pub det_q: f64,
}

/// Reads `dir/name` with `row` applied to every line, or `None` if the file does not exist.
fn read_optional<T>(dir: &Path, name: &str, row: impl Fn(&CsvTable, &[usize], usize) -> Result<T, PlotError>, columns: &[&str]) -> Result<Option<Vec<T>>, PlotError> {
    let path = dir.join(name);
    if !path.is_file() {
        return Ok(None);
    }
    let t = CsvTable::read(&path)?;
    let cols = columns.iter().map(|c| t.column(c)).collect::<Result<Vec<_>, _>>()?;
    (0..t.len()).map(|r| row(&t, &cols, r)).collect::<Result<Vec<_>, _>>().map(Some)
}

pub(crate) fn load_displacement(dir: &Path) -> Result<Option<Vec<LoadStep>>, PlotError> {
    read_optional(
        dir,
        layout::LOAD_DISPLACEMENT.file,
        |t, c, r| Ok(LoadStep { step: t.usize(r, c[0])?, time: t.f64(r, c[1])?, displacement: t.f64(r, c[2])?, load: t.f64(r, c[3])? }),
        layout::LOAD_DISPLACEMENT.columns,
    )
}

pub(crate) fn tangents(dir: &Path) -> Result<Option<Vec<TangentRow>>, PlotError> {
    read_optional(
        dir,
        layout::TANGENTS.file,
        |t, c, r| {
            let mut cc = [0.0; 9];
            for (k, v) in cc.iter_mut().enumerate() {
                *v = t.f64(r, c[2 + k])?;
            }
            Ok(TangentRow { time: t.f64(r, c[0])?, element: t.text(r, c[1]).to_string(), c: cc })
        },
        &layout::TANGENTS.columns[1..],
    )
}

/// Element labels the run watched (`[output] watch` of its `config.toml` copy); empty when the
/// copy is absent, unreadable or has no such key (the figures then pick their own elements).
pub(crate) fn watched(dir: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(dir.join(layout::CONFIG_COPY)) else { return Vec::new() };
    let Ok(doc) = text.parse::<toml::Table>() else { return Vec::new() };
    let list = doc.get("output").and_then(|o| o.get("watch")).and_then(|w| w.as_array());
    list.map(|a| a.iter().filter_map(|v| v.as_integer()).map(|v| v.to_string()).collect()).unwrap_or_default()
}

pub(crate) fn solver_steps(dir: &Path) -> Result<Option<Vec<SolverStep>>, PlotError> {
    read_optional(
        dir,
        layout::SOLVER_STEPS.file,
        |t, c, r| {
            let rve = if t.text(r, c[2]).is_empty() {
                None
            } else {
                Some(RveWork { evaluations: t.usize(r, c[2])?, newton_iterations: t.usize(r, c[3])?, factorizations: t.usize(r, c[4])? })
            };
            Ok(SolverStep { step: t.usize(r, c[0])?, global_iterations: t.usize(r, c[1])?, rve })
        },
        &[layout::SOLVER_STEPS.columns[0], layout::SOLVER_STEPS.columns[2], layout::SOLVER_STEPS.columns[4], layout::SOLVER_STEPS.columns[5], layout::SOLVER_STEPS.columns[6]],
    )
}

pub(crate) fn bifurcation(dir: &Path) -> Result<Option<Vec<BifurcationRow>>, PlotError> {
    read_optional(
        dir,
        layout::BIFURCATION.file,
        |t, c, r| Ok(BifurcationRow { time: t.f64(r, c[0])?, element: t.text(r, c[1]).to_string(), det_ratio: t.f64(r, c[2])? }),
        &[layout::BIFURCATION.columns[1], layout::BIFURCATION.columns[2], layout::BIFURCATION.columns[5]],
    )
}

pub(crate) fn eliminated(dir: &Path) -> Result<Option<Vec<Elimination>>, PlotError> {
    let columns = [layout::ELIMINATED.columns[0], layout::ELIMINATED.columns[2]];
    read_optional(dir, layout::ELIMINATED.file, |t, c, r| Ok(Elimination { step: t.usize(r, c[0])?, element: t.text(r, c[1]).to_string() }), &columns)
}

pub(crate) fn bifurcation_curves(dir: &Path) -> Result<Option<Vec<CurvePoint>>, PlotError> {
    read_optional(
        dir,
        layout::BIFURCATION_CURVES.file,
        |t, c, r| Ok(CurvePoint { step: t.usize(r, c[0])?, element: t.text(r, c[1]).to_string(), theta_deg: t.f64(r, c[2])?, det_q: t.f64(r, c[3])? }),
        &[layout::BIFURCATION_CURVES.columns[0], layout::BIFURCATION_CURVES.columns[2], layout::BIFURCATION_CURVES.columns[3], layout::BIFURCATION_CURVES.columns[4]],
    )
}

/// `summary.json` as a JSON object (any keys kept, sorted by key), or `None` if absent.
pub(crate) fn summary(dir: &Path) -> Result<Option<serde_json::Map<String, serde_json::Value>>, PlotError> {
    let path = dir.join(layout::SUMMARY);
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| PlotError::io(&path, e))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| PlotError::Json { path: path.clone(), line: e.line(), message: e.to_string() })?;
    match v {
        serde_json::Value::Object(m) => Ok(Some(m)),
        _ => Err(PlotError::Json { path, line: 1, message: "expected a JSON object with keys status, steps_completed, …".into() }),
    }
}

/// Distinct element labels in order of first appearance (so figure order follows the file).
pub(crate) fn elements_in_order<'a>(labels: impl Iterator<Item = &'a str>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for l in labels {
        if !out.iter().any(|o| o == l) {
            out.push(l.to_string());
        }
    }
    out
}
