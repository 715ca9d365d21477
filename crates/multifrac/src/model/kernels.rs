//! Element kernels and assembly: internal forces, the tangent and the cell outputs of
//! every active cell, in parallel blocks with a sequential scatter.
use super::{CellOutput, CellRole, Geometry, Model, PointPool};
use crate::assembly::{scatter_matrix, scatter_vector};
use crate::dof::dof;
use crate::element::{CohesiveGeometry, CohesiveIntegration};
use crate::material::{BulkLaw, BulkResponse, CohesiveLaw, CohesiveStep};
use crate::mesh::Mesh;
use crate::solver::{PoolError, SolverError};
use crate::voigt::{Plane, Strain, Stress, Tangent};
use rayon::prelude::*;

/// Cells per parallel block of element kernels (bounds the kernel buffer to a few MB).
pub(super) const BLOCK: usize = 8192;

/// Values per cell of the material-tangent buffer (`Model::kernel_tangents`): the material
/// tangents its element matrix is made of (at most 9: a triangle's 3×3, a cohesive element's
/// two 2×2), then a bound on the matrix's entries.
pub(super) const TANGENT_SLOTS: usize = 10;

/// Slot of a cell's tangent buffer that holds the bound on its element matrix's entries.
const HELD_BOUND: usize = 9;

/// Fewest cells per parallel task of element kernels. An RVE (about a thousand cells) then
/// assembles on its own thread: its pool already runs RVEs in parallel, and splitting their
/// small assemblies across threads only moved their data between caches (bench/scaling.sh).
pub(super) const KERNEL_MIN_CELLS: usize = 1024;

/// Read-only data the element kernels need (shared across threads).
pub(super) struct KernelContext<'a> {
    mesh: &'a Mesh,
    u: &'a [f64],
    plane: Plane,
    thickness: f64,
    bulk: &'a [BulkLaw],
    cohesive: &'a [CohesiveLaw],
    /// Each cohesive law's coefficients for this step ([`CohesiveLaw::step`]), computed once.
    cohesive_steps: Vec<CohesiveStep>,
    integration: CohesiveIntegration,
    regularization: &'a [f64],
    external: &'a [BulkResponse],
    dt: f64,
}

impl KernelContext<'_> {
    /// Evaluates cell `c`: its forces into `f`, its outputs, into `t` the material tangents its
    /// element matrix is made from ([`Model::expand_element`]), and into `k` that matrix
    /// (`full`) or else into `t` a bound on its entries.
    #[allow(clippy::too_many_arguments)]
    fn kernel(
        &self,
        c: usize,
        role: CellRole,
        geom: &Geometry,
        committed: &[f64],
        trial: &mut [f64],
        k: &mut [f64],
        t: &mut [f64],
        f: &mut [f64],
        out: &mut CellOutput,
        full: bool,
    ) {
        let nodes = self.mesh.cells[c].nodes();
        match (geom, role) {
            (Geometry::Tri(g), CellRole::Bulk(_) | CellRole::External(_)) => {
                let ue: [f64; 6] = std::array::from_fn(|i| self.u[dof(nodes[i / 2], i % 2)]);
                let strain = g.strain(&ue);
                let resp = match role {
                    CellRole::Bulk(l) => self.bulk[l].update(self.plane, &strain, self.dt, committed, trial),
                    CellRole::External(p) => self.external[p],
                    CellRole::Cohesive(_) => unreachable!("checked at construction"),
                };
                g.force(self.thickness, &resp.stress, (&mut f[..6]).try_into().unwrap());
                t[..9].copy_from_slice(resp.tangent.as_slice());
                if full {
                    g.matrix(self.thickness, &resp.tangent, (&mut k[..36]).try_into().unwrap());
                } else {
                    t[HELD_BOUND] = g.matrix_bound(self.thickness, &resp.tangent);
                }
                *out = CellOutput { strain, stress: resp.stress, szz: resp.szz, ..Default::default() };
            }
            (Geometry::Coh(g), CellRole::Cohesive(l)) => {
                let law = &self.cohesive[l];
                let ue: [f64; 8] = std::array::from_fn(|i| self.u[dof(nodes[i / 2], i % 2)]);
                let (k64, f8): (&mut [f64; 64], &mut [f64; 8]) = (k.try_into().unwrap(), f.try_into().unwrap());
                if full {
                    k64.fill(0.0);
                } else {
                    t[HELD_BOUND] = 0.0;
                }
                f8.fill(0.0);
                let hl = law.history_len();
                let weight = 0.5 * g.length * self.thickness;
                let mut o = CellOutput::default();
                for (p, w) in self.integration.points().into_iter().enumerate() {
                    let opening = g.opening(&ue, w);
                    let r = law.update_step(opening, &self.cohesive_steps[l], &committed[p * hl..(p + 1) * hl], &mut trial[p * hl..(p + 1) * hl]);
                    let mut tangent = r.tangent;
                    let reg = self.regularization[l];
                    for (i, row) in tangent.iter_mut().enumerate() {
                        if row[i].abs() < reg {
                            row[i] += reg;
                        }
                    }
                    g.add_point_force(w, weight, r.traction, f8);
                    t[4 * p..4 * p + 4].copy_from_slice(&[tangent[0][0], tangent[0][1], tangent[1][0], tangent[1][1]]);
                    if full {
                        g.add_point_matrix(w, weight, &tangent, k64);
                    } else {
                        t[HELD_BOUND] += CohesiveGeometry::point_matrix_bound(weight, &tangent);
                    }
                    o.damage = o.damage.max(r.damage);
                    for (i, (o_open, o_trac)) in o.opening.iter_mut().zip(o.traction.iter_mut()).enumerate() {
                        *o_open += 0.5 * opening[i];
                        *o_trac += 0.5 * r.traction[i];
                    }
                }
                *out = o;
            }
            _ => unreachable!("roles are checked against cell kinds at construction"),
        }
    }
}

impl Model {
    /// Evaluates every active cell at the current `u`: internal forces, tangent values and cell
    /// outputs. Element kernels run in parallel blocks; the scatter is sequential in cell order,
    /// so results do not depend on the thread count.
    pub fn assemble(&mut self, dt: f64, pool: &mut Option<&mut dyn PointPool>) -> Result<(), SolverError> {
        self.evaluate_cells(dt, pool)?;
        self.scatter_tangent();
        self.build_mode_products();
        Ok(())
    }

    /// [`Model::assemble`] for Newton, which needs the matrix of only some of its assemblies:
    /// the start of an iteration on held factors needs only the forces, and so does a
    /// converged state whose condensation reuses the last factors, but for the condensation
    /// modes' products of its boundary cells (an affine or periodic RVE). When one block holds every cell (every RVE), the
    /// kernels keep only the material tangents each element matrix is made of, and the
    /// matrices are built and scattered on first use ([`Model::scatter_tangent`],
    /// [`Model::build_mode_products`]); the next evaluation overwrites them unused otherwise.
    /// Deciding at use, not in advance, keeps the sequence of states what it is: the matrices
    /// are built by the kernels' own operations from the same tangents and added in the same
    /// order, so every value is the eager one bit for bit; and the residual's force floor,
    /// which needs the matrix's diagonal, builds it only where a bound on the diagonal cannot
    /// show the floor to be below the forces ([`Model::residual`]). Measured on the main job's
    /// cell: building the element matrices is ≈ 0.07 of a factorization + solve per assembly,
    /// scattering them and the tie products ≈ 0.1, and a smooth RVE step uses the matrix of
    /// one assembly in three.
    pub(super) fn evaluate_cells(&mut self, dt: f64, pool: &mut Option<&mut dyn PointPool>) -> Result<(), SolverError> {
        let mut external = vec![BulkResponse { stress: Stress::zeros(), szz: 0.0, tangent: Default::default() }; self.num_external];
        if self.num_external > 0 {
            let strains: Vec<Strain> = (0..self.mesh.num_cells())
                .filter_map(|c| match (self.roles[c], self.geometry[c]) {
                    (CellRole::External(p), Geometry::Tri(g)) => Some((p, g.strain(&self.element_u3(c)))),
                    _ => None,
                })
                .fold(vec![Strain::zeros(); self.num_external], |mut v, (p, e)| {
                    v[p] = e;
                    v
                });
            let pool = pool.as_deref_mut().ok_or(PoolError::Missing)?;
            pool.evaluate(&strains, dt, &mut external)?;
        }
        let ncells = self.mesh.num_cells();
        let deferred = self.lazy_tangent && ncells <= BLOCK;
        self.f_int.fill(0.0);
        if deferred {
            self.held_bound = 0.0;
        } else {
            self.values.fill(0.0);
            if let Some(t) = self.mode_products.as_mut() {
                t.clear();
            }
        }
        let (kbuf, tbuf, fbuf) = (&mut self.kernel_matrices, &mut self.kernel_tangents, &mut self.kernel_forces);
        let (committed, mut trial, hist_offsets) = self.history.trial_chunks();
        let ctx = KernelContext {
            mesh: &self.mesh,
            u: &self.u,
            plane: self.plane,
            thickness: self.thickness,
            bulk: &self.bulk_laws,
            cohesive: &self.cohesive_laws,
            cohesive_steps: self.cohesive_laws.iter().map(|law| law.step(dt)).collect(),
            integration: self.integration,
            regularization: &self.cohesive_regularization,
            external: &external,
            dt,
        };
        for start in (0..ncells).step_by(BLOCK) {
            let end = (start + BLOCK).min(ncells);
            let block_trial = &mut trial[start..end];
            kbuf.par_chunks_mut(64)
                .zip(tbuf.par_chunks_mut(TANGENT_SLOTS))
                .zip(fbuf.par_chunks_mut(8))
                .zip(block_trial.par_iter_mut())
                .zip(self.outputs[start..end].par_iter_mut())
                .enumerate()
                .with_min_len(KERNEL_MIN_CELLS)
                .for_each(|(i, ((((k, t), f), tr), out))| {
                    let c = start + i;
                    if self.active[c] {
                        let comm = &committed[hist_offsets[c]..hist_offsets[c + 1]];
                        ctx.kernel(c, self.roles[c], &self.geometry[c], comm, tr, k, t, f, out, !deferred);
                    }
                });
            for c in start..end {
                if !self.active[c] {
                    continue;
                }
                let i = c - start;
                let nodes = self.mesh.cells[c].nodes();
                let nd = 2 * nodes.len();
                scatter_vector(&mut self.f_int, nodes, &fbuf[8 * i..8 * i + nd]);
                if deferred {
                    self.held_bound += self.pattern.cell_diagonal_entries(c) as f64 * tbuf[TANGENT_SLOTS * i + HELD_BOUND];
                } else {
                    let k_e = &kbuf[64 * i..64 * i + nd * nd];
                    scatter_matrix(&mut self.values, self.pattern.cell_slots(c), k_e);
                    if let Some(t) = self.mode_products.as_mut() {
                        t.accumulate(nodes, k_e);
                    }
                }
            }
        }
        self.matrix_pending = deferred;
        self.tangents_held = ncells <= BLOCK;
        self.products_pending = deferred && self.mode_products.is_some();
        self.tangent_fresh = true;
        Ok(())
    }

    /// Whether Newton's assemblies leave their element matrices unbuilt until something needs
    /// the matrix (`Model::evaluate_cells`; on by default, off for comparisons: the results are
    /// bit for bit the same either way).
    pub fn set_lazy_tangent(&mut self, on: bool) {
        self.lazy_tangent = on;
    }

    /// Builds the element matrices of the last evaluation and scatters them into `values`
    /// (nothing to do when they are already there).
    pub(super) fn scatter_tangent(&mut self) {
        if !std::mem::take(&mut self.matrix_pending) {
            return;
        }
        self.values.fill(0.0);
        let mut k_e = [0.0; 64];
        for c in 0..self.mesh.num_cells() {
            if self.active[c] {
                let nd = self.expand_element(c, &mut k_e);
                scatter_matrix(&mut self.values, self.pattern.cell_slots(c), &k_e[..nd * nd]);
            }
        }
    }

    /// Element matrix of cell `c` (row-major into `k_e`; returns its size) from the material
    /// tangents the last evaluation held for it, by the operations the kernel uses for it
    /// ([`CstGeometry::matrix`], [`CohesiveGeometry::add_point_matrix`]), so bit for bit the
    /// matrix an eager assembly computes.
    ///
    /// [`CstGeometry::matrix`]: crate::element::CstGeometry::matrix
    /// [`CohesiveGeometry::add_point_matrix`]: crate::element::CohesiveGeometry::add_point_matrix
    fn expand_element(&self, c: usize, k_e: &mut [f64; 64]) -> usize {
        let held = &self.kernel_tangents[TANGENT_SLOTS * c..TANGENT_SLOTS * c + 9];
        match &self.geometry[c] {
            Geometry::Tri(g) => {
                g.matrix(self.thickness, &Tangent::from_column_slice(held), (&mut k_e[..36]).try_into().unwrap());
                6
            }
            Geometry::Coh(g) => {
                k_e.fill(0.0);
                let weight = 0.5 * g.length * self.thickness;
                for (p, w) in self.integration.points().into_iter().enumerate() {
                    g.add_point_matrix(w, weight, &point_tangent(held, p), k_e);
                }
                8
            }
        }
    }

    /// Accumulates the condensation modes' products from the element matrices of the last evaluation,
    /// built for the cells a mode touches (nothing to do when they are already accumulated).
    pub(super) fn build_mode_products(&mut self) {
        if !std::mem::take(&mut self.products_pending) {
            return;
        }
        let Some(mut t) = self.mode_products.take() else { return };
        t.clear();
        let mut k_e = [0.0; 64];
        for i in 0..t.cells.len() {
            let c = t.cells[i];
            if self.active[c] {
                let nd = self.expand_element(c, &mut k_e);
                t.accumulate(self.mesh.cells[c].nodes(), &k_e[..nd * nd]);
            }
        }
        self.mode_products = Some(t);
    }

    /// A bound on the stiffness scale of the residual's force floor (mean |K_ii| over the free
    /// DOFs, [`Pattern::diagonal_scale`]) while the element matrices are held unbuilt: each
    /// diagonal entry is a sum of element entries, each at most its cell's bound
    /// ([`CstGeometry::matrix_bound`], [`CohesiveGeometry::point_matrix_bound`]), times 2 for the
    /// round-off of either sum; and at least 1, the scale of a matrix without free diagonal.
    ///
    /// [`Pattern::diagonal_scale`]: crate::assembly::Pattern::diagonal_scale
    pub(super) fn held_scale_bound(&self) -> f64 {
        let free = self.constraints.num_free();
        if free == 0 {
            return 1.0;
        }
        (2.0 * self.held_bound / free as f64).max(1.0)
    }

    pub(super) fn element_u3(&self, c: usize) -> [f64; 6] {
        let n = self.mesh.cells[c].nodes();
        std::array::from_fn(|k| self.u[dof(n[k / 2], k % 2)])
    }
}

/// Integration point `p`'s regularized 2×2 tangent from a cohesive cell's held tangents.
fn point_tangent(held: &[f64], p: usize) -> [[f64; 2]; 2] {
    [[held[4 * p], held[4 * p + 1]], [held[4 * p + 2], held[4 * p + 3]]]
}

#[cfg(test)]
mod tests {
    //! The bound that lets the residual skip building the matrix for its force floor
    //! ([`Model::held_scale_bound`]) against its definition: it must be at least the stiffness
    //! scale of the matrix the held tangents build, and each cell's entry bound at least every
    //! |entry| of its element matrix, wherever those entries land.
    use super::*;
    use crate::material::{AllenSearcy, RateIndependent, Softening};

    /// The two-block model in a small cell (0.05 across, so that the shape function gradients
    /// are ≫ 1); `fold` maps the cohesive element's top nodes onto its bottom ones, as periodic
    /// ties do at a border seam, so that off-diagonal element entries land on diagonal slots too.
    fn model(law: CohesiveLaw, fold: bool) -> Model {
        crate::model::fixtures::two_blocks(0.05, law, fold.then(|| vec![0, 1, 2, 3, 1, 5, 6, 2]))
    }

    // Source: the definitions of Pattern::diagonal_scale (mean |K_ii| over the free DOFs, 1
    // without any) and of the cell bounds (CstGeometry::matrix_bound, point_matrix_bound).
    // Setup: the two-block model unfolded and folded, with an Allen–Searcy and a bilinear
    // interface, at trial states that open, shear and close it (contact penalty) and at the
    // virgin state; the element matrices are held (lazy evaluation) and then built.
    // Expected: every |entry| of every built element matrix ≤ its cell's held bound, and the
    // scale bound ≥ the built matrix's stiffness scale; a bound that is not one would let the
    // residual drop a floor that decides convergence.
    #[test]
    fn the_held_bounds_bound_the_built_matrix() {
        let laws = [
            CohesiveLaw::AllenSearcy(AllenSearcy::new(0.02, 0.03, [0.1, 0.05], 300.0, vec![(200.0, 0.5), (100.0, 5.0)], 0.5, 0.4, 900.0).unwrap()),
            CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Bilinear, 2.0, 0.05, 500.0, 1.3, 800.0).unwrap()),
        ];
        for law in laws {
            for fold in [false, true] {
                for (opening, shear) in [(0.0, 0.0), (0.01, 0.004), (0.03, -0.02), (-0.002, 0.01)] {
                    let mut m = model(law.clone(), fold);
                    let u: Vec<f64> = (0..16)
                        .map(|d| {
                            if d / 2 >= 4 {
                                if d % 2 == 0 {
                                    opening * (1.0 + 0.1 * d as f64)
                                } else {
                                    shear
                                }
                            } else {
                                1e-4 * d as f64
                            }
                        })
                        .collect();
                    m.set_trial_displacement(&u);
                    m.evaluate_cells(0.1, &mut None).unwrap();
                    assert!(m.matrix_pending, "one block holds every cell: the matrices should be held");
                    let bound = m.held_scale_bound();
                    let mut k_e = [0.0; 64];
                    for c in 0..m.mesh.num_cells() {
                        let nd = m.expand_element(c, &mut k_e);
                        let largest = k_e[..nd * nd].iter().fold(0.0f64, |a, v| a.max(v.abs()));
                        assert!(largest <= m.kernel_tangents[TANGENT_SLOTS * c + HELD_BOUND], "cell {c}: entry {largest} above its bound (fold {fold}, opening {opening})");
                    }
                    m.scatter_tangent();
                    let scale = m.pattern.diagonal_scale(&m.values, &m.constraints);
                    assert!(scale <= bound, "scale {scale} above its bound {bound} (fold {fold}, opening {opening}, shear {shear})");
                }
            }
        }
    }
}
