//! `Mesh::validate` on in-memory meshes (as the preprocessor builds them): every defect is an
//! error naming the label and what was expected; clockwise triangles are warnings.
use multifrac::mesh::{Cell, Mesh, MeshError, Warning};

fn square() -> Mesh {
    let mut m = Mesh {
        nodes: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        node_labels: vec![11, 12, 13, 14],
        cells: vec![Cell::Tri3([0, 1, 2]), Cell::Tri3([0, 2, 3])],
        cell_labels: vec![21, 22],
        ..Mesh::default()
    };
    m.node_sets.insert("Left".into(), vec![0, 3]);
    m.element_sets.insert("Bulk".into(), vec![0, 1]);
    m
}

fn error(m: &Mesh) -> String {
    match m.validate() {
        Ok(w) => panic!("expected an error, got warnings {w:?}"),
        Err(e) => e.to_string(),
    }
}

fn assert_has(message: &str, parts: &[&str]) {
    for p in parts {
        assert!(message.contains(p), "message {message:?} lacks {p:?}");
    }
}

// Source: docs/method.md §1 (triangles counter-clockwise). Setup: triangle 22 clockwise. Expected: validate warns (label 22, not
// reoriented); orient_triangles flips exactly that cell, after which there is no warning.
#[test]
fn clockwise_is_a_warning_and_orient_fixes_it() {
    let mut m = square();
    m.cells[1] = Cell::Tri3([0, 3, 2]);
    let w = m.validate().unwrap();
    assert_eq!(w.len(), 1);
    assert!(matches!(w[0], Warning::Clockwise { label: 22, reoriented: false, .. }));
    assert_has(&w[0].to_string(), &["mesh", "triangle 22", "expected counter-clockwise"]);
    assert_eq!(m.orient_triangles(), vec![1]);
    assert!(m.validate().unwrap().is_empty());
}

#[test]
fn every_defect_names_its_label() {
    let mut m = square();
    m.nodes[2] = [0.5, 0.0];
    assert_has(&error(&m), &["triangle 21", "zero area", "expected"]);

    let mut m = square();
    m.cells[1] = Cell::Tri3([0, 2, 7]);
    assert_has(&error(&m), &["element 22", "node index 7", "expected node indices below 4"]);

    let mut m = square();
    m.node_labels[3] = 12;
    assert!(matches!(m.validate(), Err(MeshError::DuplicateLabel { label: 12, kind: "node", .. })));
    assert_has(&error(&m), &["node label 12 is defined twice", "expected unique"]);

    let mut m = square();
    m.cell_labels[1] = 0;
    assert_has(&error(&m), &["element label 0", "expected positive labels"]);

    let mut m = square();
    m.node_labels.pop();
    assert_has(&error(&m), &["3 node labels for 4 nodes", "expected one label per node"]);

    let mut m = square();
    m.element_sets.insert("Empty".into(), vec![]);
    assert_has(&error(&m), &["element set 'Empty' is empty", "expected at least one"]);

    let mut m = square();
    m.node_sets.insert("Far".into(), vec![9]);
    assert_has(&error(&m), &["node set 'Far' contains index 9", "expected indices below 4"]);

    let mut m = square();
    m.node_sets.insert("Unsorted".into(), vec![2, 1]);
    assert_has(&error(&m), &["'Unsorted' is not sorted", "expected sorted, unique"]);

    let mut m = square();
    m.element_sets.insert("BULK".into(), vec![0]);
    assert_has(&error(&m), &["'BULK' and 'Bulk' differ only in case", "expected set names unique"]);

    let mut m = square();
    m.node_sets.insert("a,b".into(), vec![0]);
    assert_has(&error(&m), &["node set name \"a,b\"", "expected a non-empty name"]);

    let mut m = square();
    m.nodes[1] = [f64::NAN, 0.0];
    assert_has(&error(&m), &["node 12 has coordinates (NaN, 0)", "expected finite"]);
}

// Source: COH2D4 convention (node 4 faces 1, node 3 faces 2). Setup: a cohesive element 30 on
// the edge 11–12 with duplicated nodes; then node 3 (label 16) moved 1e-3 off node 2 (face
// length 1, tolerance 1e-6); then a face of zero length. Expected: ok; pair error naming 12
// and 16; zero-length error naming 30.
#[test]
fn cohesive_checks() {
    let mut m = square();
    m.nodes.extend([[1.0, 0.0], [0.0, 0.0]]);
    m.node_labels.extend([16, 15]);
    m.cells.push(Cell::Cohesive4([0, 1, 4, 5]));
    m.cell_labels.push(30);
    assert!(m.validate().unwrap().is_empty());
    let mut off = m.clone();
    off.nodes[4] = [1.0, 1e-3];
    assert_has(&error(&off), &["cohesive element 30", "nodes 12 and 16", "expected coincident"]);
    let mut zero = m.clone();
    zero.cells[2] = Cell::Cohesive4([0, 5, 5, 0]);
    assert_has(&error(&zero), &["cohesive element 30 has zero length", "nodes 11 and 15"]);
}
