//! Filled-triangle contour plots with a colour bar, and mesh plots: cell-constant colours on
//! linear triangles (what a CST field is), optional segments coloured on the same scale
//! (cohesive elements by their damage).

use crate::draw::{padded, render, tick, DrawError, Drawing, Figure, FONT};
use crate::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// A triangulated 2D field. `values` holds one value per triangle (NaN: no value, drawn light
/// grey); with `None` the mesh is drawn in light grey with its edges (e.g. the preprocessor's
/// mesh figure).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriContour {
    pub title: String,
    /// Colour bar label, e.g. "σ_xx".
    pub field_label: String,
    pub points: Vec<[f64; 2]>,
    pub triangles: Vec<[usize; 3]>,
    pub values: Option<Vec<f64>>,
    /// Draw triangle edges (always on for a mesh without values).
    pub edges: bool,
    /// Segments coloured by their value on the colour-bar scale, drawn over the triangles
    /// (cohesive elements by their damage).
    pub segments: Vec<([[f64; 2]; 2], f64)>,
    /// Fixed colour-bar range (e.g. damage 0–1); `None`: the range of the values.
    pub limits: Option<(f64, f64)>,
    /// Black segments drawn over everything, off the colour scale (the cracked interfaces of
    /// the global mesh).
    pub marks: Vec<[[f64; 2]; 2]>,
}

/// Blue → cyan → green → yellow → red, the usual FE contour scale; `t` in [0, 1].
pub(crate) fn colour_map(t: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [(0.0, [0.0, 0.0, 200.0]), (0.25, [0.0, 190.0, 255.0]), (0.5, [40.0, 200.0, 40.0]), (0.75, [255.0, 220.0, 0.0]), (1.0, [210.0, 0.0, 0.0])];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let k = STOPS.iter().position(|s| s.0 >= t).unwrap_or(STOPS.len() - 1).max(1);
    let (t0, c0) = STOPS[k - 1];
    let (t1, c1) = STOPS[k];
    let a = (t - t0) / (t1 - t0);
    let mix = |i: usize| (c0[i] + a * (c1[i] - c0[i])).round() as u8;
    RGBColor(mix(0), mix(1), mix(2))
}

/// Width of the colour-bar strip on the right of a contour figure, in pixels.
const BAR_WIDTH: u32 = 130;
const CAPTION: u32 = 40;
const MARGIN: u32 = 12;
const X_AREA: u32 = 40;
const Y_AREA: u32 = 70;

impl TriContour {
    fn check(&self) -> Result<(), PlotError> {
        let bad = |message: String| PlotError::BadInput { figure: self.title.clone(), message };
        if let Some(t) = self.triangles.iter().flatten().find(|&&i| i >= self.points.len()) {
            return Err(bad(format!("triangle node {t} but only {} points", self.points.len())));
        }
        if let Some(v) = &self.values {
            if v.len() != self.triangles.len() {
                return Err(bad(format!("{} values for {} triangles", v.len(), self.triangles.len())));
            }
        }
        Ok(())
    }

    /// Bounding box of the points used by triangles and segments.
    fn bounds(&self) -> ((f64, f64), (f64, f64)) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        let used = self.triangles.iter().flatten().map(|&i| self.points[i]).chain(self.segments.iter().flat_map(|s| s.0));
        for p in used.filter(|p| p[0].is_finite() && p[1].is_finite()) {
            x0 = x0.min(p[0]);
            x1 = x1.max(p[0]);
            y0 = y0.min(p[1]);
            y1 = y1.max(p[1]);
        }
        (padded(x0, x1, 0.02), padded(y0, y1, 0.02))
    }

    /// Colour-bar range: the fixed limits, else that of the finite triangle and segment values
    /// (None without any).
    fn value_range(&self) -> Option<(f64, f64)> {
        if self.limits.is_some() {
            return self.limits;
        }
        let all = self.values.iter().flatten().chain(self.segments.iter().map(|s| &s.1));
        let (lo, hi) = all.filter(|x| x.is_finite()).fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        (lo <= hi).then(|| padded(lo, hi, 0.0))
    }

    /// Figure size with the plotting region at the aspect ratio of the geometry.
    fn size(&self) -> (u32, u32) {
        let ((x0, x1), (y0, y1)) = self.bounds();
        let plot_w = 900.0;
        let plot_h = (plot_w * (y1 - y0) / (x1 - x0)).clamp(200.0, 900.0);
        let w = plot_w as u32 + 2 * MARGIN + Y_AREA + BAR_WIDTH;
        let h = plot_h as u32 + 2 * MARGIN + X_AREA + CAPTION;
        (w, h)
    }
}

impl Drawing for TriContour {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let (w, _) = root.dim_in_pixel();
        let (main, bar) = root.split_horizontally(w - BAR_WIDTH);
        let ((mut x0, mut x1), (mut y0, mut y1)) = self.bounds();
        // Stretch the shorter range so one unit is the same length on both axes.
        let (mw, mh) = main.dim_in_pixel();
        let pw = mw.saturating_sub(2 * MARGIN + Y_AREA).max(1) as f64;
        let ph = mh.saturating_sub(2 * MARGIN + X_AREA + CAPTION).max(1) as f64;
        let scale = ((x1 - x0) / pw).max((y1 - y0) / ph);
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        (x0, x1) = (cx - 0.5 * scale * pw, cx + 0.5 * scale * pw);
        (y0, y1) = (cy - 0.5 * scale * ph, cy + 0.5 * scale * ph);
        let mut chart =
            ChartBuilder::on(&main).caption(&self.title, (FONT, 22)).margin(MARGIN).x_label_area_size(X_AREA).y_label_area_size(Y_AREA).build_cartesian_2d(x0..x1, y0..y1)?;
        chart.configure_mesh().disable_mesh().label_style((FONT, 15)).x_label_formatter(&|v| tick(*v, x1 - x0)).y_label_formatter(&|v| tick(*v, y1 - y0)).draw()?;
        let range = self.value_range();
        let edge = RGBColor(90, 90, 90);
        let mesh_fill = RGBColor(215, 215, 215);
        let tri_pts = |t: &[usize; 3]| -> Vec<(f64, f64)> { t.iter().map(|&i| (self.points[i][0], self.points[i][1])).collect() };
        let fills: Vec<RGBColor> = match (&self.values, range) {
            // A cell without a value (NaN) is drawn as plain mesh, e.g. an intact element in
            // the elimination-sequence figure.
            (Some(v), Some((lo, hi))) => v.iter().map(|&x| if x.is_finite() { colour_map((x - lo) / (hi - lo)) } else { mesh_fill }).collect(),
            _ => vec![mesh_fill; self.triangles.len()],
        };
        chart.draw_series(self.triangles.iter().zip(&fills).map(|(t, &c)| Polygon::new(tri_pts(t), c.filled())))?;
        let show_edges = self.edges || (self.values.is_none() && self.segments.is_empty());
        // Outlines in the fill colour close the hairline seams between neighbouring fills.
        chart.draw_series(self.triangles.iter().zip(&fills).map(|(t, &c)| {
            let mut p = tri_pts(t);
            p.push(p[0]);
            let colour = if show_edges { edge } else { c };
            PathElement::new(p, colour.stroke_width(1))
        }))?;
        if let Some((lo, hi)) = range {
            let colour = |v: f64| colour_map((v - lo) / (hi - lo));
            chart.draw_series(self.segments.iter().map(|(p, v)| PathElement::new(vec![(p[0][0], p[0][1]), (p[1][0], p[1][1])], colour(*v).stroke_width(2))))?;
        }
        chart.draw_series(self.marks.iter().map(|p| PathElement::new(vec![(p[0][0], p[0][1]), (p[1][0], p[1][1])], BLACK.stroke_width(3))))?;
        if let Some((lo, hi)) = range {
            draw_colour_bar(&bar, lo, hi, &self.field_label)?;
        }
        Ok(())
    }
}

fn draw_colour_bar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, lo: f64, hi: f64, label: &str) -> Result<(), DrawError> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(CAPTION + MARGIN)
        .margin_bottom(MARGIN + X_AREA)
        .margin_right(8)
        .y_label_area_size(80)
        .caption(label, (FONT, 18))
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    chart.configure_mesh().disable_mesh().disable_x_axis().label_style((FONT, 14)).y_label_formatter(&|v| tick(*v, hi - lo)).draw()?;
    let n = 64;
    chart.draw_series((0..n).map(|k| {
        let a = lo + (hi - lo) * k as f64 / n as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / n as f64;
        let c = colour_map((k as f64 + 0.5) / n as f64);
        Rectangle::new([(0.0, a), (1.0, b)], c.filled())
    }))?;
    Ok(())
}

/// Writes a contour (or, without values, a mesh) figure to `<path_stem>.png` and `.svg`.
pub fn plot_contour(path_stem: &Path, contour: &TriContour) -> Result<Figure, PlotError> {
    contour.check()?;
    render(path_stem, contour.size(), contour)
}

#[cfg(test)]
mod tests {
    use super::*;

    // Source: the colour-map stops defined above. Expected: the ends and the midpoint hit their
    // stop colours exactly, and out-of-range/NaN input is clamped instead of panicking.
    #[test]
    fn colour_map_hits_stops_and_clamps() {
        assert_eq!(colour_map(0.0), RGBColor(0, 0, 200));
        assert_eq!(colour_map(0.5), RGBColor(40, 200, 40));
        assert_eq!(colour_map(1.0), RGBColor(210, 0, 0));
        assert_eq!(colour_map(7.0), RGBColor(210, 0, 0));
        assert_eq!(colour_map(f64::NAN), RGBColor(0, 0, 200));
    }
}
