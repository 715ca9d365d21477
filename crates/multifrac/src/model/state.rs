//! The committed state: save and restore (checkpoints, RVE snapshots, probe loadings).
use super::{CellOutput, Model, PreviousStep};
use crate::state::HistoryStore;

/// Committed state of a model (checkpoints), see [`Model::save_state`].
#[derive(Debug, Clone, PartialEq)]
pub struct ModelState {
    pub u: Vec<f64>,
    pub history: Vec<f64>,
    pub active: Vec<bool>,
    pub fixed: Vec<bool>,
    pub target: Vec<f64>,
    pub f_ext: Vec<f64>,
    pub time: f64,
    /// The last step's displacement change and length ([`Model::previous_step`]); empty and 0
    /// when there is none (step extrapolation off, or no step taken yet).
    pub previous_du: Vec<f64>,
    pub previous_dt: f64,
}

impl Model {
    /// Committed displacements.
    pub fn committed_u(&self) -> &[f64] {
        &self.u_committed
    }

    /// Overwrites the committed state (checkpoint restore, RVE snapshot restore).
    pub fn restore_state(&mut self, u: &[f64], history: &[f64], time: f64) -> bool {
        if u.len() != self.u.len() || !self.history.restore(history) {
            return false;
        }
        self.u.copy_from_slice(u);
        self.u_committed.copy_from_slice(u);
        self.time = time;
        self.factor_fresh = false;
        true
    }

    /// Restores a trial state saved from `u`, the trial history, the cell outputs and the
    /// internal forces (used after probe loadings). The tangent must be reassembled before use.
    pub fn restore_trial(&mut self, u: &[f64], history_trial: &[f64], outputs: &[CellOutput], f_int: &[f64]) {
        self.u.copy_from_slice(u);
        self.history.set_trial(history_trial);
        self.outputs.copy_from_slice(outputs);
        self.f_int.copy_from_slice(f_int);
        self.tangent_fresh = false;
        self.factor_fresh = false;
    }

    /// Everything a restart needs: committed displacements and history, element status,
    /// prescribed-DOF mask and targets, committed external forces, time.
    pub fn save_state(&self) -> ModelState {
        ModelState {
            u: self.u_committed.clone(),
            history: self.history.committed_values().to_vec(),
            active: self.active.clone(),
            fixed: self.constraints.mask().to_vec(),
            target: self.target.clone(),
            f_ext: self.f_ext_committed.clone(),
            time: self.time,
            previous_du: self.previous_step.as_ref().map(|p| p.du.clone()).unwrap_or_default(),
            previous_dt: self.previous_step.as_ref().map_or(0.0, |p| p.dt),
        }
    }

    /// Restores a [`ModelState`]; `false` (and nothing changed) if it belongs to another model.
    pub fn restore_saved_state(&mut self, s: &ModelState) -> bool {
        let n = self.num_dofs();
        if s.u.len() != n
            || s.target.len() != n
            || s.f_ext.len() != n
            || s.fixed.len() != n
            || s.active.len() != self.active.len()
            || s.history.len() != self.history.committed_values().len()
            || !(s.previous_du.is_empty() || s.previous_du.len() == n)
        {
            return false;
        }
        self.restore_state(&s.u, &s.history, s.time);
        // Held element matrices belong to the assembly with the old element status.
        self.scatter_tangent();
        self.build_mode_products();
        self.active.copy_from_slice(&s.active);
        for (d, &f) in s.fixed.iter().enumerate() {
            if f {
                self.constraints.fix(d);
            } else {
                self.constraints.release(d);
            }
        }
        self.target.copy_from_slice(&s.target);
        self.f_ext_committed.copy_from_slice(&s.f_ext);
        self.f_ext_target.copy_from_slice(&s.f_ext);
        self.previous_step = (self.step_extrapolation && s.previous_dt > 0.0 && !s.previous_du.is_empty()).then(|| PreviousStep { du: s.previous_du.clone(), dt: s.previous_dt });
        true
    }

    /// Committed history values (for checkpoints).
    pub fn history(&self) -> &HistoryStore {
        &self.history
    }

    /// Mutable history (for checkpoints and RVE snapshots).
    pub fn history_mut(&mut self) -> &mut HistoryStore {
        &mut self.history
    }

    /// Overwrites the current (trial) displacement, prescribed DOFs included, for a caller that
    /// drives its own solve (`examples/bench_elastic.rs` times the phases of one); the last
    /// assembly is stale until the next one.
    pub fn set_trial_displacement(&mut self, u: &[f64]) {
        self.u.copy_from_slice(u);
        self.tangent_fresh = false;
        self.factor_fresh = false;
    }
}
