//! FE² runs end to end: a homogeneous RVE reproduces the single-scale run, a
//! damaging run localizes, eliminates elements and loses load, and results do not depend on
//! the number of threads.
mod common;
use common::{beam, bin, csv, tmpdir};
use multifrac::io::write_inp_file;
use multifrac::mesh::{Cell, Mesh};
use multifrac::voigt::Plane;
use multifrac_pre::cohesive::{insert_cohesive, CohesiveConfig};
use std::path::Path;

/// Macro beam 100 × 20 (20 × 4 quads): the two mid-span columns (all rows, 16 triangles) in
/// set `Band`, the rest in `Rest`.
fn macro_mesh(dir: &Path) {
    let (nx, ny) = (20, 4);
    let mut m = beam(nx, ny, 100.0, 20.0);
    let band: Vec<usize> = (0..ny).flat_map(|j| [9, 10].into_iter().flat_map(move |i| [2 * (j * nx + i), 2 * (j * nx + i) + 1])).collect();
    let rest = (0..m.cells.len()).filter(|c| !band.contains(c)).collect();
    m.element_sets.insert("Band".into(), band);
    m.element_sets.insert("Rest".into(), rest);
    m.element_sets.remove("Beam");
    write_inp_file(&dir.join("beam.inp"), &m, Plane::Strain).unwrap();
}

/// Unit-square RVE of 3 × 3 quads (18 triangles, set Phase1); with `cohesive`, interface
/// elements on every interior edge (set Cohesive).
fn rve_mesh(dir: &Path, cohesive: bool) {
    let mut m = beam(3, 3, 1.0, 1.0);
    m.element_sets.clear();
    m.element_sets.insert("Phase1".into(), (0..m.cells.len()).collect());
    let m: Mesh = if cohesive { insert_cohesive(&m, &CohesiveConfig::default()).unwrap().0 } else { m };
    assert_eq!(cohesive, m.cells.iter().any(|c| matches!(c, Cell::Cohesive4(_))));
    write_inp_file(&dir.join("rve.inp"), &m, Plane::Strain).unwrap();
}

const MATRIX: &str = "[materials.matrix]\nmodel = \"elastic\"\nE = 5000.0\nnu = 0.2\n";

fn config(kind: &str, band: &str, extra: &str) -> String {
    format!(
        "[analysis]\nkind = \"{kind}\"\nplane = \"strain\"\ntime = 4.0\nsteps = 20\n[mesh]\nfile = \"beam.inp\"\n{MATRIX}\
         [assign]\nRest = \"matrix\"\nBand = {band}\n[rve.c]\nfile = \"rve.toml\"\n\
         [[bc]]\nnset = \"Supports\"\nuy = 0.0\n[[bc]]\nnset = \"Pin\"\nux = 0.0\n[[bc]]\nnset = \"Load\"\nuy = -1.0\n{extra}"
    )
}

fn run(dir: &Path, name: &str, text: &str, extra_args: &[&str]) -> std::path::PathBuf {
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join(name);
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).args(extra_args).output().unwrap();
    assert!(o.status.code() == Some(0), "{name}: {}", String::from_utf8_lossy(&o.stderr));
    out
}

/// An RVE made of the macro material only must return that material's C exactly (affine BC on
/// a homogeneous body), so FE² must reproduce the single-scale run: loads to 1e-8 relative
/// (the RVE and global Newton tolerances are 1e-8; the linear problem converges in one step).
#[test]
fn homogeneous_rve_reproduces_single_scale() {
    let dir = tmpdir("fe2-homogeneous");
    macro_mesh(&dir);
    rve_mesh(&dir, false);
    std::fs::write(dir.join("rve.toml"), format!("mesh = \"rve.inp\"\nplane = \"strain\"\n{MATRIX}[assign]\nPhase1 = \"matrix\"\n")).unwrap();
    let single = run(&dir, "single", &config("single", "\"matrix\"", ""), &[]);
    let fe2 = run(&dir, "fe2", &config("fe2", "{ rve = \"c\" }", ""), &[]);
    let (a, b) = (csv(&single.join("load_displacement.csv")), csv(&fe2.join("load_displacement.csv")));
    assert_eq!(a.len(), b.len());
    for (ra, rb) in a.iter().zip(&b).skip(1) {
        assert!((ra[3] - rb[3]).abs() <= 1e-8 * ra[3].abs(), "step {}: single {} vs FE² {}", ra[0], ra[3], rb[3]);
    }
    // And every RVE tangent is the plane-strain C of E = 5000, ν = 0.2.
    let c11 = 5000.0 * 0.8 / (1.2 * 0.6);
    for row in csv(&fe2.join("tangents.csv")) {
        assert!((row[3] - c11).abs() <= 1e-8 * c11, "C11 = {}", row[3]);
    }
}

fn damaging_rve(dir: &Path) {
    rve_mesh(dir, true);
    std::fs::write(
        dir.join("rve.toml"),
        format!(
            "mesh = \"rve.inp\"\nplane = \"strain\"\nbc = \"periodic\"\nborder_cohesive = \"czm\"\n{MATRIX}[materials.czm]\nmodel = \"allen_searcy\"\ndelta_n = 0.05\ndelta_t = 0.05\n\
             E_inf = 5000.0\nprony = [[5000.0, 1.0]]\nA = 2.0\nm = 0.2\n[assign]\nPhase1 = \"matrix\"\nCohesive = \"czm\"\n"
        ),
    )
    .unwrap();
}

/// A band of damaging RVEs (Allen–Searcy cracks everywhere in a periodic cell whose border
/// carries cohesive elements too, so a crack can separate the cell) under increasing bending:
/// RVEs localize by the criterion only (det Q ratio ≤ 0.01 of a converged tangent, checked for
/// every eliminated element), their
/// elements are eliminated and the structure softens — the load increment of the elimination
/// step is smaller than the elastic increments before it (the band element is gone). A second
/// run with `stop_after_simultaneous = 1` stops by that criterion at the first elimination, and
/// so does `stop_after_simultaneous_fraction` at the area those elements cover, not above it.
/// The same run on 1 and 2 threads writes identical files (RVEs are independent, reductions
/// are in point order).
#[test]
fn damaging_band_localizes_eliminates_and_stops_identically_on_1_and_2_threads() {
    let dir = tmpdir("fe2-damage");
    macro_mesh(&dir);
    damaging_rve(&dir);
    let extra = "[localization]\ntolerance = 0.01\n";
    let one = run(&dir, "t1", &config("fe2", "{ rve = \"c\" }", extra), &["--threads", "1"]);
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(one.join("summary.json")).unwrap()).unwrap();
    let first = summary["first_localization_step"].as_u64().expect("an RVE localizes") as usize;
    assert!(!summary["eliminated"].as_array().unwrap().is_empty());
    let rows = csv(&one.join("load_displacement.csv"));
    // Increment of |load| (the load points down): elastic steps raise it, softening lowers it.
    let increment = |k: usize| rows[k][3].abs() - rows[k - 1][3].abs();
    assert!(increment(first) < 0.9 * increment(2), "no softening at the elimination step {first}: {} vs {}", increment(first), increment(2));
    let elim = csv(&one.join("eliminated.csv"));
    let bif = csv(&one.join("bifurcation.csv"));
    for e in &elim {
        let ratio = bif.iter().find(|b| b[0] == e[0] && b[2] == e[2]).map(|b| b[5]).unwrap_or_else(|| panic!("no bifurcation row for element {}", e[2]));
        assert!(ratio <= 0.01, "element {} eliminated at step {} with det Q ratio {ratio}", e[2], e[0]);
    }
    // The first eliminated element is in the bottom (most stretched) row of the band.
    let label = elim[0][2] as u64;
    assert!([19, 20, 21, 22].contains(&label), "first eliminated element {label} is not in the bottom row of the band");

    let two = run(&dir, "t2", &config("fe2", "{ rve = \"c\" }", extra), &["--threads", "2"]);
    for f in ["load_displacement.csv", "tangents.csv", "bifurcation.csv", "bifurcation_curves.csv", "eliminated.csv"] {
        assert!(std::fs::read(one.join(f)).unwrap() == std::fs::read(two.join(f)).unwrap(), "{f} differs between 1 and 2 threads");
    }

    let stop = run(&dir, "stop", &config("fe2", "{ rve = \"c\" }", &format!("{extra}[elimination]\nstop_after_simultaneous = 1\n")), &[]);
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(stop.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "stopped_global_failure");
    assert_eq!(summary["steps_completed"].as_u64().unwrap() as usize, first);

    // The same rule by area: the band is 16 triangles of equal area, so the n elements eliminated
    // at the first localization step cover n/16 of the linked area. A limit of exactly that stops
    // there; a limit half an element above it does not.
    let n_first = elim.iter().filter(|e| e[0] as usize == first).count();
    let by_area = |name: &str, fraction: f64| -> serde_json::Value {
        let extra = format!("{extra}[elimination]\nstop_after_simultaneous_fraction = {fraction}\n");
        let dir = run(&dir, name, &config("fe2", "{ rve = \"c\" }", &extra), &[]);
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
    };
    let at = by_area("area_at", n_first as f64 / 16.0);
    assert_eq!(at["status"], "stopped_global_failure");
    assert_eq!(at["steps_completed"].as_u64().unwrap() as usize, first);
    let above = by_area("area_above", (n_first as f64 + 0.5) / 16.0);
    assert!(above["steps_completed"].as_u64().unwrap() as usize > first, "a limit above the first step's area stopped at it: {above}");
}
