//! Issue 33's meshes from Gmsh end to end. First, the benchmark: Winkler's L-panel meshed by Gmsh (`examples/l_panel/lpanel.py`,
//! the `gmsh` Python package, written as Gmsh 2.2), imported as Case II with a cohesive `CZ` band
//! (`prep.toml`) and run under displacement control (`lpanel.toml`). Runs when `import gmsh`
//! works; with MULTIFRAC_CROSSCHECK=1 (`.ci/run`, which installs gmsh 4.15.2) a missing gmsh fails.
//!
//! Source: Winkler, Hofstetter & Lehar (2004), as quoted in issue 33: peak 7.22 kN at 0.21 mm,
//! 2.48 kN at 0.5 mm. Expected (the issue's acceptance, not our own output): the import succeeds
//! although the bounding box's lower-right corner has no node (no `BottomRight` set; `Fixed` and
//! `Load` from the Gmsh groups kept); the run completes; the peak is within 15 % of 7.22 kN (the
//! tolerance of the issue: a cohesive band on a 10 mm mesh with a bilinear law, against a test);
//! the load has fallen below half the peak by 0.5 mm; the last global VTU shows the crack as
//! cohesive cells at damage ≥ 0.99 from the re-entrant corner (250, 250) across at least 90 % of
//! the 250 mm leg (to x ≤ 25 mm).
//!
//! Second, a CMOD-controlled notched beam from Gmsh (see its test).
mod common;
use common::{bin, csv, python_module_available, tmpdir};
use multifrac::mesh::Cell;
use std::path::Path;

#[test]
fn l_panel_from_gmsh_imports_and_matches_the_test_peak() {
    if !python_module_available("gmsh") {
        return;
    }
    let dir = tmpdir("l-panel");
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/l_panel");
    for f in ["lpanel.py", "prep.toml", "lpanel.toml"] {
        std::fs::copy(example.join(f), dir.join(f)).unwrap();
    }
    let o = std::process::Command::new("python3").arg(dir.join("lpanel.py")).arg(dir.join("lpanel.msh")).output().unwrap();
    assert!(o.status.success(), "gmsh: {}", String::from_utf8_lossy(&o.stderr));
    let o = bin().args(["mesh", dir.join("prep.toml").to_str().unwrap(), "--out", dir.join("lpanel.inp").to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "mesh: {}", String::from_utf8_lossy(&o.stderr));
    let mesh = multifrac::io::read_mesh(&dir.join("lpanel.inp")).unwrap().mesh;
    assert!(mesh.node_set("BottomRight").is_none());
    assert!(mesh.node_set("Fixed").unwrap().iter().all(|&n| mesh.nodes[n][1] == 0.0 && mesh.nodes[n][0] <= 250.0));
    assert!(mesh.node_set("Load").unwrap().iter().all(|&n| mesh.nodes[n] == [470.0, 250.0]));
    let out = dir.join("out");
    let o = bin().args(["run", dir.join("lpanel.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert!(o.status.success(), "run: {}", String::from_utf8_lossy(&o.stderr));
    let rows = csv(&out.join("load_displacement.csv"));
    let peak = rows.iter().map(|r| r[3].abs()).fold(0.0, f64::max);
    assert!((peak / 7220.0 - 1.0).abs() <= 0.15, "peak {peak} N vs the test's 7220 N");
    let at_half_mm = rows.iter().find(|r| r[2] >= 0.5).expect("the run reaches 0.5 mm")[3].abs();
    assert!(at_half_mm < 0.5 * peak, "{at_half_mm} N at 0.5 mm, peak {peak} N");
    let pvd = std::fs::read_to_string(out.join("global.pvd")).unwrap();
    let file = pvd.rsplit("file=\"").next().unwrap().split('"').next().unwrap().to_string();
    let vtu = multifrac::io::read_vtu_with_data(&out.join(file)).unwrap();
    let m = &vtu.mesh.mesh;
    let damage = &vtu.cell_data.iter().find(|a| a.name == "damage").unwrap().values;
    let cracked: Vec<usize> = (0..m.num_cells()).filter(|&c| matches!(m.cells[c], Cell::Cohesive4(_)) && damage[c] >= 0.99).collect();
    let touches = |f: &dyn Fn([f64; 2]) -> bool| cracked.iter().any(|&c| m.cells[c].nodes().iter().any(|&n| f(m.nodes[n])));
    assert!(touches(&|p| p == [250.0, 250.0]), "no cracked interface at the re-entrant corner");
    // Across at least 90 % of the 250 mm leg: the last interfaces at the left edge still carry
    // the remaining load (132 N at 1 mm), so they need not be at 0.99.
    assert!(touches(&|p| p[0] <= 25.0), "the crack does not cross the leg");
}

/// Petersson's notched beam (span 2000, depth 200, thickness 50 mm, notch 100 mm deep and 4 mm
/// wide) meshed by Gmsh as 2.2, a 20 mm band `CZ` above the notch at 5 mm, 40 mm elsewhere;
/// point groups `Supports`, `Pin`, `Load` and the two lips of the notch mouth.
const NOTCHED_BEAM: &str = r#"# Petersson's notched beam (span 2000, depth 200, thickness 50 mm, notch 100 deep, 4 mm wide at
# mid-span), meshed by Gmsh as 2.2: band CZ (x in [990, 1010], y in [100, 200]) above the notch.
import sys, gmsh
out = sys.argv[1]
gmsh.initialize(); gmsh.option.setNumber("General.Terminal", 0)
gmsh.model.add("nb")
occ = gmsh.model.occ
L, H, a, w, bw = 2000.0, 200.0, 100.0, 4.0, 20.0
left = occ.addRectangle(0, 0, 0, 1000 - bw / 2, H)
bandbot_l = occ.addRectangle(1000 - bw / 2, 0, 0, bw / 2 - w / 2, a)
bandbot_r = occ.addRectangle(1000 + w / 2, 0, 0, bw / 2 - w / 2, a)
band = occ.addRectangle(1000 - bw / 2, a, 0, bw, H - a)
right = occ.addRectangle(1000 + bw / 2, 0, 0, 1000 - bw / 2, H)
pts = [occ.addPoint(x, y, 0) for x, y in [(0, 0), (L, 0), (1000, H)]]
occ.fragment([(2, left)], [(2, bandbot_l), (2, bandbot_r), (2, band), (2, right)] + [(0, p) for p in pts])
occ.synchronize()
surfs = [t for _, t in gmsh.model.getEntities(2)]
def com(t): return occ.getCenterOfMass(2, t)
cz = [t for t in surfs if abs(com(t)[0] - 1000) < 1 and com(t)[1] > a]
gmsh.model.addPhysicalGroup(2, [t for t in surfs if t not in cz], name="Bulk")
gmsh.model.addPhysicalGroup(2, cz, name="CZ")
def pt(x, y): return [t for _, t in gmsh.model.getEntitiesInBoundingBox(x - 0.1, y - 0.1, -1, x + 0.1, y + 0.1, 1, 0)]
gmsh.model.addPhysicalGroup(0, pt(0, 0) + pt(L, 0), name="Supports")
gmsh.model.addPhysicalGroup(0, pt(0, 0), name="Pin")
gmsh.model.addPhysicalGroup(0, pt(1000, H), name="Load")
# the two lips of the notch mouth: the bottom corners of the notch
gmsh.model.addPhysicalGroup(0, pt(1000 - w / 2, 0), name="MouthLeft")
gmsh.model.addPhysicalGroup(0, pt(1000 + w / 2, 0), name="MouthRight")
f = gmsh.model.mesh.field
box = f.add("Box")
for k, v in [("VIn", 5.0), ("VOut", 40.0), ("XMin", 960), ("XMax", 1040), ("YMin", -1), ("YMax", 201), ("Thickness", 150)]:
    f.setNumber(box, k, v)
f.setAsBackgroundMesh(box)
for k in ["Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints", "Mesh.MeshSizeFromCurvature"]:
    gmsh.option.setNumber(k, 0)
gmsh.model.mesh.generate(2)
gmsh.option.setNumber("Mesh.MshFileVersion", 2.2)
gmsh.write(out)
gmsh.finalize()
"#;

const NOTCHED_PREP: &str = r#"[geometry]
kind = "import"
file = "nb.msh"
[cohesive]
zone_sets = ["CZ"]
[output]
plane = "strain"
png = false
"#;

const NOTCHED_RUN: &str = r#"[analysis]
kind = "single"
plane = "strain"
thickness = 50.0
control = "arc_length"
steps = 400

[arc_length]
increment = 0.02
stop_load_fraction = 0.3

[arc_length.relative]
from = "MouthLeft"
to = "MouthRight"
direction = [1.0, 0.0]

[mesh]
file = "nb.inp"

[materials.concrete]
model = "elastic"
E = 30000.0
nu = 0.2

[materials.ligament]
model = "exponential"
sigma_c = 3.3
G_c = 0.137
K0 = 1e5

[assign]
Bulk = "concrete"
CZ = "concrete"
Cohesive = "ligament"

[[bc]]
nset = "Supports"
uy = 0.0

[[bc]]
nset = "Pin"
ux = 0.0

[[load]]
nset = "Load"
fy = -1000.0

[output]
vtk_every = 20
"#;

// Source: Petersson (1981) through code_aster SSNP166, as in structural_notched_beam.rs: peak
// 778 N. Setup: the Gmsh beam above imported as Case II (cohesive elements on every edge of the
// band, exponential law σ_c = 3.3 MPa, G_c = 0.137 N/mm) under CMOD control
// (`[arc_length.relative]` MouthLeft → MouthRight along x) to 30 % of the peak. Expected (issue
// 33): load_displacement.csv has `relative_displacement`, strictly increasing; at the last row it
// equals ux(MouthRight) − ux(MouthLeft) read from the last global VTU (1e-9 relative; the same
// state by another path); that VTU holds one VTK_QUAD per cohesive element of the mesh with
// damage near 1 (≥ 0.99) somewhere in the band; the peak within 10 % of 778 N (a band of
// interfaces lets the crack wander off the straight ligament of the published case: wider than
// the 2.5 % of the straight-ligament tests).
#[test]
fn cmod_controlled_notched_beam_from_gmsh_records_w_and_shows_the_crack() {
    if !python_module_available("gmsh") {
        return;
    }
    let dir = tmpdir("notched-gmsh");
    std::fs::write(dir.join("nb.py"), NOTCHED_BEAM).unwrap();
    std::fs::write(dir.join("prep.toml"), NOTCHED_PREP).unwrap();
    std::fs::write(dir.join("nb.toml"), NOTCHED_RUN).unwrap();
    let o = std::process::Command::new("python3").arg(dir.join("nb.py")).arg(dir.join("nb.msh")).output().unwrap();
    assert!(o.status.success(), "gmsh: {}", String::from_utf8_lossy(&o.stderr));
    let o = bin().args(["mesh", dir.join("prep.toml").to_str().unwrap(), "--out", dir.join("nb.inp").to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "mesh: {}", String::from_utf8_lossy(&o.stderr));
    let mesh = multifrac::io::read_mesh(&dir.join("nb.inp")).unwrap().mesh;
    let cohesive = mesh.cells.iter().filter(|c| matches!(c, Cell::Cohesive4(_))).count();
    let out = dir.join("out");
    let o = bin().args(["run", dir.join("nb.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert!(o.status.success(), "run: {}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("load_displacement.csv")).unwrap();
    assert!(text.starts_with("step,time,displacement,load,relative_displacement\n"));
    let rows = csv(&out.join("load_displacement.csv"));
    assert!(rows.windows(2).all(|w| w[1][4] > w[0][4]), "w does not grow at every step");
    let peak = rows.iter().map(|r| r[3].abs()).fold(0.0, f64::max);
    assert!((peak / 778.0 - 1.0).abs() <= 0.10, "peak {peak} N vs 778 N");
    let pvd = std::fs::read_to_string(out.join("global.pvd")).unwrap();
    let file = pvd.rsplit("file=\"").next().unwrap().split('"').next().unwrap().to_string();
    let last = rows.last().unwrap();
    assert!(file.ends_with(&format!("global_{:05}.vtu", last[0] as usize)), "{file}");
    let vtu = multifrac::io::read_vtu_with_data(&out.join(file)).unwrap();
    let m = &vtu.mesh.mesh;
    let u = vtu.point_data.iter().find(|a| a.name == "displacement").unwrap();
    let mean_ux = |set: &str| {
        let labels: Vec<u64> = mesh.node_set(set).unwrap().iter().map(|&n| mesh.node_labels[n]).collect();
        labels.iter().map(|l| u.values[m.node_labels.iter().position(|x| x == l).unwrap() * u.components]).sum::<f64>() / labels.len() as f64
    };
    let w = mean_ux("MouthRight") - mean_ux("MouthLeft");
    assert!((w - last[4]).abs() <= 1e-9 * last[4].abs(), "w from the VTU {w} vs the CSV {}", last[4]);
    let damage = &vtu.cell_data.iter().find(|a| a.name == "damage").unwrap().values;
    let quads: Vec<usize> = (0..m.num_cells()).filter(|&c| matches!(m.cells[c], Cell::Cohesive4(_))).collect();
    assert_eq!(quads.len(), cohesive);
    let largest = quads.iter().map(|&c| damage[c]).fold(0.0, f64::max);
    assert!(largest >= 0.99, "largest damage {largest}");
}
