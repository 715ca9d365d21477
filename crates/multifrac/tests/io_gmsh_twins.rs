//! Cross-check against Gmsh itself (issue 33): Gmsh (the `gmsh` Python package) meshes one model
//! and writes it three times, as 2.2 ASCII, 2.2 binary and 4.1 ASCII; our reader must give the
//! same mesh from the three (the binary one as the ASCII 2.2 one, coordinates to the 16 digits
//! Gmsh's ASCII keeps, in every test). Runs when `import gmsh` works; with MULTIFRAC_CROSSCHECK=1 (`.ci/run`, which
//! installs gmsh) a missing gmsh is a failure instead of a skip.
use std::path::Path;
use std::process::Command;

use multifrac::io::read_mesh;
use multifrac::mesh::Mesh;

fn gmsh_available() -> bool {
    let ok = Command::new("python3").args(["-c", "import gmsh"]).status().map(|s| s.success()).unwrap_or(false);
    if !ok && std::env::var("MULTIFRAC_CROSSCHECK").as_deref() == Ok("1") {
        panic!("MULTIFRAC_CROSSCHECK=1 but `python3 -c \"import gmsh\"` fails; install gmsh (pip install gmsh)");
    }
    if !ok {
        eprintln!("gmsh not importable: Gmsh twin cross-check not run (set MULTIFRAC_CROSSCHECK=1 to require it)");
    }
    ok
}

/// A 4 × 4 plate of three stacked surfaces (fragments: shared curves, a conforming mesh), the
/// middle one a band y ∈ [1.5, 2.5]; physical curve `Bottom` (y = 0) and point `Pin` (origin).
/// `multi`: surfaces `Phase1` = all three and `CZ` = the band (the band is in two groups);
/// otherwise `Matrix` = the outer two and `CZ` = the band (each surface in one group).
const SCRIPT: &str = r#"
import sys, gmsh
out, multi = sys.argv[1], sys.argv[2] == "1"
gmsh.initialize(); gmsh.option.setNumber("General.Terminal", 0)
gmsh.model.add("band")
occ = gmsh.model.occ
low = occ.addRectangle(0, 0, 0, 4, 1.5)
band = occ.addRectangle(0, 1.5, 0, 4, 1)
high = occ.addRectangle(0, 2.5, 0, 4, 1.5)
occ.fragment([(2, low)], [(2, band), (2, high)])
occ.synchronize()
surfs = sorted(t for d, t in gmsh.model.getEntities(2))
band_s = [t for t in surfs if 1.5 < occ.getCenterOfMass(2, t)[1] < 2.5]
rest = [t for t in surfs if t not in band_s]
if multi:
    gmsh.model.addPhysicalGroup(2, surfs, name="Phase1")
else:
    gmsh.model.addPhysicalGroup(2, rest, name="Matrix")
gmsh.model.addPhysicalGroup(2, band_s, name="CZ")
bottom = [t for d, t in gmsh.model.getEntitiesInBoundingBox(-0.1, -0.1, -0.1, 4.1, 0.1, 0.1, 1)]
gmsh.model.addPhysicalGroup(1, bottom, name="Bottom")
pin = [t for d, t in gmsh.model.getEntitiesInBoundingBox(-0.1, -0.1, -0.1, 0.1, 0.1, 0.1, 0)]
gmsh.model.addPhysicalGroup(0, pin, name="Pin")
gmsh.option.setNumber("Mesh.MeshSizeMax", 0.4)
gmsh.model.mesh.generate(2)
gmsh.option.setNumber("Mesh.MshFileVersion", 2.2); gmsh.write(out + "/twin22.msh")
gmsh.option.setNumber("Mesh.Binary", 1); gmsh.write(out + "/twin22b.msh"); gmsh.option.setNumber("Mesh.Binary", 0)
gmsh.option.setNumber("Mesh.MshFileVersion", 4.1); gmsh.write(out + "/twin41.msh")
gmsh.finalize()
"#;

fn twins(name: &str, multi: bool) -> (Mesh, Mesh) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("gmsh_twins_{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    let o = Command::new("python3").arg("-c").arg(SCRIPT).arg(&dir).arg(if multi { "1" } else { "0" }).output().unwrap();
    assert!(o.status.success(), "gmsh failed: {}", String::from_utf8_lossy(&o.stderr));
    let v22 = std::fs::read_to_string(dir.join("twin22.msh")).unwrap();
    assert!(v22.starts_with("$MeshFormat\n2.2 0 8"), "not a 2.2 file");
    let binary = read_mesh(&dir.join("twin22b.msh")).unwrap().mesh;
    let ascii = read_mesh(&dir.join("twin22.msh")).unwrap().mesh;
    // Gmsh's ASCII files round coordinates to 16 significant digits (1.2000000000000002 is
    // written 1.2); its binary file has them exactly. Everything else is equal.
    assert_eq!(binary.nodes.len(), ascii.nodes.len());
    for (b, a) in binary.nodes.iter().zip(&ascii.nodes) {
        assert!((0..2).all(|k| (b[k] - a[k]).abs() <= 1e-15 * b[k].abs().max(1.0)), "binary {b:?} vs ASCII {a:?}");
    }
    assert_eq!(Mesh { nodes: ascii.nodes.clone(), ..binary }, ascii, "Gmsh's binary 2.2 file differs from its ASCII 2.2 file");
    (ascii, read_mesh(&dir.join("twin41.msh")).unwrap().mesh)
}

/// Counts of `m` for failure messages: nodes, cells, and each set's size.
fn summary(m: &Mesh) -> String {
    let sets = |s: &std::collections::BTreeMap<String, Vec<usize>>| s.iter().map(|(k, v)| format!("{k}: {}", v.len())).collect::<Vec<_>>().join(", ");
    format!("{} nodes, {} cells, element sets [{}], node sets [{}]", m.num_nodes(), m.num_cells(), sets(&m.element_sets), sets(&m.node_sets))
}

// Source: Gmsh 4.15 writes both files from one mesh. Setup: the plate, each surface in one
// physical group. Expected: the 2.2 and 4.1 files read to identical meshes — nodes, labels,
// cells in order with their labels, element sets Matrix and CZ, node sets Bottom (the nodes of
// the y = 0 curve) and Pin (the origin) — and every triangle is in exactly one of the two sets.
#[test]
fn gmsh22_and_41_twins_read_alike() {
    if !gmsh_available() {
        return;
    }
    let (a, b) = twins("single", false);
    assert_eq!(a, b, "2.2 and 4.1 twins differ: {} vs {}", summary(&a), summary(&b));
    let (matrix, cz) = (a.element_set("Matrix").unwrap(), a.element_set("CZ").unwrap());
    assert_eq!(matrix.len() + cz.len(), a.num_cells());
    assert!(a.node_set("Bottom").unwrap().iter().all(|&n| a.nodes[n][1] == 0.0));
    assert_eq!(a.node_set("Pin").map(|p| p.iter().map(|&n| a.nodes[n]).collect::<Vec<_>>()), Some(vec![[0.0, 0.0]]));
}

// Source: as above, with the band in two physical groups, which Gmsh 2.2 writes as two copies of
// each band triangle under new element numbers (Gmsh 4.1: one element, its entity in both
// groups). Expected: the same nodes, cells (order and connectivity) and sets from both files —
// `Phase1` = every cell, `CZ` = the band's — and no doubled triangle; only the cell labels
// differ, because Gmsh numbers the 2.2 copies: the 2.2 labels are its first copies' numbers,
// increasing in file order.
#[test]
fn gmsh22_copies_of_multi_group_elements_are_one_cell() {
    if !gmsh_available() {
        return;
    }
    let (a, b) = twins("multi", true);
    assert_eq!(Mesh { cell_labels: b.cell_labels.clone(), ..a.clone() }, b, "{} vs {}", summary(&a), summary(&b));
    assert_eq!(a.element_set("Phase1").unwrap().len(), a.num_cells());
    assert!(!a.element_set("CZ").unwrap().is_empty() && a.element_set("CZ").unwrap().len() < a.num_cells());
    assert!(a.cell_labels.windows(2).all(|w| w[0] < w[1]));
}
