//! Newton iterations on held factors corrected for the interface points whose tangent jumped
//! (model::rank_update, `Model::set_rank_updates`): these tests check that the correction saves
//! factorizations and changes the converged states only within the Newton tolerance, and the
//! condensed tangent only by about as much as condensing on the last iterate's factors does.
mod common_rve;
use common_rve::{damaging_definition, max_damage, periodic_damaging_definition, rel_diff};
use multifrac::homogenize::Rve;
use multifrac::voigt::Strain;

/// A mixed, damaging strain path, step k (with the y compression that closes interfaces).
fn path(k: usize) -> Strain {
    Strain::new(0.3e-3 * k as f64, -0.09e-3 * k as f64, 0.15e-3 * k as f64)
}

// Source: the residual decides convergence, not the iteration matrix: with and without the
// correction each step converges to the default relative residual 1e-8 of the same step
// problem; Woodbury's identity makes the corrected iteration exact at the jumped points
// (src/model/rank_update.rs tests), so a step whose one full iteration stopped short at a
// contact switch or the tension-only floor converges without a second factorization.
// Setup: the damaging cell, affine and periodic, 20 steps of a mixed path (interfaces damage
// up to separation), correction on and off, default Newton settings.
// Expected: the same homogenized stress at every step to 1e-6 relative (both within 1e-8 of the
// force scale; 1e-6 leaves room for a softening cell's conditioning); the condensed tangents
// within 1e-4 relative (the correction condenses on factors of an iterate at most 1e-3 from
// converged, `rank_update::update_below`; measured ≤ 3e-5, the level of condensing on a smooth
// step's last iterate; from iterates at 4e-3 it was 1.6e-3); some steps iterate on corrected
// factors, and the run with them factorizes less.
#[test]
fn corrected_factors_save_factorizations_not_accuracy() {
    for (label, def) in [("affine", damaging_definition()), ("periodic", periodic_damaging_definition())] {
        let (mut with, mut without): (Rve, Rve) = (def.instantiate(), def.instantiate());
        without.set_rank_updates(false);
        let (mut facts_with, mut facts_without, mut updates, mut worst) = (0, 0, 0, 0.0f64);
        for k in 1..=20 {
            let a = with.evaluate(&path(k), 0.1).unwrap();
            let b = without.evaluate(&path(k), 0.1).unwrap();
            assert!((a.stress - b.stress).norm() <= 1e-6 * b.stress.norm(), "{label} step {k}: {:?} vs {:?}", a.stress, b.stress);
            let tangent = rel_diff(&a.tangent, &b.tangent);
            assert!(tangent <= 1e-4, "{label} step {k}: tangents differ by {tangent:e}");
            worst = worst.max(tangent);
            let (cw, co) = (with.last_cost().counts, without.last_cost().counts);
            assert_eq!(co.rank_updates, 0, "{label} step {k}: updates switched off");
            updates += cw.rank_updates;
            facts_with += cw.factorizations;
            facts_without += co.factorizations;
            with.commit(&path(k));
            without.commit(&path(k));
        }
        let damage = max_damage(&with);
        eprintln!("{label}: {updates} corrected iterations, factorizations {facts_with} against {facts_without}, tangents within {worst:e}, damage {damage:.3}");
        assert!(damage > 0.2, "{label}: interface damage {damage}");
        assert!(updates > 0, "{label}: no step iterated on corrected factors");
        assert!(facts_with < facts_without, "{label}: factorizations {facts_with} with the correction, {facts_without} without");
    }
}
