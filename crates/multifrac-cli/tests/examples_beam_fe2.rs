//! The main job, examples/beam_fe2/beam.toml (the reference's §5.3, Table 5.2), run in full:
//! 40 mid-span triangles linked to damaging circular-particle RVEs — periodic cells with
//! cohesive elements across their border, so that their cracks can separate them.
//!
//! Expected (reference §5.3, Figures 5.10 and 5.11, qualitatively): the RVEs soften and the
//! load passes its peak before any element is eliminated; the bottom band elements localize
//! first — one or two in the first elimination step — and further eliminations follow in later
//! steps as the crack climbs the midline; every elimination is by the bifurcation criterion
//! on a converged tangent (det Q ratio ≤ the 0.01 tolerance in bifurcation.csv at its step);
//! the run stops by its global failure criterion with the load below 20 % of its peak
//! (`stop_below_peak_fraction = 0.2`). At the most stressed,
//! bottom mid-span point C11 falls faster than C22 as it approaches localization (Fig. 5.11).
//! Deliberately not asserted: the reference's step numbers (38, 46) — its RVE size is not
//! given and the Allen–Searcy damage is driven by time more than by strain (m = 0.2).
//!
//! "Falls faster" is read against the virgin C* (step 0 of tangents.csv), as in Fig. 5.11 where
//! both start equal. Measured on element 44: C22/C22⁰ is slightly *below* C11/C11⁰ over the
//! first ~28 steps (0.937 vs 0.952 at step 5), the curves cross near step 29 and C11 falls
//! faster from there (0.152 vs 0.257 at step 46, the step before the first localization; element
//! 44 itself localizes at step 48).
//! `damage_softens_c11_more_than_c22` separates damage from contact on a uniaxial case.
//!
//! The damage-rate study (reference §5.4, Figure 5.19) runs examples/damage_rate/beam_A15.toml
//! (the same job with A = 1.5 instead of 2.0) against the main job's result.
mod common;
use common::{bin, csv, tmpdir, uniaxial_square_config};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn example(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples").join(rel)
}

/// Runs `cfg` into a fresh directory `name/out`; returns the output directory and summary.json.
fn run(cfg: &Path, name: &str) -> (PathBuf, serde_json::Value) {
    let out = tmpdir(name).join("out");
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert!(o.status.success(), "{}: {}", cfg.display(), String::from_utf8_lossy(&o.stderr));
    let s = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (out, s)
}

/// The main job, run once for both tests (the damage-rate test compares against it).
fn main_job() -> &'static (PathBuf, serde_json::Value) {
    static RUN: OnceLock<(PathBuf, serde_json::Value)> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = tmpdir("main-job").join("out");
        let cfg = example("beam_fe2/beam.toml");
        let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        (out, s)
    })
}

#[test]
fn main_job_localizes_eliminates_and_stops() {
    let (out, s) = main_job();
    assert_eq!(s["status"], "stopped_global_failure", "{s}");
    assert_eq!(s["linked_points"], 40);
    let first = s["first_localization_step"].as_u64().expect("localization") as usize;
    let eliminated: Vec<u64> = s["eliminated"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert!(eliminated.len() >= 10, "the crack should climb the midline: {eliminated:?}");
    // Eliminations only by the criterion: the det Q ratio of each eliminated element's converged
    // tangent at its elimination step is ≤ the 0.01 tolerance of beam.toml; over at least two
    // steps, one or two elements in the first.
    let elim = csv(&out.join("eliminated.csv"));
    let bif = csv(&out.join("bifurcation.csv"));
    for e in &elim {
        let row = bif.iter().find(|b| b[0] == e[0] && b[2] == e[2]).unwrap_or_else(|| panic!("no bifurcation row for eliminated element {} at step {}", e[2], e[0]));
        assert!(row[5] <= 0.01 && row[5] > 0.0, "element {} eliminated at step {} with det Q ratio {}", e[2], e[0], row[5]);
    }
    let first_step = elim[0][0];
    let in_first = elim.iter().filter(|e| e[0] == first_step).count();
    assert!((1..=2).contains(&in_first), "{in_first} elements eliminated in the first elimination step");
    assert!(elim.iter().any(|e| e[0] > first_step), "eliminations in one step only");
    assert_eq!(first_step as usize, first, "first_localization_step is the first elimination step");
    // Bottom row of the band (labels 43–46 in examples/meshes/beam_3pb_midline.inp).
    assert!(eliminated.iter().any(|e| (43..=46).contains(e)), "no bottom element eliminated: {eliminated:?}");
    // A post-peak branch: the peak comes before the first elimination, and the run ends with
    // the load below 80 % of it (20 % by the stop criterion of beam.toml).
    let rows = csv(&out.join("load_displacement.csv"));
    let peak = s["peak_load"].as_f64().unwrap();
    let last = rows.last().unwrap()[3].abs();
    assert!(last < 0.8 * peak, "load {last} did not drop below 80 % of the peak {peak}");
    let peak_step = rows.iter().max_by(|a, b| a[3].abs().total_cmp(&b[3].abs())).unwrap()[0];
    assert!(peak_step < first_step, "peak at step {peak_step}, first elimination at {first_step}");
    // The watched bottom point (element 44) softens before it fails, C11 faster than C22 as it
    // approaches localization. Rows of element 44 by step, step 0 the virgin C*. Tolerances: the
    // virgin periodic circle cell is isotropic up to its unstructured mesh (C22⁰/C11⁰ = 1.005
    // measured, 5 % allowed); C11/C11⁰ below C22/C22⁰ over the ten steps before the first
    // localization (gap 0.045–0.105 measured there), and by at least 0.05 the step before
    // (0.105 measured at step 46): clear of step-to-step noise (< 0.01).
    let t: Vec<Vec<f64>> = csv(&out.join("tangents.csv")).into_iter().filter(|r| r[2] == 44.0).collect();
    assert_eq!(t[0][0], 0.0, "tangents.csv starts with the virgin row");
    let (c11, c22) = (t[0][3], t[0][7]);
    assert!((c22 / c11 - 1.0).abs() < 0.05, "virgin circle RVE not isotropic: C11 {c11}, C22 {c22}");
    for r in &t[first - 10..first] {
        assert!(r[3] / c11 < r[7] / c22, "step {}: C11/C11⁰ = {:.3} not below C22/C22⁰ = {:.3}", r[0], r[3] / c11, r[7] / c22);
    }
    let before = &t[first - 1];
    assert_eq!(before[0] as usize, first - 1);
    let (r11, r22) = (before[3] / c11, before[7] / c22);
    assert!(r11 < 0.5, "C11 of element 44 did not soften: {r11:.3} of virgin");
    assert!(r22 - r11 > 0.05, "C11 ({r11:.3}) barely falls faster than C22 ({r22:.3})");
    // The report and its figures exist.
    assert!(out.join("report.html").exists());
    assert!(out.join("figures/load_displacement.png").exists());
    assert!(out.join("figures/elimination_sequence.png").exists(), "the report shows the elimination sequence on the macro mesh");
    assert!(out.join("vtk/rve_44_00010.vtu").exists(), "the watched RVE is written every vtk_every steps");
}

/// Reference §5.4 / Figure 5.19: lowering the damage evolution factor A from 2.0 to 1.5 leaves
/// the load–displacement curve unchanged until the beam starts to fail and raises the maximum
/// load (the reference reports +25 %). The A = 1.5 run is cut at t = 3.0 s (60 of 100 steps,
/// same Δt), past its peak (t = 2.35 s, step 47, in the full run) and its first eliminations (step 59),
/// to keep CI short. Tolerances: the first five steps are essentially elastic (damage ≤ a few
/// %, equal in both runs up to the rate) so the loads agree within 2 % (0.4 % measured at
/// step 5); the peak must rise by the reference's 25 % within 8 points (we measure +24.3 %):
/// the reference's pair is for its fibre-composite beam (Fig. 5.19) and this is the circle-RVE
/// beam of §5.3 with the same laws, so the figure is a like-for-like trend, not the same model;
/// 8 points leave room for that difference and not for a rate that barely matters (< 17 %) or
/// one that undoes the damage (> 33 %).
#[test]
fn lower_damage_rate_raises_the_peak_load() {
    let full = std::fs::read_to_string(example("damage_rate/beam_A15.toml")).unwrap();
    assert!(full.contains("time = 5.0") && full.contains("steps = 100") && full.matches("uy = -0.5").count() == 1, "beam_A15.toml changed: update this test");
    let dir = tmpdir("damage-rate");
    let cfg = dir.join("beam_A15_short.toml");
    let rve = example("damage_rate/rve_circle_A15.toml");
    let mesh = example("meshes/beam_3pb_midline.inp");
    let short = full
        .replace("time = 5.0", "time = 3.0")
        .replace("steps = 100", "steps = 60")
        // The BC ramps to its value at `time`: the same loading rate needs 0.5 · 3.0/5.
        .replace("uy = -0.5", "uy = -0.3")
        .replace("\"rve_circle_A15.toml\"", &format!("{:?}", rve.to_str().unwrap()))
        .replace("\"../meshes/beam_3pb_midline.inp\"", &format!("{:?}", mesh.to_str().unwrap()));
    std::fs::write(&cfg, short).unwrap();
    let (out15, s15) = run(&cfg, "damage-rate-run");
    let (out20, s20) = main_job();
    let (p15, p20) = (s15["peak_load"].as_f64().unwrap(), s20["peak_load"].as_f64().unwrap());
    let rise = p15 / p20 - 1.0;
    assert!((rise - 0.25).abs() <= 0.08, "peak load A=1.5 {p15} vs A=2.0 {p20}: rise {rise:.3}, reference +0.25");
    let (l15, l20) = (csv(&out15.join("load_displacement.csv")), csv(&out20.join("load_displacement.csv")));
    for (a, b) in l15.iter().zip(&l20).skip(1).take(5) {
        assert!((a[3] / b[3] - 1.0).abs() < 0.02, "early loads differ: {} vs {}", a[3], b[3]);
    }
    // The A = 1.5 beam reached its peak within the shortened run and fails later than the
    // A = 2.0 beam.
    let first15 = s15["first_localization_step"].as_u64().expect("A = 1.5 localizes by t = 3.0");
    let first20 = s20["first_localization_step"].as_u64().unwrap();
    assert!(first15 > first20, "A = 1.5 localized at step {first15}, A = 2.0 at {first20}");
}

/// Source: reference §5.3 (Fig. 5.11: "damage grew faster in the direction perpendicular to the
/// highest principal stress. Consequently, the reduction of C1111 was faster"). Setup: a
/// 10 × 10 square of two triangles, both linked to the main job's circle RVE, stretched in x
/// (left edge ux = 0, right edge ux = 0.02 over 2 s in 10 steps, y free: uniaxial stress), run
/// with the RVE's A = 2.0 and again with A = 0 (no damage, same history). The ratio
/// D_ii = C_ii(A = 2)/C_ii(A = 0) isolates what damage does to each stiffness, removing the
/// contact and relaxation effects both runs share. Expected: without damage C11 stays at its
/// virgin value (cracks normal to x open at the instantaneous modulus, as in the virgin
/// tangent; 0.2 % measured, 1 % allowed); with damage D11 ≈ D22 in the first steps (measured
/// gap below 0.005 up to step 4, either sign; not asserted) and then, as in Fig. 5.11, a
/// discrepancy that grows:
/// D11 < D22 from step 5 on, the gap at t = 2 larger than at step 5 (0.0105 → 0.030 measured)
/// and above 0.015 (half the measured value; a step moves it by < 0.007).
#[test]
fn damage_softens_c11_more_than_c22() {
    let dir = tmpdir("uniaxial-damage");
    let rve = std::fs::read_to_string(example("beam_fe2/rve_circle.toml")).unwrap();
    let mesh = example("meshes/rve_circle.inp");
    let rve = rve.replace("\"../meshes/rve_circle.inp\"", &format!("{:?}", mesh.to_str().unwrap()));
    assert!(rve.contains("A = 2.0"), "rve_circle.toml changed: update this test");
    let run_with = |name: &str, rve: &str| {
        std::fs::write(dir.join(format!("rve_{name}.toml")), rve).unwrap();
        let cfg = uniaxial_square_config(&dir, name, &format!("rve_{name}.toml"), 2.0, 10, 0.02);
        let (out, s) = run(&cfg, &format!("uniaxial-{name}"));
        assert_eq!(s["status"], "completed", "{name}: {s}");
        csv(&out.join("tangents.csv")).into_iter().filter(|r| r[2] == 1.0).collect::<Vec<_>>()
    };
    let damaged = run_with("damaged", &rve);
    let intact = run_with("intact", &rve.replace("A = 2.0", "A = 0.0"));
    assert_eq!((damaged.len(), intact.len()), (11, 11), "virgin row and 10 steps");
    for r in &intact {
        assert!((r[3] / intact[0][3] - 1.0).abs() < 0.01, "step {}: undamaged C11 moved: {} vs {}", r[0], r[3], intact[0][3]);
    }
    let ratio = |k: usize, c: usize| damaged[k][c] / intact[k][c];
    let gap = |k: usize| ratio(k, 7) - ratio(k, 3);
    for k in 5..=10 {
        assert!(gap(k) > 0.0, "step {k}: damage left C11 at {:.4}, C22 at {:.4}", ratio(k, 3), ratio(k, 7));
    }
    assert!(ratio(10, 3) < 0.9 && gap(10) > 0.015 && gap(10) > gap(5), "D11 = {:.4}, D22 = {:.4} at t = 2; gap at step 5 {:.4}", ratio(10, 3), ratio(10, 7), gap(5));
}
