//! Faults and bad input, second round (issue 34): output that cannot be written, a results
//! directory two runs want, values out of range, types and choices at their own line, damaged
//! checkpoints, overflow, element types against the plane. Every input is generated here.
//! Source of the expectations: README, "Exit codes" (0 success, 2 bad input naming file, line
//! or key and what was expected, 1 a command that could not finish) and the issue's list.
mod common;
use common::{bin, tmpdir};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// Two CST triangles on a 10 × 10 square; `kind` is the Abaqus element type.
fn square_inp(kind: &str) -> String {
    format!(
        "*Node\n1, 0, 0\n2, 10, 0\n3, 10, 10\n4, 0, 10\n*Element, type={kind}, elset=Square\n1, 1, 2, 3\n2, 1, 3, 4\n\
         *Nset, nset=Left\n1, 4\n*Nset, nset=Right\n2, 3\n*Nset, nset=Pin\n1\n"
    )
}

/// The text of a single-scale run on the square (`square.inp` beside it), in tension; `extra`
/// is appended.
fn run_text(steps: usize, extra: &str) -> String {
    format!(
        "[analysis]\nkind = \"single\"\nplane = \"strain\"\ntime = 1.0\nsteps = {steps}\n[mesh]\nfile = \"square.inp\"\n\
         [materials.m]\nmodel = \"elastic\"\nE = 100.0\nnu = 0.25\n[assign]\nSquare = \"m\"\n\
         [[bc]]\nnset = \"Left\"\nux = 0.0\n[[bc]]\nnset = \"Pin\"\nuy = 0.0\n[[bc]]\nnset = \"Right\"\nux = 0.1\n{extra}"
    )
}

/// Writes `square.inp` (CPE3) and `name` with `text` into `dir`.
fn write_run(dir: &Path, name: &str, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("square.inp"), square_inp("CPE3")).unwrap();
    let cfg = dir.join(name);
    std::fs::write(&cfg, text).unwrap();
    cfg
}

/// An elastic RVE file on the square.
fn write_rve(dir: &Path) -> PathBuf {
    std::fs::write(dir.join("square.inp"), square_inp("CPE3")).unwrap();
    let rve = dir.join("rve.toml");
    std::fs::write(&rve, "mesh = \"square.inp\"\n[materials.m]\nmodel = \"elastic\"\nE = 100.0\nnu = 0.25\n[assign]\nSquare = \"m\"\n").unwrap();
    rve
}

/// A drive config of an elastic point through 2000 steps (a CSV of about 200 kB: more than a
/// pipe holds).
fn write_drive(dir: &Path) -> PathBuf {
    let cfg = dir.join("drive.toml");
    std::fs::write(&cfg, "dt = 0.0005\n[material]\nmodel = \"elastic\"\nE = 100.0\nnu = 0.25\n[history]\ntime = [0.0, 1.0]\neps_xx = [0.0, 0.01]\n").unwrap();
    cfg
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `multifrac ARGS` with standard output on `/dev/full`.
fn to_dev_full(args: &[&str]) -> Output {
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    bin().args(args).stdout(full).output().unwrap()
}

/// Case 1: `drive … > /dev/full` and `drive … | head -1`. Before: a panic, exit 101. Expected:
/// the full device is exit 1 with "cannot write to standard output"; a pipe whose reader has
/// gone (its read end closed before anything is written, so the write must fail) ends quietly
/// with exit 0 and no panic.
#[test]
fn drive_to_a_full_device_fails_and_to_a_closed_pipe_ends_quietly() {
    let dir = tmpdir("faults-drive");
    let cfg = write_drive(&dir);
    let o = to_dev_full(&["drive", cfg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot write to standard output") && !stderr(&o).contains("panicked"), "{}", stderr(&o));

    let mut child = bin().args(["drive", cfg.to_str().unwrap()]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).is_empty(), "a closed pipe is not reported: {}", stderr(&o));

    // Through a real `head -1`: the first line arrives, and the command ends without a panic.
    let shell = format!("'{}' drive '{}' | head -1; echo \"status=${{PIPESTATUS[0]}}\"", env!("CARGO_BIN_EXE_multifrac"), cfg.display());
    let o = Command::new("bash").args(["-c", &shell]).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.starts_with("time,eps_xx") && out.contains("status=0"), "{out} {}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}

/// Case 2: `homogenize`, `bifurcation`, `check` with standard output on a full device. Before:
/// "cannot write to standard output" with exit 0. Expected: exit 1 with that message.
#[test]
fn homogenize_bifurcation_and_check_fail_on_a_full_device() {
    let dir = tmpdir("faults-full");
    let rve = write_rve(&dir);
    let tangent = dir.join("c.json");
    std::fs::write(&tangent, r#"{"C": [[100, 25, 0], [25, 100, 0], [0, 0, 37.5]]}"#).unwrap();
    let cfg = write_run(&dir.join("run"), "run.toml", &run_text(2, ""));
    for args in [["homogenize", rve.to_str().unwrap()], ["bifurcation", tangent.to_str().unwrap()], ["check", cfg.to_str().unwrap()]] {
        let o = to_dev_full(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("cannot write to standard output"), "{args:?}: {}", stderr(&o));
    }
    // The same commands to a real file succeed (the failure is the device's).
    let o = bin().args(["bifurcation", tangent.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("det_min"), "{}", stderr(&o));
}

/// Case 3: a run whose disk fills. Setup: 5000-step runs with their files limited to 20 000
/// bytes each (RLIMIT_FSIZE, with SIGXFSZ ignored so that the write fails with EFBIG as a
/// full disk fails with ENOSPC). (a) In tension, load_displacement.csv (about 60 bytes a row,
/// the first file written at a step's end) reaches the limit after a few hundred steps, in the
/// middle of a row. (b) Unloaded, with time = step number: solver_steps.csv (a 93-byte header,
/// 15–17 bytes a row; the last file written) reaches it first, after load_displacement.csv
/// already took that step's row. Before: files ending mid-row, a half written step, no
/// summary.json. Expected in both: exit 1 naming the file; every CSV ends with a complete
/// line; load_displacement.csv and solver_steps.csv end at the same step (a step is in every
/// file or in none); global.pvd lists exactly the VTU files on disk (with a VTU every step: up
/// to that step); summary.json says "failed", with the error and that step.
#[test]
fn a_run_whose_disk_fills_keeps_whole_rows_and_steps_and_says_so() {
    let tension = run_text(5000, "[output]\nvtk_every = 1000000\n");
    let unloaded = tension.replace("time = 1.0", "time = 5000.0").replace("ux = 0.1", "ux = 0.0");
    // (c) A VTU every step: global.pvd (about 75 bytes an entry) reaches the limit first, at the
    // step's end after its CSV rows and its VTU file were written.
    let frames = tension.replace("vtk_every = 1000000", "vtk_every = 1");
    for (name, text, full) in [("tension", tension, "load_displacement.csv"), ("unloaded", unloaded, "solver_steps.csv"), ("frames", frames, "global.pvd")] {
        let dir = tmpdir(&format!("faults-disk-{name}"));
        let cfg = write_run(&dir, "run.toml", &text);
        let out = dir.join("out");
        let o = file_size_limited(bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]), 20_000).output().unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(full) && !err.contains("panicked"), "{name}: {err}");
        let last_step = |file: &str| -> usize {
            let text = std::fs::read_to_string(out.join(file)).unwrap();
            assert!(text.ends_with('\n'), "{name}: {file} ends mid-row: {:?}", &text[text.len().saturating_sub(60)..]);
            for line in text.lines().skip(1) {
                assert_eq!(line.split(',').count(), text.lines().next().unwrap().split(',').count(), "{name}: {file}: partial row {line:?}");
            }
            text.lines().last().unwrap().split(',').next().unwrap().parse().unwrap()
        };
        let steps = last_step("load_displacement.csv");
        assert!((100..5000).contains(&steps), "{name}: the limit is reached mid-run: {steps}");
        assert_eq!(last_step("solver_steps.csv"), steps, "{name}: a step is in every file or in none");
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["status"], "failed", "{name}: {summary}");
        assert_eq!(summary["steps_completed"], steps, "{name}: {summary}");
        assert!(summary["error"].as_str().unwrap().contains(full), "{name}: {summary}");
        // Every VTU file is listed in global.pvd, up to the last complete step, and no other.
        let pvd = std::fs::read_to_string(out.join("global.pvd")).unwrap();
        let listed: Vec<String> = pvd.lines().filter_map(|l| l.split("file=\"").nth(1)).map(|f| f.trim_end_matches("\"/>").to_string()).collect();
        let mut on_disk: Vec<String> = std::fs::read_dir(out.join("vtk")).unwrap().map(|e| format!("vtk/{}", e.unwrap().file_name().to_string_lossy())).collect();
        on_disk.sort();
        assert_eq!(listed, on_disk, "{name}: VTU files and global.pvd");
        if name == "frames" {
            assert_eq!(listed.last().unwrap(), &format!("vtk/global_{steps:05}.vtu"), "{name}");
        }
    }
}

/// `cmd` with every file it writes limited to `bytes` (a write past it fails with EFBIG).
fn file_size_limited(cmd: &mut Command, bytes: u64) -> &mut Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: only async-signal-safe calls (signal, setrlimit) between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let limit = libc::rlimit { rlim_cur: bytes, rlim_max: bytes };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        })
    }
}

/// Case 3 (start): summary.json says "running" while a run is under way. Setup: a long run
/// (200 000 steps, no VTU after step 0) in the background. Expected: summary.json appears with
/// status "running" and the run's pid before the run ends.
#[test]
fn summary_says_running_while_the_run_is_under_way() {
    let dir = tmpdir("faults-running");
    let cfg = write_run(&dir, "run.toml", &run_text(200_000, "[output]\nvtk_every = 1000000\n"));
    let out = dir.join("out");
    let mut a = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).stderr(Stdio::null()).spawn().unwrap();
    let summary = wait_for(|| {
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).ok()?).ok()?;
        Some(s)
    });
    let still_running = a.try_wait().unwrap().is_none();
    a.kill().unwrap();
    a.wait().unwrap();
    assert!(still_running, "the run ended before the check");
    assert_eq!(summary["status"], "running", "{summary}");
    assert_eq!(summary["pid"], a.id(), "{summary}");
}

/// Polls `f` every 20 ms for up to 60 s.
fn wait_for<T>(mut f: impl FnMut() -> Option<T>) -> T {
    let start = std::time::Instant::now();
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(start.elapsed().as_secs() < 60, "timed out");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Case 4: run A into DIR, then run B with --force into DIR while A runs. Before: both exit 0,
/// A's results gone. Expected: B is refused with exit 2 naming A's process id and saying that
/// --force does not stop it; A goes on (it is killed here). Then, with a lock this test holds
/// itself (as another process's would be), a run is refused the same way and writes nothing;
/// once released, the run goes ahead.
#[test]
fn a_second_run_into_a_locked_directory_is_refused_even_with_force() {
    use fs2::FileExt;
    let dir = tmpdir("faults-lock");
    let a_cfg = write_run(&dir.join("a"), "a.toml", &run_text(200_000, "[output]\nvtk_every = 1000000\n"));
    let b_cfg = write_run(&dir.join("b"), "b.toml", &run_text(3, ""));
    let out = dir.join("out");
    let out_arg = out.to_str().unwrap();
    let mut a = bin().args(["run", a_cfg.to_str().unwrap(), "--out", out_arg, "--no-plots"]).stderr(Stdio::null()).spawn().unwrap();
    let pid = a.id().to_string();
    wait_for(|| std::fs::read_to_string(out.join(".multifrac.lock")).ok().filter(|s| *s == pid));
    let o = bin().args(["run", b_cfg.to_str().unwrap(), "--out", out_arg, "--no-plots", "--force"]).output().unwrap();
    let a_alive = a.try_wait().unwrap().is_none();
    a.kill().unwrap();
    a.wait().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains(&format!("process {pid}")) && stderr(&o).contains("--force does not"), "{}", stderr(&o));
    assert!(a_alive, "run A must still be running when B is refused");

    let locked = tmpdir("faults-lock-held");
    let lock = std::fs::OpenOptions::new().read(true).write(true).create(true).truncate(true).open(locked.join(".multifrac.lock")).unwrap();
    lock.try_lock_exclusive().unwrap();
    std::fs::write(locked.join(".multifrac.lock"), "424242").unwrap();
    let run = || bin().args(["run", b_cfg.to_str().unwrap(), "--out", locked.to_str().unwrap(), "--no-plots", "--force"]).output().unwrap();
    let o = run();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("process 424242"), "{}", stderr(&o));
    assert!(!locked.join("summary.json").exists() && !locked.join("load_displacement.csv").exists(), "a refused run writes nothing");
    fs2::FileExt::unlock(&lock).unwrap();
    drop(lock);
    let o = run();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(locked.join("summary.json")).unwrap().contains("\"completed\""));
}

/// The line of the first line of `text` that starts with `prefix`.
fn line_of(text: &str, prefix: &str) -> usize {
    text.lines().position(|l| l.starts_with(prefix)).unwrap_or_else(|| panic!("no line {prefix:?}")) + 1
}

/// `multifrac check` of the run text `text`: exit 2, and the message holds `file:LINE`, the key,
/// and every part of `parts`; LINE is that of the line starting with `at`.
fn refused_at(name: &str, text: &str, at: &str, key: &str, parts: &[&str]) {
    let dir = tmpdir(&format!("faults-{name}"));
    let cfg = write_run(&dir, "run.toml", text);
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{name}: {err}");
    let line = line_of(text, at);
    assert!(err.contains(&format!("run.toml:{line}: `{key}`")), "{name}: expected line {line} and key {key}: {err}");
    for p in parts {
        assert!(err.contains(p), "{name}: {p:?} missing from {err}");
    }
    assert!(!err.contains("untagged") && !err.contains("did not match any variant"), "{name}: serde's text reached the user: {err}");
}

/// Case 5 and the caps of case 6/7: keys with a range are refused at their line. Before:
/// tolerance = 5.0 eliminated every element at step 1 and reported "completed";
/// stop_after_simultaneous = 0, max_cutbacks = 1000 and steps = 10¹² were accepted.
#[test]
fn values_out_of_range_are_refused_at_their_key() {
    let cases: &[(&str, &str, &str, &str, &[&str])] = &[
        ("tol-high", "[localization]\ntolerance = 5.0\n", "tolerance", "localization.tolerance", &["5", "(0, 1]"]),
        ("tol-above-1", "[localization]\ntolerance = 1.000001\n", "tolerance", "localization.tolerance", &["1.000001", "(0, 1]"]),
        ("tol-neg", "[localization]\ntolerance = -0.1\n", "tolerance", "localization.tolerance", &["-0.1", "(0, 1]"]),
        ("tol-zero", "[localization]\ntolerance = 0.0\n", "tolerance", "localization.tolerance", &["(0, 1]"]),
        ("simultaneous", "[elimination]\nstop_after_simultaneous = 0\n", "stop_after", "elimination.stop_after_simultaneous", &["at least 1"]),
        ("cutbacks", "[solver]\nmax_cutbacks = 1000\n", "max_cutbacks", "solver.max_cutbacks", &["1000", "at most 30"]),
        ("rve-cutbacks", "[solver]\nrve_max_cutbacks = 31\n", "rve_max_cutbacks", "solver.rve_max_cutbacks", &["at most 30"]),
        ("nan", "[solver]\nresidual_tol = nan\n", "residual_tol", "solver.residual_tol", &["finite"]),
    ];
    for (name, extra, at, key, parts) in cases {
        refused_at(name, &run_text(5, extra), at, key, parts);
    }
    refused_at("steps", &run_text(5, "").replace("steps = 5", "steps = 1000000000000"), "steps", "analysis.steps", &["at most 1000000"]);
    // The largest accepted values pass.
    let dir = tmpdir("faults-caps-ok");
    let cfg = write_run(
        &dir,
        "run.toml",
        &run_text(1_000_000, "[solver]\nmax_cutbacks = 30\n[localization]\ntolerance = 1.0\n[elimination]\nstop_after_simultaneous = 1\n[output]\nvtk_every = 1000\n"),
    );
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Case 6: `E = 1e300`, finite but beyond what the solver can square. Before: `check` passed
/// and the run failed with exit 1 "non-finite values in the residual", naming no key.
/// Expected: `check` and `run` refuse it with exit 2 naming `materials.m.E` and its line, before
/// any step; so is an RVE file's `E_inf = 1e300` under `homogenize`.
#[test]
fn a_modulus_that_overflows_is_refused_naming_the_material_and_key() {
    let text = run_text(5, "").replace("E = 100.0", "E = 1e300");
    refused_at("overflow", &text, "E = ", "materials.m.E", &["1e300", "at most 1e60"]);
    let dir = tmpdir("faults-overflow-run");
    let cfg = write_run(&dir, "run.toml", &text);
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("`materials.m.E`"), "{}", stderr(&o));
    let rve = write_rve(&dir);
    std::fs::write(&rve, "mesh = \"square.inp\"\n[materials.m]\nmodel = \"viscoelastic\"\nE_inf = 1e300\nnu = 0.25\n[assign]\nSquare = \"m\"\n").unwrap();
    let o = bin().args(["homogenize", rve.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("rve.toml:4: `materials.m.E_inf`"), "{}", stderr(&o));
    // A finite modulus under a prescribed displacement that overflows the residual as surely.
    let text = run_text(5, "").replace("ux = 0.1", "ux = 1e200");
    refused_at("overflow-bc", &text, "ux = 1e200", "bc.2.ux", &["1e200", "at most 1e60"]);
}

/// Case 8 (generators): a particle count no mesh can hold. Before: `mesh` with count = 10⁹ ran
/// on without end (killed after 20 s). Expected: exit 2 at once at `geometry.count` with the
/// limit and the flag that raises it; `--max-nodes` lowers the particle and triangle limits.
#[test]
fn a_generator_beyond_its_particle_limit_is_refused_before_any_work() {
    let dir = tmpdir("faults-generate");
    let prep = dir.join("g.toml");
    std::fs::write(&prep, "[geometry]\nkind = \"generate\"\nwidth = 1.0\ncount = 1000000000\ntarget_fraction = 0.1\nshape = \"circle\"\nseed = 1\n[mesh]\nmax_size = 0.2\n")
        .unwrap();
    let started = std::time::Instant::now();
    let o = limited(bin().args(["mesh", prep.to_str().unwrap(), "--out", dir.join("g.inp").to_str().unwrap()])).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("g.toml:4: `geometry.count`") && stderr(&o).contains("at most 100000") && stderr(&o).contains("--max-nodes"), "{}", stderr(&o));
    assert!(started.elapsed().as_secs() < 10);
    // `--max-nodes` sets the limit: 100 nodes → 200 triangles → 4 particles; and a mesh size
    // that needs more triangles than 2 × 1000.
    std::fs::write(&prep, "[geometry]\nkind = \"generate\"\nwidth = 1.0\ncount = 10\ntarget_fraction = 0.1\nshape = \"circle\"\nseed = 1\n[mesh]\nmax_size = 0.2\n").unwrap();
    let out = dir.join("g.inp");
    let o = bin().args(["mesh", prep.to_str().unwrap(), "--out", out.to_str().unwrap(), "--max-nodes", "100"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("at most 4 particles") && stderr(&o).contains("of --max-nodes"), "{}", stderr(&o));
    std::fs::write(&prep, std::fs::read_to_string(&prep).unwrap().replace("count = 10", "count = 2").replace("max_size = 0.2", "max_size = 0.02")).unwrap();
    let o = bin().args(["mesh", prep.to_str().unwrap(), "--out", out.to_str().unwrap(), "--max-nodes", "1000"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("`mesh.max_size`") && stderr(&o).contains("expected at most 2e3"), "{}", stderr(&o));
    assert!(!out.exists());
}

/// `cmd` with its address space limited to 4 GB, so that a regression that allocates without
/// bound fails quickly instead of exhausting the machine.
fn limited(cmd: &mut Command) -> &mut Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: only setrlimit (async-signal-safe) between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let limit = libc::rlimit { rlim_cur: 4 << 30, rlim_max: 4 << 30 };
            if libc::setrlimit(libc::RLIMIT_AS, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        })
    }
}

/// Case 7: `steps` that would write a VTU per step by the hundred thousand. Expected: `check`
/// passes (exit 0) and warns, naming the count and the limit; with vtk_every = 100 it does not.
#[test]
fn check_warns_about_a_run_that_writes_too_many_files() {
    let dir = tmpdir("faults-files");
    let cfg = write_run(&dir, "run.toml", &run_text(200_000, ""));
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning") && stderr(&o).contains("200002 VTU files") && stderr(&o).contains("10000"), "{}", stderr(&o));
    let cfg = write_run(&dir, "run.toml", &run_text(200_000, "[output]\nvtk_every = 100\n"));
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success() && !stderr(&o).contains("warning"), "{}", stderr(&o));
}

/// Case 8: `tile cell.inp --nx 100000 --ny 100000`. Before: allocated until the kernel killed it
/// at 24 GB. Expected: exit 2 at once (well under a second of work), naming the estimate and
/// `--max-nodes`; with `--max-nodes` below a small tiling's size it is refused too.
#[test]
fn a_tiling_beyond_the_size_limit_is_refused_before_any_work() {
    let dir = tmpdir("faults-tile");
    let cell = dir.join("cell.inp");
    std::fs::write(&cell, square_inp("CPE3")).unwrap();
    let out = dir.join("block.inp");
    let started = std::time::Instant::now();
    let o = limited(bin().args(["tile", cell.to_str().unwrap(), "--nx", "100000", "--ny", "100000", "--out", out.to_str().unwrap()])).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("40000000000 nodes") && stderr(&o).contains("--max-nodes"), "{}", stderr(&o));
    assert!(started.elapsed().as_secs() < 10 && !out.exists());
    let o = bin().args(["tile", cell.to_str().unwrap(), "--nx", "3", "--ny", "3", "--out", out.to_str().unwrap(), "--max-nodes", "35"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("36 nodes") && stderr(&o).contains("more than 35"), "{}", stderr(&o));
}

/// Cases 9 and 10: wrong types, array lengths and choices at the key's own line. Before: the
/// error was at the `[materials.m]` header without the key, or serde's "data did not match any
/// variant of untagged enum RawAssign".
#[test]
fn types_lengths_and_choices_are_reported_at_the_keys_line() {
    let base = run_text(5, "");
    refused_at("string", &base.replace("E = 100.0", "E = \"1000\""), "E = ", "materials.m.E", &["the string \"1000\"", "expected a number"]);
    let cohesive = |law: &str| base.replace("model = \"elastic\"\nE = 100.0\nnu = 0.25\n", law);
    refused_at(
        "sigma_f",
        &cohesive("model = \"allen_searcy\"\ndelta_n = 1.0\ndelta_t = 1.0\nsigma_f = [0.0]\nE_inf = 100.0\nA = 1.0\nm = 0.2\n"),
        "sigma_f",
        "materials.m.sigma_f",
        &["an array of 1 item", "2 numbers"],
    );
    refused_at(
        "prony",
        &cohesive("model = \"viscoelastic\"\nE_inf = 100.0\nnu = 0.2\nprony = [[5000, 1, 3]]\n"),
        "prony",
        "materials.m.prony",
        &["entry 1 is an array of 3 items", "[E_i, rho_i]"],
    );
    refused_at("model", &base.replace("model = \"elastic\"", "model = \"elastik\""), "model = ", "materials.m.model", &["\"elastik\"", "\"elastic\""]);
    refused_at("matrix", &cohesive("model = \"anisotropic_elastic\"\nC = [[1, 0, 0], [0, 1, 0]]\n"), "C = ", "materials.m.C", &["2 rows", "3 × 3"]);
    let linked = base.replace("Square = \"m\"", "Square = { rve = \"r\", hierarchical = \"yes\" }");
    refused_at("hierarchical", &linked, "Square = ", "assign.Square.hierarchical", &["the string \"yes\"", "true", "false"]);
    refused_at("assign-number", &base.replace("Square = \"m\"", "Square = 3"), "Square = ", "assign.Square", &["the integer 3", "material name"]);
    // An inline [rve.NAME] (before: "data did not match any variant of untagged enum RawRveRef").
    let fe2 = base.replace("kind = \"single\"", "kind = \"fe2\"").replace("Square = \"m\"", "Square = { rve = \"c\" }")
        + "[rve.c]\nmesh = \"square.inp\"\nthickness = 1.0\n[rve.c.materials.m]\nmodel = \"elastic\"\nE = 100.0\nnu = 0.25\n[rve.c.assign]\nSquare = \"m\"\n";
    refused_at("rve-thickness", &fe2.replace("thickness = 1.0", "thickness = \"x\""), "thickness = \"x\"", "rve.c.thickness", &["invalid type: string \"x\", expected f64"]);
    refused_at("rve-unknown", &fe2.replace("thickness = 1.0", "thicknes = 1.0"), "thicknes ", "rve.c.thicknes", &["unknown field `thicknes`", "`thickness`"]);
    refused_at(
        "rve-material",
        &fe2.replace("nu = 0.25\n[rve.c.assign]", "nu = [0.25]\n[rve.c.assign]"),
        "nu = [0.25]",
        "rve.c.materials.m.nu",
        &["an array of 1 item", "expected a number"],
    );
    let file_form = format!("{}[rve.c]\nfile = 3\n", &fe2[..fe2.find("[rve.c]").unwrap()]);
    refused_at("rve-file", &file_form, "file = 3", "rve.c.file", &["expected a string"]);
    let dir = tmpdir("faults-rve-inline-ok");
    let cfg = write_run(&dir, "run.toml", &fe2);
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "the inline RVE itself is valid: {}", stderr(&o));
}

/// Case 11: one Latin-1 byte (0xE9, "é") in a TOML comment and in an `.inp` heading. Before:
/// "stream did not contain valid UTF-8", no line. Expected: exit 2 naming the file, the line
/// and the byte offset.
#[test]
fn invalid_utf8_names_the_line_and_byte_offset() {
    let dir = tmpdir("faults-utf8");
    let text = run_text(5, "");
    let cfg = write_run(&dir, "run.toml", &text);
    let mut bytes = text.into_bytes();
    let comment = b"# caf\xe9\n";
    let at = bytes.iter().position(|&b| b == b'\n').unwrap() + 1;
    bytes.splice(at..at, comment.iter().copied());
    std::fs::write(&cfg, &bytes).unwrap();
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let offset = at + 5;
    assert!(stderr(&o).contains(&format!("run.toml:2: byte 0xe9 at byte offset {offset} (column 6)")), "{}", stderr(&o));

    let cfg = write_run(&dir, "run.toml", &run_text(5, ""));
    let mut inp = b"*Heading\n** r\xe9sum\xe9\n".to_vec();
    inp.extend(square_inp("CPE3").as_bytes());
    std::fs::write(dir.join("square.inp"), &inp).unwrap();
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("square.inp:2:") && stderr(&o).contains("byte offset 13") && stderr(&o).contains("UTF-8"), "{}", stderr(&o));
}

/// Case 12: a checkpoint with bytes overwritten in the middle, then `--resume`. Before:
/// accepted, then exit 1 "non-finite values". Expected: exit 2 naming checkpoint.bin and its
/// CRC-32; the undamaged checkpoint resumes (exit 0).
#[test]
fn a_damaged_checkpoint_is_refused_on_resume() {
    let dir = tmpdir("faults-checkpoint");
    let cfg = write_run(&dir, "run.toml", &run_text(6, "[checkpoint]\nevery_steps = 3\n"));
    let out = dir.join("out");
    let run = |extra: &[&str]| bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).args(extra).output().unwrap();
    assert!(run(&[]).status.success());
    let path = out.join("checkpoint.bin");
    let good = std::fs::read(&path).unwrap();
    let mut bad = good.clone();
    let mid = bad.len() / 2;
    bad[mid..mid + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    std::fs::write(&path, &bad).unwrap();
    let o = run(&["--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains(&path.display().to_string()) && stderr(&o).contains("CRC-32"), "{}", stderr(&o));
    std::fs::write(&path, &good).unwrap();
    let o = run(&["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Case 13: `bifurcation` of C = 1e200 · I. Before: exit 0 with det_min null. Expected: exit 2
/// saying det Q overflows; C = 1e20 · I (finite det Q) still passes.
#[test]
fn a_tangent_whose_products_overflow_is_bad_input() {
    let dir = tmpdir("faults-bifurcation");
    let c = dir.join("c.json");
    std::fs::write(&c, r#"{"C": [[1e200, 0, 0], [0, 1e200, 0], [0, 0, 1e200]]}"#).unwrap();
    let o = bin().args(["bifurcation", c.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("c.json") && stderr(&o).contains("overflows"), "{}", stderr(&o));
    std::fs::write(&c, r#"{"C": [[1e20, 0, 0], [0, 1e20, 0], [0, 0, 1e20]]}"#).unwrap();
    let o = bin().args(["bifurcation", c.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Case 14: `plot` of a directory without results. Before: exit 0, an empty report. Expected:
/// exit 2 naming the directory, no report.html.
#[test]
fn plot_of_a_directory_without_results_is_bad_input() {
    let dir = tmpdir("faults-plot");
    let o = bin().args(["plot", dir.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no results") && !dir.join("report.html").exists(), "{}", stderr(&o));
}

/// Case 15: an all-CPS3 mesh under plane = "strain" (and CPE3 under "stress"). Decision: a
/// warning naming both (config.rs, `load_mesh`: the config's plane is authoritative, and
/// meshers write CPS3 by default). Expected: exit 0 with the warning; a matching pair warns
/// nothing.
#[test]
fn a_mesh_of_the_other_plane_is_a_warning_naming_both() {
    let dir = tmpdir("faults-plane");
    let cfg = write_run(&dir, "run.toml", &run_text(2, ""));
    std::fs::write(dir.join("square.inp"), square_inp("CPS3")).unwrap();
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning") && stderr(&o).contains("CPS3") && stderr(&o).contains("plane = \"strain\""), "{}", stderr(&o));
    std::fs::write(&cfg, run_text(2, "").replace("plane = \"strain\"", "plane = \"stress\"")).unwrap();
    std::fs::write(dir.join("square.inp"), square_inp("CPE3")).unwrap();
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success() && stderr(&o).contains("CPE3") && stderr(&o).contains("plane = \"stress\""), "{}", stderr(&o));
    std::fs::write(dir.join("square.inp"), square_inp("CPS3")).unwrap();
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success() && !stderr(&o).contains("warning"), "{}", stderr(&o));
}

/// Case 3 (readers): `compare` of a run under way or of one that ended on an error. Expected:
/// exit 2 saying so (before: "key `peak_load` missing"), naming the summary.
#[test]
fn compare_refuses_a_running_or_failed_run() {
    let dir = tmpdir("faults-compare");
    let done = write_run(&dir.join("done"), "run.toml", &run_text(3, ""));
    let finished = dir.join("finished");
    assert!(bin().args(["run", done.to_str().unwrap(), "--out", finished.to_str().unwrap(), "--no-plots"]).output().unwrap().status.success());
    for (name, summary, needle) in
        [("running", r#"{"status": "running", "pid": 4242}"#, "still under way"), ("failed", r#"{"status": "failed", "steps_completed": 2, "error": "disk full"}"#, "disk full")]
    {
        let other = dir.join(name);
        std::fs::create_dir_all(&other).unwrap();
        for f in ["load_displacement.csv", "config.toml"] {
            std::fs::copy(finished.join(f), other.join(f)).unwrap();
        }
        std::fs::write(other.join("summary.json"), summary).unwrap();
        let o = bin().args(["compare", finished.to_str().unwrap(), other.to_str().unwrap(), "--out", dir.join("cmp").to_str().unwrap()]).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(&format!("{name}/summary.json")) && stderr(&o).contains(needle), "{name}: {}", stderr(&o));
    }
}
