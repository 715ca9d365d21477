//! Replays the fuzz corpus through the mesh readers on the stable toolchain, with the property
//! the cargo-fuzz targets check (`fuzz/src/mesh_check.rs`, included from its source): so
//! `cargo test` catches a reader regression on every input the coverage-guided fuzzer kept, and
//! on every input that once broke a reader (`fuzz/regressions/`). No mutation, no time limit.
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};

#[path = "../../../fuzz/src/mesh_check.rs"]
mod mesh_check;
use mesh_check::{check, Format, Outcome};

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

/// Every file of `dir` (none when it does not exist: `fuzz/corpus/` is written by fuzz runs).
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir).map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect()).unwrap_or_default();
    paths.sort();
    paths
}

/// Checks each file; returns (accepted, rejected, failures).
fn replay(format: Format, paths: &[PathBuf]) -> (usize, usize, Vec<String>) {
    let (mut accepted, mut rejected, mut failures) = (0, 0, Vec::new());
    for path in paths {
        let input = std::fs::read(path).unwrap();
        match panic::catch_unwind(AssertUnwindSafe(|| check(format, &input))) {
            Ok(Ok(Outcome::Accepted)) => accepted += 1,
            Ok(Ok(Outcome::Rejected)) => rejected += 1,
            Ok(Err(why)) => failures.push(format!("{}: {why}", path.display())),
            Err(_) => failures.push(format!("{}: the reader panicked", path.display())),
        }
    }
    (accepted, rejected, failures)
}

// Source: the hand-written seeds in fuzz/seeds/{inp,msh,vtu} are valid meshes (written for the
// fuzzer, .msh/.vtu converted from the .inp seeds, plus the gmsh-written test mesh), so each is
// accepted; every other file is input a fuzz run kept (corpus) or that once broke a reader
// (regressions), for which the property of mesh_check.rs holds: no panic, a rejection starts
// with "fuzz.EXT:", an accepted mesh validates without warnings, has finite coordinates and
// positive areas and round-trips exactly. Exact checks, no tolerance.
#[test]
fn fuzz_corpus_and_regressions_keep_the_reader_property() {
    let default_hook = panic::take_hook();
    panic::set_hook(Box::new(|_| {}));
    let mut failures = Vec::new();
    for format in [Format::Inp, Format::Msh, Format::Vtu] {
        let ext = format.ext();
        let seeds = files(&fuzz_dir().join("seeds").join(ext));
        let (accepted, rejected, f) = replay(format, &seeds);
        failures.extend(f);
        if seeds.len() < 3 || accepted != seeds.len() {
            failures.push(format!("fuzz/seeds/{ext}: {accepted} of {} seeds accepted ({rejected} rejected); expected at least 3, all accepted", seeds.len()));
        }
        let target = format!("parse_{ext}");
        let mut others = files(&fuzz_dir().join("corpus").join(&target));
        others.extend(files(&fuzz_dir().join("regressions").join(&target)));
        failures.extend(replay(format, &others).2);
    }
    panic::set_hook(default_hook);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
