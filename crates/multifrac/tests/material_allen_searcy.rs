//! Verification of the Allen–Searcy cohesive law (eqs. 3.33–3.35) against the closed forms of
//! docs/method.md §10 ("Allen–Searcy at constant opening rate") and central finite
//! differences.
use multifrac::material::{AllenSearcy, MaterialError};

/// Two-term Prony E^C used throughout: E(t) = 1 + 2e^{−t/0.5} + e^{−t/5}.
const E_INF: f64 = 1.0;
const TERMS: [(f64, f64); 2] = [(2.0, 0.5), (1.0, 5.0)];
const A: f64 = 2.0;
const M: f64 = 0.5;

fn law(sigma_f: [f64; 2], delta: [f64; 2]) -> AllenSearcy {
    AllenSearcy::new(delta[0], delta[1], sigma_f, E_INF, TERMS.to_vec(), A, M, 1e3).expect("valid parameters")
}

/// Closed-form hereditary integral ∫E^C(t−τ) λ̇ dτ for λ = c·t.
fn hereditary(c: f64, t: f64) -> f64 {
    c * (E_INF * t + TERMS.iter().map(|&(e, rho)| e * rho * (1.0 - (-t / rho).exp())).sum::<f64>())
}

/// Closed-form damage α = A c^m t^{m+1}/(m+1) at constant rate c.
fn damage(c: f64, t: f64) -> f64 {
    A * c.powf(M) * t.powf(M + 1.0) / (M + 1.0)
}

/// One row per step: (time, opening, traction, damage), starting from the virgin state at t = 0.
fn run(law: &AllenSearcy, opening: impl Fn(f64) -> [f64; 2], t_end: f64, steps: usize) -> Vec<(f64, [f64; 2], [f64; 2], f64)> {
    let n = law.history_len();
    let (mut committed, mut trial) = (vec![0.0; n], vec![0.0; n]);
    let mut rows = Vec::with_capacity(steps);
    let mut t_prev = 0.0;
    for k in 1..=steps {
        let t = t_end * k as f64 / steps as f64;
        let u = opening(t);
        let r = law.update(u, t - t_prev, &committed, &mut trial);
        std::mem::swap(&mut committed, &mut trial);
        rows.push((t, u, r.traction, r.damage));
        t_prev = t;
    }
    rows
}

// Source: docs/method.md §10, constant opening rate in pure mode I:
//   T = (1 − A λ̇^m t^{m+1}/(m+1))·(σ_f + λ̇[E∞t + Σ E_i ρ_i(1 − e^{−t/ρ_i})]), t_f = ((m+1)/(A λ̇^m))^{1/(m+1)}.
// Setup: δ_n = 0.5, u_n = 0.05 t (λ̇ = 0.1), σ_f,n = 0.2, two-term Prony, A = 2, m = 0.5; 1000 steps to 1.05 t_f.
// Expected: T(t), α(t) at every step before failure; failure inside the step containing t_f; T = 0 after.
// Tolerance: the scheme integrates λ linear in the step exactly, so the only
// error is round-off and we assert 1e-9 (relative to the peak traction for T, absolute for α ≤ 1).
#[test]
fn constant_rate_mode_one_matches_closed_form() {
    let l = law([0.2, 0.1], [0.5, 2.0]);
    let c: f64 = 0.1;
    let t_f = ((M + 1.0) / (A * c.powf(M))).powf(1.0 / (M + 1.0));
    let rows = run(&l, |t| [0.05 * t, 0.0], 1.05 * t_f, 1000);
    let t_peak = rows.iter().map(|r| r.2[0]).fold(0.0, f64::max);
    let mut failed_at = None;
    for &(t, _, tr, a) in &rows {
        assert!(tr[1].abs() < 1e-15, "no shear traction in mode I");
        if t < t_f {
            let alpha = damage(c, t);
            let expected = (1.0 - alpha) * (0.2 + hereditary(c, t));
            assert!((a - alpha).abs() < 1e-9, "t = {t}: α = {a}, closed form {alpha}");
            assert!((tr[0] - expected).abs() < 1e-9 * t_peak, "t = {t}: T = {}, closed form {expected}", tr[0]);
        } else {
            assert_eq!(a, 1.0, "t = {t} ≥ t_f = {t_f}: fully damaged");
            assert_eq!(tr[0], 0.0, "t = {t}: no traction after failure");
            failed_at.get_or_insert(t);
        }
    }
    let dt = 1.05 * t_f / 1000.0;
    let tf_num = failed_at.expect("the interface fails");
    assert!(tf_num >= t_f && tf_num - dt < t_f, "failure detected at {tf_num}, closed form {t_f}");
    assert!((tf_num - t_f) / t_f <= 1.05e-3, "failure time within 1e-3 relative");
}

// Source: the time-integration scheme (λ piecewise linear in time ⇒ hereditary integral and
// ∫Aλ^m dτ have O(Δt²) interpolation error, no other error: the direction is evaluated exactly at
// the step end), checked against a fine reference.
// Setup: non-proportional quadratic opening u_n = 0.1(t + t²), u_t = 0.1 t² (non-constant rate and
// direction), to t = 1.0 (before failure); N = 20, 40, …, 320 steps vs. N = 81920. The opening rate is
// non-zero at t = 0 on purpose: for λ ∝ t² from rest, λ^{m−1}·(λ − λ_lin) ~ t^{2m−2}Δt² is not integrable
// at m = 0.5 and the error becomes Δt²·ln(1/Δt) (observed orders creep up from 1.8 towards 2).
// Expected: observed order log2(e_N/e_2N) of T_n(1) and α(1) within 2 ± 0.1 for every halving; the reference error is
// (320/81920)² ≈ 1.5e-5 of the finest compared error, far below what the order estimate can see.
#[test]
fn quadratic_opening_converges_at_second_order() {
    let l = law([0.2, 0.1], [0.5, 2.0]);
    let open = |t: f64| [0.1 * (t + t * t), 0.1 * t * t];
    let t_end = 1.0;
    let reference = *run(&l, open, t_end, 81920).last().unwrap();
    assert!(reference.3 > 0.3 && reference.3 < 0.9, "test range must stay before failure, α = {}", reference.3);
    let errors: Vec<(f64, f64)> = [20, 40, 80, 160, 320]
        .iter()
        .map(|&n| {
            let r = *run(&l, open, t_end, n).last().unwrap();
            ((r.2[0] - reference.2[0]).abs(), (r.3 - reference.3).abs())
        })
        .collect();
    for w in errors.windows(2) {
        let order_t = (w[0].0 / w[1].0).log2();
        let order_a = (w[0].1 / w[1].1).log2();
        assert!((1.9..=2.1).contains(&order_t), "traction order {order_t} (errors {:?})", errors);
        assert!((1.9..=2.1).contains(&order_a), "damage order {order_a} (errors {:?})", errors);
    }
}

// Source: docs/method.md §10, mixed mode at constant rate: T_n = (v_n/(δ_n c))(1−α)h, T_t = (v_t/(δ_t c))(1−α)h,
// so T_t/T_n = (u_t/δ_t)/(u_n/δ_n).
// Setup: δ = (0.5, 2.0), u = (0.03 t, 0.16 t) ⇒ u_n/δ_n = 0.06 t, u_t/δ_t = 0.08 t, c = 0.1; σ_f = 0 in both
// directions (the ratio holds when the σ_f terms are equal); 500 steps to 0.95 t_f.
// Expected: ratio 0.08/0.06 at every step, both tractions per closed form. Tolerance 1e-9 (exact scheme).
#[test]
fn mixed_mode_ratio_and_tractions() {
    let l = law([0.0, 0.0], [0.5, 2.0]);
    let c: f64 = 0.1;
    let t_f = ((M + 1.0) / (A * c.powf(M))).powf(1.0 / (M + 1.0));
    for &(t, _, tr, a) in &run(&l, |t| [0.03 * t, 0.16 * t], 0.95 * t_f, 500) {
        let h = (1.0 - damage(c, t)) * hereditary(c, t);
        assert!((a - damage(c, t)).abs() < 1e-9);
        assert!((tr[1] / tr[0] - 0.08 / 0.06).abs() < 1e-9, "t = {t}: ratio {}", tr[1] / tr[0]);
        assert!((tr[0] - 0.6 * h).abs() < 1e-9 && (tr[1] - 0.8 * h).abs() < 1e-9, "t = {t}: T = {tr:?}, closed form {h}·(0.6, 0.8)");
    }
}

// Source: docs/method.md §10, ramp then hold: λ̇ = 0 after t₁, damage frozen, traction relaxes like the Prony
// ramp–hold: T = (1 − α_h)(σ_f + λ̇[E∞t₁ + Σ E_iρ_i(e^{−(t−t₁)/ρ_i} − e^{−t/ρ_i})]).
// The law lags the growth switch by one step (allen_searcy.rs module doc): the first hold step still grows
// by A·Δt·λ(t₁)^m (the mean of λ^m over a constant λ), so α_h = α(t₁) + A·Δt·λ(t₁)^m — the O(Δt) price of
// the lag, asserted here so that the lag cannot grow unnoticed — and from the second hold step on α is frozen.
// Setup: mode I, λ̇ = 0.1 up to t₁ = 1.0 (α(t₁) ≈ 0.42), hold to t = 20; Δt = 0.01 (t₁ is a step end).
// Expected: α(t₁) closed form at t₁; α_h during the hold, T per closed form with α_h; tolerance 1e-9 (exact
// scheme, round-off only).
#[test]
fn ramp_then_hold_freezes_damage_and_relaxes() {
    let l = law([0.2, 0.1], [0.5, 2.0]);
    let (c, t1, dt): (f64, f64, f64) = (0.1, 1.0, 0.01);
    let rows = run(&l, |t| [0.05 * t.min(t1), 0.0], 20.0, 2000);
    let alpha1 = damage(c, t1);
    let at_t1 = rows.iter().find(|r| (r.0 - t1).abs() < 1e-9).expect("t1 is a step end");
    assert!((at_t1.3 - alpha1).abs() < 1e-9, "α(t₁) = {} vs closed form {alpha1}", at_t1.3);
    let alpha_hold = alpha1 + A * dt * (c * t1).powf(M);
    for &(t, _, tr, a) in rows.iter().filter(|r| r.0 > t1 + 0.5 * dt) {
        let relax: f64 = TERMS.iter().map(|&(e, rho)| e * rho * ((-(t - t1) / rho).exp() - (-t / rho).exp())).sum();
        let expected = (1.0 - alpha_hold) * (0.2 + c * (E_INF * t1 + relax));
        assert!((a - alpha_hold).abs() < 1e-12, "t = {t}: damage {a}, expected {alpha_hold} (one lagged step, then frozen)");
        assert!((tr[0] - expected).abs() < 1e-9, "t = {t}: T = {}, closed form {expected}", tr[0]);
    }
}

// Source: the lagged growth switch (allen_searcy.rs module doc). Within one step the traction must be a smooth
// function of the opening — no jump where λ₁ crosses λ₀, which is what made RVE Newton stagnate.
// Setup: 30 committed loading steps (α ≈ 0.2), then tractions at openings λ₀(1 ± ε) for ε = 1e-10 … 1e-4
// around the committed λ₀, same Δt.
// Expected: |T(λ₀(1+ε)) − T(λ₀(1−ε))| ≤ 2ε λ₀ δ_n · |∂T/∂δ| · 1.01 (Lipschitz with the tangent); with the old
// switch the jump was ≈ A·Δt·λ₀^m·T ≈ 4e-3·T at every ε.
#[test]
fn traction_is_continuous_where_the_opening_returns_to_its_committed_value() {
    let l = law([0.2, 0.1], [0.5, 2.0]);
    let n = l.history_len();
    let (mut committed, mut trial) = (vec![0.0; n], vec![0.0; n]);
    let dt = 0.02;
    for k in 1..=30 {
        l.update([0.05 * dt * k as f64, 0.0], dt, &committed, &mut trial);
        committed.copy_from_slice(&trial);
    }
    let d0 = 0.05 * dt * 30.0;
    let tangent = l.update([d0, 0.0], dt, &committed, &mut trial).tangent[0][0];
    for eps in [1e-10, 1e-8, 1e-6, 1e-4] {
        let up = l.update([d0 * (1.0 + eps), 0.0], dt, &committed, &mut trial).traction[0];
        let dn = l.update([d0 * (1.0 - eps), 0.0], dt, &committed, &mut trial).traction[0];
        assert!(
            (up - dn).abs() <= 1.01 * 2.0 * eps * d0 * tangent.abs() + 1e-15,
            "ε = {eps}: jump {} against the tangent bound {}",
            (up - dn).abs(),
            2.0 * eps * d0 * tangent.abs()
        );
    }
}

// Source: docs/method.md §10, elastic E^C = E, mode I, σ_f = 0, k = A/((m+1)λ̇): T = (1 − kλ^{m+1})Eλ, peak at
// λ_pk = λ_f (m+2)^{−1/(m+1)}, T_pk = Eλ_pk(m+1)/(m+2), W = δ_n E λ_f²(m+1)/(2(m+3)), λ_f = k^{−1/(m+1)}.
// Setup: E = 10, δ_n = 0.5, A = 2, m = 0.5, λ̇ = 0.1; 20000 steps to 1.01 t_f.
// Expected: sampled peak traction within 1e-6 relative (flat peak, Δλ ≈ 1e-4 λ_f), peak opening within one
// step, trapezoidal work of separation within 1e-5 relative (O(Δλ²) quadrature error).
#[test]
fn elastic_cohesive_peak_and_work_of_separation() {
    let (e, dn, lam_rate) = (10.0, 0.5, 0.1);
    let l = AllenSearcy::new(dn, 1.0, [0.0, 0.0], e, vec![], A, M, 1e3).unwrap();
    let k = A / ((M + 1.0) * lam_rate);
    let lam_f = k.powf(-1.0 / (M + 1.0));
    let lam_pk = lam_f * (M + 2.0).powf(-1.0 / (M + 1.0));
    let t_pk = e * lam_pk * (M + 1.0) / (M + 2.0);
    let w = dn * e * lam_f * lam_f * (M + 1.0) / (2.0 * (M + 3.0));
    let t_f = lam_f / lam_rate;
    let n = 20000;
    let rows = run(&l, |t| [dn * lam_rate * t, 0.0], 1.01 * t_f, n);
    let (ipk, pk) = rows.iter().enumerate().max_by(|a, b| a.1 .2[0].total_cmp(&b.1 .2[0])).unwrap();
    assert!((pk.2[0] - t_pk).abs() < 1e-6 * t_pk, "peak traction {} vs {t_pk}", pk.2[0]);
    let dlam = lam_rate * 1.01 * t_f / n as f64;
    assert!((pk.1[0] / dn - lam_pk).abs() <= dlam, "peak λ {} vs {lam_pk} (row {ipk})", pk.1[0] / dn);
    let mut work = 0.0;
    let mut prev = (0.0, 0.0);
    for r in &rows {
        work += 0.5 * (r.2[0] + prev.1) * (r.1[0] - prev.0);
        prev = (r.1[0], r.2[0]);
    }
    assert!((work - w).abs() < 1e-5 * w, "work of separation {work} vs {w}");
    assert_eq!(rows.last().unwrap().3, 1.0);
}

// Source: the decisions of docs/method.md §4 (documented in allen_searcy.rs): the first step from λ = 0 uses the
// direction of the increment; at λ = 0 exactly the cohesive traction is zero even with σ_f > 0; δ_n < 0 adds
// penalty·δ_n to T_n and does not enter λ.
// Setup: one step Δt = 0.3 from the virgin state to u = (0.03, 0.16) (δ = (0.5, 2), direction (0.6, 0.8),
// λ = 0.1, rate c = 1/3); then a closed interface, then compression (−0.01, 0) and (−0.01, 0.16).
// Expected: T = d(1−α)(σ_f + c[E∞Δt + ΣE_iρ_i(1−e^{−Δt/ρ_i})]) with α = A c^m Δt^{m+1}/(m+1); zero traction
// at zero opening; T_n = −0.01·penalty in compression; with shear, T_t equals the pure-shear value; a jump
// with Δt = 0 gives the instantaneous response d(σ_f + E^C(0)λ) with no damage (and no NaN).
// Tolerance 1e-12 relative (closed-form arithmetic only).
#[test]
fn first_step_closed_crack_and_compression() {
    let l = law([0.2, 0.1], [0.5, 2.0]);
    let n = l.history_len();
    let zero = vec![0.0; n];
    let mut trial = vec![0.0; n];
    let dt = 0.3;
    let c = 0.1 / dt;
    let r = l.update([0.03, 0.16], dt, &zero, &mut trial);
    let alpha = damage(c, dt);
    let h = hereditary(c, dt);
    let expected = [0.6 * (1.0 - alpha) * (0.2 + h), 0.8 * (1.0 - alpha) * (0.1 + h)];
    for i in 0..2 {
        assert!((r.traction[i] - expected[i]).abs() < 1e-12 * expected[i], "component {i}: {:?} vs {expected:?}", r.traction);
    }
    assert!((r.damage - alpha).abs() < 1e-14);

    let jump = l.update([0.03, 0.16], 0.0, &zero, &mut trial);
    let e0 = E_INF + TERMS.iter().map(|t| t.0).sum::<f64>();
    let instantaneous = [0.6 * (0.2 + e0 * 0.1), 0.8 * (0.1 + e0 * 0.1)];
    for i in 0..2 {
        assert!((jump.traction[i] - instantaneous[i]).abs() < 1e-12 * instantaneous[i], "Δt = 0: {:?} vs {instantaneous:?}", jump.traction);
    }
    assert_eq!(jump.damage, 0.0);
    assert!(jump.tangent.iter().flatten().all(|v| v.is_finite()));

    let closed = l.update([0.0, 0.0], dt, &zero, &mut trial);
    assert_eq!(closed.traction, [0.0, 0.0], "closed crack carries no cohesive traction");
    assert_eq!(closed.damage, 0.0);

    let comp = l.update([-0.01, 0.0], dt, &zero, &mut trial);
    assert!((comp.traction[0] + 0.01 * 1e3).abs() < 1e-12 && comp.traction[1] == 0.0, "{:?}", comp.traction);
    assert_eq!(comp.damage, 0.0, "compression does not damage");

    let shear_only = l.update([0.0, 0.16], dt, &zero, &mut trial).traction[1];
    let comp_shear = l.update([-0.01, 0.16], dt, &zero, &mut trial);
    assert!((comp_shear.traction[1] - shear_only).abs() < 1e-12 * shear_only.abs());
    assert!((comp_shear.traction[0] + 10.0).abs() < 1e-12);
}

// Source: central finite differences of the update itself (same committed history and Δt), h = 1e-7.
// Setup: states (a) first step from virgin, mixed mode; (b) mid-step after 40 committed loading steps
// (α ≈ 0.3), mixed mode, step both large and small (series branch of the damage mean, r < 0.1);
// (c) unloading with damage; (d) compression with shear after damage; (e) m = 0 and m = 3 (A adjusted so that α(0.8) ≈ 0.3).
// Expected: analytic ∂T_i/∂δ_j = FD to 1e-6 relative to the largest entry (FD truncation ~h², round-off
// ~1e-16/h ≈ 1e-9 of the traction scale).
#[test]
fn tangent_matches_central_differences() {
    // A per m keeps α(0.8) ≈ 0.3 (α = A c^m t^{m+1}/(m+1), c ≈ 0.112).
    for (m, a) in [(M, A), (0.0, 0.4), (3.0, 2000.0)] {
        let l = AllenSearcy::new(0.5, 2.0, [0.2, 0.1], E_INF, TERMS.to_vec(), a, m, 1e3).unwrap();
        let n = l.history_len();
        let mut committed = vec![0.0; n];
        let mut trial = vec![0.0; n];
        check_fd(&l, [0.03, 0.16], 0.3, &committed, "first step");
        // 40 steps of mixed loading, Δt = 0.02.
        for k in 1..=40 {
            let t = 0.02 * k as f64;
            l.update([0.05 * t, 0.1 * t], 0.02, &committed, &mut trial);
            committed.copy_from_slice(&trial);
        }
        assert!(l.damage(&committed) > 0.01 && l.damage(&committed) < 0.9, "m = {m}: α = {}", l.damage(&committed));
        check_fd(&l, [0.05 * 0.9, 0.1 * 0.85], 0.02, &committed, "mid-step, large increment");
        check_fd(&l, [0.05 * 0.8 + 1e-3, 0.1 * 0.8 + 2e-3], 0.02, &committed, "mid-step, small increment");
        check_fd(&l, [0.05 * 0.6, 0.1 * 0.7], 0.02, &committed, "unloading");
        check_fd(&l, [-0.01, 0.1 * 0.9], 0.02, &committed, "compression with shear");
    }
}

fn check_fd(l: &AllenSearcy, u: [f64; 2], dt: f64, committed: &[f64], label: &str) {
    let mut trial = vec![0.0; l.history_len()];
    let r = l.update(u, dt, committed, &mut trial);
    let scale = r.tangent.iter().flatten().fold(0.0f64, |a, b| a.max(b.abs()));
    let h = 1e-7;
    for j in 0..2 {
        let (mut up, mut dn) = (u, u);
        up[j] += h;
        dn[j] -= h;
        let tp = l.update(up, dt, committed, &mut trial).traction;
        let tm = l.update(dn, dt, committed, &mut trial).traction;
        for i in 0..2 {
            let fd = (tp[i] - tm[i]) / (2.0 * h);
            assert!((fd - r.tangent[i][j]).abs() < 1e-6 * scale, "{label}: ∂T{i}/∂δ{j} analytic {} vs FD {fd}", r.tangent[i][j]);
        }
    }
}

// Source: the `allen_searcy` keys (README, "Configs"); constructor contract (MaterialError names the offending key).
// Setup: one bad value at a time (NaN, negative, zero where > 0 is required). Expected: the key named.
#[test]
fn bad_parameters_name_the_key() {
    let ok = |dn, dt, sf, ei, p: Vec<(f64, f64)>, a, m, pen| AllenSearcy::new(dn, dt, sf, ei, p, a, m, pen);
    let key = |r: Result<AllenSearcy, MaterialError>| match r {
        Err(MaterialError::InvalidParameter { key, .. }) => key,
        Ok(_) => "accepted".to_string(),
    };
    let p = TERMS.to_vec();
    assert!(ok(0.5, 2.0, [0.0, 0.0], 1.0, p.clone(), 2.0, 0.5, 1e3).is_ok());
    assert_eq!(key(ok(f64::NAN, 2.0, [0.0, 0.0], 1.0, p.clone(), 2.0, 0.5, 1e3)), "delta_n");
    assert_eq!(key(ok(0.5, 0.0, [0.0, 0.0], 1.0, p.clone(), 2.0, 0.5, 1e3)), "delta_t");
    assert_eq!(key(ok(0.5, 2.0, [-1.0, 0.0], 1.0, p.clone(), 2.0, 0.5, 1e3)), "sigma_f");
    assert_eq!(key(ok(0.5, 2.0, [0.0, 0.0], -1.0, p.clone(), 2.0, 0.5, 1e3)), "E_inf");
    assert_eq!(key(ok(0.5, 2.0, [0.0, 0.0], 0.0, vec![], 2.0, 0.5, 1e3)), "E_inf");
    assert_eq!(key(ok(0.5, 2.0, [0.0, 0.0], 1.0, vec![(1.0, -1.0)], 2.0, 0.5, 1e3)), "prony");
    assert_eq!(key(ok(0.5, 2.0, [0.0, 0.0], 1.0, vec![(f64::NAN, 1.0)], 2.0, 0.5, 1e3)), "prony");
    assert_eq!(key(ok(0.5, 2.0, [0.0, 0.0], 1.0, p.clone(), -2.0, 0.5, 1e3)), "A");
    assert_eq!(key(ok(0.5, 2.0, [0.0, 0.0], 1.0, p.clone(), 2.0, f64::NAN, 1e3)), "m");
    assert_eq!(key(ok(0.5, 2.0, [0.0, 0.0], 1.0, p, 2.0, 0.5, -1.0)), "penalty");
}

// Source: the tension-only floor of the traction magnitude (allen_searcy.rs module doc). After a shear
// opening is loaded and undone, the Prony branches hold negative memory r; the printed law's traction
// u_t/λ·(1 − α)(E′λ + r) then jumps by 2(1 − α)|r| where δ_t changes sign, a set-valued response on which
// Newton cycles. With the floor the traction is continuous (zero in |δ_t| < |r|δ_t/E′).
// Setup: σ_f = 0; 20 loading steps of δ_t to 0.1, then one step of Δt = 0.02 back near zero; under
// compression δ_n = −0.01 (so λ = |δ_t|/δ_t). Expected: the memory is negative (checked), T_t(±ε) → 0 for
// ε = 1e-12 … 1e-6, and the FD tangent matches the analytic one (zero there) to 1e-6 of the scale.
#[test]
fn shear_traction_is_continuous_through_zero_after_unloading() {
    let l = law([0.0, 0.0], [0.5, 2.0]);
    let n = l.history_len();
    let (mut committed, mut trial) = (vec![0.0; n], vec![0.0; n]);
    for k in 1..=20 {
        l.update([-0.01, 0.005 * k as f64], 0.02, &committed, &mut trial);
        committed.copy_from_slice(&trial);
    }
    // The memory r = T at λ → 0 without the floor: E′·0 + Σ(decay h0 − k λ0) < 0 is what the floor guards.
    let tiny = l.update([-0.01, 1e-9], 0.02, &committed, &mut trial);
    assert_eq!(tiny.traction[1], 0.0, "negative memory: floored to zero near λ = 0, got {:?}", tiny.traction);
    for eps in [1e-12, 1e-9, 1e-6] {
        let up = l.update([-0.01, eps], 0.02, &committed, &mut trial).traction[1];
        let dn = l.update([-0.01, -eps], 0.02, &committed, &mut trial).traction[1];
        assert!((up - dn).abs() < 1e-12, "ε = {eps}: T_t jumps by {} across δ_t = 0", up - dn);
    }
    check_fd(&l, [-0.01, 1e-4], 0.02, &committed, "floored shear near zero");
    // Far enough out the traction is the law's again (positive magnitude).
    let far = l.update([-0.01, 0.09], 0.02, &committed, &mut trial);
    assert!(far.traction[1] > 0.0, "reloaded shear carries traction: {:?}", far.traction);
}
