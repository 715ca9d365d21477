//! examples/rve_tension, shortened to the first 5 % of its history (to just past the peak):
//! a unit-square RVE (thickness 1) with one particle, bilinear cohesive elements (σ_c = 3 MPa)
//! on every matrix edge and on the interface, pulled in x.
//!
//! Expected: the peak load is the strength of a crack across the RVE, σ_c × height × thickness
//! = 3.0 N. Tolerance 5 %: the crack follows triangle edges (a zig-zag path, partly mixed mode)
//! and must pass the particle, both of which need slightly more load than a straight mode-I
//! cut. After the peak the load falls (softening has started).
mod common;
use common::{bin, tmpdir};
use std::path::Path;

#[test]
fn rve_tension_peaks_at_the_matrix_strength() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let text = std::fs::read_to_string(root.join("rve_tension/rve_tension.toml")).unwrap();
    let mesh = root.join("meshes/rve_circle.inp");
    let short = text
        .replace("time = 1.0", "time = 0.05")
        .replace("steps = 200", "steps = 20")
        .replace("ux = 0.04", "ux = 0.002")
        .replace("\"../meshes/rve_circle.inp\"", &format!("{:?}", mesh.display().to_string()));
    assert_ne!(short, text);
    let dir = tmpdir("rve-tension");
    let cfg = dir.join("rve_tension.toml");
    std::fs::write(&cfg, short).unwrap();
    let out = dir.join("out");
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: Vec<Vec<f64>> =
        std::fs::read_to_string(out.join("load_displacement.csv")).unwrap().lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    let peak = rows.iter().map(|r| r[3]).fold(0.0, f64::max);
    assert!((peak - 3.0).abs() < 0.05 * 3.0, "peak {peak} N vs σ_c·h·t = 3 N");
    assert!(rows.last().unwrap()[3] < 0.99 * peak, "no softening after the peak");
}
