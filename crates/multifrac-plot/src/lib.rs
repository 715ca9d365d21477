//! Figures (PNG + SVG) and the self-contained `report.html` of a multifrac results directory
//! (layout: README, "Outputs of a run"), plus drawing helpers other crates reuse.
//! Text is rendered with an embedded font, so figures need no system font.

mod compare;
mod contour;
mod csv;
mod draw;
mod error;
mod figures;
mod glyphs;
mod report;
mod results;
mod vtu;

pub use compare::{plot_load_comparison, read_load_curve};
pub use contour::{plot_contour, TriContour};
pub use draw::{plot_panels, plot_xy, Figure, Panel, Series, SeriesStyle, PALETTE};
pub use error::PlotError;
pub use figures::{FigureEntry, CRACK_DAMAGE};

use multifrac::io::layout;
use std::path::{Path, PathBuf};

/// What [`plot_results_dir`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotReport {
    /// Figures in report order; files are `figures/<name>.png` and `.svg`.
    pub figures: Vec<FigureEntry>,
    /// Figures that were skipped (missing optional inputs) and why.
    pub notes: Vec<String>,
    /// Path of `report.html`.
    pub report: PathBuf,
}

/// Draws every figure the files in `dir` allow into `dir/figures/` and writes
/// `dir/report.html`. Missing files skip their figures (with a note); a malformed file is an
/// error naming the file and line.
pub fn plot_results_dir(dir: &Path) -> Result<PlotReport, PlotError> {
    if !dir.is_dir() {
        return Err(PlotError::io(dir, std::io::Error::new(std::io::ErrorKind::NotFound, "results directory not found")));
    }
    let summary = results::summary(dir)?;
    let ld = results::load_displacement(dir)?;
    let eliminated = results::eliminated(dir)?;
    let tangents = results::tangents(dir)?;
    let bifurcation = results::bifurcation(dir)?;
    let curves = results::bifurcation_curves(dir)?;
    let solver_steps = results::solver_steps(dir)?;

    let mut figs = figures::Figures::new(dir.join(layout::FIGURES_DIR));
    let missing = |figs: &mut figures::Figures, file: &str, what: &str| {
        figs.notes.push(format!("{file} not found: {what} skipped"));
    };
    match &ld {
        Some(rows) => figs.load_displacement(rows, eliminated.as_deref(), &results::curve_meaning(dir))?,
        None => missing(&mut figs, "load_displacement.csv", "load–displacement figure"),
    }
    match &solver_steps {
        Some(rows) => figs.solver_work(rows, eliminated.as_deref())?,
        None => missing(&mut figs, "solver_steps.csv", "solver-work figure"),
    }
    match &tangents {
        Some(rows) => {
            figs.virgin_scatter(rows)?;
            figs.tangents(rows, &results::watched(dir), eliminated.as_deref())?
        }
        None => missing(&mut figs, "tangents.csv", "C* figures"),
    }
    let watched = results::watched(dir);
    match &bifurcation {
        Some(rows) => figs.det_ratio(rows, results::localization_tolerance(dir))?,
        None => missing(&mut figs, "bifurcation.csv", "det ratio figure"),
    }
    match &curves {
        Some(rows) => figs.det_q_curves(rows, &watched)?,
        None => missing(&mut figs, "bifurcation_curves.csv", "det Q(θ) figures"),
    }
    let vtk = dir.join(layout::VTK_DIR);
    if vtk.is_dir() {
        match figures::last_written(dir, layout::GLOBAL_PVD, &vtk, "global_", "")? {
            Some(path) => {
                figs.global_contour(&path)?;
                match eliminated.as_deref() {
                    Some(el) if !el.is_empty() => figs.elimination_sequence(&path, el)?,
                    _ => figs.notes.push("no eliminated elements: elimination sequence skipped".into()),
                }
            }
            None => missing(&mut figs, "global.pvd / vtk/global_*.vtu", "global σ_xx contour"),
        }
        let rves = figures::rve_series(dir, &vtk)?;
        if rves.is_empty() {
            missing(&mut figs, "rve_*.pvd / vtk/rve_*_*.vtu", "RVE contours");
        }
        // Contours for the watched RVEs (else the first); every other RVE (each written at its
        // localization) is one row of a table.
        let labels: Vec<String> = rves.iter().map(|(e, _)| e.clone()).collect();
        let show = figures::shown(&labels, &watched);
        let mut others = Vec::new();
        for (element, path) in &rves {
            if show.contains(element) {
                figs.rve_contour(element, path)?;
            } else {
                others.push((element.clone(), path.clone()));
            }
        }
        figs.rve_table(&others, eliminated.as_deref())?;
    } else {
        missing(&mut figs, "vtk/", "contour figures");
    }

    let config_path = dir.join(layout::CONFIG_COPY);
    let config = if config_path.is_file() { Some(std::fs::read_to_string(&config_path).map_err(|e| PlotError::io(&config_path, e))?) } else { None };
    let name = dir.canonicalize().ok().and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned())).unwrap_or_else(|| dir.display().to_string());
    let report = report::write_report(
        dir,
        &report::ReportInput {
            title: format!("multifrac run report: {name}"),
            summary: summary.as_ref(),
            config,
            figures: &figs.entries,
            tables: &figs.tables,
            notes: &figs.notes,
            steps: ld.as_deref(),
            eliminated: eliminated.as_deref(),
        },
    )?;
    Ok(PlotReport { figures: figs.entries, notes: figs.notes, report })
}
