//! Fuzz smoke test of the mesh readers, run by `cargo test`: a fixed-seed
//! mutation loop over the seed corpus with the same mutator as the `fuzz/` crate (included
//! from its source), so a reader regression that the long fuzz runs would find shows up here.
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use multifrac::io::{parse_inp, parse_msh, parse_vtu, write_msh, write_vtu, MeshFile};
use multifrac::mesh::MeshError;

#[allow(dead_code)]
#[path = "../../../fuzz/src/mutate.rs"]
mod mutate;
use mutate::{Mutator, Rng};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read_all(dir: &Path, ext: &str) -> Vec<Vec<u8>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == ext)).collect();
    paths.sort();
    paths.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

/// The small hand-written `.inp` seeds plus the repository's case-II mesh.
fn inp_seeds() -> Vec<Vec<u8>> {
    let mut s = read_all(&repo().join("fuzz/seeds"), "inp");
    s.push(std::fs::read(repo().join("examples/meshes/case2_input.inp")).unwrap());
    s
}

fn parsed_seeds() -> Vec<MeshFile> {
    read_all(&repo().join("fuzz/seeds"), "inp").iter().map(|t| parse_inp(std::str::from_utf8(t).unwrap(), "seed.inp").unwrap()).collect()
}

fn msh_seeds() -> Vec<Vec<u8>> {
    let mut s = read_all(&repo().join("crates/multifrac/tests/data"), "msh");
    for mf in parsed_seeds() {
        let mut buf = Vec::new();
        write_msh(&mf.mesh, &mut buf).unwrap();
        s.push(buf);
    }
    s
}

fn vtu_seeds() -> Vec<Vec<u8>> {
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_fuzz_smoke_seed.vtu");
    parsed_seeds()
        .iter()
        .map(|mf| {
            let all: Vec<usize> = (0..mf.mesh.num_cells()).collect();
            write_vtu(&path, &mf.mesh, &all, &[], &[]).unwrap();
            std::fs::read(&path).unwrap()
        })
        .collect()
}

const DICTIONARY: &[&str] = &[
    "*Node",
    "*Element, type=CPE3",
    "*Element, type=COH2D4",
    "*Nset, nset=N",
    "*Nset, nset=N, generate",
    "*Elset, elset=E",
    "*Elset, elset=E, generate",
    "$Nodes",
    "$EndNodes",
    "$Elements",
    "$EndElements",
    "$Entities",
    "$EndEntities",
    "$PhysicalNames",
    "$EndPhysicalNames",
    "</DataArray>",
    "<CellData>",
    "&amp;",
    "<!-- c -->",
];

type Parse = fn(&str, &str) -> Result<MeshFile, MeshError>;
/// Reader, extension, seeds, number of inputs, mutation seed.
type Run = (Parse, &'static str, Vec<Vec<u8>>, usize, u64);

/// Runs `count` mutated inputs through `parse`; returns the first failure (input and why).
fn fuzz(parse: Parse, ext: &str, seeds: Vec<Vec<u8>>, count: usize, seed: u64) -> Option<(String, String)> {
    let name = format!("fuzz.{ext}");
    let mutator = Mutator::new(seeds, DICTIONARY);
    let mut rng = Rng(seed);
    for _ in 0..count {
        let input = mutator.generate(&mut rng);
        let text = String::from_utf8_lossy(&input).into_owned();
        let result = panic::catch_unwind(AssertUnwindSafe(|| parse(&text, &name)));
        let why = match result {
            Err(_) => Some("panicked".to_string()),
            Ok(Err(e)) if !e.to_string().starts_with(&format!("{name}:")) => Some(format!("unlocated message: {e}")),
            Ok(Ok(mf)) => match mf.mesh.validate() {
                Ok(w) if w.is_empty() => None,
                other => Some(format!("accepted mesh fails validation: {other:?}")),
            },
            Ok(Err(_)) => None,
        };
        if let Some(why) = why {
            return Some((text, why));
        }
    }
    None
}

// Source: user input never panics (hardened readers). Setup: 15 000 mutated .inp, 20 000 .msh, 5000 .vtu
// inputs (fixed seeds, byte/line/token mutations of the seed corpus). Expected: no panic,
// every rejection starts with "fuzz.EXT:" (file, and line where known), and
// every accepted mesh validates without warnings. Exact checks, no tolerance.
#[test]
fn mutated_meshes_never_panic_and_errors_are_located() {
    let default_hook = panic::take_hook();
    panic::set_hook(Box::new(|_| {}));
    let runs: [Run; 3] = [(parse_inp, "inp", inp_seeds(), 15_000, 7), (parse_msh, "msh", msh_seeds(), 20_000, 8), (parse_vtu, "vtu", vtu_seeds(), 5000, 9)];
    let mut failures = Vec::new();
    for (parse, ext, seeds, count, seed) in runs {
        if let Some((input, why)) = fuzz(parse, ext, seeds, count, seed) {
            failures.push(format!("{ext}: {why}\n--- input ---\n{input}\n---"));
        }
    }
    panic::set_hook(default_hook);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
