//! Petersson's notched beam under arc-length *force* control: the mid-span load is a reference
//! force scaled by the load factor, and the run follows the curve over the peak and down the
//! softening branch, against the same published numbers as the displacement-control test
//! (`structural_notched_beam.rs`), and with the same energy identity.
//!
//! Source: P.-E. Petersson, TVBM-1006, Lund (1981), through the code_aster validation case
//! SSNP166 (manual V6.03.166, modeling A), which reproduces Petersson's experimental curve:
//! F = 778 N at a mid-span deflection of 0.365 mm ("near the peak") and F = 592 N at 0.607 mm
//! (post-peak). Setup as in `structural_notched_beam.rs` (span 2000 mm, depth 200 mm, thickness
//! 50 mm, 100 mm notch, E = 30000 MPa, ν = 0.2, plane strain, exponential law σ_c = 3.3 MPa,
//! G_c = 0.137 N/mm, K0 = 1e5 N/mm³, the same mesh), except the loading: a reference force of
//! 1000 N downwards shared by the two copies of the top mid-span node, supports as there.
//! The deflection is the mean uy of those two nodes; the load is λ × 1000 N.
//!
//! Expected and tolerances:
//! - peak, P(0.365 mm), P(0.607 mm) within 2.5 % of 778 / 778 / 592 N, for the reasons given in
//!   `structural_notched_beam.rs` (mesh and CST bending stiffness ≈ 1 %; a 10 % error in G_c moves
//!   the peak ≈ 3 %). Under force control the load is applied at a node pair instead of
//!   prescribed there, which changes nothing at equilibrium.
//! - the deflection grows monotonically (this beam has no snap-back in its mid-span deflection:
//!   the displacement-controlled experiment and code_aster follow it), so the curve can be read
//!   at a deflection.
//! - energy identity: ∫P dδ down to 1 % of the peak plus the closed-form tail P_end·δ_end/(n − 1)
//!   of the cracked hinge (P ∝ δ^(−n), n from the last two points) equals
//!   (G_c + σ_c²/(2K0))·b·ligament within 2 %, as in the displacement-control test (there the
//!   tail is ≈ 1.5 % of the total and the last Lobatto point at the top never opens).
//!
//! Second test — the same beam under indirect displacement control of the crack-mouth opening
//! (CMOD: ux of the right lip minus ux of the left lip of the notch mouth, the two copies of the
//! bottom mid-span node, grows by the step's increment), as experimentalists run notched beams:
//! the same published numbers and tolerances, the CMOD strictly increasing at every step.
mod common_struct;
use common_struct::petersson::{check_energy_identity, check_published_points, B, G_C, K0, SIGMA_C};
use multifrac::dof::dof;
use multifrac::material::{BulkLaw, CohesiveLaw, RateIndependent, Softening};
use multifrac::mesh::Cell;
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::simulation::{ArcLengthSettings, ArcNorm, Control, Dirichlet, LoadMeasure, RelativeDisplacement, RunSettings, Simulation, Status, Summary};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::Plane;

const REFERENCE: f64 = 1000.0;

/// Runs the beam under arc-length control with `norm`; returns the summary and the curve
/// `(deflection, load)`.
fn run_beam(norm: impl FnOnce(&common_struct::SplitGrid) -> ArcNorm, name: &str) -> (Summary, Vec<(f64, f64)>) {
    let g = common_struct::notched_beam(2000.0, 200.0, 100.0, 5.0, 100.0, 1.2, 50.0, 3);
    let norm = norm(&g);
    let mesh = g.mesh.clone();
    let roles = mesh.cells.iter().map(|c| if matches!(c, Cell::Tri3(_)) { CellRole::Bulk(0) } else { CellRole::Cohesive(0) }).collect();
    let (sup, pin, load) = (mesh.node_sets["Supports"].clone(), mesh.node_sets["Pin"].clone(), mesh.node_sets["Load"].clone());
    let law = CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Exponential, SIGMA_C, G_C, K0, 1.0, K0).unwrap());
    let model = Model::new(ModelSpec { mesh, plane: Plane::Strain, thickness: B, bulk_laws: vec![BulkLaw::elastic(30000.0, 0.2).unwrap()], cohesive_laws: vec![law], roles }, None)
        .unwrap();
    let mut forces = vec![0.0; model.num_dofs()];
    for &n in &load {
        forces[dof(n, 1)] = -REFERENCE / load.len() as f64;
    }
    let dir = std::env::temp_dir().join(format!("multifrac-arc-petersson-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let settings = RunSettings {
        end_time: 1.0,
        steps: 1000,
        control: Control::ArcLength(ArcLengthSettings { increment: 0.02, stop_load_fraction: 0.01, norm, ..Default::default() }),
        adaptive: None,
        newton: NewtonSettings::default(),
        localization: None,
        stop: Default::default(),
        out_dir: dir.clone(),
        vtk_every: 100000,
        watch: Vec::new(),
        checkpoint_every: None,
        resume: false,
        config_hash: 0,
    };
    let mut sim = Simulation {
        model,
        pool: None,
        dirichlet: vec![Dirichlet { set: "Supports".into(), nodes: sup, component: 1, end_value: 0.0 }, Dirichlet { set: "Pin".into(), nodes: pin, component: 0, end_value: 0.0 }],
        forces_end: forces,
        load_measure: Some(LoadMeasure { set: "Load".into(), nodes: load, direction: [0.0, -1.0] }),
        settings,
    };
    let t = std::time::Instant::now();
    let summary = sim.run(&mut |_| {}).unwrap();
    let curve = common_struct::load_displacement_curve(&dir);
    println!("{name}: {} steps, {} cut-backs, {:.1} s, last δ = {:.3} mm", summary.steps_completed, summary.cutbacks, t.elapsed().as_secs_f64(), curve.last().unwrap().0);
    (summary, curve)
}
/// The published numbers and the energy identity (see the header).
fn check_against_petersson(summary: &Summary, curve: &[(f64, f64)]) {
    assert_eq!(summary.status, Status::Completed, "{:?}", summary.messages);
    for w in curve.windows(2) {
        assert!(w[1].0 > w[0].0, "deflection decreases between {w:?}");
    }
    let peak = check_published_points(curve);
    let last = curve.last().unwrap().1;
    assert!(last < 0.01 * peak, "ends below 1 % of the peak: {last}");
    check_energy_identity(curve);
}

#[test]
fn petersson_beam_under_arc_length_force_control_matches_published_curve() {
    let (summary, curve) = run_beam(|_| ArcNorm::Openings, "force");
    check_against_petersson(&summary, &curve);
}

#[test]
fn petersson_beam_under_crack_mouth_opening_control_matches_published_curve() {
    let (summary, curve) = run_beam(
        |g| {
            let mouth = g.nodes_at([1000.0, 0.0], 1e-6);
            let (to, from): (Vec<usize>, Vec<usize>) = mouth.iter().partition(|&&n| g.far_copy[n]);
            assert_eq!((from.len(), to.len()), (1, 1), "one node on each lip of the notch mouth");
            ArcNorm::Relative(RelativeDisplacement { from, to, direction: [1.0, 0.0] })
        },
        "cmod",
    );
    check_against_petersson(&summary, &curve);
    cmod_is_recorded_and_the_crack_is_in_the_vtu(&std::env::temp_dir().join(format!("multifrac-arc-petersson-cmod-{}", std::process::id())));
}

/// Issue 33: the controlled CMOD is a column of `load_displacement.csv`, and the last global VTU
/// (written at the stop step, the last row) shows the ligament's cohesive elements.
/// Expected: header `…,relative_displacement`; w strictly increasing from 0 (the control makes
/// it grow by every step's increment); at the last row w equals ux(right lip) − ux(left lip)
/// read from that VTU's displacement field to 1e-9 relative (the same state, written by another
/// path); the VTU has one VTK_QUAD per cohesive element of the mesh, the lowest one (at the
/// notch tip, y = 100 mm, where the crack starts) with damage ≥ 0.99 and none larger (the load is below 1 % of the peak: the exponential law's
/// stiffness loss there is ≈ 1 − 0.01·σ_c/(K0·δ) > 0.999), and the triangles carry damage 0.
fn cmod_is_recorded_and_the_crack_is_in_the_vtu(dir: &std::path::Path) {
    let text = std::fs::read_to_string(dir.join("load_displacement.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("step,time,displacement,load,relative_displacement"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows[0][4], 0.0);
    for w in rows.windows(2) {
        assert!(w[1][4] > w[0][4], "CMOD does not grow between steps {} and {}", w[0][0], w[1][0]);
    }
    let g = common_struct::notched_beam(2000.0, 200.0, 100.0, 5.0, 100.0, 1.2, 50.0, 3);
    let mouth = g.nodes_at([1000.0, 0.0], 1e-6);
    let (to, from): (Vec<usize>, Vec<usize>) = mouth.iter().partition(|&&n| g.far_copy[n]);
    let (to, from) = (g.mesh.node_labels[to[0]], g.mesh.node_labels[from[0]]);
    let pvd = std::fs::read_to_string(dir.join("global.pvd")).unwrap();
    let file = pvd.rsplit("file=\"").next().unwrap().split('"').next().unwrap().to_string();
    let last = rows.last().unwrap();
    assert!(file.ends_with(&format!("global_{:05}.vtu", last[0] as usize)), "{file}");
    let vtu = multifrac::io::read_vtu_with_data(&dir.join(&file)).unwrap();
    let m = &vtu.mesh.mesh;
    let u = &vtu.point_data.iter().find(|a| a.name == "displacement").unwrap();
    let ux = |label: u64| u.values[m.node_labels.iter().position(|&l| l == label).unwrap() * u.components];
    let w = last[4];
    assert!((ux(to) - ux(from) - w).abs() <= 1e-9 * w, "CMOD from the VTU {} vs the CSV {w}", ux(to) - ux(from));
    let damage = &vtu.cell_data.iter().find(|a| a.name == "damage").unwrap().values;
    let quads: Vec<usize> = (0..m.num_cells()).filter(|&c| matches!(m.cells[c], Cell::Cohesive4(_))).collect();
    assert_eq!(quads.len(), g.mesh.cells.iter().filter(|c| matches!(c, Cell::Cohesive4(_))).count());
    let largest = quads.iter().map(|&c| damage[c]).fold(0.0, f64::max);
    // The ligament runs up from the notch tip (y = 100): its lowest interface is where the crack starts.
    let low = |c: usize| m.cells[c].nodes().iter().map(|&n| m.nodes[n][1]).fold(f64::INFINITY, f64::min);
    let tip = *quads.iter().min_by(|&&a, &&b| low(a).total_cmp(&low(b))).unwrap();
    assert!((low(tip) - 100.0).abs() <= 1e-6, "lowest interface at y = {}", low(tip));
    assert!(damage[tip] >= 0.99 && damage[tip] >= largest - 1e-12, "damage at the notch tip {} (largest {largest})", damage[tip]);
    assert!((0..m.num_cells()).filter(|c| !quads.contains(c)).all(|c| damage[c] == 0.0));
}
