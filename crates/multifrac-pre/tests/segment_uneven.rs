//! Segmentation of synthetic micrographs as they come (issue 18): uneven illumination, dark
//! relief inside the particles, touching particles. The images are rendered here, independently
//! of the library, with 8 × 8 supersampled coverage, so the true particles are known exactly.
use image::{GrayImage, Luma};
use multifrac_pre::geometry::{centroid, polygon_distance, signed_area};
use multifrac_pre::mesher::{mesh_geometry, Geometry, MeshConfig};
use multifrac_pre::pipeline::{run, PrepConfig, Source};
use multifrac_pre::segment::*;
use multifrac_pre::PreError;
use std::f64::consts::PI;

/// Ellipse (cx, cy, a, b, angle) in pixel units; y down.
type E = (f64, f64, f64, f64, f64);

fn inside(e: &E, x: f64, y: f64, scale: f64) -> bool {
    let &(cx, cy, a, b, t) = e;
    let (s, c) = f64::sin_cos(t);
    let (dx, dy) = (x - cx, y - cy);
    let (u, v) = ((dx * c + dy * s) / (a * scale), (-dx * s + dy * c) / (b * scale));
    u * u + v * v <= 1.0
}

/// Gray level = background + 70 × particle coverage − 60 × relief coverage, with the
/// background falling linearly from 150 at the top-left corner to 40 at the bottom-right, and
/// a relief (a checker of dark spots, sin(x/2.5)·sin(y/2.5) > 0.3) inside 0.7 of each
/// particle's size. Top-left matrix (150) is brighter than bottom-right particles (110).
fn render_uneven(w: u32, h: u32, shapes: &[E], relief: bool) -> GrayImage {
    GrayImage::from_fn(w, h, |i, j| {
        let (mut cover, mut dark) = (0u32, 0u32);
        for a in 0..8 {
            for b in 0..8 {
                let (x, y) = (i as f64 + (a as f64 + 0.5) / 8.0, j as f64 + (b as f64 + 0.5) / 8.0);
                if shapes.iter().any(|e| inside(e, x, y, 1.0)) {
                    cover += 1;
                    if relief && shapes.iter().any(|e| inside(e, x, y, 0.7)) && (x / 2.5).sin() * (y / 2.5).sin() > 0.3 {
                        dark += 1;
                    }
                }
            }
        }
        let bg = 40.0 + 110.0 * (1.0 - (i as f64 + j as f64) / (w + h) as f64);
        Luma([(bg + 70.0 * cover as f64 / 64.0 - 60.0 * dark as f64 / 64.0).round().clamp(0.0, 255.0) as u8])
    })
}

/// The 512² uneven image with relief of [`known`], rendered once for all tests.
fn uneven_image() -> &'static GrayImage {
    static IMG: std::sync::OnceLock<GrayImage> = std::sync::OnceLock::new();
    IMG.get_or_init(|| render_uneven(512, 512, &known(), true))
}

/// Twelve separated particles (discs r = 18–36 px, ellipses of aspect 2), none within 12 px
/// of another or of the border.
fn known() -> Vec<E> {
    vec![
        (60.0, 60.0, 30.0, 30.0, 0.0),
        (170.0, 60.0, 22.0, 22.0, 0.0),
        (290.0, 70.0, 36.0, 36.0, 0.0),
        (420.0, 70.0, 24.0, 24.0, 0.0),
        (80.0, 190.0, 36.0, 18.0, 0.4),
        (230.0, 200.0, 40.0, 20.0, -0.7),
        (380.0, 190.0, 30.0, 30.0, 0.0),
        (470.0, 300.0, 20.0, 20.0, 0.0),
        (90.0, 330.0, 26.0, 26.0, 0.0),
        (250.0, 340.0, 32.0, 16.0, 1.2),
        (120.0, 450.0, 28.0, 28.0, 0.0),
        (330.0, 440.0, 34.0, 34.0, 0.0),
    ]
}

/// Index of the segmented particle nearest each known one, and its area error.
fn match_known(seg: &Segmentation, shapes: &[E], w: f64) -> Vec<(usize, f64)> {
    let s = w / 512.0;
    shapes
        .iter()
        .map(|e| {
            let (cx, cy) = (e.0 * s, w - e.1 * s);
            let (k, p) = seg
                .geometry
                .particles
                .iter()
                .enumerate()
                .min_by(|a, b| {
                    let (ca, cb) = (centroid(a.1), centroid(b.1));
                    (ca[0] - cx).hypot(ca[1] - cy).total_cmp(&(cb[0] - cx).hypot(cb[1] - cy))
                })
                .unwrap();
            let exact = PI * e.2 * e.3 * s * s;
            (k, (signed_area(p).abs() - exact) / exact)
        })
        .collect()
}

/// Source: issue 18 (background correction). Setup: the 512² uneven image with relief above,
/// background_radius_px = 72 (twice the largest radius: the opening removes every particle from
/// the background estimate), Otsu on the corrected image. Expected: exactly the 12 particles,
/// one per known particle, each area within 3 % of πab (the corrected particle/matrix step is
/// 70 ± a few gray levels where the smoothed estimate bends near particles; the rest is the
/// O(1 px²) boundary error of issue 4's 2 % test), the relief filled (no particle split or
/// holed: hole pixels are reported), and no particle flagged.
#[test]
fn background_correction_recovers_particles_under_a_gradient() {
    let img = uneven_image();
    let mut cfg = SegmentConfig::new(1.0, 1.0);
    cfg.background_radius_px = Some(72.0);
    let seg = segment_image(img, &cfg, "uneven").unwrap();
    assert_eq!(seg.particles_found, 12);
    let m = match_known(&seg, &known(), 1.0);
    let mut ks: Vec<usize> = m.iter().map(|x| x.0).collect();
    ks.sort_unstable();
    ks.dedup();
    assert_eq!(ks.len(), 12, "two known particles matched the same segmented one");
    for (k, err) in m {
        assert!(err.abs() < 0.03, "particle {k}: area error {err:.4}");
    }
    assert!(seg.holes_filled_px > 0, "the relief should have been filled");
    assert!(seg.flagged().is_empty(), "flagged: {:?}", seg.flagged());
}

/// Source: issue 18 (Otsu's global threshold fails under uneven light and must say so).
/// Setup: the same image, Otsu alone (auto_background off). The top-left matrix (up to 150)
/// is brighter than the bottom-right particles (110), so no global threshold separates them.
/// Expected: the segmentation flags at least one particle as a border region (the bright corner
/// taken as particle) — a wrong microstructure is not silent.
#[test]
fn otsu_under_a_gradient_flags_the_bright_corner() {
    let img = uneven_image();
    let cfg = SegmentConfig { auto_background: false, ..SegmentConfig::new(1.0, 1.0) };
    let seg = segment_image(img, &cfg, "uneven").unwrap();
    let border: Vec<usize> = seg.flagged().into_iter().filter(|&k| seg.particles[k].flags.contains(&Flag::BorderRegion)).collect();
    assert!(!border.is_empty(), "no border region flagged: {:?}", seg.particles.iter().map(|p| (&p.flags, p.touches_border)).collect::<Vec<_>>());
}

/// Source: issue 18 (the default settings on uneven light). Setup: the same image, every
/// default: Otsu's pass flags a border region, so the background is corrected automatically
/// at 1.2 × the largest other particle's diameter. Expected: the correction was applied
/// automatically, the 12 particles each within 3 % of πab (as with the radius given), none
/// flagged.
#[test]
fn default_settings_correct_the_background_automatically() {
    let img = uneven_image();
    let seg = segment_image(img, &SegmentConfig::new(1.0, 1.0), "uneven").unwrap();
    assert!(seg.auto_choice.is_some(), "no automatic choice");
    assert_eq!(seg.particles_found, 12);
    for (k, err) in match_known(&seg, &known(), 1.0) {
        assert!(err.abs() < 0.03, "particle {k}: area error {err:.4}");
    }
    assert!(seg.flagged().is_empty(), "flagged: {:?}", seg.flagged());
}

/// Source: issue 18 (particles lost silently to a global threshold). Setup: the 12 particles
/// with relief, matrix rising from 30 (right edge) to 90 (left edge), particles 60 above the
/// matrix: the right-hand particles (≈ 90–100) are no brighter than the left-hand matrix, so
/// Otsu's threshold drops them without any particle looking wrong. Expected: Otsu alone finds
/// fewer than 12; the defaults (automatic correction: more particles, every plain one
/// included, no flag) find the 12, each within 3 % of πab.
#[test]
fn default_settings_recover_dim_particles() {
    let shapes = known();
    let img = GrayImage::from_fn(512, 512, |i, j| {
        let (mut cover, mut dark) = (0u32, 0u32);
        for a in 0..8 {
            for b in 0..8 {
                let (x, y) = (i as f64 + (a as f64 + 0.5) / 8.0, j as f64 + (b as f64 + 0.5) / 8.0);
                if shapes.iter().any(|e| inside(e, x, y, 1.0)) {
                    cover += 1;
                    dark += (shapes.iter().any(|e| inside(e, x, y, 0.7)) && (x / 2.5).sin() * (y / 2.5).sin() > 0.3) as u32;
                }
            }
        }
        let bg = 90.0 - 60.0 * i as f64 / 512.0;
        Luma([(bg + 60.0 * cover as f64 / 64.0 - 40.0 * dark as f64 / 64.0).round() as u8])
    });
    let plain = segment_image(&img, &SegmentConfig { auto_background: false, ..SegmentConfig::new(1.0, 1.0) }, "dim").unwrap();
    assert!(plain.particles_found < 12, "Otsu alone found all {} (the test image is too easy)", plain.particles_found);
    let seg = segment_image(&img, &SegmentConfig::new(1.0, 1.0), "dim").unwrap();
    assert!(seg.auto_choice.is_some(), "no automatic choice");
    assert_eq!(seg.particles_found, 12);
    for (k, err) in match_known(&seg, &known(), 1.0) {
        assert!(err.abs() < 0.03, "particle {k}: area error {err:.4}");
    }
    assert!(seg.flagged().is_empty(), "flagged: {:?}", seg.flagged());
}

/// Source: issue 18 (local threshold). Setup: the uneven image with relief, threshold =
/// adaptive, window 151 px (wider than the largest particle, 80 px), offset 0.05. Expected: the
/// 12 particles, each area within 5 % of πab (the local mean rises near a particle, which moves
/// the boundary inward by a fraction of a pixel more than Otsu after correction does).
#[test]
fn adaptive_threshold_recovers_particles_under_a_gradient() {
    let img = uneven_image();
    let mut cfg = SegmentConfig::new(1.0, 1.0);
    cfg.threshold = Threshold::Adaptive { window_px: 151.0, offset: 0.05 };
    let seg = segment_image(img, &cfg, "uneven").unwrap();
    assert_eq!(seg.particles_found, 12);
    for (k, err) in match_known(&seg, &known(), 1.0) {
        assert!(err.abs() < 0.05, "particle {k}: area error {err:.4}");
    }
}

/// Plain two-level image of the union of the shapes (matrix 40, particles 200).
fn render_flat(w: u32, h: u32, shapes: &[E]) -> GrayImage {
    GrayImage::from_fn(w, h, |i, j| {
        let mut n = 0u32;
        for a in 0..8 {
            for b in 0..8 {
                let (x, y) = (i as f64 + (a as f64 + 0.5) / 8.0, j as f64 + (b as f64 + 0.5) / 8.0);
                n += shapes.iter().any(|e| inside(e, x, y, 1.0)) as u32;
            }
        }
        Luma([(40.0 + 160.0 * n as f64 / 64.0).round() as u8])
    })
}

/// Area of each half of two overlapping discs of radius r at centre distance d, cut along the
/// line through the two intersection points: πr² − lens/2.
fn half_pair_area(r: f64, d: f64) -> f64 {
    let lens = 2.0 * r * r * (d / (2.0 * r)).acos() - 0.5 * d * (4.0 * r * r - d * d).sqrt();
    PI * r * r - 0.5 * lens
}

/// Source: issue 18 (separation of touching particles that never invents a particle). Setup:
/// 256² images, r = 30 px discs: (a) two overlapping at centre distance 56 px (neck half-width
/// 10.8 px < 0.5 × 30 with a margin for the pixel distance transform, which reads about half a
/// pixel long, and for the default 1-pixel closing, which fills the notches), (b) a chain of three touching at 58 px, (c) two at 30 px (neck 26 px:
/// one peanut-shaped particle), (d) an ellipse 50 × 15 px, (e) one disc. Expected: (a) 2
/// particles, each within 8 % of πr² − lens/2 = 2799 px² (bound: the one-pixel cut along the
/// 22 px neck is 0.8 %; the default gap, 0.25 × perimeter/24 ≈ 1.8 px, is opened by scaling
/// each half about its centroid, ≈ 27 px from the cut, which costs at most 2 × 0.9/27 = 6.8 %
/// of the area if the traced halves touched); merge mode gives 1; (b) 3; (c), (d),
/// (e) 1 each — a region without a neck narrower than half its inscribed radius is never split.
#[test]
fn touching_particles_are_split_at_necks_only() {
    let count = |shapes: &[E], touching: Touching| {
        let mut cfg = SegmentConfig::new(1.0, 1.0);
        cfg.touching = touching;
        segment_image(&render_flat(256, 256, shapes), &cfg, "t").unwrap()
    };
    let pair = [(100.0, 128.0, 30.0, 30.0, 0.0), (156.0, 128.0, 30.0, 30.0, 0.0)];
    let s = count(&pair, Touching::Separate);
    assert_eq!(s.particles_found, 2);
    assert!(s.split_line_px > 0);
    let px = 1.0 / 256.0;
    let expect = half_pair_area(30.0, 56.0) * px * px;
    for p in &s.geometry.particles {
        let a = signed_area(p).abs();
        assert!((a - expect).abs() < 0.08 * expect, "half area {a} vs {expect}");
    }
    assert!(polygon_distance(&s.geometry.particles[0], &s.geometry.particles[1]) >= s.gap - 1e-12);
    assert_eq!(count(&pair, Touching::Merge).particles_found, 1);
    let chain = [(60.0, 128.0, 30.0, 30.0, 0.0), (118.0, 128.0, 30.0, 30.0, 0.0), (176.0, 128.0, 30.0, 30.0, 0.0)];
    assert_eq!(count(&chain, Touching::Separate).particles_found, 3);
    let peanut = [(113.0, 128.0, 30.0, 30.0, 0.0), (143.0, 128.0, 30.0, 30.0, 0.0)];
    assert_eq!(count(&peanut, Touching::Separate).particles_found, 1);
    assert_eq!(count(&[(128.0, 128.0, 50.0, 15.0, 0.5)], Touching::Separate).particles_found, 1);
    assert_eq!(count(&[(128.0, 128.0, 40.0, 40.0, 0.0)], Touching::Separate).particles_found, 1);
}

/// Source: issue 18 ("particles that touch mesh by default"). Setup: two discs r = 30 px that
/// touch (centre distance 60 px) in a 200² image = unit RVE, written to a PNG and run through
/// the whole pipeline with default segmentation and mesh settings (max_size 0.05). Expected: the
/// mesh is made (no "0.00° angle" failure), with 2 particles ≥ the default gap apart and every
/// angle ≥ 25° (the mesher's guarantee).
#[test]
fn touching_particles_mesh_with_the_default_gap() {
    let dir = std::env::temp_dir().join(format!("multifrac-seg-touch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("touch.png");
    render_flat(200, 200, &[(70.0, 100.0, 30.0, 30.0, 0.0), (130.0, 100.0, 30.0, 30.0, 0.0)]).save(&png).unwrap();
    let cfg = PrepConfig { source: Source::Image { path: png, segment: SegmentConfig::new(1.0, 1.0) }, mesh: MeshConfig::new(0.05), cohesive: None, renumber: false };
    let out = run(&cfg).unwrap();
    let seg = out.segmentation.unwrap();
    assert_eq!(seg.particles_found, 2);
    assert!(seg.gap > 0.0);
    assert!(polygon_distance(&seg.geometry.particles[0], &seg.geometry.particles[1]) >= seg.gap - 1e-12);
    assert!(out.stats.min_angle_deg >= 25.0 - 1e-6, "min angle {}", out.stats.min_angle_deg);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Source: issue 18 ("when meshing does fail the error names the particles and the place and
/// says which key to change"). Setup: three squares in a unit RVE, the 2nd and 3rd overlapping
/// in [0.55, 0.6] × [0.4, 0.6]. Expected: ParticlesTooClose naming particles 2 and 3 (input
/// order from 1), a place inside their union's box, and a message naming `min_gap`.
#[test]
fn meshing_failure_names_the_particles() {
    let sq = |x0: f64, y0: f64, s: f64| vec![[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s]];
    let geo = Geometry { rect: multifrac_pre::geometry::Rect::new(1.0, 1.0), particles: vec![sq(0.1, 0.1, 0.2), sq(0.4, 0.4, 0.2), sq(0.55, 0.4, 0.2)] };
    let e = mesh_geometry(&geo, &MeshConfig::new(0.05)).unwrap_err();
    match &e {
        PreError::ParticlesTooClose { a, b, at, .. } => {
            assert_eq!((*a, *b), (2, 3), "{e}");
            assert!(at[0] >= 0.4 && at[0] <= 0.75 && at[1] >= 0.4 && at[1] <= 0.6, "{e}");
        }
        other => panic!("expected ParticlesTooClose, got {other}"),
    }
    assert!(e.to_string().contains("min_gap"), "{e}");
}

/// Source: house rules (bad input never panics; errors name the key and what was expected).
/// Setup: NaN background radius, a 1-pixel adaptive window, an opening radius of 300 px, a
/// NaN fixed threshold. Expected: InvalidValue naming each key.
#[test]
fn bad_segmentation_parameters_name_the_key() {
    let img = render_flat(64, 64, &[(32.0, 32.0, 10.0, 10.0, 0.0)]);
    let check = |cfg: SegmentConfig, key: &str| match segment_image(&img, &cfg, "x") {
        Err(PreError::InvalidValue { param, .. }) => assert_eq!(param.to_string(), key),
        other => panic!("{key}: expected InvalidValue, got {other:?}"),
    };
    let base = SegmentConfig::new(1.0, 1.0);
    check(SegmentConfig { background_radius_px: Some(f64::NAN), ..base.clone() }, "image.background_radius_px");
    check(SegmentConfig { threshold: Threshold::Adaptive { window_px: 1.0, offset: 0.05 }, ..base.clone() }, "image.adaptive_window_px");
    check(SegmentConfig { open_radius_px: 300, ..base.clone() }, "image.open_radius_px");
    check(SegmentConfig { threshold: Threshold::Fixed(f64::NAN), ..base.clone() }, "image.threshold");
    check(SegmentConfig { min_gap: Some(-1.0), ..base }, "image.min_gap");
}

/// Source: house rules (bad input gives a clear error, never a panic or a mesh without matrix).
/// Setup: a 64² one-pixel checkerboard (its light pixels form one 8-connected region whose
/// holes are filled: the whole image). Expected: an Image error naming the source and saying
/// there is no matrix (before, the mesh was made and its export failed on an empty Phase1).
#[test]
fn particles_filling_the_image_are_an_error() {
    let checker = GrayImage::from_fn(64, 64, |i, j| Luma([if (i + j) % 2 == 0 { 255 } else { 0 }]));
    let e = segment_image(&checker, &SegmentConfig::new(1.0, 1.0), "checker.png").unwrap_err();
    assert!(matches!(e, PreError::Image { .. }) && e.to_string().contains("checker.png") && e.to_string().contains("no matrix"), "{e}");
}

/// Source: definition of [`lighting_variation`] (spread of the background over the contrast).
/// Setup: 16 discs of r = 8 px on a 256² grid (every 64 px), 0.4 above the matrix; the matrix
/// flat at 0.2, then a ramp 0.2 → 0.6 across x; threshold 0.5 resp. 0.6 (between the levels
/// everywhere), radius 20 px. Expected: flat → 0 (1e-12); ramp → the 5–95 % spread of a ramp
/// of 0.4 (0.36, less where the opening window is clipped at the sides) over the contrast 0.4
/// (the discs are spread evenly along the ramp): in [0.75, 1.0].
#[test]
fn lighting_variation_measures_the_background_spread() {
    let discs: Vec<E> = (0..16).map(|k| (32.0 + 64.0 * (k % 4) as f64, 32.0 + 64.0 * (k / 4) as f64, 8.0, 8.0, 0.0)).collect();
    let img = |ramp: f64| {
        GrayImage::from_fn(256, 256, |i, j| {
            let (x, y) = (i as f64 + 0.5, j as f64 + 0.5);
            let p = discs.iter().any(|e| inside(e, x, y, 1.0));
            let b = 0.2 + ramp * x / 256.0;
            Luma([((b + if p { 0.4 } else { 0.0 }) * 255.0).round() as u8])
        })
    };
    let flat = lighting_variation(&img(0.0), false, 0.5, 20.0);
    assert!(flat.abs() < 1e-12, "flat: {flat}");
    let ramp = lighting_variation(&img(0.4), false, 0.6, 20.0);
    assert!((0.75..=1.0).contains(&ramp), "ramp: {ramp}");
}
