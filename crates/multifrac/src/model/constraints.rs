//! Prescribed DOFs and their ramping, periodic ties, external forces and reactions.
use super::{MeanStrain, Model};
use crate::dof::{dof, Constraints};
use crate::voigt::{Strain, Stress};

impl Model {
    /// Prescribes `dof` with the value it must reach at the end of the next step; for a DOF of
    /// a tied (slave) node, the value is its offset from its master.
    pub fn prescribe(&mut self, dof: usize, end_value: f64) {
        self.constraints.fix(dof);
        self.target[dof] = end_value;
    }

    /// Releases a prescribed DOF (it becomes free from the next step on).
    pub fn release(&mut self, dof: usize) {
        self.constraints.release(dof);
    }

    /// The prescribed-DOF mask.
    pub fn constraints(&self) -> &Constraints {
        &self.constraints
    }

    /// External nodal forces to be reached at the end of the next step (full DOF vector).
    pub fn set_external_forces(&mut self, f: &[f64]) {
        self.f_ext_target.copy_from_slice(f);
    }

    /// Prescribed DOFs and tie offsets at fraction `s` of the way from `start_u` to their targets.
    pub(super) fn move_prescribed_to(&mut self, start_u: &[f64], s: f64) {
        for (d, &start) in start_u.iter().enumerate() {
            if self.constraints.is_fixed(d) {
                self.u[d] = start + s * (self.target[d] - start);
            }
        }
        self.ramp_ties(start_u, s);
        if let Some(m) = self.mean.as_mut() {
            m.ramp(start_u, s);
            m.make_feasible(&mut self.u, &self.constraints);
        }
    }

    /// Offsets of the ties at fraction `s` of the step that starts from `start_u`, and the
    /// slave displacements that follow from them.
    pub(super) fn ramp_ties(&mut self, start_u: &[f64], s: f64) {
        for (t, &(slave, master)) in self.ties.iter().enumerate() {
            for comp in 0..2 {
                let (ds, dm) = (dof(slave, comp), dof(master, comp));
                let start = start_u[ds] - start_u[dm];
                self.tie_offsets[t][comp] = start + s * (self.target[ds] - start);
            }
        }
        self.apply_ties();
    }

    /// Moves every slave node with its master.
    pub(super) fn apply_ties(&mut self) {
        for (t, &(slave, master)) in self.ties.iter().enumerate() {
            for comp in 0..2 {
                self.u[dof(slave, comp)] = self.u[dof(master, comp)] + self.tie_offsets[t][comp];
            }
        }
    }

    /// Sets the free DOFs of the current displacement (the Newton start of the next
    /// [`Model::advance`]); prescribed DOFs are left to `advance`.
    pub fn set_initial_guess(&mut self, u: &[f64]) {
        for (d, v) in u.iter().enumerate() {
            if !self.constraints.is_fixed(d) {
                self.u[d] = *v;
            }
        }
    }

    /// Internal work rate check helper: total stored/dissipated work is computed by callers.
    /// Sum of internal forces over `dofs` (a reaction).
    pub fn reaction(&self, dofs: &[usize]) -> f64 {
        dofs.iter().map(|&d| self.f_int[d]).sum()
    }

    /// Constrains the model's boundary average strain ([`mean_strain`]; the minimal kinematic RVE
    /// boundary condition). Newton, the residual and [`Model::condense`] honour it; the
    /// path-following primitives ([`Model::factorize_and_solve`]) do not.
    pub(crate) fn set_mean_strain_constraint(&mut self, constraint: MeanStrain) {
        self.mean = Some(constraint);
    }

    /// The constrained average strain at the end of the next step (no-op without the constraint).
    pub(crate) fn prescribe_mean_strain(&mut self, strain: &Strain) {
        if let Some(m) = self.mean.as_mut() {
            m.set_strain(strain);
        }
    }

    /// The forces conjugate to the constrained average strain, `Hᵀλ` with λ the multiplier of the
    /// last evaluation (see [`mean_strain`]); `None` without the constraint.
    pub(crate) fn mean_strain_forces(&self) -> Option<Stress> {
        let m = self.mean.as_ref()?;
        let unbalanced: Vec<f64> = self.f_int.iter().zip(&self.f_ext_target).map(|(i, e)| i - e).collect();
        Some(m.per_mode().transpose() * m.multiplier(&unbalanced, &self.constraints))
    }
}
