//! Several runs' load–displacement curves on one chart (e.g. FE² against a direct numerical
//! simulation of the same specimen), for `multifrac compare`.

use crate::draw::{plot_panels, Figure, Panel, Series};
use crate::{results, PlotError};
use std::path::Path;

/// `(|displacement|, |load|)` of every row of `dir/load_displacement.csv`: magnitudes, so runs
/// that push in either direction compare on the same quadrant. A missing file is an error.
pub fn read_load_curve(dir: &Path) -> Result<Vec<(f64, f64)>, PlotError> {
    let rows = results::load_displacement(dir)?
        .ok_or_else(|| PlotError::io(dir.join("load_displacement.csv"), std::io::Error::new(std::io::ErrorKind::NotFound, "not found (is this a results directory?)")))?;
    Ok(rows.iter().map(|r| (r.displacement.abs(), r.load.abs())).collect())
}

/// Draws the labelled curves on one chart to `<path_stem>.png` and `.svg`, coloured by order
/// (`PALETTE`), with a legend.
pub fn plot_load_comparison(path_stem: &Path, curves: &[(String, Vec<(f64, f64)>)]) -> Result<Figure, PlotError> {
    if curves.len() < 2 {
        return Err(PlotError::BadInput { figure: path_stem.display().to_string(), message: format!("{} curve(s): a comparison needs at least two", curves.len()) });
    }
    let panel =
        Panel { x_label: "|displacement|".into(), y_label: "|load|".into(), series: curves.iter().map(|(l, c)| Series::line(l.clone(), c.clone())).collect(), ..Panel::default() };
    plot_panels(path_stem, "Load–displacement comparison", &[panel])
}
