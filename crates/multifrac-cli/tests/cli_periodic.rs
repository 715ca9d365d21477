//! Periodic RVE boundary conditions from the command line: the RVE file's `bc` key, the
//! `homogenize --bc` override, the errors for a non-periodic mesh and a bad value, and an RVE
//! meshed by `multifrac mesh` with `periodic = true`.
//!
//! Mesh of the first tests: a structured 12 × 12 unit cell (so opposite edges match) with a staircase particle
//! (Phase2: triangles whose centroid lies within 0.3 of the centre), imported as Case II with
//! cohesive elements inserted in the whole matrix (CZ = Phase1), which duplicates the nodes on
//! every edge.
mod common;
use common::{bin, tmpdir};
use std::path::{Path, PathBuf};

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

/// The structured cell as an Abaqus file with sets Phase1, Phase2 and CZ.
fn structured_cell(n: usize) -> String {
    let id = |i: usize, j: usize| j * (n + 1) + i + 1;
    let mut s = String::from("*Node\n");
    for j in 0..=n {
        for i in 0..=n {
            s += &format!("{}, {}, {}\n", id(i, j), i as f64 / n as f64, j as f64 / n as f64);
        }
    }
    s += "*Element, type=CPE3\n";
    let (mut phase1, mut phase2) = (Vec::new(), Vec::new());
    let mut label = 0;
    for j in 0..n {
        for i in 0..n {
            for tri in [[id(i, j), id(i + 1, j), id(i + 1, j + 1)], [id(i, j), id(i + 1, j + 1), id(i, j + 1)]] {
                label += 1;
                s += &format!("{label}, {}, {}, {}\n", tri[0], tri[1], tri[2]);
                let c = |k: usize| ((tri[k] - 1) % (n + 1), (tri[k] - 1) / (n + 1));
                let (x, y) = ((0..3).map(|k| c(k).0 as f64).sum::<f64>() / (3.0 * n as f64), (0..3).map(|k| c(k).1 as f64).sum::<f64>() / (3.0 * n as f64));
                if (x - 0.5).hypot(y - 0.5) < 0.3 {
                    phase2.push(label)
                } else {
                    phase1.push(label)
                }
            }
        }
    }
    let list = |v: &[usize]| v.iter().map(|l| l.to_string()).collect::<Vec<_>>().join(",\n");
    s += &format!("*Elset, elset=Phase1\n{}\n*Elset, elset=Phase2\n{}\n*Elset, elset=CZ\n{}\n", list(&phase1), list(&phase2), list(&phase1));
    s
}

/// Runs `multifrac mesh` on the PREP text `prep` into `dir/NAME.inp`; returns its stderr.
fn mesh(dir: &Path, name: &str, prep: &str) -> String {
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(&cfg, prep).unwrap();
    let o = bin().args(["mesh", cfg.to_str().unwrap(), "--out", dir.join(format!("{name}.inp")).to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    err
}

/// Meshes the structured cell with cohesive elements into `dir` (once) and writes an RVE file
/// with boundary condition `bc`.
fn rve_file(dir: &Path, bc: &str) -> PathBuf {
    if !dir.join("cell.inp").exists() {
        std::fs::write(dir.join("cell_input.inp"), structured_cell(12)).unwrap();
        mesh(dir, "cell", "[geometry]\nkind = \"import\"\nfile = \"cell_input.inp\"\n[cohesive]\nzone_sets = [\"CZ\"]\n[output]\nplane = \"strain\"\n");
    }
    rve_on(dir, "cell.inp", bc)
}

/// Writes `dir/rve_BC.toml`: mesh `mesh`, boundary condition `bc`, a stiff particle in an
/// elastic matrix, bilinear cohesive elements (virgin: elastic at K0).
fn rve_on(dir: &Path, mesh: &str, bc: &str) -> PathBuf {
    let rve = dir.join(format!("rve_{bc}.toml"));
    std::fs::write(
        &rve,
        format!(
            r#"mesh = "{mesh}"
plane = "strain"
bc = "{bc}"
[materials.matrix]
model = "elastic"
E = 5000.0
nu = 0.2
[materials.particle]
model = "elastic"
E = 20000.0
nu = 0.2
[materials.czm]
model = "bilinear"
sigma_c = 3.0
G_c = 0.01
K0 = 1.0e5
[assign]
Phase1 = "matrix"
Phase2 = "particle"
Cohesive = "czm"
Adhesive = "czm"
"#
        ),
    )
    .unwrap();
    rve
}

fn homogenize(args: &[&str]) -> (Vec<Vec<f64>>, serde_json::Value) {
    let o = bin().arg("homogenize").args(args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = v["C"].as_array().unwrap().iter().map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()).collect();
    (c, v)
}

fn quadratic(c: &[Vec<f64>], e: [f64; 3]) -> f64 {
    (0..3).map(|i| (0..3).map(|j| e[i] * c[i][j] * e[j]).sum::<f64>()).sum()
}

/// Largest ε̄·(C_aff − C_per)·ε̄ over 64 directions ε̄ on the unit sphere, each checked to be
/// ≥ −1e-9 |C| (the energy ordering; the tolerance is solver round-off).
fn affine_minus_periodic(c_aff: &[Vec<f64>], c_per: &[Vec<f64>]) -> f64 {
    let scale = c_aff[0][0].abs();
    let mut max_gap = 0.0f64;
    for k in 0..64 {
        let (theta, phi) = (std::f64::consts::PI * (k as f64 + 0.5) / 64.0, 2.399963 * k as f64);
        let e = [theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()];
        let gap = quadratic(c_aff, e) - quadratic(c_per, e);
        assert!(gap >= -1e-9 * scale, "direction {e:?}: affine {c_aff:?} periodic {c_per:?}");
        max_gap = max_gap.max(gap);
    }
    max_gap
}

/// Source: minimum potential energy — the periodic space contains the affine field, so the
/// periodic energy is ≤ the affine one for every ε̄ (docs/method.md §5).
/// Setup: the cohesive structured RVE, virgin (cohesive elements at their elastic stiffness K0),
/// C* from `bc = "periodic"` in the file and from `--bc affine` on the same file.
/// Expected: ε̄·(C_aff − C_per)·ε̄ ≥ −1e-9 |C| for 64 directions ε̄ on the unit sphere, > 0 for
/// some (the fluctuation is not zero); C_per symmetric to 1e-9 |C| (elastic virgin RVE; the
/// tolerance allows the 1e-10-level round-off of a solve through the stiff cohesive penalty).
#[test]
fn periodic_rve_is_softer_than_affine_and_symmetric() {
    let dir = tmpdir("periodic");
    let rve = rve_file(&dir, "periodic");
    let (c_per, v) = homogenize(&[rve.to_str().unwrap()]);
    assert_eq!(v["bc"], "periodic");
    let (c_aff, v) = homogenize(&[rve.to_str().unwrap(), "--bc", "affine"]);
    assert_eq!(v["bc"], "affine");
    let scale = c_aff[0][0].abs();
    let max_gap = affine_minus_periodic(&c_aff, &c_per);
    assert!(max_gap > 1e-4 * scale, "no difference between affine and periodic: {c_aff:?} {c_per:?}");
    for i in 0..3 {
        for j in 0..3 {
            assert!((c_per[i][j] - c_per[j][i]).abs() <= 1e-9 * scale, "C_per not symmetric: {c_per:?}");
        }
    }
}

/// Source: crate::periodic's ordering requirement and the config contract (located errors,
/// exit code 2). Setup: `--bc periodic` on examples/beam_fe2/rve_circle.toml (its graded
/// border has nodes at different heights on Left and Right), and `bc = "perodic"` in a file.
/// Expected: exit 2 with a message naming the file, the unpaired node and the requirement; and
/// the file, line and key with the accepted values.
#[test]
fn non_periodic_mesh_and_bad_value_are_clear_errors() {
    let o = bin().args(["homogenize", examples().join("beam_fe2/rve_circle.toml").to_str().unwrap(), "--bc", "periodic"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("rve_circle.toml") && err.contains("has no partner on the") && err.contains("same positions"), "{err}");

    let dir = tmpdir("periodic-bad");
    let rve = rve_file(&dir, "perodic");
    let o = bin().args(["homogenize", rve.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("rve_perodic.toml:3: `bc`") && err.contains("unknown variant `perodic`, expected one of `affine`, `periodic`, `minimal`, `traction`"), "{err}");
}

/// Source: as the energy-ordering test above, on a mesh from our own preprocessor. Setup:
/// `multifrac mesh` on a generated microstructure (10 circles at 0.4, periodic packing, so
/// particles cross the border) with `periodic = true` and cohesive elements on every matrix
/// edge; the RVE file uses it with `bc = "periodic"`, and `--bc affine` on the same file.
/// Expected: the mesh run reports matching edges and no unpaired crossing; homogenization under
/// periodic BCs succeeds (the solver's own pairing accepts the mesh); C_aff − C_per ⪰ 0 to
/// 1e-9 |C| with a real gap (> 2e-2 |C|; measured C11 2128 affine against 1874 periodic: the
/// affine BC fixes the whole border to ε̄·x, and with compliant cohesive layers and a 40 %
/// stiff-particle fraction the periodic fluctuation there is large). Without `periodic = true` the same PREP gives a mesh
/// the periodic BC rejects, naming the unpaired node.
#[test]
fn preprocessor_mesh_with_periodic_true_carries_periodic_bcs() {
    let dir = tmpdir("periodic-mesh");
    let prep = |periodic: bool| {
        format!(
            "[geometry]\nkind = \"generate\"\nwidth = 1.0\ncount = 10\ntarget_fraction = 0.4\nmin_gap = 0.01\nseed = 5\n\
             [mesh]\nmax_size = 0.08\nperiodic = {periodic}\n[output]\nplane = \"strain\"\npng = false\n"
        )
    };
    let err = mesh(&dir, "gen", &prep(true));
    assert!(err.contains("periodic: opposite edges carry matching nodes") && !err.contains("no partner"), "{err}");
    let rve = rve_on(&dir, "gen.inp", "periodic");
    let (c_per, v) = homogenize(&[rve.to_str().unwrap()]);
    assert_eq!(v["bc"], "periodic");
    let (c_aff, _) = homogenize(&[rve.to_str().unwrap(), "--bc", "affine"]);
    let gap = affine_minus_periodic(&c_aff, &c_per);
    assert!(gap > 2e-2 * c_aff[0][0], "affine {c_aff:?} periodic {c_per:?}");

    mesh(&dir, "gen_plain", &prep(false));
    let plain = rve_on(&dir, "gen_plain.inp", "affine");
    let o = bin().args(["homogenize", plain.to_str().unwrap(), "--bc", "periodic"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("has no partner on the"), "{err}");
}

/// Source: the energy ordering above, now inside an FE² run. Setup: the circle RVE of the main
/// job (examples/beam_fe2/rve_circle.toml, Table 5.2, damaging Allen–Searcy cracks) re-meshed by
/// `multifrac mesh` with `periodic = true`, linked to both triangles of a square stretched in x
/// (common::uniaxial_square_config, 5 steps of 0.2 s at the main job's strain rate), once with
/// `bc = "affine"` and once with `bc = "periodic"`. Expected: both runs complete; the virgin C*
/// (step 0 of tangents.csv) obeys C_aff − C_per ⪰ 0 with a real gap; the periodic RVE softens
/// under load (C11 at step 5 below 0.95 of its virgin value: damage grows from the first step,
/// m = 0.2); and the reaction of the periodic run is below the affine one at every step (a
/// softer RVE at the same imposed stretch; observed 6–7 % lower).
#[test]
fn fe2_run_with_periodic_rves() {
    let dir = tmpdir("periodic-fe2");
    let prep = std::fs::read_to_string(examples().join("meshes/rve_circle.toml")).unwrap();
    assert!(prep.contains("min_boundary_segments = 16\n"), "rve_circle.toml changed: update this test");
    mesh(&dir, "circle", &prep.replace("min_boundary_segments = 16\n", "min_boundary_segments = 16\nperiodic = true\n"));
    let rve = std::fs::read_to_string(examples().join("beam_fe2/rve_circle.toml")).unwrap();
    let run = |bc: &str| {
        std::fs::write(dir.join(format!("rve_{bc}.toml")), rve.replace("mesh = \"../meshes/rve_circle.inp\"", &format!("mesh = \"circle.inp\"\nbc = \"{bc}\""))).unwrap();
        let cfg = common::uniaxial_square_config(&dir, &format!("run_{bc}"), &format!("rve_{bc}.toml"), 1.0, 5, 0.01);
        let out = dir.join(format!("out_{bc}"));
        let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
        assert!(o.status.success(), "{bc}: {}", String::from_utf8_lossy(&o.stderr));
        let tangents: Vec<Vec<f64>> = common::csv(&out.join("tangents.csv")).into_iter().filter(|r| r[2] == 1.0).collect();
        let loads: Vec<f64> = common::csv(&out.join("load_displacement.csv")).iter().map(|r| r[3]).collect();
        (tangents, loads)
    };
    let ((t_aff, l_aff), (t_per, l_per)) = (run("affine"), run("periodic"));
    let c = |t: &[Vec<f64>], k: usize| -> Vec<Vec<f64>> { (0..3).map(|i| (0..3).map(|j| t[k][3 + 3 * i + j]).collect()).collect() };
    let gap = affine_minus_periodic(&c(&t_aff, 0), &c(&t_per, 0));
    assert!(gap > 1e-3 * t_aff[0][3], "virgin affine {:?} periodic {:?}", c(&t_aff, 0), c(&t_per, 0));
    assert!(t_per[5][3] < 0.95 * t_per[0][3], "periodic RVE did not soften: C11 {} → {}", t_per[0][3], t_per[5][3]);
    for (k, (a, p)) in l_aff.iter().zip(&l_per).enumerate().skip(1) {
        assert!(p.abs() < a.abs(), "step {k}: periodic load {p} not below affine {a}");
    }
    eprintln!("loads affine {l_aff:?}\n periodic {l_per:?}");
}
