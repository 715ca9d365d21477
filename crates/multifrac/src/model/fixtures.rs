//! Small models the unit tests of `model`'s modules share.
use super::{CellRole, Model, ModelSpec};
use crate::assembly::Pattern;
use crate::material::{BulkLaw, CohesiveLaw};
use crate::mesh::{Cell, Mesh};
use crate::voigt::Plane;
use std::sync::Arc;

/// Two sheared quadrilaterals (two elastic CSTs each, two materials) joined by one cohesive
/// element of `law` between nodes 2, 1 (bottom) and 4, 7 (top), the coordinates scaled by
/// `scale`; `node_map` (periodic ties) maps nodes onto their masters.
pub(super) fn two_blocks(scale: f64, law: CohesiveLaw, node_map: Option<Vec<usize>>) -> Model {
    let mesh = Mesh {
        nodes: [[0.0, 0.0], [1.0, 0.1], [1.2, 1.0], [0.0, 0.9], [1.0, 0.1], [2.1, 0.0], [2.0, 1.1], [1.2, 1.0]].map(|[x, y]| [scale * x, scale * y]).to_vec(),
        node_labels: (1..=8).collect(),
        cells: vec![Cell::Tri3([0, 1, 2]), Cell::Tri3([0, 2, 3]), Cell::Tri3([4, 5, 6]), Cell::Tri3([4, 6, 7]), Cell::Cohesive4([2, 1, 4, 7])],
        cell_labels: (1..=5).collect(),
        ..Default::default()
    };
    let pattern = node_map.map(|map| Arc::new(Pattern::with_node_map(&mesh, map)));
    let roles = vec![CellRole::Bulk(0), CellRole::Bulk(1), CellRole::Bulk(0), CellRole::Bulk(1), CellRole::Cohesive(0)];
    let bulk = vec![BulkLaw::elastic(3.0e3, 0.3).unwrap(), BulkLaw::elastic(0.7e3, 0.1).unwrap()];
    Model::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 0.4, bulk_laws: bulk, cohesive_laws: vec![law], roles }, pattern).unwrap()
}
