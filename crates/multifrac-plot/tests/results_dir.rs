//! End-to-end tests of `plot_results_dir` on synthetic results directories laid out as the
//! README's "Outputs of a run" lists. The data are made here (closed-form curves on small meshes), so each
//! assertion checks that what was put in shows up in the pictures and the page.

use multifrac_plot::{plot_results_dir, plot_xy, PlotError, Series, PALETTE};
use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A fresh directory under the system temp dir, unique per test and process.
fn temp_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    let d = std::env::temp_dir().join(format!("multifrac-plot-{tag}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

/// An ASCII VTU in the layout of VTK's XML UnstructuredGrid format.
fn vtu(points: &[[f64; 2]], cells: &[Vec<usize>], types: &[u8], cell_data: &[(&str, usize, Vec<f64>)]) -> String {
    vtu_with_points(points, cells, types, &[], cell_data)
}

/// [`vtu`] with point data arrays too.
fn vtu_with_points(points: &[[f64; 2]], cells: &[Vec<usize>], types: &[u8], point_data: &[(&str, usize, Vec<f64>)], cell_data: &[(&str, usize, Vec<f64>)]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">", points.len(), cells.len());
    s.push_str("<PointData>\n");
    for (name, nc, v) in point_data {
        let vals: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
        let _ = writeln!(s, "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{nc}\" format=\"ascii\">\n{}\n</DataArray>", vals.join(" "));
    }
    s.push_str("</PointData>\n<CellData>\n");
    for (name, nc, v) in cell_data {
        // Labels are integers (the readers refuse "1e0" there).
        let vals: Vec<String> = v.iter().map(|x| if *name == "label" { format!("{x}") } else { format!("{x:e}") }).collect();
        let _ = writeln!(s, "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{nc}\" format=\"ascii\">\n{}\n</DataArray>", vals.join(" "));
    }
    s.push_str("</CellData>\n<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n");
    for p in points {
        let _ = writeln!(s, "{} {} 0", p[0], p[1]);
    }
    s.push_str("</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    let mut offsets = Vec::new();
    let mut n = 0;
    for c in cells {
        n += c.len();
        offsets.push(n.to_string());
        let _ = writeln!(s, "{}", c.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(" "));
    }
    let _ = writeln!(s, "</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n{}\n</DataArray>", offsets.join(" "));
    let t: Vec<String> = types.iter().map(|t| t.to_string()).collect();
    let _ = writeln!(s, "<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n{}\n</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>", t.join(" "));
    s
}

/// nx × ny grid of squares on [0, lx] × [0, ly], two triangles each, counter-clockwise.
fn grid(nx: usize, ny: usize, lx: f64, ly: f64) -> (Vec<[f64; 2]>, Vec<Vec<usize>>) {
    let mut pts = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            pts.push([lx * i as f64 / nx as f64, ly * j as f64 / ny as f64]);
        }
    }
    let id = |i: usize, j: usize| j * (nx + 1) + i;
    let mut tris = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            tris.push(vec![id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            tris.push(vec![id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (pts, tris)
}

/// Global beam mesh: σ_xx linear in y (bending, tension at the bottom), `removed` cells with
/// status 0.
fn global_vtu(removed: &[usize]) -> String {
    let (pts, tris) = grid(20, 4, 100.0, 20.0);
    let sxx: Vec<f64> = tris
        .iter()
        .flat_map(|t| {
            let yc = t.iter().map(|&i| pts[i][1]).sum::<f64>() / 3.0;
            [(10.0 - yc) * 0.8, 0.1, 0.0]
        })
        .collect();
    let status: Vec<f64> = (0..tris.len()).map(|c| if removed.contains(&c) { 0.0 } else { 1.0 }).collect();
    let labels: Vec<f64> = (0..tris.len()).map(|c| global_label(c) as f64).collect();
    let types = vec![5u8; tris.len()];
    vtu(&pts, &tris, &types, &[("stress", 3, sxx), ("status", 1, status), ("label", 1, labels)])
}

/// Element label of global cell `c`: a permutation of 1..=160 (37 is prime to 160), as an
/// exported mesh numbers its elements in an order unrelated to the file's cell order.
fn global_label(c: usize) -> usize {
    (c * 37 + 5) % 160 + 1
}

/// The global cell that carries element label `label`.
fn global_cell(label: usize) -> usize {
    (0..160).find(|&c| global_label(c) == label).unwrap()
}

/// RVE: 10 × 10 triangles on the unit square, split at x = 0.5 by a column of 10 cohesive
/// quads (duplicated nodes); quads `0..cracked` carry damage 1.0, the rest 0.2; displacement:
/// the right half moved by 0.004 in x (an opened crack), the left half at rest.
fn rve_vtu(cracked: usize) -> String {
    let (mut pts, mut cells) = grid(10, 10, 1.0, 1.0);
    // Duplicate the x = 0.5 column of nodes for the right half's triangles.
    let col: Vec<usize> = (0..=10).map(|j| j * 11 + 5).collect();
    let dup: Vec<usize> = col
        .iter()
        .map(|&i| {
            pts.push(pts[i]);
            pts.len() - 1
        })
        .collect();
    for c in cells.iter_mut() {
        let right = c.iter().any(|&i| pts[i][0] > 0.5 + 1e-9);
        if right {
            for n in c.iter_mut() {
                if let Some(k) = col.iter().position(|&i| i == *n) {
                    *n = dup[k];
                }
            }
        }
    }
    let n_tri = cells.len();
    let mut types = vec![5u8; n_tri];
    for j in 0..10 {
        // bottom face (left side) nodes 1–2 going up, top face (right side) 3–4 back down.
        cells.push(vec![col[j], col[j + 1], dup[j + 1], dup[j]]);
        types.push(9);
    }
    let sxx: Vec<f64> = (0..cells.len()).map(|c| (c % 17) as f64 * 0.3 - 2.0).collect();
    let damage: Vec<f64> = (0..cells.len())
        .map(|c| {
            if c < n_tri {
                0.0
            } else if c - n_tri < cracked {
                1.0
            } else {
                0.2
            }
        })
        .collect();
    let right: Vec<bool> = (0..pts.len()).map(|n| dup.contains(&n) || pts[n][0] > 0.5 + 1e-9).collect();
    let u: Vec<f64> = right.iter().flat_map(|&r| [if r { 0.004 } else { 0.0 }, 0.0]).collect();
    vtu_with_points(&pts, &cells, &types, &[("displacement", 2, u)], &[("sigma_xx", 1, sxx), ("damage", 1, damage)])
}

/// A complete synthetic results directory.
fn full_dir(tag: &str, removed: &[usize], cracked: usize) -> PathBuf {
    let d = temp_dir(tag);
    write(
        &d.join("summary.json"),
        r#"{"status": "stopped_global_failure", "steps_completed": 20, "peak_load": 42.5,
 "eliminated": [7, 8, 9], "first_localization_step": 11, "wall_seconds": 3.25, "extra_key": {"a": 1}}"#,
    );
    write(&d.join("config.toml"), "[analysis]\nkind = \"fe2\" # a < b & c\n[output]\nwatch = [7, 8]\n");
    let mut ld = String::from("step,time,displacement,load\n");
    for s in 0..20 {
        let u = 0.05 * s as f64;
        let f = if s <= 12 { 40.0 * u } else { 24.0 - 30.0 * (u - 0.6) };
        let _ = writeln!(ld, "{s},{},{u},{f}", 0.1 * s as f64);
    }
    write(&d.join("load_displacement.csv"), &ld);
    write(&d.join("eliminated.csv"), "step,time,element\n12,1.2,7\n14,1.4,8\n14,1.4,9\n");
    // 4 RVE evaluations per step, iterations rising from 1 to 3 per evaluation.
    let mut work = String::from("step,time,global_iterations,cutbacks,rve_evaluations,rve_newton_iterations,rve_factorizations\n");
    for s in 1..20 {
        let its = 4 + (8 * s) / 19;
        let _ = writeln!(work, "{s},{},{},0,{},{},{}", 0.1 * s as f64, 2 + s % 3, 8, 2 * its, 2 * its + 1);
    }
    write(&d.join("solver_steps.csv"), &work);
    let mut tg = String::from("step,time,element,C11,C12,C13,C21,C22,C23,C31,C32,C33\n");
    let mut bf = String::from("step,time,element,det_min,theta_min_deg,det_ratio\n");
    for s in 0..20 {
        let t = 0.1 * s as f64;
        for (el, rate) in [(7, 0.04), (8, 0.02)] {
            let d = (1.0 - rate * s as f64).max(0.0);
            let _ = writeln!(
                tg,
                "{s},{t},{el},{},{},{},{},{},{},{},{},{}",
                5000.0 * d,
                1200.0 * d,
                30.0 * s as f64,
                1150.0 * d,
                4800.0 - 10.0 * s as f64,
                -20.0,
                25.0,
                -15.0 * d,
                1900.0 * d
            );
            let _ = writeln!(bf, "{s},{t},{el},{},0,{}", d * d * 1e7, d * d);
        }
    }
    write(&d.join("tangents.csv"), &tg);
    write(&d.join("bifurcation.csv"), &bf);
    let mut bc = String::from("step,time,element,theta_deg,detQ\n");
    for (s, amp) in [(0, 0.1), (10, 0.6)] {
        for k in 0..36 {
            let th = 5.0 * k as f64;
            let q = 1.0e7 * (1.0 - amp * (2.0 * th.to_radians()).cos().powi(2));
            let _ = writeln!(bc, "{s},{},7,{th},{q}", 0.1 * s as f64);
        }
    }
    write(&d.join("bifurcation_curves.csv"), &bc);
    write(&d.join("vtk/global_00000.vtu"), &global_vtu(&[]));
    write(&d.join("vtk/global_00019.vtu"), &global_vtu(removed));
    write(&d.join("vtk/rve_7_00000.vtu"), &rve_vtu(0));
    write(&d.join("vtk/rve_7_00019.vtu"), &rve_vtu(cracked));
    d
}

struct Pixels {
    w: u32,
    h: u32,
    rgb: Vec<[u8; 3]>,
}

fn load_png(path: &Path) -> Pixels {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgb8();
    let (w, h) = img.dimensions();
    Pixels { w, h, rgb: img.pixels().map(|p| p.0).collect() }
}

impl Pixels {
    fn count(&self, c: [u8; 3]) -> usize {
        self.rgb.iter().filter(|p| **p == c).count()
    }
    fn distinct(&self) -> usize {
        self.rgb.iter().collect::<HashSet<_>>().len()
    }
    /// Variance of the grey level (0..255): 0 for a blank image.
    fn variance(&self) -> f64 {
        let g: Vec<f64> = self.rgb.iter().map(|p| (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0).collect();
        let m = g.iter().sum::<f64>() / g.len() as f64;
        g.iter().map(|x| (x - m).powi(2)).sum::<f64>() / g.len() as f64
    }
    /// How many palette colours cover at least `min` pixels (= series drawn).
    fn palette_colours(&self, min: usize) -> usize {
        PALETTE.iter().filter(|c| self.count([c.0, c.1, c.2]) >= min).count()
    }
}

/// Checks that every figure file exists, is non-empty, and that the PNG decodes to a
/// picture with content (grey variance and colour count well above a blank or one-line image).
fn check_figure(dir: &Path, name: &str) -> Pixels {
    let png = dir.join("figures").join(format!("{name}.png"));
    let svg = dir.join("figures").join(format!("{name}.svg"));
    for f in [&png, &svg] {
        let len = std::fs::metadata(f).unwrap_or_else(|e| panic!("{}: {e}", f.display())).len();
        assert!(len > 1000, "{} is only {len} bytes", f.display());
    }
    let svg_text = std::fs::read_to_string(&svg).unwrap();
    assert!(svg_text.contains("<svg") && svg_text.contains("</svg>"), "{name}.svg is not an SVG");
    let p = load_png(&png);
    assert!(p.w >= 400 && p.h >= 300, "{name}: {}x{}", p.w, p.h);
    assert!(p.variance() > 30.0, "{name}: grey variance {} looks blank", p.variance());
    assert!(p.distinct() > 20, "{name}: only {} colours", p.distinct());
    p
}

/// Minimal HTML5 tag balance check: every non-void element closed in order, no stray `<`.
fn check_balanced(html: &str) {
    const VOID: [&str; 6] = ["meta", "img", "br", "hr", "link", "input"];
    assert!(html.starts_with("<!DOCTYPE html>"), "missing doctype");
    let mut stack: Vec<String> = Vec::new();
    let mut rest = &html["<!DOCTYPE html>".len()..];
    while let Some(i) = rest.find('<') {
        let j = rest[i..].find('>').map(|j| i + j).expect("unterminated tag");
        let tag = &rest[i + 1..j];
        assert!(!tag.contains('<'), "stray '<' inside tag {tag:.60}");
        let name: String = tag.trim_start_matches('/').chars().take_while(|c| c.is_ascii_alphanumeric()).collect::<String>().to_ascii_lowercase();
        assert!(!name.is_empty(), "unescaped '<' in text near {:.60}", &rest[i..]);
        if let Some(closing) = tag.strip_prefix('/') {
            assert_eq!(closing.trim(), stack.pop().unwrap_or_default(), "mis-nested </{closing}>");
        } else if !VOID.contains(&name.as_str()) {
            stack.push(name.clone());
        }
        rest = &rest[j + 1..];
        if name == "style" && !tag.starts_with('/') {
            let end = rest.find("</style>").expect("style not closed");
            rest = &rest[end..];
        }
    }
    assert!(stack.is_empty(), "unclosed elements: {stack:?}");
}

/// Standard base64 decoder (RFC 4648), written independently of the crate's encoder.
fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => (c - b'A') as u32,
            b'a'..=b'z' => (c - b'a' + 26) as u32,
            b'0'..=b'9' => (c - b'0' + 52) as u32,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("bad base64 char {c}"),
        }
    };
    let b = s.as_bytes();
    assert_eq!(b.len() % 4, 0);
    let mut out = Vec::new();
    for q in b.chunks(4) {
        let pad = q.iter().filter(|&&c| c == b'=').count();
        let n = q.iter().take(4 - pad).enumerate().fold(0u32, |n, (k, &c)| n | val(c) << (18 - 6 * k));
        out.extend_from_slice(&n.to_be_bytes()[1..4 - pad]);
    }
    out
}

/// All values of attribute `attr` in the page.
fn attribute_values<'a>(html: &'a str, attr: &str) -> Vec<&'a str> {
    let key = format!(" {attr}=\"");
    html.match_indices(&key)
        .map(|(i, _)| {
            let s = &html[i + key.len()..];
            &s[..s.find('"').unwrap()]
        })
        .collect()
}

// Setup: a full synthetic results directory (20 steps, 3 eliminations at steps 12 and 14,
// two watched elements, det Q curves at two steps, global and RVE VTUs). Expected: every
// standard figure exists as PNG+SVG with content; the xy figures show exactly
// as many palette colours as they have series (legend swatches share the colours, so a pixel
// floor of 40 separates a drawn series from anti-aliasing noise); the report is balanced HTML,
// inlines every figure as a decodable PNG data URI and references nothing external.
#[test]
fn full_results_dir_gives_all_figures_and_a_self_contained_report() {
    let d = full_dir("full", &[38, 39, 40, 41], 10);
    let rep = plot_results_dir(&d).unwrap();
    let names: Vec<&str> = rep.figures.iter().map(|f| f.name.as_str()).collect();
    let expected = ["load_displacement", "solver_work", "tangents_7", "tangents_8", "det_ratio", "detq_7", "detq_polar_7", "global_sigma_xx", "elimination_sequence", "rve_7"];
    assert_eq!(names, expected);
    assert!(rep.notes.is_empty(), "{:?}", rep.notes);

    let ld = check_figure(&d, "load_displacement");
    // one curve (palette 0) + elimination markers (palette 1); the dashed markers are red.
    assert_eq!(ld.palette_colours(40), 2);
    assert!(ld.count([200, 0, 0]) > 100, "dashed elimination lines missing");
    // RVE panel: iterations and factorizations per evaluation (palette 0, 1); global panel: one
    // series (palette 0); elimination steps dashed in both.
    let work = check_figure(&d, "solver_work");
    assert_eq!(work.palette_colours(40), 2);
    assert!(work.count([200, 0, 0]) > 100, "dashed elimination lines missing");
    for el in ["tangents_7", "tangents_8"] {
        // panel 1 has three series, panel 2 six: palette colours 0..6 in all.
        assert_eq!(check_figure(&d, el).palette_colours(40), 6, "{el}");
    }
    assert_eq!(check_figure(&d, "det_ratio").palette_colours(40), 2);
    assert_eq!(check_figure(&d, "detq_7").palette_colours(40), 2);
    let polar = check_figure(&d, "detq_polar_7");
    assert_eq!(polar.palette_colours(40), 2);
    assert!(polar.count([190, 190, 190]) > 500, "reference circles missing");
    let global = check_figure(&d, "global_sigma_xx");
    assert!(global.distinct() > 40, "contour has only {} colours", global.distinct());
    check_figure(&d, "rve_7");

    let html = std::fs::read_to_string(&rep.report).unwrap();
    check_balanced(&html);
    let srcs = attribute_values(&html, "src");
    assert_eq!(srcs.len(), expected.len());
    for s in &srcs {
        let data = s.strip_prefix("data:image/png;base64,").expect("only PNG data URIs");
        let img = image::load_from_memory_with_format(&base64_decode(data), image::ImageFormat::Png).unwrap();
        assert!(img.width() >= 400);
    }
    assert!(attribute_values(&html, "href").is_empty(), "no links: the page is self-contained");
    assert!(!html.contains("http://") && !html.contains("https://"));
    // Inputs escaped, summary (including unknown keys) shown, per-step table complete.
    assert!(html.contains("a &lt; b &amp; c") && !html.contains("a < b"));
    assert!(html.contains("stopped_global_failure") && html.contains("7, 8, 9") && html.contains("extra_key"));
    assert_eq!(html.matches("<tr><td>").count(), 20);
    assert!(html.contains("<td class=\"k\">8, 9</td>"), "eliminations of step 14 in the table");
    // Kept on failure for inspection; removed when every check passed.
    std::fs::remove_dir_all(&d).ok();
}

// Setup: the same directory twice, once with 4 global cells eliminated and 10 cracked cohesive
// elements in the RVE, once with none. Expected: removing cells leaves more white pixels in
// the global contour (4 of 160 cells ≈ 2.5 % of the mesh area ≈ 5000 px at this size; the
// floor 1000 leaves room for edge effects); the cracked elements are drawn in the exact top
// colour of the damage scale (210, 0, 0) along a line of ~800 px at 2 px width (floor 1000 px;
// damage 0.2 and the colour bar's strips are never exactly that colour); the largest
// displacement 0.004 is magnified to 5 % of the unit cell: × 12.5 in the caption.
#[test]
fn eliminated_cells_are_removed_and_cracks_are_drawn() {
    let with = full_dir("with", &[38, 39, 40, 41], 10);
    let without = full_dir("without", &[], 0);
    plot_results_dir(&with).unwrap();
    plot_results_dir(&without).unwrap();
    let white = [255, 255, 255];
    let g1 = load_png(&with.join("figures/global_sigma_xx.png"));
    let g0 = load_png(&without.join("figures/global_sigma_xx.png"));
    assert!(g1.count(white) > g0.count(white) + 1000, "{} vs {}", g1.count(white), g0.count(white));
    let red = [210, 0, 0];
    let r1 = load_png(&with.join("figures/rve_7.png"));
    let r0 = load_png(&without.join("figures/rve_7.png"));
    assert!(r1.count(red) > r0.count(red) + 1000, "{} vs {}", r1.count(red), r0.count(red));
    let rep = plot_results_dir(&with).unwrap();
    let caption = &rep.figures.iter().find(|f| f.name == "rve_7").unwrap().caption;
    assert!(caption.contains("displacements × 12.5") && caption.contains("10 of 10 at ≥ 0.99"), "{caption}");
    std::fs::remove_dir_all(&with).ok();
    std::fs::remove_dir_all(&without).ok();
}

// Setup: eliminated.csv removes element 7 at step 12 and elements 8, 9 at step 14; the VTU's
// cells carry those labels in permuted positions (global_label). Expected: the colour scale
// spans steps 12..14, so element 7 is filled with the exact bottom colour (0, 0, 200) and 8, 9
// with the exact top colour (210, 0, 0) — the colour bar's strips are never exactly those.
// One cell is 12.5 of the 2000 mesh units², about 1000 px at this size less its grey edges:
// floors of 400 px (one cell) and 800 px (two) hold, and a figure keyed by cell index instead
// of label would put the colours elsewhere: the coloured pixels must lie where the labelled
// cells are (8 and 9 in the right half), the 157 intact cells grey.
#[test]
fn elimination_sequence_colours_eliminated_elements_by_step() {
    let d = full_dir("sequence", &[global_cell(7), global_cell(8), global_cell(9)], 0);
    let rep = plot_results_dir(&d).unwrap();
    let fig = rep.figures.iter().find(|f| f.name == "elimination_sequence").expect("figure written");
    assert!(fig.caption.contains("3 element(s) in 2 step(s), first at step 12 (1 element(s))"), "{}", fig.caption);
    let p = check_figure(&d, "elimination_sequence");
    let mean_x = |c: [u8; 3]| {
        let xs: Vec<f64> = p.rgb.iter().enumerate().filter(|(_, q)| **q == c).map(|(i, _)| (i as u32 % p.w) as f64).collect();
        (xs.len(), xs.iter().sum::<f64>() / xs.len().max(1) as f64)
    };
    let (n_first, x_first) = mean_x([0, 0, 200]);
    let (n_last, x_last) = mean_x([210, 0, 0]);
    assert!(n_first > 400 && n_last > 800, "coloured pixels: step 12 {n_first}, step 14 {n_last}");
    // grid(20, 4): cell c lies in column (c / 2) % 20, centroid x ≈ 5 · column + 2.5.
    let cx = |label: usize| ((global_cell(label) / 2) % 20) as f64;
    let first_left = cx(7) < 0.5 * (cx(8) + cx(9));
    assert_eq!(x_first < x_last, first_left, "x of step-12 pixels {x_first}, step-14 pixels {x_last}");
    // Elements 8 and 9 sit in columns 13 and 19 of 20, i.e. right of the figure's middle.
    assert!(cx(8) > 10.0 && cx(9) > 10.0 && x_last > 0.5 * p.w as f64, "step-14 pixels at x {x_last} of {}", p.w);
    assert!(p.count([215, 215, 215]) > 100 * 400, "intact elements are drawn grey");
    std::fs::remove_dir_all(&d).ok();
}

// Setup: a directory with only load_displacement.csv. Expected: that one figure, a note for
// each missing input naming the file, and a well-formed report that says what is missing.
#[test]
fn missing_optional_files_are_skipped_with_notes() {
    let d = temp_dir("partial");
    write(&d.join("load_displacement.csv"), "step,time,displacement,load\n0,0,0,0\n1,0.1,0.1,2\n2,0.2,0.2,3\n");
    let rep = plot_results_dir(&d).unwrap();
    assert_eq!(rep.figures.len(), 1);
    check_figure(&d, "load_displacement");
    for file in ["eliminated.csv", "solver_steps.csv", "tangents.csv", "bifurcation.csv", "bifurcation_curves.csv", "vtk/"] {
        assert!(rep.notes.iter().any(|n| n.contains(file)), "no note for {file}: {:?}", rep.notes);
    }
    let html = std::fs::read_to_string(&rep.report).unwrap();
    check_balanced(&html);
    assert!(html.contains("No summary.json") && html.contains("No config.toml"));
    assert_eq!(attribute_values(&html, "src").len(), 1);
    std::fs::remove_dir_all(&d).ok();
}

// Setup: tangents.csv whose second data row (line 3) has a non-numeric C22, and a summary.json
// with a syntax error on line 2. Expected: errors naming the file and the line.
#[test]
fn malformed_inputs_name_file_and_line() {
    let d = temp_dir("bad");
    write(&d.join("tangents.csv"), "step,time,element,C11,C12,C13,C21,C22,C23,C31,C32,C33\n0,0,7,1,0,0,0,1,0,0,0,1\n1,0.1,7,1,0,0,0,x,0,0,0,1\n");
    let e = plot_results_dir(&d).unwrap_err();
    assert!(matches!(e, PlotError::Csv { line: 3, .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.contains("tangents.csv") && msg.contains("line 3") && msg.contains("C22"), "{msg}");
    std::fs::remove_dir_all(&d).ok();

    let d = temp_dir("badjson");
    write(&d.join("summary.json"), "{\"status\": \"completed\",\n \"peak_load\": oops}\n");
    let msg = plot_results_dir(&d).unwrap_err().to_string();
    assert!(msg.contains("summary.json") && msg.contains("line 2"), "{msg}");
    std::fs::remove_dir_all(&d).ok();

    let d = temp_dir("badvtu");
    write(&d.join("vtk/global_00001.vtu"), "<VTKFile type=\"UnstructuredGrid\"><Points></Points></VTKFile>");
    let msg = plot_results_dir(&d).unwrap_err().to_string();
    assert!(msg.contains("global_00001.vtu"), "{msg}");
    std::fs::remove_dir_all(&d).ok();
}

// Setup: the reusable helper with three labelled sine series. Expected: PNG + SVG written,
// three palette colours present (one per series), and text rendered without a system font
// (the SVG carries the label text; the PNG has anti-aliased glyph pixels, i.e. many greys).
#[test]
fn plot_xy_draws_every_series() {
    let d = temp_dir("xy");
    let series: Vec<Series> = (0..3).map(|k| Series::line(format!("s{k}"), (0..100).map(|i| (i as f64, ((i + 20 * k) as f64 * 0.1).sin())).collect())).collect();
    let fig = plot_xy(&d.join("figures/xy"), "three sines", "x", "y", &series).unwrap();
    assert_eq!(fig.png, d.join("figures/xy.png"));
    let p = check_figure(&d, "xy");
    assert_eq!(p.palette_colours(40), 3);
    let greys = p.rgb.iter().filter(|c| c[0] == c[1] && c[1] == c[2] && c[0] > 30 && c[0] < 220).collect::<HashSet<_>>().len();
    assert!(greys > 20, "only {greys} grey levels: text not rasterized");
    let svg = std::fs::read_to_string(&fig.svg).unwrap();
    assert!(svg.contains("<text") && svg.contains("three sines") && svg.contains("\ns2\n"));
    std::fs::remove_dir_all(&d).ok();
}

// Setup: solver_steps.csv as a single-scale run writes it (RVE columns empty). Expected: the solver-work figure with the global
// panel only, and a caption that says there are no RVE counts — never a parse error on the
// empty fields.
#[test]
fn solver_work_without_rve_counts_shows_the_global_iterations() {
    let d = temp_dir("work-single-scale");
    write(&d.join("solver_steps.csv"), "step,time,global_iterations,cutbacks,rve_evaluations,rve_newton_iterations,rve_factorizations\n1,0.1,3,0,,,\n2,0.2,4,1,,,\n3,0.3,2,0,,,\n");
    let rep = plot_results_dir(&d).unwrap();
    let fig = rep.figures.iter().find(|f| f.name == "solver_work").expect("figure written");
    assert!(fig.caption.contains("no RVE counts"), "{}", fig.caption);
    assert_eq!(check_figure(&d, "solver_work").palette_colours(40), 1);
    std::fs::remove_dir_all(&d).ok();
}

// Setup: a beam pressed down (displacement and load negative in load_displacement.csv) with
// C* rows of three points, no [output] watch in config.toml, and element 9 eliminated.
// Expected: the curve is drawn as |load| against |displacement| and the caption says the file's
// values are negative; one C* figure, for the eliminated element 9, with a note that says how
// to choose others.
#[test]
fn signs_are_stated_and_unwatched_points_get_no_c_figure() {
    let d = temp_dir("signs");
    write(&d.join("config.toml"), "[analysis]\nkind = \"fe2\"\n");
    write(&d.join("load_displacement.csv"), "step,time,displacement,load\n0,0,0,0\n1,0.1,-0.1,-2\n2,0.2,-0.2,-3\n3,0.3,-0.3,-1\n");
    write(&d.join("eliminated.csv"), "step,time,element\n3,0.3,9\n");
    let mut tg = String::from("step,time,element,C11,C12,C13,C21,C22,C23,C31,C32,C33\n");
    for s in 0..4 {
        for el in [7, 8, 9] {
            let _ = writeln!(tg, "{s},{},{el},{},1,0,1,{},0,0,0,{}", 0.1 * s as f64, 10.0 - s as f64, 9.0 - 0.5 * s as f64, 4.0);
        }
    }
    write(&d.join("tangents.csv"), &tg);
    let rep = plot_results_dir(&d).unwrap();
    let ld = rep.figures.iter().find(|f| f.name == "load_displacement").unwrap();
    assert!(ld.caption.contains("Absolute values") && ld.caption.contains("load < 0"), "{}", ld.caption);
    let c: Vec<&str> = rep.figures.iter().filter(|f| f.name.starts_with("tangents_")).map(|f| f.name.as_str()).collect();
    assert_eq!(c, ["tangents_9"]);
    assert!(rep.notes.iter().any(|n| n.contains("1 of the 3 linked points") && n.contains("[output] watch")), "{:?}", rep.notes);
    std::fs::remove_dir_all(&d).ok();
}

// Setup: the full directory, whose vtk/ holds global_00000.vtu and global_00019.vtu, with a
// global.pvd that lists only step 0 (as when vtk/ keeps a file another run left) and an
// rve_7.pvd listing rve_7_00000.vtu. Expected: the figures take the run's own index, not the
// highest-numbered file: captions name global_00000 and rve_7_00000.
#[test]
fn figures_follow_the_runs_pvd_index() {
    let d = full_dir("pvd", &[38, 39, 40, 41], 10);
    let pvd = |file: &str| {
        format!("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n<DataSet timestep=\"0\" file=\"{file}\"/>\n</Collection>\n</VTKFile>\n")
    };
    write(&d.join("global.pvd"), &pvd("vtk/global_00000.vtu"));
    write(&d.join("rve_7.pvd"), &pvd("vtk/rve_7_00000.vtu"));
    let rep = plot_results_dir(&d).unwrap();
    let caption = |name: &str| rep.figures.iter().find(|f| f.name == name).map(|f| f.caption.clone()).unwrap_or_default();
    assert!(caption("global_sigma_xx").contains("global_00000"), "{}", caption("global_sigma_xx"));
    assert!(caption("rve_7").contains("rve_7_00000"), "{}", caption("rve_7"));
    std::fs::remove_dir_all(&d).ok();
}

// Issue 33, the controlled quantity: a run under `[arc_length.relative]` whose
// load_displacement.csv has `relative_displacement` (0 … 0.03) beside a `displacement` of
// 0 … 300. Expected: the figure plots load against w — its SVG has the tick 0.03 and none of
// the displacement's ticks (300) — with an axis title and caption naming w as the config
// defines it, (ū(CrackRight) − ū(CrackLeft))·(1, 0), and saying it is the controlled quantity;
// the load axis says it is λ × the reference force of the [[load]] set.
#[test]
fn relative_displacement_is_the_abscissa_under_indirect_control() {
    let d = temp_dir("relative");
    write(
        &d.join("config.toml"),
        "[analysis]\nkind = \"single\"\ncontrol = \"arc_length\"\n[arc_length.relative]\nfrom = \"CrackLeft\"\nto = \"CrackRight\"\ndirection = [1.0, 0.0]\n[[load]]\nnset = \"Right\"\ntx = 3.0\n",
    );
    let mut ld = String::from("step,time,displacement,load,relative_displacement\n");
    for s in 0..=6 {
        let _ = writeln!(ld, "{s},{},{},{},{}", 0.1 * s as f64, 50.0 * s as f64, 10.0 * (6 - s) as f64 * s as f64, 0.005 * s as f64);
    }
    write(&d.join("load_displacement.csv"), &ld);
    let rep = plot_results_dir(&d).unwrap();
    let fig = rep.figures.iter().find(|f| f.name == "load_displacement").unwrap();
    let w = "w = (ū(CrackRight) − ū(CrackLeft))·(1, 0)";
    assert!(fig.caption.contains(w) && fig.caption.contains("controlled"), "{}", fig.caption);
    let svg = std::fs::read_to_string(d.join("figures/load_displacement.svg")).unwrap();
    // The text elements' contents (plotters puts each on its own line inside <text>).
    let texts: Vec<&str> = svg.split("<text").skip(1).filter_map(|t| t.split_once('>').and_then(|(_, rest)| rest.split_once("</text>")).map(|(inner, _)| inner.trim())).collect();
    assert!(texts.iter().any(|t| t.contains(w)), "axis title without w: {texts:?}");
    assert!(texts.contains(&"0.03"), "no tick 0.03 on the w axis: {texts:?}");
    assert!(texts.contains(&"|load| (λ × reference force of node set Right)"), "load axis title: {texts:?}");
    assert!(!texts.contains(&"300") && !texts.contains(&"200"), "ticks of the displacement column drawn: {texts:?}");
    std::fs::remove_dir_all(&d).ok();
}

// Issue 33, a report that scales. Setup: the full directory with 32 linked points in
// bifurcation.csv (FE² run: default tolerance 0.01), RVE series for elements 7 (watched) and 9
// (eliminated, not watched). Expected: the det-ratio figure has its tolerance line (dark grey
// 90,90,90 dashes) and, with 32 > 10 series, colours by label order with the range in the
// caption; no RVE figure for element 9 but a table row for it; the report opens with the
// load–displacement figure (its image comes before the summary heading).
#[test]
fn report_scales_with_many_points_and_opens_with_the_curve() {
    let d = full_dir("scales", &[38, 39, 40, 41], 10);
    let mut bf = String::from("step,time,element,det_min,theta_min_deg,det_ratio\n");
    for s in 0..20 {
        for el in 0..32 {
            let r = (1.0 - 0.002 * (el + 1) as f64 * s as f64).max(0.001);
            let _ = writeln!(bf, "{s},{},{},{},0,{r}", 0.1 * s as f64, 100 + el, r * 1e7);
        }
    }
    write(&d.join("bifurcation.csv"), &bf);
    write(&d.join("vtk/rve_9_00014.vtu"), &rve_vtu(3));
    let rep = plot_results_dir(&d).unwrap();
    let names: Vec<&str> = rep.figures.iter().map(|f| f.name.as_str()).collect();
    assert!(names.contains(&"rve_7") && !names.contains(&"rve_9"), "{names:?}");
    let ratio = rep.figures.iter().find(|f| f.name == "det_ratio").unwrap();
    assert!(ratio.caption.contains("32 linked element(s)") && ratio.caption.contains("element 100") && ratio.caption.contains("element 131"), "{}", ratio.caption);
    assert!(ratio.caption.contains("(dashed: 0.01)"), "{}", ratio.caption);
    let p = check_figure(&d, "det_ratio");
    assert!(p.count([90, 90, 90]) > 200, "tolerance line not drawn");
    let html = std::fs::read_to_string(&rep.report).unwrap();
    check_balanced(&html);
    let first_img = html.find("<img").unwrap();
    assert!(first_img < html.find("id=\"summary\"").unwrap(), "the report does not open with a figure");
    assert!(html[..first_img + 200].contains("load_displacement"), "the first figure is not the load–displacement one");
    let table = &html[html.find("id=\"rve_table\"").expect("no RVE table")..];
    assert!(table.contains("<td>9</td><td>14</td>"), "element 9 (eliminated at step 14) not in the table");
    std::fs::remove_dir_all(&d).ok();
}

// Issue 33, no empty figures: a single-scale run writes tangents.csv and bifurcation.csv with
// their headers only. Expected: no C* figure and no localization figure (they would be blank),
// a note for each.
#[test]
fn single_scale_report_has_no_empty_fe2_figures() {
    let d = temp_dir("single");
    write(&d.join("config.toml"), "[analysis]\nkind = \"single\"\n");
    write(&d.join("load_displacement.csv"), "step,time,displacement,load\n0,0,0,0\n1,0.1,0.1,2\n");
    write(&d.join("tangents.csv"), "step,time,element,C11,C12,C13,C21,C22,C23,C31,C32,C33\n");
    write(&d.join("bifurcation.csv"), "step,time,element,det_min,theta_min_deg,det_ratio\n");
    let rep = plot_results_dir(&d).unwrap();
    let names: Vec<&str> = rep.figures.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["load_displacement"]);
    assert!(rep.notes.iter().any(|n| n.contains("tangents.csv has no rows")), "{:?}", rep.notes);
    assert!(rep.notes.iter().any(|n| n.contains("bifurcation.csv has no rows")), "{:?}", rep.notes);
    std::fs::remove_dir_all(&d).ok();
}

// Issue 33, cracks in the global contour: a single-scale run's global VTU with cohesive quads
// (the RVE-like test mesh: a column of 10 interfaces at x = 0.5, `cracked` of them at damage 1,
// the rest 0.2). Expected: the σ_xx contour's caption counts the interfaces at ≥ 0.99 (4 of 10,
// then 0 of 10), and the figure with 4 cracked has more pure-black pixels than the one with none
// (the cracked mid-lines drawn black, 3 px wide: each of the 4 spans ~1/10 of the mesh height).
#[test]
fn global_contour_draws_cracked_interfaces_black() {
    let mut black = Vec::new();
    for cracked in [4, 0] {
        let d = temp_dir(&format!("global-cracks-{cracked}"));
        write(&d.join("load_displacement.csv"), "step,time,displacement,load\n0,0,0,0\n1,0.1,0.1,2\n");
        write(&d.join("vtk/global_00001.vtu"), &rve_vtu(cracked));
        let rep = plot_results_dir(&d).unwrap();
        let fig = rep.figures.iter().find(|f| f.name == "global_sigma_xx").unwrap();
        assert!(fig.caption.contains(&format!("Black: the {cracked} of 10 cohesive elements with damage ≥ 0.99")), "{}", fig.caption);
        black.push(check_figure(&d, "global_sigma_xx").count([0, 0, 0]));
        std::fs::remove_dir_all(&d).ok();
    }
    assert!(black[0] > black[1] + 300, "black pixels with cracks {} vs without {}", black[0], black[1]);
}
