//! Rendering one drawing to both a PNG (bitmap, encoded by `image`) and an SVG, plus the
//! x–y line charts every figure of the crate is made of. Text is rasterized with an embedded
//! Noto Sans (Apache-2.0) through plotters' `ab_glyph` backend, so no system font is needed.

use crate::glyphs::TextFix;
use crate::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Font family name the figures ask plotters for (registered once with the embedded font).
pub(crate) const FONT: &str = "sans-serif";

/// Distinct series colours (a qualitative palette; index wraps around).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
];

/// Registers the embedded font under [`FONT`]; plotters needs it for layout in both backends.
fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, ttf_noto_sans::REGULAR).is_ok());
    if ok {
        Ok(())
    } else {
        Err(PlotError::BadInput { figure: "font".into(), message: "the embedded Noto Sans font could not be parsed".into() })
    }
}

/// The two files written for one figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub png: PathBuf,
    pub svg: PathBuf,
}

/// A plotters drawing failure: its backend error, as plotters words it (the error type differs
/// per backend, so only its message travels).
#[derive(Debug)]
pub(crate) struct DrawError(pub(crate) String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: DrawingAreaErrorKind<E>) -> DrawError {
        DrawError(e.to_string())
    }
}

/// Something that can draw itself on any plotters backend (so PNG and SVG share one code path).
pub(crate) trait Drawing {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>;
}

/// Draws `d` into `<path_stem>.png` and `<path_stem>.svg` at `size` pixels.
pub(crate) fn render(path_stem: &Path, size: (u32, u32), d: &impl Drawing) -> Result<Figure, PlotError> {
    ensure_font()?;
    let png = path_stem.with_extension("png");
    let svg = path_stem.with_extension("svg");
    if let Some(parent) = png.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| PlotError::io(parent, e))?;
    }
    let (w, h) = size;
    let mut buf = vec![255u8; (w as usize) * (h as usize) * 3];
    {
        let backend = TextFix(BitMapBackend::with_buffer(&mut buf, size));
        let root = backend.into_drawing_area();
        let drawn = root.fill(&WHITE).map_err(DrawError::from).and_then(|_| d.draw(&root)).and_then(|_| Ok(root.present()?));
        drawn.map_err(|DrawError(message)| PlotError::Draw { path: png.clone(), message })?;
    }
    image::save_buffer_with_format(&png, &buf, w, h, image::ExtendedColorType::Rgb8, image::ImageFormat::Png)
        .map_err(|e| PlotError::Png { path: png.clone(), message: e.to_string() })?;
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        let drawn = root.fill(&WHITE).map_err(DrawError::from).and_then(|_| d.draw(&root)).and_then(|_| Ok(root.present()?));
        drawn.map_err(|DrawError(message)| PlotError::Draw { path: svg.clone(), message })?;
    }
    Ok(Figure { png, svg })
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeriesStyle {
    Line,
    Markers,
    LineAndMarkers,
}

/// One labelled data series of an x–y chart; its colour is `PALETTE[index in the panel]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub style: SeriesStyle,
}

impl Series {
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { label: label.into(), points, style: SeriesStyle::Line }
    }
}

/// One chart: axes, series, optional vertical event markers (dashed red lines at these x),
/// optional equal axis scaling (for polar curves drawn as x = r cos θ, y = r sin θ).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub vlines: Vec<f64>,
    pub equal_aspect: bool,
    /// Concentric reference circles (radii) drawn in light grey, for polar plots.
    pub circles: Vec<f64>,
    /// Horizontal reference lines (y, label), dashed dark grey, the label at the line's right end
    /// (e.g. the localization tolerance).
    pub hlines: Vec<(f64, String)>,
}

/// Legend rows that fit beside a panel; with more labelled series than palette colours the
/// series are told apart by a colour ramp in their order instead (a colour bar by label).
const MAX_LEGEND_ROWS: usize = PALETTE.len();

/// The colour of series `i` of `n`: the palette, or with more than [`MAX_LEGEND_ROWS`] series a
/// ramp from blue (first) through green to red (last), so that no two series share a colour.
pub(crate) fn series_colour(i: usize, n: usize) -> RGBColor {
    if n <= MAX_LEGEND_ROWS {
        return PALETTE[i % PALETTE.len()];
    }
    let t = if n > 1 { i as f64 / (n - 1) as f64 } else { 0.0 };
    let lerp = |a: f64, b: f64, u: f64| (a + (b - a) * u).round() as u8;
    let (a, b, u) = if t < 0.5 { ((31.0, 119.0, 180.0), (44.0, 160.0, 44.0), 2.0 * t) } else { ((44.0, 160.0, 44.0), (214.0, 39.0, 40.0), 2.0 * t - 1.0) };
    RGBColor(lerp(a.0, b.0, u), lerp(a.1, b.1, u), lerp(a.2, b.2, u))
}

/// Tick label text: plain for ordinary magnitudes, scientific for very large/small ones;
/// values below 1e-9 of the axis span are round-off of zero and shown as "0".
pub(crate) fn tick(v: f64, span: f64) -> String {
    let a = v.abs();
    if a <= 1e-9 * span.abs() || a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

/// A padded range that is never empty (plotters cannot map a zero-width range).
pub(crate) fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        let d = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
        return (lo - d, hi + d);
    }
    (lo - frac * span, hi + frac * span)
}

fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

impl Panel {
    /// Data ranges over all finite points (and the event markers), padded.
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in self.series.iter().flat_map(|s| s.points.iter()).filter(|p| finite(p)) {
            x0 = x0.min(p.0);
            x1 = x1.max(p.0);
            y0 = y0.min(p.1);
            y1 = y1.max(p.1);
        }
        for &v in self.vlines.iter().filter(|v| v.is_finite()) {
            x0 = x0.min(v);
            x1 = x1.max(v);
        }
        for &(v, _) in self.hlines.iter().filter(|v| v.0.is_finite()) {
            y0 = y0.min(v);
            y1 = y1.max(v);
        }
        for &r in &self.circles {
            x0 = x0.min(-r);
            x1 = x1.max(r);
            y0 = y0.min(-r);
            y1 = y1.max(r);
        }
        if self.equal_aspect {
            let m = [x0, x1, y0, y1].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let (lo, hi) = padded(-m, m, 0.05);
            return ((lo, hi), (lo, hi));
        }
        (padded(x0, x1, 0.02), padded(y0, y1, 0.05))
    }

    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let area = if self.equal_aspect {
            // A square plotting region keeps circles round.
            let (w, h) = area.dim_in_pixel();
            let side = w.min(h + 60);
            let pad = (w.saturating_sub(side)) / 2;
            area.margin(0, 0, pad, pad)
        } else {
            area.clone()
        };
        // The legend goes in a strip right of the chart, never over the curves.
        let labelled: Vec<usize> = (0..self.series.len()).filter(|&i| !self.series[i].label.is_empty()).collect();
        let n = self.series.len();
        let (area, legend) = if labelled.is_empty() {
            (area, None)
        } else {
            let (w, _) = area.dim_in_pixel();
            let longest = labelled.iter().map(|&i| self.series[i].label.chars().count()).max().unwrap_or(0) as u32;
            let strip = if n > MAX_LEGEND_ROWS { 150 } else { (44 + 8 * longest).clamp(90, w / 3) };
            let (a, b) = area.split_horizontally(w.saturating_sub(strip));
            (a, Some(b))
        };
        let ((x0, x1), (y0, y1)) = self.ranges();
        let mut chart = ChartBuilder::on(&area).caption(&self.title, (FONT, 21)).margin(12).x_label_area_size(45).y_label_area_size(75).build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .x_label_formatter(&|v| tick(*v, x1 - x0))
            .y_label_formatter(&|v| tick(*v, y1 - y0))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let grey = RGBColor(190, 190, 190);
        for &r in &self.circles {
            let n = 180;
            let ring: Vec<(f64, f64)> = (0..=n)
                .map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / n as f64;
                    (r * t.cos(), r * t.sin())
                })
                .collect();
            chart.draw_series(std::iter::once(PathElement::new(ring, grey)))?;
        }
        let red = RGBColor(200, 0, 0);
        for &v in self.vlines.iter().filter(|v| v.is_finite()) {
            chart.draw_series(DashedLineSeries::new(vec![(v, y0), (v, y1)], 6, 4, red.stroke_width(1)))?;
        }
        let dark = RGBColor(90, 90, 90);
        for (v, label) in self.hlines.iter().filter(|v| v.0.is_finite()) {
            chart.draw_series(DashedLineSeries::new(vec![(x0, *v), (x1, *v)], 8, 5, dark.stroke_width(2)))?;
            if !label.is_empty() {
                // Just under the line (text hangs from its anchor), clear of the y axis.
                chart.draw_series(std::iter::once(Text::new(label.clone(), (x0 + 0.55 * (x1 - x0), *v), (FONT, 15).into_font().color(&dark))))?;
            }
        }
        for (i, s) in self.series.iter().enumerate() {
            let color = series_colour(i, n);
            let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(finite).collect();
            if matches!(s.style, SeriesStyle::Line | SeriesStyle::LineAndMarkers) {
                chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?;
            }
            if matches!(s.style, SeriesStyle::Markers | SeriesStyle::LineAndMarkers) {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
            }
        }
        if let Some(strip) = legend {
            self.draw_legend(&strip, &labelled)?;
        }
        Ok(())
    }

    /// The legend in its strip: one row per labelled series (a line or marker in its colour
    /// and the label), or with more than [`MAX_LEGEND_ROWS`] series a colour bar from the first
    /// label (top) to the last (bottom).
    fn draw_legend<DB: DrawingBackend>(&self, strip: &DrawingArea<DB, Shift>, labelled: &[usize]) -> Result<(), DrawError> {
        let n = self.series.len();
        let font = (FONT, 15).into_font();
        let top = 40;
        if n > MAX_LEGEND_ROWS {
            let (_, h) = strip.dim_in_pixel();
            let bar_h = (h as i32 - 2 * top - 40).max(40);
            for k in 0..bar_h {
                let c = series_colour((k as usize * (n - 1)) / (bar_h as usize).max(1), n);
                strip.draw(&PathElement::new(vec![(8, top + 20 + k), (26, top + 20 + k)], c.stroke_width(1)))?;
            }
            strip.draw(&Text::new(format!("{n} series"), (8, top - 2), font.clone()))?;
            let first = &self.series[labelled[0]].label;
            let last = &self.series[*labelled.last().unwrap_or(&0)].label;
            strip.draw(&Text::new(first.clone(), (32, top + 14), font.clone()))?;
            strip.draw(&Text::new(last.clone(), (32, top + 8 + bar_h), font))?;
            return Ok(());
        }
        for (row, &i) in labelled.iter().enumerate() {
            let s = &self.series[i];
            let color = series_colour(i, n);
            let y = top + 22 * row as i32;
            if s.style == SeriesStyle::Markers {
                strip.draw(&Circle::new((18, y), 4, color.filled()))?;
            } else {
                strip.draw(&PathElement::new(vec![(6, y), (30, y)], color.stroke_width(2)))?;
            }
            strip.draw(&Text::new(s.label.clone(), (36, y - 9), font.clone()))?;
        }
        Ok(())
    }
}

/// A figure of stacked panels under one title.
struct Panels<'a> {
    title: &'a str,
    panels: &'a [Panel],
}

impl Drawing for Panels<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let body = if self.title.is_empty() { root.clone() } else { root.titled(self.title, (FONT, 24))? };
        let n = self.panels.len().max(1);
        for (panel, area) in self.panels.iter().zip(body.split_evenly((n, 1))) {
            panel.draw_on(&area)?;
        }
        Ok(())
    }
}

/// Writes a figure of `panels` stacked vertically to `<path_stem>.png` and `.svg`.
pub fn plot_panels(path_stem: &Path, title: &str, panels: &[Panel]) -> Result<Figure, PlotError> {
    if panels.is_empty() {
        return Err(PlotError::BadInput { figure: path_stem.display().to_string(), message: "no panels to draw".into() });
    }
    let square = panels.iter().all(|p| p.equal_aspect);
    let height = if square { 760 } else { 80 + 480 * panels.len() as u32 };
    render(path_stem, (900, height), &Panels { title, panels })
}

/// Writes one x–y chart (lines, coloured by series order) to `<path_stem>.png` and `.svg`.
pub fn plot_xy(path_stem: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<Figure, PlotError> {
    let panel = Panel { title: String::new(), x_label: x_label.into(), y_label: y_label.into(), series: series.to_vec(), ..Panel::default() };
    plot_panels(path_stem, title, &[panel])
}

#[cfg(test)]
mod tests {
    use super::*;

    // Source: definition of the helpers. Expected: ranges are never empty (plotters would
    // divide by zero) and tick text switches to scientific form outside [1e-3, 1e5).
    #[test]
    fn padded_range_and_ticks() {
        assert_eq!(padded(2.0, 2.0, 0.1), (1.9, 2.1));
        assert_eq!(padded(0.0, 0.0, 0.1), (-1.0, 1.0));
        assert_eq!(padded(0.0, 10.0, 0.1), (-1.0, 11.0));
        assert_eq!(padded(f64::NAN, 1.0, 0.1), (0.0, 1.0));
        assert_eq!(tick(0.0, 1.0), "0");
        assert_eq!(tick(-2.22e-16, 2.0), "0");
        assert_eq!(tick(2.5, 1.0), "2.5");
        assert_eq!(tick(120000.0, 1.0), "1.20e5");
        assert_eq!(tick(2e-4, 1e-3), "2.00e-4");
    }
}
