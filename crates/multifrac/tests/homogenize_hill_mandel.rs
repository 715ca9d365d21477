//! Hill–Mandel macro-homogeneity of the affine RVE boundary condition, with and without
//! cohesive separation.
mod common_rve;
use common_rve::{cohesive_opening, cohesive_weight, debonding_definition, inclusion_cell, inclusion_roles, max_damage, tight_newton};
use multifrac::homogenize::{Rve, RveDefinition};
use multifrac::material::BulkLaw;
use multifrac::mesh::Cell;
use multifrac::model::ModelSpec;
use multifrac::voigt::{Plane, Strain, Stress};

/// Per-point state of the RVE after an evaluation: triangles (A·t, ε, σ) and cohesive
/// integration points (weight, δ, T).
struct Fields {
    bulk: Vec<(f64, Strain, Stress)>,
    cohesive: Vec<(f64, [f64; 2], [f64; 2])>,
}

/// Reads the fields of the last evaluation. Cohesive tractions are recomputed from the law at
/// the recomputed opening with the history at the end of the step (for the rate-independent law
/// κ_new ≥ δ_eff, so this reproduces the step's traction exactly).
fn fields(rve: &Rve) -> Fields {
    let model = rve.model();
    let (mut bulk, mut cohesive) = (Vec::new(), Vec::new());
    for (c, cell) in model.mesh().cells.iter().enumerate() {
        match cell {
            Cell::Tri3(_) => {
                let o = model.outputs()[c];
                bulk.push((model.cell_area(c) * model.thickness(), o.strain, o.stress));
            }
            Cell::Cohesive4(_) => {
                let law = &model.cohesive_laws()[0];
                let hl = law.history_len();
                let history = model.history().committed(c);
                for p in 0..2 {
                    let opening = cohesive_opening(rve, c, p);
                    let mut scratch = vec![0.0; hl];
                    let t = law.update(opening, 1.0, &history[p * hl..(p + 1) * hl], &mut scratch).traction;
                    cohesive.push((cohesive_weight(rve, c), opening, t));
                }
            }
        }
    }
    Fields { bulk, cohesive }
}

/// Source: Hill–Mandel lemma (docs/method.md §6): for u = ε̄·x on the boundary and σ in
/// equilibrium, σ̄:ε̄ = ⟨σ:ε⟩ and ⟨ε⟩ = ε̄ (divergence theorem).
/// Setup: elastic stiff circular inclusion (bonded), plane strain, ε̄ with all components.
/// Expected: both identities with σ̄ from the volume average and from the reactions. Tolerance
/// 1e-10 relative: discretely, the identity holds up to the free-DOF residual, which is at
/// round-off after the single linear solve.
#[test]
fn elastic_heterogeneous_rve_satisfies_hill_mandel() {
    let mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, false);
    let roles = inclusion_roles(&mesh);
    let laws = vec![BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()];
    let def = RveDefinition::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 0.6, bulk_laws: laws, cohesive_laws: vec![], roles }).unwrap();
    let volume = def.area() * 0.6;
    let mut rve = def.instantiate();
    let e = Strain::new(1.1e-3, -0.6e-3, 0.8e-3);
    rve.evaluate(&e, 1.0).unwrap();
    let f = fields(&rve);
    let micro: f64 = f.bulk.iter().map(|(v, eps, s)| v * s.dot(eps)).sum::<f64>() / volume;
    let mean_strain: Strain = f.bulk.iter().map(|(v, eps, _)| *v * eps).sum::<Strain>() / volume;
    for (name, s) in [("volume average", rve.volume_average_stress()), ("boundary", rve.boundary_stress())] {
        let macro_work = s.dot(&e);
        assert!((macro_work - micro).abs() <= 1e-10 * micro.abs(), "{name}: σ̄:ε̄ = {macro_work} vs ⟨σ:ε⟩ = {micro}");
    }
    assert!((mean_strain - e).norm() <= 1e-10 * e.norm(), "⟨ε⟩ = {mean_strain} vs ε̄ = {e}");
}

/// Source: principle of virtual work of the discrete RVE with the step increment Δu as virtual
/// field. Δu = Δε̄·x on the boundary, so Σ_boundary f·Δu = V σ̄:Δε̄ (σ̄ from the reactions); the
/// element forces give Σ_tri A t σ:Δε + Σ_cohesive points w T·Δδ; interior nodal forces vanish
/// at equilibrium. Hence, at the end of every step n, exactly up to the Newton residual:
///   V σ̄ₙ:Δε̄ = Σ A t σₙ:Δεₙ + Σ w Tₙ·Δδₙ.
/// Averaging this identity for the states n−1 and n (trapezoid rule) and summing over the steps
/// gives the energy balance W_macro = Σ ½(σ̄ₙ₋₁+σ̄ₙ):Δε̄ V = ½Σ A t σ:ε (elastic bulk: the
/// trapezoid is exact for a linear law) + Σ_steps Σ w ½(Tₙ₋₁+Tₙ)·Δδ (cohesive work).
/// Setup: debonding RVE, rate-independent bilinear interface; x-pull to 6e-3 in 12 steps
/// (interface past peak), then unloading with added shear in 4 steps; each step committed.
/// Expected: per-step identity and summed balance to 1e-10 relative to the step's work scale
/// (Σ|terms|): the Newton residual is 1e-13 relative, round-off of ~3000 terms ≈ 1e-13.
#[test]
fn cohesive_rve_balances_macro_work_with_bulk_energy_and_cohesive_work() {
    let def = debonding_definition();
    let volume = def.area() * def.spec().thickness;
    let mut rve = def.instantiate();
    rve.set_newton(tight_newton());
    let mut path: Vec<Strain> = (1..=12).map(|i| Strain::new(5e-4 * i as f64, 0.0, 0.0)).collect();
    path.extend((1..=4).map(|i| Strain::new(6e-3 - 7.5e-4 * i as f64, 0.0, 2.5e-4 * i as f64)));
    let (mut prev_strain, mut prev_stress) = (Strain::zeros(), Stress::zeros());
    let mut prev = fields(&rve);
    let (mut w_macro, mut w_coh, mut scale_total, mut worst) = (0.0, 0.0, 0.0, 0.0f64);
    for e in &path {
        rve.evaluate(e, 1.0).unwrap();
        rve.commit(e);
        let (s, f) = (rve.boundary_stress(), fields(&rve));
        let de = e - prev_strain;
        let macro_step = volume * s.dot(&de);
        let bulk_terms: Vec<f64> = f.bulk.iter().zip(&prev.bulk).map(|((v, eps, sig), (_, eps0, _))| v * sig.dot(&(eps - eps0))).collect();
        let coh_terms: Vec<f64> = f.cohesive.iter().zip(&prev.cohesive).map(|((w, d, t), (_, d0, _))| w * (t[0] * (d[0] - d0[0]) + t[1] * (d[1] - d0[1]))).collect();
        let micro_step: f64 = bulk_terms.iter().sum::<f64>() + coh_terms.iter().sum::<f64>();
        let scale = bulk_terms.iter().chain(&coh_terms).map(|x| x.abs()).sum::<f64>();
        worst = worst.max((macro_step - micro_step).abs() / scale);
        assert!((macro_step - micro_step).abs() <= 1e-10 * scale, "step to {e}: V σ̄:Δε̄ = {macro_step} vs {micro_step}");
        w_macro += volume * 0.5 * (prev_stress + s).dot(&de);
        w_coh += f.cohesive.iter().zip(&prev.cohesive).map(|((w, d, t), (_, d0, t0))| w * 0.5 * ((t[0] + t0[0]) * (d[0] - d0[0]) + (t[1] + t0[1]) * (d[1] - d0[1]))).sum::<f64>();
        scale_total += scale;
        (prev_strain, prev_stress, prev) = (*e, s, f);
    }
    let bulk_energy: f64 = prev.bulk.iter().map(|(v, eps, sig)| 0.5 * v * sig.dot(eps)).sum();
    eprintln!(
        "W_macro = {w_macro:.6e}, bulk energy = {bulk_energy:.6e}, cohesive work = {w_coh:.6e}, balance error {:.2e}, worst step {worst:.2e}, max damage {:.3}",
        (w_macro - bulk_energy - w_coh).abs() / scale_total,
        max_damage(&rve)
    );
    assert!(max_damage(&rve) > 0.5, "interface must have softened");
    assert!(w_coh > 0.0, "cohesive work {w_coh} must be positive (dissipation + stored)");
    assert!((w_macro - bulk_energy - w_coh).abs() <= 1e-10 * scale_total, "W_macro {w_macro} vs bulk {bulk_energy} + cohesive {w_coh}");
}
