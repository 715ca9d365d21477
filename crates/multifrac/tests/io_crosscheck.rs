//! Cross-check against an independent reader: Python `meshio` reads our `.msh` and `.vtu`.
//! Runs when meshio is importable; with MULTIFRAC_CROSSCHECK=1 a missing meshio is a failure.
mod common_io;
use std::path::Path;
use std::process::Command;

use multifrac::io::{write_msh_file, write_vtu, Field};
use multifrac::mesh::{Cell, Mesh};

fn sample_mesh() -> Mesh {
    common_io::sample_mesh(12.5)
}

fn meshio_available() -> bool {
    let ok = Command::new("python3").args(["-c", "import meshio"]).status().map(|s| s.success()).unwrap_or(false);
    if !ok && std::env::var("MULTIFRAC_CROSSCHECK").as_deref() == Ok("1") {
        panic!("MULTIFRAC_CROSSCHECK=1 but `python3 -c \"import meshio\"` fails; install meshio (pip install meshio)");
    }
    if !ok {
        eprintln!("meshio not importable: cross-check not run (set MULTIFRAC_CROSSCHECK=1 to require it)");
    }
    ok
}

/// Runs `script` with the file path as argv[1]; returns stdout lines.
fn python(script: &str, file: &Path) -> Vec<String> {
    let out = Command::new("python3").arg("-c").arg(script).arg(file).output().unwrap();
    assert!(out.status.success(), "meshio failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap().lines().map(str::to_string).collect()
}

const SCRIPT: &str = r#"
import sys, meshio
m = meshio.read(sys.argv[1])
print("points", len(m.points))
for b in m.cells:
    print("cells", b.type, len(b.data))
area = 0.0
for b in m.cells:
    if b.type == "triangle":
        for t in b.data:
            a, c, d = (m.points[i] for i in t)
            area += 0.5 * ((c[0]-a[0])*(d[1]-a[1]) - (d[0]-a[0])*(c[1]-a[1]))
print("area", repr(float(area)))
for name in sorted(m.cell_sets):
    if not name.startswith("gmsh:"):
        print("set", name, sum(len(s) for s in m.cell_sets[name] if s is not None))
for name in sorted(m.point_data):
    print("point_data", name, " ".join(str(v) for v in m.point_data[name].reshape(-1)))
for name in sorted(m.cell_data):
    print("cell_data", name, " ".join(str(v) for block in m.cell_data[name] for v in block.reshape(-1)))
"#;

fn total_area(mesh: &Mesh) -> f64 {
    mesh.cells.iter().filter_map(|c| if let Cell::Tri3(t) = c { Some(mesh.signed_area(*t)) } else { None }).sum()
}

// Source: meshio 5.3.5 (an independent implementation of Gmsh 4.1 and VTK XML). Setup: the
// sample mesh with 3 triangles, 1 cohesive quad, 2 element sets, 1 node set (3 nodes).
// Expected: meshio sees 7 points, 3 triangles, 1 quad, 3 vertices (node-set carriers), the
// sets with their sizes, and the same total signed triangle area to 1e-12 relative (the area
// is recomputed from parsed coordinates: only last-digit rounding may differ).
#[test]
fn meshio_reads_our_msh() {
    if !meshio_available() {
        return;
    }
    let mesh = sample_mesh();
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_crosscheck.msh");
    write_msh_file(&path, &mesh).unwrap();
    let lines = python(SCRIPT, &path);
    let has = |l: &str| lines.iter().any(|x| x == l);
    for expected in ["points 7", "set Phase1 3", "set Cohesive 1", "set Bottom 3"] {
        assert!(has(expected), "{expected} not in {lines:?}");
    }
    let count = |ty: &str| -> usize { lines.iter().filter_map(|l| l.strip_prefix(&format!("cells {ty} "))).map(|n| n.parse::<usize>().unwrap()).sum() };
    assert_eq!((count("triangle"), count("quad"), count("vertex")), (3, 1, 3));
    let area: f64 = lines.iter().find_map(|l| l.strip_prefix("area ")).unwrap().parse().unwrap();
    assert!((area - total_area(&mesh)).abs() <= 1e-12 * total_area(&mesh), "{area}");
}

// Setup: all cells written to .vtu with a 2-vector point field. Expected: meshio sees 7 points,
// 3 triangles and 1 quad; our label arrays (point and cell) equal the mesh labels; set:Phase1
// flags the three triangles; the padded displacement has 21 values with zero z.
#[test]
fn meshio_reads_our_vtu() {
    if !meshio_available() {
        return;
    }
    let mesh = sample_mesh();
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_crosscheck.vtu");
    let u: Vec<f64> = (0..14).map(|k| k as f64 + 0.5).collect();
    let all: Vec<usize> = (0..4).collect();
    write_vtu(&path, &mesh, &all, &[Field { name: "displacement", components: 2, values: &u }], &[]).unwrap();
    let lines = python(SCRIPT, &path);
    let has = |l: &str| lines.iter().any(|x| x == l);
    for expected in [
        "points 7",
        "cells triangle 1",
        "cells quad 1",
        "cells triangle 2",
        "point_data label 1001 5 77 3 900 12 4",
        "cell_data label 40 2 1000000 8",
        "cell_data set:Phase1 1 0 1 1",
        "point_data nset:Bottom 1 1 0 0 0 1 0",
    ] {
        assert!(has(expected), "{expected} not in {lines:?}");
    }
    let disp = lines.iter().find_map(|l| l.strip_prefix("point_data displacement ")).unwrap();
    let values: Vec<f64> = disp.split_whitespace().map(|v| v.parse().unwrap()).collect();
    assert_eq!(values.len(), 21);
    for (k, t) in values.chunks(3).enumerate() {
        assert_eq!(t, [u[2 * k], u[2 * k + 1], 0.0]);
    }
}
