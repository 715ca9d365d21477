//! The small mixed mesh the I/O tests round-trip: non-consecutive labels, duplicate
//! (coincident) nodes joined by a cohesive element, an extreme coordinate, node and element
//! sets. Each test adds the sets its format must carry.
use multifrac::mesh::{Cell, Mesh};

/// The mesh; `far_y` is the y coordinate of the last node (large to test number formatting,
/// moderate where an external reader's precision matters).
pub fn sample_mesh(far_y: f64) -> Mesh {
    let mut m = Mesh {
        nodes: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.5, 1.0 / 3.0], [0.5, -0.1], [1e-7, far_y]],
        node_labels: vec![1001, 5, 77, 3, 900, 12, 4],
        cells: vec![Cell::Tri3([3, 2, 4]), Cell::Cohesive4([0, 1, 2, 3]), Cell::Tri3([0, 5, 1]), Cell::Tri3([4, 2, 6])],
        cell_labels: vec![40, 2, 1_000_000, 8],
        ..Mesh::default()
    };
    m.node_sets.insert("Bottom".into(), vec![0, 1, 5]);
    m.element_sets.insert("Phase1".into(), vec![0, 2, 3]);
    m.element_sets.insert("Cohesive".into(), vec![1]);
    m
}
