//! Verification of the Prony viscoelastic bulk law (eqs. 3.31–3.32, 3.41–3.46) against the closed
//! forms of docs/method.md §10 ("Prony viscoelastic bulk") and central finite differences.
use multifrac::material::{BulkLaw, MaterialError, Viscoelastic};
use multifrac::voigt::{Plane, Strain};

/// E(t) = 1000 + 2000e^{−t/0.5} + 500e^{−t/10}, ν = 0.3.
const E_INF: f64 = 1000.0;
const TERMS: [(f64, f64); 2] = [(2000.0, 0.5), (500.0, 10.0)];
const NU: f64 = 0.3;

fn law() -> BulkLaw {
    BulkLaw::Viscoelastic(Viscoelastic::new(E_INF, TERMS.to_vec(), NU).expect("valid parameters"))
}

fn modulus(t: f64) -> f64 {
    E_INF + TERMS.iter().map(|&(e, rho)| e * (-t / rho).exp()).sum::<f64>()
}

/// Drives `law` through the strain `eps(t)` at the given (non-uniform) step ends, from a jump at t = 0.
fn run(law: &BulkLaw, plane: Plane, eps: impl Fn(f64) -> Strain, times: &[f64]) -> Vec<(f64, multifrac::material::BulkResponse)> {
    let n = law.history_len();
    let (mut committed, mut trial) = (vec![0.0; n], vec![0.0; n]);
    let mut t_prev = times[0];
    let mut out = Vec::new();
    for &t in times {
        let r = law.update(plane, &eps(t), t - t_prev, &committed, &mut trial);
        std::mem::swap(&mut committed, &mut trial);
        out.push((t, r));
        t_prev = t;
    }
    out
}

/// Step ends with growing steps (0.001 … ~1) up to `t_end`, plus any `extra` times, sorted.
fn times(t_end: f64, extra: &[f64]) -> Vec<f64> {
    let mut ts = vec![0.0];
    let mut dt = 1e-3;
    while ts[ts.len() - 1] + dt < t_end {
        ts.push(ts[ts.len() - 1] + dt);
        dt *= 1.05;
    }
    ts.push(t_end);
    ts.extend_from_slice(extra);
    ts.sort_by(f64::total_cmp);
    ts.dedup();
    ts
}

// Source: docs/method.md §10, step strain σ(t) = ε₀E(t) times the elastic factor of ν.
// Setup: plane strain, jump at t = 0 (Δt = 0 update from the virgin state) to ε = (ε₀, 0, γ₀) with
// ε₀ = 1e-3, γ₀ = 2e-3, held to t = 30 with growing steps.
// Expected: σ_xx = E(t)ε₀(1−ν)/((1+ν)(1−2ν)), σ_yy = E(t)ε₀ν/((1+ν)(1−2ν)), σ_xy = E(t)γ₀/(2(1+ν)),
// σ_zz = ν(σ_xx + σ_yy); no NaN at Δt = 0. Tolerance 1e-10 relative: the recursion is exact for piecewise
// linear strain, only round-off remains.
#[test]
fn step_strain_relaxes_with_e_of_t() {
    let (e0, g0) = (1e-3, 2e-3);
    let f = 1.0 / ((1.0 + NU) * (1.0 - 2.0 * NU));
    for (t, r) in run(&law(), Plane::Strain, |_| Strain::new(e0, 0.0, g0), &times(30.0, &[])) {
        let e = modulus(t);
        let expected = [e * e0 * (1.0 - NU) * f, e * e0 * NU * f, e * g0 / (2.0 * (1.0 + NU))];
        for (i, (got, want)) in r.stress.iter().zip(expected).enumerate() {
            assert!((got - want).abs() < 1e-10 * want.abs(), "t = {t}, σ[{i}] = {got} vs {want}");
        }
        let szz = NU * (expected[0] + expected[1]);
        assert!((r.szz - szz).abs() < 1e-10 * szz);
    }
}

// Source: docs/method.md §10, constant strain rate σ = ε̇[E∞t + Σ E_iρ_i(1 − e^{−t/ρ_i})] and ramp–hold
// σ = ε̇[E∞t₁ + Σ E_iρ_i(e^{−(t−t₁)/ρ_i} − e^{−t/ρ_i})].
// Setup: plane stress uniaxial stress path ε = (ε̇t, −νε̇t, 0) (constant ν ⇒ σ_yy = 0 exactly), ε̇ = 1e-3,
// ramp to t₁ = 2 (a step end), hold to 40, growing steps.
// Expected: σ_xx per the closed forms, σ_yy = σ_xy = 0 (to 1e-10 of σ_xx), σ_zz = 0. Tolerance 1e-10 relative.
#[test]
fn constant_rate_and_ramp_hold() {
    let (rate, t1) = (1e-3, 2.0);
    let eps = |t: f64| {
        let e = rate * t.min(t1);
        Strain::new(e, -NU * e, 0.0)
    };
    for (t, r) in run(&law(), Plane::Stress, eps, &times(40.0, &[t1])) {
        let expected = if t <= t1 {
            rate * (E_INF * t + TERMS.iter().map(|&(e, rho)| e * rho * (1.0 - (-t / rho).exp())).sum::<f64>())
        } else {
            rate * (E_INF * t1 + TERMS.iter().map(|&(e, rho)| e * rho * ((-(t - t1) / rho).exp() - (-t / rho).exp())).sum::<f64>())
        };
        let scale = expected.abs().max(1e-300);
        assert!((r.stress[0] - expected).abs() < 1e-10 * scale, "t = {t}: σ_xx = {} vs {expected}", r.stress[0]);
        assert!(r.stress[1].abs() < 1e-10 * scale && r.stress[2].abs() < 1e-10 * scale, "t = {t}: {:?}", r.stress);
        assert_eq!(r.szz, 0.0);
    }
}

// Source: docs/method.md §10, creep of a one-term solid (E₀ = E∞ + E₁) under constant σ₀:
// ε(t) = σ₀[1/E∞ − (E₁/(E∞E₀))·exp(−tE∞/(E₀ρ₁))].
// Setup: plane stress, E∞ = 1000, E₁ = 3000, ρ₁ = 1, ν = 0.3; σ = (σ₀, 0, 0) with σ₀ = 2 applied at t = 0 and
// held; strain found per step by Newton at the material point using the law's tangent (stress control);
// uniform Δt = 0.02 and 0.01 to t = 10 (retardation time E₀ρ₁/E∞ = 4).
// Expected: Newton converges in ≤ 3 iterations (the law is linear); the strain is exact at t = 0 and the
// error elsewhere falls at second order (piecewise linear strain, ratio 4 ± 0.2 on halving); at Δt = 0.01
// it is below 1e-5 relative; ε_yy = −νε_xx to 1e-12.
#[test]
fn creep_under_load_control() {
    let (e_inf, e1, rho, sigma0) = (1000.0, 3000.0, 1.0, 2.0);
    let law = BulkLaw::Viscoelastic(Viscoelastic::new(e_inf, vec![(e1, rho)], NU).unwrap());
    let e0 = e_inf + e1;
    let exact = |t: f64| sigma0 * (1.0 / e_inf - e1 / (e_inf * e0) * (-t * e_inf / (e0 * rho)).exp());
    let mut max_err = Vec::new();
    for steps in [500usize, 1000] {
        let dt = 10.0 / steps as f64;
        let n = law.history_len();
        let (mut committed, mut trial) = (vec![0.0; n], vec![0.0; n]);
        let mut strain = Strain::zeros();
        let target = Strain::new(sigma0, 0.0, 0.0);
        let mut err: f64 = 0.0;
        for k in 0..=steps {
            let step = if k == 0 { 0.0 } else { dt };
            let mut iterations = 0;
            loop {
                let r = law.update(Plane::Stress, &strain, step, &committed, &mut trial);
                let residual = r.stress - target;
                if residual.norm() < 1e-12 * sigma0 {
                    break;
                }
                iterations += 1;
                assert!(iterations <= 3, "Newton did not converge at step {k}");
                strain -= r.tangent.lu().solve(&residual).expect("non-singular tangent");
            }
            std::mem::swap(&mut committed, &mut trial);
            let t = k as f64 * dt;
            if k == 0 {
                assert!((strain[0] - sigma0 / e0).abs() < 1e-12 * strain[0], "instantaneous compliance");
            }
            assert!((strain[1] + NU * strain[0]).abs() < 1e-12 * strain[0]);
            err = err.max((strain[0] - exact(t)).abs() / exact(t));
        }
        max_err.push(err);
    }
    let ratio = max_err[0] / max_err[1];
    assert!((ratio - 4.0).abs() < 0.2, "error ratio {ratio} ({max_err:?})");
    assert!(max_err[1] < 1e-5, "{max_err:?}");
}

// Source: central finite differences of the update (same committed state and Δt), h = 1e-8 on strains ~1e-3.
// Setup: committed history after 10 steps of a non-proportional path; a trial strain mid-step; Δt = 0.1, 0
// and 1e3; plane strain and plane stress. Also initial_tangent = the Δt = 0 tangent.
// Expected: tangent = FD to 1e-7 relative of the largest entry (the law is linear in the strain: FD is exact
// up to round-off ~1e-16·σ/h).
#[test]
fn tangent_matches_central_differences() {
    let law = law();
    let n = law.history_len();
    for plane in [Plane::Strain, Plane::Stress] {
        let mut committed = vec![0.0; n];
        let mut trial = vec![0.0; n];
        for k in 1..=10 {
            let t = 0.1 * k as f64;
            law.update(plane, &Strain::new(1e-3 * t, -2e-4 * t * t, 5e-4 * t), 0.1, &committed, &mut trial);
            committed.copy_from_slice(&trial);
        }
        let e = Strain::new(1.3e-3, -2.5e-4, 6e-4);
        for dt in [0.1, 0.0, 1e3] {
            let r = law.update(plane, &e, dt, &committed, &mut trial);
            let scale = r.tangent.abs().max();
            for j in 0..3 {
                let h = 1e-8;
                let (mut up, mut dn) = (e, e);
                up[j] += h;
                dn[j] -= h;
                let sp = law.update(plane, &up, dt, &committed, &mut trial).stress;
                let sm = law.update(plane, &dn, dt, &committed, &mut trial).stress;
                for i in 0..3 {
                    let fd = (sp[i] - sm[i]) / (2.0 * h);
                    assert!((fd - r.tangent[(i, j)]).abs() < 1e-7 * scale, "{plane:?} dt = {dt}: C[{i}{j}] {} vs FD {fd}", r.tangent[(i, j)]);
                }
            }
            if dt == 0.0 {
                assert!((r.tangent - law.initial_tangent(plane)).abs().max() < 1e-12 * scale);
            }
        }
    }
}

// Source: constructor contract (MaterialError names the key). Setup: one bad value at a time.
#[test]
fn bad_parameters_name_the_key() {
    let key = |r: Result<Viscoelastic, MaterialError>| match r {
        Err(MaterialError::InvalidParameter { key, .. }) => key,
        Ok(_) => "accepted".to_string(),
    };
    assert!(Viscoelastic::new(0.0, vec![(1.0, 1.0)], 0.2).is_ok(), "E_inf = 0 (fluid) is admissible");
    assert_eq!(key(Viscoelastic::new(f64::NAN, vec![(1.0, 1.0)], 0.2)), "E_inf");
    assert_eq!(key(Viscoelastic::new(-1.0, vec![(1.0, 1.0)], 0.2)), "E_inf");
    assert_eq!(key(Viscoelastic::new(0.0, vec![], 0.2)), "E_inf");
    assert_eq!(key(Viscoelastic::new(1.0, vec![(-1.0, 1.0)], 0.2)), "prony");
    assert_eq!(key(Viscoelastic::new(1.0, vec![(1.0, 0.0)], 0.2)), "prony");
    assert_eq!(key(Viscoelastic::new(1.0, vec![(1.0, f64::INFINITY)], 0.2)), "prony");
    assert_eq!(key(Viscoelastic::new(1.0, vec![(1.0, 1.0)], 0.5)), "nu");
    assert_eq!(key(Viscoelastic::new(1.0, vec![(1.0, 1.0)], f64::NAN)), "nu");
}
