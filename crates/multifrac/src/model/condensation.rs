//! Static condensation of the converged tangent onto boundary modes (the homogenized
//! tangent of an RVE), with the products a tied model accumulates during assembly.
use super::Model;
use crate::dof::dof;
use crate::solver::{SolverError, SolverUsage};

/// The homogenization products of [`Model::condense`].
#[derive(Debug, Clone, PartialEq)]
pub struct Condensation {
    /// `gᵀ K g` condensed onto the modes: `matrix[j][k]` is the force on mode j per unit mode k.
    pub matrix: Vec<Vec<f64>>,
    /// `response[k]`: displacement of the free DOFs per unit of mode k with the free DOFs in
    /// equilibrium (0 at prescribed DOFs and tied slaves), the linearized response of the
    /// converged state to the modes.
    pub response: Vec<Vec<f64>>,
}

/// Condensation modes `g` with `K g` and `Kᵀ g` over the unreduced DOFs, accumulated at every
/// assembly from the cells the modes touch (the boundary layer). A tied model needs them: its
/// assembled matrix is the reduced `PᵀKP`, which cannot give them. An untied one saves with
/// them building the converged state's matrix and two products with all of it (the converged
/// state's factors are the last Newton iteration's; measured on the affine RVE cell together
/// with a cheaper cohesive law: 2.96–3.05 → 2.68–2.77 factorizations + solves per step,
/// BENCHMARKS.md). The sums run in another order than the matrix products', so the tangent
/// differs from those in its last bits.
pub(super) struct ModeProducts {
    pub(super) modes: Vec<Vec<f64>>,
    pub(super) k_g: Vec<Vec<f64>>,
    pub(super) kt_g: Vec<Vec<f64>>,
    /// Cells on which some mode is non-zero, in cell order: the only ones [`ModeProducts::accumulate`]
    /// adds anything for (a cell of the boundary layer).
    pub(super) cells: Vec<usize>,
}

impl ModeProducts {
    /// Zeroes the products (before an assembly's accumulation).
    pub(super) fn clear(&mut self) {
        self.k_g.iter_mut().chain(self.kt_g.iter_mut()).for_each(|v| v.fill(0.0));
    }

    /// Adds one cell's `k_e g_e` and `k_eᵀ g_e` (`k_e` row-major over the cell's node DOFs).
    pub(super) fn accumulate(&mut self, nodes: &[usize], k_e: &[f64]) {
        let nd = 2 * nodes.len();
        let mut index = [0usize; 8];
        for (a, slot) in index.iter_mut().enumerate().take(nd) {
            *slot = dof(nodes[a / 2], a % 2);
        }
        let index = &index[..nd];
        for ((g, kg), ktg) in self.modes.iter().zip(&mut self.k_g).zip(&mut self.kt_g) {
            let mut g_e = [0.0; 8];
            for (ge, &d) in g_e.iter_mut().zip(index) {
                *ge = g[d];
            }
            if g_e.iter().all(|&v| v == 0.0) {
                continue;
            }
            for (r, &dr) in index.iter().enumerate() {
                let (mut row, mut col) = (0.0, 0.0);
                for (c, ge) in g_e[..nd].iter().enumerate() {
                    row += k_e[r * nd + c] * ge;
                    col += k_e[c * nd + r] * ge;
                }
                kg[dr] += row;
                ktg[dr] += col;
            }
        }
    }
}

impl Model {
    /// Condenses the tangent of the converged state onto `modes` (full DOF vectors that are
    /// non-zero only on prescribed DOFs): returns `M_jk = g_jᵀ K v_k` with `v_k = g_k + x_k`,
    /// `K_ff x_k = −K_fp g_k`: the derivative of the reactions projected on the modes, and the
    /// free-DOF responses `x_k` themselves (an RVE's predictor for its next solve).
    /// The modes are those of [`Model::set_condensation_modes`] (or the average-strain
    /// constraint's). The couplings `K g` use the tangent of the converged state; the solves reuse the factors
    /// of the last Newton iterate when the step did iterate (docs/method.md §6: their difference is of
    /// the order of the last, quadratically small, Newton correction), and factorize the
    /// converged tangent otherwise.
    pub fn condense(&mut self, modes: &[Vec<f64>]) -> Result<Condensation, SolverError> {
        if !self.tangent_fresh {
            return Err(SolverError::Usage(SolverUsage::StaleCondensation));
        }
        let n = self.num_dofs();
        let m = modes.len();
        if self.mean.is_some() {
            return self.condense_mean_strain(modes);
        }
        self.build_mode_products();
        let (y, z) = match &self.mode_products {
            Some(t) if t.modes.as_slice() == modes => (&t.k_g, &t.kt_g),
            Some(_) => return Err(SolverError::Usage(SolverUsage::OtherModes)),
            None => return Err(SolverError::Usage(SolverUsage::NoModes)),
        };
        // Onto the reduced DOFs: a slave's rows act on its master.
        let reduce = |v: &[f64]| -> Vec<f64> {
            let mut r = v.to_vec();
            for &(slave, master) in &self.ties {
                for comp in 0..2 {
                    r[dof(master, comp)] += v[dof(slave, comp)];
                }
            }
            r
        };
        let (y_red, z_red): (Vec<Vec<f64>>, Vec<Vec<f64>>) = (y.iter().map(|v| reduce(v)).collect(), z.iter().map(|v| reduce(v)).collect());
        // g_jᵀ K g_k over the unreduced DOFs, taken now so that the products need no copy.
        let direct: Vec<Vec<f64>> = (0..m).map(|j| y.iter().map(|yk| modes[j].iter().zip(yk).map(|(a, b)| a * b).sum()).collect()).collect();
        if !self.factor_fresh {
            self.factorize_tangent()?;
        }
        let mut matrix = vec![vec![0.0; m]; m];
        let mut response: Vec<Vec<f64>> = y_red.iter().map(|y| (0..n).map(|d| if self.constraints.is_fixed(d) { 0.0 } else { -y[d] }).collect()).collect();
        self.solve_all_held(&mut response)?;
        for (k, x) in response.iter_mut().enumerate() {
            for j in 0..m {
                let coupled: f64 = (0..n).filter(|&d| !self.constraints.is_fixed(d)).map(|d| x[d] * z_red[j][d]).sum();
                matrix[j][k] = direct[j][k] + coupled;
            }
            for &(slave, _) in &self.ties {
                x[dof(slave, 0)] = 0.0;
                x[dof(slave, 1)] = 0.0;
            }
        }
        Ok(Condensation { matrix, response })
    }

    /// [`Model::condense`] under the average-strain constraint ([`MeanStrain::condense`]).
    pub(super) fn condense_mean_strain(&mut self, modes: &[Vec<f64>]) -> Result<Condensation, SolverError> {
        if !self.ties.is_empty() || modes.len() != 3 {
            return Err(SolverError::Usage(SolverUsage::MeanStrainModes));
        }
        self.scatter_tangent();
        let k_g: Vec<Vec<f64>> = modes
            .iter()
            .map(|g| {
                let mut y = vec![0.0; self.num_dofs()];
                self.pattern.multiply(&self.values, g, &mut y);
                y
            })
            .collect();
        if !self.factor_fresh {
            self.factorize_tangent()?;
        }
        let mean = self.mean.as_ref().ok_or(SolverError::Usage(SolverUsage::NoMeanStrain))?;
        mean.condense(modes, &k_g, &mut self.solver, &self.constraints)
    }

    /// Modes to condense on (see [`Model::condense`]; a tied model needs them); their tangent
    /// products are accumulated from the next assembly on.
    pub fn set_condensation_modes(&mut self, modes: Vec<Vec<f64>>) {
        let zeros = vec![vec![0.0; self.num_dofs()]; modes.len()];
        let cells = (0..self.mesh.num_cells()).filter(|&c| self.mesh.cells[c].nodes().iter().any(|&n| modes.iter().any(|g| g[dof(n, 0)] != 0.0 || g[dof(n, 1)] != 0.0))).collect();
        self.mode_products = Some(ModeProducts { modes, k_g: zeros.clone(), kt_g: zeros, cells });
        // Products of the new modes start with the next assembly, not the held matrices.
        self.products_pending = false;
    }
}

#[cfg(test)]
mod tests {
    //! The condensation from the modes' products of the boundary cells against its definition
    //! evaluated with the whole matrix.
    use super::*;
    use crate::material::BulkLaw;
    use crate::mesh::{Cell, Mesh};
    use crate::model::{CellRole, ModelSpec};
    use crate::voigt::Plane;
    use nalgebra::{DMatrix, DVector};

    /// A 3 × 3 grid of nodes (8 elastic triangles, two materials) with every boundary node
    /// prescribed, and the three affine strain modes on them.
    fn grid() -> (Model, Vec<Vec<f64>>) {
        let nodes: Vec<[f64; 2]> = (0..9).map(|i| [(i % 3) as f64 * 0.5 + 0.05 * (i / 3) as f64, (i / 3) as f64 * 0.5]).collect();
        let mut cells = Vec::new();
        for j in 0..2 {
            for i in 0..2 {
                let a = 3 * j + i;
                cells.push(Cell::Tri3([a, a + 1, a + 4]));
                cells.push(Cell::Tri3([a, a + 4, a + 3]));
            }
        }
        let roles = (0..cells.len()).map(|c| CellRole::Bulk(c % 2)).collect();
        let mesh = Mesh { node_labels: (1..=9).collect(), cell_labels: (1..=cells.len() as u64).collect(), nodes, cells, ..Default::default() };
        let bulk = vec![BulkLaw::elastic(3.0e3, 0.3).unwrap(), BulkLaw::elastic(0.7e3, 0.1).unwrap()];
        let mut model = Model::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 0.4, bulk_laws: bulk, cohesive_laws: vec![], roles }, None).unwrap();
        let n = model.num_dofs();
        let mut modes = vec![vec![0.0; n]; 3];
        for node in (0..9).filter(|&k| k != 4) {
            let [x, y] = model.mesh().nodes[node];
            let (ux, uy) = (dof(node, 0), dof(node, 1));
            (modes[0][ux], modes[1][uy], modes[2][ux], modes[2][uy]) = (x, y, 0.5 * y, 0.5 * x);
            model.prescribe(ux, 0.0);
            model.prescribe(uy, 0.0);
        }
        (model, modes)
    }

    /// Source: the definition M_jk = g_jᵀ K (g_k + x_k) with K_ff x_k = −K_fp g_k, evaluated
    /// with the whole assembled matrix (dense, columns by `Pattern::multiply` of unit vectors) and
    /// a dense solve over the free DOFs. Expected: the condensation built from the boundary
    /// cells' products equals it to 1e-12 relative (the same sums in other orders on a 18-DOF
    /// system of condition ~10²), and so do the responses x_k. Condensing before the modes are
    /// set, or on other modes, is refused.
    #[test]
    fn the_condensation_from_boundary_products_is_the_definition() {
        let (mut model, modes) = grid();
        model.assemble(1.0, &mut None).unwrap();
        assert!(matches!(model.condense(&modes), Err(SolverError::Usage(SolverUsage::NoModes))));
        model.set_condensation_modes(modes.clone());
        model.assemble(1.0, &mut None).unwrap();
        let n = model.num_dofs();
        let values = model.tangent().unwrap().to_vec();
        let k = DMatrix::from_fn(n, n, |i, j| {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            let mut col = vec![0.0; n];
            model.pattern().multiply(&values, &e, &mut col);
            col[i]
        });
        let free: Vec<usize> = (0..n).filter(|&d| !model.constraints().is_fixed(d)).collect();
        let k_ff = DMatrix::from_fn(free.len(), free.len(), |a, b| k[(free[a], free[b])]);
        let mut other = modes.clone();
        other[0][0] += 1.0;
        assert!(matches!(model.condense(&other), Err(SolverError::Usage(SolverUsage::OtherModes))));
        let c = model.condense(&modes).unwrap();
        for kk in 0..3 {
            let g = DVector::from_column_slice(&modes[kk]);
            let kg = &k * &g;
            let x_f = k_ff.clone().lu().solve(&DVector::from_fn(free.len(), |a, _| -kg[free[a]])).unwrap();
            let mut v = g.clone();
            for (a, &d) in free.iter().enumerate() {
                v[d] += x_f[a];
                assert!((c.response[kk][d] - x_f[a]).abs() <= 1e-12 * x_f.amax(), "response {kk} at DOF {d}");
            }
            for (j, g_j) in modes.iter().enumerate() {
                let expected = DVector::from_column_slice(g_j).dot(&(&k * &v));
                assert!((c.matrix[j][kk] - expected).abs() <= 1e-12 * expected.abs().max(1.0), "M[{j}][{kk}] = {} vs {expected}", c.matrix[j][kk]);
            }
        }
    }
}
