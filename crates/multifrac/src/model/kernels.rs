//! Element kernels and assembly: internal forces, the tangent and the cell outputs of
//! every active cell, in parallel blocks with a sequential scatter.
use super::{CellOutput, CellRole, Geometry, Model, PointPool};
use crate::assembly::{scatter_matrix, scatter_vector};
use crate::dof::dof;
use crate::element::CohesiveIntegration;
use crate::material::{BulkLaw, BulkResponse, CohesiveLaw};
use crate::mesh::Mesh;
use crate::solver::{PoolError, SolverError};
use crate::voigt::{Plane, Strain, Stress};
use rayon::prelude::*;

/// Cells per parallel block of element kernels (bounds the kernel buffer to a few MB).
pub(super) const BLOCK: usize = 8192;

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
    integration: CohesiveIntegration,
    regularization: &'a [f64],
    external: &'a [BulkResponse],
    dt: f64,
}

impl KernelContext<'_> {
    #[allow(clippy::too_many_arguments)]
    fn kernel(&self, c: usize, role: CellRole, geom: &Geometry, committed: &[f64], trial: &mut [f64], k: &mut [f64], f: &mut [f64], out: &mut CellOutput) {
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
                let (k36, f6): (&mut [f64; 36], &mut [f64; 6]) = ((&mut k[..36]).try_into().unwrap(), (&mut f[..6]).try_into().unwrap());
                g.kernel(self.thickness, &resp.stress, &resp.tangent, k36, f6);
                *out = CellOutput { strain, stress: resp.stress, szz: resp.szz, ..Default::default() };
            }
            (Geometry::Coh(g), CellRole::Cohesive(l)) => {
                let law = &self.cohesive[l];
                let ue: [f64; 8] = std::array::from_fn(|i| self.u[dof(nodes[i / 2], i % 2)]);
                let (k64, f8): (&mut [f64; 64], &mut [f64; 8]) = (k.try_into().unwrap(), f.try_into().unwrap());
                k64.fill(0.0);
                f8.fill(0.0);
                let hl = law.history_len();
                let weight = 0.5 * g.length * self.thickness;
                let mut o = CellOutput::default();
                for (p, w) in self.integration.points().into_iter().enumerate() {
                    let opening = g.opening(&ue, w);
                    let r = law.update(opening, self.dt, &committed[p * hl..(p + 1) * hl], &mut trial[p * hl..(p + 1) * hl]);
                    let mut tangent = r.tangent;
                    let reg = self.regularization[l];
                    for (i, row) in tangent.iter_mut().enumerate() {
                        if row[i].abs() < reg {
                            row[i] += reg;
                        }
                    }
                    g.add_point(w, weight, r.traction, &tangent, k64, f8);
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
        self.tie_products();
        Ok(())
    }

    /// [`Model::assemble`] for Newton, which needs the matrix of only some of its assemblies:
    /// the start of an iteration on held factors needs only the forces, and so does a
    /// converged state whose condensation reuses the last factors, but for the tie products of
    /// its boundary cells (a periodic RVE). When one block holds every cell (every RVE), the
    /// element matrices stay in the kernel buffer and are scattered on first use
    /// ([`Model::scatter_tangent`], [`Model::tie_products`]); the next evaluation overwrites
    /// them unused otherwise. Deciding at use, not in advance, keeps the sequence of states
    /// what it is: the scatter only moves, never changes, what is added (same contributions,
    /// same order), and the residual's force floor takes its stiffness scale from a diagonal
    /// summed from the same contributions in the same order ([`Pattern::cell_diagonal`]), so
    /// it is bit for bit the assembled matrix's. Measured on the main job's cell: the scatter,
    /// the tie products and the zeroing are ≈ 0.1 of a factorization + solve per assembly, and
    /// a smooth RVE step uses the matrix of one assembly in three.
    ///
    /// [`Pattern::cell_diagonal`]: crate::assembly::Pattern::cell_diagonal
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
            self.held_diagonal.resize(self.num_dofs(), 0.0);
            self.held_diagonal.fill(0.0);
        } else {
            self.values.fill(0.0);
            if let Some(t) = self.tie_modes.as_mut() {
                t.clear();
            }
        }
        let (kbuf, fbuf) = (&mut self.kernel_matrices, &mut self.kernel_forces);
        let (committed, mut trial, hist_offsets) = self.history.trial_chunks();
        let ctx = KernelContext {
            mesh: &self.mesh,
            u: &self.u,
            plane: self.plane,
            thickness: self.thickness,
            bulk: &self.bulk_laws,
            cohesive: &self.cohesive_laws,
            integration: self.integration,
            regularization: &self.cohesive_regularization,
            external: &external,
            dt,
        };
        for start in (0..ncells).step_by(BLOCK) {
            let end = (start + BLOCK).min(ncells);
            let block_trial = &mut trial[start..end];
            kbuf.par_chunks_mut(64)
                .zip(fbuf.par_chunks_mut(8))
                .zip(block_trial.par_iter_mut())
                .zip(self.outputs[start..end].par_iter_mut())
                .enumerate()
                .with_min_len(KERNEL_MIN_CELLS)
                .for_each(|(i, (((k, f), tr), out))| {
                    let c = start + i;
                    if self.active[c] {
                        let comm = &committed[hist_offsets[c]..hist_offsets[c + 1]];
                        ctx.kernel(c, self.roles[c], &self.geometry[c], comm, tr, k, f, out);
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
                let k_e = &kbuf[64 * i..64 * i + nd * nd];
                if deferred {
                    for &(e, d) in self.pattern.cell_diagonal(c) {
                        self.held_diagonal[d as usize] += k_e[e as usize];
                    }
                } else {
                    scatter_matrix(&mut self.values, self.pattern.cell_slots(c), k_e);
                    if let Some(t) = self.tie_modes.as_mut() {
                        t.accumulate(nodes, k_e);
                    }
                }
            }
        }
        self.matrix_pending = deferred;
        self.ties_pending = deferred && self.tie_modes.is_some();
        self.tangent_fresh = true;
        Ok(())
    }

    /// Whether Newton's assemblies leave their element matrices unscattered until something
    /// needs the matrix (`Model::evaluate_cells`; on by default, off for comparisons: the
    /// results are bit for bit the same either way).
    pub fn set_lazy_tangent(&mut self, on: bool) {
        self.lazy_tangent = on;
    }

    /// Scatters the element matrices held by the last evaluation into `values` (nothing to do
    /// when they are already there).
    pub(super) fn scatter_tangent(&mut self) {
        if !std::mem::take(&mut self.matrix_pending) {
            return;
        }
        self.values.fill(0.0);
        for c in 0..self.mesh.num_cells() {
            if self.active[c] {
                let nd = 2 * self.mesh.cells[c].nodes().len();
                scatter_matrix(&mut self.values, self.pattern.cell_slots(c), &self.kernel_matrices[64 * c..64 * c + nd * nd]);
            }
        }
    }

    /// Accumulates the tie modes' products from the element matrices held by the last
    /// evaluation (nothing to do when they are already accumulated).
    pub(super) fn tie_products(&mut self) {
        if !std::mem::take(&mut self.ties_pending) {
            return;
        }
        let Some(t) = self.tie_modes.as_mut() else { return };
        t.clear();
        let cells = std::mem::take(&mut t.cells);
        for &c in &cells {
            if self.active[c] {
                let nodes = self.mesh.cells[c].nodes();
                let nd = 2 * nodes.len();
                t.accumulate(nodes, &self.kernel_matrices[64 * c..64 * c + nd * nd]);
            }
        }
        t.cells = cells;
    }

    /// Stiffness scale of the residual's force floor ([`Model::residual`]): mean |K_ii| over the
    /// free DOFs of the last evaluation's tangent, from the diagonal summed on its own while the
    /// element matrices are held (bit for bit the assembled diagonal, [`Pattern::cell_diagonal`]).
    ///
    /// [`Pattern::cell_diagonal`]: crate::assembly::Pattern::cell_diagonal
    pub(super) fn stiffness_scale(&self) -> f64 {
        if self.matrix_pending {
            self.pattern.diagonal_scale_of(&self.held_diagonal, &self.constraints)
        } else {
            self.pattern.diagonal_scale(&self.values, &self.constraints)
        }
    }

    pub(super) fn element_u3(&self, c: usize) -> [f64; 6] {
        let n = self.mesh.cells[c].nodes();
        std::array::from_fn(|k| self.u[dof(n[k / 2], k % 2)])
    }
}
