//! The exit-code policy (`multifrac_cli::api::exit_code`), one case per class, each through the
//! API (the error's variant and its code) and through the binary (the process status).
//! Source: DESIGN.md §4 and README ("Exit codes"): 0 success, 2 bad input (the message names
//! the file, the line or key and what was expected), 1 a run that could not finish (results
//! kept). An output directory that cannot be created is bad input: the user named it, and it
//! is refused before anything runs.
use multifrac_cli::api::{exit_code, Error, Run, RunOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_multifrac"))
}

fn example(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples").join(rel)
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac-exit-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The process status of `multifrac ARGS`, and its stderr.
fn status(args: &[&str]) -> (Option<i32>, String) {
    let o = bin().args(args).output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn a_valid_config_checks_with_exit_code_0() {
    let config = example("fe2_vs_dns/fe2_small.toml");
    let (code, stderr) = status(&["check", config.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{stderr}");
}

#[test]
fn a_missing_config_file_is_exit_code_2_naming_it() {
    let missing = tmpdir("missing").join("no_such.toml");
    let err = Run::from_path(&missing).err().unwrap();
    assert!(matches!(err, Error::BadInput(_)), "{err:?}");
    assert_eq!(exit_code(&err), 2);
    let (code, stderr) = status(&["check", missing.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains(&format!("error: {}: cannot read", missing.display())), "{stderr}");
}

#[test]
fn a_misspelt_key_is_exit_code_2_naming_its_line() {
    let dir = tmpdir("key");
    let text = std::fs::read_to_string(example("fe2_vs_dns/fe2_small.toml")).unwrap().replace("coupling = \"nested\"", "couplin = \"nested\"");
    let line = text.lines().position(|l| l.starts_with("couplin ")).unwrap() + 1;
    let base = example("fe2_vs_dns").canonicalize().unwrap();
    let config = dir.join("run.toml");
    std::fs::write(
        &config,
        text.replace("file = \"mesh_grid_small.inp\"", &format!("file = \"{}\"", base.join("mesh_grid_small.inp").display()))
            .replace("file = \"rve_small.toml\"", &format!("file = \"{}\"", base.join("rve_small.toml").display())),
    )
    .unwrap();
    let err = Run::from_path(&config).err().unwrap();
    assert_eq!(exit_code(&err), 2, "{err}");
    let (code, stderr) = status(&["check", config.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains(&format!("{}:{line}: ", config.display())) && stderr.contains("couplin"), "{stderr}");
}

#[test]
fn an_output_directory_that_cannot_be_created_is_exit_code_2() {
    let dir = tmpdir("out");
    // A directory inside a regular file cannot be created, whoever runs the test (even root).
    let file = dir.join("a_file");
    std::fs::write(&file, "not a directory").unwrap();
    let out = file.join("results");
    let config = example("fe2_vs_dns/fe2_small.toml");
    let err = Run::from_path(&config).unwrap().execute(&RunOptions::new(&out), &mut |_| {}).unwrap_err();
    assert!(matches!(err, Error::BadInput(_)), "{err:?}");
    assert_eq!(exit_code(&err), 2);
    assert!(err.to_string().starts_with(&out.display().to_string()), "{err}");
    let (code, stderr) = status(&["run", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(!out.exists());
}

/// A run that cannot finish: the notched-beam example with one Newton iteration and one
/// cut-back per step (as `cli_structural`'s non-convergence test): its elastic steps converge
/// in one iteration, the first softening step cannot. Exit code 1, with the summary kept.
#[test]
fn a_run_that_does_not_converge_is_exit_code_1_with_its_results_kept() {
    let dir = tmpdir("nonconv");
    let src = example("notched_beam/beam.toml");
    let text = std::fs::read_to_string(&src).unwrap();
    assert!(text.contains("steps = 100") && text.contains("[output]"));
    let text = text.replace("steps = 100", "steps = 50").replace("[output]", "[solver]\nmax_iterations = 1\nmax_cutbacks = 1\n\n[output]");
    let out = dir.join("api");
    let err = Run::from_str(&text, src.parent().unwrap()).unwrap().execute(&RunOptions::new(&out), &mut |_| {}).unwrap_err();
    let Error::NotConverged { summary, .. } = &err else { panic!("expected NotConverged, got {err:?}") };
    assert_eq!(exit_code(&err), 1);
    assert!((1..50).contains(&summary.steps_completed), "{}", summary.steps_completed);
    assert!(out.join("summary.json").is_file());

    let config = dir.join("beam.toml");
    let mesh = src.parent().unwrap().canonicalize().unwrap().join("beam.inp");
    std::fs::write(&config, text.replace("file = \"beam.inp\"", &format!("file = \"{}\"", mesh.display()))).unwrap();
    let out = dir.join("bin");
    let (code, stderr) = status(&["run", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(out.join("summary.json").is_file());
}

/// The RVE pool: a linked RVE of the config that fails is the config's to fix (2), a failed MPI
/// rank is not (1). The errors are built directly: a virgin RVE that fails to solve cannot be
/// written as a config that passes validation (every law is checked before).
#[test]
fn pool_errors_map_by_their_cause() {
    use multifrac::solver::PoolError;
    let pool = |source: PoolError| Error::Pool { config: "c.toml".into(), source: Box::new(source) };
    assert_eq!(exit_code(&pool(PoolError::StateCount { saved: 3, linked: 4 })), 2);
    let rank: Box<dyn std::error::Error + Send + Sync> = "rank 1 died".into();
    assert_eq!(exit_code(&pool(PoolError::Distributed(rank))), 1);
    assert_eq!(pool(PoolError::StateCount { saved: 3, linked: 4 }).to_string(), "c.toml: 3 saved points for 4 linked points");
}

/// A path nobody can write to, whoever runs the test: a directory without write permission
/// for an ordinary user; for root (who writes through permissions) a file in /sys, which the
/// kernel refuses to create (EACCES).
fn read_only_file(dir: &Path) -> PathBuf {
    if unsafe { libc::geteuid() } == 0 {
        return PathBuf::from("/sys/multifrac-exit-code-test.inp");
    }
    use std::os::unix::fs::PermissionsExt;
    let ro = dir.join("read_only");
    std::fs::create_dir_all(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    ro.join("x.inp")
}

/// Source: README, "Exit codes": a path the user gave that cannot be used is bad input (2),
/// before or at the write; output that could not be written for another reason (a full
/// device) is 1. Issue 34 found exit 1 for `convert` to /nonexistent/x and for `--out` a
/// directory or read-only. Setup: one table of commands with an unusable output path, each
/// run through the binary. Expected: the code of each row, the path named on stderr, no panic,
/// and no output file left behind.
#[test]
fn every_unusable_output_path_has_the_readme_exit_code() {
    let dir = tmpdir("paths");
    let mesh = dir.join("square.inp");
    std::fs::write(&mesh, "*Node\n1, 0, 0\n2, 1, 0\n3, 1, 1\n*Element, type=CPE3, elset=All\n1, 1, 2, 3\n").unwrap();
    let drive = dir.join("drive.toml");
    std::fs::write(&drive, "dt = 0.5\n[material]\nmodel = \"elastic\"\nE = 100.0\nnu = 0.25\n[history]\ntime = [0.0, 1.0]\neps_xx = [0.0, 0.01]\n").unwrap();
    let a_file = dir.join("a_file");
    std::fs::write(&a_file, "not a directory").unwrap();
    let read_only = read_only_file(&dir);
    let config = example("fe2_vs_dns/fe2_small.toml");
    let (m, d, c) = (mesh.to_str().unwrap(), drive.to_str().unwrap(), config.to_str().unwrap());
    let dir_s = dir.to_str().unwrap().to_string();
    let ro = read_only.to_str().unwrap().to_string();
    let under_file = a_file.join("results");
    let rows: Vec<(&str, Vec<String>, i32, String)> = vec![
        ("convert to a missing directory", vec!["convert".into(), m.into(), "/nonexistent/x.inp".into()], 2, "/nonexistent".into()),
        ("convert to a directory", vec!["convert".into(), m.into(), dir_s.clone()], 2, "is a directory".into()),
        ("convert to a read-only place", vec!["convert".into(), m.into(), ro.clone()], 2, ro.clone()),
        ("convert to no mesh format", vec!["convert".into(), m.into(), dir.join("x.txt").to_str().unwrap().into()], 2, "unsupported mesh format".into()),
        (
            "tile --out a missing directory",
            vec!["tile".into(), m.into(), "--nx".into(), "1".into(), "--ny".into(), "1".into(), "--out".into(), "/nonexistent/b.inp".into()],
            2,
            "/nonexistent".into(),
        ),
        ("tile --out a directory", vec!["tile".into(), m.into(), "--nx".into(), "1".into(), "--ny".into(), "1".into(), "--out".into(), dir_s.clone()], 2, "is a directory".into()),
        ("drive --out a directory", vec!["drive".into(), d.into(), "--out".into(), dir_s.clone()], 2, "is a directory".into()),
        ("drive --out a missing directory", vec!["drive".into(), d.into(), "--out".into(), "/nonexistent/d.csv".into()], 2, "/nonexistent".into()),
        ("drive --out read-only", vec!["drive".into(), d.into(), "--out".into(), ro.clone()], 2, ro.clone()),
        (
            "run --out under a file",
            vec!["run".into(), c.into(), "--out".into(), under_file.to_str().unwrap().into(), "--no-plots".into()],
            2,
            "cannot create the results directory".into(),
        ),
        ("run --out a file", vec!["run".into(), c.into(), "--out".into(), a_file.to_str().unwrap().into(), "--no-plots".into()], 2, "expected a writable directory".into()),
        ("plot of a missing directory", vec!["plot".into(), "/nonexistent/results".into()], 2, "not a results directory".into()),
        ("check of a missing config", vec!["check".into(), "/nonexistent/c.toml".into()], 2, "cannot read".into()),
    ];
    for (name, args, code, needle) in rows {
        let o = bin().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{name}: {err}");
        assert!(err.contains(&needle) && !err.contains("panicked"), "{name}: {needle:?} missing from {err}");
    }
    assert!(!read_only.exists() && !dir.join("x.txt").exists(), "no output left behind");
}

/// The policy over I/O error kinds, for the failures a test cannot provoke as root: a path
/// that may not be written is 2, a disk that fills is 1; a closed pipe is the binary's quiet
/// exit 0, a full standard output 1.
#[test]
fn io_errors_map_by_what_the_user_can_fix() {
    use std::io::{Error as IoError, ErrorKind};
    let io = |kind: ErrorKind| Error::Io { path: "x".into(), source: IoError::from(kind) };
    assert_eq!(exit_code(&io(ErrorKind::PermissionDenied)), 2);
    assert_eq!(exit_code(&io(ErrorKind::ReadOnlyFilesystem)), 2);
    assert_eq!(exit_code(&io(ErrorKind::NotFound)), 2);
    assert_eq!(exit_code(&io(ErrorKind::StorageFull)), 1);
    let mesh = Error::Mesh(multifrac::mesh::MeshError::Io { path: "x.inp".into(), source: IoError::from(ErrorKind::IsADirectory) });
    assert_eq!(exit_code(&mesh), 2);
    assert!(Error::Output(IoError::from(ErrorKind::BrokenPipe)).is_closed_pipe());
    let full = Error::Output(IoError::from(ErrorKind::StorageFull));
    assert!(!full.is_closed_pipe());
    assert_eq!(exit_code(&full), 1);
}
