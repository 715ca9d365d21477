//! The step-cost breakdown in summary.json (`"timing"`): present, non-negative, and consistent
//! with the run's wall time.
mod common;
use common::{bin, tmpdir, write_linked_beam_and_damaging_rve};
use std::path::Path;

/// Beam with four bottom mid-span elements linked to damaging Allen–Searcy RVEs (Table 5.2
/// materials), 6 steps, checkpoint every 2 steps, VTU every 3 steps, one watched RVE: every
/// timed phase occurs.
fn case(dir: &Path) -> std::path::PathBuf {
    write_linked_beam_and_damaging_rve(dir);
    let cfg = dir.join("beam.toml");
    std::fs::write(
        &cfg,
        "[analysis]\nkind = \"fe2\"\nplane = \"strain\"\ntime = 0.6\nsteps = 6\n[mesh]\nfile = \"beam.inp\"\n[materials.beam]\nmodel = \"elastic\"\nE = 5000.0\nnu = 0.2\n\
         [assign]\nRest = \"beam\"\nLink = { rve = \"c\" }\n[rve.c]\nfile = \"rve.toml\"\n\
         [[bc]]\nnset = \"Supports\"\nuy = 0.0\n[[bc]]\nnset = \"Pin\"\nux = 0.0\n[[bc]]\nnset = \"Load\"\nuy = -0.15\n\
         [output]\nvtk_every = 3\nwatch = [19]\n[checkpoint]\nevery_steps = 2\n",
    )
    .unwrap();
    cfg
}

/// Source: the run times disjoint intervals of itself (global Newton less the pool calls inside
/// it, the pool calls, localization, VTU, CSV flushes, checkpoints), so their sum cannot exceed
/// the wall time of the run; on one thread the RVE evaluations run one after another inside the
/// pool calls, so their summed solve + tangent time cannot exceed the pool's wall time; each
/// step evaluates every live point at least once (the first residual of its Newton).
/// Setup: the 6-step FE² beam above, `--threads 1`, no element is eliminated.
/// Expected: every entry present; Σ wall parts ≤ total;
/// rve_solve_summed + rve_tangent_summed + rve_failed_summed ≤ rve_pool; rve_evaluations ≥ 4 × 6; vtu, checkpoint
/// and the global solve > 0 (they happen). Exact inequalities: no tolerance.
#[test]
fn summary_timing_parts_fit_in_the_wall_time() {
    let dir = tmpdir("timing");
    let cfg = case(&dir);
    let out = dir.join("out");
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots", "--threads", "1"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "completed");
    assert!(s["eliminated"].as_array().unwrap().is_empty(), "setup must not eliminate: {}", s["eliminated"]);
    let timing = s["timing"].as_object().expect("summary.json has a timing object");
    let get = |k: &str| timing.get(k).and_then(|v| v.as_f64()).unwrap_or_else(|| panic!("timing.{k} missing or not a number: {timing:?}"));
    let total = get("total");
    let parts: f64 = ["global_solve", "rve_pool", "localization", "vtu", "csv", "checkpoint"].iter().map(|k| get(k)).sum();
    eprintln!("timing: {timing:?}");
    assert!(parts <= total, "parts {parts} exceed the wall time {total}: {timing:?}");
    let summed = get("rve_solve_summed") + get("rve_tangent_summed") + get("rve_failed_summed");
    assert!(summed <= get("rve_pool"), "one thread: RVE sums {summed} exceed the pool wall time {}", get("rve_pool"));
    assert!(get("rve_evaluations") >= 24.0, "{} RVE evaluations for 4 points × 6 steps", get("rve_evaluations"));
    for k in ["vtu", "checkpoint", "global_solve", "rve_solve_summed", "rve_tangent_summed"] {
        assert!(get(k) > 0.0, "timing.{k} is 0");
    }
}

/// Source: counting. Every RVE evaluation factorizes at least once (its Newton iterations, or
/// the condensation when the predictor already meets the tolerance) and at most once per Newton
/// iteration plus the condensation's; `solver_steps.csv` books each converged step's share of
/// the same counters, and no step here is cut back, so its columns sum to the run's totals.
/// Setup: the 6-step FE² beam above. Expected (exact integer identities): evaluations ≤
/// factorizations ≤ iterations + evaluations; the per-step sums equal summary.json's counts and
/// its `iterations` list; global iterations ≥ 1 per step.
#[test]
fn rve_work_counters_add_up() {
    let dir = tmpdir("counters");
    let cfg = case(&dir);
    let out = dir.join("out");
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let count = |k: &str| s["timing"][k].as_u64().unwrap_or_else(|| panic!("timing.{k} is not a count: {}", s["timing"]));
    let (evals, its, facts) = (count("rve_evaluations"), count("rve_newton_iterations"), count("rve_factorizations"));
    assert!(evals <= facts && facts <= its + evals, "evaluations {evals}, iterations {its}, factorizations {facts}");
    let text = std::fs::read_to_string(out.join("solver_steps.csv")).unwrap();
    assert_eq!(text.lines().next(), Some("step,time,global_iterations,cutbacks,rve_evaluations,rve_newton_iterations,rve_factorizations"));
    let rows = common::csv(&out.join("solver_steps.csv"));
    assert_eq!(rows.len(), 6, "one row per converged step");
    let sum = |c: usize| rows.iter().map(|r| r[c] as u64).sum::<u64>();
    assert_eq!((sum(4), sum(5), sum(6)), (evals, its, facts));
    let global: Vec<u64> = s["iterations"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(rows.iter().map(|r| r[2] as u64).collect::<Vec<_>>(), global);
    assert!(global.iter().all(|&g| g >= 1));
}
