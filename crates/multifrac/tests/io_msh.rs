//! Gmsh `.msh` 4.1 ASCII reader and writer: a Gmsh-style fixture, round trips, errors with
//! file:line and label, no panics on malformed input.
mod common_io;
use std::path::Path;

use multifrac::io::{parse_msh, read_mesh, read_msh, write_mesh, write_msh, Warning};
use multifrac::mesh::{Cell, Mesh};
use multifrac::voigt::Plane;

fn fixture() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gmsh_square.msh")).unwrap()
}

fn assert_has(message: &str, parts: &[&str]) {
    for p in parts {
        assert!(message.contains(p), "message {message:?} lacks {p:?}");
    }
}

fn error(text: &str) -> String {
    match parse_msh(text, "t.msh") {
        Ok(m) => panic!("expected an error, got {} cells", m.mesh.num_cells()),
        Err(e) => e.to_string(),
    }
}

// Source: Gmsh 4.1 format reference (entities, node blocks per entity, point/line/triangle
// elements) and meshio 5.3.5, which reads this fixture as 6 points, 1 vertex, 2 lines,
// 5 triangles with sets Corner, Left, Domain. Setup: unit square, centre node, a mid-node on
// the left curve. Expected: nodes in file order with their tags, 5 triangles, Domain = all
// cells, Left = the nodes of the two line elements, Corner = the point element's node.
#[test]
fn reads_gmsh_style_file() {
    let read = read_msh(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gmsh_square.msh")).unwrap();
    let m = &read.mesh;
    assert_eq!(m.node_labels, vec![1, 2, 3, 4, 6, 5]);
    assert_eq!(m.nodes[4], [0.0, 0.5]);
    assert_eq!(m.cell_labels, vec![4, 5, 6, 7, 8]);
    assert_eq!(m.cells[0], Cell::Tri3([0, 1, 5]));
    assert_eq!(m.element_set("Domain"), Some(&[0, 1, 2, 3, 4][..]));
    assert_eq!(m.node_set("Left"), Some(&[0, 3, 4][..]));
    assert_eq!(m.node_set("Corner"), Some(&[0][..]));
    assert_eq!(read.plane, None);
    assert!(read.warnings.is_empty());
}

fn sample_mesh() -> Mesh {
    let mut m = common_io::sample_mesh(12345.678);
    m.node_sets.insert("Left".into(), vec![0, 3]);
    m.node_sets.insert("Top Row".into(), vec![4]);
    m.element_sets.insert("All".into(), vec![0, 1, 2, 3]);
    m
}

// Source: round trips preserve the mesh. Setup: non-contiguous labels, interleaved triangle/cohesive
// cells, overlapping element sets, overlapping node sets, a name with a space, a node in no
// set. Expected: read(write(mesh)) == mesh exactly; the fixture also survives read → write →
// read unchanged.
#[test]
fn round_trip_preserves_everything() {
    let mesh = sample_mesh();
    let mut buf = Vec::new();
    write_msh(&mesh, &mut buf).unwrap();
    let back = parse_msh(&String::from_utf8(buf).unwrap(), "w.msh").unwrap();
    assert_eq!(back.mesh, mesh);
    let first = parse_msh(&fixture(), "f.msh").unwrap().mesh;
    let mut buf = Vec::new();
    write_msh(&first, &mut buf).unwrap();
    assert_eq!(parse_msh(&String::from_utf8(buf).unwrap(), "w.msh").unwrap().mesh, first);
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_msh_round_trip.MSH");
    write_mesh(&path, &mesh, Plane::Strain).unwrap();
    assert_eq!(read_mesh(&path).unwrap().mesh, mesh);
}

/// The fixture with `from` replaced by `to` (which must occur exactly once).
fn edited(from: &str, to: &str) -> String {
    let f = fixture();
    assert_eq!(f.matches(from).count(), 1, "{from:?}");
    f.replace(from, to)
}

// Source: docs/method.md §1 (triangles counter-clockwise). Setup: triangle 5 (line 52) written clockwise as 2 5 3.
// Expected: reoriented, warning names t.msh:48 and triangle 5.
#[test]
fn clockwise_triangle_is_reoriented_with_warning() {
    let read = parse_msh(&edited("\n5 2 3 5\n", "\n5 2 5 3\n"), "t.msh").unwrap();
    assert_eq!(read.warnings.len(), 1);
    assert!(matches!(read.warnings[0], Warning::Clockwise { label: 5, reoriented: true, .. }));
    assert_has(&read.warnings[0].to_string(), &["t.msh:52", "triangle 5"]);
    assert!(
        read.mesh.signed_area(match read.mesh.cells[1] {
            Cell::Tri3(t) => t,
            Cell::Cohesive4(_) => unreachable!(),
        }) > 0.0
    );
}

// Validation and format errors: each names file:line, the label or token, and what was expected.
#[test]
fn errors_name_line_label_and_expectation() {
    // Triangle 6 (line 53) made collinear: nodes 3, 5 and 1 lie on the diagonal.
    assert_has(&error(&edited("\n6 3 4 5\n", "\n6 3 5 1\n")), &["t.msh:53", "triangle 6", "zero area", "expected"]);
    assert_has(&error(&edited("\n7 4 6 5\n", "\n7 4 6 9\n")), &["t.msh:54", "element 7", "undefined node 9", "expected"]);
    // Node 6 relabelled 2: duplicate of the node on line 28.
    assert_has(&error(&edited("\n1 4 0 1\n6\n", "\n1 4 0 1\n2\n")), &["t.msh:37", "node label 2", "first at t.msh:28", "expected unique"]);
    assert_has(&error(&edited("\n8 6 1 5\n", "\n4 6 1 5\n")), &["t.msh:55", "element label 4", "first at t.msh:51", "expected unique"]);
    // A line element on the Left curve naming an undefined node.
    assert_has(&error(&edited("\n3 6 1\n", "\n3 6 99\n")), &["t.msh:49", "node set 'Left'", "node 99", "expected"]);
    assert_has(&error(&edited("4.1 0 8", "2.2 0 8")), &["t.msh:2", "version 2.2", "expected version 4.1"]);
    assert_has(&error(&edited("4.1 0 8", "4.1 1 8")), &["t.msh:2", "file type 1", "ASCII"]);
    assert_has(&error(&edited("\n2 1 2 5\n", "\n2 1 4 5\n")), &["t.msh:50", "element type 4", "expected 1 (line), 2 (triangle)"]);
    assert_has(&error(&edited("\n0.5 0.5 0\n", "\n0.5 x 0\n")), &["t.msh:41", "'x' as y coordinate", "expected a finite number"]);
    assert_has(&error(&edited("\n0.5 0.5 0\n", "\n0.5 0.5 3\n")), &["t.msh:41", "node 5 has z = 3", "expected a 2D mesh"]);
    assert_has(&error(&edited("3 8 1 8", "4 8 1 8")), &["t.msh:56", "section ends before", "entity dimension"]);
    assert_has(&error(&edited("2 1 2 5", "2 1 2 50")), &["t.msh:50", "number of elements in block 50", "expected"]);
    assert_has(&error(&edited("$EndNodes\n", "")), &["t.msh:22", "$Nodes without end", "expected $EndNodes"]);
    assert_has(&error(&edited("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n", "")), &["t.msh:1", "no $MeshFormat", "expected"]);
    assert_has(&error("garbage\n"), &["t.msh:1", "'garbage' outside a section", "expected a section start"]);
    assert_has(&error("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n"), &["t.msh:1", "no $Nodes", "expected $Nodes"]);
    assert_has(&error(&edited("2 \"Domain\"", "2 Domain")), &["t.msh:8", "physical name row", "expected dim tag \"name\""]);
}

// Source: COH2D4 convention. Setup: a quad (type 3) whose nodes 1↔4 are 1e-3 apart on a face of
// length 1. Expected: pair-mismatch error naming the line and label 9.
#[test]
fn cohesive_quad_pairs_are_checked() {
    let text = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 4 1 4\n2 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n1 0 0\n0 0.001 0\n$EndNodes\n$Elements\n1 1 9 9\n2 1 3 1\n9 1 2 3 4\n$EndElements\n";
    assert_has(&error(text), &["t.msh:19", "cohesive element 9", "nodes 1 and 4", "expected coincident"]);
    let ok = parse_msh(&text.replace("0 0.001 0", "0 0 0"), "t.msh").unwrap();
    assert_eq!(ok.mesh.cells, vec![Cell::Cohesive4([0, 1, 2, 3])]);
}

// Robustness: every prefix of the fixture and of a written file, and each line deleted or
// garbled, gives Ok or Err — never a panic, never a huge allocation.
#[test]
fn malformed_variants_never_panic() {
    let mut buf = Vec::new();
    write_msh(&sample_mesh(), &mut buf).unwrap();
    for full in [fixture(), String::from_utf8(buf).unwrap()] {
        for cut in 0..full.len() {
            let _ = parse_msh(&full[..cut], "p.msh");
        }
        let lines: Vec<&str> = full.lines().collect();
        for k in 0..lines.len() {
            let mut dropped = lines.clone();
            dropped.remove(k);
            let _ = parse_msh(&dropped.join("\n"), "p.msh");
            let mut garbled = lines.clone();
            let g = format!("{} 99999999999999999999 -1 \"", lines[k]);
            garbled[k] = &g;
            let _ = parse_msh(&garbled.join("\n"), "p.msh");
        }
    }
}
