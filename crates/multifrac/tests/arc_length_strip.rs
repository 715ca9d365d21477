//! Arc-length control on a strip with one cohesive interface: the snap-back closed form, and the
//! same curve under both controls when there is no snap-back.
//!
//! Source: the bar with one bilinear cohesive interface of VERIFICATION.md ("Path following"),
//! re-derived: a bar of bulk length L (modulus E, ν = 0, so the stress is uniaxial and uniform
//! and the CST and cohesive elements represent the state exactly) under an end force carrying
//! stress σ has the end displacement u = σL/E + δ(σ), with δ = σ/K0 up to the peak σ = σ_c and
//! δ = δ_c − (δ_c − δ_0)σ/σ_c after it (δ_c = 2G_c/σ_c, δ_0 = σ_c/K0: the triangle of
//! `material/rate_independent.rs`, elastic part included in G_c). du/dσ < 0 after the peak, i.e.
//! a snap-back, when L/E > (δ_c − δ_0)/σ_c.
//! Setup: height 1, thickness 1, plane stress, E = 1000, σ_c = 1, G_c = 0.01 (δ_c = 0.02),
//! K0 = 1e4 (δ_0 = 1e-4); interface at mid-length; left end ux = 0, one corner uy = 0; the right
//! end carries the reference force 1 (σ = λ) under arc length, or a prescribed ux under time
//! control. Snap-back bound (δ_c − δ_0)/σ_c·E = 19.9.
//!
//! Expected and tolerances:
//! - snap-back strip L = 100 (5× the bound): every converged point on the closed form within
//!   1e-6 (1e-5 of the peak displacement 0.1). The discrete problem is exact for a uniform state,
//!   so what is left is the Newton tolerance (relative residual 1e-8 on a force of order 1, an
//!   opening error of ~1e-8/|softening stiffness 50| ≈ 2e-10); a wrong branch, a wrong δ_0 shift
//!   (1e-4) or a reversal of the path would be off by ≥ 1e-4. The points run pre-peak, then
//!   post-peak (one switch), the peak load is within 2 % of σ_c (the steps do not land on the
//!   kink: the last point below it is at most one load increment, 0.02, away), the post-peak
//!   branch has points where u decreases below the peak displacement, and the run ends below
//!   5 % of the peak (`stop_load_fraction`).
//! - short strip L = 10 (half the bound): the arc-length points lie on the displacement-control
//!   curve (200 steps of 1e-4 to full separation at δ_c, one of which ends exactly at the peak
//!   displacement 0.0101, so linear
//!   interpolation is exact on both branches) within 1e-6 in load (1e-6 of σ_c: Newton
//!   tolerance again), and both follow the closed form.
//! - snap-back strip under indirect displacement control of the interface opening (right copy
//!   minus left copy of the split nodes, along x): the same closed-form check, 1e-6.
mod common_struct;
use common_struct::{split_grid, uniform, Split};
use multifrac::dof::dof;
use multifrac::material::{BulkLaw, CohesiveLaw, RateIndependent, Softening};
use multifrac::mesh::Cell;
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::simulation::{ArcLengthSettings, ArcNorm, Control, Dirichlet, LoadMeasure, RelativeDisplacement, RunSettings, Simulation, Status};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::Plane;
use std::path::{Path, PathBuf};

const E: f64 = 1000.0;
const SIGMA_C: f64 = 1.0;
const G_C: f64 = 0.01;
const K0: f64 = 1e4;
const DELTA_C: f64 = 2.0 * G_C / SIGMA_C;
const DELTA_0: f64 = SIGMA_C / K0;

/// End displacement of the closed form on the pre-peak (`false`) or post-peak (`true`) branch.
fn closed_form(l: f64, sigma: f64, post: bool) -> f64 {
    let delta = if post { DELTA_C - (DELTA_C - DELTA_0) * sigma / SIGMA_C } else { sigma / K0 };
    sigma * l / E + delta
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac-arc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The strip of length `l` (20 cells along, one across, interface after cell 10) as a run:
/// arc length with the reference end force 1 (`control`), or time control pulling the right
/// end to `pull` in `steps` steps.
fn strip(l: f64, control: Control, pull: f64, steps: usize, out: &Path) -> Simulation {
    let g = split_grid(&uniform(l, 20), &[0.0, 1.0], Split::Vertical(10), |_| true);
    let mesh = g.mesh.clone();
    let roles = mesh.cells.iter().map(|c| if matches!(c, Cell::Tri3(_)) { CellRole::Bulk(0) } else { CellRole::Cohesive(0) }).collect();
    let law = CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Bilinear, SIGMA_C, G_C, K0, 1.0, K0).unwrap());
    let model =
        Model::new(ModelSpec { mesh, plane: Plane::Stress, thickness: 1.0, bulk_laws: vec![BulkLaw::elastic(E, 0.0).unwrap()], cohesive_laws: vec![law], roles }, None).unwrap();
    let left = g.nodes_where(|p| p[0].abs() < 1e-9);
    let right = g.nodes_where(|p| (p[0] - l).abs() < 1e-9);
    let corner = g.nodes_at([0.0, 0.0], 1e-9);
    let mut dirichlet =
        vec![Dirichlet { set: "Left".into(), nodes: left, component: 0, end_value: 0.0 }, Dirichlet { set: "Corner".into(), nodes: corner, component: 1, end_value: 0.0 }];
    let mut forces = vec![0.0; model.num_dofs()];
    let arc = matches!(control, Control::ArcLength(_));
    if arc {
        for &n in &right {
            forces[dof(n, 0)] = 1.0 / right.len() as f64;
        }
    } else {
        dirichlet.push(Dirichlet { set: "Right".into(), nodes: right.clone(), component: 0, end_value: pull });
    }
    let settings = RunSettings {
        end_time: 1.0,
        steps,
        control,
        adaptive: None,
        newton: NewtonSettings::default(),
        localization: None,
        stop: Default::default(),
        out_dir: out.to_path_buf(),
        vtk_every: 1000,
        watch: Vec::new(),
        checkpoint_every: None,
        resume: false,
        config_hash: 0,
    };
    let load_measure = arc.then(|| LoadMeasure { set: "Right".into(), nodes: right, direction: [1.0, 0.0] });
    Simulation { model, pool: None, dirichlet, forces_end: forces, load_measure, settings }
}

use common_struct::load_displacement_curve as curve;

fn arc_control(norm: ArcNorm) -> Control {
    Control::ArcLength(ArcLengthSettings { increment: 0.02, stop_load_fraction: 0.05, target_iterations: 5, norm })
}

/// Checks every point against the closed form; returns the branch of each (false = pre-peak).
fn assert_on_closed_form(l: f64, c: &[(f64, f64)], tol: f64) -> Vec<bool> {
    let mut branches = Vec::new();
    for (k, &(u, p)) in c.iter().enumerate() {
        let (e_pre, e_post) = ((u - closed_form(l, p, false)).abs(), (u - closed_form(l, p, true)).abs());
        let post = e_post < e_pre;
        let err = e_pre.min(e_post);
        assert!(err <= tol, "point {k}: u = {u:.9}, σ = {p:.9}: {err:.3e} from the closed form (pre {e_pre:.3e}, post {e_post:.3e})");
        branches.push(post);
    }
    branches
}

#[test]
fn snap_back_strip_follows_the_closed_form_down_the_branch_where_the_displacement_decreases() {
    let l = 100.0;
    assert!(l / E > (DELTA_C - DELTA_0) / SIGMA_C, "the case must snap back");
    let dir = out_dir("snapback");
    let t = std::time::Instant::now();
    let summary = strip(l, arc_control(ArcNorm::Openings), 0.0, 600, &dir).run(&mut |_| {}).unwrap();
    let c = curve(&dir);
    println!("{} steps, {} cut-backs, {:.2} s, peak {:.6}", summary.steps_completed, summary.cutbacks, t.elapsed().as_secs_f64(), summary.peak_load);
    assert_eq!(summary.status, Status::Completed, "{:?}", summary.messages);
    let branches = assert_on_closed_form(l, &c, 1e-6);
    let switch = branches.iter().position(|&b| b).expect("a post-peak branch");
    assert!(branches[switch..].iter().all(|&b| b), "one switch from the pre-peak to the post-peak branch");
    let peak = c.iter().map(|p| p.1).fold(0.0, f64::max);
    assert!(peak <= SIGMA_C * (1.0 + 1e-9) && peak > 0.98 * SIGMA_C, "peak {peak}");
    let u_peak = c.iter().find(|p| p.1 == peak).unwrap().0;
    let snapped = c[switch..].iter().filter(|p| p.0 < 0.9 * u_peak && p.1 > 0.1 * SIGMA_C && p.1 < 0.9 * SIGMA_C).count();
    assert!(snapped >= 10, "only {snapped} points on the snap-back branch between 10 % and 90 % of the peak");
    for w in c[switch..].windows(2) {
        assert!(w[1].0 < w[0].0 && w[1].1 < w[0].1, "past the peak both u and the load decrease: {w:?}");
    }
    let last = c.last().unwrap().1;
    assert!(last < 0.05 * peak && c[c.len() - 2].1 >= 0.05 * peak, "ends at the first point below 5 % of the peak: {last}");
}

#[test]
fn short_strip_gives_one_curve_under_displacement_and_arc_length_control() {
    let l = 10.0;
    assert!(l / E < (DELTA_C - DELTA_0) / SIGMA_C, "no snap-back");
    let (dir_t, dir_a, dir_d) = (out_dir("short-time"), out_dir("short-arc"), out_dir("short-arc-u"));
    let s = strip(l, Control::Time, 0.02, 200, &dir_t).run(&mut |_| {}).unwrap();
    assert_eq!(s.status, Status::Completed, "{:?}", s.messages);
    let by_u = curve(&dir_t);
    assert_on_closed_form(l, &by_u, 1e-6);
    for (dir, norm) in [(&dir_a, ArcNorm::Openings), (&dir_d, ArcNorm::Displacements)] {
        let s = strip(l, arc_control(norm.clone()), 0.0, 600, dir).run(&mut |_| {}).unwrap();
        assert_eq!(s.status, Status::Completed, "{norm:?}: {:?}", s.messages);
        let c = curve(dir);
        println!("{norm:?}: {} steps, {} cut-backs, peak {:.6}", s.steps_completed, s.cutbacks, s.peak_load);
        assert_on_closed_form(l, &c, 1e-6);
        let mut worst = 0.0f64;
        for &(u, p) in &c[1..] {
            let k = by_u.iter().position(|q| q.0 >= u).expect("inside the displacement-control range");
            let ((u0, p0), (u1, p1)) = (by_u[k - 1], by_u[k]);
            worst = worst.max((p - (p0 + (p1 - p0) * (u - u0) / (u1 - u0))).abs());
        }
        assert!(worst <= 1e-6, "{norm:?}: arc-length load differs from the displacement-control curve by {worst:.3e}");
    }
}

#[test]
fn snap_back_strip_under_opening_control_follows_the_closed_form() {
    let l = 100.0;
    let g = split_grid(&uniform(l, 20), &[0.0, 1.0], Split::Vertical(10), |_| true);
    let (to, from): (Vec<usize>, Vec<usize>) = g.nodes_where(|p| (p[0] - l / 2.0).abs() < 1e-9).into_iter().partition(|&n| g.far_copy[n]);
    assert_eq!((from.len(), to.len()), (2, 2));
    let norm = ArcNorm::Relative(RelativeDisplacement { from, to, direction: [1.0, 0.0] });
    let dir = out_dir("snapback-cmod");
    let summary = strip(l, arc_control(norm), 0.0, 600, &dir).run(&mut |_| {}).unwrap();
    assert_eq!(summary.status, Status::Completed, "{:?}", summary.messages);
    let c = curve(&dir);
    println!("opening control: {} steps, {} cut-backs, peak {:.6}", summary.steps_completed, summary.cutbacks, summary.peak_load);
    let branches = assert_on_closed_form(l, &c, 1e-6);
    let switch = branches.iter().position(|&b| b).expect("a post-peak branch");
    assert!(branches[switch..].iter().all(|&b| b));
    assert!(c.last().unwrap().1 < 0.05 * summary.peak_load && c[switch..].iter().filter(|p| p.1 > 0.1 && p.1 < 0.9).count() >= 10);
}
