//! `report.html` rendered by a real browser: headless Chromium loads the report of a synthetic
//! results directory and we check that every figure it shows was loaded and drawn.
//!
//! Source: the report's contract (README, "Outputs of a run": `report.html` is a self-contained
//! page with the figures). A static check of the HTML (the `results_dir` tests) cannot see
//! whether a browser accepts the page: a truncated data URI, a wrong MIME type, a relative path
//! that does not resolve or a PNG the browser's decoder rejects all leave a broken image that
//! only a browser shows.
//!
//! Setup: a results directory with every input the report draws from (load–displacement with
//! eliminations, two watched points' C*, det Q ratio and curves, a global and an RVE VTU with
//! eliminated cells and a crack), written here, then `plot_results_dir`. A copy of the report,
//! `report_probe.html` in the same directory (so relative references resolve as for the
//! report), gets one inline script before `</body>`: on the window `load` event (which waits for
//! every image) it appends `<pre id="multifrac-image-probe">` with one line per `<img>`:
//! `complete`, `naturalWidth`, `naturalHeight` and the image's content box in page pixels, plus
//! the page size. Chromium is run twice with its own throw-away profile, `--headless
//! --no-sandbox --disable-gpu --force-device-scale-factor=1` and `--virtual-time-budget` (the
//! dump waits until the page is idle, so the load handler has run):
//! 1. `--dump-dom` prints the DOM after scripts ran; we read the probe from it;
//! 2. `--screenshot` at the page's full height (same width, so the same layout) gives a PNG.
//!
//! Expected:
//! - the probe exists (the page loaded and ran its script) and lists exactly as many images as
//!   `plot_results_dir` reported figures (9 here), in report order;
//! - every image has `complete && naturalWidth > 0 && naturalHeight > 0`: the browser decoded
//!   it (`complete` alone is also true for a broken image, whose natural size is 0), and its
//!   natural size equals that of the figure's PNG file, so each `<img>` stands for its figure;
//! - in the screenshot, the image's box holds the figure itself. Images drawn at their natural
//!   size (the 900 px xy figures in the 1000 px column) must match the PNG pixel for pixel on
//!   at least 99 % of the box (measured: 100 %; PNGs without a colour profile are sRGB and pass
//!   through unchanged). Images the column scales down (the 1124 px contour figures, drawn at
//!   1000 px) are compared with the PNG resampled to the box: grey-level correlation ≥ 0.95
//!   (measured ≥ 0.996; the two resamplers differ slightly). Why both checks: a PNG truncated
//!   in the middle still loads with `complete` and its natural size (the browser draws the
//!   decoded part) but correlates 0.01; two same-sized contour figures swapped correlate 0.64;
//!   a broken image has natural size 0 (all three tried by hand).
//!
//! Chromium is required: when it is absent the test fails and says how to install it
//! (`.ci/run` installs the Debian package `chromium`); `MULTIFRAC_CHROMIUM` may name the binary.
//! It takes about 5 s on 2 cores (two browser starts, the full-page screenshot).

use multifrac_plot::plot_results_dir;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A fresh directory under the system temp dir, unique per test and process.
fn temp_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    let d = std::env::temp_dir().join(format!("multifrac-browser-{tag}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

/// Space-separated values.
fn join<T: std::fmt::Display>(v: impl IntoIterator<Item = T>) -> String {
    v.into_iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" ")
}

/// An ASCII VTK XML UnstructuredGrid: cell arrays `(name, components, values)`, a nodal
/// displacement (zero: the figures need no deformation to be drawn).
fn vtu(points: &[[f64; 2]], cells: &[Vec<usize>], types: &[u8], cell_data: &[(&str, usize, Vec<f64>)]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>");
    let _ = writeln!(s, "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">", points.len(), cells.len());
    let _ = writeln!(
        s,
        "<PointData>\n<DataArray type=\"Float64\" Name=\"displacement\" NumberOfComponents=\"3\" format=\"ascii\">\n{}\n</DataArray>\n</PointData>",
        join(vec![0.0; 3 * points.len()])
    );
    s.push_str("<CellData>\n");
    for (name, nc, v) in cell_data {
        let _ = writeln!(s, "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{nc}\" format=\"ascii\">\n{}\n</DataArray>", join(v));
    }
    let coords = points.iter().flat_map(|p| [p[0], p[1], 0.0]);
    let _ = writeln!(s, "</CellData>\n<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n{}\n</DataArray>\n</Points>", join(coords));
    let offsets = cells.iter().scan(0, |n, c| {
        *n += c.len();
        Some(*n)
    });
    let _ = writeln!(s, "<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n{}\n</DataArray>", join(cells.iter().flatten()));
    let _ = writeln!(s, "<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n{}\n</DataArray>", join(offsets));
    let _ = writeln!(s, "<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n{}\n</DataArray>\n</Cells>", join(types));
    s.push_str("</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    s
}

/// nx × ny squares on [0, lx] × [0, ly], two counter-clockwise triangles each.
fn grid(nx: usize, ny: usize, lx: f64, ly: f64) -> (Vec<[f64; 2]>, Vec<Vec<usize>>) {
    let pts = (0..=ny).flat_map(|j| (0..=nx).map(move |i| [lx * i as f64 / nx as f64, ly * j as f64 / ny as f64])).collect();
    let id = |i: usize, j: usize| j * (nx + 1) + i;
    let tris = (0..ny).flat_map(|j| (0..nx).flat_map(move |i| [vec![id(i, j), id(i + 1, j), id(i + 1, j + 1)], vec![id(i, j), id(i + 1, j + 1), id(i, j + 1)]])).collect();
    (pts, tris)
}

/// Beam 100 × 20 (20 × 4 squares): σ_xx linear in y, cells with labels `c + 1`, `removed`
/// labels with status 0.
fn global_vtu(removed: &[usize]) -> String {
    let (pts, tris) = grid(20, 4, 100.0, 20.0);
    let stress = tris.iter().flat_map(|t: &Vec<usize>| [(10.0 - t.iter().map(|&i| pts[i][1]).sum::<f64>() / 3.0) * 0.8, 0.1, 0.0]).collect();
    let status = (1..=tris.len()).map(|l| if removed.contains(&l) { 0.0 } else { 1.0 }).collect();
    let labels = (1..=tris.len()).map(|l| l as f64).collect();
    vtu(&pts, &tris, &vec![5; tris.len()], &[("stress", 3, stress), ("status", 1, status), ("label", 1, labels)])
}

/// Unit-square RVE (8 × 8 squares) cut at x = 0.5 by a column of 8 cohesive quads on
/// duplicated nodes; the lower 5 quads fully damaged (a crack), the others at 0.3.
fn rve_vtu() -> String {
    let (mut pts, mut cells) = grid(8, 8, 1.0, 1.0);
    let col: Vec<usize> = (0..=8).map(|j| j * 9 + 4).collect();
    let dup: Vec<usize> = (0..=8).map(|j| pts.len() + j).collect();
    pts.extend(col.iter().map(|&i| pts[i]).collect::<Vec<_>>());
    for c in cells.iter_mut().filter(|c| c.iter().any(|&i| pts[i][0] > 0.5 + 1e-9)) {
        for n in c.iter_mut() {
            if let Some(k) = col.iter().position(|i| i == n) {
                *n = dup[k];
            }
        }
    }
    let n_tri = cells.len();
    cells.extend((0..8).map(|j| vec![col[j], col[j + 1], dup[j + 1], dup[j]]));
    let types: Vec<u8> = (0..cells.len()).map(|c| if c < n_tri { 5 } else { 9 }).collect();
    let sxx = (0..cells.len()).map(|c| (c % 13) as f64 * 0.4 - 2.0).collect();
    let damage = (0..cells.len())
        .map(|c| {
            if c < n_tri {
                0.0
            } else if c - n_tri < 5 {
                1.0
            } else {
                0.3
            }
        })
        .collect();
    vtu(&pts, &cells, &types, &[("sigma_xx", 1, sxx), ("damage", 1, damage)])
}

/// A results directory with every input of the report: 15 steps, elements 41 and 42 watched
/// (linked), 41 eliminated at step 10 and 42 at step 12.
fn results_dir() -> PathBuf {
    let d = temp_dir("report");
    write(
        &d.join("summary.json"),
        r#"{"status": "stopped_global_failure", "steps_completed": 15, "peak_load": 24.000000000000004,
 "eliminated": [41, 42], "first_localization_step": 10, "wall_seconds": 1.5}"#,
    );
    write(&d.join("config.toml"), "[analysis]\nkind = \"fe2\"\nsteps = 15\n[output]\nwatch = [41, 42]\n");
    let (mut ld, mut tg, mut bf) = (String::from("step,time,displacement,load\n"), String::new(), String::new());
    tg.push_str("step,time,element,C11,C12,C13,C21,C22,C23,C31,C32,C33\n");
    bf.push_str("step,time,element,det_min,theta_min_deg,det_ratio\n");
    for s in 0..15 {
        let (t, u) = (0.1 * s as f64, 0.05 * s as f64);
        let f = if s <= 10 { 48.0 * u } else { 24.0 - 40.0 * (u - 0.5) };
        let _ = writeln!(ld, "{s},{t},{u},{f}");
        for (el, rate) in [(41, 0.06), (42, 0.03)] {
            let k = (1.0 - rate * s as f64).max(0.05);
            let c = [5000.0 * k, 1200.0 * k, 20.0 * s as f64, 1150.0 * k, 4800.0 - 15.0 * s as f64, -20.0, 25.0, -10.0 * k, 1900.0 * k];
            let _ = writeln!(tg, "{s},{t},{el},{}", c.map(|x| x.to_string()).join(","));
            let _ = writeln!(bf, "{s},{t},{el},{},0,{}", k * k * 1e7, k * k);
        }
    }
    write(&d.join("load_displacement.csv"), &ld);
    write(&d.join("tangents.csv"), &tg);
    write(&d.join("bifurcation.csv"), &bf);
    write(&d.join("eliminated.csv"), "step,time,element\n10,1,41\n12,1.2,42\n");
    let mut curves = String::from("step,time,element,theta_deg,detQ\n");
    for (s, amp) in [(0, 0.1), (10, 0.7)] {
        for k in 0..36 {
            let th = 5.0 * k as f64;
            let _ = writeln!(curves, "{s},{},41,{th},{}", 0.1 * s as f64, 1e7 * (1.0 - amp * th.to_radians().cos().powi(2)));
        }
    }
    write(&d.join("bifurcation_curves.csv"), &curves);
    write(&d.join("vtk/global_00000.vtu"), &global_vtu(&[]));
    write(&d.join("vtk/global_00014.vtu"), &global_vtu(&[41, 42]));
    write(&d.join("vtk/rve_41_00010.vtu"), &rve_vtu());
    let pvd = |files: &[(f64, &str)]| {
        let ds: String = files.iter().map(|(t, f)| format!("<DataSet timestep=\"{t}\" part=\"0\" file=\"{f}\"/>\n")).collect();
        format!("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\">\n<Collection>\n{ds}</Collection>\n</VTKFile>\n")
    };
    write(&d.join("global.pvd"), &pvd(&[(0.0, "vtk/global_00000.vtu"), (1.4, "vtk/global_00014.vtu")]));
    write(&d.join("rve_41.pvd"), &pvd(&[(1.0, "vtk/rve_41_00010.vtu")]));
    d
}

/// The browser binary: `MULTIFRAC_CHROMIUM`, else `chromium` or `chromium-browser` on PATH.
/// Absent: the test fails and says how to install it (no silent skip).
fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("MULTIFRAC_CHROMIUM") {
        let p = PathBuf::from(p);
        assert!(p.is_file(), "MULTIFRAC_CHROMIUM = {} is not a file", p.display());
        return p;
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser"] {
            let p = dir.join(name);
            if p.is_file() {
                return p;
            }
        }
    }
    panic!(
        "Chromium not found on PATH: this test renders report.html in headless Chromium. Install it \
         (Debian/Ubuntu, as root: `apt-get install -y chromium`; .ci/run does this), or set \
         MULTIFRAC_CHROMIUM to a Chromium/Chrome binary"
    );
}

/// Runs headless Chromium on `page` with `extra` arguments and a fresh profile; returns stdout.
/// Fails on a non-zero exit or after 120 s.
fn run_chromium(browser: &Path, profile: &Path, page: &Path, extra: &[String]) -> String {
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    let mut cmd = Command::new(browser);
    cmd.args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--hide-scrollbars", "--mute-audio"])
        .args(["--no-first-run", "--no-default-browser-check", "--disable-extensions", "--disable-sync", "--force-device-scale-factor=1"])
        .arg("--virtual-time-budget=10000")
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(&url)
        .stdin(Stdio::null());
    let out_path = profile.with_extension("stdout");
    let err_path = profile.with_extension("stderr");
    cmd.stdout(std::fs::File::create(&out_path).unwrap()).stderr(std::fs::File::create(&err_path).unwrap());
    let mut child = cmd.spawn().unwrap_or_else(|e| panic!("cannot start {}: {e}", browser.display()));
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{} did not finish within 120 s on {url}; stderr:\n{}", browser.display(), std::fs::read_to_string(&err_path).unwrap_or_default());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let stderr = std::fs::read_to_string(&err_path).unwrap_or_default();
    assert!(status.success(), "{} {extra:?} exited with {status}; stderr:\n{stderr}", browser.display());
    std::fs::read_to_string(&out_path).unwrap()
}

/// Script appended to the probe copy of the report: after `load` (all images fetched and
/// decoded or failed), one line per image and the page size, in a `<pre>` the DOM dump shows.
const PROBE: &str = r#"<script>
window.addEventListener("load", function () {
  var lines = ["page " + document.documentElement.scrollWidth + " " + document.documentElement.scrollHeight];
  for (var i = 0; i < document.images.length; i++) {
    var im = document.images[i], r = im.getBoundingClientRect();
    lines.push(["img", i, im.complete ? 1 : 0, im.naturalWidth, im.naturalHeight,
      Math.round(r.left + window.scrollX + im.clientLeft), Math.round(r.top + window.scrollY + im.clientTop),
      im.clientWidth, im.clientHeight].join(" "));
  }
  var pre = document.createElement("pre");
  pre.id = "multifrac-image-probe";
  pre.textContent = lines.join("\n");
  document.body.appendChild(pre);
});
</script>
"#;

/// One `<img>` as the browser saw it.
#[derive(Debug)]
struct ImgProbe {
    complete: bool,
    natural: (u32, u32),
    /// Content box: left, top (page pixels), width, height.
    bx: (u32, u32, u32, u32),
}

/// Page size and images from the probe in a DOM dump.
fn parse_probe(dom: &str) -> ((u32, u32), Vec<ImgProbe>) {
    let open = "<pre id=\"multifrac-image-probe\">";
    let start =
        dom.find(open).unwrap_or_else(|| panic!("no image probe in the DOM dump: the page did not load or its script did not run. DOM starts:\n{:.2000}", dom)) + open.len();
    let text = &dom[start..start + dom[start..].find("</pre>").expect("probe <pre> not closed")];
    let mut page = None;
    let mut imgs = Vec::new();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        let n = |k: usize| -> u32 { w[k].parse::<f64>().unwrap_or_else(|_| panic!("probe line {line:?}")).max(0.0) as u32 };
        match w.first() {
            Some(&"page") => page = Some((n(1), n(2))),
            Some(&"img") => {
                assert_eq!(n(1) as usize, imgs.len(), "probe lines out of order");
                imgs.push(ImgProbe { complete: n(2) == 1, natural: (n(3), n(4)), bx: (n(5), n(6), n(7), n(8)) });
            }
            _ => panic!("unexpected probe line {line:?}"),
        }
    }
    (page.expect("probe has no page line"), imgs)
}

/// Grey level of an RGB pixel.
fn grey(p: &image::Rgb<u8>) -> f64 {
    (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0
}

/// Pearson correlation of the grey levels of two equally sized images.
fn correlation(a: &image::RgbImage, b: &image::RgbImage) -> f64 {
    let (x, y): (Vec<f64>, Vec<f64>) = a.pixels().zip(b.pixels()).map(|(p, q)| (grey(p), grey(q))).unzip();
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let cov: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    if vx == 0.0 || vy == 0.0 {
        0.0
    } else {
        cov / (vx * vy).sqrt()
    }
}

#[test]
fn report_renders_in_headless_chromium_with_every_image_loaded() {
    let browser = chromium();
    let d = results_dir();
    let rep = plot_results_dir(&d).unwrap();
    assert_eq!(rep.figures.len(), 9, "figures drawn: {:?}; notes: {:?}", rep.figures.iter().map(|f| &f.name).collect::<Vec<_>>(), rep.notes);

    let html = std::fs::read_to_string(&rep.report).unwrap();
    let body_end = html.rfind("</body>").expect("report.html has no </body>");
    let probe_page = rep.report.with_file_name("report_probe.html");
    std::fs::write(&probe_page, format!("{}{PROBE}{}", &html[..body_end], &html[body_end..])).unwrap();

    const WIDTH: u32 = 1200;
    let dom = run_chromium(&browser, &d.join("profile-dom"), &probe_page, &["--dump-dom".into(), format!("--window-size={WIDTH},900")]);
    let ((page_w, page_h), imgs) = parse_probe(&dom);
    assert_eq!(imgs.len(), rep.figures.len(), "<img> elements in the rendered page vs figures reported");
    assert!(page_w == WIDTH && (1000..=30000).contains(&page_h), "page {page_w}×{page_h}");

    let shot = d.join("screenshot.png");
    run_chromium(&browser, &d.join("profile-shot"), &probe_page, &[format!("--screenshot={}", shot.display()), format!("--window-size={WIDTH},{page_h}")]);
    let screen = image::open(&shot).unwrap_or_else(|e| panic!("{}: {e}", shot.display())).to_rgb8();
    assert_eq!(screen.dimensions(), (WIDTH, page_h), "screenshot size = window size");

    for (img, fig) in imgs.iter().zip(&rep.figures) {
        let png = image::open(&fig.figure.png).unwrap().to_rgb8();
        let name = &fig.name;
        assert!(img.complete && img.natural.0 > 0 && img.natural.1 > 0, "{name}: the browser did not load the image: {img:?}");
        assert_eq!(img.natural, png.dimensions(), "{name}: natural size of the <img> vs its PNG");
        let (x, y, w, h) = img.bx;
        assert!(w > 0 && h > 0 && x + w <= WIDTH && y + h <= page_h, "{name}: box {:?} outside the {WIDTH}×{page_h} page", img.bx);
        let drawn = image::imageops::crop_imm(&screen, x, y, w, h).to_image();
        if (w, h) == png.dimensions() {
            let same = drawn.pixels().zip(png.pixels()).filter(|(a, b)| a == b).count();
            let frac = same as f64 / (w * h) as f64;
            assert!(frac >= 0.99, "{name}: only {:.2} % of the drawn pixels equal the figure's", 100.0 * frac);
        } else {
            let scaled = image::imageops::resize(&png, w, h, image::imageops::FilterType::Triangle);
            let r = correlation(&drawn, &scaled);
            assert!(r >= 0.95, "{name}: drawn at {w}×{h} (PNG {:?}), grey correlation with the figure {r:.3}", png.dimensions());
        }
    }
    // Kept on failure for inspection (screenshot.png, report_probe.html); removed when every check passed.
    std::fs::remove_dir_all(&d).ok();
}
