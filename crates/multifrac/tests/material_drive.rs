//! Verification of the material-point driver: step placement, CSV layout (README, "Configs", material-point driver) and that the
//! rows reproduce closed-form responses.
use multifrac::material::drive::{drive_bulk, drive_cohesive, write_bulk_csv, write_cohesive_csv, DriveError, History};
use multifrac::material::{AllenSearcy, BulkLaw, CohesiveLaw, Viscoelastic};
use multifrac::voigt::Plane;

// Source: driver contract (README, "Configs", material-point driver): one row per step including t = 0, steps of dt, every
// breakpoint hit exactly, the last step shortened to end exactly at the final time.
// Setup: time = [0, 0.25, 1.0], dt = 0.1 (0.25 and 1.0 are not multiples of dt from their segment starts).
// Expected row times 0, .1, .2, .25, .35, …, .95, 1.0 (13 rows), equal to t_seg + k·dt to 1e-15.
#[test]
fn steps_hit_breakpoints_and_end_time() {
    let law = BulkLaw::elastic(100.0, 0.25).unwrap();
    let hist = History::from_columns(vec![0.0, 0.25, 1.0], &[("eps_xx", &[0.0, 1e-3, 0.0])]).unwrap();
    let rows = drive_bulk(&law, Plane::Stress, &hist, 0.1).unwrap();
    let mut expected = vec![0.0, 0.1, 0.2, 0.25];
    expected.extend((1..=7).map(|k| 0.25 + 0.1 * k as f64));
    expected.push(1.0);
    assert_eq!(rows.len(), expected.len());
    for (r, t) in rows.iter().zip(&expected) {
        assert!((r.time - t).abs() < 1e-15, "row time {} vs {t}", r.time);
    }
    assert_eq!(rows[3].time, 0.25, "breakpoint hit exactly");
    assert_eq!(rows.last().unwrap().time, 1.0, "end time hit exactly");
    assert_eq!(rows[3].strain[0], 1e-3, "breakpoint value reproduced");
}

// Source: the driver's bulk CSV header (README, "Configs"); plane-stress elasticity σ_xx = E/(1−ν²)(ε_xx + νε_yy),
// σ_yy = E/(1−ν²)(νε_xx + ε_yy), σ_xy = Eγ/(2(1+ν)).
// Setup: elastic E = 100, ν = 0.25, linear history to (1e-3, −2e-4, 3e-4) at t = 1, dt = 0.25.
// Expected: header line exactly, 7 comma-separated columns, values parse back to the rows and to the closed
// form (1e-12 relative, round-off only).
#[test]
fn bulk_csv_columns_and_values() {
    let (e, nu) = (100.0, 0.25);
    let law = BulkLaw::elastic(e, nu).unwrap();
    let hist = History::new(vec![0.0, 1.0], vec![[0.0; 3], [1e-3, -2e-4, 3e-4]]).unwrap();
    let rows = drive_bulk(&law, Plane::Stress, &hist, 0.25).unwrap();
    let mut buf = Vec::new();
    write_bulk_csv(&rows, &mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time,eps_xx,eps_yy,gamma_xy,sigma_xx,sigma_yy,sigma_xy"));
    let parsed: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(parsed.len(), 5);
    for (p, r) in parsed.iter().zip(&rows) {
        assert_eq!(p.len(), 7);
        assert_eq!(p[0], r.time);
        let (ex, ey, g) = (p[1], p[2], p[3]);
        let f = e / (1.0 - nu * nu);
        let expected = [f * (ex + nu * ey), f * (nu * ex + ey), e * g / (2.0 * (1.0 + nu))];
        for i in 0..3 {
            assert!((p[4 + i] - expected[i]).abs() <= 1e-12 * expected[i].abs(), "t = {}: σ[{i}] {} vs {}", p[0], p[4 + i], expected[i]);
        }
    }
}

// Source: Allen–Searcy ramp then hold (docs/method.md §10; closed form as in material_allen_searcy.rs), run
// through the driver; the driver's cohesive CSV header (README, "Configs").
// Setup: one-term E^C = 1 + 2e^{−t/0.5}, δ_n = 1, σ_f = 0, A = 1, m = 1; history δ_n: 0 → 0.1 at t = 1,
// then held to t = 3; dt = 0.3 (t = 1 is reached by a shortened step).
// Expected: header `time,delta_n,delta_t,T_n,T_t,damage`, 6 columns, T_n and damage per closed form
// (λ̇ = 0.1, α(t₁) = A λ̇ t₁²/2) to 1e-9: the integration is exact for piecewise-linear opening. The growth
// switch lags one step (allen_searcy.rs): the first hold step (1.0 → 1.3) still adds A·0.3·λ(t₁)^m = 0.03.
#[test]
fn cohesive_csv_matches_ramp_hold_closed_form() {
    let l = CohesiveLaw::AllenSearcy(AllenSearcy::new(1.0, 1.0, [0.0, 0.0], 1.0, vec![(2.0, 0.5)], 1.0, 1.0, 1e3).unwrap());
    let hist = History::from_columns(vec![0.0, 1.0, 3.0], &[("delta_n", &[0.0, 0.1, 0.1]), ("delta_t", &[0.0, 0.0, 0.0])]).unwrap();
    let rows = drive_cohesive(&l, &hist, 0.3).unwrap();
    let mut buf = Vec::new();
    write_cohesive_csv(&rows, &mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time,delta_n,delta_t,T_n,T_t,damage"));
    let (rate, t1) = (0.1, 1.0);
    let mut n = 0;
    for line in lines {
        let p: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(p.len(), 6);
        let t = p[0];
        let (alpha, hered) = if t <= t1 {
            (rate * t * t / 2.0, rate * (t + 2.0 * 0.5 * (1.0 - (-t / 0.5).exp())))
        } else {
            let lagged = 1.0 * 0.3 * (rate * t1);
            (rate * t1 * t1 / 2.0 + lagged, rate * (t1 + 2.0 * 0.5 * ((-(t - t1) / 0.5).exp() - (-t / 0.5).exp())))
        };
        assert!((p[5] - alpha).abs() < 1e-9, "t = {t}: α {} vs {alpha}", p[5]);
        assert!((p[3] - (1.0 - alpha) * hered).abs() < 1e-9, "t = {t}: T_n {} vs {}", p[3], (1.0 - alpha) * hered);
        assert_eq!(p[4], 0.0);
        n += 1;
    }
    assert_eq!(n, 1 + 4 + 7, "rows: t = 0, 0.3, 0.6, 0.9, 1.0, then 1.3 … 2.8, 3.0");
}

// Source: driver contract: invalid histories and steps are errors naming the key, never panics.
// Setup: non-increasing time, length mismatch, NaN value, empty time, dt = 0 and NaN, absurdly small dt.
#[test]
fn invalid_input_is_reported() {
    assert!(matches!(History::new(vec![0.0, 1.0, 1.0], vec![[0.0; 3]; 3]), Err(DriveError::TimeNotIncreasing { index: 2, .. })));
    assert!(matches!(History::from_columns(vec![0.0, 1.0], &[("delta_n", &[0.0])]), Err(DriveError::LengthMismatch { key, .. }) if key == "delta_n"));
    assert!(
        matches!(History::from_columns(vec![0.0, 1.0], &[("eps_xx", &[0.0, 1.0]), ("eps_yy", &[0.0, f64::NAN])]), Err(DriveError::NonFinite { key, index: 1, .. }) if key == "eps_yy")
    );
    assert!(matches!(History::new(vec![], vec![]), Err(DriveError::Empty)));
    let hist = History::from_columns(vec![0.0, 1.0], &[("eps_xx", &[0.0, 1e-3])]).unwrap();
    let law = BulkLaw::Viscoelastic(Viscoelastic::new(1.0, vec![(1.0, 1.0)], 0.2).unwrap());
    assert!(matches!(drive_bulk(&law, Plane::Strain, &hist, 0.0), Err(DriveError::BadStep { .. })));
    assert!(matches!(drive_bulk(&law, Plane::Strain, &hist, f64::NAN), Err(DriveError::BadStep { .. })));
    assert!(matches!(drive_bulk(&law, Plane::Strain, &hist, 1e-12), Err(DriveError::TooManySteps { .. })));
    let msg = History::new(vec![0.0, -1.0], vec![[0.0; 3]; 2]).unwrap_err().to_string();
    assert!(msg.contains("`time`[1]") && msg.contains("strictly increasing"), "{msg}");
}
