//! The mesher's and the cohesive insertion's failures are typed: each names the particle or the
//! labels at fault with the numbers that make it fail. Expected values are read off the inputs
//! built here (particles numbered from 1 in input order, labels as given).
use multifrac::mesh::{Cell, Mesh};
use multifrac_pre::cohesive::{insert_cohesive, CohesiveConfig};
use multifrac_pre::error::{InputMeshProblem, MeshingFailure, PreError};
use multifrac_pre::geometry::Rect;
use multifrac_pre::mesher::{mesh_geometry, Geometry, MeshConfig};
use std::collections::BTreeMap;

fn square(c: [f64; 2], h: f64) -> Vec<[f64; 2]> {
    vec![[c[0] - h, c[1] - h], [c[0] + h, c[1] - h], [c[0] + h, c[1] + h], [c[0] - h, c[1] + h]]
}

fn mesh_error(particles: Vec<Vec<[f64; 2]>>) -> PreError {
    let geo = Geometry { rect: Rect::new(1.0, 1.0), particles };
    mesh_geometry(&geo, &MeshConfig::new(0.1)).unwrap_err()
}

#[test]
fn a_particle_with_two_vertices_is_named() {
    let e = mesh_error(vec![square([0.3, 0.3], 0.1), vec![[0.6, 0.6], [0.7, 0.7]]]);
    assert!(matches!(e, PreError::Mesh(MeshingFailure::TooFewVertices { particle: 2, vertices: 2 })), "{e:?}");
}

#[test]
fn a_vertex_outside_the_rve_is_named_with_its_position() {
    // The second vertex of the first particle lies at x = 1.2 > 1.
    let e = mesh_error(vec![vec![[0.8, 0.4], [1.2, 0.4], [0.9, 0.6]]]);
    assert!(matches!(e, PreError::Mesh(MeshingFailure::VertexOutside { particle: 1, at }) if at == [1.2, 0.4]), "{e:?}");
}

/// Two triangles on the unit square plus `extra` cells, labels 11, 12, … and nodes 101…104.
fn two_triangles(extra: Vec<Cell>, extra_nodes: Vec<[f64; 2]>) -> Mesh {
    let mut nodes = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    nodes.extend(extra_nodes);
    let mut cells = vec![Cell::Tri3([0, 1, 2]), Cell::Tri3([0, 2, 3])];
    cells.extend(extra);
    let n = cells.len();
    Mesh {
        node_labels: (101..101 + nodes.len() as u64).collect(),
        nodes,
        cell_labels: (11..11 + n as u64).collect(),
        cells,
        node_sets: BTreeMap::new(),
        element_sets: BTreeMap::from([("Phase1".to_string(), (0..n).collect())]),
    }
}

#[test]
fn insertion_into_a_mesh_with_a_cohesive_element_names_it() {
    let mesh = two_triangles(vec![Cell::Cohesive4([0, 1, 1, 0])], vec![]);
    let e = insert_cohesive(&mesh, &CohesiveConfig::default()).unwrap_err();
    assert!(matches!(e, PreError::InvalidMesh(InputMeshProblem::AlreadyCohesive { label: 13 })), "{e:?}");
}

#[test]
fn an_edge_of_three_triangles_is_named_by_its_node_labels() {
    // A third triangle on the diagonal 0–2 (labels 101–103), folded over the square.
    let mesh = two_triangles(vec![Cell::Tri3([0, 2, 4])], vec![[2.0, 0.5]]);
    let e = insert_cohesive(&mesh, &CohesiveConfig::default()).unwrap_err();
    assert!(matches!(e, PreError::InvalidMesh(InputMeshProblem::NonManifoldEdge { a: 101, b: 103, triangles: 3 })), "{e:?}");
}
