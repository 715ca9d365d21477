//! The weakly imposed average strain of the minimal kinematic RVE boundary condition: three
//! linear multi-point constraints on the boundary DOFs, `Fᵀu = H ε̄`, where column k of F holds the nodal forces of the uniform traction t = E_k·n of unit stress k
//! (Voigt xx, yy, xy; thickness included), so `Fᵀu` is the discrete boundary integral
//! ∫ sym(u ⊗ n) dS, and H = Fᵀ(affine strain modes) is that integral of the affine field (V I for
//! a full box). The constraint is ∫ sym(w ⊗ n) dS = 0 for the fluctuation w = u − ε̄·x.
//!
//! Why multipliers and not elimination of master DOFs: eliminating one DOF per row makes it a
//! dense combination of every boundary DOF of its row, so the reduced matrix gets a dense block
//! over the boundary, a new sparsity pattern and more fill in every factorization. With
//! multipliers the pattern and the Cholesky factorization of the model stay what they are; the
//! three rows are handled by a Schur complement of size 3: after each factorization
//! X = K_ff⁻¹F (three back-substitutions) and S = FᵀX, and a Newton step
//! `K du − F dλ = r, Fᵀdu = c` is `du = K_ff⁻¹r + X dλ` with `dλ = S⁻¹(c − FᵀK_ff⁻¹r)`.
//! Cost: those three back-substitutions per factorization; measured +16 % CPU per RVE
//! evaluation against the periodic BC (9.9 against 8.5 ms, same Newton iterations, on
//! examples/meshes/rve_circle_periodic.inp with the Table 5.2 materials over 20 damaging steps).
//!
//! The multiplier is not carried as an unknown: at every iterate it is the least-squares value
//! λ(u) that best balances the free-DOF residual with uniform-traction forces, `F λ ≈ f_int − f_ext`
//! (a 3 × 3 solve). At equilibrium the residual is zero and λ is exact; a Newton step from
//! (u, λ(u)) leaves a quadratically small residual for its own λ, so λ(u + du), which is the best
//! fit, only does better: the iteration stays quadratic. The projected residual is also the
//! energy slope along constraint-preserving directions, so the model's line search is unchanged.
//! A start that violates the constraint is first moved onto it along F (the smallest change).
use super::Condensation;
use crate::dof::Constraints;
use crate::solver::{LinearSolver, Singularity, SolverError, SolverUsage};
use nalgebra::{Matrix3, Vector3};

/// The constraint rows, their target and the solves of the current factorization.
#[derive(Debug, Clone)]
pub struct MeanStrain {
    /// Non-zero entries of F: `(dof, [F_0, F_1, F_2])`.
    forces: Vec<(usize, [f64; 3])>,
    /// H: constraint value per unit strain mode (`target = H ε̄`).
    per_mode: Matrix3<f64>,
    /// `H ε̄` at the end of the step.
    target: Vector3<f64>,
    /// Constraint value of the current sub-step (from the committed value towards `target`).
    current: Vector3<f64>,
    /// `X = K_ff⁻¹ F` (full DOF vectors, zero at prescribed DOFs) and `S⁻¹ = (FᵀX)⁻¹` of the
    /// last factorization.
    solved: Option<(Vec<Vec<f64>>, Matrix3<f64>)>,
}

impl MeanStrain {
    /// Rows `forces` (entries of F by DOF) with target `per_mode · ε̄`.
    pub fn new(forces: Vec<(usize, [f64; 3])>, per_mode: Matrix3<f64>) -> MeanStrain {
        MeanStrain { forces, per_mode, target: Vector3::zeros(), current: Vector3::zeros(), solved: None }
    }

    /// H (the constraint value per unit strain mode).
    pub fn per_mode(&self) -> &Matrix3<f64> {
        &self.per_mode
    }

    /// The entries of F by DOF.
    pub fn forces(&self) -> &[(usize, [f64; 3])] {
        &self.forces
    }

    /// Average strain `strain` at the end of the next step.
    pub fn set_strain(&mut self, strain: &Vector3<f64>) {
        self.target = self.per_mode * strain;
    }

    /// `Fᵀu`.
    fn value(&self, u: &[f64]) -> Vector3<f64> {
        self.forces.iter().fold(Vector3::zeros(), |acc, &(d, f)| acc + Vector3::from(f) * u[d])
    }

    /// `Fᵀ v` over the free DOFs only.
    fn free_dot(&self, v: &[f64], constraints: &Constraints) -> Vector3<f64> {
        self.forces.iter().filter(|(d, _)| !constraints.is_fixed(*d)).fold(Vector3::zeros(), |acc, &(d, f)| acc + Vector3::from(f) * v[d])
    }

    /// `v += F_f a` over the free DOFs.
    fn add_free(&self, v: &mut [f64], a: &Vector3<f64>, constraints: &Constraints) {
        for &(d, f) in self.forces.iter().filter(|(d, _)| !constraints.is_fixed(*d)) {
            v[d] += Vector3::from(f).dot(a);
        }
    }

    /// `(F_fᵀ F_f)⁻¹` (the free-DOF Gram matrix; invertible while the rows act on free DOFs).
    fn gram_inverse(&self, constraints: &Constraints) -> Matrix3<f64> {
        let g = self.forces.iter().filter(|(d, _)| !constraints.is_fixed(*d)).fold(Matrix3::zeros(), |acc, &(_, f)| {
            let f = Vector3::from(f);
            acc + f * f.transpose()
        });
        g.try_inverse().unwrap_or_else(Matrix3::zeros)
    }

    /// The constraint value at fraction `s` of the way from that of `start_u` to the target.
    pub fn ramp(&mut self, start_u: &[f64], s: f64) {
        let start = self.value(start_u);
        self.current = start + (self.target - start) * s;
    }

    /// Moves `u` onto the constraint of the current sub-step along F (free DOFs).
    pub fn make_feasible(&self, u: &mut [f64], constraints: &Constraints) {
        let gap = self.current - self.value(u);
        let a = self.gram_inverse(constraints) * gap;
        self.add_free(u, &a, constraints);
    }

    /// The least-squares multiplier λ for the free-DOF force vector `f`: `F_f λ ≈ f`.
    pub fn multiplier(&self, f: &[f64], constraints: &Constraints) -> Vector3<f64> {
        self.gram_inverse(constraints) * self.free_dot(f, constraints)
    }

    /// Adds the uniform-traction forces `F λ` that best balance the free-DOF residual `rhs`
    /// (`f_ext − f_int`) to it: the residual of the constrained problem at its best multiplier.
    pub fn balance_residual(&self, rhs: &mut [f64], constraints: &Constraints) {
        let lambda = -self.multiplier(rhs, constraints);
        self.add_free(rhs, &lambda, constraints);
    }

    /// After a numeric factorization of K_ff: `X = K_ff⁻¹F` and `S⁻¹`.
    pub fn factorized(&mut self, solver: &mut LinearSolver, constraints: &Constraints) -> Result<(), SolverError> {
        let n = constraints.num_dofs();
        let mut x = vec![vec![0.0; n]; 3];
        for (k, xk) in x.iter_mut().enumerate() {
            for &(d, f) in self.forces.iter().filter(|(d, _)| !constraints.is_fixed(*d)) {
                xk[d] = f[k];
            }
        }
        solver.solve_all_in_place(&mut x)?;
        let s = Matrix3::from_fn(|i, k| self.free_dot(&x[k], constraints)[i]);
        let s_inv = s.try_inverse().ok_or(SolverError::Singular(Singularity::MeanStrainSchur))?;
        self.solved = Some((x, s_inv));
        Ok(())
    }

    /// `X dλ` added to `du` for `dλ = S⁻¹(gap − F_fᵀ du)`, with `gap` the constraint residual
    /// of `base + du` over `du` (see the module doc).
    fn correct(&self, du: &mut [f64], gap: Vector3<f64>, constraints: &Constraints) -> Result<Vector3<f64>, SolverError> {
        let (x, s_inv) = self.solved.as_ref().ok_or(SolverError::Usage(SolverUsage::MeanStrainUnfactored))?;
        let dl = s_inv * (gap - self.free_dot(du, constraints));
        for (d, v) in du.iter_mut().enumerate() {
            *v += x[0][d] * dl[0] + x[1][d] * dl[1] + x[2][d] * dl[2];
        }
        Ok(dl)
    }

    /// Turns `du = K_ff⁻¹ r` into the Newton step of the constrained problem at `u`.
    pub fn project_step(&self, u: &[f64], du: &mut [f64], constraints: &Constraints) -> Result<(), SolverError> {
        self.correct(du, self.current - self.value(u), constraints).map(|_| ())
    }

    /// Condensation onto the strain modes (non-zero only on prescribed DOFs; `k_g[k] = K g_k`
    /// of the unmodified tangent), with the factorization of the converged state in `solver`:
    /// for each mode the free response `x_k` with `K_ff x_k − F dλ_k = −K_fp g_k` and
    /// `Fᵀ(g_k + x_k) = H e_k`, and `matrix[j][k] = (Hᵀ dλ_k)_j`, the derivative of the forces
    /// conjugate to ε̄ (the work is `λ·Fᵀu = λ·H ε̄`).
    pub fn condense(&self, modes: &[Vec<f64>], k_g: &[Vec<f64>], solver: &mut LinearSolver, constraints: &Constraints) -> Result<Condensation, SolverError> {
        let m = modes.len();
        let mut matrix = vec![vec![0.0; m]; m];
        let mut response: Vec<Vec<f64>> = k_g.iter().map(|kg| kg.iter().enumerate().map(|(d, v)| if constraints.is_fixed(d) { 0.0 } else { -v }).collect()).collect();
        solver.solve_all_in_place(&mut response)?;
        for (k, x) in response.iter_mut().enumerate() {
            let gap = self.per_mode.column(k) - self.value(&modes[k]);
            let dl = self.correct(x, gap, constraints)?;
            let force = self.per_mode.transpose() * dl;
            for (j, row) in matrix.iter_mut().enumerate() {
                row[k] = force[j];
            }
            for (d, v) in x.iter_mut().enumerate() {
                if constraints.is_fixed(d) {
                    *v = 0.0;
                }
            }
        }
        Ok(Condensation { matrix, response })
    }
}
