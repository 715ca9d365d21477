//! End-to-end tests of `multifrac run`, `check`, `homogenize`, `bifurcation`, `drive` and
//! `convert` through the built binary: outputs, exit codes and error messages.
mod common;
use common::{beam, bin, tmpdir};
use multifrac::io::{read_mesh, write_inp_file};
use multifrac::voigt::Plane;
use std::path::{Path, PathBuf};

const BEAM_CONFIG: &str = r#"
[analysis]
kind = "single"
plane = "stress"
thickness = 2.0
time = 1.0
steps = 4

[mesh]
file = "beam.inp"

[materials.concrete]
model = "elastic"
E = 30000.0
nu = 0.2

[assign]
Beam = "concrete"

[[bc]]
nset = "Supports"
uy = 0.0

[[bc]]
nset = "Pin"
ux = 0.0

[[bc]]
nset = "Load"
uy = -0.1
"#;

fn write_case(dir: &Path, config: &str) -> PathBuf {
    write_inp_file(&dir.join("beam.inp"), &beam(40, 8, 100.0, 20.0), Plane::Stress).unwrap();
    let cfg = dir.join("beam.toml");
    std::fs::write(&cfg, config).unwrap();
    cfg
}

fn read_csv(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path).unwrap().lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect()
}

/// A linear elastic beam under displacement control: the load must be proportional to the
/// displacement (ratio constant to 1e-9 across steps: linear problem, Newton converges in one
/// iteration), and every contract file must exist with the right header.
#[test]
fn single_scale_elastic_run_writes_contract_outputs() {
    let dir = tmpdir("elastic");
    let cfg = write_case(&dir, BEAM_CONFIG);
    let out = dir.join("out");
    let st = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).status().unwrap();
    assert!(st.success());
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["steps_completed"], 4);
    for it in summary["iterations"].as_array().unwrap() {
        assert!(it.as_u64().unwrap() <= 1, "linear step took {it} iterations");
    }
    let rows = read_csv(&out.join("load_displacement.csv"));
    assert_eq!(rows.len(), 5, "one row per step plus t = 0");
    let k = rows[1][3] / rows[1][2];
    assert!(k > 0.0, "load and displacement have the same sign");
    for r in &rows[1..] {
        assert!((r[3] / r[2] - k).abs() <= 1e-9 * k.abs());
    }
    assert!((summary["peak_load"].as_f64().unwrap() - rows[4][3].abs()).abs() < 1e-12 * rows[4][3].abs());
    assert!(out.join("global.pvd").exists());
    assert!(out.join("vtk/global_00004.vtu").exists());
    let vtu = read_mesh(&out.join("vtk/global_00004.vtu")).unwrap();
    assert_eq!(vtu.mesh.num_cells(), 640);
}

/// `check` accepts a valid config and runs nothing.
#[test]
fn check_accepts_valid_config() {
    let dir = tmpdir("check-ok");
    let cfg = write_case(&dir, BEAM_CONFIG);
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("OK"));
}

/// Bad input → exit code 2 with file, line and key and what was expected.
#[test]
fn bad_inputs_name_file_line_and_key() {
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        ("unknown-key", BEAM_CONFIG.replace("steps = 4", "steps = 4\nstepz = 3"), vec!["beam.toml", "line 8", "stepz"]),
        ("nu", BEAM_CONFIG.replace("plane = \"stress\"", "plane = \"strain\"").replace("nu = 0.2", "nu = 0.5"), vec!["beam.toml:15", "materials.concrete.nu", "expected"]),
        ("E", BEAM_CONFIG.replace("E = 30000.0", "E = -1.0"), vec!["beam.toml:14", "materials.concrete.E", "> 0"]),
        ("nan", BEAM_CONFIG.replace("E = 30000.0", "E = nan"), vec!["beam.toml:14", "materials.concrete.E"]),
        ("mesh", BEAM_CONFIG.replace("beam.inp", "nope.inp"), vec!["beam.toml:10", "mesh.file", "does not exist"]),
        ("set", BEAM_CONFIG.replace("Beam = \"concrete\"", "Bream = \"concrete\""), vec!["beam.toml", "assign.Bream", "not in the mesh"]),
        ("nset", BEAM_CONFIG.replace("nset = \"Pin\"", "nset = \"Pinn\""), vec!["beam.toml:25", "bc.1.nset", "Pinn"]),
        ("material", BEAM_CONFIG.replace("Beam = \"concrete\"", "Beam = \"steel\""), vec!["beam.toml", "assign.Beam", "steel"]),
        ("kind", BEAM_CONFIG.replace("kind = \"single\"", "kind = \"double\""), vec!["beam.toml:3", "analysis.kind", "expected"]),
        ("steps", BEAM_CONFIG.replace("steps = 4", "steps = 0"), vec!["beam.toml:7", "analysis.steps"]),
        // Choices are serde enums: the value's line, the key and every choice.
        (
            "tangent",
            BEAM_CONFIG.replace("steps = 4", "steps = 4\ntangent = \"isotropc\""),
            vec!["beam.toml:8: `analysis.tangent`", "isotropc", "`condensation`, `probing`, `isotropic`"],
        ),
        ("coupling", BEAM_CONFIG.replace("steps = 4", "steps = 4\ncoupling = \"nestd\""), vec!["beam.toml:8: `analysis.coupling`", "`nested` or `staggered`"]),
        ("control", BEAM_CONFIG.replace("steps = 4", "steps = 4\ncontrol = \"arclength\""), vec!["beam.toml:8: `analysis.control`", "`time` or `arc_length`"]),
        ("nested key typo", BEAM_CONFIG.replace("nset = \"Pin\"", "nset = \"Pin\"\nuz = 0.0"), vec!["beam.toml:26: `bc.1.uz`", "unknown field `uz`"]),
    ];
    for (name, text, needles) in cases {
        let dir = tmpdir(&format!("bad-{name}"));
        let cfg = write_case(&dir, &text);
        let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        for n in needles {
            assert!(err.contains(n), "{name}: message {err:?} lacks {n:?}");
        }
    }
}

/// Issue 33: an element that no `[assign]` set covers is named with the sets it is in.
/// Setup: the beam with its first triangle moved from `Beam` into a set `Corner` (and, in the
/// second case, into no set). Expected: exit 2 naming `assign`, the element label, and `Corner`
/// (or "no element set of the mesh").
#[test]
fn unassigned_element_names_its_sets() {
    for (name, corner) in [("in-corner", true), ("in-none", false)] {
        let dir = tmpdir(&format!("unassigned-{name}"));
        let mut mesh = beam(40, 8, 100.0, 20.0);
        mesh.element_sets.get_mut("Beam").unwrap().retain(|&c| c != 0);
        if corner {
            mesh.element_sets.insert("Corner".into(), vec![0]);
        }
        write_inp_file(&dir.join("beam.inp"), &mesh, Plane::Stress).unwrap();
        std::fs::write(dir.join("beam.toml"), BEAM_CONFIG).unwrap();
        let o = bin().args(["check", dir.join("beam.toml").to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        let label = mesh.cell_labels[0];
        let expected = if corner { "it is in element set `Corner`, which [assign] does not name".to_string() } else { "it is in no element set of the mesh".to_string() };
        for n in ["beam.toml", "`assign`", &format!("element {label} (triangle) is in no assigned element set"), &expected] {
            assert!(err.contains(n), "{name}: {err:?} lacks {n:?}");
        }
    }
}

/// A homogeneous RVE (one material everywhere) must return its own C (exact for any BC), and
/// `bifurcation` chained on that JSON gives det Q = μ(λ+2μ) (plane strain, isotropic).
#[test]
fn homogenize_then_bifurcation_chain() {
    let dir = tmpdir("hom");
    let mut rve = beam(6, 6, 1.0, 1.0);
    rve.element_sets.insert("Phase1".into(), (0..rve.cells.len()).collect());
    write_inp_file(&dir.join("rve.inp"), &rve, Plane::Strain).unwrap();
    std::fs::write(dir.join("rve.toml"), "mesh = \"rve.inp\"\nplane = \"strain\"\n[materials.m]\nmodel = \"elastic\"\nE = 1000.0\nnu = 0.25\n[assign]\nPhase1 = \"m\"\n").unwrap();
    let o = bin().args(["homogenize", dir.join("rve.toml").to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = |i: usize, k: usize| j["C"][i][k].as_f64().unwrap();
    let (lam, mu) = (1000.0 * 0.25 / (1.25 * 0.5), 1000.0 / 2.5);
    assert!((c(0, 0) - (lam + 2.0 * mu)).abs() < 1e-9 * lam);
    assert!((c(0, 1) - lam).abs() < 1e-9 * lam);
    assert!((c(2, 2) - mu).abs() < 1e-9 * lam);
    assert!((j["area"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    std::fs::write(dir.join("c.json"), &o.stdout).unwrap();
    let o = bin().args(["bifurcation", dir.join("c.json").to_str().unwrap(), "--step-deg", "5"]).output().unwrap();
    assert!(o.status.success());
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!((b["det_min"].as_f64().unwrap() - mu * (lam + 2.0 * mu)).abs() < 1e-6 * mu * mu);
    assert_eq!(b["curve"].as_array().unwrap().len(), 36);
}

/// `drive` writes the cohesive CSV columns of the README ("Configs", material-point driver) with one row per step incl. t = 0.
#[test]
fn drive_writes_cohesive_csv() {
    let dir = tmpdir("drive");
    let cfg = dir.join("drive.toml");
    std::fs::write(&cfg, "dt = 0.1\n[material]\nmodel = \"bilinear\"\nsigma_c = 3.0\nG_c = 0.1\nK0 = 1000.0\n[history]\ntime = [0.0, 1.0]\ndelta_n = [0.0, 0.1]\n").unwrap();
    let out = dir.join("d.csv");
    let st = bin().args(["drive", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]).status().unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().next().unwrap(), "time,delta_n,delta_t,T_n,T_t,damage");
    assert_eq!(text.lines().count(), 12);
    let last: Vec<f64> = text.lines().last().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(last[5], 1.0, "opening 0.1 > 2 G_c / σ_c: fully damaged");
}

/// `convert` .inp → .msh → .inp keeps nodes, cells, sets and labels.
#[test]
fn convert_round_trip() {
    let dir = tmpdir("convert");
    let cfg = write_case(&dir, BEAM_CONFIG);
    let _ = cfg;
    let (a, b, c) = (dir.join("beam.inp"), dir.join("beam.msh"), dir.join("back.inp"));
    assert!(bin().args(["convert", a.to_str().unwrap(), b.to_str().unwrap()]).status().unwrap().success());
    assert!(bin().args(["convert", b.to_str().unwrap(), c.to_str().unwrap(), "--plane", "stress"]).status().unwrap().success());
    let (m1, m2) = (read_mesh(&a).unwrap().mesh, read_mesh(&c).unwrap().mesh);
    assert_eq!(m1, m2);
}

/// examples/beam_elastic: the load–displacement slope of the 3-point-bending beam against
/// Timoshenko beam theory, δ = P L³/(48 E'I) + P L/(4 κ G A) with E' = E/(1−ν²) (plane strain),
/// κ = 5/6. Tolerance 10 %: the load is a point load on one node (local indentation adds
/// compliance) and the supports are single nodes; beam theory ignores both.
#[test]
fn beam_elastic_example_matches_beam_theory() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/beam_elastic/beam.toml");
    let out = tmpdir("beam-elastic").join("out");
    let o = bin().args(["run", root.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = read_csv(&out.join("load_displacement.csv"));
    let k = rows.last().unwrap()[3] / rows.last().unwrap()[2];
    let (e, nu, l, h) = (5000.0f64, 0.2f64, 100.0f64, 25.0f64);
    let (ep, g, i, a) = (e / (1.0 - nu * nu), e / (2.0 * (1.0 + nu)), h.powi(3) / 12.0, h);
    let compliance = l.powi(3) / (48.0 * ep * i) + l / (4.0 * 5.0 / 6.0 * g * a);
    let k_beam = 1.0 / compliance;
    assert!((k - k_beam).abs() < 0.10 * k_beam && k < 1.02 * k_beam, "FE stiffness {k} vs beam theory {k_beam}");
}

/// `homogenize --dt`: the virgin C* of an RVE with a viscoelastic (Prony) cohesive law depends
/// on the time step (the relaxation over Δt). Expected: with the run's first Δt it equals the
/// run's step-0 row of tangents.csv (same evaluation, 1e-12), and with another Δt it differs
/// (here Δt = 0.1 against 1: the Prony term E₁ = 5000, ρ = 1 relaxes by 1 − e^(−Δt/ρ) factors).
#[test]
fn homogenize_dt_is_the_time_step_of_the_virgin_tangent() {
    let dir = tmpdir("homogenize-dt");
    common::write_linked_beam_and_damaging_rve(&dir);
    let cfg = common::uniaxial_square_config(&dir, "square", "rve.toml", 0.1, 1, 0.001);
    let out = dir.join("out");
    assert!(bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).status().unwrap().success());
    let virgin = &read_csv(&out.join("tangents.csv"))[0];
    let c = |dt: &str| -> Vec<f64> {
        let o = bin().args(["homogenize", dir.join("rve.toml").to_str().unwrap(), "--dt", dt]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["C"].as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap())).collect()
    };
    let (c01, c1) = (c("0.1"), c("1.0"));
    let diff = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / a[0].abs();
    assert!(diff(&c01, &virgin[3..]) < 1e-12, "--dt 0.1 differs from the run's virgin C* by {:e}", diff(&c01, &virgin[3..]));
    assert!(diff(&c1, &c01) > 1e-3, "the time step made no difference: the test cannot see --dt");
    let o = bin().args(["homogenize", dir.join("rve.toml").to_str().unwrap(), "--dt", "nan"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--dt NaN: expected a finite time step > 0"));
}

/// A parse error whose span starts on a comment (a missing table is reported at offset 0) names
/// no key: the comment's text is not a key even when it holds an `=` (cargo-fuzz toml_run).
#[test]
fn a_parse_error_on_a_comment_line_names_no_key() {
    let dir = tmpdir("comment-key");
    // No [analysis] at all: "missing field `analysis`", reported at the document's start.
    let text = "# paths = relative to this file\n[mesh]\nfile = \"beam.inp\"\n";
    let cfg = write_case(&dir, text);
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("missing field `analysis`"), "{err}");
    assert!(!err.contains("`# paths"), "a comment was reported as the key: {err}");
    assert!(err.contains("beam.toml"), "{err}");
}
