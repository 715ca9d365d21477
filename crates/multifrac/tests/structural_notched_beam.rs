//! Notched concrete beam in three-point bending (Petersson's beam) with one cohesive crack
//! along the ligament, against published numbers, and the energy identity of the crack.
//!
//! Source: P.-E. Petersson, "Crack growth and development of fracture zones in plain concrete
//! and similar materials", TVBM-1006, Lund (1981) — the beam; the numbers compared with are the
//! code_aster validation case SSNP166 (manual V6.03.166, "modeling A": plane strain TRIA3 bulk,
//! 2D interface elements with the exponential law CZM_EXP_MIX along the ligament), which
//! reproduces Petersson's experimental curve: F = 778 N at a mid-span deflection of 0.365 mm
//! (increment 9, "near the peak") and F = 592 N at 0.607 mm (increment 15, post-peak).
//! Setup (as there): span = length = 2000 mm, depth 200 mm, thickness 50 mm, zero-width notch
//! 100 mm deep at mid-span, supports at the bottom ends (uy = 0, left also ux = 0), mid-span top
//! node pushed down under displacement control. Bulk elastic E = 30000 MPa, ν = 0.2, plane
//! strain. Ligament: exponential law σ_c = 3.3 MPa, G_c = 0.137 N/mm (tail area), K0 = 1e5 N/mm³
//! (an effectively rigid interface, like the augmented-Lagrangian CZM_EXP_MIX).
//! Mesh: square CST cells of 5 mm within 100 mm of mid-span, then graded to 48 mm; 23 cohesive
//! elements on the ligament (19 of 5 mm, the top row halved three times; `common_struct::notched_beam`).
//! Measured: peak 783.3 N, P(0.365) = 777.7 N, P(0.607) = 587.4 N, work 685.8 vs 685.3 N·mm.
//!
//! Expected and tolerances:
//! - the load at 0.365 mm and 0.607 mm and the peak load within 2.5 % of 778 N / 592 N / 778 N:
//!   both models are linear-element discretizations of the same fictitious-crack problem on
//!   different meshes (code_aster: 1400 TRIA3, 67 interface elements); the mesh and the CST's
//!   bending stiffness move the curve by about 1 %, while a 10 % error in G_c moves the peak by
//!   about 3 %, so 2.5 % still catches a wrong law or a wrong assembly of the crack.
//! - energy identity: the only dissipation is the crack, and at full separation the bulk is
//!   unloaded, so ∫P dδ = (G_c + σ_c²/(2K0))·b·ligament. The run stops at δ = 8 mm (load 0.2 %
//!   of the peak); the remaining tail P ∝ δ^(−n) (the hinge of a fully cracked beam: n → 2) is
//!   integrated in closed form, P_end·δ_end/(n − 1), with n from the last two points. 2 %:
//!   the last Lobatto point at the compressed top corner never opens (its share of the ligament
//!   is 0.3 % with the refined top row) and the tail is an extrapolation (≈ 1.5 % of the total).
mod common_struct;
use common_struct::petersson::{check_energy_identity, check_published_points, B, G_C, K0, SIGMA_C};
use multifrac::dof::dof;
use multifrac::material::{BulkLaw, CohesiveLaw, RateIndependent, Softening};
use multifrac::mesh::Cell;
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::solver::NewtonSettings;
use multifrac::voigt::Plane;

/// The beam model and the DOFs of the loaded node pair.
fn petersson_beam() -> (Model, Vec<usize>) {
    let mesh = common_struct::notched_beam(2000.0, 200.0, 100.0, 5.0, 100.0, 1.2, 50.0, 3).mesh;
    let roles = mesh.cells.iter().map(|c| if matches!(c, Cell::Tri3(_)) { CellRole::Bulk(0) } else { CellRole::Cohesive(0) }).collect();
    let (sup, pin, load) = (mesh.node_sets["Supports"].clone(), mesh.node_sets["Pin"].clone(), mesh.node_sets["Load"].clone());
    let law = CohesiveLaw::RateIndependent(RateIndependent::new(Softening::Exponential, SIGMA_C, G_C, K0, 1.0, K0).unwrap());
    let mut model =
        Model::new(ModelSpec { mesh, plane: Plane::Strain, thickness: B, bulk_laws: vec![BulkLaw::elastic(30000.0, 0.2).unwrap()], cohesive_laws: vec![law], roles }, None)
            .unwrap();
    for &n in &sup {
        model.prescribe(dof(n, 1), 0.0);
    }
    for &n in &pin {
        model.prescribe(dof(n, 0), 0.0);
    }
    (model, load.iter().map(|&n| dof(n, 1)).collect())
}

#[test]
fn petersson_beam_matches_published_curve_and_dissipates_g_c_times_ligament() {
    let (mut model, load) = petersson_beam();
    let settings = NewtonSettings::default();
    let mut curve = vec![(0.0, 0.0)];
    let mut d = 0.0f64;
    while d < 8.0 - 1e-9 {
        d += if d < 0.7 - 1e-9 {
            0.01
        } else if d < 2.0 - 1e-9 {
            0.05
        } else {
            0.25
        };
        for &k in &load {
            model.prescribe(k, -d);
        }
        model.advance(1.0, &settings, None).unwrap_or_else(|e| panic!("δ = {d}: {e}"));
        curve.push((d, -model.reaction(&load)));
    }
    let peak = check_published_points(&curve);
    let ((_, pa), (_, pb)) = (curve[curve.len() - 2], curve[curve.len() - 1]);
    assert!(pb < 0.01 * peak && pb < pa, "the beam is almost separated at the end");
    check_energy_identity(&curve);
}
