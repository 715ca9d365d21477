//! Segmentation of real photographs (issue 18), with particle counts and sizes measured by
//! hand, not by this program.
//!
//! Images (examples/images/, byte-for-byte copies of scikit-image 0.26.0's bundled sample data,
//! `skimage/data/`; see examples/images/README.md):
//! - `coins.png`, 384 × 303 px: "Greek coins from Pompeii", downloaded by scikit-image from the
//!   Brooklyn Museum Collection; "No known copyright restrictions" (skimage.data.coins docs).
//!   Uneven lighting (the top-left background is about 115, the bottom-right about 30 gray
//!   levels) and dark relief inside the coins.
//! - `cell.png`, 550 × 660 px: a quantitative phase image of a cell in saline (qpformat),
//!   "CC0, dedicated to the public domain" (skimage.data.cell docs); a banded background.
//!
//! Hand measurements: the coins were counted on the image (four rows of six, 24); each row lies
//! in a band of image rows (y in px, down): [0, 88), [88, 160), [160, 230), [230, 303). Six
//! coins were measured on the gray-level profiles of the row and the column through their
//! middle, each edge at the level half-way between the local background and the coin's rim,
//! interpolated between pixel centres; area ≈ π/4 · D_x · D_y (coins are round to ±5 %):
//!
//! | coin (x, y) px | D_x px | D_y px | area px² |
//! |---|---|---|---|
//! | (44, 56), top-left, bright background | 44.2 | 40.1 | 1392 |
//! | (155, 51) | 47.1 | 44.4 | 1642 |
//! | (335, 44) | 59.7 | 56.4 | 2642 |
//! | (205, 124) | 40.3 | 39.4 | 1249 |
//! | (347, 187), the largest | 63.9 | 61.5 | 3089 |
//! | (114, 266) | 43.3 | 41.9 | 1424 |
//!
//! The cell: one particle, D_x = 130.3 px (x 363.9–494.2 on row 375), D_y = 125.3 px (y
//! 311.2–436.4 on column 429), edges half-way between the dark halo (≈ 20) and the rim plateau
//! (≈ 165); area ≈ π/4 · 130.3 · 125.3 = 12 820 px². Taking the edge half-way to the far
//! background (≈ 100) instead gives a 4 % smaller area: the edge of a blurred phase image is
//! that uncertain.
//!
//! Tolerance: each area within 15 % of the hand value (the acceptance criterion; the
//! hand values themselves carry about ±5 %).
use multifrac_pre::segment::*;
use std::path::PathBuf;

fn image(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/images").join(name)
}

/// Coins in pixel units: 1 px = 1 length unit, so areas are in px².
fn coins_cfg() -> SegmentConfig {
    SegmentConfig::new(384.0, 303.0)
}

const HAND_COINS: [(f64, f64, f64); 6] =
    [(44.0, 56.0, 1392.0), (155.0, 51.0, 1642.0), (335.0, 44.0, 2642.0), (205.0, 124.0, 1249.0), (347.0, 187.0, 3089.0), (114.0, 266.0, 1424.0)];
const ROW_BANDS: [(f64, f64); 4] = [(0.0, 88.0), (88.0, 160.0), (160.0, 230.0), (230.0, 303.0)];

/// Every coin found, none invented, sizes within 15 %: 24 particles, six in each row band, no
/// particle flagged, and the six hand-measured coins each matched (nearest centroid within
/// 8 px of the hand-read centre) with its area within 15 %.
fn check_coins(seg: &Segmentation, what: &str) {
    assert_eq!(seg.particles_found, 24, "{what}: particles");
    let ys: Vec<f64> = seg.particles.iter().map(|p| seg.to_pixels(p.centroid)[1]).collect();
    for (lo, hi) in ROW_BANDS {
        assert_eq!(ys.iter().filter(|&&y| y >= lo && y < hi).count(), 6, "{what}: coins with y in [{lo}, {hi})");
    }
    assert!(seg.flagged().is_empty(), "{what}: flagged {:?}", seg.flagged().iter().map(|&k| (k + 1, &seg.particles[k].flags)).collect::<Vec<_>>());
    for (cx, cy, area) in HAND_COINS {
        let p = seg
            .particles
            .iter()
            .min_by(|a, b| {
                let (pa, pb) = (seg.to_pixels(a.centroid), seg.to_pixels(b.centroid));
                (pa[0] - cx).hypot(pa[1] - cy).total_cmp(&(pb[0] - cx).hypot(pb[1] - cy))
            })
            .unwrap();
        let c = seg.to_pixels(p.centroid);
        assert!((c[0] - cx).hypot(c[1] - cy) < 8.0, "{what}: coin ({cx}, {cy}) not found (nearest at {c:?})");
        let err = (p.area - area) / area;
        assert!(err.abs() < 0.15, "{what}: coin ({cx}, {cy}) area {:.0} vs hand {area} ({:+.1} %)", p.area, 100.0 * err);
    }
}

/// Source: issue 18 (done-when on a photograph of separated light particles under uneven
/// lighting). Setup: coins.png, background_radius_px = 64 (the documented rule: about the
/// largest particle diameter, here 64 px) and 35, 50, 100, 120 (the documented range, about
/// half to twice that diameter), otherwise defaults. Expected: see [`check_coins`].
#[test]
fn coins_with_background_correction() {
    for r in [35.0, 50.0, 64.0, 100.0, 120.0] {
        let mut cfg = coins_cfg();
        cfg.background_radius_px = Some(r);
        let seg = segment_file(&image("coins.png"), &cfg).unwrap();
        check_coins(&seg, &format!("background_radius_px = {r}"));
    }
}

/// Source: issue 18 (done-when: the default settings). Setup: coins.png, every default: the
/// plain Otsu pass has a border region, so the background is corrected automatically.
/// Expected: the correction was automatic, and see [`check_coins`].
#[test]
fn coins_with_default_settings() {
    let seg = segment_file(&image("coins.png"), &coins_cfg()).unwrap();
    assert!(matches!(seg.auto_choice, Some(AutoChoice::Background { .. })), "no automatic background correction: {:?}", seg.auto_choice);
    check_coins(&seg, "defaults");
}

/// Source: issue 18 (local threshold as the alternative). Setup: coins.png, threshold =
/// adaptive with the default window (101 px, wider than every coin) and offset 0.05.
/// Expected: see [`check_coins`].
#[test]
fn coins_with_adaptive_threshold() {
    let mut cfg = coins_cfg();
    cfg.threshold = Threshold::Adaptive { window_px: ADAPTIVE_WINDOW_PX, offset: ADAPTIVE_OFFSET };
    let seg = segment_file(&image("coins.png"), &cfg).unwrap();
    check_coins(&seg, "adaptive");
}

/// Source: issue 18 (the report of the failing case: Otsu's global threshold, ≈ 0.42, takes
/// the bright top-left background for particle). Setup: coins.png, Otsu alone
/// (auto_background off). Expected: the doubt is reported — a particle flagged as a border region and large (the
/// background merged with coins; its region is several times the median coin), i.e. the
/// segmentation does not silently claim success.
#[test]
fn coins_with_plain_otsu_report_the_bright_corner() {
    let seg = segment_file(&image("coins.png"), &SegmentConfig { auto_background: false, ..coins_cfg() }).unwrap();
    assert!((seg.threshold - 0.42).abs() < 0.01, "Otsu threshold {}", seg.threshold);
    let bad: Vec<&ParticleInfo> = seg.particles.iter().filter(|p| p.flags.contains(&Flag::BorderRegion) && p.flags.contains(&Flag::Large)).collect();
    assert!(!bad.is_empty(), "no large border region flagged: {:?}", seg.particles.iter().map(|p| &p.flags).collect::<Vec<_>>());
    // It lies at the top-left (the bright corner), above the first row of coin centres.
    let c = seg.to_pixels(bad[0].centroid);
    assert!(c[0] < 192.0 && c[1] < 60.0, "flagged region at {c:?}");
}

/// Source: issue 18 (a second real image: a micrograph with a banded background). Setup:
/// cell.png in pixel units, defaults; then with background_radius_px = 150 (above the cell's
/// 130 px diameter). Expected: one particle, not touching the border, no flag, area within
/// 15 % of the hand value 12 820 px², centroid within 5 px of the hand centre (429, 374).
#[test]
fn cell_micrograph() {
    for bg in [None, Some(150.0)] {
        let mut cfg = SegmentConfig::new(550.0, 660.0);
        cfg.background_radius_px = bg;
        let seg = segment_file(&image("cell.png"), &cfg).unwrap();
        assert_eq!(seg.particles_found, 1, "background {bg:?}");
        let p = &seg.particles[0];
        assert!(!p.touches_border && p.flags.is_empty(), "background {bg:?}: {p:?}");
        let err = (p.area - 12_820.0) / 12_820.0;
        assert!(err.abs() < 0.15, "background {bg:?}: area {:.0} ({:+.1} %)", p.area, 100.0 * err);
        let c = seg.to_pixels(p.centroid);
        assert!((c[0] - 429.0).hypot(c[1] - 374.0) < 5.0, "centroid {c:?}");
    }
}

/// Source: issue 18 (the default settings on other uneven lighting than the photograph's own).
/// Setup: coins.png with a lighting change added here (gray g in 0–255, x, y in px, w × h the
/// image): (a) brighter towards the bottom-right, g + 45 (x/w + y/h); (b) a vignette,
/// g (1 − 0.275 ρ²) with ρ² = ((x − w/2)/(w/2))² + ((y − h/2)/(h/2))²; (c) a side light,
/// 0.8 g + 110 (x/w)², steep at the right edge. The coins are those of the photograph, so the
/// hand count and sizes still hold (a multiplicative or additive change of the levels does not
/// move the edges, which sit half-way between the local levels). Every default (the automatic
/// choice between plain Otsu, background correction and the adaptive threshold). Expected:
/// see [`check_coins`].
#[test]
fn coins_under_other_lighting_with_default_settings() {
    let img = image::open(image("coins.png")).unwrap().to_luma8();
    let (w, h) = (img.width() as f64, img.height() as f64);
    let relit = |f: &dyn Fn(f64, f64, f64) -> f64| {
        image::GrayImage::from_fn(img.width(), img.height(), |i, j| {
            let g = img.get_pixel(i, j).0[0] as f64;
            image::Luma([f(g, i as f64, j as f64).round().clamp(0.0, 255.0) as u8])
        })
    };
    type Light = Box<dyn Fn(f64, f64, f64) -> f64>;
    let cases: [(&str, Light); 3] = [
        ("bottom-right", Box::new(move |g, x, y| g + 45.0 * (x / w + y / h))),
        ("vignette", Box::new(move |g, x, y| g * (1.0 - 0.275 * (((x - w / 2.0) / (w / 2.0)).powi(2) + ((y - h / 2.0) / (h / 2.0)).powi(2))))),
        ("side light", Box::new(move |g, x, _| 0.8 * g + 110.0 * (x / w).powi(2))),
    ];
    for (name, f) in cases {
        let seg = segment_image(&relit(&*f), &coins_cfg(), name).unwrap();
        check_coins(&seg, name);
    }
}
