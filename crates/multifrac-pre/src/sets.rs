//! Boundary node sets of a rectangular domain, by coordinate, so every duplicate created by
//! cohesive insertion is included.
use crate::geometry::Rect;
use multifrac::mesh::Mesh;

/// Adds `Left`, `Right`, `Bottom`, `Top` and the corner sets `BottomLeft`, `BottomRight`,
/// `TopRight`, `TopLeft` (all nodes within `tol` of the side or corner of `rect`, the bounding
/// box), each only when it has members: a mesh of any shape (an L-panel has no node at one
/// corner, a disk none at any) gets the sets it can have. A set the mesh already has (an
/// imported mesh's Gmsh physical group or Abaqus `*Nset` of that name) is kept as it is.
pub fn add_boundary_sets(mesh: &mut Mesh, rect: &Rect, tol: f64) {
    let near = |a: f64, b: f64| (a - b).abs() <= tol;
    let select = |f: &dyn Fn([f64; 2]) -> bool| -> Vec<usize> { mesh.nodes.iter().enumerate().filter(|(_, p)| f(**p)).map(|(i, _)| i).collect() };
    let sets = [
        ("Left", select(&|p| near(p[0], rect.x0))),
        ("Right", select(&|p| near(p[0], rect.x1))),
        ("Bottom", select(&|p| near(p[1], rect.y0))),
        ("Top", select(&|p| near(p[1], rect.y1))),
        ("BottomLeft", select(&|p| near(p[0], rect.x0) && near(p[1], rect.y0))),
        ("BottomRight", select(&|p| near(p[0], rect.x1) && near(p[1], rect.y0))),
        ("TopRight", select(&|p| near(p[0], rect.x1) && near(p[1], rect.y1))),
        ("TopLeft", select(&|p| near(p[0], rect.x0) && near(p[1], rect.y1))),
    ];
    for (name, s) in sets {
        if !s.is_empty() && !mesh.node_sets.contains_key(name) {
            mesh.node_sets.insert(name.to_string(), s);
        }
    }
}

/// Bounding rectangle of the mesh nodes.
pub fn bounding_rect(mesh: &Mesh) -> Rect {
    let b = crate::geometry::bbox(&mesh.nodes);
    Rect { x0: b[0], y0: b[1], x1: b[2], y1: b[3] }
}
