//! Regression tests for findings of the cargo-fuzz TOML targets (`fuzz/README.md`): each test
//! feeds the offending config to the built binary, which must exit with code 2 and a message
//! naming the config file, the line and the key; the input is also in `fuzz/regressions/`.
use std::process::Command;

// Source: cargo-fuzz `toml_prep`, 2026-12-16 (fuzz/regressions/toml_prep/
// generate_image_in_missing_directory*.toml): a generate PREP file whose `image` (an output:
// the microstructure PNG) lay in a directory that does not exist was meshed first, then the
// image writer failed with exit 1 and "image `./no_such_dir/micro.png`: No such file or
// directory", naming no config file or line (fixed in 11e4cb5). The rule of every bad input
// (README, fuzz/README.md): exit 2 before any work, naming the file, line and key. Setup: a
// one-particle generate config with `image` on line 8. Expected: exit 2, naming prep.toml:8
// and `geometry.image`, and no mesh written.
#[test]
fn prep_image_in_missing_directory_is_bad_input_at_its_line() {
    let dir = std::env::temp_dir().join(format!("multifrac-cli-fuzz-image-dir-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("prep.toml");
    let text =
        "[geometry]\nkind = \"generate\"\nwidth = 1.0\ncount = 1\ntarget_fraction = 0.1\nshape = \"circle\"\nseed = 1\nimage = \"no_such_dir/micro.png\"\n[mesh]\nmax_size = 0.2\n";
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join("m.inp");
    let o = Command::new(env!("CARGO_BIN_EXE_multifrac")).args(["mesh", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for part in ["prep.toml:8", "`geometry.image`"] {
        assert!(err.contains(part), "message {err:?} lacks {part:?}");
    }
    assert!(!out.exists(), "nothing is meshed or written");
}
