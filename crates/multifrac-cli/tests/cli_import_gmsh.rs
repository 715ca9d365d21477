//! Issue 33's benchmark end to end: Winkler's L-panel meshed by Gmsh (`examples/l_panel/lpanel.py`,
//! the `gmsh` Python package, written as Gmsh 2.2), imported as Case II with a cohesive `CZ` band
//! (`prep.toml`) and run under displacement control (`lpanel.toml`). Runs when `import gmsh`
//! works; with MULTIFRAC_CROSSCHECK=1 (`.ci/run`, which installs gmsh 4.15.2) a missing gmsh fails.
//!
//! Source: Winkler, Hofstetter & Lehar (2004), as quoted in issue 33: peak 7.22 kN at 0.21 mm,
//! 2.48 kN at 0.5 mm. Expected (the acceptance, not our own output): the import succeeds
//! although the bounding box's lower-right corner has no node (no `BottomRight` set; `Fixed` and
//! `Load` from the Gmsh groups kept); the run completes; the peak is within 15 % of 7.22 kN (the
//! tolerance of the issue: a cohesive band on a 10 mm mesh with a bilinear law, against a test);
//! the load has fallen below half the peak by 0.5 mm; the last global VTU shows the crack as
//! cohesive cells at damage ≥ 0.99 from the re-entrant corner (250, 250) across at least 90 % of
//! the 250 mm leg (to x ≤ 25 mm).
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
