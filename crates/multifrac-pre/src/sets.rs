//! Boundary node sets of a rectangular domain, by coordinate, so every duplicate created by
//! cohesive insertion is included.
use crate::geometry::Rect;
use multifrac::mesh::Mesh;

/// Adds `Left`, `Right`, `Bottom`, `Top` and the corner sets `BottomLeft`, `BottomRight`,
/// `TopRight`, `TopLeft` (all nodes within `tol` of the side or corner of `rect`), each only when
/// it has members. Replaces sets of the same names (a generated or joined mesh recomputes them
/// on its final nodes).
pub fn add_boundary_sets(mesh: &mut Mesh, rect: &Rect, tol: f64) {
    for (name, s) in boundary_sets(mesh, rect, tol) {
        if !s.is_empty() {
            mesh.node_sets.insert(name.to_string(), s);
        }
    }
}

/// [`add_boundary_sets`] for an imported mesh of any shape (Case II): `rect` is its bounding
/// box, a set is made only where it has nodes (an L-panel has no node at one corner, a disk
/// none at any), and a set the mesh brings under one of those names (a Gmsh physical group, an
/// Abaqus `*Nset`) is kept as it is.
pub fn add_missing_boundary_sets(mesh: &mut Mesh, rect: &Rect, tol: f64) {
    for (name, s) in boundary_sets(mesh, rect, tol) {
        if !s.is_empty() && !mesh.node_sets.contains_key(name) {
            mesh.node_sets.insert(name.to_string(), s);
        }
    }
}

/// The side and corner node sets of `rect` by coordinate, possibly empty.
fn boundary_sets(mesh: &Mesh, rect: &Rect, tol: f64) -> [(&'static str, Vec<usize>); 8] {
    let near = |a: f64, b: f64| (a - b).abs() <= tol;
    let select = |f: &dyn Fn([f64; 2]) -> bool| -> Vec<usize> { mesh.nodes.iter().enumerate().filter(|(_, p)| f(**p)).map(|(i, _)| i).collect() };
    [
        ("Left", select(&|p| near(p[0], rect.x0))),
        ("Right", select(&|p| near(p[0], rect.x1))),
        ("Bottom", select(&|p| near(p[1], rect.y0))),
        ("Top", select(&|p| near(p[1], rect.y1))),
        ("BottomLeft", select(&|p| near(p[0], rect.x0) && near(p[1], rect.y0))),
        ("BottomRight", select(&|p| near(p[0], rect.x1) && near(p[1], rect.y0))),
        ("TopRight", select(&|p| near(p[0], rect.x1) && near(p[1], rect.y1))),
        ("TopLeft", select(&|p| near(p[0], rect.x0) && near(p[1], rect.y1))),
    ]
}

/// Bounding rectangle of the mesh nodes.
pub fn bounding_rect(mesh: &Mesh) -> Rect {
    let b = crate::geometry::bbox(&mesh.nodes);
    Rect { x0: b[0], y0: b[1], x1: b[2], y1: b[3] }
}
