//! Periodic boundary conditions of the RVE (crate::periodic): exactness, periodicity of the
//! solution, the energy ordering against the affine BC, and the tangent (condensation against
//! probing and finite differences of nonlinear re-solves).
//!
//! The O-grid inclusion cell of `common_rve` has the same node heights on its Left and Right
//! edges and the same abscissae on Bottom and Top, so it accepts periodic ties.
mod common_rve;
use common_rve::{check_damaged_condensation_is_second_order, debonding_definition, inclusion_cell, inclusion_roles, load_past_debonding, min_sym_eig, rel_diff};
use multifrac::dof::dof;
use multifrac::homogenize::{BoundaryCondition, Rve, RveDefinition, TangentMethod};
use multifrac::material::BulkLaw;
use multifrac::model::ModelSpec;
use multifrac::voigt::{isotropic_tangent, Plane, Strain, Tangent};

fn periodic(def: RveDefinition) -> RveDefinition {
    def.with_boundary_condition(BoundaryCondition::Periodic).unwrap()
}

fn inclusion(plane: Plane, matrix: BulkLaw, particle: BulkLaw) -> RveDefinition {
    let mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, false);
    let roles = inclusion_roles(&mesh);
    RveDefinition::new(ModelSpec { mesh, plane, thickness: 1.0, bulk_laws: vec![matrix, particle], cohesive_laws: vec![], roles }).unwrap()
}

/// Largest |u(x⁺) − u(x⁻) − ε̄·(x⁺ − x⁻)| over node pairs at the same height on Left/Right and
/// the same abscissa on Bottom/Top, relative to |ε̄|; and the largest fluctuation |u − ε̄·x|.
fn periodicity_defect(rve: &Rve, e: &Strain) -> (f64, f64) {
    let m = rve.model();
    let nodes = &m.mesh().nodes;
    let affine = |p: [f64; 2]| [e[0] * p[0] + 0.5 * e[2] * p[1], 0.5 * e[2] * p[0] + e[1] * p[1]];
    let u = |n: usize| [m.u()[dof(n, 0)], m.u()[dof(n, 1)]];
    let (mut defect, mut fluctuation) = (0.0f64, 0.0f64);
    for a in 0..nodes.len() {
        let ua = u(a);
        let ea = affine(nodes[a]);
        fluctuation = fluctuation.max((ua[0] - ea[0]).abs().max((ua[1] - ea[1]).abs()));
        for b in 0..nodes.len() {
            let (pa, pb) = (nodes[a], nodes[b]);
            let pair = ((pa[0] + 0.5).abs() < 1e-12 && (pb[0] - 0.5).abs() < 1e-12 && (pa[1] - pb[1]).abs() < 1e-12)
                || ((pa[1] + 0.5).abs() < 1e-12 && (pb[1] - 0.5).abs() < 1e-12 && (pa[0] - pb[0]).abs() < 1e-12);
            if pair {
                let (ub, jump) = (u(b), affine([pb[0] - pa[0], pb[1] - pa[1]]));
                defect = defect.max((ub[0] - ua[0] - jump[0]).abs().max((ub[1] - ua[1] - jump[1]).abs()));
            }
        }
    }
    (defect / e.norm(), fluctuation / e.norm())
}

/// Source: a homogeneous body under periodic BC has zero fluctuation, so σ̄ = C ε̄ exactly and
/// C* = C. Setup: the inclusion cell with both phases the
/// same isotropic material (plane strain and plane stress) and an anisotropic C.
/// Expected: C* = C and volume-average = boundary-reaction stress to 1e-10 (one linear solve,
/// round-off ≈ 1e-14); the solution is periodic to 1e-12 |ε̄|.
#[test]
fn homogeneous_rve_returns_the_material_tangent_exactly() {
    let aniso = Tangent::new(120.0, 30.0, 5.0, 30.0, 80.0, -4.0, 5.0, -4.0, 25.0);
    let cases = [
        (Plane::Strain, BulkLaw::elastic(7.0, 0.3).unwrap(), isotropic_tangent(Plane::Strain, 7.0, 0.3)),
        (Plane::Stress, BulkLaw::elastic(7.0, 0.3).unwrap(), isotropic_tangent(Plane::Stress, 7.0, 0.3)),
        (Plane::Strain, BulkLaw::anisotropic(aniso).unwrap(), aniso),
    ];
    for (plane, law, c) in cases {
        let def = periodic(inclusion(plane, law.clone(), law));
        let mut rve = def.instantiate();
        let e = Strain::new(1e-3, -0.4e-3, 0.6e-3);
        let r = rve.evaluate(&e, 1.0).unwrap();
        assert!(rel_diff(&r.tangent, &c) < 1e-10, "{plane:?}: C* = {} vs C = {c}", r.tangent);
        let (vol, bnd) = (rve.volume_average_stress(), rve.boundary_stress());
        assert!((vol - bnd).norm() < 1e-10 * vol.norm(), "{vol} vs {bnd}");
        assert!((vol - c * e).norm() < 1e-10 * vol.norm());
        assert!(periodicity_defect(&rve, &e).0 < 1e-12);
    }
}

/// Source: docs/method.md §5 — periodic fluctuations are admissible for the affine
/// problem's minimum-energy principle with a larger space (u = ε̄·x + periodic w contains w = 0),
/// so periodic ≤ affine in energy: C_aff − C_per ⪰ 0; both stay above Reuss. Hill–Mandel holds
/// exactly for periodic BC: ε̄·σ̄ V = Σ_e A_e ε_e·σ_e.
/// Setup: stiff (E ratio 10) and soft (0.05) circular inclusion, plane strain, ε̄ mixed.
/// Expected: min eig(sym(C_aff − C_per)) ≥ −1e-10 |C| with a real gap (trace difference
/// ≥ 1e-4 |C|: the fluctuation along the edges is not zero); C_per symmetric to 1e-10;
/// stresses by volume average and reactions equal to 1e-10; energy identity to 1e-10;
/// solution periodic to 1e-12 |ε̄| with a fluctuation ≥ 1e-3 |ε̄| (not the affine field).
#[test]
fn periodic_is_softer_than_affine_and_satisfies_hill_mandel() {
    for particle in [BulkLaw::elastic(10.0, 0.2).unwrap(), BulkLaw::elastic(0.05, 0.2).unwrap()] {
        let affine_def = inclusion(Plane::Strain, BulkLaw::elastic(1.0, 0.3).unwrap(), particle.clone());
        let periodic_def = periodic(inclusion(Plane::Strain, BulkLaw::elastic(1.0, 0.3).unwrap(), particle));
        let e = Strain::new(1e-3, -0.4e-3, 0.6e-3);
        let c_aff = affine_def.instantiate().evaluate(&e, 1.0).unwrap().tangent;
        let mut rve = periodic_def.instantiate();
        let r = rve.evaluate(&e, 1.0).unwrap();
        let c_per = r.tangent;
        let scale = c_aff.norm();
        let gap = c_aff - c_per;
        assert!(min_sym_eig(&gap) >= -1e-10 * scale, "C_aff − C_per not ⪰ 0: {gap}");
        assert!(gap.trace() >= 1e-4 * scale, "no gap: C_aff {c_aff} C_per {c_per}");
        assert!((c_per - c_per.transpose()).norm() < 1e-10 * scale, "{c_per}");
        let (vol, bnd) = (rve.volume_average_stress(), rve.boundary_stress());
        assert!((vol - bnd).norm() < 1e-10 * vol.norm(), "{vol} vs {bnd}");
        let m = rve.model();
        let micro: f64 = m.outputs().iter().enumerate().map(|(c, o)| m.cell_area(c) * o.strain.dot(&o.stress)).sum();
        let macro_ = e.dot(&r.stress) * 1.0;
        assert!((micro - macro_).abs() < 1e-10 * macro_.abs(), "Hill–Mandel: {micro} vs {macro_}");
        let (defect, fluctuation) = periodicity_defect(&rve, &e);
        assert!(defect < 1e-12 && fluctuation > 1e-3, "defect {defect}, fluctuation {fluctuation}");
    }
}

/// Source: for a linear RVE the probes' forward differences are exact (see homogenize_tangent).
/// Setup: stiff inclusion, periodic BC, probe size 1e-7 at |ε̄| ≈ 1e-3.
/// Expected: |C_probe − C_cond| ≤ 1e-8 |C| (round-off / (h/|ε̄|) ≈ 1e-11).
#[test]
fn periodic_condensation_equals_probing_for_an_elastic_rve() {
    let def = periodic(inclusion(Plane::Strain, BulkLaw::elastic(1.0, 0.3).unwrap(), BulkLaw::elastic(10.0, 0.2).unwrap()));
    let e = Strain::new(1e-3, -0.4e-3, 0.6e-3);
    let cond = def.instantiate().evaluate(&e, 1.0).unwrap().tangent;
    let mut probing = def.instantiate();
    probing.set_tangent_method(TangentMethod::Probing { size: 1e-7 });
    let probe = probing.evaluate(&e, 1.0).unwrap().tangent;
    assert!(rel_diff(&probe, &cond) < 1e-8, "probing {probe} vs condensation {cond}");
}

/// Source: central finite differences of σ̄(ε̄) by full nonlinear re-solves converge to the
/// consistent tangent as O(h²) (as for the affine BC in homogenize_tangent).
/// Setup: the debonding RVE (bilinear cohesive interface) under periodic BC, loaded along x in
/// committed steps past the interface strength, then a mixed trial strain; h = 1e-5, 1e-6.
/// Expected: interface damaged (max damage > 0.05, else the test proves nothing nonlinear);
/// |C_FD − C_cond| ≤ 1e-6 |C| at h = 1e-6 and the error ratio between h = 1e-5 and 1e-6 in
/// [10, 22] for h = 4e-6 vs 1e-6 (second order: 16; the band allows round-off ≈ 1e-13|σ̄|/h
/// at 1e-6). Larger h (1e-5) crosses an interface point's change of state and is not smooth.
#[test]
fn periodic_condensation_matches_central_differences_when_damaged() {
    let mut rve = periodic(debonding_definition()).instantiate();
    check_damaged_condensation_is_second_order(&mut rve, "periodic", load_past_debonding);
}

/// Source: crate::periodic's ordering requirement. Setup: the inclusion cell with one Right-edge
/// node moved along the edge. Expected: a clear error naming the first unpaired node in edge
/// order — the moved node or its former partner on the Left edge — not a wrong result.
#[test]
fn a_mesh_without_matching_edges_is_refused_with_the_node_named() {
    let mut mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, false);
    let n = (0..mesh.nodes.len()).find(|&n| (mesh.nodes[n][0] - 0.5).abs() < 1e-12 && mesh.nodes[n][1].abs() < 0.4).unwrap();
    let y = mesh.nodes[n][1];
    let partner = (0..mesh.nodes.len()).find(|&k| (mesh.nodes[k][0] + 0.5).abs() < 1e-12 && (mesh.nodes[k][1] - y).abs() < 1e-12).unwrap();
    mesh.nodes[n][1] += 0.01;
    let roles = inclusion_roles(&mesh);
    let law = BulkLaw::elastic(1.0, 0.3).unwrap();
    let def = RveDefinition::new(ModelSpec { mesh, plane: Plane::Strain, thickness: 1.0, bulk_laws: vec![law.clone(), law], cohesive_laws: vec![], roles }).unwrap();
    let e = def.with_boundary_condition(BoundaryCondition::Periodic).err().expect("refused").to_string();
    let named = |k: usize| e.contains(&format!("node {} at", k + 1));
    assert!((named(n) || named(partner)) && e.contains("has no partner on the"), "{e}");
}
