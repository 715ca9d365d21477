//! Adaptive time-step size under time control (`[time_step] adaptive = true`, the companion of
//! arc length for rate-dependent runs): a rate-dependent interface pulled past its peak, with the
//! step size changing on the way, against the closed form of the law at constant opening rate.
//!
//! Source: the Allen–Searcy law at constant opening rate (VERIFICATION.md): with λ = ct (pure
//! mode I, c = v/δ_n, σ_f = 0), α(t) = A·c^m·t^(m+1)/(m+1) and T(t) = (1 − α)·c·[E∞t +
//! Σ E_p ρ_p (1 − e^(−t/ρ_p))]. `material/allen_searcy.rs` integrates both exactly for a
//! constant rate whatever the step length, so a run with varying steps must still hit the
//! closed form at every step end.
//! Setup: a 2 × 1 strip, thickness 1, plane stress, bulk E = 1e12 (ν = 0: the bulk strain
//! T/E ≤ 1e-8 leaves the opening equal to the end displacement, i.e. a constant opening rate, to
//! 1e-8 relative), one Allen–Searcy interface at x = 1 (δ_n = δ_t = 1, E∞ = 5000,
//! prony [[5000, 1]], A = 2, m = 0.2), left end ux = 0, one corner uy = 0, right end pulled at
//! v = 0.1 to t = 0.95 (α = 0.99 there, the peak at t ≈ 0.47). Adaptive steps from Δt₀ = 0.05:
//! ×1.5 after ≤ 2 Newton iterations, ×0.5 after more than 3, within [Δt₀/64, 2Δt₀], stop below
//! 30 % of the peak.
//!
//! Expected and tolerances: the reaction (= T × height × thickness) at every step end within
//! 1e-6 of the peak traction of the closed form at that step's time (exact integration; what is
//! left is the 1e-8 bulk compliance and the Newton tolerance 1e-8); the step size changes during
//! the run (this law's steps all converge in 2 iterations, so it only grows here: shrinking is
//! the second test's); the run passes the peak and ends at the first load below 30 % of it.
//!
//! Second test — the controller itself: the bilinear strip of `arc_length_strip.rs` with a short
//! bulk (L = 10, no snap-back) pulled to full separation (u = δ_c = 0.02) under adaptive time
//! steps, ×1.5 after a 1-iteration step (the linear elastic rise), ×0.5 after more (the
//! softening branch, where the line-searched Newton takes 2), within [Δt₀/8, 2Δt₀]. Expected: every point on the closed form
//! u = σL/E + δ(σ) within 1e-6 (exact discretization of a uniform state, Newton tolerance
//! left); the step both grows and shrinks; the last step ends exactly at the end time.
mod common_struct;
use common_struct::{split_grid, uniform, Split};
use multifrac::material::{AllenSearcy, BulkLaw, CohesiveLaw};
use multifrac::mesh::Cell;
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::simulation::{AdaptiveSteps, Control, Dirichlet, RunSettings, Simulation, Status, Summary};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::Plane;

const E_INF: f64 = 5000.0;
const PRONY: (f64, f64) = (5000.0, 1.0);
const A: f64 = 2.0;
const M: f64 = 0.2;
const V: f64 = 0.1;

/// Time-controlled run settings up to `end_time` (at most 400 steps) with `adaptive` steps, no
/// outputs but the CSV files in `dir`.
fn adaptive_run(end_time: f64, adaptive: AdaptiveSteps, dir: &std::path::Path) -> RunSettings {
    RunSettings {
        end_time,
        steps: 400,
        control: Control::Time,
        adaptive: Some(adaptive),
        newton: NewtonSettings::default(),
        localization: None,
        stop: Default::default(),
        out_dir: dir.to_path_buf(),
        vtk_every: 1000,
        watch: Vec::new(),
        checkpoint_every: None,
        resume: false,
        config_hash: 0,
    }
}

/// Runs `model` on the strip `g` under `settings`: left end (x = 0) ux = 0, the origin corner
/// uy = 0, the right end (x = `right_x`) pulled to `right_end` at the end time. Returns the
/// summary (the run must complete) and the rows of load_displacement.csv.
fn pull_strip(model: Model, g: &common_struct::SplitGrid, right_x: f64, right_end: f64, settings: RunSettings) -> (Summary, Vec<Vec<f64>>) {
    let dir = settings.out_dir.clone();
    let dirichlet = vec![
        Dirichlet { set: "Right".into(), nodes: g.nodes_where(|p| (p[0] - right_x).abs() < 1e-9), component: 0, end_value: right_end },
        Dirichlet { set: "Left".into(), nodes: g.nodes_where(|p| p[0].abs() < 1e-9), component: 0, end_value: 0.0 },
        Dirichlet { set: "Corner".into(), nodes: g.nodes_at([0.0, 0.0], 1e-9), component: 1, end_value: 0.0 },
    ];
    let n = model.num_dofs();
    let mut sim = Simulation { model, pool: None, dirichlet, forces_end: vec![0.0; n], load_measure: None, settings };
    let summary = sim.run(&mut |_| {}).unwrap();
    assert_eq!(summary.status, Status::Completed, "{:?}", summary.messages);
    let rows = std::fs::read_to_string(dir.join("load_displacement.csv")).unwrap().lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    (summary, rows)
}

fn closed_form(t: f64) -> f64 {
    let c = V;
    let alpha = (A * c.powf(M) * t.powf(M + 1.0) / (M + 1.0)).min(1.0);
    (1.0 - alpha) * c * (E_INF * t + PRONY.0 * PRONY.1 * (1.0 - (-t / PRONY.1).exp()))
}

#[test]
fn adaptive_steps_follow_a_rate_dependent_interface_past_its_peak() {
    let g = split_grid(&uniform(2.0, 2), &[0.0, 1.0], Split::Vertical(1), |_| true);
    let mesh = g.mesh.clone();
    let roles = mesh.cells.iter().map(|c| if matches!(c, Cell::Tri3(_)) { CellRole::Bulk(0) } else { CellRole::Cohesive(0) }).collect();
    let law = CohesiveLaw::AllenSearcy(AllenSearcy::new(1.0, 1.0, [0.0, 0.0], E_INF, vec![PRONY], A, M, 1e4).unwrap());
    let model =
        Model::new(ModelSpec { mesh, plane: Plane::Stress, thickness: 1.0, bulk_laws: vec![BulkLaw::elastic(1e12, 0.0).unwrap()], cohesive_laws: vec![law], roles }, None).unwrap();
    let t_end = 0.95;
    let dir = std::env::temp_dir().join(format!("multifrac-adaptive-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let dt0 = 0.05;
    let settings = adaptive_run(
        t_end,
        AdaptiveSteps { initial_dt: dt0, min_dt: dt0 / 64.0, max_dt: 2.0 * dt0, easy_iterations: 2, hard_iterations: 3, grow: 1.5, shrink: 0.5, stop_load_fraction: Some(0.3) },
        &dir,
    );
    let (summary, rows) = pull_strip(model, &g, 2.0, V * t_end, settings);
    let t_peak_scale = (0..=1000).map(|k| closed_form(t_end * k as f64 / 1000.0)).fold(0.0, f64::max);
    let mut worst = 0.0f64;
    for r in &rows[1..] {
        let (t, u, load) = (r[1], r[2], r[3]);
        assert!((u - V * t).abs() < 1e-12, "t = {t}: displacement {u} ≠ v·t");
        worst = worst.max((load - closed_form(t)).abs() / t_peak_scale);
    }
    let dts: Vec<f64> = rows.windows(2).map(|w| w[1][1] - w[0][1]).collect();
    println!(
        "{} steps, Δt from {:.4} to {:.4}, worst {worst:.2e}, messages {:?}",
        rows.len() - 1,
        dts.iter().cloned().fold(f64::INFINITY, f64::min),
        dts.iter().cloned().fold(0.0, f64::max),
        summary.messages
    );
    assert!(worst < 1e-6, "reaction off the closed form by {worst:.3e} of the peak");
    assert!(dts.windows(2).any(|w| w[1] > 1.2 * w[0]), "the step size must change during the run: {dts:?}");
    let peak = rows.iter().map(|r| r[3]).fold(0.0, f64::max);
    let last = rows.last().unwrap();
    assert!(last[3] < 0.3 * peak && rows[rows.len() - 2][3] >= 0.3 * peak, "ends at the first load below 30 % of the peak: {last:?}");
    assert!(last[1] > 0.47, "past the peak");
}

#[test]
fn adaptive_steps_grow_on_easy_steps_and_shrink_on_hard_ones() {
    use common_struct::Split;
    use multifrac::material::{RateIndependent, Softening};
    let (l, e, sigma_c, g_c, k0) = (10.0, 1000.0, 1.0, 0.01, 1e4);
    let (delta_c, delta_0) = (2.0 * g_c / sigma_c, sigma_c / k0);
    let g = split_grid(&uniform(l, 20), &[0.0, 1.0], Split::Vertical(10), |_| true);
    let mesh = g.mesh.clone();
    let roles = mesh.cells.iter().map(|c| if matches!(c, Cell::Tri3(_)) { CellRole::Bulk(0) } else { CellRole::Cohesive(0) }).collect();
    let law = CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Bilinear, sigma_c, g_c, k0, 1.0, k0).unwrap());
    let model =
        Model::new(ModelSpec { mesh, plane: Plane::Stress, thickness: 1.0, bulk_laws: vec![BulkLaw::elastic(e, 0.0).unwrap()], cohesive_laws: vec![law], roles }, None).unwrap();
    let dir = std::env::temp_dir().join(format!("multifrac-adaptive-strip-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let dt0 = 0.05;
    let settings = adaptive_run(
        1.0,
        AdaptiveSteps { initial_dt: dt0, min_dt: dt0 / 8.0, max_dt: 2.0 * dt0, easy_iterations: 1, hard_iterations: 1, grow: 1.5, shrink: 0.5, stop_load_fraction: None },
        &dir,
    );
    let (summary, rows) = pull_strip(model, &g, l, delta_c, settings);
    let iterations: Vec<String> = std::fs::read_to_string(dir.join("solver_steps.csv")).unwrap().lines().skip(1).map(|l| l.split(',').nth(2).unwrap().to_string()).collect();
    for r in &rows {
        let (u, sigma) = (r[2], r[3]);
        let pre = sigma * l / e + sigma / k0;
        let post = sigma * l / e + delta_c - (delta_c - delta_0) * sigma / sigma_c;
        let err = (u - pre).abs().min((u - post).abs());
        assert!(err < 1e-6, "u = {u}, σ = {sigma}: {err:.3e} from the closed form");
    }
    let dts: Vec<f64> = rows.windows(2).map(|w| w[1][1] - w[0][1]).collect();
    println!("{} steps, iterations {iterations:?}, Δt {dts:?}", rows.len() - 1);
    assert!(summary.steps_completed < 400, "the end time is reached before the step limit");
    // The last step may be shortened to land on the end time: it does not count as a shrink.
    let inner = &dts[..dts.len() - 1];
    assert!(inner.windows(2).any(|w| w[1] > 1.2 * w[0]) && inner.windows(2).any(|w| w[1] < 0.8 * w[0]), "the step size must both grow and shrink: {dts:?}");
    assert!(inner.iter().all(|&h| h >= dt0 / 8.0 * (1.0 - 1e-9) && h <= 2.0 * dt0 * (1.0 + 1e-9)), "Δt within its bounds: {dts:?}");
    assert_eq!(rows.last().unwrap()[1], 1.0, "the last step ends at the end time");
}
