//! One circular inclusion in a square cell: classical bounds, symmetry and the isotropic
//! projection of the homogenized tangent.
mod common_rve;
use common_rve::{bulk_shear, hashin_shtrikman, inclusion_cell, inclusion_roles, min_sym_eig, rel_diff};
use multifrac::homogenize::{isotropic_projection, RveDefinition};
use multifrac::material::BulkLaw;
use multifrac::model::ModelSpec;
use multifrac::voigt::{isotropic_tangent, Plane, Strain, Tangent};

struct Result {
    c: Tangent,
    f: f64,
    matrix: Tangent,
    inclusion: Tangent,
}

/// Homogenized tangent of the unit cell [−0.5, 0.5]² with an inclusion of radius 0.25
/// (f ≈ 0.195 for the 32-gon) for the given phases (E, ν).
fn homogenize(plane: Plane, matrix: (f64, f64), inclusion: (f64, f64)) -> Result {
    let mesh = inclusion_cell(0.5, 0.25, 8, 3, 6, false);
    let roles = inclusion_roles(&mesh);
    let laws = vec![BulkLaw::elastic(matrix.0, matrix.1).unwrap(), BulkLaw::elastic(inclusion.0, inclusion.1).unwrap()];
    let def = RveDefinition::new(ModelSpec { mesh, plane, thickness: 1.0, bulk_laws: laws, cohesive_laws: vec![], roles }).unwrap();
    let fractions = def.volume_fractions();
    let f = fractions.iter().find(|(n, _)| n == "Inclusion").unwrap().1;
    let fm = fractions.iter().find(|(n, _)| n == "Matrix").unwrap().1;
    assert!((f + fm - 1.0).abs() < 1e-12, "fractions {fractions:?}");
    let mut rve = def.instantiate();
    let r = rve.evaluate(&Strain::new(1e-3, -0.4e-3, 0.6e-3), 1.0).unwrap();
    Result { c: r.tangent, f, matrix: isotropic_tangent(plane, matrix.0, matrix.1), inclusion: isotropic_tangent(plane, inclusion.0, inclusion.1) }
}

/// Source: energy ordering (Voigt/Reuss) and the 2D Hashin–Shtrikman bounds; minimum potential energy.
/// Setup: stiff (E_i/E_m = 10) and soft (E_i/E_m = 0.05) circular inclusion, affine BC,
/// plane strain and plane stress (2D elasticity with the 2D moduli k = (C11 + C12)/2, μ = C33);
/// f is the discrete (polygon) area fraction from `volume_fractions`.
/// Expected, and why each holds for this finite FE model:
/// - Voigt: u = ε̄·x is admissible in the FE space, so ε̄:C*:ε̄ ≤ ε̄:C_V:ε̄ (C_V − C* ⪰ 0);
/// - Reuss: the affine-BC FE energy is ≥ the exact affine-BC energy ≥ the periodic and the
///   effective ones ≥ the complementary-energy (Reuss) bound: C* − C_R ⪰ 0;
/// - HS lower bound on the 2D (plane-strain) bulk modulus: it holds for any phase geometry
///   (Hill 1964, transverse bulk modulus), and the strain-defined k* = (C11+C12+C21+C22)/4 is ≥
///   the stress-defined one by Cauchy–Schwarz, so k* ≥ k_HS⁻;
/// - shear: the square array is not isotropic, so HS is not a theorem for its two shear moduli;
///   the affine BC is an upper-type estimate, so the isotropic projection μ* is expected ≥ μ_HS⁻
///   (checked) while μ*, k* ≤ HS⁺ is not guaranteed (reported, not asserted).
///
/// Tolerances: bound checks are inequalities with 1e-12·|C| slack for round-off.
#[test]
fn circular_inclusion_lies_between_the_bounds() {
    let em = (1.0, 0.3);
    let cases = [(Plane::Strain, "stiff", (10.0, 0.2)), (Plane::Strain, "soft", (0.05, 0.3)), (Plane::Stress, "stiff", (10.0, 0.2)), (Plane::Stress, "soft", (0.05, 0.3))];
    for (plane, name, inc) in cases {
        let r = homogenize(plane, em, inc);
        let cv = (1.0 - r.f) * r.matrix + r.f * r.inclusion;
        let sr = (1.0 - r.f) * r.matrix.try_inverse().unwrap() + r.f * r.inclusion.try_inverse().unwrap();
        let cr = sr.try_inverse().unwrap();
        let slack = 1e-12 * r.c.norm();
        assert!(min_sym_eig(&(cv - r.c)) >= -slack, "{name}: C* above Voigt: {} vs {cv}", r.c);
        assert!(min_sym_eig(&(r.c - cr)) >= -slack, "{name}: C* below Reuss: {} vs {cr}", r.c);
        let (pm, pi) = (bulk_shear(&r.matrix), bulk_shear(&r.inclusion));
        let (soft, stiff, f_stiff) = if inc.0 > em.0 { (pm, pi, r.f) } else { (pi, pm, 1.0 - r.f) };
        let lower = hashin_shtrikman(soft, stiff, f_stiff);
        let upper = hashin_shtrikman(stiff, soft, 1.0 - f_stiff);
        let k = 0.25 * (r.c[(0, 0)] + r.c[(0, 1)] + r.c[(1, 0)] + r.c[(1, 1)]);
        let (iso, _, _) = isotropic_projection(&r.c, plane);
        let mu = iso[(2, 2)];
        eprintln!(
            "{plane:?} {name}: f = {:.5}; C* = {}; k* = {k:.5} in HS [{:.5}, {:.5}]; mu* = {mu:.5} in HS [{:.5}, {:.5}]; C33 = {:.5}, (C11-C12)/2 = {:.5}",
            r.f,
            r.c,
            lower.0,
            upper.0,
            lower.1,
            upper.1,
            r.c[(2, 2)],
            0.5 * (r.c[(0, 0)] - r.c[(0, 1)])
        );
        assert!(k >= lower.0, "{name}: k* = {k} below HS lower {}", lower.0);
        assert!(mu >= lower.1, "{name}: mu* = {mu} below HS lower {}", lower.1);
    }
}

/// Source: for elastic phases the RVE tangent K is symmetric, so the condensed
/// C* = (GᵀKG − GᵀK_pf K_ff⁻¹ K_fp G)/V is symmetric.
/// Setup: stiff inclusion cell of the bounds test.
/// Expected: |C* − C*ᵀ| ≤ 1e-10 |C*| (round-off of one factorization and three solves).
#[test]
fn elastic_tangent_is_symmetric() {
    let r = homogenize(Plane::Strain, (1.0, 0.3), (10.0, 0.2));
    let asym = (r.c - r.c.transpose()).norm() / r.c.norm();
    eprintln!("asymmetry {asym:.3e}");
    assert!(asym <= 1e-10, "C* not symmetric: {}", r.c);
}

/// Source: a square cell with a centred circle has the square's symmetry, so C* is cubic
/// (C11 = C22, C13 = C23 = C31 = C32 = 0) but not isotropic: C33 ≠ (C11 − C12)/2. The
/// isotropic projection (eqs. 4.9–4.15 as an orthogonal projection) therefore differs from C*
/// exactly by the cubic anisotropy.
/// Setup: stiff inclusion cell. With an even number m of core divisions the O-grid, including
/// its alternating diagonals, is mapped onto itself by the mirrors x → −x, y → −y and x ↔ y, so
/// the discrete C* has the cubic form exactly, up to round-off.
/// Expected: cubic form to 1e-10·|C*| (round-off); |C* − P(C*)| = |a|·√5/2 with
/// a = (C11 − C12)/2 − C33 to 1e-10·|C*|; and the anisotropy is small at this fraction and
/// contrast: |C* − P(C*)| ≤ 1 % of |C*| (a square array at f ≈ 0.2 and contrast 10 is nearly
/// isotropic; the measured value is printed).
#[test]
fn isotropic_projection_is_close_to_the_cubic_tangent() {
    let r = homogenize(Plane::Strain, (1.0, 0.3), (10.0, 0.2));
    let c = r.c;
    let (iso, _, _) = isotropic_projection(&c, Plane::Strain);
    let n = c.norm();
    let mesh_asym = ((c[(0, 0)] - c[(1, 1)]).abs() + c[(0, 2)].abs() + c[(1, 2)].abs() + c[(2, 0)].abs() + c[(2, 1)].abs()) / n;
    // Cubic anisotropy: the two deviatoric moduli of a cubic C are (C11 − C12)/2 and C33; the
    // projection replaces both by their mean, so with a = (C11 − C12)/2 − C33, C* − P(C*) is
    // +a/2 on C11, C22 and −a/2 on C12, C21, C33: Frobenius norm |a|·√5/2.
    let a = 0.5 * (c[(0, 0)] - c[(0, 1)]) - c[(2, 2)];
    let expected = a.abs() * 5f64.sqrt() / 2.0;
    let diff = (c - iso).norm();
    eprintln!("mesh asymmetry {mesh_asym:.3e}; |C* - P(C*)|/|C*| = {:.4e}; cubic part {:.4e}", diff / n, expected / n);
    assert!(mesh_asym <= 1e-10, "C* departs from square symmetry: {c}");
    assert!((diff - expected).abs() <= 1e-10 * n, "projection residual {diff} vs cubic anisotropy {expected}");
    assert!(rel_diff(&iso, &c) <= 0.01, "isotropic projection {iso} far from {c}");
}

/// Source: the projection is onto isotropic tensors, so an isotropic C is its own projection,
/// and (E*, ν*) invert the plane's isotropic_tangent.
/// Setup: E = 2.7, ν = 0.23 in plane strain and plane stress.
/// Expected: P(C) = C and (E*, ν*) = (E, ν) to 1e-13 (closed-form algebra, round-off only).
#[test]
fn isotropic_projection_of_an_isotropic_tangent_is_the_identity() {
    for plane in [Plane::Strain, Plane::Stress] {
        let c = isotropic_tangent(plane, 2.7, 0.23);
        let (p, e, nu) = isotropic_projection(&c, plane);
        assert!(rel_diff(&p, &c) <= 1e-13, "{plane:?}: {p} vs {c}");
        assert!((e - 2.7).abs() <= 1e-13 * 2.7 && (nu - 0.23).abs() <= 1e-13, "{plane:?}: E = {e}, nu = {nu}");
    }
}
