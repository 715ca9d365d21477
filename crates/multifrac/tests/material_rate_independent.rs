//! Verification of the rate-independent bilinear and exponential cohesive laws against their
//! closed-form envelopes (module doc of material/rate_independent.rs; docs/method.md §4) and
//! central finite differences.
use multifrac::material::{MaterialError, RateIndependent, Softening};

const SIGMA_C: f64 = 3.0;
const G_C: f64 = 0.15;
const K0: f64 = 1e3;
const PENALTY: f64 = 1e4;

fn law(s: Softening, beta: f64) -> RateIndependent {
    RateIndependent::new(s, SIGMA_C, G_C, K0, beta, PENALTY).expect("valid parameters")
}

/// Trapezoidal work ∫T·dδ along a path of openings, committing every step. Returns (work, last traction).
fn work_along(l: &RateIndependent, path: impl Iterator<Item = [f64; 2]>) -> (f64, [f64; 2]) {
    let (mut committed, mut trial) = ([0.0], [0.0]);
    let (mut u_prev, mut t_prev, mut w) = ([0.0; 2], [0.0; 2], 0.0);
    for u in path {
        let t = l.update(u, 0.0, &committed, &mut trial).traction;
        committed = trial;
        w += 0.5 * ((t[0] + t_prev[0]) * (u[0] - u_prev[0]) + (t[1] + t_prev[1]) * (u[1] - u_prev[1]));
        u_prev = u;
        t_prev = t;
    }
    (w, t_prev)
}

// Source: bilinear envelope with the elastic part counted inside G_c (rate_independent.rs): triangle
// (0,0)–(δ₀,σ_c)–(2G_c/σ_c,0) of area G_c; T = (T_env(δ_eff)/δ_eff)(⟨δ_n⟩, β²δ_t) gives ∫T·dδ = ∫T_env dδ_eff
// in every proportional mode mix.
// Setup: σ_c = 3, G_c = 0.15 (δ_f = 0.1), K0 = 1e3 (δ₀ = 3e-3), β = 0.7; monotonic paths in pure mode I,
// pure mode II and mixed (δ_t = 2δ_n), 20000 steps to δ_eff = 1.2δ_f.
// Expected: work = G_c; traction zero at the end. Tolerance 1e-3 (the accuracy asked of the work of separation); the trapezoidal rule on a
// piecewise linear curve only errs in the two steps containing the kinks, ~Δ²σ_c-scale ≈ 1e-7 relative.
#[test]
fn bilinear_work_of_separation_is_gc() {
    let beta = 0.7;
    let l = law(Softening::Bilinear, beta);
    let d_end = 1.2 * 2.0 * G_C / SIGMA_C;
    let n = 20000;
    for dir in [[1.0, 0.0], [0.0, 1.0 / beta], [1.0, 2.0]] {
        let eff = (dir[0] * dir[0] + beta * beta * dir[1] * dir[1]).sqrt();
        let path = (1..=n).map(|k| {
            let s = d_end * k as f64 / n as f64 / eff;
            [s * dir[0], s * dir[1]]
        });
        let (w, t_end) = work_along(&l, path);
        assert!((w - G_C).abs() < 1e-3 * G_C, "direction {dir:?}: work {w} vs G_c {G_C}");
        assert_eq!(t_end, [0.0, 0.0]);
    }
}

// Source: linear–exponential envelope: area = σ_c²/(2K0) + G_c; T = σ_c·exp(−σ_c(δ−δ₀)/G_c) reaches 1 % of
// σ_c at δ₀ + ln(100)·G_c/σ_c (ln 100 = 4.605…).
// Setup: mode I monotonic to δ₀ + 40G_c/σ_c (the neglected tail is e^{−40}G_c), 40000 steps.
// Expected: work to 1e-3 relative (as above; the trapezoid error is ~1e-7 here); the 1 % crossing, located by
// linear interpolation between samples, within 1e-6 relative of the closed form.
#[test]
fn exponential_work_and_one_percent_point() {
    let l = law(Softening::Exponential, 1.0);
    let d0 = SIGMA_C / K0;
    let d_end = d0 + 40.0 * G_C / SIGMA_C;
    let n = 40000;
    let (w, _) = work_along(&l, (1..=n).map(|k| [d_end * k as f64 / n as f64, 0.0]));
    let area = SIGMA_C * SIGMA_C / (2.0 * K0) + G_C;
    assert!((w - area).abs() < 1e-3 * area, "work {w} vs {area}");

    let (mut committed, mut trial) = ([0.0], [0.0]);
    let mut prev = (0.0, 0.0);
    let mut crossing = None;
    for k in 1..=n {
        let d = d_end * k as f64 / n as f64;
        let t = l.update([d, 0.0], 0.0, &committed, &mut trial).traction[0];
        committed = trial;
        if d > d0 && prev.1 >= 0.01 * SIGMA_C && t < 0.01 * SIGMA_C {
            crossing = Some(prev.0 + (prev.1 - 0.01 * SIGMA_C) / (prev.1 - t) * (d - prev.0));
        }
        prev = (d, t);
    }
    let expected = d0 + 100f64.ln() * G_C / SIGMA_C;
    let c = crossing.expect("traction falls below 1 % of σ_c");
    assert!((c - expected).abs() < 1e-6 * expected, "1 % point {c} vs {expected}");
}

// Source: irreversibility with unloading to the origin (secant stiffness T_env(κ)/κ) for both shapes.
// Setup: mode I loading to κ = δ₀ + 0.4(δ_f − δ₀) (bilinear) / δ₀ + G_c/σ_c (exponential), unload in 50 steps
// to 0, reload in 100 steps to 1.2κ.
// Expected: while δ ≤ κ, T = (T_env(κ)/κ)·δ (to 1e-12 relative), T(0) = 0, damage constant
// = 1 − T_env(κ)/(K0κ); past κ the traction follows the envelope again. T_env from the closed forms.
#[test]
fn unloading_returns_to_origin_and_reloading_follows_damaged_stiffness() {
    for s in [Softening::Bilinear, Softening::Exponential] {
        let l = law(s, 1.0);
        let d0 = SIGMA_C / K0;
        let df = 2.0 * G_C / SIGMA_C;
        let env = |d: f64| match s {
            _ if d <= d0 => K0 * d,
            Softening::Bilinear => (SIGMA_C * (df - d) / (df - d0)).max(0.0),
            Softening::Exponential => SIGMA_C * (-SIGMA_C * (d - d0) / G_C).exp(),
        };
        let kappa = match s {
            Softening::Bilinear => d0 + 0.4 * (df - d0),
            Softening::Exponential => d0 + G_C / SIGMA_C,
        };
        let (mut committed, mut trial) = ([0.0], [0.0]);
        for k in 1..=100 {
            l.update([kappa * k as f64 / 100.0, 0.0], 0.0, &committed, &mut trial);
            committed = trial;
        }
        let secant = env(kappa) / kappa;
        let d_expected = 1.0 - secant / K0;
        assert!((l.damage(&committed) - d_expected).abs() < 1e-12, "{s:?}");
        let unload = (0..=50).rev().map(|k| kappa * k as f64 / 50.0);
        let reload = (1..=120).map(|k| kappa * k as f64 / 100.0);
        for d in unload.chain(reload) {
            let r = l.update([d, 0.0], 0.0, &committed, &mut trial);
            committed = trial;
            let expected = if d <= kappa { secant * d } else { env(d) };
            assert!((r.traction[0] - expected).abs() <= 1e-12 * SIGMA_C, "{s:?} δ = {d}: T = {} vs {expected}", r.traction[0]);
            let dam = if d <= kappa { d_expected } else { 1.0 - env(d) / (K0 * d) };
            assert!((r.damage - dam).abs() < 1e-12 && (0.0..=1.0).contains(&r.damage), "{s:?} δ = {d}: damage {}", r.damage);
        }
    }
}

// Source: contact penalty (rate_independent.rs): δ_n < 0 adds penalty·δ_n to T_n, independent of damage, and
// does not enter δ_eff; shear still follows the (damaged) law.
// Setup: bilinear, β = 0.7; virgin δ = (−1e-3, 1e-3); then after full separation δ = (−1e-3, 0).
// Expected: T = (−penalty·1e-3, K0β²·1e-3) virgin; T = (−penalty·1e-3, 0) fully damaged. Exact arithmetic
// up to round-off (1e-12).
#[test]
fn penalty_in_compression() {
    let l = law(Softening::Bilinear, 0.7);
    let mut trial = [0.0];
    let r = l.update([-1e-3, 1e-3], 0.0, &[0.0], &mut trial);
    assert!((r.traction[0] + PENALTY * 1e-3).abs() < 1e-12 && (r.traction[1] - K0 * 0.49 * 1e-3).abs() < 1e-12, "{:?}", r.traction);
    let r = l.update([-1e-3, 0.0], 0.0, &[1.0], &mut trial);
    assert_eq!(r.damage, 1.0);
    assert!((r.traction[0] + PENALTY * 1e-3).abs() < 1e-12 && r.traction[1] == 0.0, "{:?}", r.traction);
}

// Source: central finite differences of the update, h = 1e-9 (openings ~1e-2).
// Setup: both shapes, β = 0.7; states: elastic (virgin, mixed), softening on the loading branch (mixed mode,
// κ committed below the trial), unloading (trial inside κ, damaged), compression with shear (damaged), fully
// separated (bilinear).
// Expected: consistent tangent = FD to 1e-6 relative of max(K0, penalty-free largest entry) on the loading
// branch, secant on unloading (the FD of the secant branch equals the secant); round-off ~1e-16·σ_c/h.
#[test]
fn tangent_matches_central_differences() {
    let d0 = SIGMA_C / K0;
    for s in [Softening::Bilinear, Softening::Exponential] {
        let l = law(s, 0.7);
        let states: [(&str, f64, [f64; 2]); 5] = [
            ("elastic", 0.0, [0.5 * d0, 0.8 * d0]),
            ("softening", 2.0 * d0, [3.0 * d0, 4.0 * d0]),
            ("unloading", 8.0 * d0, [2.0 * d0, 3.0 * d0]),
            ("compression with shear", 8.0 * d0, [-d0, 4.0 * d0]),
            ("fully separated", 50.0 * d0, [30.0 * d0, 40.0 * d0]),
        ];
        for (label, kappa, u) in states {
            let committed = [kappa];
            let mut trial = [0.0];
            let r = l.update(u, 0.0, &committed, &mut trial);
            let h = 1e-9;
            for j in 0..2 {
                let (mut up, mut dn) = (u, u);
                up[j] += h;
                dn[j] -= h;
                let tp = l.update(up, 0.0, &committed, &mut trial).traction;
                let tm = l.update(dn, 0.0, &committed, &mut trial).traction;
                for i in 0..2 {
                    let fd = (tp[i] - tm[i]) / (2.0 * h);
                    assert!((fd - r.tangent[i][j]).abs() < 1e-6 * K0, "{s:?} {label}: ∂T{i}/∂δ{j} {} vs FD {fd}", r.tangent[i][j]);
                }
            }
        }
    }
}

// Source: constructor contract (MaterialError names the key). Setup: one bad value at a time, including
// a bilinear K0 so low that δ₀ ≥ 2G_c/σ_c (no softening branch).
#[test]
fn bad_parameters_name_the_key() {
    let key = |r: Result<RateIndependent, MaterialError>| match r {
        Err(MaterialError::InvalidParameter { key, .. }) => key,
        Ok(_) => "accepted".to_string(),
    };
    let b = Softening::Bilinear;
    assert_eq!(key(RateIndependent::new(b, f64::NAN, G_C, K0, 1.0, PENALTY)), "sigma_c");
    assert_eq!(key(RateIndependent::new(b, SIGMA_C, 0.0, K0, 1.0, PENALTY)), "G_c");
    assert_eq!(key(RateIndependent::new(b, SIGMA_C, G_C, -1.0, 1.0, PENALTY)), "K0");
    assert_eq!(key(RateIndependent::new(b, SIGMA_C, G_C, 30.0, 1.0, PENALTY)), "K0");
    assert!(RateIndependent::new(Softening::Exponential, SIGMA_C, G_C, 30.0, 1.0, PENALTY).is_ok(), "no such limit for the exponential shape");
    assert_eq!(key(RateIndependent::new(b, SIGMA_C, G_C, K0, -0.1, PENALTY)), "beta");
    assert_eq!(key(RateIndependent::new(b, SIGMA_C, G_C, K0, 1.0, f64::NAN)), "penalty");
}
