//! Element status: eliminating cells (a localized macro element, a failed RVE's cell).
use super::Model;
use crate::dof::dof;

impl Model {
    /// Removes cell `c` from the solution (connectivity and pattern unchanged). Nodes left
    /// without any active cell are fixed at their current displacement; returns those nodes.
    pub fn eliminate(&mut self, c: usize) -> Vec<usize> {
        // Held element matrices belong to the assembly with the cell in.
        self.scatter_tangent();
        self.build_mode_products();
        self.active[c] = false;
        let mut orphans = Vec::new();
        for &node in self.mesh.cells[c].nodes() {
            let still_used = self.mesh.cells.iter().enumerate().any(|(k, cell)| self.active[k] && cell.nodes().contains(&node));
            if !still_used {
                orphans.push(node);
            }
        }
        for &node in &orphans {
            for comp in 0..2 {
                let d = dof(node, comp);
                self.constraints.fix(d);
                self.target[d] = self.u_committed[d];
            }
        }
        orphans
    }

    /// Whether each cell takes part in the solution.
    pub fn active(&self) -> &[bool] {
        &self.active
    }
}
