//! The committed mesh of `examples/notched_beam` is the Petersson beam of
//! `structural_notched_beam.rs` (same builder, same parameters), so the example runs the
//! verified model. Source: `common_struct::notched_beam`; expected: identical nodes, cells,
//! labels and sets after the `.inp` round trip (coordinates to the 1e-9 mm the writer keeps).
//! Regenerate with `MULTIFRAC_WRITE_EXAMPLES=1 cargo test --release -p multifrac --test
//! structural_examples` (which writes the file and fails), then rerun without the variable.
mod common_struct;
use multifrac::io::{read_mesh, write_inp_file};
use multifrac::voigt::Plane;
use std::path::PathBuf;

#[test]
fn notched_beam_example_mesh_is_the_verified_beam() {
    let mesh = common_struct::notched_beam(2000.0, 200.0, 100.0, 5.0, 100.0, 1.2, 50.0, 3).mesh;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/notched_beam/beam.inp");
    // Regenerating is never a pass: the test writes the file and fails, and the rerun without
    // the variable compares the committed file like any other run.
    if std::env::var_os("MULTIFRAC_WRITE_EXAMPLES").is_some() {
        write_inp_file(&path, &mesh, Plane::Strain).unwrap();
        panic!("wrote {}; rerun without MULTIFRAC_WRITE_EXAMPLES to check it", path.display());
    }
    let committed = read_mesh(&path).unwrap().mesh;
    assert_eq!(committed.cells, mesh.cells);
    assert_eq!(committed.cell_labels, mesh.cell_labels);
    assert_eq!(committed.node_labels, mesh.node_labels);
    assert_eq!(committed.node_sets, mesh.node_sets);
    assert_eq!(committed.element_sets, mesh.element_sets);
    assert_eq!(committed.nodes.len(), mesh.nodes.len());
    for (a, b) in committed.nodes.iter().zip(&mesh.nodes) {
        assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9, "{a:?} vs {b:?}");
    }
}
