//! `border_cohesive = "NAME"` in an RVE file: cohesive seams across the periodic border from the
//! command line — the homogenized tangent of a homogeneous cell against its closed form, the
//! JSON report, and the located errors (exit 2) for a bad key value or a non-periodic BC.
//!
//! Mesh: common::beam(4, 4, 1.0, 1.0), a structured unit square of 32 triangles (set `Beam`),
//! whose opposite edges match.
mod common;
use common::{beam, bin, tmpdir};
use multifrac::voigt::{isotropic_tangent, Plane, Strain, Tangent};
use std::path::{Path, PathBuf};

/// Writes `dir/square.inp` (once) and `dir/NAME.toml`: elastic matrix (E = 7, ν = 0.3, plane
/// strain) on `Beam`, a bilinear law `seam` (K0 = 50, strength far above the test's stresses)
/// and the extra top-level keys `keys`.
fn rve(dir: &Path, name: &str, keys: &str) -> PathBuf {
    if !dir.join("square.inp").exists() {
        multifrac::io::write_inp_file(&dir.join("square.inp"), &beam(4, 4, 1.0, 1.0), Plane::Strain).unwrap();
    }
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "mesh = \"square.inp\"\nplane = \"strain\"\n{keys}\n[materials.matrix]\nmodel = \"elastic\"\nE = 7.0\nnu = 0.3\n\
             [materials.seam]\nmodel = \"bilinear\"\nsigma_c = 1.0\nG_c = 1.0\nK0 = 50.0\n[assign]\nBeam = \"matrix\"\n"
        ),
    )
    .unwrap();
    path
}

/// Runs `multifrac homogenize ARGS`; returns exit code, stdout and stderr.
fn homogenize(args: &[&str]) -> (Option<i32>, String, String) {
    let o = bin().arg("homogenize").args(args).output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// Source: the series-spring closed form of crates/multifrac/tests/homogenize_border_cohesive.rs
/// (uniform stress; seams of stiffness K in series with the bulk per period):
/// C* = (S + diag(1/(K Lx), 1/(K Ly), 1/(K Lx) + 1/(K Ly)))⁻¹, exact for this mesh.
/// Setup: the unit square with `bc = "periodic"` and `border_cohesive = "seam"` (K = 50).
/// Expected: exit 0, C* equal to the closed form to 1e-10 relative (one linear solve; JSON
/// prints f64 exactly); `bc` "periodic"; `border_cohesive` reports 8 seams (4 Right + 4 Top
/// edges) and 10 ghost nodes (5 Left and 5 Bottom nodes; the corner has both); the same file
/// without the key gives the bulk C (periodic, homogeneous: no fluctuation).
#[test]
fn homogenize_reports_the_series_spring_tangent_of_a_seamed_cell() {
    let dir = tmpdir("border-cohesive");
    let (code, out, err) = homogenize(&[rve(&dir, "seamed", "bc = \"periodic\"\nborder_cohesive = \"seam\"").to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let c = Tangent::from_fn(|i, j| v["C"][i][j].as_f64().unwrap());
    let s = isotropic_tangent(Plane::Strain, 7.0, 0.3).try_inverse().unwrap();
    let expected = (s + Tangent::from_diagonal(&Strain::new(1.0 / 50.0, 1.0 / 50.0, 2.0 / 50.0))).try_inverse().unwrap();
    assert!((c - expected).norm() < 1e-10 * expected.norm(), "C* {c} vs closed form {expected}");
    assert_eq!(v["bc"], "periodic");
    assert_eq!((v["border_cohesive"]["seams"].as_u64(), v["border_cohesive"]["ghost_nodes"].as_u64()), (Some(8), Some(10)), "{out}");

    let (code, out, err) = homogenize(&[rve(&dir, "plain", "bc = \"periodic\"").to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let c = Tangent::from_fn(|i, j| v["C"][i][j].as_f64().unwrap());
    let bulk = isotropic_tangent(Plane::Strain, 7.0, 0.3);
    assert!((c - bulk).norm() < 1e-10 * bulk.norm(), "C* {c} vs bulk {bulk}");
    assert!(v["border_cohesive"].is_null(), "{out}");
}

/// Source: the config contract (README, "The command line": exit 2, the message names file, line,
/// key and what was expected). Setup: `border_cohesive` with the default (affine) BC, naming an undefined
/// material, naming a bulk material, a number, a table with a set that is no interface, with a
/// bulk material, with a non-string value, `true` without an `[assign]` law for the seams' set;
/// `--bc affine` on a seamed file. Expected: exit 2 each time,
/// with `FILE:3: \`border_cohesive\`` (the key's line) and the reason, or `--bc` and the reason.
#[test]
fn bad_border_cohesive_values_are_located_errors() {
    let dir = tmpdir("border-cohesive-bad");
    let cases = [
        ("affine", "border_cohesive = \"seam\"", "needs bc = \"periodic\" (bc is \"affine\")"),
        ("unknown", "border_cohesive = \"glue\"\nbc = \"periodic\"", "material `glue` is not defined under [materials] (defined: matrix, seam)"),
        ("bulk", "border_cohesive = \"matrix\"\nbc = \"periodic\"", "material `matrix` is a bulk material: expected a cohesive law"),
        ("number", "border_cohesive = 3\nbc = \"periodic\"", "3: expected a cohesive material name, true"),
        (
            "table_set",
            "border_cohesive = { Matrix = \"seam\" }\nbc = \"periodic\"",
            "`Matrix` is not an interface set: expected Cohesive (matrix–matrix), Adhesive (matrix–particle) or ParticleCohesive (particle–particle)",
        ),
        ("table_bulk", "border_cohesive = { Cohesive = \"matrix\" }\nbc = \"periodic\"", "Cohesive: material `matrix` is a bulk material"),
        ("table_value", "border_cohesive = { Cohesive = 1 }\nbc = \"periodic\"", "`Cohesive` = 1: expected a cohesive material name (a string)"),
        // `true` takes the laws of [assign]: this cell assigns no `Cohesive` set, and its border
        // pairs are all matrix–matrix (no `Phase2`).
        (
            "assign_none",
            "border_cohesive = true\nbc = \"periodic\"",
            "border cohesive: 8 border edge pairs are matrix–matrix interfaces (seams in the set `BorderCohesive`; inside the cell the set `Cohesive`), but no law is given for them: name one, border_cohesive = { Cohesive = \"…\" }, or give `Cohesive` a cohesive law in [assign]",
        ),
    ];
    for (name, keys, expected) in cases {
        let (code, _, err) = homogenize(&[rve(&dir, name, keys).to_str().unwrap()]);
        assert_eq!(code, Some(2), "{name}: {err}");
        assert!(err.contains(&format!("{name}.toml:3: `border_cohesive`: {expected}")), "{name}: {err}");
    }
    let (code, _, err) = homogenize(&[rve(&dir, "seamed", "bc = \"periodic\"\nborder_cohesive = \"seam\"").to_str().unwrap(), "--bc", "affine"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--bc") && err.contains("need the periodic boundary condition"), "{err}");
}
