//! `multifrac mesh` on a real photograph (issue 18): examples/images/coins.png (24 coins under
//! uneven light; scikit-image sample data, "no known copyright restrictions", see
//! examples/images/README.md; coins counted by hand, four rows of six). The built binary runs
//! in a temporary copy of examples/images, so tests never write into the repository.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn workdir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("multifrac-cli-mesh-images-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/images");
    for f in ["coins.png", "coins.toml", "cell.png"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    dir
}

fn mesh(dir: &Path, toml: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_multifrac")).args(["mesh", dir.join(toml).to_str().unwrap()]).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Rows of a CSV written next to the mesh (header checked).
fn csv_rows(path: &Path, header: &str) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(header), "{}", path.display());
    lines.map(|l| l.split(',').map(str::to_string).collect()).collect()
}

const PARTICLES_HEADER: &str = "id,x,y,area,region_area,area_px,d_eq,solidity,touches_border,flags";

/// Source: issue 18 (done-when: one documented option finds every particle and no spurious
/// one, flagged particles are reported, the size distribution is printed and written).
/// Setup: examples/images/coins.toml (background_radius_px = 50). Expected: exit 0; "24
/// particles kept"; 24 rows in coins_particles.csv, ids 1..24, none flagged, the coins' centres
/// six in each row band of the image (y from the top, px = 0.1 length units: rows in [0, 8.8),
/// [8.8, 16), [16, 23), [23, 30.3) — hand-read from the image); coins_size_distribution.csv bins
/// contiguous, counting 24 with area shares summing to 1 (±1e-3, the 4-decimal rounding); the
/// mesh made with 24 particles (the report's count from the mesh itself).
#[test]
fn coins_example_finds_every_coin_and_writes_the_report() {
    let dir = workdir("coins");
    let o = mesh(&dir, "coins.toml");
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("24 particles kept"), "{err}");
    assert!(err.contains("D_eq from") && err.contains("area share"), "no size table:\n{err}");
    assert!(err.contains("particles: 24,"), "mesh particle count:\n{err}");
    assert!(!err.contains("warning"), "unexpected warning:\n{err}");
    let rows = csv_rows(&dir.join("coins_particles.csv"), PARTICLES_HEADER);
    assert_eq!(rows.len(), 24);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], (k + 1).to_string());
        assert_eq!(r[9], "", "particle {} flagged: {}", k + 1, r[9]);
    }
    let y_down: Vec<f64> = rows.iter().map(|r| 30.3 - r[2].parse::<f64>().unwrap()).collect();
    for (lo, hi) in [(0.0, 8.8), (8.8, 16.0), (16.0, 23.0), (23.0, 30.3)] {
        assert_eq!(y_down.iter().filter(|&&y| y >= lo && y < hi).count(), 6, "coins in row band [{lo}, {hi})");
    }
    let bins = csv_rows(&dir.join("coins_size_distribution.csv"), "d_eq_from,d_eq_to,count,area,area_share");
    let count: usize = bins.iter().map(|b| b[2].parse::<usize>().unwrap()).sum();
    assert_eq!(count, 24);
    let share: f64 = bins.iter().map(|b| b[4].parse::<f64>().unwrap()).sum();
    assert!((share - 1.0).abs() < 1e-3, "area shares sum to {share}");
    for w in bins.windows(2) {
        assert_eq!(w[0][1], w[1][0], "bins not contiguous");
    }
    assert!(dir.join("coins_segmentation.png").is_file() && dir.join("coins_mesh.png").is_file());
    std::fs::remove_dir_all(&dir).ok();
}

/// Source: issue 18 (Otsu's global threshold on this photograph takes the bright top-left
/// background for particle; "a mesh with a wrong microstructure is written without a
/// warning"). Setup: coins.toml with background_radius_px = 0 (correction off, the automatic
/// one included). Expected: the mesh is still
/// written (exit 0: the user decides), but stderr warns about a particle that is a large
/// region at the image border, says how many are doubtful, points at the segmentation figure
/// and suggests background_radius_px; the CSV has that particle with the border_region flag.
#[test]
fn coins_with_plain_otsu_warn_and_suggest_background_correction() {
    let dir = workdir("otsu");
    let text = std::fs::read_to_string(dir.join("coins.toml")).unwrap();
    let plain = text.replace("background_radius_px = 50", "background_radius_px = 0");
    assert_ne!(plain, text);
    std::fs::write(dir.join("plain.toml"), plain).unwrap();
    let o = mesh(&dir, "plain.toml");
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    for needle in ["warning: particle", "a large region at the image border", "doubtful", "plain_segmentation.png", "hint:", "background_radius_px ="] {
        assert!(err.contains(needle), "stderr lacks `{needle}`:\n{err}");
    }
    let rows = csv_rows(&dir.join("plain_particles.csv"), PARTICLES_HEADER);
    assert!(rows.iter().any(|r| r[9].split(';').any(|f| f == "border_region")), "no border_region row");
    std::fs::remove_dir_all(&dir).ok();
}

/// Source: issue 18 (done-when: the default settings). Setup: coins.toml without
/// background_radius_px. Expected: exit 0, the report says the background was corrected and
/// that this was chosen automatically, 24 particles kept, no warning.
#[test]
fn coins_with_default_settings() {
    let dir = workdir("default");
    let text = std::fs::read_to_string(dir.join("coins.toml")).unwrap();
    let plain: String = text.lines().filter(|l| !l.starts_with("background_radius_px")).map(|l| format!("{l}\n")).collect();
    assert_ne!(plain, text);
    std::fs::write(dir.join("default.toml"), plain).unwrap();
    let o = mesh(&dir, "default.toml");
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("background corrected (radius") && err.contains("chosen automatically"), "{err}");
    assert!(err.contains("24 particles kept") && !err.contains("warning"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Source: issue 18 (`threshold = "adaptive"` as the other documented option). Setup:
/// coins.toml with threshold = "adaptive" instead of the background correction (default window
/// 101 px, wider than every coin). Expected: exit 0, 24 particles kept, no warning.
#[test]
fn coins_with_adaptive_threshold() {
    let dir = workdir("adaptive");
    let text = std::fs::read_to_string(dir.join("coins.toml")).unwrap().replace("background_radius_px = 50", "threshold = \"adaptive\"");
    std::fs::write(dir.join("adaptive.toml"), text).unwrap();
    let o = mesh(&dir, "adaptive.toml");
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("adaptive threshold") && err.contains("24 particles kept") && !err.contains("warning"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Source: DESIGN.md §4 (exit code 2, message names file, line and key) and the house rules
/// (bad input: NaN, out of range, bad key — a clear error, never a panic). Setup: the image
/// PREP with one bad line each. Expected: exit 2, the file and the line of the key, the key
/// name and what was expected; no mesh written.
#[test]
fn bad_image_keys_exit_2_naming_the_line_and_key() {
    let dir = workdir("bad");
    let prep = |extra: &str| format!("[geometry]\nkind = \"image\"\nfile = \"cell.png\"\nwidth = 1.0\n{extra}\n[mesh]\nmax_size = 0.1\n");
    let cases: [(&str, &str, &[&str]); 8] = [
        ("name", "threshold = \"local\"", &["geometry.threshold", "\"otsu\", \"adaptive\""]),
        ("level", "threshold = 1.5", &["geometry.threshold", "[0, 1]"]),
        ("nan_radius", "background_radius_px = nan", &["geometry.background_radius_px", "NaN"]),
        ("window_alone", "adaptive_window_px = 51.0", &["geometry.adaptive_window_px", "threshold = \"adaptive\""]),
        ("window_small", "threshold = \"adaptive\"\nadaptive_window_px = 1.0", &["geometry.adaptive_window_px"]),
        ("open", "open_radius_px = 999", &["geometry.open_radius_px", "0 to 255"]),
        ("gap", "min_gap = -0.1", &["geometry.min_gap"]),
        ("rel", "min_area_rel = 2.0", &["geometry.min_area_rel", "[0, 1]"]),
    ];
    for (name, extra, needles) in cases {
        let cfg = dir.join(format!("{name}.toml"));
        std::fs::write(&cfg, prep(extra)).unwrap();
        let o = mesh(&dir, &format!("{name}.toml"));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        // The key's line: the last line of `extra` sits at line 4 + its line count.
        let line = 4 + extra.lines().count();
        assert!(err.contains(&format!("{}:{line}:", cfg.display())), "{name}: line {line} not named:\n{err}");
        for n in needles {
            assert!(err.contains(n), "{name}: message lacks `{n}`:\n{err}");
        }
        assert!(!dir.join(format!("{name}.inp")).exists(), "{name}: mesh written despite the error");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Source: issue 18 ("when meshing does fail the error names the particles and the place and
/// says which key to change"). Setup: an L of two thin ellipses (one particle: no neck at the
/// corner) with a disc in its notch, rendered by the library's microstructure renderer (unit
/// RVE, 400 px); segmented with convexing = 0 (the L becomes its convex hull, which covers the
/// disc) and min_gap = 0: the two are only shrunk until they no longer overlap, so they touch.
/// Expected: exit 2, the message names `geometry.min_gap` at its line, the two particles by
/// number and a place in the notch (x, y ∈ [0.3, 0.7]), and the particle table (2 rows) and
/// segmentation figure it wrote so the numbers can be found; no mesh.
#[test]
fn touching_particles_without_a_gap_name_the_particles_and_the_key() {
    use multifrac_pre::generate::{Microstructure, Particle};
    let dir = workdir("touching");
    let ell = |c: [f64; 2], a: f64, b: f64| Particle { center: c, a, b, angle: 0.0 };
    let m = Microstructure {
        rect: multifrac_pre::geometry::Rect::new(1.0, 1.0),
        particles: vec![ell([0.45, 0.3], 0.25, 0.05), ell([0.25, 0.5], 0.05, 0.25), Particle::circle([0.4, 0.45], 0.06)],
    };
    multifrac_pre::pipeline::write_microstructure_png(&dir.join("l.png"), &m, 400).unwrap();
    let text = "[geometry]\nkind = \"image\"\nfile = \"l.png\"\nwidth = 1.0\nconvexing = 0.0\nmin_gap = 0.0\n\n[mesh]\nmax_size = 0.05\n";
    std::fs::write(dir.join("l.toml"), text).unwrap();
    let o = mesh(&dir, "l.toml");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("{}:6:", dir.join("l.toml").display())) && err.contains("geometry.min_gap"), "{err}");
    assert!(err.contains("particles 1 and 2"), "{err}");
    let at: Vec<f64> = err.split("near (").nth(1).and_then(|r| r.split(')').next()).map(|s| s.split(", ").map(|v| v.trim().parse().unwrap()).collect()).unwrap_or_default();
    assert!(at.len() == 2 && at.iter().all(|v| (0.3..=0.7).contains(v)), "place {at:?} in: {err}");
    // The particle table and the figure are written for the failure, and named.
    let rows = csv_rows(&dir.join("l_particles.csv"), PARTICLES_HEADER);
    assert_eq!(rows.len(), 2);
    assert!(err.contains("l_particles.csv") && err.contains("l_segmentation.png") && dir.join("l_segmentation.png").is_file(), "{err}");
    assert!(!dir.join("l.inp").exists());
    std::fs::remove_dir_all(&dir).ok();
}
