//! `[solver] extrapolate` (default true): global steps start from the last step's increment.
//!
//! Source of the expectations: a Newton start does not enter the converged state (every
//! assembly integrates the laws from the committed history; the residual tolerance decides),
//! so the run with and without extrapolation must give the same load curve to within what the
//! tolerance lets through. Global residual 1e-8 relative and RVE residual 1e-8: the reactions
//! then agree to ~1e-8 of the load; 1e-6 allows two orders for the RVE errors that enter the
//! macro stress (measured here: 2.3e-12 of the peak). The cost claim is the one the option
//! exists for: from the extrapolated start the first global iteration evaluates the RVEs near
//! the step's strain instead of at the committed one, so their solves take fewer iterations
//! (measured on this case: 149 → 137 with the same 100 evaluations; on the main job global
//! iterations fell too, 9 080 → 7 228 evaluations). Counts are deterministic for a given
//! input, so the inequalities are exact checks.
mod common;
use common::{bin, csv, tmpdir, write_linked_beam_and_damaging_rve};
use std::path::{Path, PathBuf};

/// The 4-point damaging FE² beam of `cli_restart.rs`, 8 steps, `solver` as the `[solver]` table.
fn case(dir: &Path, name: &str, solver: &str) -> PathBuf {
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(
        &cfg,
        format!(
            "[analysis]\nkind = \"fe2\"\nplane = \"strain\"\ntime = 0.8\nsteps = 8\n[mesh]\nfile = \"beam.inp\"\n[materials.beam]\nmodel = \"elastic\"\nE = 5000.0\nnu = 0.2\n\
             [assign]\nRest = \"beam\"\nLink = {{ rve = \"c\" }}\n[rve.c]\nfile = \"rve.toml\"\n\
             [[bc]]\nnset = \"Supports\"\nuy = 0.0\n[[bc]]\nnset = \"Pin\"\nux = 0.0\n[[bc]]\nnset = \"Load\"\nuy = -0.2\n[solver]\n{solver}\n"
        ),
    )
    .unwrap();
    cfg
}

fn run(cfg: &Path, out: &Path) -> std::process::Output {
    bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots", "--threads", "1"]).output().unwrap()
}

fn timing(out: &Path, key: &str) -> f64 {
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    s["timing"][key].as_f64().unwrap_or_else(|| panic!("timing.{key} missing"))
}

#[test]
fn extrapolated_steps_give_the_same_curve_with_fewer_rve_iterations() {
    let dir = tmpdir("extrapolate");
    write_linked_beam_and_damaging_rve(&dir);
    let (on, off) = (dir.join("on"), dir.join("off"));
    for (cfg, out) in [(case(&dir, "on", ""), &on), (case(&dir, "off", "extrapolate = false"), &off)] {
        let o = run(&cfg, out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let (a, b) = (csv(&on.join("load_displacement.csv")), csv(&off.join("load_displacement.csv")));
    assert_eq!(a.len(), b.len());
    let peak = b.iter().fold(0.0f64, |m, r| m.max(r[3].abs()));
    let worst = a.iter().zip(&b).fold(0.0f64, |m, (x, y)| m.max((x[3] - y[3]).abs())) / peak;
    assert!(worst < 1e-6, "load curves differ by {worst:e} of the peak");
    let (evals_on, evals_off) = (timing(&on, "rve_evaluations"), timing(&off, "rve_evaluations"));
    let (its_on, its_off) = (timing(&on, "rve_newton_iterations"), timing(&off, "rve_newton_iterations"));
    eprintln!("extrapolated: {evals_on} evaluations, {its_on} iterations; plain: {evals_off}, {its_off}; curves within {worst:e}");
    assert!(evals_on <= evals_off && its_on < its_off, "extrapolated {evals_on} evaluations / {its_on} iterations, plain {evals_off} / {its_off}");
}

#[test]
fn a_mistyped_extrapolate_is_refused_with_its_key() {
    let dir = tmpdir("extrapolate-bad");
    write_linked_beam_and_damaging_rve(&dir);
    for (solver, expected) in [("extrapolate = \"yes\"", "extrapolate"), ("extrapolat = true", "extrapolat")] {
        let o = run(&case(&dir, "bad", solver), &dir.join("out"));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{solver}: {err}");
        assert!(err.contains("bad.toml") && err.contains(expected), "{solver}: {err}");
    }
}
