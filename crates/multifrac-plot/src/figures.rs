//! The standard figures of a results directory (README, "Outputs of a run"), each drawn from the file it
//! needs; a figure whose input is absent is skipped with a note instead of failing the run.

use crate::contour::{plot_contour, TriContour};
use crate::draw::{plot_panels, Figure, Panel, Series, SeriesStyle};
use crate::results::{elements_in_order, BifurcationRow, CurveMeaning, CurvePoint, Elimination, LoadStep, SolverStep, TangentRow};
use crate::vtu::{VtuMesh, VTK_QUAD, VTK_TRIANGLE};
use crate::PlotError;
use std::path::{Path, PathBuf};

/// Damage at or above which a cohesive element counts as a crack in the RVE figure.
pub const CRACK_DAMAGE: f64 = 0.99;

/// One written figure with the caption the report shows under it.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureEntry {
    /// File stem inside `figures/`, e.g. `load_displacement`.
    pub name: String,
    pub caption: String,
    pub figure: Figure,
}

/// A compact table the report shows after the figures, instead of one figure per element
/// (the localized and eliminated points that were not watched).
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryTable {
    pub id: String,
    pub title: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

/// Figures written so far and notes on what was skipped and why.
#[derive(Debug, Default)]
pub(crate) struct Figures {
    pub dir: PathBuf,
    pub entries: Vec<FigureEntry>,
    pub notes: Vec<String>,
    pub tables: Vec<SummaryTable>,
}

/// The elements that get their own figures: the watched ones present, else the first present
/// (a run without `[output] watch` still shows one). The rest go to a table.
pub(crate) fn shown(present: &[String], watched: &[String]) -> Vec<String> {
    let w: Vec<String> = present.iter().filter(|e| watched.contains(e)).cloned().collect();
    if w.is_empty() {
        present.first().cloned().into_iter().collect()
    } else {
        w
    }
}

/// Element labels become part of file names: keep them to a safe character set.
fn file_label(label: &str) -> String {
    label.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect()
}

impl Figures {
    pub(crate) fn new(dir: PathBuf) -> Self {
        Figures { dir, ..Figures::default() }
    }

    fn push(&mut self, name: String, caption: String, figure: Figure) {
        self.entries.push(FigureEntry { name, caption, figure });
    }

    fn stem(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Load against displacement, eliminations as red markers on the curve and dashed lines.
    /// Under indirect control (a `relative_displacement` column) the abscissa is the controlled
    /// w; the axis title says what is plotted (`meaning`, from the run's config).
    pub(crate) fn load_displacement(&mut self, ld: &[LoadStep], eliminated: Option<&[Elimination]>, meaning: &CurveMeaning) -> Result<(), PlotError> {
        let relative = ld.iter().all(|r| r.relative_displacement.is_some()) && !ld.is_empty();
        let x_of = |r: &LoadStep| if relative { r.relative_displacement.unwrap_or(f64::NAN) } else { r.displacement };
        let (x_label, what) = if relative {
            let w = meaning.relative.clone().unwrap_or_else(|| "relative displacement w".into());
            (format!("|{w}| (controlled)"), format!("the controlled relative displacement {w} (column relative_displacement)"))
        } else {
            match &meaning.displacement {
                Some(d) => (format!("|{d}|"), d.clone()),
                None => ("|displacement|".into(), "displacement".into()),
            }
        };
        // |load| against |displacement|: a beam pressed down has both negative, and a curve in
        // the third quadrant reads badly; the caption states the signs of the file.
        let curve = Series { label: "load".into(), points: ld.iter().map(|r| (x_of(r).abs(), r.load.abs())).collect(), style: SeriesStyle::Line };
        let peak = ld.iter().max_by(|a, b| a.load.abs().total_cmp(&b.load.abs()));
        let signs = match peak {
            Some(p) if p.load < 0.0 || x_of(p) < 0.0 => format!(
                " Absolute values: at the peak load_displacement.csv has {} {} and load {} (negative: against the axis).",
                if relative { "relative_displacement" } else { "displacement" },
                if x_of(p) < 0.0 { "< 0" } else { "≥ 0" },
                if p.load < 0.0 { "< 0" } else { "≥ 0" }
            ),
            _ => " Absolute values (both positive in load_displacement.csv).".into(),
        };
        let mut series = vec![curve];
        let mut vlines = Vec::new();
        let mut caption = format!("Load against {what}.{signs}");
        if let Some(el) = eliminated {
            let mut steps: Vec<usize> = el.iter().map(|e| e.step).collect();
            steps.sort_unstable();
            steps.dedup();
            let events: Vec<(f64, f64)> = steps.iter().filter_map(|s| ld.iter().find(|r| r.step == *s)).map(|r| (x_of(r).abs(), r.load.abs())).collect();
            if events.len() < steps.len() {
                self.notes.push(format!("{} elimination step(s) are not in load_displacement.csv and are not marked", steps.len() - events.len()));
            }
            vlines = events.iter().map(|p| p.0).collect();
            caption = format!(
                "Load against {what}; red markers and dashed lines: steps with \
                 element elimination ({} elements in {} steps).{signs}",
                el.len(),
                events.len()
            );
            if !events.is_empty() {
                series.push(Series { label: "elimination".into(), points: events, style: SeriesStyle::Markers });
            }
        } else {
            self.notes.push("eliminated.csv not found: no elimination events marked".into());
        }
        let title = if relative {
            "Load against the controlled relative displacement"
        } else if meaning.displacement.as_deref().is_some_and(|d| d.starts_with("prescribed")) {
            "Load against prescribed displacement"
        } else {
            "Load against displacement"
        };
        let panel = Panel { x_label, y_label: meaning.load.as_ref().map_or("|load|".to_string(), |l| format!("|load| ({l})")), series, vlines, ..Panel::default() };
        let name = "load_displacement".to_string();
        let fig = plot_panels(&self.stem(&name), title, &[panel])?;
        self.push(name, caption, fig);
        Ok(())
    }

    /// Solver work per step: RVE Newton iterations and factorizations per RVE evaluation (the
    /// cost of FE² in machine-independent units), and the global Newton iterations.
    pub(crate) fn solver_work(&mut self, rows: &[SolverStep], eliminated: Option<&[Elimination]>) -> Result<(), PlotError> {
        let per_eval = |f: fn(&crate::results::RveWork) -> usize| -> Vec<(f64, f64)> {
            rows.iter().filter_map(|r| r.rve.filter(|w| w.evaluations > 0).map(|w| (r.step as f64, f(&w) as f64 / w.evaluations as f64))).collect()
        };
        let vlines: Vec<f64> = eliminated.unwrap_or(&[]).iter().map(|e| e.step as f64).collect();
        let mut panels = Vec::new();
        let rve_its = per_eval(|w| w.newton_iterations);
        if !rve_its.is_empty() {
            let series = vec![Series::line("Newton iterations per RVE evaluation", rve_its), Series::line("factorizations per RVE evaluation", per_eval(|w| w.factorizations))];
            panels.push(Panel { title: "RVE solves".into(), x_label: "step".into(), y_label: "per evaluation".into(), series, vlines: vlines.clone(), ..Panel::default() });
        }
        let global = rows.iter().map(|r| (r.step as f64, r.global_iterations as f64)).collect();
        panels.push(Panel {
            title: "global Newton".into(),
            x_label: "step".into(),
            y_label: "iterations".into(),
            series: vec![Series::line("global iterations", global)],
            vlines,
            ..Panel::default()
        });
        let name = "solver_work".to_string();
        let fig = plot_panels(&self.stem(&name), "Solver work per step", &panels)?;
        let caption = if panels.len() == 2 {
            "RVE Newton iterations and tangent factorizations per RVE evaluation in each step (left), global Newton iterations per step (right); dashed lines: elimination steps."
        } else {
            "Global Newton iterations per step (no RVE counts in this run); dashed lines: elimination steps."
        };
        self.push(name, caption.into(), fig);
        Ok(())
    }

    /// C*_ij against time, diagonal and coupling terms: one figure per watched element
    /// (`[output] watch`), else for the first eliminated element, else the first point — a
    /// figure per linked point would bury the report (40 in the main job).
    pub(crate) fn tangents(&mut self, rows: &[TangentRow], watched: &[String], eliminated: Option<&[Elimination]>) -> Result<(), PlotError> {
        const NAMES: [&str; 9] = ["C11", "C12", "C13", "C21", "C22", "C23", "C31", "C32", "C33"];
        const DIAG: [usize; 3] = [0, 4, 8];
        const OFF: [usize; 6] = [1, 3, 2, 6, 5, 7];
        let present = elements_in_order(rows.iter().map(|r| r.element.as_str()));
        if present.is_empty() {
            // A single-scale run writes the header only: no empty chart.
            self.notes.push("tangents.csv has no rows (no linked points): C* figures skipped".into());
            return Ok(());
        }
        let mut chosen: Vec<String> = present.iter().filter(|e| watched.contains(e)).cloned().collect();
        let why = if chosen.is_empty() {
            let first_eliminated = eliminated.and_then(|el| el.iter().map(|e| e.element.clone()).find(|e| present.contains(e)));
            let (el, why) = match first_eliminated {
                Some(e) => (e, "the first eliminated element"),
                None => (present.first().cloned().unwrap_or_default(), "the first linked point"),
            };
            chosen.push(el);
            why
        } else {
            "watched"
        };
        if chosen.len() < present.len() {
            self.notes.push(format!("C* figures for {} of the {} linked points in tangents.csv ({why}; set [output] watch to choose)", chosen.len(), present.len()));
        }
        for el in chosen {
            let mine: Vec<&TangentRow> = rows.iter().filter(|r| r.element == el).collect();
            let series = |ks: &[usize]| -> Vec<Series> { ks.iter().map(|&k| Series::line(NAMES[k], mine.iter().map(|r| (r.time, r.c[k])).collect())).collect() };
            let panels = [
                Panel { title: "normal and shear stiffness".into(), x_label: "time".into(), y_label: "C*".into(), series: series(&DIAG), ..Panel::default() },
                Panel { title: "coupling terms".into(), x_label: "time".into(), y_label: "C*".into(), series: series(&OFF), ..Panel::default() },
            ];
            let name = format!("tangents_{}", file_label(&el));
            let fig = plot_panels(&self.stem(&name), &format!("Homogenized tangent C* of element {el} ({why}) against time"), &panels)?;
            self.push(name, format!("Components of the homogenized tangent C* (Voigt xx, yy, xy) of element {el} ({why}) against time."), fig);
        }
        Ok(())
    }

    /// The virgin C* (step 0 of tangents.csv) of every linked point, when they differ: the
    /// scatter of per-point realizations (`[rve.NAME] generate`). Points sharing one RVE have
    /// one C*, and the figure would be flat lines.
    pub(crate) fn virgin_scatter(&mut self, rows: &[TangentRow]) -> Result<(), PlotError> {
        let virgin: Vec<&TangentRow> = rows.iter().filter(|r| r.time == 0.0).collect();
        let scale = virgin.iter().flat_map(|r| r.c).fold(0.0f64, |m, c| m.max(c.abs()));
        let differ = virgin.windows(2).any(|w| w[0].c.iter().zip(&w[1].c).any(|(a, b)| (a - b).abs() > 1e-9 * scale));
        if virgin.len() < 2 || !differ {
            return Ok(());
        }
        let stats = |k: usize| {
            let n = virgin.len() as f64;
            let mean = virgin.iter().map(|r| r.c[k]).sum::<f64>() / n;
            let sd = (virgin.iter().map(|r| (r.c[k] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            (mean, sd)
        };
        let series = |ks: &[(usize, &str)]| -> Vec<Series> {
            ks.iter()
                .map(|&(k, name)| Series { label: name.into(), points: virgin.iter().enumerate().map(|(i, r)| (i as f64, r.c[k])).collect(), style: SeriesStyle::Markers })
                .collect()
        };
        let x_label = "linked point (tangents.csv order)".to_string();
        let panels = [
            Panel {
                title: "normal and shear stiffness".into(),
                x_label: x_label.clone(),
                y_label: "virgin C*".into(),
                series: series(&[(0, "C11"), (4, "C22"), (8, "C33")]),
                ..Panel::default()
            },
            Panel { title: "coupling terms".into(), x_label, y_label: "virgin C*".into(), series: series(&[(1, "C12"), (2, "C13"), (5, "C23")]), ..Panel::default() },
        ];
        let name = "virgin_tangents".to_string();
        let fig = plot_panels(&self.stem(&name), "Virgin C* of each linked point", &panels)?;
        let summary: Vec<String> = [(0, "C11"), (4, "C22"), (8, "C33")]
            .iter()
            .map(|&(k, n)| {
                let (mean, sd) = stats(k);
                format!("{n} {mean:.4e} ± {sd:.2e} ({:.1} %)", 100.0 * sd / mean.abs())
            })
            .collect();
        self.push(
            name,
            format!("Virgin homogenized tangent of each of the {} linked points (their own realizations); mean ± standard deviation: {}.", virgin.len(), summary.join(", ")),
            fig,
        );
        Ok(())
    }

    /// Localization indicator min_θ det Q / det Q₀ against time, one series per element, with
    /// the tolerance drawn; beyond ten elements the lines are coloured by element order (a
    /// colour bar from the first label to the last) instead of a legend.
    pub(crate) fn det_ratio(&mut self, rows: &[BifurcationRow], tolerance: Option<f64>) -> Result<(), PlotError> {
        let elements = elements_in_order(rows.iter().map(|r| r.element.as_str()));
        if elements.is_empty() {
            self.notes.push("bifurcation.csv has no rows (no linked points): localization figure skipped".into());
            return Ok(());
        }
        let series: Vec<Series> = elements
            .iter()
            .map(|el| {
                let pts = rows.iter().filter(|r| &r.element == el).map(|r| (r.time, r.det_ratio)).collect();
                Series::line(format!("element {el}"), pts)
            })
            .collect();
        let hlines = tolerance.map(|t| vec![(t, format!("tolerance {t}"))]).unwrap_or_default();
        let many = series.len() > crate::draw::PALETTE.len();
        let panel = Panel { x_label: "time".into(), y_label: "min det Q / initial det Q".into(), series, hlines, ..Panel::default() };
        let name = "det_ratio".to_string();
        let fig = plot_panels(&self.stem(&name), "Localization indicator", &[panel])?;
        let colours = if many {
            format!(" Lines coloured by element label order, from blue (element {}) through green to red (element {}).", elements[0], elements[elements.len() - 1])
        } else {
            String::new()
        };
        let tol = tolerance.map_or(String::new(), |t| format!(" (dashed: {t})"));
        self.push(
            name,
            format!(
                "Ratio of the minimum of det Q(θ) to its initial value against time, for the {} linked element(s); \
                 the RVE localizes where it falls to the tolerance{tol}.{colours}",
                elements.len()
            ),
            fig,
        );
        Ok(())
    }

    /// det Q(θ) at the chosen steps, cartesian and polar, one pair of figures per watched
    /// element (else the first); the other elements' curves (each point at its localization)
    /// go to a table: element, step, min det Q and its θ.
    pub(crate) fn det_q_curves(&mut self, pts: &[CurvePoint], watched: &[String]) -> Result<(), PlotError> {
        let present = elements_in_order(pts.iter().map(|p| p.element.as_str()));
        let show = shown(&present, watched);
        let mut rows = Vec::new();
        for el in present.iter().filter(|e| !show.contains(e)) {
            let mine: Vec<&CurvePoint> = pts.iter().filter(|p| &p.element == el).collect();
            let last = mine.iter().map(|p| p.step).max().unwrap_or(0);
            let min = mine.iter().filter(|p| p.step == last).min_by(|a, b| a.det_q.total_cmp(&b.det_q));
            if let Some(m) = min {
                rows.push(vec![el.clone(), last.to_string(), format!("{:.4e}", m.det_q), format!("{:.1}", m.theta_deg)]);
            }
        }
        if !rows.is_empty() {
            self.tables.push(SummaryTable {
                id: "detq_table".into(),
                title: format!("det Q(θ) of the {} other linked points with curves (not watched)", rows.len()),
                header: vec!["element".into(), "step".into(), "min det Q".into(), "θ at min [deg]".into()],
                rows,
            });
        }
        for el in show {
            let mine: Vec<&CurvePoint> = pts.iter().filter(|p| p.element == el).collect();
            let mut steps: Vec<usize> = mine.iter().map(|p| p.step).collect();
            steps.sort_unstable();
            steps.dedup();
            let curve = |s: usize| -> Vec<(f64, f64)> {
                let mut c: Vec<(f64, f64)> = mine.iter().filter(|p| p.step == s).map(|p| (p.theta_deg, p.det_q)).collect();
                c.sort_by(|a, b| a.0.total_cmp(&b.0));
                c
            };
            let cart: Vec<Series> = steps.iter().map(|&s| Series::line(format!("step {s}"), curve(s))).collect();
            let panel = Panel { x_label: "θ [deg]".into(), y_label: "det Q(θ)".into(), series: cart, ..Panel::default() };
            let label = file_label(&el);
            let name = format!("detq_{label}");
            let fig = plot_panels(&self.stem(&name), &format!("det Q(θ) of element {el}"), &[panel])?;
            self.push(name, format!("Determinant of the acoustic tensor against band-normal angle θ, element {el}, at the chosen steps."), fig);
            // Polar: r = det Q / max det Q over the shown steps; det Q(θ + 180°) = det Q(θ)
            // closes the curve; negative values (past localization) are drawn at r = 0.
            let max = mine.iter().map(|p| p.det_q).filter(|v| v.is_finite()).fold(0.0f64, f64::max);
            let scale = if max > 0.0 { 1.0 / max } else { 1.0 };
            let polar: Vec<Series> = steps
                .iter()
                .map(|&s| {
                    let c = curve(s);
                    let mut xy = Vec::with_capacity(2 * c.len() + 1);
                    for half in [0.0, 180.0] {
                        for &(t, d) in &c {
                            let r = (d * scale).max(0.0);
                            let a = (t + half).to_radians();
                            xy.push((r * a.cos(), r * a.sin()));
                        }
                    }
                    if let Some(&first) = xy.first() {
                        xy.push(first);
                    }
                    Series::line(format!("step {s}"), xy)
                })
                .collect();
            let panel = Panel {
                x_label: "det Q cos θ (normalized)".into(),
                y_label: "det Q sin θ (normalized)".into(),
                series: polar,
                equal_aspect: true,
                circles: vec![0.25, 0.5, 0.75, 1.0],
                ..Panel::default()
            };
            let name = format!("detq_polar_{label}");
            let fig = plot_panels(&self.stem(&name), &format!("det Q(θ) of element {el}, polar"), &[panel])?;
            self.push(
                name,
                format!("Polar plot of det Q(θ) of element {el} normalized by its largest value (grey circles at 0.25, 0.5, 0.75, 1); negative values are drawn at the origin."),
                fig,
            );
        }
        Ok(())
    }

    /// σ_xx on the global mesh of the last written step, eliminated elements removed.
    pub(crate) fn global_contour(&mut self, vtu: &Path) -> Result<(), PlotError> {
        let mesh = VtuMesh::read(vtu)?;
        let Some(sxx) = sigma_xx(&mesh) else {
            self.notes.push(format!("{}: no cell data `sigma_xx` or `stress`: global σ_xx contour skipped", vtu.display()));
            return Ok(());
        };
        let status = mesh.cell_array("status");
        let mut c = TriContour { field_label: "σ_xx".into(), points: mesh.points.clone(), ..TriContour::default() };
        let mut values = Vec::new();
        let mut removed = 0;
        // Cohesive elements at or past CRACK_DAMAGE: the crack, drawn black along their mid-lines.
        let damage = mesh.cell_array("damage");
        let mut interfaces = 0;
        for (cell, &v) in sxx.iter().enumerate() {
            if mesh.types[cell] == VTK_QUAD {
                interfaces += 1;
                if damage.is_some_and(|d| d.values[cell * d.components] >= CRACK_DAMAGE) {
                    let n = mesh.cell(cell);
                    let p = |i: usize| mesh.points[n[i]];
                    let mid = |a: [f64; 2], b: [f64; 2]| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
                    c.marks.push([mid(p(0), p(3)), mid(p(1), p(2))]);
                }
                continue;
            }
            if mesh.types[cell] != VTK_TRIANGLE {
                continue;
            }
            if status.is_some_and(|s| s.values[cell * s.components] == 0.0) {
                removed += 1;
                continue;
            }
            let n = mesh.cell(cell);
            c.triangles.push([n[0], n[1], n[2]]);
            values.push(v);
        }
        c.values = Some(values);
        let stem = file_stem(vtu);
        c.title = format!("σ_xx, {stem}");
        let name = "global_sigma_xx".to_string();
        let fig = plot_contour(&self.stem(&name), &c)?;
        let cracks = if interfaces > 0 { format!(" Black: the {} of {interfaces} cohesive elements with damage ≥ {CRACK_DAMAGE}.", c.marks.len()) } else { String::new() };
        self.push(name, format!("σ_xx on the global mesh at the last written step ({stem}); {removed} eliminated element(s) removed.{cracks}"), fig);
        Ok(())
    }

    /// The macro crack as the method grew it: each eliminated element of the global mesh
    /// coloured by the step of its elimination, intact elements grey. Cells are matched to
    /// `eliminated.csv` by their element labels (the VTU's `label` array).
    pub(crate) fn elimination_sequence(&mut self, vtu: &Path, eliminated: &[Elimination]) -> Result<(), PlotError> {
        let mesh = VtuMesh::read(vtu)?;
        let step_of = |label: u64| eliminated.iter().find(|e| e.element.parse::<u64>().is_ok_and(|l| l == label)).map(|e| e.step as f64);
        let mut c = TriContour { field_label: "elimination step".into(), points: mesh.points.clone(), edges: true, ..TriContour::default() };
        let mut values = Vec::new();
        for cell in 0..mesh.n_cells() {
            if mesh.types[cell] != VTK_TRIANGLE {
                continue;
            }
            let n = mesh.cell(cell);
            c.triangles.push([n[0], n[1], n[2]]);
            values.push(step_of(mesh.cell_labels[cell]).unwrap_or(f64::NAN));
        }
        let shown = values.iter().filter(|v| v.is_finite()).count();
        if shown < eliminated.len() {
            self.notes.push(format!("{} eliminated element(s) of eliminated.csv are not triangles of {}", eliminated.len() - shown, vtu.display()));
        }
        let mut steps: Vec<usize> = eliminated.iter().map(|e| e.step).collect();
        steps.sort_unstable();
        steps.dedup();
        let first = steps.first().map_or(String::from("none"), |s| format!("{s} ({} element(s))", eliminated.iter().filter(|e| e.step == *s).count()));
        c.values = Some(values);
        c.title = "Elimination sequence".into();
        let name = "elimination_sequence".to_string();
        let fig = plot_contour(&self.stem(&name), &c)?;
        self.push(
            name,
            format!(
                "Global mesh with each eliminated element coloured by the step of its elimination, intact elements grey: \
                 {} element(s) in {} step(s), first at step {first}.",
                eliminated.len(),
                steps.len()
            ),
            fig,
        );
        Ok(())
    }

    /// One RVE at its last written step on its deformed mesh, displacements magnified so the
    /// largest is 5 % of the cell size (the factor is in the caption), every cohesive element
    /// drawn along its mid-line coloured by its damage (0 blue → 1 red), triangles grey: opened
    /// cracks show as gaps and red lines.
    pub(crate) fn rve_contour(&mut self, element: &str, vtu: &Path) -> Result<(), PlotError> {
        let mesh = VtuMesh::read(vtu)?;
        let damage = mesh.cell_array("damage");
        let (x0, x1, y0, y1) = mesh.points.iter().fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |b, p| (b.0.min(p[0]), b.1.max(p[0]), b.2.min(p[1]), b.3.max(p[1])));
        let size = (x1 - x0).max(y1 - y0);
        let (points, magnification) = match mesh.point_array("displacement").filter(|a| a.components >= 2) {
            Some(u) => {
                let at = |n: usize| [u.values[n * u.components], u.values[n * u.components + 1]];
                let largest = (0..mesh.points.len()).map(|n| at(n)[0].hypot(at(n)[1])).filter(|v| v.is_finite()).fold(0.0f64, f64::max);
                let m = if largest > 0.0 && size > 0.0 { 0.05 * size / largest } else { 0.0 };
                (mesh.points.iter().enumerate().map(|(n, p)| [p[0] + m * at(n)[0], p[1] + m * at(n)[1]]).collect(), Some(m))
            }
            None => {
                self.notes.push(format!("{}: no point data `displacement`: RVE drawn undeformed", vtu.display()));
                (mesh.points.clone(), None)
            }
        };
        let mut c = TriContour { field_label: "damage".into(), points, limits: Some((0.0, 1.0)), ..TriContour::default() };
        let mut cracked = 0;
        for cell in 0..mesh.n_cells() {
            let n = mesh.cell(cell);
            match mesh.types[cell] {
                VTK_TRIANGLE => c.triangles.push([n[0], n[1], n[2]]),
                // Cohesive: nodes 1–2 bottom face, 3–4 top (node 4 faces node 1); the mid-line
                // runs between the face midpoints, so it stays visible when the faces open.
                VTK_QUAD => {
                    let d = damage.map_or(f64::NAN, |d| d.values[cell * d.components]);
                    let p = |i: usize| c.points[n[i]];
                    let mid = |a: [f64; 2], b: [f64; 2]| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
                    c.segments.push(([mid(p(0), p(3)), mid(p(1), p(2))], d));
                    cracked += usize::from(d >= CRACK_DAMAGE);
                }
                _ => {}
            }
        }
        // Most damaged on top.
        c.segments.sort_by(|a, b| a.1.total_cmp(&b.1));
        if damage.is_none() {
            self.notes.push(format!("{}: no cell data `damage`: cohesive elements not coloured", vtu.display()));
        }
        let stem = file_stem(vtu);
        let shape = match magnification {
            Some(m) => format!("deformed, displacements × {}", crate::draw::tick(m, m)),
            None => "undeformed".into(),
        };
        c.title = format!("Damage in the RVE of element {element} ({stem}, {shape})");
        let name = format!("rve_{}", file_label(element));
        let fig = plot_contour(&self.stem(&name), &c)?;
        self.push(
            name,
            format!(
                "RVE of element {element} at its last written step ({stem}), {shape}: every cohesive element drawn along its mid-line coloured by its damage (0 blue to 1 red; {cracked} of {} at ≥ {CRACK_DAMAGE}), bulk triangles grey.",
                c.segments.len()
            ),
            fig,
        );
        Ok(())
    }
}

impl Figures {
    /// One table row per RVE that has a VTU series but no contour figure: element, step of
    /// elimination (if any), its last file, cohesive elements, how many are cracked (damage ≥
    /// [`CRACK_DAMAGE`]) and the largest damage.
    pub(crate) fn rve_table(&mut self, rves: &[(String, PathBuf)], eliminated: Option<&[Elimination]>) -> Result<(), PlotError> {
        if rves.is_empty() {
            return Ok(());
        }
        let mut rows = Vec::new();
        for (element, path) in rves {
            let mesh = VtuMesh::read(path)?;
            let damage = mesh.cell_array("damage");
            let quads: Vec<usize> = (0..mesh.n_cells()).filter(|&c| mesh.types[c] == VTK_QUAD).collect();
            let d = |c: usize| damage.map_or(f64::NAN, |a| a.values[c * a.components]);
            let cracked = quads.iter().filter(|&&c| d(c) >= CRACK_DAMAGE).count();
            let largest = quads.iter().map(|&c| d(c)).fold(f64::NAN, f64::max);
            let step = eliminated.and_then(|el| el.iter().find(|e| &e.element == element)).map_or("—".to_string(), |e| e.step.to_string());
            rows.push(vec![
                element.clone(),
                step,
                file_stem(path),
                quads.len().to_string(),
                cracked.to_string(),
                if largest.is_finite() { format!("{largest:.3}") } else { "—".into() },
            ]);
        }
        self.tables.push(SummaryTable {
            id: "rve_table".into(),
            title: format!("The {} other RVEs with VTU files (not watched; set [output] watch for their figures)", rows.len()),
            header: ["element", "eliminated at step", "last file", "cohesive elements", &format!("damage ≥ {CRACK_DAMAGE}"), "largest damage"].map(String::from).to_vec(),
            rows,
        });
        Ok(())
    }
}

fn file_stem(p: &Path) -> String {
    p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

/// σ_xx per cell: the scalar `sigma_xx`, else component 0 of `stress` ([xx, yy, xy, …]).
fn sigma_xx(mesh: &VtuMesh) -> Option<Vec<f64>> {
    if let Some(a) = mesh.cell_array("sigma_xx") {
        return Some(a.values.iter().step_by(a.components).copied().collect());
    }
    mesh.cell_array("stress").map(|a| a.values.iter().step_by(a.components).copied().collect())
}

/// The last file of the run's series `dir/<pvd>` (its index of the VTU files it wrote), or,
/// in a directory without that `.pvd`, the highest-numbered `vtk/<prefix><key>_<step>.vtu`.
pub(crate) fn last_written(dir: &Path, pvd: &str, vtk: &Path, prefix: &str, key: &str) -> Result<Option<PathBuf>, PlotError> {
    let index = dir.join(pvd);
    if index.is_file() {
        return crate::vtu::last_in_series(&index);
    }
    Ok(last_vtu_files(vtk, prefix)?.into_iter().find(|(k, _)| k == key).map(|(_, p)| p))
}

/// The RVEs with a VTU series: `(element label, last file)` from every `dir/rve_<label>.pvd`,
/// or, without any, from the highest-numbered `vtk/rve_<label>_<step>.vtu` per label.
pub(crate) fn rve_series(dir: &Path, vtk: &Path) -> Result<Vec<(String, PathBuf)>, PlotError> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| PlotError::io(dir, e))? {
        let path = entry.map_err(|e| PlotError::io(dir, e))?.path();
        let label = path.file_name().and_then(|n| n.to_str()).and_then(|n| n.strip_prefix("rve_")).and_then(|n| n.strip_suffix(".pvd")).map(str::to_string);
        if let Some(label) = label {
            if let Some(last) = crate::vtu::last_in_series(&path)? {
                found.push((label, last));
            }
        }
    }
    if found.is_empty() {
        return last_vtu_files(vtk, "rve_");
    }
    found.sort_by(|a, b| (a.0.parse::<u64>().ok(), &a.0).cmp(&(b.0.parse::<u64>().ok(), &b.0)));
    Ok(found)
}

/// The `.vtu` files of `vtk/` named `<prefix><key>_<step>.vtu`: for each key the one with the
/// largest step. `global_00012.vtu` has key "" and `rve_17_00012.vtu` has key "17".
pub(crate) fn last_vtu_files(vtk: &Path, prefix: &str) -> Result<Vec<(String, PathBuf)>, PlotError> {
    let mut found: Vec<(String, u64, PathBuf)> = Vec::new();
    let entries = std::fs::read_dir(vtk).map_err(|e| PlotError::io(vtk, e))?;
    for entry in entries {
        let path = entry.map_err(|e| PlotError::io(vtk, e))?.path();
        let Some(name) = path.file_name().and_then(|n| n.to_str()) else { continue };
        let Some(body) = name.strip_prefix(prefix).and_then(|b| b.strip_suffix(".vtu")) else {
            continue;
        };
        let (key, step) = match body.rsplit_once('_') {
            Some((k, s)) => (k.to_string(), s),
            None => (String::new(), body),
        };
        let Ok(step) = step.parse::<u64>() else { continue };
        match found.iter_mut().find(|f| f.0 == key) {
            Some(f) if f.1 < step => (f.1, f.2) = (step, path),
            Some(_) => {}
            None => found.push((key, step, path)),
        }
    }
    // Numeric element labels sort as numbers (9 before 10), others as text.
    found.sort_by(|a, b| (a.0.parse::<u64>().ok(), &a.0).cmp(&(b.0.parse::<u64>().ok(), &b.0)));
    Ok(found.into_iter().map(|(k, _, p)| (k, p)).collect())
}
