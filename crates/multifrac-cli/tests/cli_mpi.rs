//! `mpirun -n 2 multifrac run` against the single-process run of the same config: every output
//! file must agree. Needs OpenMPI's `mpirun` (installed by .ci/run) and `--features mpi`.
#![cfg(feature = "mpi")]
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn example_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/beam_fe2_elastic").canonicalize().unwrap()
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac-cli-mpi-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// examples/meshes/beam_3pb.inp with two more element sets splitting `Midline` alternately
/// (MidA: its 1st, 3rd, ... elements; MidB: the others), written to `dir/beam.inp`.
fn split_band_mesh(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(example_dir().join("../meshes/beam_3pb.inp")).unwrap();
    let at = text.find("*Elset, elset=Midline").expect("Midline set");
    let labels: Vec<&str> = text[at..].lines().skip(1).take_while(|l| !l.starts_with('*')).flat_map(|l| l.split(',')).map(str::trim).filter(|t| !t.is_empty()).collect();
    assert_eq!(labels.len(), 80);
    let set = |name: &str, parity: usize| format!("*Elset, elset={name}\n{}\n", labels.iter().skip(parity).step_by(2).copied().collect::<Vec<_>>().join(", "));
    let p = dir.join("beam.inp");
    std::fs::write(&p, format!("{}{}{}", text.trim_end().to_string() + "\n", set("MidA", 0), set("MidB", 1))).unwrap();
    p
}

/// examples/beam_fe2_elastic/beam_circle.toml with `edits` applied (each must occur) and its
/// relative paths made absolute (the mesh: `mesh`), written to `dir/case.toml`.
fn variant_on(dir: &Path, mesh: &Path, edits: &[(&str, &str)]) -> PathBuf {
    let ex = example_dir();
    let mut s = std::fs::read_to_string(ex.join("beam_circle.toml")).unwrap();
    let mut all: Vec<(String, String)> = edits.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
    all.push(("\"../meshes/beam_3pb.inp\"".into(), format!("{:?}", mesh.to_str().unwrap())));
    all.push(("file = \"rve_".into(), format!("file = \"{}/rve_", ex.to_str().unwrap())));
    for (from, to) in &all {
        assert!(s.contains(from.as_str()), "`{from}` not found");
        s = s.replace(from.as_str(), to);
    }
    let p = dir.join("case.toml");
    std::fs::write(&p, s).unwrap();
    p
}

/// [`variant_on`] the committed beam mesh.
fn variant(dir: &Path, edits: &[(&str, &str)]) -> PathBuf {
    variant_on(dir, &example_dir().join("../meshes/beam_3pb.inp").canonicalize().unwrap(), edits)
}

/// `multifrac run CONFIG --out OUT --no-plots [extra]`, under `mpirun -n ranks` when ranks > 0.
fn run(config: &Path, out: &Path, ranks: usize, extra: &[&str]) -> Output {
    run_env(config, out, ranks, extra, &[])
}

/// [`run`] with environment variables `env` (mpirun passes them on to the ranks it starts here).
fn run_env(config: &Path, out: &Path, ranks: usize, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let bin = env!("CARGO_BIN_EXE_multifrac");
    let mut args: Vec<String> = Vec::new();
    if ranks > 0 {
        args.extend(["--allow-run-as-root", "--oversubscribe", "-n", &ranks.to_string(), bin].map(String::from));
    }
    args.extend(["run", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"].map(String::from));
    args.extend(extra.iter().map(|s| s.to_string()));
    let (prog, rest) = if ranks > 0 { ("mpirun".to_string(), args) } else { (bin.to_string(), args) };
    Command::new(prog).args(rest).envs(env.iter().copied()).output().expect("mpirun or the binary could not be started")
}

/// Splits a text file into tokens (numbers and words) at separators of CSV, JSON and XML.
fn tokens(text: &str) -> Vec<&str> {
    text.split(|c: char| c.is_whitespace() || ",:\"[]{}<>=".contains(c)).filter(|t| !t.is_empty()).collect()
}

/// Compares two result files token by token: numbers to `tol` relative to max(|a|, 1e-300)
/// (absolute below 1), anything else exactly. Returns the largest numeric difference.
fn compare(a: &Path, b: &Path, tol: f64) -> f64 {
    let (ta, tb) = (std::fs::read_to_string(a).unwrap(), std::fs::read_to_string(b).unwrap());
    let (ka, kb) = (tokens(&ta), tokens(&tb));
    assert_eq!(ka.len(), kb.len(), "{} and {} differ in length", a.display(), b.display());
    let mut worst = 0.0f64;
    for (x, y) in ka.iter().zip(&kb) {
        match (x.parse::<f64>(), y.parse::<f64>()) {
            (Ok(u), Ok(v)) => {
                let d = (u - v).abs() / u.abs().max(1.0);
                assert!(d <= tol, "{}: {x} vs {y} (MPI)", a.file_name().unwrap().to_string_lossy());
                worst = worst.max(d);
            }
            _ => assert_eq!(x, y, "{}: `{x}` vs `{y}` (MPI)", a.file_name().unwrap().to_string_lossy()),
        }
    }
    worst
}

/// Every file of `single`'s results (recursively) must exist in `mpi` and agree; summary.json
/// without its wall time. Returns the number of files compared and the largest difference.
fn compare_dirs(single: &Path, mpi: &Path, tol: f64) -> (usize, f64) {
    let (mut n, mut worst) = (0, 0.0f64);
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        for e in std::fs::read_dir(single.join(&rel)).unwrap() {
            let e = e.unwrap();
            let r = rel.join(e.file_name());
            if e.file_type().unwrap().is_dir() {
                stack.push(r);
                continue;
            }
            // The results directory's lock holds the id of the process that ran into it.
            if r == Path::new(".multifrac.lock") {
                continue;
            }
            let (a, b) = (single.join(&r), mpi.join(&r));
            assert!(b.exists(), "{} missing from the MPI run", r.display());
            if r == Path::new("summary.json") {
                let strip = |p: &Path| {
                    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
                    v.as_object_mut().unwrap().remove("wall_seconds");
                    v.as_object_mut().unwrap().remove("timing");
                    v
                };
                assert_eq!(strip(&a), strip(&b), "summary.json differs (wall_seconds excluded)");
            } else {
                worst = worst.max(compare(&a, &b, tol));
            }
            n += 1;
        }
    }
    (n, worst)
}

fn rows(path: &Path) -> usize {
    std::fs::read_to_string(path).unwrap().lines().count() - 1
}

/// Source: the MPI pool's contract (docs/cluster.md): every RVE runs on one rank exactly as
/// in-process, so outputs equal the single-process run's. Setup: examples/beam_fe2_elastic
/// beam_circle.toml (80 linked points, reference §5.2) cut to 3 steps, VTU every step, watched
/// elements 45 and 222 (their RVE VTUs are written by the owning ranks), run once in-process
/// (default threads) and once with `mpirun -n 2 ... --threads 1`. Expected: the same files with
/// the same contents; numbers to 1e-12 (each point's operations are the
/// same, so the observed difference is 0).
#[test]
fn two_ranks_match_single_process_nested() {
    let dir = tmpdir("nested");
    let cfg = variant(&dir, &[("steps = 10", "steps = 3"), ("vtk_every = 5", "vtk_every = 1")]);
    let (single, mpi) = (dir.join("single"), dir.join("mpi"));
    let o = run(&cfg, &single, 0, &[]);
    assert!(o.status.success(), "single run failed:\n{}", String::from_utf8_lossy(&o.stderr));
    let o = run(&cfg, &mpi, 2, &["--threads", "1"]);
    assert!(o.status.success(), "mpirun -n 2 failed:\n{}", String::from_utf8_lossy(&o.stderr));
    let (n, worst) = compare_dirs(&single, &mpi, 1e-12);
    assert!(single.join("vtk/rve_45_00003.vtu").exists() && single.join("vtk/rve_222_00003.vtu").exists());
    assert_eq!(rows(&single.join("tangents.csv")), 4 * 80, "the virgin row (step 0) and 3 steps of 80 points");
    eprintln!("{n} files compared, largest relative difference {worst:e}");
}

/// Source: as above, for the staggered scheme (evaluate from the committed C*, RVEs solved at
/// commit) and element elimination. Setup: the same beam, staggered, 2 steps, its band split
/// alternately between the circle RVE (MidA) and the horizontal-ellipse RVE (MidB), so
/// neighbouring points in pool order have different C* and a point reported under the wrong
/// index would change tangents.csv. Localization tolerance 1.0: an undamaged RVE keeps
/// det Q/det Q0 = 1, so every point localizes in step 1 and is eliminated (each RVE VTU written
/// by its owning rank); `stop_after_simultaneous = 1` ends the run there. Expected: 80 rows in
/// eliminated.csv, two distinct tangents, and every file equal to the single-process run's to 1e-12.
#[test]
fn two_ranks_match_single_process_staggered_with_elimination() {
    let dir = tmpdir("staggered");
    let mesh = split_band_mesh(&dir);
    let cfg = variant_on(
        &dir,
        &mesh,
        &[
            ("steps = 10", "steps = 2"),
            ("coupling = \"nested\"", "coupling = \"staggered\""),
            ("Midline = { rve = \"circle\" }", "MidA = { rve = \"circle\" }\nMidB = { rve = \"hellipse\" }"),
            ("[rve.circle]", "[rve.hellipse]\nfile = \"rve_hellipse.toml\"\n\n[rve.circle]"),
            ("tolerance = 0.01", "tolerance = 1.0\n\n[elimination]\nstop_after_simultaneous = 1"),
        ],
    );
    let (single, mpi) = (dir.join("single"), dir.join("mpi"));
    let o = run(&cfg, &single, 0, &[]);
    assert!(o.status.success(), "single run failed:\n{}", String::from_utf8_lossy(&o.stderr));
    let o = run(&cfg, &mpi, 2, &["--threads", "1"]);
    assert!(o.status.success(), "mpirun -n 2 failed:\n{}", String::from_utf8_lossy(&o.stderr));
    let (n, worst) = compare_dirs(&single, &mpi, 1e-12);
    assert_eq!(rows(&single.join("eliminated.csv")), 80);
    let tangents = std::fs::read_to_string(single.join("tangents.csv")).unwrap();
    let distinct: std::collections::BTreeSet<String> = tangents.lines().skip(1).map(|l| l.splitn(4, ',').nth(3).unwrap().to_string()).collect();
    assert!(distinct.len() >= 2, "the two RVEs gave one tangent: the case cannot detect misplaced points");
    eprintln!("{n} files compared, largest relative difference {worst:e}");
}

/// Source: the MPI pool's contract: bad input must end every rank with rank 0's message, never
/// hang. Setup: a config whose RVE file does not exist, under `mpirun -n 2`. Expected: exit code
/// 2 and the missing file named on stderr.
#[test]
fn two_ranks_bad_input_exit_cleanly() {
    let dir = tmpdir("bad");
    let cfg = variant(&dir, &[("rve_circle.toml", "rve_missing.toml")]);
    let o = run(&cfg, &dir.join("out"), 2, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("rve_missing.toml"), "{err}");
}

/// Source: the MPI pool's contract: rank 0 sends Stop on every exit path, also when it fails
/// after the distributed pool exists. Setup: a config whose supports leave the beam free to
/// slide in x (the `Pin` holds uy instead of ux), which rank 0 finds only after every rank has
/// built its RVEs (the support check runs on the built model). Expected: exit code 2 naming
/// the free motion, and no hang.
#[test]
fn two_ranks_failure_after_pool_exists_ends_all_ranks() {
    let dir = tmpdir("late");
    let cfg = variant(&dir, &[("steps = 10", "steps = 1"), ("nset = \"Pin\"\nux = 0.0", "nset = \"Pin\"\nuy = 0.0")]);
    let o = run(&cfg, &dir.join("out"), 2, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("translate in x"), "{err}");
}

/// examples/beam_fe2/beam.toml (the main job: 40 linked points on the damaging periodic RVE)
/// cut to its first 14 steps (t = 1.75, the same Δt = 0.125 as 40 steps over 5 s), with the
/// localization tolerance raised from 0.01 to 0.35 so that points that have softened localize
/// and are eliminated at several steps within them, no stop on simultaneous eliminations, and
/// VTU every 2 steps (watched element 44). Written to `dir/main.toml` with absolute paths.
fn softening_main_job(dir: &Path) -> PathBuf {
    let ex = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/beam_fe2").canonicalize().unwrap();
    let mut s = std::fs::read_to_string(ex.join("beam.toml")).unwrap();
    let edits = [
        ("time = 5.0", "time = 1.75".to_string()),
        ("steps = 100", "steps = 14".to_string()),
        ("tolerance = 0.01", "tolerance = 0.35".to_string()),
        // The main job stops on simultaneous eliminations by area since bdd9d29: 1.0 (all of
        // the linked area at once) never stops these 14 steps.
        ("stop_after_simultaneous_fraction = 0.15", "stop_after_simultaneous_fraction = 1.0".to_string()),
        ("vtk_every = 10", "vtk_every = 2".to_string()),
        ("\"../meshes/", format!("\"{}/", ex.join("../meshes").canonicalize().unwrap().display())),
        ("file = \"rve_", format!("file = \"{}/rve_", ex.display())),
    ];
    for (from, to) in &edits {
        assert!(s.contains(from), "`{from}` not found in beam.toml");
        s = s.replacen(from, to, 1);
    }
    let p = dir.join("main.toml");
    std::fs::write(&p, s).unwrap();
    p
}

/// The `multifrac: MPI balance: ...` line rank 0 prints at the end: (rebalances, points moved).
fn balance_line(stderr: &str) -> (usize, usize) {
    let line = stderr.lines().find(|l| l.contains("MPI balance:")).unwrap_or_else(|| panic!("no MPI balance line in:\n{stderr}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    let before = |w: &str| words[words.iter().position(|x| *x == w).unwrap_or_else(|| panic!("`{w}` not in `{line}`")) - 1].parse::<usize>().unwrap();
    (before("rebalances"), before("points;"))
}

/// Source: the MPI pool's contract (docs/cluster.md): a point moved to another rank continues
/// from its full saved state (displacements, history, time, committed strain and response, the
/// predictor, the solver's LU/Cholesky choice), so the run equals the single-process one bit for
/// bit. Setup: [`softening_main_job`] (points soften at different rates, so the ranks' costs
/// differ and points move; some localize and are eliminated, their VTUs written by whichever
/// rank owns them then), in-process, then under `mpirun -n 2` and `-n 3` with
/// `MULTIFRAC_REBALANCE_EVERY=1` (a balance check at every commit). Expected: every result
/// file equal to the single-process run's to 1e-12 (observed 0), eliminations at two or more
/// steps, and points moved in both MPI runs (a no-op rebalancing would report none), reported
/// alike on stderr and in `summary.json` → `timing.mpi`, whose per-rank factorizations add up to
/// the run's.
#[test]
fn rebalanced_ranks_match_single_process_softening() {
    let dir = tmpdir("rebalance");
    let cfg = softening_main_job(&dir);
    let single = dir.join("single");
    let o = run(&cfg, &single, 0, &["--threads", "2"]);
    assert!(o.status.success(), "single run failed:\n{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(single.join("summary.json")).unwrap()).unwrap();
    assert!(summary["timing"].get("mpi").is_none(), "an in-process run has no MPI balance: {}", summary["timing"]);
    let eliminated = std::fs::read_to_string(single.join("eliminated.csv")).unwrap();
    let steps: std::collections::BTreeSet<&str> = eliminated.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert!(steps.len() >= 2, "eliminations at {steps:?}: the case does not localize progressively");
    for ranks in [2, 3] {
        let mpi = dir.join(format!("mpi{ranks}"));
        let o = run_env(&cfg, &mpi, ranks, &["--threads", "1"], &[("MULTIFRAC_REBALANCE_EVERY", "1")]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "mpirun -n {ranks} failed:\n{err}");
        let (n, worst) = compare_dirs(&single, &mpi, 1e-12);
        let (rebalances, moved) = balance_line(&err);
        assert!(rebalances > 0 && moved > 0, "-n {ranks}: no point moved ({rebalances} rebalances)");
        // summary.json → timing.mpi: the same moves, and the ranks' factorizations add up to
        // the run's count (each factorization happens on exactly one rank).
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(mpi.join("summary.json")).unwrap()).unwrap();
        let m = &summary["timing"]["mpi"];
        assert_eq!((m["ranks"].as_u64(), m["rebalances"].as_u64(), m["moved_points"].as_u64()), (Some(ranks as u64), Some(rebalances as u64), Some(moved as u64)), "{m}");
        let by_rank: u64 = m["rve_factorizations_by_rank"].as_array().unwrap().iter().map(|f| f.as_u64().unwrap()).sum();
        assert_eq!(Some(by_rank), summary["timing"]["rve_factorizations"].as_u64(), "{m}");
        eprintln!("-n {ranks}: {n} files compared, largest relative difference {worst:e}, {rebalances} rebalances moved {moved} points");
    }
}

/// Source: the MPI pool's contract (bad input ends every rank with rank 0's message). Setup:
/// `MULTIFRAC_REBALANCE_EVERY=often` under `mpirun -n 2`. Expected: exit code 2 and the
/// variable named on stderr, no hang.
#[test]
fn bad_rebalance_interval_is_refused() {
    let dir = tmpdir("badenv");
    let cfg = variant(&dir, &[("steps = 10", "steps = 1")]);
    let o = run_env(&cfg, &dir.join("out"), 2, &[], &[("MULTIFRAC_REBALANCE_EVERY", "often")]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("MULTIFRAC_REBALANCE_EVERY") && err.contains("often"), "{err}");
}
