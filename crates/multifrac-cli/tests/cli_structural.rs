//! End-to-end structural runs through the `multifrac` binary: the non-convergence path and the
//! `examples/notched_beam` example.
use multifrac::io::{read_mesh, read_pvd};
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_multifrac"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac-struct-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn example(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples").join(rel)
}

/// The example config with the mesh path made absolute and `edits` (from → to) applied.
fn variant(dir: &Path, config: &str, edits: &[(&str, &str)]) -> PathBuf {
    let src = example(config);
    let mut text = std::fs::read_to_string(&src).unwrap();
    let mesh_dir = src.parent().unwrap().canonicalize().unwrap();
    text = text.replace("file = \"beam.inp\"", &format!("file = \"{}\"", mesh_dir.join("beam.inp").display()));
    for (from, to) in edits {
        assert!(text.contains(from), "{config} lacks {from:?}");
        text = text.replace(from, to);
    }
    let path = dir.join("run.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn read_csv(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path).unwrap().lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect()
}

/// Non-convergence path. Source: README, "The command line" (exit code 1, `status = "not_converged"`,
/// partial results kept). Setup: the notched beam example with one Newton iteration per attempt
/// and one cut-back: the elastic steps are linear and converge in that one iteration, the first
/// step in which the ligament softens cannot. Expected: exit code 1; summary.json parseable with
/// status not_converged, steps_completed k with 1 ≤ k < 50, a message naming step k + 1 and one
/// with the keys that may help and the last attempt's two residuals;
/// load_displacement.csv rows for steps 0..=k, nothing beyond; global.pvd lists exactly the VTU
/// files of steps 0..=k, each readable with every triangle. Exact (counts and names).
#[test]
fn forced_non_convergence_stops_cleanly_with_intact_outputs() {
    let dir = tmpdir("nonconv");
    let cfg = variant(
        &dir,
        "notched_beam/beam.toml",
        &[("steps = 100", "steps = 50"), ("vtk_every = 10", "vtk_every = 1"), ("[output]", "[solver]\nmax_iterations = 1\nmax_cutbacks = 1\n\n[output]")],
    );
    let out = dir.join("out");
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "not_converged");
    let k = summary["steps_completed"].as_u64().unwrap() as usize;
    assert!((1..50).contains(&k), "stopped after {k} steps");
    let msg = summary["messages"][0].as_str().unwrap();
    assert!(msg.contains(&format!("step {}", k + 1)), "{msg}");
    // The next message says what may help, with the last attempt's residual history: with one
    // iteration per attempt, the start's residual and the one after it.
    let hint = summary["messages"][1].as_str().unwrap();
    assert!(hint.contains("[time_step] adaptive = true") && hint.contains("max_cutbacks"), "{hint}");
    let history = hint.split_once("residuals [").and_then(|(_, rest)| rest.split_once(']')).map(|(h, _)| h).unwrap_or_else(|| panic!("no residual history: {hint}"));
    assert_eq!(history.split(", ").count(), 2, "{hint}");
    assert_eq!(summary["iterations"].as_array().unwrap().len(), k);

    let rows = read_csv(&out.join("load_displacement.csv"));
    assert_eq!(rows.len(), k + 1, "rows for steps 0..={k}");
    for (s, r) in rows.iter().enumerate() {
        assert_eq!(r[0] as usize, s);
        assert!(r[3].is_finite());
    }
    let peak = summary["peak_load"].as_f64().unwrap();
    assert!((peak - rows[k][3].abs()).abs() <= 1e-9 * peak, "elastic steps only: the last row is the peak");

    let pvd = read_pvd(&out.join("global.pvd")).unwrap();
    assert_eq!(pvd.len(), k + 1);
    // Every cell of the mesh, its cohesive ligament included (issue 33: the crack in the VTU).
    let cells = read_mesh(&example("notched_beam/beam.inp")).unwrap().mesh.num_cells();
    for (s, (_, file)) in pvd.iter().enumerate() {
        assert_eq!(file, &format!("vtk/global_{s:05}.vtu"));
        assert_eq!(read_mesh(&out.join(file)).unwrap().mesh.num_cells(), cells);
    }
    assert!(!out.join(format!("vtk/global_{:05}.vtu", k + 1)).exists());
}

/// `examples/notched_beam`, shortened to δ = 0.5 mm (25 steps of 0.02 mm): past the peak.
/// Source: code_aster validation case SSNP166 (V6.03.166, modeling A) of Petersson's beam:
/// F = 778 N at 0.365 mm, near the peak (see crates/multifrac/tests/structural_notched_beam.rs,
/// which also checks the post-peak curve and the energy). Expected: completed, peak within
/// 2.5 % of 778 N (different mesh and step size; see that test for the tolerance), and the
/// load at 0.5 mm below the peak (softening has started).
#[test]
fn notched_beam_example_reaches_the_published_peak() {
    let dir = tmpdir("beam-example");
    let cfg = variant(&dir, "notched_beam/beam.toml", &[("steps = 100", "steps = 25"), ("uy = -1.0", "uy = -0.5")]);
    let out = dir.join("out");
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    let peak = summary["peak_load"].as_f64().unwrap();
    assert!((peak / 778.0 - 1.0).abs() < 0.025, "peak {peak} N vs 778 N");
    let rows = read_csv(&out.join("load_displacement.csv"));
    let last = rows.last().unwrap();
    assert!((last[2] + 0.5).abs() < 1e-12);
    assert!(last[3].abs() < 0.97 * peak, "post-peak softening at 0.5 mm: {} vs peak {peak}", last[3]);
}

/// A fixed step whose cut-backs fail is finished in shorter sub-steps instead of ending the run.
/// Source: README, Control modes (fixed steps: the rest of a failed step in sub-steps of the
/// shortest cut-back, Δt/2^(max_cutbacks + 1), each with its own cut-backs). Setup: the notched
/// beam example with two Newton iterations per attempt and one cut-back — before the deeper retry
/// this run ended `not_converged` at step 38 (measured), where the ligament starts to soften —
/// against the example as it is. Expected: all 100 steps complete; at least one step reports more
/// cut-backs than `max_cutbacks` (the deeper retry ran); every load within 1e-7 of the peak of the
/// default run's: the law is rate independent and the damage grows monotonically, so the
/// converged state of each step does not depend on the sub-steps that reached it, and both runs
/// meet the 1e-8 relative tolerance (measured: 1.3e-10).
#[test]
fn a_failed_fixed_step_is_finished_in_shorter_substeps() {
    let dir = tmpdir("deeper");
    let retry = variant(&dir, "notched_beam/beam.toml", &[("[output]", "[solver]\nmax_iterations = 2\nmax_cutbacks = 1\n\n[output]")]);
    let (out, reference) = (dir.join("retry"), dir.join("reference"));
    for (cfg, out) in [(retry, &out), (example("notched_beam/beam.toml"), &reference)] {
        let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    let steps = std::fs::read_to_string(out.join("solver_steps.csv")).unwrap();
    let deeper = steps.lines().skip(1).filter(|l| l.split(',').nth(3).and_then(|c| c.parse::<usize>().ok()).is_some_and(|c| c > 1)).count();
    assert!(deeper >= 1, "no step was retried beyond its cut-backs:\n{steps}");
    let (a, b) = (read_csv(&out.join("load_displacement.csv")), read_csv(&reference.join("load_displacement.csv")));
    assert_eq!(a.len(), 101);
    let peak = b.iter().map(|r| r[3].abs()).fold(0.0, f64::max);
    for (ra, rb) in a.iter().zip(&b) {
        assert!((ra[3] - rb[3]).abs() <= 1e-7 * peak, "step {}: {} against {}", ra[0], ra[3], rb[3]);
    }
}
