//! Regression tests for CLI bugs found by `fuzz/` (`fuzz_toml`): the offending
//! config is fed to the built binary, which must exit with code 2 and a message naming the
//! config file, the line and the key.
use std::path::PathBuf;
use std::process::Command;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac-cli-regr-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

// Source: fuzz_toml (`mesh`), artifact "exit 1 without a location": `image = " "` in a
// generate PREP file was only tried after meshing, where the image writer failed with
// "image `./ `: The image format could not be determined" (exit 1, no config line).
// Setup: a one-particle generate config whose `image` (line 8) has no .png extension.
// Expected: exit 2 before any meshing, naming prep.toml:8, `geometry.image` and ".png".
#[test]
fn prep_image_without_png_extension_is_bad_input_at_its_line() {
    let dir = tmpdir("image-ext");
    let cfg = dir.join("prep.toml");
    let text = "[geometry]\nkind = \"generate\"\nwidth = 1.0\ncount = 1\ntarget_fraction = 0.1\nshape = \"circle\"\nseed = 1\nimage = \" \"\n[mesh]\nmax_size = 0.2\n";
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join("m.inp");
    let o = Command::new(env!("CARGO_BIN_EXE_multifrac")).args(["mesh", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for part in ["prep.toml:8", "`geometry.image`", ".png"] {
        assert!(err.contains(part), "message {err:?} lacks {part:?}");
    }
    assert!(!out.exists(), "nothing is meshed or written");
}

// Source: fuzz_toml (`mesh`), artifact "hang (subprocess over the time limit)": beam_4pb.toml
// with `max_size = 3.0000000000000004e-9` asked the structured grid for ~8e20 triangles; the
// child grew past 5 GB in the 10 s limit (it would have exhausted the memory). The same holds
// for the unstructured mesher (a `single` cell with a tiny max_size). Setup: both configs, with
// max_size on line 9. Expected: exit 2 before any meshing, naming prep.toml:9, `mesh.max_size`
// and the limit (a regression would try to mesh: a stuck test, no wall-clock limit needed).
#[test]
fn tiny_max_size_is_bad_input_not_memory_exhaustion() {
    let specimen = "[geometry]\nkind = \"specimen\"\nspecimen = \"four_point_bending\"\nw = 120.0\nh = 30.0\na = 10.0\nb = 40.0\n[mesh]\nmax_size = 3.0000000000000004e-9\n";
    let single = "[geometry]\nkind = \"single\"\nshape = \"circle\"\nwidth = 1.0\nfraction = 0.2\n\n\n[mesh]\nmax_size = 1e-6\n";
    for (name, text) in [("specimen", specimen), ("single", single)] {
        let dir = tmpdir(&format!("budget-{name}"));
        let cfg = dir.join("prep.toml");
        std::fs::write(&cfg, text).unwrap();
        let out = dir.join("m.inp");
        let o = Command::new(env!("CARGO_BIN_EXE_multifrac")).args(["mesh", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        for part in ["prep.toml:9", "`mesh.max_size`", "at most 5e6"] {
            assert!(err.contains(part), "{name}: message {err:?} lacks {part:?}");
        }
    }
}

// Source: fuzz_toml (`mesh`), artifact "exit 1 without a location": beam_3pb.toml with
// `band_width = 1e-17` gave an empty `Midline` set, which failed only when the mesh was written
// ("mesh: element set 'Midline' is empty", exit 1, no config line); a band as long as the beam
// left `Far` empty, with the same failure. Setup: both band widths (line 7). Expected: the thin
// band is bad input at prep.toml:7 `geometry.band_width`; the full-length band meshes, with
// every element in `Midline` and no `Far` set.
#[test]
fn specimen_band_without_elements_is_bad_input_and_full_band_meshes() {
    let text = |bw: &str| {
        format!("[geometry]\nkind = \"specimen\"\nspecimen = \"three_point_bending\"\nspan = 100.0\nheight = 25.0\noverhang = 5.0\nband_width = {bw}\n[mesh]\nmax_size = 12.5\n")
    };
    let dir = tmpdir("band");
    let cfg = dir.join("prep.toml");
    let out = dir.join("m.inp");
    let run = || Command::new(env!("CARGO_BIN_EXE_multifrac")).args(["mesh", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
    std::fs::write(&cfg, text("1e-17")).unwrap();
    let o = run();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for part in ["prep.toml:7", "`geometry.band_width`", "expected"] {
        assert!(err.contains(part), "message {err:?} lacks {part:?}");
    }
    std::fs::write(&cfg, text("110.0")).unwrap();
    let o = run();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mesh = multifrac::io::read_mesh(&out).unwrap().mesh;
    assert_eq!(mesh.element_set("Midline").unwrap().len(), mesh.num_cells());
    assert!(mesh.element_set("Far").is_none());
}

// Source: fuzz_toml (`homogenize`), artifact "exit 2 without a location": `mesh = ""` in an
// RVE file named the config's own directory, and the reader's "unsupported mesh format" message
// named that directory but not the config line. Setup: an RVE file whose `mesh` (line 1) is ""
// and one whose mesh is a .txt file. Expected: exit 2 naming rve.toml:1, `mesh` and the formats.
#[test]
fn rve_mesh_that_is_a_directory_or_unknown_format_is_located() {
    for (name, mesh) in [("dir", ""), ("txt", "notes.txt")] {
        let dir = tmpdir(&format!("rve-mesh-{name}"));
        std::fs::write(dir.join("notes.txt"), "not a mesh").unwrap();
        let cfg = dir.join("rve.toml");
        std::fs::write(&cfg, format!("mesh = \"{mesh}\"\n[materials.m]\nmodel = \"elastic\"\nE = 1.0\nnu = 0.2\n[assign]\nAll = \"m\"\n")).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_multifrac")).args(["homogenize", cfg.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        for part in ["rve.toml:1", "`mesh`", ".inp, .msh or .vtu"] {
            assert!(err.contains(part), "{name}: message {err:?} lacks {part:?}");
        }
    }
}

// Source: found while using `multifrac homogenize RVE.toml | head` (println! panics with
// "failed printing to stdout: Broken pipe" once the reader has gone).
// Setup: homogenize the main job's RVE with stdout a pipe whose read end is closed before the
// JSON is written (the RVE solve takes longer than closing the pipe).
// Expected: the process ends normally (exit 0, as `head` users expect), no panic message.
#[test]
fn closed_stdout_pipe_is_not_a_panic() {
    use std::process::Stdio;
    let rve = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/beam_fe2/rve_circle.toml");
    let mut child = Command::new(env!("CARGO_BIN_EXE_multifrac")).args(["homogenize", rve.to_str().unwrap()]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(0), "{err}");
}
