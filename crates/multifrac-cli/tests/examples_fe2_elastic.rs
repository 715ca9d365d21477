//! examples/beam_fe2_elastic: the reference's §5.2 (Table 5.1) three-point bending beam whose
//! mid-span band is two-way linked to an undamaged RVE with one circular, horizontal-elliptic or
//! vertical-elliptic particle, run through the built binary. Runs are short variants (3 steps)
//! of the committed configs, written into a temporary directory with absolute paths.
use multifrac::homogenize::isotropic_projection;
use multifrac::voigt::{Plane, Tangent};
use std::path::{Path, PathBuf};
use std::process::Command;

fn example_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/beam_fe2_elastic").canonicalize().unwrap()
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac-examples-fe2-elastic-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn multifrac(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_multifrac")).args(args).output().unwrap();
    assert!(o.status.success(), "multifrac {args:?} failed:\n{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

fn homogenize(rve: &str, tangent: &str) -> (Tangent, String) {
    let path = example_dir().join(rve);
    let out = multifrac(&["homogenize", path.to_str().unwrap(), "--tangent", tangent]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    (Tangent::from_fn(|i, j| v["C"][i][j].as_f64().unwrap()), out)
}

/// `multifrac bifurcation` on a homogenize JSON: (θ_min in degrees, curve [(θ, det Q)]).
fn bifurcation(dir: &Path, name: &str, c_json: &str) -> (f64, Vec<(f64, f64)>) {
    let p = dir.join(format!("{name}.json"));
    std::fs::write(&p, c_json).unwrap();
    let v: serde_json::Value = serde_json::from_str(&multifrac(&["bifurcation", p.to_str().unwrap(), "--step-deg", "1"])).unwrap();
    let curve = v["curve"].as_array().unwrap().iter().map(|r| (r[0].as_f64().unwrap(), r[1].as_f64().unwrap())).collect();
    (v["theta_min_deg"].as_f64().unwrap(), curve)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// Angle distance modulo 180° (band normals n and −n are the same).
fn angle_dist(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(180.0);
    d.min(180.0 - d)
}

/// Source: reference §5.2, Figures 5.6–5.8, Table 5.1 (particle E = 2000, matrix E = 5000,
/// ν = 0.2, plane strain, fraction 0.2, no damage). Setup: `multifrac homogenize` (affine BCs,
/// condensation) of the three committed RVEs, `multifrac bifurcation` of each C*.
/// Expected, with tolerances:
/// - circle: C* equals its isotropic projection up to 1 % (relative Frobenius). The residual is
///   not mesh noise but the cubic symmetry of a square cell under affine BCs: the Zener ratio
///   2C33/(C11 − C12) is 0.993 on this mesh and on one with twice the DOFs (observed). The
///   horizontal ellipse must fail the same check (> 1 %), so the check can tell them apart;
/// - circle: C* by probing (forward differences, the reference's eqs. 4.16–4.18) equals the
///   condensed C* to 1e-6: the RVE is linear, so probes are exact up to the solver tolerance;
/// - circle: det Q(θ) flat, max/min < 1.01. To first order in the cubic anisotropy
///   a = 1 − Zener, max/min − 1 = a (C11 + C12)/(2 C11) ≈ 0.4 %; the ellipse varies by > 3 %;
/// - horizontal soft ellipse (E_particle < E_matrix, long axis along x): loading along y puts
///   the soft particle in series over its short axis (Reuss-like) and loading along x in
///   parallel (Voigt-like), so C22 < C11 and det Q(0°) = C11 C33 > det Q(90°) = C22 C33: the
///   minimum is at θ = 90° (normal along y, a weak band along the particle's long axis). This
///   is the opposite of the reference's statement "minimum at α = 0 for Case II", which holds
///   only for a particle stiffer than the matrix. Tolerance 1° (the sampling step);
/// - vertical ellipse = horizontal ellipse rotated by 90°: C11ᵛ = C22ʰ, C22ᵛ = C11ʰ, C12, C33
///   equal, det Qᵛ(θ) = det Qʰ(θ + 90°), minimum at 0°. The two meshes are generated
///   independently (not rotated copies); their C* differ by the discretization error, ≈ 4e-4
///   relative between this mesh and a 2×-DOF one, so 2e-3 (while C11/C22 − 1 = 6 %).
#[test]
fn undamaged_rves_isotropy_and_det_q() {
    let dir = tmpdir("rves");
    let (cc, cc_json) = homogenize("rve_circle.toml", "condensation");
    let (ch, ch_json) = homogenize("rve_hellipse.toml", "condensation");
    let (cv, cv_json) = homogenize("rve_vellipse.toml", "condensation");
    let aniso = |c: &Tangent| (c - isotropic_projection(c, Plane::Strain).0).norm() / c.norm();
    eprintln!("circle C* = {cc}; Zener {}; |C - iso|/|C| = {:.2e}", 2.0 * cc[(2, 2)] / (cc[(0, 0)] - cc[(0, 1)]), aniso(&cc));
    eprintln!("h-ellipse C* = {ch}; |C - iso|/|C| = {:.2e}", aniso(&ch));
    eprintln!("v-ellipse C* = {cv}");
    assert!(aniso(&cc) < 0.01, "circle C* not isotropic: {}", aniso(&cc));
    assert!(aniso(&ch) > 0.01, "horizontal ellipse C* unexpectedly isotropic: {}", aniso(&ch));

    let (cp, _) = homogenize("rve_circle.toml", "probing");
    assert!((cp - cc).norm() / cc.norm() < 1e-6, "probing {cp} vs condensation {cc}");

    let (_, curve_c) = bifurcation(&dir, "circle", &cc_json);
    let (th_h, curve_h) = bifurcation(&dir, "hellipse", &ch_json);
    let (th_v, curve_v) = bifurcation(&dir, "vellipse", &cv_json);
    let ratio = |c: &[(f64, f64)]| c.iter().map(|p| p.1).fold(f64::MIN, f64::max) / c.iter().map(|p| p.1).fold(f64::MAX, f64::min);
    eprintln!("det Q max/min: circle {}, h-ellipse {}, v-ellipse {}; theta_min h {th_h}, v {th_v}", ratio(&curve_c), ratio(&curve_h), ratio(&curve_v));
    assert!(ratio(&curve_c) < 1.01, "circle det Q not flat: {}", ratio(&curve_c));
    assert!(ratio(&curve_h) > 1.03, "horizontal ellipse det Q flat: {}", ratio(&curve_h));
    assert!(ch[(1, 1)] < ch[(0, 0)], "horizontal soft ellipse: expected C22 < C11, got {ch}");
    assert!(angle_dist(th_h, 90.0) <= 1.0, "horizontal ellipse: det Q minimal at {th_h}°, expected 90°");
    assert!(angle_dist(th_v, 0.0) <= 1.0, "vertical ellipse: det Q minimal at {th_v}°, expected 0°");

    for (a, b, what) in [(cv[(0, 0)], ch[(1, 1)], "C11v vs C22h"), (cv[(1, 1)], ch[(0, 0)], "C22v vs C11h"), (cv[(0, 1)], ch[(0, 1)], "C12"), (cv[(2, 2)], ch[(2, 2)], "C33")] {
        assert!(rel(a, b) < 2e-3, "{what}: {a} vs {b}");
    }
    let dmax = curve_h.iter().map(|p| p.1).fold(0.0, f64::max);
    for &(th, d) in &curve_v {
        let shifted = curve_h.iter().find(|p| angle_dist(p.0, th + 90.0) < 1e-9).unwrap_or_else(|| panic!("no θ = {th} + 90° sample"));
        assert!((d - shifted.1).abs() < 2e-3 * dmax, "det Q_v({th}) = {d} vs det Q_h({th} + 90) = {}", shifted.1);
    }
}

/// A copy of a committed config with `edits` applied (each must occur) and relative paths made
/// absolute, written to `dir/name.toml`.
fn variant(dir: &Path, config: &str, name: &str, edits: &[(&str, &str)]) -> PathBuf {
    let ex = example_dir();
    let mut s = std::fs::read_to_string(ex.join(config)).unwrap();
    let mesh = ex.join("../meshes/beam_3pb.inp").canonicalize().unwrap();
    let mut all: Vec<(String, String)> = edits.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
    all.push(("\"../meshes/beam_3pb.inp\"".into(), format!("{:?}", mesh.to_str().unwrap())));
    all.push(("file = \"rve_".into(), format!("file = \"{}/rve_", ex.to_str().unwrap())));
    for (from, to) in &all {
        assert!(s.contains(from.as_str()), "{config}: `{from}` not found");
        s = s.replace(from.as_str(), to);
    }
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, s).unwrap();
    p
}

/// Runs a config; returns its results directory.
fn run(config: &Path) -> PathBuf {
    let out = config.with_extension("");
    multifrac(&["run", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]);
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed", "{}: {summary}", config.display());
    out
}

/// CSV rows (header skipped) as numbers.
fn csv(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path).unwrap().lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect()
}

/// Load column of load_displacement.csv.
fn loads(dir: &Path) -> Vec<f64> {
    csv(&dir.join("load_displacement.csv")).iter().map(|r| r[3]).collect()
}

/// Checks that every linked element's C* in tangents.csv equals `c` at every step (the RVE is
/// linear and undamaged); returns the number of rows.
fn tangents_constant(dir: &Path, c: &Tangent) -> usize {
    let rows = csv(&dir.join("tangents.csv"));
    for r in &rows {
        let row = Tangent::from_fn(|i, j| r[3 + 3 * i + j]);
        assert!((row - c).norm() <= 1e-9 * c.norm(), "{}: step {} element {}: C* {row} differs from the virgin {c}", dir.display(), r[0], r[2]);
    }
    rows.len()
}

/// Source: reference §5.2 (Figures 5.4, 5.7, 5.8), Table 5.1; setup: the committed beam
/// configs (span 100, height 25, 80 Midline triangles linked, 0.5 mm at mid-span) cut to 3
/// steps, curves written every step. Expected, with tolerances:
/// - C* of every linked point at every step (steps 0–3, step 0 being the virgin row) equals the
///   virgin C* of `multifrac homogenize` to 1e-9 relative: the RVE is linear, so only solver
///   round-off can change it;
/// - FE² (nested) reproduces the hierarchical run (C* computed once, used as an anisotropic
///   material) in load–displacement to 1e-8 relative: for a linear RVE σ̄ = C*ε̄ exactly, both
///   global problems are the same linear system, and the RVE solve is exact up to round-off;
/// - staggered coupling (σ = σ_n + C*_n Δε) equals nested for the same reason, 1e-8;
/// - the load is linear in the displacement (elastic beam), 1e-9 relative per step;
/// - the horizontal-ellipse run's bifurcation.csv puts θ_min at 90° for every linked element and
///   the watched element's det Q(θ) curve (bifurcation_curves.csv) is minimal at 90°; the
///   vertical ellipse (staggered run) at 0°/180° (1°, the sampling step; see the RVE test for
///   the derivation of 90°).
#[test]
fn beam_fe2_with_undamaged_rves() {
    let dir = tmpdir("beam");
    let short = [("steps = 10", "steps = 3"), ("vtk_every = 5", "vtk_every = 1")];
    let nested = run(&variant(&dir, "beam_circle.toml", "circle_nested", &short));
    let staggered = run(&variant(&dir, "beam_circle.toml", "circle_staggered", &[short[0], short[1], ("coupling = \"nested\"", "coupling = \"staggered\"")]));
    let hier = run(&variant(&dir, "beam_circle_hierarchical.toml", "circle_hierarchical", &short[..]));
    let (ln, ls, lh) = (loads(&nested), loads(&staggered), loads(&hier));
    eprintln!("circle loads: nested {ln:?}\n staggered {ls:?}\n hierarchical {lh:?}");
    assert_eq!(ln.len(), 4);
    let peak = lh.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(peak > 0.0);
    for k in 0..ln.len() {
        assert!((ln[k] - lh[k]).abs() <= 1e-8 * peak, "step {k}: FE² {} vs hierarchical {}", ln[k], lh[k]);
        assert!((ls[k] - ln[k]).abs() <= 1e-8 * peak, "step {k}: staggered {} vs nested {}", ls[k], ln[k]);
        assert!((ln[k] - ln[3] * k as f64 / 3.0).abs() <= 1e-9 * peak, "step {k}: load not linear in displacement: {ln:?}");
    }
    let (cc, _) = homogenize("rve_circle.toml", "condensation");
    assert_eq!(tangents_constant(&nested, &cc), 4 * 80);
    assert_eq!(tangents_constant(&staggered, &cc), 4 * 80);

    let (ch, _) = homogenize("rve_hellipse.toml", "condensation");
    let h = run(&variant(&dir, "beam_hellipse.toml", "hellipse_nested", &short));
    assert_eq!(tangents_constant(&h, &ch), 4 * 80);
    let (cv, _) = homogenize("rve_vellipse.toml", "condensation");
    let v = run(&variant(&dir, "beam_vellipse.toml", "vellipse_staggered", &[short[0], short[1], ("coupling = \"nested\"", "coupling = \"staggered\"")]));
    assert_eq!(tangents_constant(&v, &cv), 4 * 80);
    for (res, expect) in [(&h, 90.0), (&v, 0.0)] {
        let bif = csv(&res.join("bifurcation.csv"));
        assert_eq!(bif.len(), 3 * 80);
        for r in &bif {
            assert!(angle_dist(r[4], expect) <= 1.0, "{}: element {} step {}: theta_min {}°, expected {expect}°", res.display(), r[2], r[0], r[4]);
        }
        let curves = csv(&res.join("bifurcation_curves.csv"));
        for step in 1..=3 {
            let c: Vec<&Vec<f64>> = curves.iter().filter(|r| r[0] == step as f64 && r[2] == 45.0).collect();
            assert!(c.len() >= 180, "{}: step {step}: {} curve samples for element 45", res.display(), c.len());
            let min = c.iter().min_by(|a, b| a[4].total_cmp(&b[4])).unwrap();
            assert!(angle_dist(min[3], expect) <= 1.0, "{}: step {step}: curve minimal at {}°, expected {expect}°", res.display(), min[3]);
        }
    }
}
