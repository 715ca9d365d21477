//! examples/fibre_rve: the reference's fibre composite (§5.4, Table 5.3, Figures 5.13–5.14) run
//! through the built binary in a temporary copy of the example: four generated 0.55
//! cross-section images (4, 8, 16, 32 fibres of radius 3.5 µm), the image pipeline on each
//! (periodic meshes), and the homogenized stiffness of the four trial RVEs against their size
//! under affine and periodic boundary conditions.
use multifrac::homogenize::isotropic_projection;
use multifrac::mesh::{Cell, Mesh};
use multifrac::voigt::{isotropic_tangent, Plane, Tangent};
use std::path::{Path, PathBuf};
use std::process::Command;

const SIZES: [&str; 4] = ["04", "08", "16", "32"];
/// Table 5.3 phases.
const E_FIBRE: f64 = 5000.0;
const E_MATRIX: f64 = 2000.0;
const NU: f64 = 0.2;

fn example_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/fibre_rve")
}

/// A fresh temporary copy of the example's TOML files (images and meshes are regenerated).
fn workdir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("multifrac-examples-fibre-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for e in std::fs::read_dir(example_dir()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
        }
    }
    dir
}

fn multifrac(dir: &Path, args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_multifrac")).current_dir(dir).args(args).output().unwrap();
    assert!(o.status.success(), "multifrac {args:?} failed:\n{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// `multifrac homogenize RVE ARGS…` → (C*, fibre fraction measured on the mesh).
fn homogenize(dir: &Path, rve: &str, args: &[&str]) -> (Tangent, f64) {
    let v: serde_json::Value = serde_json::from_str(&multifrac(dir, &[&["homogenize", rve], args].concat())).unwrap();
    let c = Tangent::from_fn(|i, j| v["C"][i][j].as_f64().unwrap());
    (c, v["volume_fractions"]["Phase2"].as_f64().unwrap())
}

/// Phase2 area over the total triangle area of a mesh file.
fn mesh_fraction(path: &Path) -> f64 {
    let m: Mesh = multifrac::io::read_inp(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).mesh;
    let area = |cells: &mut dyn Iterator<Item = usize>| -> f64 { cells.filter_map(|c| if let Cell::Tri3(t) = m.cells[c] { Some(m.signed_area(t)) } else { None }).sum() };
    area(&mut m.element_set("Phase2").unwrap().iter().copied()) / area(&mut (0..m.cells.len()))
}

/// Smallest eigenvalue of the symmetric part of `a` (≥ 0 ⇔ a is positive semidefinite).
fn min_eig(a: &Tangent) -> f64 {
    (0.5 * (a + a.transpose())).symmetric_eigenvalues().min()
}

/// 2D (transverse, plane-strain) Hashin–Shtrikman bounds on the bulk modulus k = λ + μ and the
/// shear modulus μ for a stiffer phase 2 (fraction f) in phase 1 (Hashin 1965, fibre
/// composites): k = k1 + f / (1/(k2 − k1) + (1 − f)/(k1 + μ1)), μ = μ1 + f / (1/(μ2 − μ1) +
/// (1 − f)(k1 + 2μ1)/(2μ1(k1 + μ1))); the upper bounds swap the phases.
fn hashin_shtrikman(f: f64) -> ([f64; 2], [f64; 2]) {
    let km = |e: f64| e / (2.0 * (1.0 + NU) * (1.0 - 2.0 * NU));
    let mu = |e: f64| e / (2.0 * (1.0 + NU));
    let (k1, m1, k2, m2) = (km(E_MATRIX), mu(E_MATRIX), km(E_FIBRE), mu(E_FIBRE));
    let k_hs = |ka: f64, ma: f64, kb: f64, fb: f64| ka + fb / (1.0 / (kb - ka) + (1.0 - fb) / (ka + ma));
    let m_hs = |ka: f64, ma: f64, mb: f64, fb: f64| ma + fb / (1.0 / (mb - ma) + (1.0 - fb) * (ka + 2.0 * ma) / (2.0 * ma * (ka + ma)));
    ([k_hs(k1, m1, k2, f), k_hs(k2, m2, k1, 1.0 - f)], [m_hs(k1, m1, m2, f), m_hs(k2, m2, m1, 1.0 - f)])
}

/// Source: reference §5.4 (Figure 5.13: cross-section image → geometry → FE model; Figure 5.14:
/// stiffness of four square trial RVEs of increasing size) with Table 5.3's elastic phases.
/// Setup: examples/fibre_rve, per size N ∈ {4, 8, 16, 32} fibres of radius 3.5 µm at 0.55
/// (square side 3.5·√(Nπ/0.55) = 16.7 … 47.3 µm, seed 1): `mesh gen_N.toml` (generator, writes
/// fibres_N.png at 0.1 µm/px), `mesh img_N.toml` (image pipeline on that PNG), `homogenize
/// rve_N.toml` (affine BCs, plane strain) and again with `--bc periodic` (the meshes are made
/// with `periodic = true`; the generated packing is periodic). Expected and tolerances:
/// - the committed fibres_N.png are byte-identical to the regenerated ones (the generator is
///   seeded and the PNG encoder pinned), so the example's images are reproducible;
/// - generated fibre fraction 0.55 to 1e-3: the generator meshes equal-area polygons, so the
///   meshed fraction equals the target up to the polygon margin (observed 0.5500);
/// - fraction recovered by the image pipeline within ±0.01 of the generated one (pixel quantization of a 35 px radius and the Otsu threshold, observed +0.002);
/// - image-based C11 within 1 % of the C11 of the generator's exact-geometry mesh: a fraction
///   error of 0.002 moves C11 by ≈ 0.2 % (Voigt slope), mesh differences add ≈ 0.1 %;
/// - Voigt ≥ C* ≥ Reuss in the quadratic-form sense at the measured fraction: rigorous for
///   affine BCs (the affine field is admissible; the constant-stress field is statically
///   admissible), so no tolerance beyond round-off (1e-9 relative);
/// - k and μ of the isotropic projection inside the 2D Hashin–Shtrikman bounds for N ≥ 8:
///   the bounds are for effective moduli of statistically isotropic composites, not for the
///   apparent moduli of a small window under affine BCs. The periodic packing cuts fibres at the
///   border, and the affine BC stiffens those cut fibres; with 4 fibres that lifts μ above the
///   HS upper bound (1372 vs 1359, for seeds 1–3 alike), while from 8 fibres on the apparent
///   moduli are inside (observed margins ≥ 1 % of the bound width). The 4-fibre window is still
///   checked against Voigt/Reuss, which hold for any window;
/// - periodic BCs: C_aff − C_per ⪰ 0 at every size (energy ordering: the periodic space holds
///   the affine field; 1e-9 round-off), and the periodic k, μ inside the HS bounds at every
///   size, 4 fibres included: a periodic cell is a composite in its own right, with no cut
///   fibres held by the border (observed margins ≥ 0.15 of the bound width);
/// - periodic BCs converge faster with size (Kanit et al. 2003's observation for periodic
///   media): k and μ of the four sizes within 0.6 % of each other (observed 0.27 %, 0.23 %),
///   and their spread below the affine one (1.6 %, 2.4 %);
/// - size study: C11 of every trial size within 3 % of the largest. With the Table 5.3 contrast
///   (2.5) the size effect is below the scatter between independent realizations (C11 of one
///   size varies by ≈ ±1 % with the seed, anisotropy C11 ≠ C22 up to 2 %), so the differences
///   between consecutive sizes do not shrink monotonically; 3 % is three standard deviations of
///   the difference of two realizations.
#[test]
fn fibre_rve_size_study_through_the_image_pipeline() {
    let dir = workdir();
    let mut c11 = Vec::new();
    let (mut k_moduli, mut mu_moduli) = ([Vec::new(), Vec::new()], [Vec::new(), Vec::new()]);
    for n in SIZES {
        multifrac(&dir, &["mesh", &format!("gen_{n}.toml")]);
        let png = format!("fibres_{n}.png");
        assert_eq!(std::fs::read(dir.join(&png)).unwrap(), std::fs::read(example_dir().join(&png)).unwrap(), "{png}: regenerated image differs from the committed one");
        let f_gen = mesh_fraction(&dir.join(format!("gen_{n}.inp")));
        assert!((f_gen - 0.55).abs() <= 1e-3, "{n} fibres: generated fraction {f_gen}");

        multifrac(&dir, &["mesh", &format!("img_{n}.toml")]);
        let (c, f_img) = homogenize(&dir, &format!("rve_{n}.toml"), &[]);
        let (c_per, _) = homogenize(&dir, &format!("rve_{n}.toml"), &["--bc", "periodic"]);
        assert!((f_img - f_gen).abs() <= 0.01, "{n} fibres: image pipeline fraction {f_img} vs generated {f_gen}");

        let rve_gen = std::fs::read_to_string(dir.join(format!("rve_{n}.toml"))).unwrap().replace(&format!("img_{n}.inp"), &format!("gen_{n}.inp"));
        std::fs::write(dir.join(format!("rve_gen_{n}.toml")), rve_gen).unwrap();
        let (c_gen, _) = homogenize(&dir, &format!("rve_gen_{n}.toml"), &[]);
        assert!((c[(0, 0)] / c_gen[(0, 0)] - 1.0).abs() < 0.01, "{n} fibres: C11 image {} vs exact geometry {}", c[(0, 0)], c_gen[(0, 0)]);

        let (cf, cm) = (isotropic_tangent(Plane::Strain, E_FIBRE, NU), isotropic_tangent(Plane::Strain, E_MATRIX, NU));
        let voigt = cf * f_img + cm * (1.0 - f_img);
        let reuss = (cf.try_inverse().unwrap() * f_img + cm.try_inverse().unwrap() * (1.0 - f_img)).try_inverse().unwrap();
        let scale = c.norm();
        assert!(min_eig(&(voigt - c)) >= -1e-9 * scale, "{n} fibres: C* above Voigt: {c} vs {voigt}");
        assert!(min_eig(&(c - reuss)) >= -1e-9 * scale, "{n} fibres: C* below Reuss: {c} vs {reuss}");

        assert!(min_eig(&(c - c_per)) >= -1e-9 * scale, "{n} fibres: periodic C* {c_per} not below affine {c}");
        let moduli = |c: &Tangent| {
            let (iso, _, _) = isotropic_projection(c, Plane::Strain);
            (iso[(0, 0)] - iso[(2, 2)], iso[(2, 2)])
        };
        let ((k, mu), (k_per, mu_per)) = (moduli(&c), moduli(&c_per));
        let (kb, mb) = hashin_shtrikman(f_img);
        assert!(k_per > kb[0] && k_per < kb[1], "{n} fibres, periodic: k = {k_per} outside HS [{}, {}]", kb[0], kb[1]);
        assert!(mu_per > mb[0] && mu_per < mb[1], "{n} fibres, periodic: mu = {mu_per} outside HS [{}, {}]", mb[0], mb[1]);
        k_moduli[0].push(k);
        k_moduli[1].push(k_per);
        mu_moduli[0].push(mu);
        mu_moduli[1].push(mu_per);
        if n != "04" {
            assert!(k > kb[0] && k < kb[1], "{n} fibres: k = {k} outside HS [{}, {}]", kb[0], kb[1]);
            assert!(mu > mb[0] && mu < mb[1], "{n} fibres: mu = {mu} outside HS [{}, {}]", mb[0], mb[1]);
        }
        eprintln!(
            "{n} fibres: f_gen {f_gen:.4} f_img {f_img:.4}  C11 {:.1} (exact geometry {:.1}) C22 {:.1} C33 {:.1}  Voigt/Reuss C11 [{:.1}, {:.1}]  k {k:.1} in HS [{:.1}, {:.1}]  mu {mu:.1} in HS [{:.1}, {:.1}]  periodic C11 {:.1} C22 {:.1} C33 {:.1} k {k_per:.1} mu {mu_per:.1}",
            c[(0, 0)],
            c_gen[(0, 0)],
            c[(1, 1)],
            c[(2, 2)],
            reuss[(0, 0)],
            voigt[(0, 0)],
            kb[0],
            kb[1],
            mb[0],
            mb[1],
            c_per[(0, 0)],
            c_per[(1, 1)],
            c_per[(2, 2)]
        );
        c11.push(c[(0, 0)]);
    }
    let last = *c11.last().unwrap();
    for (n, c) in SIZES.iter().zip(&c11) {
        assert!((c / last - 1.0).abs() < 0.03, "{n} fibres: C11 {c} differs from the largest RVE's {last} by more than 3 %");
    }
    eprintln!("C11 vs size: {c11:?}; consecutive differences {:?}", c11.windows(2).map(|w| w[1] - w[0]).collect::<Vec<_>>());
    let spread = |v: &[f64]| (v.iter().copied().fold(f64::MIN, f64::max) - v.iter().copied().fold(f64::MAX, f64::min)) / v[v.len() - 1];
    for (name, [aff, per]) in [("k", &k_moduli), ("mu", &mu_moduli)] {
        let (sa, sp) = (spread(aff), spread(per));
        eprintln!("{name} vs size: affine {aff:?} (spread {sa:.4}), periodic {per:?} (spread {sp:.4})");
        assert!(sp < 0.006 && sp < sa, "{name}: periodic spread {sp:.4} over the sizes (affine {sa:.4})");
    }
}
