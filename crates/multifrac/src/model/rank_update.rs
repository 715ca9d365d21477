//! Newton iterations on the held factorization corrected by the low-rank change of the cohesive
//! points whose tangent jumped since it was factorized (Woodbury's identity).
//!
//! Why: in an RVE step the one full Newton iteration usually lands within the tolerance
//! (1e-4 → 1e-10), but where an interface point crosses the tension-only floor of the
//! Allen–Searcy law or a contact switch in that iteration, its 2×2 tangent jumps (to zero, or by
//! the contact penalty) and the iterate stops about tenfold short of quadratic convergence
//! (measured on `rve_circle.inp`: 4e-5 → 9e-7). A second factorization for the change of one or
//! two points of a thousand is what made such steps cost 3.2 factorizations + solves instead
//! of 1.9 (BENCHMARKS.md). The change of those points is `Σ_p weight·G_pᵀ ΔD_p G_p`, of rank ≤ 2
//! per point, so the next iteration solves with `K₀ + U C Vᵀ` from K₀'s factors and `r`
//! further back-substitutions: exact at the jumped points, and the other points' drift over one
//! quadratically converging iteration ignored as it is when the condensation reuses the last
//! iterate's factors (docs/method.md §6).
use super::kernels::TANGENT_SLOTS;
use super::{Geometry, Model};
use crate::dof::dof;
use crate::solver::{SolverError, SolverUsage};
use nalgebra::{DMatrix, DVector, Matrix2};

/// A point's tangent has jumped when a singular value of its change exceeds this share of its
/// size (the larger Frobenius norm before and after). Drift within a converging Newton
/// iteration is ~1e-4 of the tangent; a floor crossing or a contact switch changes it by O(1).
pub(super) const JUMP: f64 = 0.02;

/// Most correction columns (one per singular value kept, at most two per point): each costs
/// about an eighth of a factorization in back-substitution, so beyond this a factorization is
/// cheaper.
pub(super) const MAX_COLUMNS: usize = 8;

/// Largest relative residual of the factorized iterate from which the held factors, updated,
/// serve a further iteration under the Newton tolerance `tol`: min(1e-3, 10⁵·tol).
///
/// Why: the condensation then solves on those factors too, and the other points' drift between
/// that iterate and the converged state makes the condensed tangent differ from the converged
/// one by up to about that residual. Measured on the damaging test cell (periodic,
/// `tests/homogenize_rank_update.rs`): a step updated from an iterate at 4e-3 condensed a
/// tangent 1.6e-3 from the one of a second factorization, while with this bound every step
/// stayed within 3e-5 — the accuracy of condensing on the last iterate's factors in a smooth
/// step (`bench_rve`: 2–3.5e-5 from the probed tangent). The kinks this is for arise after a
/// full iteration from 3e-5–8e-4 (`bench_rve`'s cells). A tighter tolerance asks for a more
/// exact tangent, and the bound shrinks with it: at 1e-13 (the tangent tests, which demand
/// second-order agreement with central differences) it is 1e-8.
pub(super) fn update_below(tol: f64) -> f64 {
    (1e5 * tol).min(1e-3)
}

/// The correction of the held factorization of K₀ to K₀ + U·C·Vᵀ, C diagonal.
pub(super) struct RankUpdate {
    /// K₀⁻¹U, column-major, n × r.
    z: Vec<f64>,
    /// The columns of V, sparse (DOF, value).
    v: Vec<Vec<(usize, f64)>>,
    /// The diagonal of C.
    c: Vec<f64>,
    /// LU of I + C·Vᵀ·Z (r × r).
    inner: nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
}

impl RankUpdate {
    /// Turns `y = K₀⁻¹b` into `(K₀ + U C Vᵀ)⁻¹b = y − Z (I + C Vᵀ Z)⁻¹ C Vᵀ y`.
    pub(super) fn apply(&self, y: &mut [f64]) -> Result<(), SolverError> {
        let n = y.len();
        let cvty = DVector::from_iterator(self.c.len(), self.v.iter().zip(&self.c).map(|(col, c)| c * col.iter().map(|&(d, x)| x * y[d]).sum::<f64>()));
        let w = self.inner.solve(&cvty).ok_or(SolverError::NonFinite("rank update"))?;
        for (k, wk) in w.iter().enumerate() {
            for (yd, zd) in y.iter_mut().zip(&self.z[k * n..(k + 1) * n]) {
                *yd -= zd * wk;
            }
        }
        if y.iter().any(|v| !v.is_finite()) {
            return Err(SolverError::NonFinite("solution"));
        }
        Ok(())
    }
}

/// Frobenius norm of held tangent values (a 2×2 as `[a00, a01, a10, a11]`, or a 3×3).
fn frobenius(t: &[f64]) -> f64 {
    t.iter().map(|v| v * v).sum::<f64>().sqrt()
}

impl Model {
    /// Keeps the material tangents the factorized matrix was built from (only when the last
    /// evaluation held them, `Model::evaluate_cells`), to see later which points have jumped.
    pub(super) fn keep_factored_tangents(&mut self) {
        self.rank_update = None;
        if !self.tangents_held {
            self.factored_tangents = None;
            return;
        }
        let ncells = self.mesh.num_cells();
        let kept = self.factored_tangents.get_or_insert_with(Vec::new);
        kept.clear();
        kept.extend((0..ncells).flat_map(|c| self.kernel_tangents[TANGENT_SLOTS * c..TANGENT_SLOTS * c + 9].iter().copied()));
    }

    /// Makes the held factors, corrected for the points whose tangent jumped since they were
    /// factorized, the iteration matrix of the next Newton iteration (module doc). `false`, and
    /// nothing held beyond the plain factors, where that does not apply: no tangents kept,
    /// the average-strain constraint (its multipliers are condensed on the plain factors), a
    /// bulk cell's tangent jumped, or more than [`MAX_COLUMNS`] columns would be needed. With no
    /// jumped point the iteration is a chord step on the held factors.
    pub(super) fn update_held_factors(&mut self) -> Result<bool, SolverError> {
        self.rank_update = None;
        let Some(old) = self.factored_tangents.as_ref().filter(|_| self.tangents_held && self.mean.is_none()) else { return Ok(false) };
        let (mut u_cols, mut v_cols, mut c) = (Vec::new(), Vec::new(), Vec::new());
        for cell in (0..self.mesh.num_cells()).filter(|&c| self.active[c]) {
            let (before, now) = (&old[9 * cell..9 * cell + 9], &self.kernel_tangents[TANGENT_SLOTS * cell..TANGENT_SLOTS * cell + 9]);
            match &self.geometry[cell] {
                Geometry::Tri(_) => {
                    let change: [f64; 9] = std::array::from_fn(|i| now[i] - before[i]);
                    if frobenius(&change) > JUMP * frobenius(before).max(frobenius(now)) {
                        return Ok(false);
                    }
                }
                Geometry::Coh(g) => {
                    let nodes = self.mesh.cells[cell].nodes();
                    let weight = 0.5 * g.length * self.thickness;
                    for (p, w) in self.integration.points().into_iter().enumerate() {
                        let (b, a) = (&before[4 * p..4 * p + 4], &now[4 * p..4 * p + 4]);
                        let size = frobenius(a).max(frobenius(b));
                        let change = Matrix2::new(a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]);
                        if change.norm() <= JUMP * size {
                            continue;
                        }
                        let svd = change.svd(true, true);
                        let (Some(left), Some(right_t)) = (svd.u, svd.v_t) else { return Ok(false) };
                        let op = g.point_operator(w);
                        for k in 0..2 {
                            let sigma = svd.singular_values[k];
                            if sigma <= JUMP * size {
                                continue;
                            }
                            // ΔK = Σ σ·weight·(Gᵀa)(Gᵀb)ᵀ with ΔD = Σ σ a bᵀ.
                            u_cols.push(self.correction_column(nodes, &op, [left[(0, k)], left[(1, k)]]));
                            v_cols.push(self.correction_column(nodes, &op, [right_t[(k, 0)], right_t[(k, 1)]]));
                            c.push(sigma * weight);
                            if c.len() > MAX_COLUMNS {
                                return Ok(false);
                            }
                        }
                    }
                }
            }
        }
        if c.is_empty() {
            return Ok(true);
        }
        let (n, r) = (self.num_dofs(), c.len());
        let mut z = vec![0.0; n * r];
        for (k, col) in u_cols.iter().enumerate() {
            for &(d, x) in col {
                z[k * n + d] = x;
            }
        }
        self.solver.solve_columns_in_place(&mut z, n)?;
        let inner = DMatrix::from_fn(r, r, |i, j| {
            let vz: f64 = v_cols[i].iter().map(|&(d, x)| x * z[j * n + d]).sum();
            if i == j {
                1.0 + c[i] * vz
            } else {
                c[i] * vz
            }
        });
        let inner = inner.lu();
        if !inner.is_invertible() {
            return Ok(false);
        }
        self.rank_update = Some(RankUpdate { z, v: v_cols, c, inner });
        Ok(true)
    }

    /// `Gᵀ·dir` of a cohesive cell with nodes `nodes` and point operator `op`, onto the reduced
    /// free DOFs (tied nodes on their masters, prescribed DOFs dropped), sparse.
    fn correction_column(&self, nodes: &[usize], op: &[[f64; 8]; 2], dir: [f64; 2]) -> Vec<(usize, f64)> {
        let map = self.pattern.node_map();
        let mut col: Vec<(usize, f64)> = Vec::with_capacity(8);
        for (e, (g0, g1)) in op[0].iter().zip(&op[1]).enumerate() {
            let d = dof(map.map_or(nodes[e / 2], |m| m[nodes[e / 2]]), e % 2);
            let value = g0 * dir[0] + g1 * dir[1];
            if value == 0.0 || self.constraints.is_fixed(d) {
                continue;
            }
            match col.iter_mut().find(|(known, _)| *known == d) {
                Some(entry) => entry.1 += value,
                None => col.push((d, value)),
            }
        }
        col
    }

    /// Solves with the held factors, corrected by the rank update when one is held.
    pub(super) fn solve_held(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        self.solver.solve_in_place(rhs)?;
        match &self.rank_update {
            Some(update) => update.apply(rhs),
            None => Ok(()),
        }
    }

    /// [`Model::solve_held`] for several right-hand sides of the model's length.
    pub(super) fn solve_all_held(&mut self, rhs: &mut [Vec<f64>]) -> Result<(), SolverError> {
        if rhs.iter().any(|r| r.len() != self.num_dofs()) {
            return Err(SolverError::Usage(SolverUsage::UnequalColumns));
        }
        self.solver.solve_all_in_place(rhs)?;
        if let Some(update) = &self.rank_update {
            for r in rhs.iter_mut() {
                update.apply(r)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    //! The corrected solve against a dense solve with the tangent of the new state, where that
    //! tangent differs from the factorized one only at the point that jumped.
    use super::*;
    use crate::material::{BulkLaw, CohesiveLaw, RateIndependent, Softening};
    use nalgebra::DMatrix;

    /// The two-block model with a bilinear interface (linear, so drift-free, below its
    /// strength); `tie` makes node 7 (a top node of the cohesive element) a slave of node 6, as
    /// a periodic cell's border seam ties its nodes, so that the correction's columns go through
    /// the node map. Nodes 0 and 3 are fixed (the left block), so the right block hangs on the
    /// interface.
    fn model(tie: bool) -> Model {
        let law = CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Bilinear, 2.0, 0.05, 500.0, 1.3, 800.0).unwrap());
        let mut m = crate::model::fixtures::two_blocks(1.0, law, tie.then(|| vec![0, 1, 2, 3, 4, 5, 6, 6]));
        for node in [0, 3] {
            m.prescribe(dof(node, 0), 0.0);
            m.prescribe(dof(node, 1), 0.0);
        }
        m.set_reuse_factors(true);
        m
    }

    /// Small displacements of the free nodes with both pairs of the cohesive element open by 5e-4
    /// along its normal (below the strength opening σ_c/K0 = 4e-3); node 6 moves with node 7,
    /// as the tie makes it. `closed[0]` moves node 4 and `closed[1]` nodes 6 and 7 by 1.5e-3
    /// against the normal, so that the pair at nodes 1 and 4, or at 2 and 7, goes into contact.
    fn state(m: &mut Model, closed: [bool; 2]) {
        let normal = match &m.geometry[4] {
            Geometry::Coh(g) => g.normal,
            Geometry::Tri(_) => unreachable!("cell 4 is cohesive"),
        };
        let mut u: Vec<f64> = (0..16).map(|d| if m.constraints.is_fixed(d) && d / 2 != 7 { 0.0 } else { 1e-4 * ((d * 7 % 5) as f64 - 2.0) }).collect();
        let shift = closed.map(|c| if c { 5e-4 - 1.5e-3 } else { 5e-4 });
        for comp in 0..2 {
            u[dof(4, comp)] = u[dof(1, comp)] + shift[0] * normal[comp];
            u[dof(7, comp)] = u[dof(2, comp)] + shift[1] * normal[comp];
            u[dof(6, comp)] = u[dof(7, comp)];
        }
        m.set_trial_displacement(&u);
        m.apply_ties();
        assert_eq!(m.u[dof(7, 0)], u[dof(7, 0)], "the tie keeps node 7 where it was put");
    }

    /// The free-DOF matrix of the current state (Dirichlet rows applied) as a dense matrix.
    fn dense_tangent(m: &mut Model) -> DMatrix<f64> {
        m.scatter_tangent();
        let mut values = m.values.clone();
        m.pattern.apply_dirichlet(&mut values, &m.constraints);
        let n = m.num_dofs();
        DMatrix::from_fn(n, n, |i, j| {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            let mut col = vec![0.0; n];
            m.pattern.multiply(&values, &e, &mut col);
            col[i]
        })
    }

    // Source: Woodbury's identity, (K₀ + UCVᵀ)⁻¹ = K₀⁻¹ − K₀⁻¹U(I + CVᵀK₀⁻¹U)⁻¹CVᵀK₀⁻¹, and
    // the element matrix as Σ weight·Gᵀ D G (CohesiveGeometry::point_operator).
    // Setup: factorize at a state where both pairs of the cohesive element are open, then move
    // the pair with the tied node, or both pairs, into contact (the normal stiffness jumps from
    // K0 = 500 to the penalty 800, both branches linear, the rest of the model elastic): the new
    // tangent differs from the factorized one exactly at those points. Unfolded and with a tie
    // through the element.
    // Expected: the update holds one or two columns per jumped point, and its solves (one
    // right-hand side, and two at once as the condensation's) equal the dense solve with the new
    // state's tangent to 1e-10 relative (round-off of a 16-DOF system of condition ~10³), while
    // the plain factors are off by more than 1e-3. Without the jump the update is a plain chord
    // (no columns); a jump of a bulk tangent, which the update does not correct, refuses it.
    #[test]
    fn the_updated_factors_solve_with_the_tangent_of_the_jumped_state() {
        for (tie, closed) in [(false, [false, true]), (true, [false, true]), (false, [true, true]), (true, [true, true])] {
            let label = format!("tie {tie}, closed {closed:?}");
            let mut m = model(tie);
            state(&mut m, [false, false]);
            m.evaluate_cells(0.1, &mut None).unwrap();
            m.factorize_tangent().unwrap();
            assert!(m.update_held_factors().unwrap(), "{label}: same state");
            assert!(m.rank_update.is_none(), "{label}: no jump, no columns");
            state(&mut m, closed);
            m.evaluate_cells(0.1, &mut None).unwrap();
            assert!(m.update_held_factors().unwrap(), "{label}: cohesive points jumped");
            let jumped = closed.iter().filter(|&&c| c).count();
            let columns = m.rank_update.as_ref().map_or(0, |u| u.c.len());
            assert!((jumped..=2 * jumped).contains(&columns), "{label}: {columns} columns");
            let n = m.num_dofs();
            let rhs: Vec<Vec<f64>> = (0..2).map(|k| (0..n).map(|d| if m.constraints.is_fixed(d) { 0.0 } else { (d as f64 * 0.37 + k as f64).sin() }).collect()).collect();
            let k = dense_tangent(&mut m);
            let expected: Vec<DVector<f64>> = rhs.iter().map(|b| k.clone().lu().solve(&DVector::from_column_slice(b)).unwrap()).collect();
            let off = |x: &[f64], e: &DVector<f64>| (DVector::from_column_slice(x) - e).amax() / e.amax();
            let mut x = rhs[0].clone();
            m.solve_held(&mut x).unwrap();
            assert!(off(&x, &expected[0]) <= 1e-10, "{label}: corrected solve off by {:e}", off(&x, &expected[0]));
            let mut both = rhs.clone();
            m.solve_all_held(&mut both).unwrap();
            for (x, e) in both.iter().zip(&expected) {
                assert!(off(x, e) <= 1e-10, "{label}: corrected block solve off by {:e}", off(x, e));
            }
            let mut plain = rhs[0].clone();
            m.solver.solve_in_place(&mut plain).unwrap();
            assert!(off(&plain, &expected[0]) > 1e-3, "{label}: the jump should matter ({:e})", off(&plain, &expected[0]));
        }
        let mut m = model(false);
        state(&mut m, [false, false]);
        m.evaluate_cells(0.1, &mut None).unwrap();
        m.factorize_tangent().unwrap();
        m.bulk_laws[1] = BulkLaw::elastic(1.4e3, 0.1).unwrap();
        m.evaluate_cells(0.1, &mut None).unwrap();
        assert!(!m.update_held_factors().unwrap(), "a bulk tangent jumped");
        assert!(m.rank_update.is_none());
    }
}
