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
    /// The couplings `K g` use the tangent of the converged state; the solves reuse the factors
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
        if self.mode_products.is_some() {
            self.build_mode_products();
        } else {
            self.scatter_tangent();
        }
        let (y, z) = match &self.mode_products {
            Some(t) => {
                if t.modes.as_slice() != modes {
                    return Err(SolverError::Usage(SolverUsage::OtherModes));
                }
                (t.k_g.clone(), t.kt_g.clone())
            }
            None if !self.ties.is_empty() => return Err(SolverError::Usage(SolverUsage::TiedNoModes)),
            None => {
                let mut y = vec![vec![0.0; n]; m];
                let mut z = vec![vec![0.0; n]; m];
                for k in 0..m {
                    self.pattern.multiply(&self.values, &modes[k], &mut y[k]);
                    self.pattern.multiply_transpose(&self.values, &modes[k], &mut z[k]);
                }
                (y, z)
            }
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
        if !self.factor_fresh {
            self.factorize_tangent()?;
        }
        let mut matrix = vec![vec![0.0; m]; m];
        let mut response: Vec<Vec<f64>> = y_red.iter().map(|y| (0..n).map(|d| if self.constraints.is_fixed(d) { 0.0 } else { -y[d] }).collect()).collect();
        self.solver.solve_all_in_place(&mut response)?;
        for (k, x) in response.iter_mut().enumerate() {
            for j in 0..m {
                let direct: f64 = modes[j].iter().zip(&y[k]).map(|(a, b)| a * b).sum();
                let coupled: f64 = (0..n).filter(|&d| !self.constraints.is_fixed(d)).map(|d| x[d] * z_red[j][d]).sum();
                matrix[j][k] = direct + coupled;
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
