//! `multifrac run` under `control = "arc_length"` through the built binary: the snap-back example
//! (`examples/snapback/strip.toml`) against its closed form, the same strip under displacement
//! control jumping from its peak to the separated state, and the located errors of the new keys.
//!
//! Source of the closed form: VERIFICATION.md "Path following", re-derived in
//! `crates/multifrac/tests/arc_length_strip.rs`: u = σL/E + δ(σ), δ = σ/K0 before the peak and
//! δ_c − (δ_c − δ_0)σ/σ_c after it. Here L = 2000 mm, E = 30000 MPa (ν = 0, uniaxial), σ_c = 3 MPa,
//! G_c = 0.1 N/mm (δ_c = 0.0667 mm), K0 = 1e4 N/mm³ (δ_0 = 3e-4 mm), cross-section 50 × 50 mm²,
//! reference traction 3 MPa (λ = σ/σ_c, load = 7500 N·λ). Snap-back since L > E(δ_c − δ_0)/σ_c = 664 mm.
//!
//! Expected and tolerances:
//! - every row of `load_displacement.csv` on the closed form within 1e-6 mm (5e-6 of the peak
//!   displacement 0.2 mm): the discrete problem is exact for the uniform state, so only the
//!   Newton tolerance (1e-8 relative) is left; `time` = λ and `load` = 7500·λ to 1e-9; the
//!   post-peak points have u decreasing (snap-back) down to the first load below 5 % of the peak.
//! - displacement control (`strip_displacement.toml`, 0.3 mm in 100 steps) cannot follow a
//!   snap-back: past the peak displacement u_p = σ_c·L/E + δ_0 = 0.2003 mm the closed form has
//!   no loaded equilibrium (the softening branch needs u < u_p), and as u_p > δ_c the only one
//!   left is the separated strip, load 0 and opening u. So the last step below u_p (0.198 mm) is
//!   within 2 % below the peak (steps of 0.003 mm), the first above it (0.201 mm) and every later
//!   one carry less than 1e-6 of the peak (the Newton tolerance of the separated state's forces),
//!   and the run completes (exit 0).
//! - the same rows and bounds for `strip_opening.toml`, where the crack opening (CrackRight −
//!   CrackLeft) is the controlled quantity instead of an arc; its `relative_displacement` column
//!   is that opening, on the closed form δ(σ) within 1e-6 mm and growing at every row, and its
//!   last global VTU shows the interface with its opening, traction and damage (see
//!   `last_vtu_shows_the_crack`);
//! - `beam_arc_length.toml` (Petersson's beam of examples/notched_beam under arc-length force
//!   control): peak, P(0.365 mm) and P(0.607 mm) within 2.5 % of the code_aster SSNP166 /
//!   Petersson values 778, 778 and 592 N (the tolerance of `structural_notched_beam.rs`, whose
//!   header gives the reasons), the deflection increasing at every step, the run ending below 5 %
//!   of the peak;
//! - bad inputs exit 2 with `file:line` and the key named, never a panic.
mod common;
use common::{bin, csv, tmpdir};
use std::path::{Path, PathBuf};

const E: f64 = 30000.0;
const L: f64 = 2000.0;
const SIGMA_C: f64 = 3.0;
const DELTA_C: f64 = 2.0 * 0.1 / SIGMA_C;
const K0: f64 = 1e4;
const DELTA_0: f64 = SIGMA_C / K0;
const AREA: f64 = 50.0 * 50.0;

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/snapback").join(name)
}

fn closed_form(sigma: f64, post: bool) -> f64 {
    sigma * L / E + if post { DELTA_C - (DELTA_C - DELTA_0) * sigma / SIGMA_C } else { sigma / K0 }
}

#[test]
fn snapback_example_follows_its_closed_form_under_arc_length() {
    follows_closed_form("strip.toml");
}

#[test]
fn snapback_example_follows_its_closed_form_under_crack_opening_control() {
    follows_closed_form("strip_opening.toml");
}

fn follows_closed_form(config: &str) {
    let out = tmpdir(&format!("arc-{config}")).join("out");
    let o = bin().args(["run", example(config).to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    let header = std::fs::read_to_string(out.join("load_displacement.csv")).unwrap();
    let relative = config == "strip_opening.toml";
    if relative {
        assert!(header.starts_with("step,time,displacement,load,relative_displacement\n"), "{}", header.lines().next().unwrap());
    } else {
        assert!(header.starts_with("step,time,displacement,load\n"));
    }
    let rows = csv(&out.join("load_displacement.csv"));
    let peak = rows.iter().map(|r| r[3]).fold(0.0, f64::max);
    let k_peak = rows.iter().position(|r| r[3] == peak).unwrap();
    assert!((peak / (SIGMA_C * AREA) - 1.0).abs() < 0.02, "peak {peak} N vs σ_c·A = {}", SIGMA_C * AREA);
    for (k, r) in rows.iter().enumerate() {
        let (lambda, u, load) = (r[1], r[2], r[3]);
        assert!((load - 7500.0 * lambda).abs() <= 1e-9 * 7500.0, "row {k}: load {load} ≠ 7500·λ ({lambda})");
        let sigma = load / AREA;
        let err = (u - closed_form(sigma, k > k_peak)).abs();
        assert!(err <= 1e-6, "row {k}: u = {u}, σ = {sigma}: {err:.3e} mm from the closed form");
        if relative {
            // The controlled w is the interface opening δ(σ) of the closed form.
            let w = r[4];
            let delta = if k > k_peak { DELTA_C - (DELTA_C - DELTA_0) * sigma / SIGMA_C } else { sigma / K0 };
            assert!((w - delta).abs() <= 1e-6, "row {k}: relative_displacement {w} vs δ(σ = {sigma}) = {delta}");
            assert!(k == 0 || w > rows[k - 1][4], "row {k}: w does not grow");
        }
    }
    if relative {
        last_vtu_shows_the_crack(&out, rows.last().unwrap());
    }
    let post = &rows[k_peak..];
    assert!(post.windows(2).all(|w| w[1][2] < w[0][2] && w[1][3] < w[0][3]), "past the peak u and the load decrease");
    assert!(post.last().unwrap()[2] < 0.4 * rows[k_peak][2], "the branch goes back to less than 40 % of the peak displacement");
    let last = post.last().unwrap()[3];
    assert!(last < 0.05 * peak && post[post.len() - 2][3] >= 0.05 * peak, "stops at the first load below 5 % of the peak ({last})");
}

/// The last global VTU (written at the stop step, the last CSV row) holds the interface as a
/// VTK_QUAD cell with the crack arrays: opening_n = the row's w (the same state), traction_n =
/// its σ = load/A (uniform traction), damage near 1 (5 % of the peak load left: the bilinear
/// law's stiffness loss 1 − T/(K0·δ) ≈ 0.9998, its opening ratio 0.95); the triangles carry 0 in
/// those arrays. With meshio importable (required under MULTIFRAC_CROSSCHECK=1) meshio reads
/// the file with 1 quad among its cells and the same cohesive arrays.
fn last_vtu_shows_the_crack(out: &Path, last: &[f64]) {
    let pvd = std::fs::read_to_string(out.join("global.pvd")).unwrap();
    let file = pvd.rsplit("file=\"").next().unwrap().split('"').next().unwrap().to_string();
    assert!(file.ends_with(&format!("global_{:05}.vtu", last[0] as usize)), "last frame {file} is not the last row's step {}", last[0]);
    let vtu = multifrac::io::read_vtu_with_data(&out.join(&file)).unwrap();
    let cohesive: Vec<usize> = (0..vtu.mesh.mesh.num_cells()).filter(|&c| matches!(vtu.mesh.mesh.cells[c], multifrac::mesh::Cell::Cohesive4(_))).collect();
    assert_eq!(cohesive.len(), 1, "the strip has one interface element");
    let array = |name: &str| vtu.cell_data.iter().find(|a| a.name == name).unwrap_or_else(|| panic!("no cell data {name}")).values.clone();
    let (damage, opening_n, traction_n, opening_t, flag) = (array("damage"), array("opening_n"), array("traction_n"), array("opening_t"), array("cohesive"));
    let c = cohesive[0];
    let (w, sigma) = (last[4], last[3] / AREA);
    assert!((opening_n[c] - w).abs() <= 1e-9 * w.abs().max(1e-3), "opening_n {} vs w {w}", opening_n[c]);
    assert!((traction_n[c] - sigma).abs() <= 1e-6 * SIGMA_C, "traction_n {} vs σ {sigma}", traction_n[c]);
    assert!(opening_t[c].abs() <= 1e-9, "pure mode I: opening_t {}", opening_t[c]);
    assert!(damage[c] >= 0.9 && damage[c] <= 1.0, "damage {}", damage[c]);
    assert_eq!(flag[c], 1.0);
    for t in (0..vtu.mesh.mesh.num_cells()).filter(|k| !cohesive.contains(k)) {
        assert_eq!([damage[t], opening_n[t], traction_n[t], flag[t]], [0.0; 4], "triangle {t}");
    }
    if !common::meshio_available() {
        return;
    }
    let script = "import sys, meshio\nm = meshio.read(sys.argv[1])\nprint(' '.join(f'{b.type}:{len(b.data)}' for b in m.cells))\nfor k in ['damage', 'opening_n', 'traction_n', 'cohesive']:\n    print(k, max(float(v) for b in m.cell_data[k] for v in b.reshape(-1)))\n";
    let o = std::process::Command::new("python3").args(["-c", script]).arg(out.join(&file)).output().unwrap();
    assert!(o.status.success(), "meshio failed: {}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].split(' ').any(|b| b == "quad:1"), "meshio cells: {}", lines[0]);
    let value = |k: &str| -> f64 { lines.iter().find_map(|l| l.strip_prefix(&format!("{k} "))).unwrap().parse().unwrap() };
    assert!((value("damage") - damage[c]).abs() <= 1e-12, "meshio damage {}", value("damage"));
    assert!((value("opening_n") - opening_n[c]).abs() <= 1e-12 * w.abs().max(1e-3));
    assert_eq!(value("cohesive"), 1.0);
}

#[test]
fn the_same_strip_under_displacement_control_jumps_from_its_peak_to_separation() {
    let out = tmpdir("arc-snapback-disp").join("out");
    let o = bin().args(["run", example("strip_displacement.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    let peak = SIGMA_C * AREA;
    let u_peak = 0.2003;
    let rows = csv(&out.join("load_displacement.csv"));
    let last_loaded = rows.iter().rfind(|r| r[2] < u_peak).unwrap();
    assert!(last_loaded[3] < peak && last_loaded[3] > 0.98 * peak, "last load before the peak displacement {}, peak {peak}", last_loaded[3]);
    for r in rows.iter().filter(|r| r[2] > u_peak) {
        assert!(r[3].abs() < 1e-6 * peak, "u = {}: load {}, expected the separated strip", r[2], r[3]);
    }
}

/// The strip config with each `from` replaced by its `to` (must occur), in a scratch directory
/// with the mesh.
fn mutated(dir: &Path, edits: &[(&str, &str)]) -> (PathBuf, String) {
    let mut text = std::fs::read_to_string(example("strip.toml")).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "`{from}` not in strip.toml");
        text = text.replacen(from, to, 1);
    }
    std::fs::copy(example("strip.inp"), dir.join("strip.inp")).unwrap();
    let cfg = dir.join("strip.toml");
    std::fs::write(&cfg, &text).unwrap();
    (cfg, text)
}

/// (what, edits `(from, to)`, key named in the message, text of the line it must point at).
type Case<'a> = (&'a str, &'a [(&'a str, &'a str)], &'a str, &'a str);

#[test]
fn bad_arc_length_inputs_exit_2_naming_file_line_and_key() {
    // (what, edits, key named in the message, text of the line it must point at)
    let visco = "[materials.visco]\nmodel = \"viscoelastic\"\nE_inf = 30000.0\nprony = [[10000.0, 1.0]]\nnu = 0.0\n\n[assign]";
    let cases: &[Case] = &[
        ("unknown control", &[("control = \"arc_length\"", "control = \"arclength\"")], "analysis.control", "control ="),
        ("non-zero support", &[("ux = 0.0", "ux = 0.1")], "bc.0.ux", "ux = 0.1"),
        ("rate-dependent law", &[("[assign]", visco), ("Bulk = \"concrete\"", "Bulk = \"visco\"")], "materials.visco.model", "model = \"viscoelastic\""),
        ("NaN increment", &[("increment = 0.02", "increment = nan")], "arc_length.increment", "increment = nan"),
        ("negative increment", &[("increment = 0.02", "increment = -0.1")], "arc_length.increment", "increment = -0.1"),
        ("stop fraction out of range", &[("stop_load_fraction = 0.05", "stop_load_fraction = 1.5")], "arc_length.stop_load_fraction", "stop_load_fraction = 1.5"),
        ("zero target iterations", &[("stop_load_fraction = 0.05", "stop_load_fraction = 0.05\ntarget_iterations = 0")], "arc_length.target_iterations", "target_iterations = 0"),
        ("unknown norm", &[("stop_load_fraction = 0.05", "stop_load_fraction = 0.05\nnorm = \"energy\"")], "arc_length.norm", "norm = \"energy\""),
        ("end time under arc length", &[("steps = 600", "steps = 600\ntime = 1.0")], "analysis.time", "time = 1.0"),
        ("FE² under arc length", &[("kind = \"single\"", "kind = \"fe2\"")], "analysis.control", "control ="),
        ("[arc_length] under time control", &[("control = \"arc_length\"", "time = 1.0")], "arc_length", "[arc_length]"),
        ("checkpoints under arc length", &[("[output]", "[checkpoint]\nevery_steps = 5\n\n[output]")], "checkpoint", "[checkpoint]"),
        ("no reference load", &[("[[load]]                   # the reference load, scaled by λ\nnset = \"Right\"\ntx = 3.0", "")], "analysis.control", "control ="),
        (
            "unknown relative set",
            &[("stop_load_fraction = 0.05", "stop_load_fraction = 0.05\n\n[arc_length.relative]\nfrom = \"Lft\"\nto = \"Right\"\ndirection = [1.0, 0.0]")],
            "arc_length.relative.from",
            "from = \"Lft\"",
        ),
        (
            "same set twice",
            &[("stop_load_fraction = 0.05", "stop_load_fraction = 0.05\n\n[arc_length.relative]\nfrom = \"Right\"\nto = \"Right\"\ndirection = [1.0, 0.0]")],
            "arc_length.relative.to",
            "to = \"Right\"",
        ),
        (
            "zero direction",
            &[("stop_load_fraction = 0.05", "stop_load_fraction = 0.05\n\n[arc_length.relative]\nfrom = \"Left\"\nto = \"Right\"\ndirection = [0.0, 0.0]")],
            "arc_length.relative.direction",
            "direction = [0.0, 0.0]",
        ),
        (
            "norm and relative",
            &[("stop_load_fraction = 0.05", "stop_load_fraction = 0.05\nnorm = \"openings\"\n\n[arc_length.relative]\nfrom = \"Left\"\nto = \"Right\"\ndirection = [1.0, 0.0]")],
            "arc_length.norm",
            "norm = \"openings\"",
        ),
        ("adaptive steps under arc length", &[("[output]", "[time_step]\nadaptive = true\n\n[output]")], "time_step", "[time_step]"),
    ];
    let dir = tmpdir("arc-bad");
    for &(what, edits, key, line_text) in cases {
        let (cfg, text) = mutated(&dir, edits);
        let line = text.lines().position(|l| l.trim_start().starts_with(line_text)).map(|i| i + 1).unwrap_or_else(|| panic!("{what}: no line `{line_text}`"));
        let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains(&format!("strip.toml:{line}:")) && err.contains(&format!("`{key}`")), "{what}: expected strip.toml:{line} and `{key}` in: {err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
    }
    // An unknown key is refused by the parser with its line and name.
    let (cfg, _) = mutated(&dir, &[("increment = 0.02", "incremnt = 0.02")]);
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("line 12") && err.contains("unknown field `incremnt`"), "{err}");
}

/// `[time_step]` (adaptive steps under time control): bad values exit 2 naming file, line and key.
#[test]
fn bad_time_step_inputs_exit_2_naming_file_line_and_key() {
    let base = std::fs::read_to_string(example("strip_displacement.toml")).unwrap();
    let dir = tmpdir("time-step-bad");
    std::fs::copy(example("strip.inp"), dir.join("strip.inp")).unwrap();
    let cases: &[(&str, &str, &str, &str)] = &[
        ("shrink ≥ 1", "adaptive = true\nshrink = 2.0", "time_step.shrink", "shrink = 2.0"),
        ("grow < 1", "adaptive = true\ngrow = 0.5", "time_step.grow", "grow = 0.5"),
        ("NaN bound", "adaptive = true\nmin_dt = nan", "time_step.min_dt", "min_dt = nan"),
        ("min above max", "adaptive = true\nmin_dt = 0.5\nmax_dt = 0.1", "time_step.min_dt", "min_dt = 0.5"),
        ("fewer steps than [analysis]", "adaptive = true\nmax_steps = 10", "time_step.max_steps", "max_steps = 10"),
        ("hard below easy", "adaptive = true\neasy_iterations = 5\nhard_iterations = 2", "time_step.hard_iterations", "hard_iterations = 2"),
        ("stop fraction out of range", "adaptive = true\nstop_load_fraction = 1.0", "time_step.stop_load_fraction", "stop_load_fraction = 1.0"),
        ("keys without adaptive", "adaptive = false\nmax_dt = 0.1", "time_step.adaptive", "adaptive = false"),
        ("checkpoints with adaptive steps", "adaptive = true\n\n[checkpoint]\nevery_steps = 5", "checkpoint", "[checkpoint]"),
    ];
    for &(what, table, key, line_text) in cases {
        let text = base.replacen("[output]", &format!("[time_step]\n{table}\n\n[output]"), 1);
        let cfg = dir.join("strip.toml");
        std::fs::write(&cfg, &text).unwrap();
        let line = text.lines().position(|l| l.trim_start().starts_with(line_text)).map(|i| i + 1).unwrap();
        let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains(&format!("strip.toml:{line}:")) && err.contains(&format!("`{key}`")), "{what}: expected strip.toml:{line} and `{key}` in: {err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
    }
    // A valid table passes `check`.
    let text = base.replacen("[output]", "[time_step]\nadaptive = true\nmax_steps = 400\nstop_load_fraction = 0.3\n\n[output]", 1);
    std::fs::write(dir.join("strip.toml"), &text).unwrap();
    let o = bin().args(["check", dir.join("strip.toml").to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn notched_beam_example_under_arc_length_matches_the_published_curve() {
    let out = tmpdir("arc-beam").join("out");
    let o = bin().args(["run", example("beam_arc_length.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = csv(&out.join("load_displacement.csv"));
    assert!(rows.windows(2).all(|w| w[1][2] > w[0][2]), "the deflection grows at every step");
    let at = |d: f64| {
        let k = rows.iter().position(|r| r[2] >= d).unwrap();
        let (a, b) = (&rows[k - 1], &rows[k]);
        a[3] + (b[3] - a[3]) * (d - a[2]) / (b[2] - a[2])
    };
    let peak = rows.iter().map(|r| r[3]).fold(0.0, f64::max);
    for (what, got, reference) in [("peak", peak, 778.0), ("P(0.365 mm)", at(0.365), 778.0), ("P(0.607 mm)", at(0.607), 592.0)] {
        assert!((got / reference - 1.0).abs() < 0.025, "{what} = {got:.1} N, code_aster/Petersson {reference} N");
    }
    assert!(rows.last().unwrap()[3] < 0.05 * peak, "ends below 5 % of the peak");
}

/// The cell of `examples/rve_tension` (cohesive elements on every matrix edge, bilinear laws at
/// σ_c = 3 MPa) under arc length with the all-DOF norm, 120 steps. Without a guard the arc meets
/// the elastic-unloading branch a few steps after the peak (measured: at step ≈ 85 the load
/// starts falling along the secant to the origin, the end displacement with it, no crack
/// opened). A 1 mm cell cannot snap back (L/E = 4e-5 against (δ_c − δ_0)/σ_c = 0.011), so on
/// the true path the edge displacement never decreases: asserted at every step (to 1e-12 mm of
/// round-off), with the peak passed (the load below its maximum at the end).
#[test]
fn arc_length_refuses_the_elastic_unloading_branch_of_a_many_crack_cell() {
    let dir = tmpdir("arc-rve");
    let mesh = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/meshes/rve_circle.inp");
    let mut text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/rve_tension/rve_tension.toml")).unwrap();
    for (from, to) in [
        ("file = \"../meshes/rve_circle.inp\"", format!("file = {:?}", mesh.to_str().unwrap())),
        ("time = 1.0\nsteps = 200\n", "control = \"arc_length\"\nsteps = 120\n".to_string()),
        ("[[bc]]\nnset = \"Right\"\nux = 0.04\n", "[[load]]\nnset = \"Right\"\ntx = 3.0\n\n[arc_length]\nincrement = 0.02\nnorm = \"displacements\"\n".to_string()),
    ] {
        assert!(text.contains(from), "`{from}` not in rve_tension.toml");
        text = text.replacen(from, &to, 1);
    }
    let cfg = dir.join("rve_arc.toml");
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join("out");
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots", "--threads", "1"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = csv(&out.join("load_displacement.csv"));
    assert_eq!(rows.len(), 121, "120 steps");
    for w in rows.windows(2) {
        assert!(w[1][2] >= w[0][2] - 1e-12, "the edge displacement decreases from step {} to {}: {w:?}", w[0][0], w[1][0]);
    }
    let peak = rows.iter().map(|r| r[3]).fold(0.0, f64::max);
    assert!(rows.last().unwrap()[3] < peak, "past the peak");
}
