//! The isotropic-tangent mode (`tangent = "isotropic"`, `homogenize --tangent isotropic`,
//! dissertation eqs. 4.9–4.15, Fig. 5.6; issue #17).
//!
//! Expected values are derived here, not read from the program:
//! - a homogeneous RVE is isotropic, so its fit is its C*, and E*, ν* are the material's E, ν
//!   (eqs. 4.12–4.13 inverted) — to round-off;
//! - on the §5.2 circle cell (no cohesive elements) the fit agrees with the anisotropic C* to
//!   the cell's small cubic anisotropy (Fig. 5.6 shows them coinciding): 1 % of |C|;
//! - nested coupling uses the RVE's exact σ̄, so the tangent changes only the global Newton
//!   path: the converged loads equal those of the anisotropic tangent to the Newton tolerance;
//! - staggered coupling integrates σ = σ_n + C Δε (eq. 4.9): on a uniformly stretched square
//!   (uniaxial stress) the first step's load is 10·ε·(C11 − C12²/C22) of the fit of the virgin
//!   C*, the fit computed here from eqs. 4.10–4.11 on the modes and eq. 4.14.
mod common;
use common::{bin, csv, tmpdir, uniaxial_square_config};
use std::path::Path;

fn homogenize(rve: &Path, tangent: &str) -> serde_json::Value {
    let o = bin().args(["homogenize", rve.to_str().unwrap(), "--tangent", tangent]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn matrix(v: &serde_json::Value) -> [[f64; 3]; 3] {
    matrix_at(v, "C")
}

fn matrix_at(v: &serde_json::Value, key: &str) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for (i, row) in v[key].as_array().unwrap_or_else(|| panic!("no {key} in {v}")).iter().enumerate() {
        for (j, x) in row.as_array().unwrap().iter().enumerate() {
            c[i][j] = x.as_f64().unwrap();
        }
    }
    c
}

/// The isotropic fit written out: k from the volumetric mode, μ the mean of the two deviatoric
/// modes (eqs. 4.10–4.11 on the modes), λ = k − μ, then eq. 4.14 through E*, ν* (4.12–4.13).
fn fit_plane_strain(c: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let k = (c[0][0] + c[1][1] + c[0][1] + c[1][0]) / 4.0;
    let mu = ((c[0][0] + c[1][1] - c[0][1] - c[1][0]) / 4.0 + c[2][2]) / 2.0;
    let lambda = k - mu;
    let e = mu * (3.0 * lambda + 2.0 * mu) / (lambda + mu);
    let nu = lambda / (2.0 * (lambda + mu));
    let f = e / ((1.0 + nu) * (1.0 - 2.0 * nu));
    [[f * (1.0 - nu), f * nu, 0.0], [f * nu, f * (1.0 - nu), 0.0], [0.0, 0.0, f * (1.0 - 2.0 * nu) / 2.0]]
}

fn max_difference(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
    (0..9).map(|k| (a[k / 3][k % 3] - b[k / 3][k % 3]).abs()).fold(0.0, f64::max)
}

#[test]
fn homogeneous_rve_fit_is_its_tangent_and_its_material() {
    let dir = tmpdir("isotropic-homogeneous");
    uniaxial_square_config(&dir, "unused", "none.toml", 1.0, 1, 0.0);
    for (plane, e, nu) in [("strain", 3000.0, 0.3), ("stress", 3000.0, 0.3)] {
        let rve = dir.join(format!("rve_{plane}.toml"));
        std::fs::write(&rve, format!("mesh = \"square.inp\"\nplane = \"{plane}\"\n[materials.m]\nmodel = \"elastic\"\nE = {e}\nnu = {nu}\n[assign]\nSquare = \"m\"\n")).unwrap();
        let (aniso, iso) = (homogenize(&rve, "condensation"), homogenize(&rve, "isotropic"));
        let scale = e;
        assert!(max_difference(&matrix(&aniso), &matrix_at(&iso, "C_isotropic")) < 1e-12 * scale, "{plane}: fit differs from the isotropic C*");
        let fit = &iso["isotropic"];
        assert!((fit["E"].as_f64().unwrap() - e).abs() < 1e-9 * e, "{plane}: E* = {}", fit["E"]);
        assert!((fit["nu"].as_f64().unwrap() - nu).abs() < 1e-12, "{plane}: ν* = {}", fit["nu"]);
        assert!((fit["shear"].as_f64().unwrap() - e / (2.0 * (1.0 + nu))).abs() < 1e-9 * e);
    }
}

/// Fig. 5.6: on the isotropic-by-design circle cell, isotropic and anisotropic C* coincide.
#[test]
fn circle_cell_fit_matches_the_anisotropic_tangent() {
    let rve = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/beam_fe2_elastic/rve_circle.toml");
    let aniso = matrix(&homogenize(&rve, "condensation"));
    let iso = homogenize(&rve, "isotropic");
    // Issue 33: "C" stays the anisotropic C* (bit for bit), the fit is "C_isotropic" beside it.
    assert_eq!(matrix(&iso), aniso, "--tangent isotropic must keep \"C\" anisotropic");
    assert!(homogenize(&rve, "condensation")["C_isotropic"].is_null());
    let c = matrix_at(&iso, "C_isotropic");
    assert!(max_difference(&c, &fit_plane_strain(&aniso)) < 1e-9 * aniso[0][0], "the fit is not eqs. 4.10–4.14 of C*");
    let d = max_difference(&c, &aniso);
    assert!(d < 0.01 * aniso[0][0], "isotropic and anisotropic C* differ by {d} (|C11| = {})", aniso[0][0]);
    assert!(d > 0.0, "the circle cell is cubic, not exactly isotropic: a zero difference means no fit was made");
}

/// Damaging FE² on the uniformly stretched square (2 linked points, Table 5.2 circle RVE).
fn square_run(dir: &Path, name: &str, analysis_extra: &str) -> std::path::PathBuf {
    common::write_linked_beam_and_damaging_rve(dir);
    let cfg = uniaxial_square_config(dir, name, "rve.toml", 1.0, 10, 0.05);
    let text = std::fs::read_to_string(&cfg).unwrap().replace("steps = 10\n", &format!("steps = 10\n{analysis_extra}"));
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join(format!("{name}_out"));
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
    out
}

#[test]
fn nested_runs_converge_to_the_same_loads_with_the_isotropic_tangent() {
    let dir = tmpdir("isotropic-nested");
    let aniso = square_run(&dir, "aniso", "");
    let iso = square_run(&dir, "iso", "tangent = \"isotropic\"\n");
    let (a, b) = (csv(&aniso.join("load_displacement.csv")), csv(&iso.join("load_displacement.csv")));
    assert_eq!(a.len(), b.len());
    let peak = a.iter().map(|r| r[3].abs()).fold(0.0, f64::max);
    for (ra, rb) in a.iter().zip(&b) {
        assert!((ra[3] - rb[3]).abs() < 1e-6 * peak, "step {}: load {} (anisotropic) vs {} (isotropic)", ra[0], ra[3], rb[3]);
    }
    // Damage happened (the load falls below linear), so the two tangents really differed.
    let first = a[1][3] / a[1][2];
    let last = a.last().unwrap();
    assert!(last[3] / last[2] < 0.99 * first, "no softening: the test would not tell the tangents apart");
    // tangents.csv keeps the anisotropic C* (what the bifurcation check reads).
    let (ta, tb) = (csv(&aniso.join("tangents.csv")), csv(&iso.join("tangents.csv")));
    let cmax = ta.iter().flat_map(|r| r[3..].to_vec()).fold(0.0f64, |m, x| m.max(x.abs()));
    for (ra, rb) in ta.iter().zip(&tb) {
        let d = ra[3..].iter().zip(&rb[3..]).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(d < 1e-5 * cmax, "step {}: tangents.csv differs by {d}", ra[0]);
    }
}

#[test]
fn staggered_first_step_follows_the_isotropic_fit() {
    let dir = tmpdir("isotropic-staggered");
    let out = square_run(&dir, "stag", "coupling = \"staggered\"\ntangent = \"isotropic\"\n");
    let virgin: Vec<Vec<f64>> = csv(&out.join("tangents.csv")).into_iter().filter(|r| r[0] == 0.0).collect();
    let mut c0 = [[0.0; 3]; 3];
    for k in 0..9 {
        c0[k / 3][k % 3] = virgin[0][3 + k];
    }
    let c = fit_plane_strain(&c0);
    let strain = 0.05 / 10.0 / 10.0; // ux = 0.05 at t = 1 over 10 steps, square of side 10
    let expected = 10.0 * strain * (c[0][0] - c[0][1] * c[1][0] / c[1][1]);
    let load = csv(&out.join("load_displacement.csv"))[1][3];
    assert!((load - expected).abs() < 1e-9 * expected.abs(), "step 1 load {load}, isotropic fit gives {expected}");
    // And not the anisotropic C*'s uniaxial stiffness (they differ by the cell's anisotropy).
    let aniso = 10.0 * strain * (c0[0][0] - c0[0][1] * c0[1][0] / c0[1][1]);
    assert!((load - aniso).abs() > 1e-6 * aniso.abs(), "the staggered step used the anisotropic tangent");
}

/// `mpirun -n 2` with the isotropic tangent: every rank's pool delivers the fit, so the
/// distributed run writes the single-process files byte for byte (staggered coupling, where the
/// fit changes the solution: a rank delivering the anisotropic C* would change the loads).
#[cfg(feature = "mpi")]
#[test]
fn two_ranks_deliver_the_isotropic_fit() {
    let dir = tmpdir("isotropic-mpi");
    let single = square_run(&dir, "stag", "coupling = \"staggered\"\ntangent = \"isotropic\"\n");
    let ranks = dir.join("ranks");
    let o = common::run_on_two_ranks(&dir.join("stag.toml"), &ranks);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["load_displacement.csv", "tangents.csv"] {
        assert!(std::fs::read(single.join(f)).unwrap() == std::fs::read(ranks.join(f)).unwrap(), "{f} differs between 1 process and 2 ranks");
    }
}
