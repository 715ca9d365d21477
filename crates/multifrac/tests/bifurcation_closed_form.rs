//! Acoustic tensor and det Q(θ) against closed forms (docs/method.md §7 and §10; dissertation
//! §3.2, eq. 3.94) and direct tensor algebra.
use multifrac::bifurcation::{acoustic_tensor, det_q, det_q_curve, det_q_minimum, localization_ratio, BifurcationError, LocalizationCheck};
use multifrac::voigt::{isotropic_tangent, Plane, Tangent};
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;

const E: f64 = 5000.0;

/// Lamé constants; plane stress uses λ* = Eν/(1 − ν²).
fn lame(plane: Plane, nu: f64) -> (f64, f64) {
    let mu = E / (2.0 * (1.0 + nu));
    let lambda = match plane {
        Plane::Strain => E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
        Plane::Stress => E * nu / (1.0 - nu * nu),
    };
    (lambda, mu)
}

/// Distance between two band normal angles (θ and θ + π are the same band).
fn angle_gap(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(PI);
    d.min(PI - d)
}

// Source: closed form — isotropic C gives det Q = μ(λ + 2μ) for every θ (Q = μI + (λ+μ)n⊗n).
// Setup: plane strain and plane stress (λ*), ν ∈ {0.2, 0.45}, θ every 7.3°.
// Expected: det Q = μ(λ + 2μ); the minimum search reports θ = 0 exactly and that constant.
// Tolerance: 1e-13 relative — only rounding of O(10) products of O(E) numbers.
#[test]
fn isotropic_det_q_is_constant() {
    for plane in [Plane::Strain, Plane::Stress] {
        for nu in [0.2, 0.45] {
            let c = isotropic_tangent(plane, E, nu);
            let (lambda, mu) = lame(plane, nu);
            let expected = mu * (lambda + 2.0 * mu);
            let mut deg = 0.0;
            while deg < 180.0 {
                let d = det_q(&c, f64::to_radians(deg));
                assert!((d - expected).abs() <= 1e-13 * expected, "{plane:?} ν={nu} θ={deg}: {d} vs {expected}");
                deg += 7.3;
            }
            let min = det_q_minimum(&c).unwrap();
            assert_eq!(min.theta_min, 0.0, "{plane:?} ν={nu}");
            assert!((min.det_min - expected).abs() <= 1e-13 * expected);
            assert_eq!(min.normal, [1.0, 0.0]);
            assert!((min.band_angle_deg() - 90.0).abs() < 1e-12);
        }
    }
}

// Source: orthotropic closed form, derived for C13 = C23 = C31 = C32 = 0:
// Q = [[C11c² + C33s², (C12 + C33)cs], [(C21 + C33)cs, C33c² + C22s²]], so
// det Q = (C11c² + C33s²)(C33c² + C22s²) − (C12 + C33)(C21 + C33)c²s² (C12 ≠ C21 allowed).
// With x = c² this is a quadratic in x on [0, 1]: its exact minimum is at x = 0, x = 1 or the vertex.
// Setup: a symmetric orthotropic C with an interior minimum, one with the minimum at θ = 90°
// (the t = tan θ = ∞ case), one at θ = 0, and a non-symmetric one.
// Expected: det Q equal to the closed form at 37 angles; the minimum equal to the quadratic's.
// Tolerance: values 1e-13 relative (rounding); angle 1e-9 rad (simple root of d det Q/dθ, polished
// to rounding, 1e-9 leaves room for the conditioning of the stationary point).
#[test]
fn orthotropic_closed_form_and_minimum() {
    let cases = [
        Matrix3::new(7.0, 1.5, 0.0, 1.5, 3.0, 0.0, 0.0, 0.0, 0.4),
        Matrix3::new(10.0, 0.3, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0, 1.0),
        Matrix3::new(1.0, 0.3, 0.0, 0.3, 10.0, 0.0, 0.0, 0.0, 1.0),
        Matrix3::new(6.0, 2.5, 0.0, -0.5, 4.0, 0.0, 0.0, 0.0, 0.8),
    ];
    for c in cases {
        let (c11, c22, c12, c21, c33) = (c[(0, 0)], c[(1, 1)], c[(0, 1)], c[(1, 0)], c[(2, 2)]);
        let closed = |theta: f64| {
            let (s, co) = theta.sin_cos();
            (c11 * co * co + c33 * s * s) * (c33 * co * co + c22 * s * s) - (c12 + c33) * (c21 + c33) * co * co * s * s
        };
        for k in 0..37 {
            let theta = k as f64 * PI / 36.0;
            let (d, e) = (det_q(&c, theta), closed(theta));
            assert!((d - e).abs() <= 1e-13 * e.abs().max(1.0), "θ={theta}: {d} vs {e}");
        }
        // det Q = A x² + B x + D in x = cos²θ.
        let k = (c12 + c33) * (c21 + c33);
        let d0 = c33 * c22;
        let a = (c11 - c33) * (c33 - c22) + k;
        let b = c11 * c22 + c33 * c33 - 2.0 * c33 * c22 - k;
        let q = |x: f64| a * x * x + b * x + d0;
        let mut best = if q(0.0) <= q(1.0) { (0.0, q(0.0)) } else { (1.0, q(1.0)) };
        if a > 0.0 {
            let xv = -b / (2.0 * a);
            if (0.0..=1.0).contains(&xv) && q(xv) < best.1 {
                best = (xv, q(xv));
            }
        }
        let min = det_q_minimum(&c).unwrap();
        assert!((min.det_min - best.1).abs() <= 1e-13 * best.1.abs().max(1.0), "{} vs {}", min.det_min, best.1);
        let theta_expected = best.0.sqrt().acos();
        assert!(angle_gap(min.theta_min, theta_expected) < 1e-9, "{} vs {}", min.theta_min, theta_expected);
        assert!((0.0..PI).contains(&min.theta_min));
    }
    // The θ = 90° case lands exactly on π/2.
    let min = det_q_minimum(&cases[1]).unwrap();
    assert!((min.theta_min - PI / 2.0).abs() < 1e-12 && (min.det_min - 1.0).abs() < 1e-13);
}

/// Voigt index of the tensor index pair (i, j) in 2D.
fn voigt_index(i: usize, j: usize) -> usize {
    if i == j {
        i
    } else {
        2
    }
}

// Source: definition Q_jk = n_i C_ijkl n_l (reference eq. 3.94 with minor symmetry) and the traction
// jump n·Δσ for Δε = sym(m ⊗ n) (eqs. 3.89–3.93).
// Setup: a fully non-symmetric Voigt C; the 4th-order tensor C_ijkl = C[I(ij)][I(kl)] — the
// conversion is first checked by σ_ij = C_ijkl ε_kl with ε_12 = ε_21 = γ/2 against the Voigt product
// (engineering shear needs no factor in C). Then Q by the 4-index sum, and independently the
// traction jump from Voigt algebra only: Δσ = C·[m1n1, m2n2, m1n2 + m2n1], t_j = n_i Δσ_ij = Q_jk m_k.
// Expected: all three agree; det Q matches the entries. Tolerance: 1e-13 absolute on O(10) data.
#[test]
fn non_symmetric_against_tensor_contraction() {
    let c = Matrix3::new(4.0, 1.3, -0.7, 0.4, 3.2, 0.9, 1.1, -0.6, 1.7);
    let mut c4 = [[[[0.0; 2]; 2]; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            for k in 0..2 {
                for l in 0..2 {
                    c4[i][j][k][l] = c[(voigt_index(i, j), voigt_index(k, l))];
                }
            }
        }
    }
    let eps_voigt = Vector3::new(0.3, -0.2, 0.5);
    let eps = [[eps_voigt[0], eps_voigt[2] / 2.0], [eps_voigt[2] / 2.0, eps_voigt[1]]];
    let sigma_voigt = c * eps_voigt;
    for i in 0..2 {
        for j in 0..2 {
            let mut s = 0.0_f64;
            for k in 0..2 {
                for l in 0..2 {
                    s += c4[i][j][k][l] * eps[k][l];
                }
            }
            assert!((s - sigma_voigt[voigt_index(i, j)]).abs() < 1e-13);
        }
    }
    for deg in [0.0, 17.0, 45.0, 90.0, 123.4, 171.0] {
        let theta = f64::to_radians(deg);
        let n = [theta.cos(), theta.sin()];
        let q = acoustic_tensor(&c, theta);
        for j in 0..2 {
            for k in 0..2 {
                let mut s = 0.0_f64;
                for i in 0..2 {
                    for l in 0..2 {
                        s += n[i] * c4[i][j][k][l] * n[l];
                    }
                }
                assert!((s - q[j][k]).abs() < 1e-13, "θ={deg} Q{j}{k}: {s} vs {}", q[j][k]);
            }
        }
        let m = [0.6, -0.8];
        let d_sigma = c * Vector3::new(m[0] * n[0], m[1] * n[1], m[0] * n[1] + m[1] * n[0]);
        let traction = [d_sigma[0] * n[0] + d_sigma[2] * n[1], d_sigma[2] * n[0] + d_sigma[1] * n[1]];
        for j in 0..2 {
            let qm = q[j][0] * m[0] + q[j][1] * m[1];
            assert!((qm - traction[j]).abs() < 1e-13);
        }
        let det = q[0][0] * q[1][1] - q[0][1] * q[1][0];
        assert!((det_q(&c, theta) - det).abs() < 1e-13);
    }
}

/// Damage d(κ) = 1 − exp(−½(κ/κp)²) (a smooth exponential law) and d′(κ).
fn damage(kappa: f64, kappa_p: f64) -> (f64, f64) {
    let g = (-0.5 * (kappa / kappa_p).powi(2)).exp();
    (1.0 - g, kappa / (kappa_p * kappa_p) * g)
}

/// Scalar-damage tangent at uniaxial stress σ_xx with the equivalent strain κ, plane stress.
fn damage_tangent(nu: f64, kappa: f64, kappa_p: f64) -> Tangent {
    let c = isotropic_tangent(Plane::Stress, E, nu);
    let eps = Vector3::new(kappa, -nu * kappa, 0.0); // uniaxial stress: ε = C⁻¹σ ∝ (1, −ν, 0)
    let sigma_bar = c * eps;
    let eps_eq = (eps.dot(&sigma_bar) / E).sqrt();
    assert!((eps_eq - kappa).abs() < 1e-15 * kappa && sigma_bar[1].abs() < 1e-12 * sigma_bar[0]);
    let (d, dd) = damage(eps_eq, kappa_p);
    c * (1.0 - d) - sigma_bar * sigma_bar.transpose() * (dd / (E * eps_eq))
}

// Source: scalar damage, derived here: σ = (1 − d(ε̃))C:ε with ε̃ = sqrt(ε:C:ε/E) gives
// dσ = (1 − d)C:dε − d′σ̄ dε̃ and dε̃ = σ̄:dε/(E ε̃), so C_t = (1 − d)C − (d′/(E ε̃))σ̄⊗σ̄ with
// σ̄ = C:ε. Under uniaxial stress σ̄ = (Eε̃, 0, 0); the uniaxial peak of (1 − d)ε̃ is d′ε̃ = 1 − d,
// which for d = 1 − exp(−½(κ/κp)²) is κ = κp. There C_t = (1 − d)(C − E e₁⊗e₁) and det Q has a
// double zero at cos²θ = 1/(1 + ν).
// Setup: plane stress, ν = 0.2 (θ = 24.09°) and ν = 0.3; κp = 1e-4; before the peak (0.9κp)
// det Q stays positive, after it (1.1κp) it is negative.
// Expected: det_min = 0 at θ = acos(sqrt(1/(1+ν))) or its mirror π − θ; the uniaxial tangent
// dσ_xx/dε_xx along the stress path, 1/(C_t⁻¹)₁₁, vanishes (the peak) — checked as (C_t⁻¹)₁₁⁻¹.
// Tolerance: det 1e-12·E² (rounding of the cancelling coefficients); angle 1e-7 rad (the zero is
// a double root of det Q, so the minimizer is the simple root of its slope, limited by rounding
// of O(E²) coefficients against a curvature of O(E²)).
#[test]
fn damage_tangent_at_uniaxial_peak() {
    let kappa_p = 1e-4;
    for nu in [0.2, 0.3] {
        let (d, dd) = damage(kappa_p, kappa_p);
        assert!((dd * kappa_p - (1.0 - d)).abs() < 1e-15, "peak condition d′ε̃ = 1 − d");
        let ct = damage_tangent(nu, kappa_p, kappa_p);
        // At the peak the uniaxial-stress modulus dσ_xx/dε_xx = C11 − C12·C21/C22 is zero.
        let uniaxial = ct[(0, 0)] - ct[(0, 1)] * ct[(1, 0)] / ct[(1, 1)];
        assert!(uniaxial.abs() < 1e-10 * E, "uniaxial modulus {uniaxial}");
        let min = det_q_minimum(&ct).unwrap();
        let expected = (1.0 / (1.0 + nu)).sqrt().acos();
        assert!(min.det_min.abs() < 1e-12 * E * E, "ν={nu}: det_min {}", min.det_min);
        assert!(angle_gap(min.theta_min, expected).min(angle_gap(min.theta_min, PI - expected)) < 1e-7, "ν={nu}: θ {} vs ±{}", min.theta_min_deg(), expected.to_degrees());
        if nu == 0.2 {
            assert!((expected.to_degrees() - 24.09).abs() < 0.005);
        }
        let before = det_q_minimum(&damage_tangent(nu, 0.9 * kappa_p, kappa_p)).unwrap();
        let after = det_q_minimum(&damage_tangent(nu, 1.1 * kappa_p, kappa_p)).unwrap();
        assert!(before.det_min > 1e-6 * E * E && after.det_min < -1e-6 * E * E, "before {} after {}", before.det_min, after.det_min);
    }
}

/// Perfect J2 plasticity in plane strain: C_ep = C − 2μ N⊗N with N = s/|s| and the in-plane
/// deviatoric stress s = R diag(1, −1, 0) Rᵀ rotated by `alpha`, built as 3D tensors
/// (λδ_ijδ_kl + μ(δ_ikδ_jl + δ_ilδ_jk) − 2μ N_ij N_kl) and restricted to in-plane components.
fn j2_tangent(plane_lame: (f64, f64), alpha: f64) -> Tangent {
    let (lambda, mu) = plane_lame;
    let (sa, ca) = alpha.sin_cos();
    let mut n = [[0.0; 3]; 3];
    // R diag(1, −1) Rᵀ = [[cos 2α, sin 2α], [sin 2α, −cos 2α]], norm √2.
    n[0][0] = (ca * ca - sa * sa) / 2f64.sqrt();
    n[1][1] = -n[0][0];
    n[0][1] = 2.0 * sa * ca / 2f64.sqrt();
    n[1][0] = n[0][1];
    let delta = |i: usize, j: usize| if i == j { 1.0 } else { 0.0 };
    let c4 =
        |i: usize, j: usize, k: usize, l: usize| lambda * delta(i, j) * delta(k, l) + mu * (delta(i, k) * delta(j, l) + delta(i, l) * delta(j, k)) - 2.0 * mu * n[i][j] * n[k][l];
    let pairs = [(0, 0), (1, 1), (0, 1)];
    Matrix3::from_fn(|r, s| c4(pairs[r].0, pairs[r].1, pairs[s].0, pairs[s].1))
}

// Source: J2 plasticity, derived here for α = 0: C_ep has C11 = C22 = C12 = λ + μ, C33 = μ, so by
// the orthotropic form det Q = μ(λ + μ)(c² − s²)² and det Q/det Q_e = cos²(2θ)(1 − μ/(λ + 2μ));
// a stress state rotated by α shifts θ by α.
// Setup: plane strain, E = 5000, ν = 0.2 and 0.3, α = 0 and 10°; C_ep from 3D tensor algebra.
// Expected: the ratio curve equals the closed form; localization_ratio = 0 at θ = α + 45° (mod 90°);
// with tolerance 0.01 the point is localized, the elastic tangent is not (ratio 1).
// Tolerance: 1e-12 on ratios (rounding of O(E²) coefficients divided by O(E²)); angle 1e-7 rad
// (double zero, see the damage test).
#[test]
fn j2_perfect_plasticity_plane_strain() {
    for nu in [0.2, 0.3] {
        let lm = lame(Plane::Strain, nu);
        let (lambda, mu) = lm;
        let ce = isotropic_tangent(Plane::Strain, E, nu);
        for alpha in [0.0, f64::to_radians(10.0)] {
            let cep = j2_tangent(lm, alpha);
            let curve = det_q_curve(&cep, 2.5).unwrap();
            let curve_e = det_q_curve(&ce, 2.5).unwrap();
            for ((deg, d), (_, de)) in curve.iter().zip(&curve_e) {
                let theta = deg.to_radians();
                let expected = (2.0 * (theta - alpha)).cos().powi(2) * (1.0 - mu / (lambda + 2.0 * mu));
                assert!((d / de - expected).abs() < 1e-12, "θ={deg}: {} vs {expected}", d / de);
            }
            let check = LocalizationCheck::new(0.01).unwrap();
            let result = check.evaluate(&cep, &ce).unwrap();
            assert!(result.ratio.ratio.abs() < 1e-12 && result.localized);
            let at = alpha + PI / 4.0;
            let gap = angle_gap(result.ratio.theta, at).min(angle_gap(result.ratio.theta, at + PI / 2.0));
            assert!(gap < 1e-7, "θ = {}", result.ratio.theta.to_degrees());
            assert!(result.minimum.det_min.abs() < 1e-12 * E * E);
            let elastic = check.evaluate(&ce, &ce).unwrap();
            assert!((elastic.ratio.ratio - 1.0).abs() < 1e-13 && !elastic.localized);
        }
    }
}

// Source: the module contract (errors name the entry and what was expected; curve covers [0°, 180°)).
// Setup: NaN / ∞ entries, bad steps, C0 that are not elliptic (the J2 tangent, det Q0 = 0 at 45°
// up to rounding; diag(1, 1, −1), det Q0 = −(c² − s²)² − c²s² ≤ −¼),
// a NaN tolerance; curves with 1° and 0.7° steps.
// Expected: the matching error variant with its message; 180 and 258 samples, none at 180°.
// Tolerance: exact (integer counts, equality of identical computations).
#[test]
fn validation_and_curve_sampling() {
    let mut c = isotropic_tangent(Plane::Strain, E, 0.2);
    c[(1, 2)] = f64::NAN;
    let err = det_q_minimum(&c).unwrap_err();
    assert!(matches!(err, BifurcationError::NonFinite { label: "C", row: 2, col: 3, .. }));
    assert!(err.to_string().contains("C[2][3]"), "{err}");
    let ce = isotropic_tangent(Plane::Strain, E, 0.2);
    let mut c0 = ce;
    c0[(0, 0)] = f64::INFINITY;
    assert!(matches!(localization_ratio(&ce, &c0), Err(BifurcationError::NonFinite { label: "C0", row: 1, col: 1, .. })));
    assert!(matches!(det_q_curve(&c, 1.0), Err(BifurcationError::NonFinite { .. })));
    for step in [0.0, -1.0, f64::NAN, 181.0, 1e-9] {
        assert!(matches!(det_q_curve(&ce, step), Err(BifurcationError::InvalidStep { .. })), "{step}");
    }
    let cep = j2_tangent(lame(Plane::Strain, 0.2), 0.0);
    let err = localization_ratio(&ce, &cep).unwrap_err();
    assert!(matches!(err, BifurcationError::InitialNotElliptic { .. }), "{err}");
    let indefinite = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0);
    let err = localization_ratio(&ce, &indefinite).unwrap_err();
    assert!(matches!(err, BifurcationError::InitialNotElliptic { det_min, .. } if det_min < -0.5), "{err}");
    assert!(matches!(LocalizationCheck::new(f64::NAN), Err(BifurcationError::InvalidTolerance { .. })));

    let curve = det_q_curve(&cep, 1.0).unwrap();
    assert_eq!(curve.len(), 180);
    assert_eq!(curve[0].0, 0.0);
    assert_eq!(curve[179].0, 179.0);
    assert_eq!(curve[33].1, det_q(&cep, f64::to_radians(33.0)));
    let curve = det_q_curve(&cep, 0.7).unwrap();
    assert_eq!(curve.len(), 258);
    assert!(curve[257].0 < 180.0);
    assert_eq!(det_q_curve(&cep, 180.0).unwrap().len(), 1);
}
