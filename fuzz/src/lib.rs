//! Shared checks of the coverage-guided fuzz targets in `fuzz_targets/` (cargo-fuzz, libFuzzer):
//! the mesh-reader property (`mesh_check`, also replayed on stable by
//! `crates/multifrac/tests/io_fuzz_smoke.rs`) and the TOML-config property (`config_check`).
pub mod config_check;
pub mod mesh_check;
