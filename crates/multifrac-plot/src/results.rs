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
    /// The controlled relative displacement w (`[arc_length.relative]` runs only).
    pub relative_displacement: Option<f64>,
}

/// What the columns of `load_displacement.csv` measure, from the run's `config.toml` copy: the
/// axis titles of the load–displacement figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct CurveMeaning {
    /// `displacement`: e.g. "prescribed u_y of node set Load" (time control) or "mean
    /// displacement of node set Right along the load" (arc length); `None` when unknown.
    pub displacement: Option<String>,
    /// `relative_displacement`: "w = (ū(CrackRight) − ū(CrackLeft))·(1, 0)".
    pub relative: Option<String>,
    /// `load`: "sum of the reactions of node set Load" (time control) or "λ × reference force
    /// of node set Right" (arc length).
    pub load: Option<String>,
}

/// [`CurveMeaning`] of the run in `dir`; empty when its config copy is absent or unreadable.
pub(crate) fn curve_meaning(dir: &Path) -> CurveMeaning {
    let Ok(text) = std::fs::read_to_string(dir.join(layout::CONFIG_COPY)) else { return CurveMeaning::default() };
    let Ok(doc) = text.parse::<toml::Table>() else { return CurveMeaning::default() };
    let control = doc.get("analysis").and_then(|a| a.get("control")).and_then(|c| c.as_str()).unwrap_or("time");
    let first_of = |key: &str| doc.get(key).and_then(|v| v.as_array()).and_then(|a| a.first()).and_then(|t| t.as_table());
    let nset = |t: &toml::Table| t.get("nset").and_then(|v| v.as_str()).unwrap_or("?").to_string();
    let load = if control == "arc_length" { first_of("load").map(|t| format!("λ × reference force of node set {}", nset(t))) } else { None };
    let displacement = if control == "arc_length" {
        first_of("load").map(|t| format!("mean displacement of node set {} along its load", nset(t)))
    } else {
        // The first [[bc]] with a non-zero value is the one the curve follows.
        doc.get("bc").and_then(|v| v.as_array()).and_then(|a| {
            a.iter().filter_map(|b| b.as_table()).find_map(|t| {
                ["ux", "uy"]
                    .iter()
                    .find(|k| t.get(**k).and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64))).is_some_and(|v| v != 0.0))
                    .map(|k| format!("prescribed u_{} of node set {}", &k[1..], nset(t)))
            })
        })
    };
    let relative = doc.get("arc_length").and_then(|a| a.get("relative")).and_then(|r| r.as_table()).map(|r| {
        let name = |k: &str| r.get(k).and_then(|v| v.as_str()).unwrap_or("?").to_string();
        let dir = r
            .get("direction")
            .and_then(|d| d.as_array())
            .map(|d| d.iter().map(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).map_or("?".into(), |x| format!("{x}"))).collect::<Vec<_>>().join(", "));
        format!("w = (ū({}) − ū({}))·({})", name("to"), name("from"), dir.unwrap_or_else(|| "?".into()))
    });
    let load = load.or_else(|| displacement.as_ref().and_then(|d| d.split_once("of node set ")).map(|(_, set)| format!("sum of the reactions of node set {set}")));
    CurveMeaning { displacement, relative, load }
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
    let path = dir.join(layout::LOAD_DISPLACEMENT.file);
    // The optional column of indirect control, looked up by name.
    let relative = if path.is_file() { CsvTable::read(&path)?.column(layout::RELATIVE_DISPLACEMENT).ok() } else { None };
    read_optional(
        dir,
        layout::LOAD_DISPLACEMENT.file,
        |t, c, r| {
            Ok(LoadStep {
                step: t.usize(r, c[0])?,
                time: t.f64(r, c[1])?,
                displacement: t.f64(r, c[2])?,
                load: t.f64(r, c[3])?,
                relative_displacement: relative.map(|k| t.f64(r, k)).transpose()?,
            })
        },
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

/// `[localization] tolerance` of the run's `config.toml` copy, or the default 0.01 of an FE²
/// run; `None` without a copy or for a single-scale run.
pub(crate) fn localization_tolerance(dir: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(dir.join(layout::CONFIG_COPY)).ok()?;
    let doc = text.parse::<toml::Table>().ok()?;
    let given = doc.get("localization").and_then(|l| l.get("tolerance")).and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)));
    let fe2 = doc.get("analysis").and_then(|a| a.get("kind")).and_then(|k| k.as_str()) == Some("fe2");
    given.or(fe2.then_some(0.01))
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
