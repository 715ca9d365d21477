//! The default contact penalty of the Allen–Searcy law (the initial normal stiffness E(0)/δ_n,
//! config.rs / AllenSearcy::initial_normal_stiffness) makes the virgin tangent by probing agree
//! with the one by condensation, where the examples' former penalty 1e6 did not.
mod common;
use common::{bin, tmpdir};
use std::path::{Path, PathBuf};

fn example(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples").join(rel)
}

/// C of `multifrac homogenize RVE --tangent METHOD`, row-major.
fn tangent(rve: &Path, method: &str) -> Vec<f64> {
    let o = bin().args(["homogenize", rve.to_str().unwrap(), "--tangent", method]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v["C"].as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap())).collect()
}

/// |C_probe − C_cond| / |C_cond| (Frobenius).
fn gap(rve: &Path) -> f64 {
    let (c, p) = (tangent(rve, "condensation"), tangent(rve, "probing"));
    let d: f64 = c.iter().zip(&p).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    d / c.iter().map(|a| a * a).sum::<f64>().sqrt()
}

// Source: the contact kink at δ_n = 0. Condensation takes every virgin crack's opening-side slope
// (1 − α)E′(Δt)/δ_n; forward probes close the cracks that the Poisson contraction compresses, which
// answer with the penalty. With the default penalty E(0)/δ_n = 1e4 the two slopes differ by
// E(0)/E′(Δt = 1) = 10000/8161 (the homogenize step is Δt = 1; E′ = E∞ + E₁(1 − e^{−1})), and only the
// compressed cracks of each probe see it: measured gap 0.023 of |C| on the affine circle RVE (rve_circle.toml).
// With penalty = 1e6 (100× the cohesive stiffness) the same RVE gave C13 = 3.6 vs −291 and C33 279 vs 489.
// Setup: examples/beam_fe2/rve_circle.toml as shipped (default penalty) and a copy with penalty = 1e6.
// Expected: gap < 0.03 with the default (0.023 measured, deterministic; the E(0)/E′ kink bounds it, round-off does not
// matter at probe size 1e-7 here) and > 0.2 with 1e6 (0.33 measured; so the test shows the penalty is the cause).
#[test]
fn default_penalty_makes_probing_agree_with_condensation() {
    let shipped = example("beam_fe2/rve_circle.toml");
    let text = std::fs::read_to_string(&shipped).unwrap();
    assert!(!text.contains("penalty"), "rve_circle.toml sets a penalty: update this test");
    let default_gap = gap(&shipped);
    assert!(default_gap < 0.03, "default penalty: probing vs condensation differ by {default_gap:.4} of |C|");

    let dir = tmpdir("contact-penalty");
    let mesh = example("meshes/rve_circle.inp");
    let stiff = text.replace("\"../meshes/rve_circle.inp\"", &format!("{:?}", mesh.to_str().unwrap())).replace("m = 0.2\n", "m = 0.2\npenalty = 1.0e6\n");
    assert!(stiff.contains("penalty = 1.0e6"), "could not set the penalty");
    let path = dir.join("rve_stiff_contact.toml");
    std::fs::write(&path, stiff).unwrap();
    let stiff_gap = gap(&path);
    assert!(stiff_gap > 0.2, "penalty 1e6: gap only {stiff_gap:.4} — the default is not what fixed it");
}
