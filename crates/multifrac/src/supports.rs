//! Are the supports enough? Every body of a single-scale model — a set of cells joined through
//! shared nodes or cohesive elements — must have its rigid motions (two translations and the
//! rotation) held by prescribed displacements; otherwise the tangent is singular and a solver
//! may return a meaningless answer (zero load) instead of failing.
//!
//! Check: the rigid modes r₁ = (1, 0), r₂ = (0, 1), r₃ = (−(y − y_c), x − x_c) evaluated at
//! the body's prescribed DOFs form the rows of R; the supports hold the body exactly when R has
//! rank 3, i.e. the smallest eigenvalue of RᵀR is not zero (relative to the body's size).
use crate::mesh::Mesh;
use nalgebra::{Matrix3, Vector3};

/// A body that can move freely, and how.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the body containing element {element} ({cells} element(s)) is not held against rigid motion: it can {motion} — add a [[bc]] on it that {remedy}")]
pub struct UnsupportedBody {
    /// Label of the body's first cell.
    pub element: u64,
    pub cells: usize,
    pub motion: &'static str,
    pub remedy: &'static str,
}

/// Checks every body of `mesh` against the prescribed DOFs `fixed` (`(node, component)`, 0 = x).
pub fn check_supports(mesh: &Mesh, fixed: &[(usize, usize)]) -> Result<(), UnsupportedBody> {
    let n = mesh.num_nodes();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut a: usize) -> usize {
        while p[a] != a {
            p[a] = p[p[a]];
            a = p[a];
        }
        a
    }
    for cell in &mesh.cells {
        let nodes = cell.nodes();
        for &b in &nodes[1..] {
            let (ra, rb) = (root(&mut parent, nodes[0]), root(&mut parent, b));
            parent[ra] = rb;
        }
    }
    // Bodies in order of their first cell, so the message names a stable element.
    let mut bodies: Vec<(usize, Vec<usize>)> = Vec::new();
    for (c, cell) in mesh.cells.iter().enumerate() {
        let r = root(&mut parent, cell.nodes()[0]);
        match bodies.iter_mut().find(|b| b.0 == r) {
            Some(b) => b.1.push(c),
            None => bodies.push((r, vec![c])),
        }
    }
    for (r, cells) in bodies {
        let held: Vec<(usize, usize)> = fixed.iter().copied().filter(|&(node, _)| node < n && root(&mut parent, node) == r).collect();
        let nodes: Vec<usize> = cells.iter().flat_map(|&c| mesh.cells[c].nodes().to_vec()).collect();
        let centre = nodes.iter().fold([0.0, 0.0], |s, &v| [s[0] + mesh.nodes[v][0], s[1] + mesh.nodes[v][1]]);
        let centre = [centre[0] / nodes.len() as f64, centre[1] / nodes.len() as f64];
        let size = nodes.iter().map(|&v| (mesh.nodes[v][0] - centre[0]).hypot(mesh.nodes[v][1] - centre[1])).fold(0.0f64, f64::max).max(f64::MIN_POSITIVE);
        // Rotation scaled by the body size, so the three modes weigh alike.
        let mut m = Matrix3::zeros();
        for &(node, comp) in &held {
            let (x, y) = ((mesh.nodes[node][0] - centre[0]) / size, (mesh.nodes[node][1] - centre[1]) / size);
            let row = if comp == 0 { Vector3::new(1.0, 0.0, -y) } else { Vector3::new(0.0, 1.0, x) };
            m += row * row.transpose();
        }
        let eig = m.symmetric_eigen();
        let (k, &smallest) = eig.eigenvalues.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).expect("three eigenvalues");
        if smallest <= 1e-10 * eig.eigenvalues.amax().max(1.0) {
            let mode = eig.eigenvectors.column(k);
            let (motion, remedy) = if mode[0].abs() > 0.9 {
                ("translate in x", "fixes ux")
            } else if mode[1].abs() > 0.9 {
                ("translate in y", "fixes uy")
            } else {
                ("rotate", "fixes a second point (ux at another height, or uy at another abscissa)")
            };
            return Err(UnsupportedBody { element: mesh.cell_labels.get(cells[0]).copied().unwrap_or(cells[0] as u64 + 1), cells: cells.len(), motion, remedy });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    //! Source: the rigid modes of a plane body (two translations, one rotation) and the rank
    //! condition above. Setup: the 2 × 2 unit grid (nodes 0–8 row by row; 8 triangles).
    use super::*;
    use crate::mesh::unit_square_grid;

    /// Expected: no support → it can translate (x first); only ux on the left edge → uy free;
    /// ux on the left edge + uy at one node → held; uy on the bottom edge + ux at one node →
    /// held; ux at nodes 0 and 1 (same height) plus uy at node 0 leaves the rotation free; ux at
    /// nodes 0 and 6 (different heights) plus uy at node 0 holds it.
    #[test]
    fn translations_and_rotation_are_caught() {
        let m = unit_square_grid(2);
        let motion = |fixed: &[(usize, usize)]| check_supports(&m, fixed).map_err(|e| e.motion);
        assert_eq!(motion(&[]), Err("translate in x"));
        assert_eq!(motion(&[(0, 0), (3, 0), (6, 0)]), Err("translate in y"));
        assert_eq!(motion(&[(0, 0), (3, 0), (6, 0), (0, 1)]), Ok(()));
        assert_eq!(motion(&[(0, 1), (1, 1), (2, 1), (0, 0)]), Ok(()));
        assert_eq!(motion(&[(0, 0), (1, 0), (0, 1)]), Err("rotate"));
        assert_eq!(motion(&[(0, 0), (6, 0), (0, 1)]), Ok(()));
    }

    /// Setup: the grid and a second, detached triangle (nodes 9–11, label 99) with no support.
    /// Expected: the grid is held, the triangle is named.
    #[test]
    fn a_detached_body_is_named() {
        let mut m = unit_square_grid(2);
        m.nodes.extend([[3.0, 0.0], [4.0, 0.0], [3.0, 1.0]]);
        m.node_labels.extend([10, 11, 12]);
        m.cells.push(crate::mesh::Cell::Tri3([9, 10, 11]));
        m.cell_labels.push(99);
        let e = check_supports(&m, &[(0, 0), (6, 0), (0, 1)]).unwrap_err();
        assert_eq!((e.element, e.cells), (99, 1));
        assert!(e.to_string().contains("element 99") && e.to_string().contains("add a [[bc]]"), "{e}");
    }
}
