//! The results directory of a run: two runs never mix their files in one directory, and the
//! default directories of same-named configs in different folders do not collide.
mod common;
use common::{bin, tmpdir};
use std::path::{Path, PathBuf};

/// A single-scale elastic square in tension, `steps` steps, VTU every step, in `dir/name.toml`.
fn config(dir: &Path, name: &str, steps: usize) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(
        dir.join("square.inp"),
        "*Node\n1, 0, 0\n2, 10, 0\n3, 10, 10\n4, 0, 10\n*Element, type=CPE3, elset=Square\n1, 1, 2, 3\n2, 1, 3, 4\n\
         *Nset, nset=Left\n1, 4\n*Nset, nset=Right\n2, 3\n*Nset, nset=Pin\n1\n",
    )
    .unwrap();
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(
        &cfg,
        format!(
            "[analysis]\nkind = \"single\"\nplane = \"strain\"\ntime = 1.0\nsteps = {steps}\n[mesh]\nfile = \"square.inp\"\n\
             [materials.m]\nmodel = \"elastic\"\nE = 100.0\nnu = 0.25\n[assign]\nSquare = \"m\"\n\
             [[bc]]\nnset = \"Left\"\nux = 0.0\n[[bc]]\nnset = \"Pin\"\nuy = 0.0\n[[bc]]\nnset = \"Right\"\nux = 0.1\n[output]\nvtk_every = 1\n"
        ),
    )
    .unwrap();
    cfg
}

fn run(cwd: &Path, args: &[&str]) -> std::process::Output {
    bin().current_dir(cwd).arg("run").args(args).arg("--no-plots").output().unwrap()
}

/// Source: the CLI contract (README, "The command line"): a results directory holding another
/// run's files is refused with exit 2 unless `--force` clears them; a rerun of the same config
/// clears its own earlier results; files a run does not write are left alone.
/// Setup: config A (6 steps) into D, then config B (2 steps, same name elsewhere) into D, then
/// B with --force, then B again, with a user's note.txt in D throughout.
/// Expected: the refusal names D, says "another run" and "--force", and leaves A's results
/// (6 VTU steps + step 0); after --force only B's 3 VTU files and B's 2-step CSV remain; the
/// rerun keeps them at 3 and keeps note.txt. Exact counts, no tolerance.
#[test]
fn another_runs_results_are_refused_or_cleared_never_mixed() {
    let root = tmpdir("results-dir");
    let a = config(&root.join("a"), "square", 6);
    let b = config(&root.join("b"), "square", 2);
    let d = root.join("out");
    let d_arg = d.to_str().unwrap();
    let vtus = || std::fs::read_dir(d.join("vtk")).unwrap().filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().ends_with(".vtu")).count();
    let rows = || std::fs::read_to_string(d.join("load_displacement.csv")).unwrap().lines().count() - 1;
    assert!(run(&root, &[a.to_str().unwrap(), "--out", d_arg]).status.success());
    std::fs::write(d.join("note.txt"), "mine").unwrap();
    assert_eq!((vtus(), rows()), (7, 7));

    let o = run(&root, &[b.to_str().unwrap(), "--out", d_arg]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(d_arg) && err.contains("another run") && err.contains("--force"), "{err}");
    assert_eq!((vtus(), rows()), (7, 7), "a refused run must not touch the directory");

    assert!(run(&root, &[b.to_str().unwrap(), "--out", d_arg, "--force"]).status.success());
    assert_eq!((vtus(), rows()), (3, 3), "only the new run's files");
    assert!(run(&root, &[b.to_str().unwrap(), "--out", d_arg]).status.success(), "rerun of the same config");
    assert_eq!((vtus(), rows()), (3, 3));
    assert_eq!(std::fs::read_to_string(d.join("note.txt")).unwrap(), "mine");
    assert_eq!(run(&root, &[b.to_str().unwrap(), "--out", d_arg, "--force", "--resume"]).status.code(), Some(2));
}

/// Source: README, "The command line": the default results directory is
/// `results/<config's folder>/<config stem>/`. Setup: two configs both named square.toml in
/// folders a/ and b/, run from their common parent without --out. Expected: results/a/square
/// and results/b/square, each with its own run's step count.
#[test]
fn same_named_configs_in_different_folders_get_their_own_default_directory() {
    let root = tmpdir("results-default");
    config(&root.join("a"), "square", 3);
    config(&root.join("b"), "square", 2);
    assert!(run(&root, &["a/square.toml"]).status.success());
    assert!(run(&root, &["b/square.toml"]).status.success());
    for (folder, steps) in [("a", 3), ("b", 2)] {
        let csv = std::fs::read_to_string(root.join("results").join(folder).join("square/load_displacement.csv")).unwrap();
        assert_eq!(csv.lines().count() - 1, steps + 1, "{folder}");
    }
}
