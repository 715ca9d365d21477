//! Image pipeline on synthetic images with known particles, rendered here independently of
//! the library (8 × 8 supersampled coverage, so edge pixels carry the covered fraction).
use image::{GrayImage, Luma};
use multifrac_pre::geometry::{centroid, signed_area};
use multifrac_pre::segment::*;
use multifrac_pre::PreError;

/// Ellipse (cx, cy, a, b, angle) in pixel units; y down.
type E = (f64, f64, f64, f64, f64);

fn render(w: u32, h: u32, shapes: &[E]) -> GrayImage {
    let inside = |x: f64, y: f64| {
        shapes.iter().any(|&(cx, cy, a, b, t)| {
            let (s, c) = f64::sin_cos(t);
            let (dx, dy) = (x - cx, y - cy);
            let (u, v) = ((dx * c + dy * s) / a, (-dx * s + dy * c) / b);
            u * u + v * v <= 1.0
        })
    };
    GrayImage::from_fn(w, h, |i, j| {
        let mut n = 0;
        for a in 0..8 {
            for b in 0..8 {
                n += inside(i as f64 + (a as f64 + 0.5) / 8.0, j as f64 + (b as f64 + 0.5) / 8.0) as u32;
            }
        }
        Luma([(40.0 + 160.0 * n as f64 / 64.0).round() as u8])
    })
}

fn known() -> Vec<E> {
    vec![
        (60.0, 60.0, 25.0, 25.0, 0.0),
        (170.0, 70.0, 18.0, 18.0, 0.0),
        (300.0, 90.0, 30.0, 30.0, 0.0),
        (420.0, 80.0, 22.0, 22.0, 0.0),
        (90.0, 200.0, 35.0, 17.0, 0.3),
        (250.0, 230.0, 40.0, 20.0, -0.8),
        (400.0, 240.0, 28.0, 28.0, 0.0),
        (120.0, 380.0, 20.0, 20.0, 0.0),
        (260.0, 400.0, 26.0, 13.0, 1.2),
        (420.0, 400.0, 32.0, 32.0, 0.0),
    ]
}

fn specks() -> Vec<E> {
    vec![(200.0, 150.0, 2.0, 2.0, 0.0), (330.0, 330.0, 2.5, 2.5, 0.0), (30.0, 470.0, 1.5, 1.5, 0.0)]
}

/// Source: issue 4. Setup: 512 × 512 image, 10 particles (7 discs r = 18–32 px, 3 ellipses
/// of aspect 2), 3 specks (area ≤ 20 px) removed by min area 50 px, Otsu threshold, default
/// convexing 0.2, RVE 2 × 2. Expected: 10 particles; total area fraction within 1 % of the
/// exact πab sum (sub-pixel marching squares on coverage images is exact to O(1 px²) per
/// particle); each particle's area within 2 % and centroid within 2 % of its equivalent
/// radius (the tolerances the issue asks for; the dominant error is the boundary
/// discretization after simplification at 0.5 px, area restored).
#[test]
fn recovers_known_particles() {
    let (w, h) = (512u32, 512u32);
    let mut shapes = known();
    shapes.extend(specks());
    let img = render(w, h, &shapes);
    let mut cfg = SegmentConfig::new(2.0, 2.0);
    cfg.min_area = MinArea::Pixels(50.0);
    let seg = segment_image(&img, &cfg, "synthetic").unwrap();
    assert_eq!(seg.particles_found, 10);
    assert_eq!(seg.specks_removed, 3);
    let s = 2.0 / 512.0;
    let exact: f64 = known().iter().map(|e| std::f64::consts::PI * e.2 * e.3 * s * s).sum::<f64>() / 4.0;
    let found: f64 = seg.geometry.particles.iter().map(|p| signed_area(p).abs()).sum::<f64>() / 4.0;
    assert!((found - exact).abs() < 0.01 * exact, "fraction {found} vs {exact}");
    for e in known() {
        let (cx, cy) = (e.0 * s, 2.0 - e.1 * s);
        let area = std::f64::consts::PI * e.2 * e.3 * s * s;
        let req = (area / std::f64::consts::PI).sqrt();
        let p = seg
            .geometry
            .particles
            .iter()
            .min_by(|a, b| {
                let (ca, cb) = (centroid(a), centroid(b));
                ((ca[0] - cx).hypot(ca[1] - cy)).total_cmp(&(cb[0] - cx).hypot(cb[1] - cy))
            })
            .unwrap();
        let c = centroid(p);
        assert!((c[0] - cx).hypot(c[1] - cy) < 0.02 * req, "centroid {c:?} vs ({cx}, {cy})");
        let a = signed_area(p).abs();
        assert!((a - area).abs() < 0.02 * area, "area {a} vs {area}");
    }
}

/// Source: issue 4 ("particles cut by the RVE border are clipped to it"). Setup: a disc of
/// r = 40 px centred on the left border of a 200 × 200 image. Expected: one polygon inside
/// the RVE with area half the disc's (±2 %) and an edge on x = 0.
#[test]
fn border_particles_are_clipped() {
    let img = render(200, 200, &[(0.0, 100.0, 40.0, 40.0, 0.0)]);
    let seg = segment_image(&img, &SegmentConfig::new(1.0, 1.0), "border").unwrap();
    assert_eq!(seg.particles_found, 1);
    let p = &seg.geometry.particles[0];
    assert!(p.iter().all(|q| q[0] >= 0.0 && q[0] <= 1.0 && q[1] >= 0.0 && q[1] <= 1.0));
    let half = 0.5 * std::f64::consts::PI * (40.0f64 / 200.0).powi(2);
    assert!((signed_area(p).abs() - half).abs() < 0.02 * half, "area {} vs {half}", signed_area(p));
    assert!(p.iter().filter(|q| q[0] == 0.0).count() >= 2);
}

/// Source: convexing definition (0 = convex hull). Setup: an L-shaped particle (two
/// overlapping rectangles) segmented with c = 0 and c = 1. Expected: c = 0 gives the hull
/// area (the L plus the triangle closing its notch, ±2 %), c = 1 the L area (±2 %).
#[test]
fn convexing_factor_spans_hull_to_tight() {
    let l = GrayImage::from_fn(200, 200, |i, j| {
        let inside = (40..160).contains(&i) && (40..80).contains(&j) || (40..80).contains(&i) && (40..160).contains(&j);
        Luma([if inside { 220 } else { 30 }])
    });
    let mut cfg = SegmentConfig::new(200.0, 200.0);
    cfg.convexing = 0.0;
    let hull = signed_area(&segment_image(&l, &cfg, "L").unwrap().geometry.particles[0]).abs();
    cfg.convexing = 1.0;
    let tight = signed_area(&segment_image(&l, &cfg, "L").unwrap().geometry.particles[0]).abs();
    // Binary image, threshold mid-way: the contour passes half-way between pixel centres,
    // i.e. on the pixel edges: the L spans [40, 160] with arms 40 wide.
    let (big, arm) = (120.0f64, 40.0f64);
    let l_area = 2.0 * big * arm - arm * arm;
    let hull_area = l_area + 0.5 * (big - arm) * (big - arm);
    assert!((tight - l_area).abs() < 0.02 * l_area, "tight {tight} vs {l_area}");
    assert!((hull - hull_area).abs() < 0.02 * hull_area, "hull {hull} vs {hull_area}");
}

/// Source: issue 4 (a no-particle image gives a clear error). Setup: uniform image, then an
/// image whose only particles are specks below the size limit. Expected: NoParticles naming
/// the source, both times.
#[test]
fn no_particles_is_an_error() {
    let blank = GrayImage::from_pixel(64, 64, Luma([90]));
    let e = segment_image(&blank, &SegmentConfig::new(1.0, 1.0), "blank.png").unwrap_err();
    assert!(matches!(e, PreError::NoParticles { .. }) && e.to_string().contains("blank.png"), "{e}");
    let sp = render(128, 128, &[(40.0, 40.0, 2.0, 2.0, 0.0)]);
    let mut cfg = SegmentConfig::new(1.0, 1.0);
    cfg.min_area = MinArea::Pixels(50.0);
    assert!(matches!(segment_image(&sp, &cfg, "specks").unwrap_err(), PreError::NoParticles { .. }));
}

/// Source: gap option. Setup: two discs 4 px apart (r = 30 px) in a 200 px = 1.0 image,
/// Separate with gap 0.05 (10 px) and Merge with the same gap. Expected: Separate keeps two
/// particles ≥ 0.05 apart; Merge yields one.
#[test]
fn touching_particles_separated_or_merged() {
    let img = render(200, 200, &[(64.0, 100.0, 30.0, 30.0, 0.0), (128.0, 100.0, 30.0, 30.0, 0.0)]);
    let mut cfg = SegmentConfig::new(1.0, 1.0);
    cfg.min_gap = Some(0.05);
    let s = segment_image(&img, &cfg, "pair").unwrap();
    assert_eq!(s.particles_found, 2);
    let d = multifrac_pre::geometry::polygon_distance(&s.geometry.particles[0], &s.geometry.particles[1]);
    assert!(d >= 0.05 - 1e-9, "distance {d}");
    cfg.touching = Touching::Merge;
    assert_eq!(segment_image(&img, &cfg, "pair").unwrap().particles_found, 1);
}
