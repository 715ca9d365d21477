//! Checkpoint/restart: a run killed with SIGKILL mid-way and resumed with `--resume` must end
//! with the same result files as an uninterrupted run (byte for byte; summary.json apart from
//! its wall time), and a checkpoint of other inputs must be refused.
mod common;
use common::{bin, tmpdir, write_linked_beam_and_damaging_rve};
use std::path::Path;
use std::time::{Duration, Instant};

/// Beam with four bottom mid-span elements linked to damaging Allen–Searcy RVEs (Table 5.2
/// materials), checkpoint every 2 steps.
fn case(dir: &Path, e_beam: f64) -> std::path::PathBuf {
    write_linked_beam_and_damaging_rve(dir);
    let cfg = dir.join("beam.toml");
    std::fs::write(
        &cfg,
        format!(
            "[analysis]\nkind = \"fe2\"\nplane = \"strain\"\ntime = 1.2\nsteps = 12\n[mesh]\nfile = \"beam.inp\"\n[materials.beam]\nmodel = \"elastic\"\nE = {e_beam}\nnu = 0.2\n\
             [assign]\nRest = \"beam\"\nLink = {{ rve = \"c\" }}\n[rve.c]\nfile = \"rve.toml\"\n\
             [[bc]]\nnset = \"Supports\"\nuy = 0.0\n[[bc]]\nnset = \"Pin\"\nux = 0.0\n[[bc]]\nnset = \"Load\"\nuy = -0.3\n\
             [output]\nvtk_every = 3\nwatch = [19]\n[checkpoint]\nevery_steps = 2\n"
        ),
    )
    .unwrap();
    cfg
}

fn run(cfg: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).args(extra).output().unwrap()
}

#[test]
fn killed_run_resumes_to_identical_outputs() {
    let dir = tmpdir("restart");
    let cfg = case(&dir, 5000.0);
    let reference = dir.join("reference");
    let o = run(&cfg, &reference, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // Start again and kill it with SIGKILL as soon as the first checkpoint exists.
    let killed = dir.join("killed");
    let mut child = bin().args(["run", cfg.to_str().unwrap(), "--out", killed.to_str().unwrap(), "--no-plots"]).spawn().unwrap();
    let start = Instant::now();
    while !killed.join("checkpoint.bin").exists() {
        assert!(start.elapsed() < Duration::from_secs(120), "no checkpoint written");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    let rows_at_kill = std::fs::read_to_string(killed.join("load_displacement.csv")).unwrap().lines().count();
    assert!(rows_at_kill < 14, "the run was not interrupted mid-way ({rows_at_kill} rows)");

    let o = run(&cfg, &killed, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["load_displacement.csv", "tangents.csv", "bifurcation.csv", "bifurcation_curves.csv", "eliminated.csv", "global.pvd", "vtk/global_00012.vtu", "vtk/rve_19_00012.vtu"]
    {
        let (a, b) = (std::fs::read(reference.join(f)).unwrap(), std::fs::read(killed.join(f)).unwrap());
        assert!(a == b, "{f} differs after restart");
    }
    let summary = |p: &Path| {
        let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p.join("summary.json")).unwrap()).unwrap();
        v.as_object_mut().unwrap().remove("wall_seconds");
        v.as_object_mut().unwrap().remove("timing");
        v
    };
    assert_eq!(summary(&reference), summary(&killed));
}

#[test]
fn checkpoint_of_other_inputs_is_refused() {
    let dir = tmpdir("restart-other");
    let cfg = case(&dir, 5000.0);
    let out = dir.join("out");
    assert!(run(&cfg, &out, &[]).status.success());
    let cfg = case(&dir, 6000.0);
    let o = run(&cfg, &out, &["--resume"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("checkpoint.bin") && err.contains("different configuration"), "{err}");
}
