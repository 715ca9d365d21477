//! The minimal kinematic and uniform traction RVE boundary conditions from the command line:
//! `bc = "minimal" | "traction"` in an RVE file and `homogenize --bc`, checked against the
//! library on a cell the preprocessor generates here (not in the repository), the BC ordering on
//! it, the errors for bad values, and FE² runs with `bc = "minimal"` and `"traction"`.
//!
//! Cell: `multifrac mesh` of kind "generate" (6 circular particles, fraction 0.3, seed 11,
//! periodic meshing so the periodic BC applies too), cohesive elements in the matrix (Cohesive)
//! and on the particle boundaries (Adhesive), bilinear law.
mod common;
use common::{bin, csv, tmpdir, uniaxial_square_config};
use multifrac::homogenize::{BoundaryCondition, RveDefinition};
use multifrac::material::{BulkLaw, CohesiveLaw, RateIndependent, Softening};
use multifrac::mesh::Cell;
use multifrac::model::{CellRole, ModelSpec};
use multifrac::voigt::{Plane, Strain, Tangent};
use std::path::{Path, PathBuf};

/// Meshes the generated cell into `dir/cell.inp` (once).
fn generated_cell(dir: &Path) -> PathBuf {
    let mesh = dir.join("cell.inp");
    if !mesh.exists() {
        let prep = dir.join("cell.toml");
        std::fs::write(
            &prep,
            "[geometry]\nkind = \"generate\"\nwidth = 1.0\ncount = 6\ntarget_fraction = 0.3\nshape = \"circle\"\nmin_gap = 0.03\nseed = 11\n\
             [mesh]\nmax_size = 0.12\ngrowth_rate = 1.5\nmin_angle_deg = 22.0\nmin_boundary_segments = 12\nperiodic = true\n\
             [output]\nplane = \"strain\"\npng = false\n",
        )
        .unwrap();
        let o = bin().args(["mesh", prep.to_str().unwrap(), "--out", mesh.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    mesh
}

const MATERIALS: &str = "[materials.matrix]\nmodel = \"elastic\"\nE = 5000.0\nnu = 0.2\n[materials.particle]\nmodel = \"elastic\"\nE = 20000.0\nnu = 0.25\n\
     [materials.czm]\nmodel = \"bilinear\"\nsigma_c = 3.0\nG_c = 0.01\nK0 = 1.0e5\n\
     [assign]\nPhase1 = \"matrix\"\nPhase2 = \"particle\"\nCohesive = \"czm\"\nAdhesive = \"czm\"\n";

/// Writes `dir/NAME.toml`: the generated cell with boundary condition `bc` and `extra` keys.
fn rve_file(dir: &Path, name: &str, bc: &str, extra: &str) -> PathBuf {
    generated_cell(dir);
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("mesh = \"cell.inp\"\nplane = \"strain\"\nbc = \"{bc}\"\n{extra}{MATERIALS}")).unwrap();
    path
}

/// The same RVE built with the library from the mesh file (roles by set, as `[assign]` says).
fn library_definition(dir: &Path) -> RveDefinition {
    let mesh = multifrac::io::read_mesh(&dir.join("cell.inp")).unwrap().mesh;
    let particle = mesh.element_set("Phase2").unwrap().to_vec();
    let roles = (0..mesh.num_cells())
        .map(|c| match mesh.cells[c] {
            Cell::Cohesive4(_) => CellRole::Cohesive(0),
            Cell::Tri3(_) if particle.contains(&c) => CellRole::Bulk(1),
            Cell::Tri3(_) => CellRole::Bulk(0),
        })
        .collect();
    let czm = CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Bilinear, 3.0, 0.01, 1.0e5, 1.0, 1.0e5).unwrap());
    RveDefinition::new(ModelSpec {
        mesh,
        plane: Plane::Strain,
        thickness: 1.0,
        bulk_laws: vec![BulkLaw::elastic(5000.0, 0.2).unwrap(), BulkLaw::elastic(20000.0, 0.25).unwrap()],
        cohesive_laws: vec![czm],
        roles,
    })
    .unwrap()
}

/// `multifrac homogenize ARGS`: C* and the JSON.
fn homogenize(args: &[&str]) -> (Tangent, serde_json::Value) {
    let o = bin().arg("homogenize").args(args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = Tangent::from_fn(|i, j| v["C"][i][j].as_f64().unwrap());
    (c, v)
}

/// Smallest eigenvalue of the symmetric part.
fn min_sym_eig(a: &Tangent) -> f64 {
    (0.5 * (a + a.transpose())).symmetric_eigenvalues().min()
}

/// Source: the library (homogenize.rs) for the values; minimum potential energy over nested
/// admissible spaces (affine ⊂ periodic ⊂ minimal, docs/method.md §5) for the ordering; and the
/// identity of the uniform-traction problem with the minimal one (traction = multiplier).
/// Setup: the generated cell, virgin (cohesive elements at K0); `bc = "minimal"` in the file, and
/// `--bc affine | periodic | traction` on the same file; the library on the same mesh.
/// Expected: the JSON names the bc and how C* was computed; C_minimal from the file = library C to 1e-12 relative (the
/// same computation, printed with full precision); C_aff − C_per and C_per − C_min ⪰ 0 (smallest
/// eigenvalue ≥ −1e-9 |C|, round-off) and each > 1e-3 |C| somewhere; C_traction (stress-driven)
/// = C_minimal to 1e-9 (round-off of two solves through the stiff cohesive penalty).
#[test]
fn homogenize_minimal_and_traction_match_the_library_and_bracket_periodic() {
    let dir = tmpdir("homogenize-bc");
    let rve = rve_file(&dir, "rve_minimal", "minimal", "");
    let (c_min, v) = homogenize(&[rve.to_str().unwrap()]);
    assert_eq!(v["bc"], "minimal");
    let def = library_definition(&dir).with_boundary_condition(BoundaryCondition::Minimal).unwrap();
    let c_lib = def.instantiate().evaluate(&Strain::zeros(), 1.0).unwrap().tangent;
    assert!((c_min - c_lib).norm() <= 1e-12 * c_lib.norm(), "CLI {c_min} vs library {c_lib}");
    let mut by_bc = Vec::new();
    for bc in ["affine", "periodic", "traction"] {
        let (c, v) = homogenize(&[rve.to_str().unwrap(), "--bc", bc]);
        assert_eq!(v["bc"], bc);
        assert_eq!(v["tangent"], if bc == "traction" { "inverse_compliance" } else { "condensation" });
        by_bc.push(c);
    }
    let [c_aff, c_per, c_tra] = [by_bc[0], by_bc[1], by_bc[2]];
    let scale = c_aff.norm();
    for (pair, gap) in [("affine − periodic", c_aff - c_per), ("periodic − minimal", c_per - c_min)] {
        let (lowest, largest) = (min_sym_eig(&gap), (0.5 * (gap + gap.transpose())).symmetric_eigenvalues().max());
        eprintln!("{pair}: eigenvalues of the symmetric difference in [{lowest:.3e}, {largest:.3e}], |C| = {scale:.3e}");
        assert!(lowest >= -1e-9 * scale, "{pair} not ⪰ 0: {gap}");
        assert!(largest >= 1e-3 * scale, "{pair}: no gap: {gap}");
    }
    assert!((c_tra - c_min).norm() <= 1e-9 * c_min.norm(), "traction {c_tra} vs minimal {c_min}");
}

/// Runs `multifrac ARGS`, expecting exit code 2; returns stderr.
fn refused(args: &[&str]) -> String {
    let o = bin().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    err
}

/// Source: the config contract (bad input → exit 2 with a message naming the key and the
/// choices). Setup: `--bc sideways`; `bc = "sideways"` in the file; `bc = "minimal"` with
/// `border_cohesive` (the seams need the periodic BC); `--bc traction --tangent probing`.
/// Expected: each refused, naming the value and the four choices, border_cohesive and the bc,
/// or what traction computes.
#[test]
fn bad_boundary_conditions_are_refused_with_the_choices() {
    let dir = tmpdir("homogenize-bc-bad");
    let rve = rve_file(&dir, "rve_periodic", "periodic", "");
    let e = refused(&["homogenize", rve.to_str().unwrap(), "--bc", "sideways"]);
    assert!(e.contains("'sideways'") && e.contains("--bc") && e.contains("[possible values: affine, periodic, minimal, traction]"), "{e}");
    let bad = rve_file(&dir, "rve_bad", "sideways", "");
    let e = refused(&["homogenize", bad.to_str().unwrap()]);
    assert!(e.contains("rve_bad.toml:") && e.contains("`bc`") && e.contains("unknown variant `sideways`, expected one of `affine`, `periodic`, `minimal`, `traction`"), "{e}");
    let seams = rve_file(&dir, "rve_seams", "minimal", "border_cohesive = \"czm\"\n");
    let e = refused(&["homogenize", seams.to_str().unwrap()]);
    assert!(e.contains("border_cohesive") && e.contains("needs bc = \"periodic\" (bc is \"minimal\")"), "{e}");
    let e = refused(&["homogenize", rve.to_str().unwrap(), "--bc", "traction", "--tangent", "probing"]);
    assert!(e.contains("--tangent probing") && e.contains("stress-driven compliance"), "{e}");
}

/// Source: FE² with a uniform macro strain — the two-triangle square stretched in x with y and
/// shear free (uniaxial stress) — whose first, virgin step is linear: the Right-edge load is
/// then 10 · ε_xx / S11 with S = C⁻¹ of `homogenize --bc minimal` (σ_yy = σ_xy = 0, edge
/// length 10, thickness 1). `traction` in a run is the minimal problem (homogenize.rs), so a
/// run with `bc = "traction"` must write the same results.
/// Setup: the generated cell with `bc = "minimal"`, both triangles linked, ux = 0.01 over 10
/// steps (ε_xx up to 1e-3, past the cohesive strength σ_c = 3 at E = 5000: the interfaces
/// soften); then the same run with `bc = "traction"`.
/// Expected: both runs complete; step-1 load = closed form to 1e-6 (the RVE and global Newton
/// tolerances are 1e-8); the RVE C11 at the last step below 0.99 of the virgin one (damage
/// happened, else the run proves nothing nonlinear); load_displacement.csv and tangents.csv of
/// the two runs identical byte for byte.
#[test]
fn fe2_with_minimal_and_traction_rves_converges_and_they_agree() {
    let dir = tmpdir("fe2-minimal");
    let rve = rve_file(&dir, "rve_minimal", "minimal", "");
    rve_file(&dir, "rve_traction", "traction", "");
    let (c, _) = homogenize(&[rve.to_str().unwrap()]);
    let s11 = c.try_inverse().unwrap()[(0, 0)];
    let mut outs = Vec::new();
    for name in ["rve_minimal", "rve_traction"] {
        let cfg = uniaxial_square_config(&dir, &format!("run_{name}"), &format!("{name}.toml"), 1.0, 10, 0.01);
        let out = dir.join(format!("out_{name}"));
        let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["status"], "completed", "{name}");
        outs.push(out);
    }
    let rows = csv(&outs[0].join("load_displacement.csv"));
    let first = rows.iter().find(|r| r[0] == 1.0).expect("step 1");
    let expected = 10.0 * 1e-4 / s11;
    eprintln!("step 1 load {} vs 10 ε/S11 = {expected}", first[3]);
    assert!((first[3].abs() - expected).abs() <= 1e-6 * expected, "step 1 load {} vs {expected}", first[3]);
    let tangents = csv(&outs[0].join("tangents.csv"));
    let (virgin, last) = (tangents.first().unwrap()[3], tangents.last().unwrap()[3]);
    eprintln!("RVE C11 virgin {virgin}, last step {last}");
    assert!(last < 0.99 * virgin, "no softening: C11 {virgin} → {last}");
    for f in ["load_displacement.csv", "tangents.csv"] {
        assert!(std::fs::read(outs[0].join(f)).unwrap() == std::fs::read(outs[1].join(f)).unwrap(), "{f} differs between minimal and traction");
    }
}
