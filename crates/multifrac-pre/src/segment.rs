//! Case I: microstructure image → particle polygons. Grayscale, particles lighter than the
//! matrix (or inverted), optional background (illumination) correction, threshold (Otsu,
//! adaptive or fixed), hole filling, optional opening/closing, split of touching particles at
//! their necks (watershed of the distance transform), 8-connected components, speck removal,
//! sub-pixel boundary by marching squares on the threshold score, "convexing", area-preserving
//! vertex reduction, pixel → physical scaling, clipping at the RVE border, a minimum gap
//! between particles (by shrinking or merging; by default tied to the mesh), and per-particle
//! statistics with flags for doubtful particles ([`ParticleInfo`], [`Flag`]).
use crate::error::{check, check_integer, check_positive, Param, PreError, Range, Scope};
use crate::geometry::{bbox, centroid, clip_to_rect, convex_hull, make_ccw, point_segment_distance, polygon_distance, signed_area, simplify, Point, Rect};
use crate::mesher::Geometry;
use image::GrayImage;
use std::collections::HashMap;

/// Smallest particle kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MinArea {
    Pixels(f64),
    /// In physical units (area of the scaled RVE).
    Physical(f64),
}

/// What to do with particles closer than the gap after convexing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Touching {
    /// Split pixel regions of touching particles at their necks ([`crate::imaging::split_touching`]),
    /// then shrink particles closer than the gap about their centroids until they are the gap
    /// apart.
    Separate,
    /// Replace each group closer than the gap by its joint convex hull (no split).
    Merge,
}

/// How the particle/matrix threshold is found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Threshold {
    /// Otsu's global threshold of the (background-corrected) image: right for even lighting,
    /// or after `background_radius_px` has removed the uneven part.
    Otsu,
    /// Local: a pixel is particle when it is brighter than the mean of the square window of
    /// side `window_px` around it by more than `offset` (gray levels in [0, 1]): right for
    /// lighting that varies on the scale of the particles, when particles are smaller than the
    /// window (the interior of a particle larger than the window is recovered by hole filling
    /// only if its rim is found).
    Adaptive { window_px: f64, offset: f64 },
    /// A fixed gray level in [0, 1] (of the background-corrected image when corrected).
    Fixed(f64),
}

/// Default adaptive window (pixels) and offset.
pub const ADAPTIVE_WINDOW_PX: f64 = 101.0;
pub const ADAPTIVE_OFFSET: f64 = 0.05;

/// Segmentation parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentConfig {
    /// Physical RVE size the image covers.
    pub width: f64,
    pub height: f64,
    pub threshold: Threshold,
    /// Particles darker than the matrix.
    pub invert: bool,
    /// Background correction: subtract the large-scale background ([`crate::imaging::background`],
    /// a gray opening of this half-width, smoothed) before thresholding. `None` = off (see
    /// `auto_background`). Take about the largest particle's diameter (half to twice it gave
    /// the same 24 coins on the coins photograph): a much smaller radius eats into the
    /// particles, a much larger one follows the lighting less closely.
    pub background_radius_px: Option<f64>,
    /// With threshold Otsu and no `background_radius_px`: also segment with the background
    /// corrected at [`auto_background_radius`] r and with the adaptive threshold (window
    /// 2 r / 1.2 + 1, twice the largest particle), and keep a candidate that is better: fewer
    /// flagged particles, or as many flagged and more particles including every plain one.
    /// Skipped when the lighting is even ([`lighting_variation`] < [`EVEN_LIGHTING`]).
    /// Default on.
    pub auto_background: bool,
    pub min_area: MinArea,
    /// Regions smaller than this fraction of the median region area are dropped too (specks of
    /// background that a correction or a local threshold leaves; default 0.1, i.e. particles
    /// under about a third of the median diameter; 0 keeps them, flagged `small`), except solid
    /// ones (solidity ≥ [`LOW_SOLIDITY`]) cut by the image border: clipped particles.
    pub min_area_rel: f64,
    /// Fill holes inside particles (default on): a particle's dark relief is not matrix.
    pub fill_holes: bool,
    /// Binary closing (bridges cracks and gaps in a textured particle's rim, before the holes
    /// are filled; default 1) and opening (removes specks and thin bridges, after; default 0)
    /// radius in pixels, 0 = none.
    pub open_radius_px: u32,
    pub close_radius_px: u32,
    /// 0 = convex hull, 1 = tightest boundary; a pocket of the traced boundary is kept when
    /// deeper than `(1 − c)·D_eq` (D_eq the equivalent diameter). Default 0.2.
    pub convexing: f64,
    /// Douglas–Peucker tolerance in pixels (area restored afterwards). Default 0.5.
    pub simplify_tol_px: f64,
    pub touching: Touching,
    /// Smallest distance between particles (physical); `None` = [`default_gap`], tied to the
    /// boundary segment length of the mesh.
    pub min_gap: Option<f64>,
}

impl SegmentConfig {
    pub fn new(width: f64, height: f64) -> Self {
        SegmentConfig {
            width,
            height,
            threshold: Threshold::Otsu,
            invert: false,
            background_radius_px: None,
            auto_background: true,
            min_area: MinArea::Pixels(20.0),
            min_area_rel: DEFAULT_MIN_AREA_REL,
            fill_holes: true,
            open_radius_px: 0,
            close_radius_px: 1,
            convexing: 0.2,
            simplify_tol_px: 0.5,
            touching: Touching::Separate,
            min_gap: None,
        }
    }

    pub fn validate(&self) -> Result<(), PreError> {
        let p = |name| Param::new(Scope::Image, name);
        check_positive(p("width"), self.width)?;
        check_positive(p("height"), self.height)?;
        match self.threshold {
            Threshold::Fixed(t) => check(p("threshold"), t, Range::closed(0.0, 1.0))?,
            Threshold::Adaptive { window_px, offset } => {
                check(p("adaptive_window_px"), window_px, Range::closed(3.0, 100_000.0))?;
                check(p("adaptive_offset"), offset, Range::closed(-1.0, 1.0))?;
            }
            Threshold::Otsu => {}
        }
        if let Some(r) = self.background_radius_px {
            check(p("background_radius_px"), r, Range::closed(1.0, 10_000.0))?;
        }
        match self.min_area {
            MinArea::Pixels(a) => check(p("min_area_px"), a, Range::at_least(0.0))?,
            MinArea::Physical(a) => check(p("min_area"), a, Range::at_least(0.0))?,
        }
        for (key, r) in [("open_radius_px", self.open_radius_px), ("close_radius_px", self.close_radius_px)] {
            check_integer(p(key), r.into(), 0, Some(MAX_MORPHOLOGY_RADIUS_PX.into()))?;
        }
        check(p("min_area_rel"), self.min_area_rel, Range::closed(0.0, 1.0))?;
        check(p("convexing"), self.convexing, Range::closed(0.0, 1.0))?;
        check(p("simplify_tol_px"), self.simplify_tol_px, Range::closed(0.0, 100.0))?;
        if let Some(gap) = self.min_gap {
            check(p("min_gap"), gap, Range::at_least(0.0))?;
        }
        Ok(())
    }
}

/// Particles covering more than this fraction of the image leave no matrix to mesh: an error.
pub const MAX_COVERED_FRACTION: f64 = 0.99;

/// Default [`SegmentConfig::min_area_rel`].
pub const DEFAULT_MIN_AREA_REL: f64 = 0.1;

/// Largest opening/closing radius (imageproc's binary morphology takes a `u8`).
pub const MAX_MORPHOLOGY_RADIUS_PX: u32 = 255;

/// Why a particle is doubtful.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flag {
    /// Area more than [`LARGE_FACTOR`] × the median (merged particles, or background taken as
    /// particle).
    Large,
    /// Solidity (area / convex-hull area of the traced region) below [`LOW_SOLIDITY`]: touching
    /// particles joined, or a ragged region of matrix.
    LowSolidity,
    /// Touches the image border and is larger than [`BORDER_REGION_FACTOR`] × the median: a
    /// region filling a border stretch, e.g. brighter background at an image edge.
    BorderRegion,
    /// Area below [`SMALL_FACTOR`] × the median: a speck kept because `min_area_rel` is set
    /// below its default.
    Small,
    /// The final polygon has less than [`SHRUNK_FRACTION`] of its region's area: shrunk to keep
    /// the gap to a neighbour it overlapped, or cut by convexing/conditioning.
    Shrunk,
}

impl Flag {
    pub fn name(self) -> &'static str {
        match self {
            Flag::Large => "large",
            Flag::LowSolidity => "low_solidity",
            Flag::BorderRegion => "border_region",
            Flag::Small => "small",
            Flag::Shrunk => "shrunk",
        }
    }
}

/// Flag thresholds (sizes relative to the median region area of the image; the size flags only
/// with ≥ 3 particles).
pub const LARGE_FACTOR: f64 = 4.0;
pub const BORDER_REGION_FACTOR: f64 = 2.0;
pub const SMALL_FACTOR: f64 = 0.1;
pub const LOW_SOLIDITY: f64 = 0.85;
pub const SHRUNK_FRACTION: f64 = 0.8;

/// One particle as segmented (physical units unless `_px`).
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleInfo {
    /// Centroid of the final polygon.
    pub centroid: Point,
    /// Area of the final polygon (after convexing, simplification, clipping and the gap).
    pub area: f64,
    /// Pixels of its region (holes filled).
    pub area_px: usize,
    /// Area of its traced (sub-pixel) region before convexing, the gap and clipping; the size
    /// flags compare this with the median.
    pub region_area: f64,
    /// Equivalent diameter `sqrt(4 area / π)`.
    pub d_eq: f64,
    /// Area of the traced (sub-pixel) region over the area of its convex hull.
    pub solidity: f64,
    pub touches_border: bool,
    pub flags: Vec<Flag>,
}

/// Result of the segmentation.
#[derive(Debug, Clone, PartialEq)]
pub struct Segmentation {
    /// Global threshold used (Otsu's or the given one; for adaptive: the mean offset over the image).
    pub threshold: f64,
    /// Particles kept, specks removed (below `min_area`) and small regions removed (below
    /// `min_area_rel` × the median).
    pub particles_found: usize,
    pub specks_removed: usize,
    pub small_removed: usize,
    /// Hole pixels filled and watershed-line pixels cut between split particles.
    pub holes_filled_px: usize,
    pub split_line_px: usize,
    /// The gap enforced between particles (given or default).
    pub gap: f64,
    /// Background correction radius used (given, or chosen by `auto_background`).
    pub background_radius_px: Option<f64>,
    /// What `auto_background` chose instead of plain Otsu, if anything.
    pub auto_choice: Option<AutoChoice>,
    /// Particle polygons in physical coordinates (y up), counter-clockwise, clipped.
    pub geometry: Geometry,
    /// One entry per polygon of `geometry.particles`, same order (particle k is `k + 1` in reports).
    pub particles: Vec<ParticleInfo>,
    /// Physical size of one pixel `[sx, sy]`.
    pub pixel_size: [f64; 2],
    pub image_size: [u32; 2],
}

impl Segmentation {
    /// Physical → pixel coordinates (for drawing over the image).
    pub fn to_pixels(&self, p: Point) -> Point {
        [p[0] / self.pixel_size[0], self.image_size[1] as f64 - p[1] / self.pixel_size[1]]
    }

    /// Median particle area (final polygons).
    pub fn median_area(&self) -> f64 {
        median(self.particles.iter().map(|p| p.area).collect())
    }

    /// Median region area (what the size flags compare with).
    pub fn median_region_area(&self) -> f64 {
        median(self.particles.iter().map(|p| p.region_area).collect())
    }

    /// Indices of the flagged particles.
    pub fn flagged(&self) -> Vec<usize> {
        (0..self.particles.len()).filter(|&k| !self.particles[k].flags.is_empty()).collect()
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Otsu's threshold (maximal between-class variance) of a 256-bin histogram, in [0, 1].
pub fn otsu_threshold(gray: &[f64]) -> f64 {
    let mut hist = [0usize; 256];
    for &g in gray {
        hist[(g * 255.0).round().clamp(0.0, 255.0) as usize] += 1;
    }
    let total = gray.len() as f64;
    let sum_all: f64 = hist.iter().enumerate().map(|(i, &h)| i as f64 * h as f64).sum();
    // Between-class variance per split; a plateau of equal maxima (e.g. a two-level image)
    // is resolved to its middle, which puts the boundary half-way between the levels.
    let (mut w0, mut sum0) = (0.0, 0.0);
    let mut var = [0.0f64; 256];
    for (t, &h) in hist.iter().enumerate() {
        w0 += h as f64;
        sum0 += t as f64 * h as f64;
        let w1 = total - w0;
        if w0 > 0.0 && w1 > 0.0 {
            let (m0, m1) = (sum0 / w0, (sum_all - sum0) / w1);
            var[t] = w0 * w1 * (m0 - m1).powi(2);
        }
    }
    let best = var.iter().copied().fold(0.0, f64::max);
    if best <= 0.0 {
        // One gray level only: no particles.
        return 1.0;
    }
    let near = |v: f64| v >= best * (1.0 - 1e-12);
    let first = var.iter().position(|&v| near(v)).unwrap_or(0);
    let last = first + var[first..].iter().take_while(|&&v| near(v)).count() - 1;
    // Pixels ≤ bin t are matrix: place the threshold half a bin above.
    ((first + last) as f64 / 2.0 + 0.5) / 255.0
}

/// Reads an image file (PNG, TIFF, JPEG) and segments it.
pub fn segment_file(path: &std::path::Path, cfg: &SegmentConfig) -> Result<Segmentation, PreError> {
    segment_file_for_mesh(path, cfg, DEFAULT_GAP_SEGMENTS, f64::INFINITY)
}

/// [`segment_file`] with the mesher's `min_boundary_segments` and `max_size` (for the default gap).
pub fn segment_file_for_mesh(path: &std::path::Path, cfg: &SegmentConfig, min_segments: usize, max_size: f64) -> Result<Segmentation, PreError> {
    let img = image::open(path).map_err(|e| PreError::Image { path: path.display().to_string(), message: e.to_string() })?;
    segment_image_for_mesh(&img.to_luma8(), cfg, &path.display().to_string(), min_segments, max_size)
}

/// Segments a grayscale image; `source_name` appears in errors.
pub fn segment_image(img: &GrayImage, cfg: &SegmentConfig, source_name: &str) -> Result<Segmentation, PreError> {
    segment_image_for_mesh(img, cfg, source_name, DEFAULT_GAP_SEGMENTS, f64::INFINITY)
}

/// Boundary segments per particle assumed for the default gap when no mesh is given (the
/// mesher's default `min_boundary_segments`).
pub const DEFAULT_GAP_SEGMENTS: usize = 24;

/// Fraction of the smallest boundary segment length that the default gap is.
pub const DEFAULT_GAP_FRACTION: f64 = 0.25;

/// Default gap between particles: a quarter of the shortest boundary segment the mesher will
/// use (`min(max_size, perimeter / min_segments)` over the particles), so that touching and
/// nearly touching particles mesh with triangles at most 4 × smaller than the boundary's.
pub fn default_gap(polys: &[Vec<Point>], min_segments: usize, max_size: f64) -> f64 {
    let h = polys.iter().map(|p| max_size.min(crate::geometry::perimeter(p) / min_segments.max(1) as f64)).fold(f64::INFINITY, f64::min);
    if h.is_finite() {
        DEFAULT_GAP_FRACTION * h
    } else {
        0.0
    }
}

/// The per-pixel score `s` (particle where `s > 0`) of the chosen threshold on the gray levels
/// (after inversion and background correction) and the global level it reports.
fn score(gray: &[f64], w: usize, h: usize, cfg: &SegmentConfig) -> (Vec<f64>, f64) {
    let corrected: Vec<f64> = match cfg.background_radius_px {
        Some(r) => {
            let bg = crate::imaging::background(gray, w, h, r);
            gray.iter().zip(&bg).map(|(g, b)| (g - b).clamp(0.0, 1.0)).collect()
        }
        None => gray.to_vec(),
    };
    match cfg.threshold {
        Threshold::Otsu => {
            let t = otsu_threshold(&corrected);
            (corrected.iter().map(|g| g - t).collect(), t)
        }
        Threshold::Fixed(t) => (corrected.iter().map(|g| g - t).collect(), t),
        Threshold::Adaptive { window_px, offset } => {
            let r = ((window_px - 1.0) / 2.0).round().max(1.0) as usize;
            let m = crate::imaging::local_mean(&corrected, w, h, r);
            let mean_t = m.iter().sum::<f64>() / m.len() as f64 + offset;
            (corrected.iter().zip(&m).map(|(g, m)| g - m - offset).collect(), mean_t)
        }
    }
}

/// Radius (pixels) of the automatic background correction after a plain segmentation `s`:
/// 1.2 × the largest equivalent diameter among the particles that show no uneven lighting
/// (not border regions, not large with low solidity: the background opening must not eat into
/// any particle; half to twice the diameter works, see the README), or a sixth of the smaller
/// image side when there is no such particle.
pub fn auto_background_radius(s: &Segmentation) -> f64 {
    let px = (s.pixel_size[0] * s.pixel_size[1]).sqrt();
    let plain = |p: &&ParticleInfo| !(p.flags.contains(&Flag::BorderRegion) || p.flags.contains(&Flag::Large) && p.flags.contains(&Flag::LowSolidity));
    let d = s.particles.iter().filter(plain).map(|p| (4.0 * p.region_area / std::f64::consts::PI).sqrt() / px).fold(0.0, f64::max);
    let r = if d > 0.0 { 1.2 * d } else { s.image_size[0].min(s.image_size[1]) as f64 / 6.0 };
    r.clamp(1.0, 10_000.0).round()
}

/// Segments with the default gap computed for a mesh of `min_segments` boundary segments
/// per particle and largest element `max_size` (with the automatic background correction of
/// [`SegmentConfig::auto_background`]).
pub fn segment_image_for_mesh(img: &GrayImage, cfg: &SegmentConfig, source_name: &str, min_segments: usize, max_size: f64) -> Result<Segmentation, PreError> {
    let first = segment_once(img, cfg, source_name, min_segments, max_size);
    let auto = cfg.auto_background && cfg.background_radius_px.is_none() && cfg.threshold == Threshold::Otsu;
    let mut best = match first {
        Ok(s) if auto => s,
        other => return other,
    };
    let plain = best.clone();
    let r = auto_background_radius(&plain);
    if lighting_variation(img, cfg.invert, plain.threshold, r) < EVEN_LIGHTING {
        return Ok(plain);
    }
    let candidates = [
        (SegmentConfig { background_radius_px: Some(r), ..cfg.clone() }, AutoChoice::Background { radius_px: r }),
        (
            SegmentConfig { threshold: Threshold::Adaptive { window_px: 2.0 * r / 1.2 + 1.0, offset: ADAPTIVE_OFFSET }, ..cfg.clone() },
            AutoChoice::Adaptive { window_px: 2.0 * r / 1.2 + 1.0 },
        ),
    ];
    for (c, choice) in candidates {
        if let Ok(mut s) = segment_once(img, &c, source_name, min_segments, max_size) {
            if better_segmentation(&best, &s) {
                s.auto_choice = Some(choice);
                best = s;
            }
        }
    }
    Ok(best)
}

/// Below this [`lighting_variation`] the lighting counts as even and plain Otsu is kept
/// without trying the alternatives (they correct lighting; this saves two segmentations).
pub const EVEN_LIGHTING: f64 = 0.1;

/// How uneven the lighting is: the spread (95th − 5th percentile) of the background estimate
/// at radius `r` over the particle/matrix contrast at threshold `t` (mean gray above minus
/// below). 0 for a flat background; 0.5 on the coins photograph, 0.35 on the cell micrograph.
pub fn lighting_variation(img: &GrayImage, invert: bool, t: f64, r: f64) -> f64 {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let gray: Vec<f64> = img.pixels().map(|p| if invert { 1.0 - p.0[0] as f64 / 255.0 } else { p.0[0] as f64 / 255.0 }).collect();
    let (mut hi, mut lo, mut nh, mut nl) = (0.0, 0.0, 0usize, 0usize);
    for &g in &gray {
        if g > t {
            hi += g;
            nh += 1;
        } else {
            lo += g;
            nl += 1;
        }
    }
    if nh == 0 || nl == 0 {
        return 0.0;
    }
    let contrast = hi / nh as f64 - lo / nl as f64;
    let mut bg = crate::imaging::background(&gray, w, h, r);
    bg.sort_by(f64::total_cmp);
    let q = |f: f64| bg[((bg.len() - 1) as f64 * f).round() as usize];
    if contrast > 0.0 {
        (q(0.95) - q(0.05)) / contrast
    } else {
        0.0
    }
}

/// What the automatic choice of [`SegmentConfig::auto_background`] took instead of plain Otsu.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AutoChoice {
    /// Otsu after background correction at this radius.
    Background { radius_px: f64 },
    /// The adaptive threshold with this window (offset [`ADAPTIVE_OFFSET`]).
    Adaptive { window_px: f64 },
}

/// Whether candidate `c` replaces segmentation `b`: fewer flagged particles, or as many and
/// more particles including every one of `b` (each centroid of `b` inside a particle of `c`: dim
/// particles a global threshold lost).
fn better_segmentation(b: &Segmentation, c: &Segmentation) -> bool {
    let (fb, fc) = (b.flagged().len(), c.flagged().len());
    if fc < fb {
        return true;
    }
    fc == fb && c.particles_found > b.particles_found && b.particles.iter().all(|q| c.geometry.particles.iter().any(|poly| crate::geometry::contains(poly, q.centroid)))
}

fn segment_once(img: &GrayImage, cfg: &SegmentConfig, source_name: &str, min_segments: usize, max_size: f64) -> Result<Segmentation, PreError> {
    cfg.validate()?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w < 2 || h < 2 {
        return Err(PreError::Image { path: source_name.into(), message: format!("image is {w}×{h} pixels; need at least 2×2") });
    }
    let gray: Vec<f64> = img
        .pixels()
        .map(|p| {
            let g = p.0[0] as f64 / 255.0;
            if cfg.invert {
                1.0 - g
            } else {
                g
            }
        })
        .collect();
    let (mut f, t) = score(&gray, w, h, cfg);
    let mut mask: Vec<bool> = f.iter().map(|&s| s > 0.0).collect();
    // Close (bridge the cracks of a textured particle's rim), fill holes, then open (specks
    // and thin bridges go).
    crate::imaging::open_close(&mut mask, w, h, cfg.close_radius_px as u8, false);
    let holes = if cfg.fill_holes { crate::imaging::fill_holes(&mut mask, w, h) } else { 0 };
    crate::imaging::open_close(&mut mask, w, h, cfg.open_radius_px as u8, true);
    let lines = if cfg.touching == Touching::Separate { crate::imaging::split_touching(&mut mask, w, h) } else { 0 };
    // The score follows the mask: pixels the mask turned to particle get the mirrored score
    // (so the sub-pixel boundary stays half-way to a matrix neighbour), and vice versa.
    let tiny = 1e-6;
    for (s, &m) in f.iter_mut().zip(&mask) {
        if m && *s <= 0.0 {
            *s = -*s + tiny;
        } else if !m && *s > 0.0 {
            *s = -*s;
        }
    }
    let (sx, sy) = (cfg.width / w as f64, cfg.height / h as f64);
    let min_px = match cfg.min_area {
        MinArea::Pixels(a) => a,
        MinArea::Physical(a) => a / (sx * sy),
    };
    let (labels, areas) = components(&mask, w, h);
    let rect = Rect::new(cfg.width, cfg.height);
    let mut parts: Vec<Part> = Vec::new();
    let mut specks = 0;
    for (c, comp) in areas.iter().enumerate() {
        if (comp.area as f64) < min_px {
            specks += 1;
            continue;
        }
        let Some(contour) = trace(&f, &labels, w, h, c as u32 + 1, comp.bbox) else { continue };
        let traced = signed_area(&contour).abs();
        let hull = signed_area(&convex_hull(&contour)).abs();
        let shaped = convexify(&contour, cfg.convexing);
        let a0 = signed_area(&shaped).abs();
        let mut reduced = simplify(&shaped, cfg.simplify_tol_px);
        rescale_to_area(&mut reduced, a0);
        // Pixel (column, row) → physical (x right, y up).
        let mut phys: Vec<Point> = reduced.iter().map(|p| [p[0] * sx, cfg.height - p[1] * sy]).collect();
        make_ccw(&mut phys);
        let clipped = snap_to_border(clip_to_rect(&phys, &rect), &rect, [sx, sy]);
        let b = comp.bbox;
        let touches = b[0] == 0 || b[1] == 0 || b[2] == w - 1 || b[3] == h - 1;
        if clipped.len() >= 3 {
            parts.push(Part { poly: clipped, area_px: comp.area, traced: traced * sx * sy, hull: hull * sx * sy, touches });
        }
    }
    let med = median(parts.iter().map(|p| p.traced).collect());
    let before = parts.len();
    // A small region cut by the image border is kept when it is solid (a particle clipped by
    // the RVE border: its periodic image may be whole on the other side); a ragged one there is
    // background left over by the correction.
    parts.retain(|p| p.traced >= cfg.min_area_rel * med || p.touches && p.hull > 0.0 && p.traced / p.hull >= LOW_SOLIDITY);
    let small = before - parts.len();
    if parts.is_empty() {
        return Err(PreError::NoParticles { source_name: source_name.into(), threshold: t, min_area_px: min_px });
    }
    let polys: Vec<Vec<Point>> = parts.iter().map(|p| p.poly.clone()).collect();
    let gap = cfg.min_gap.unwrap_or_else(|| default_gap(&polys, min_segments, max_size));
    let parts = match cfg.touching {
        Touching::Separate => separate(parts, gap, &rect),
        Touching::Merge => merge(parts, gap, &rect),
    };
    if parts.is_empty() {
        return Err(PreError::NoParticles { source_name: source_name.into(), threshold: t, min_area_px: min_px });
    }
    let covered: f64 = parts.iter().map(|p| signed_area(&p.poly).abs()).sum();
    if covered >= MAX_COVERED_FRACTION * rect.area() {
        return Err(PreError::Image {
            path: source_name.into(),
            message: format!(
                "the particles cover {:.1} % of the image, leaving no matrix (threshold {t:.3}): are the particles darker than the matrix (invert = true), or is the threshold too low?",
                100.0 * covered / rect.area()
            ),
        });
    }
    let particles = describe(&parts);
    Ok(Segmentation {
        threshold: t,
        particles_found: parts.len(),
        specks_removed: specks,
        small_removed: small,
        holes_filled_px: holes,
        split_line_px: lines,
        gap,
        background_radius_px: cfg.background_radius_px,
        auto_choice: None,
        geometry: Geometry { rect, particles: parts.into_iter().map(|p| p.poly).collect() },
        particles,
        pixel_size: [sx, sy],
        image_size: [w as u32, h as u32],
    })
}

/// A particle on its way: polygon (physical), region pixels, traced and hull area (physical)
/// of its region(s), border contact.
struct Part {
    poly: Vec<Point>,
    area_px: usize,
    traced: f64,
    hull: f64,
    touches: bool,
}

/// Statistics and flags of the final particles (size flags on the region areas, which the gap
/// and convexing have not changed).
fn describe(parts: &[Part]) -> Vec<ParticleInfo> {
    let med = median(parts.iter().map(|p| p.traced).collect());
    let enough = parts.len() >= 3;
    parts
        .iter()
        .map(|p| {
            let a = signed_area(&p.poly).abs();
            let solidity = if p.hull > 0.0 { (p.traced / p.hull).min(1.0) } else { 1.0 };
            let mut flags = Vec::new();
            if enough && p.traced > LARGE_FACTOR * med {
                flags.push(Flag::Large);
            }
            if solidity < LOW_SOLIDITY {
                flags.push(Flag::LowSolidity);
            }
            if enough && p.touches && p.traced > BORDER_REGION_FACTOR * med {
                flags.push(Flag::BorderRegion);
            }
            if enough && p.traced < SMALL_FACTOR * med {
                flags.push(Flag::Small);
            }
            if a < SHRUNK_FRACTION * p.traced {
                flags.push(Flag::Shrunk);
            }
            ParticleInfo {
                centroid: centroid(&p.poly),
                area: a,
                area_px: p.area_px,
                region_area: p.traced,
                d_eq: (4.0 * a / std::f64::consts::PI).sqrt(),
                solidity,
                touches_border: p.touches,
                flags,
            }
        })
        .collect()
}

/// A connected component: pixel count and bounding box `[x0, y0, x1, y1]` (inclusive).
struct Component {
    area: usize,
    bbox: [usize; 4],
}

/// 8-connected components of the mask: labels (0 = matrix, k = component k).
fn components(mask: &[bool], w: usize, h: usize) -> (Vec<u32>, Vec<Component>) {
    let mut lab = vec![0u32; w * h];
    let mut areas = Vec::new();
    let mut stack = Vec::new();
    for s in 0..w * h {
        if !mask[s] || lab[s] != 0 {
            continue;
        }
        let id = areas.len() as u32 + 1;
        let mut n = 0;
        let mut bb = [usize::MAX, usize::MAX, 0, 0];
        lab[s] = id;
        stack.push(s);
        while let Some(p) = stack.pop() {
            n += 1;
            let (x, y) = ((p % w) as i64, (p / w) as i64);
            bb = [bb[0].min(x as usize), bb[1].min(y as usize), bb[2].max(x as usize), bb[3].max(y as usize)];
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let q = ny as usize * w + nx as usize;
                    if lab[q] == 0 && mask[q] {
                        lab[q] = id;
                        stack.push(q);
                    }
                }
            }
        }
        areas.push(Component { area: n, bbox: bb });
    }
    (lab, areas)
}

/// Outer boundary of component `id` by marching squares on the score field `f` at level 0
/// (pixels of other components count as matrix with the mirrored score −|f|, so a boundary
/// between two particles' pixels lies half-way), in pixel coordinates where pixel (i, j)
/// covers [i, i+1] × [j, j+1] and its sample sits at its centre.
fn trace(f_px: &[f64], lab: &[u32], w: usize, h: usize, id: u32, bbox: [usize; 4]) -> Option<Vec<Point>> {
    let t = 0.0;
    let [x0, y0, x1, y1] = bbox;
    // Sample grid with a one-sample matrix frame: sample (i, j) ↔ pixel (x0 − 1 + i, y0 − 1 + j).
    let (gw, gh) = (x1 - x0 + 3, y1 - y0 + 3);
    // Outside the image: a particle pixel on the border is mirrored about t, so the contour
    // passes exactly along the image border (then clipped to the RVE, a no-op up to rounding).
    let edge_value = |x: i64, y: i64| -> f64 {
        let p = y.clamp(0, h as i64 - 1) as usize * w + x.clamp(0, w as i64 - 1) as usize;
        if lab[p] == id {
            2.0 * t - f_px[p]
        } else {
            -f_px[p].abs()
        }
    };
    let val = |i: usize, j: usize| -> f64 {
        let (x, y) = (x0 as i64 - 1 + i as i64, y0 as i64 - 1 + j as i64);
        if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
            return edge_value(x, y);
        }
        let p = y as usize * w + x as usize;
        if lab[p] == id {
            f_px[p]
        } else {
            -f_px[p].abs()
        }
    };
    let f: Vec<f64> = (0..gh).flat_map(|j| (0..gw).map(move |i| (i, j))).map(|(i, j)| val(i, j) - t).collect();
    let at = |i: usize, j: usize| f[j * gw + i];
    let inside = |i: usize, j: usize| at(i, j) > 0.0;
    // Edge ids: horizontal edge (i,j)-(i+1,j) = 2(j gw + i), vertical (i,j)-(i,j+1) = +1.
    let hid = |i: usize, j: usize| 2 * (j * gw + i);
    let vid = |i: usize, j: usize| 2 * (j * gw + i) + 1;
    let pos = |e: usize| -> Point {
        let (k, vert) = (e / 2, e % 2 == 1);
        let (i, j) = (k % gw, k / gw);
        let (a, b) = if vert { (at(i, j), at(i, j + 1)) } else { (at(i, j), at(i + 1, j)) };
        let s = (a / (a - b)).clamp(0.0, 1.0);
        let (px, py) = (x0 as f64 - 1.0 + i as f64 + 0.5, y0 as f64 - 1.0 + j as f64 + 0.5);
        if vert {
            [px, py + s]
        } else {
            [px + s, py]
        }
    };
    // Directed segments with the inside on the left in (x right, y down) sample space.
    let mut next: HashMap<usize, usize> = HashMap::new();
    for j in 0..gh - 1 {
        for i in 0..gw - 1 {
            let (a, b, c, d) = (inside(i, j), inside(i + 1, j), inside(i + 1, j + 1), inside(i, j + 1));
            let (top, right, bottom, left) = (hid(i, j), vid(i + 1, j), hid(i, j + 1), vid(i, j));
            let case = (a as u8) | (b as u8) << 1 | (c as u8) << 2 | (d as u8) << 3;
            let centre_in = (at(i, j) + at(i + 1, j) + at(i + 1, j + 1) + at(i, j + 1)) > 0.0;
            let segs: &[(usize, usize)] = match case {
                0 | 15 => &[],
                1 => &[(left, top)],
                2 => &[(top, right)],
                3 => &[(left, right)],
                4 => &[(right, bottom)],
                5 => {
                    if centre_in {
                        &[(left, bottom), (right, top)]
                    } else {
                        &[(left, top), (right, bottom)]
                    }
                }
                6 => &[(top, bottom)],
                7 => &[(left, bottom)],
                8 => &[(bottom, left)],
                9 => &[(bottom, top)],
                10 => {
                    if centre_in {
                        &[(top, left), (bottom, right)]
                    } else {
                        &[(top, right), (bottom, left)]
                    }
                }
                11 => &[(bottom, right)],
                12 => &[(right, left)],
                13 => &[(right, top)],
                _ => &[(top, left)],
            };
            for &(s, e) in segs {
                next.insert(s, e);
            }
        }
    }
    // Link into loops; keep the one of largest area (the outer boundary; holes are filled).
    let mut best: Option<Vec<Point>> = None;
    let mut keys: Vec<usize> = next.keys().copied().collect();
    keys.sort_unstable();
    let mut seen = std::collections::HashSet::new();
    for k in keys {
        if seen.contains(&k) {
            continue;
        }
        let mut lp = Vec::new();
        let mut e = k;
        while seen.insert(e) {
            lp.push(pos(e));
            match next.get(&e) {
                Some(&n) => e = n,
                None => break,
            }
        }
        lp.dedup_by(|a, b| (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
        if lp.len() >= 3 && best.as_ref().is_none_or(|b| signed_area(b).abs() < signed_area(&lp).abs()) {
            best = Some(lp);
        }
    }
    best
}

/// Puts vertices within one pixel of the RVE border onto it, so a particle grazing the
/// border gets a flat contact instead of a sliver gap (which would force tiny, flat
/// triangles); repeated vertices are dropped.
fn snap_to_border(mut poly: Vec<Point>, r: &Rect, px: [f64; 2]) -> Vec<Point> {
    for p in poly.iter_mut() {
        for (axis, lo, hi) in [(0, r.x0, r.x1), (1, r.y0, r.y1)] {
            if p[axis] - lo < px[axis] {
                p[axis] = lo;
            } else if hi - p[axis] < px[axis] {
                p[axis] = hi;
            }
        }
    }
    // A boundary leaving the border at a shallow angle is an input angle no mesher can
    // fix: snap such neighbours (within 3 px) onto the border until the angle is ≥ 30°.
    let tan30 = (30f64).to_radians().tan();
    let n = poly.len();
    for _pass in 0..n {
        let mut changed = false;
        for k in 0..n {
            for nb in [(k + 1) % n, (k + n - 1) % n] {
                let (b, v) = (poly[k], poly[nb]);
                for (axis, line) in [(1, r.y0), (1, r.y1), (0, r.x0), (0, r.x1)] {
                    let other = 1 - axis;
                    let (off, along) = ((v[axis] - line).abs(), (v[other] - b[other]).abs());
                    if b[axis] == line && off > 0.0 && off <= 3.0 * px[axis] && off < tan30 * along {
                        poly[nb][axis] = line;
                        changed = true;
                    }
                }
            }
        }
        if !changed {
            break;
        }
    }
    poly.dedup();
    while poly.len() > 1 && poly[0] == poly[poly.len() - 1] {
        poly.pop();
    }
    // Drop the middle of three consecutive vertices on one border line.
    let on_line = |a: Point, b: Point, c: Point| (a[0] == b[0] && b[0] == c[0]) || (a[1] == b[1] && b[1] == c[1]);
    let mut k = 0;
    while poly.len() > 3 && k < poly.len() {
        let n = poly.len();
        let (a, b, c) = (poly[(k + n - 1) % n], poly[k], poly[(k + 1) % n]);
        let border = |p: Point| p[0] == r.x0 || p[0] == r.x1 || p[1] == r.y0 || p[1] == r.y1;
        if border(a) && border(b) && border(c) && on_line(a, b, c) {
            poly.remove(k);
        } else {
            k += 1;
        }
    }
    if poly.len() < 3 || signed_area(&poly).abs() <= 0.0 {
        return Vec::new();
    }
    poly
}

/// Fills the pockets of `poly` (chains between consecutive convex-hull vertices) that are
/// shallower than `(1 − c)·D_eq`; `c = 0` gives the convex hull.
pub fn convexify(poly: &[Point], c: f64) -> Vec<Point> {
    let hull = convex_hull(poly);
    if c <= 0.0 || hull.len() < 3 {
        return hull;
    }
    let deq = 2.0 * (signed_area(poly).abs() / std::f64::consts::PI).sqrt();
    let limit = (1.0 - c) * deq;
    let mut p = poly.to_vec();
    make_ccw(&mut p);
    let n = p.len();
    let on_hull: Vec<usize> = (0..n).filter(|&i| hull.contains(&p[i])).collect();
    if on_hull.len() < 3 {
        return hull;
    }
    let mut out = Vec::with_capacity(n);
    for k in 0..on_hull.len() {
        let (i, j) = (on_hull[k], on_hull[(k + 1) % on_hull.len()]);
        let len = (j + n - i) % n;
        let (a, b) = (p[i], p[j]);
        let depth = (1..len).map(|m| point_segment_distance(p[(i + m) % n], a, b)).fold(0.0, f64::max);
        out.push(a);
        if depth > limit {
            out.extend((1..len).map(|m| p[(i + m) % n]));
        }
    }
    out
}

/// Scales the polygon about its centroid to the given area (keeps simplification from
/// shrinking convex particles).
fn rescale_to_area(poly: &mut [Point], area: f64) {
    let a = signed_area(poly).abs();
    if a <= 0.0 {
        return;
    }
    let c = centroid(poly);
    let f = (area / a).sqrt();
    for p in poly.iter_mut() {
        *p = [c[0] + f * (p[0] - c[0]), c[1] + f * (p[1] - c[1])];
    }
}

fn scaled(poly: &[Point], f: f64) -> Vec<Point> {
    let c = centroid(poly);
    poly.iter().map(|p| [c[0] + f * (p[0] - c[0]), c[1] + f * (p[1] - c[1])]).collect()
}

/// Shrinks pairs closer than `gap` about their centroids (bisection on a common factor).
fn separate(mut parts: Vec<Part>, gap: f64, rect: &Rect) -> Vec<Part> {
    let n = parts.len();
    let boxes: Vec<[f64; 4]> = parts.iter().map(|p| bbox(&p.poly)).collect();
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (boxes[i], boxes[j]);
            let apart = a[0] - b[2] > gap || b[0] - a[2] > gap || a[1] - b[3] > gap || b[1] - a[3] > gap;
            if apart || polygon_distance(&parts[i].poly, &parts[j].poly) >= gap && (gap > 0.0 || !overlap(&parts[i].poly, &parts[j].poly)) {
                continue;
            }
            let (mut lo, mut hi) = (0.0f64, 1.0f64);
            for _ in 0..40 {
                let m = 0.5 * (lo + hi);
                let (a, b) = (scaled(&parts[i].poly, m), scaled(&parts[j].poly, m));
                if polygon_distance(&a, &b) > gap.max(1e-12 * rect.width()) {
                    lo = m
                } else {
                    hi = m
                }
            }
            parts[i].poly = clip_to_rect(&scaled(&parts[i].poly, lo), rect);
            parts[j].poly = clip_to_rect(&scaled(&parts[j].poly, lo), rect);
        }
    }
    parts.retain(|p| p.poly.len() >= 3);
    parts
}

fn overlap(a: &[Point], b: &[Point]) -> bool {
    polygon_distance(a, b) == 0.0
}

/// Replaces groups of particles closer than `gap` by their joint convex hull, until none is.
/// The merged particle's solidity is the sum of its regions' traced areas over the hull.
fn merge(mut parts: Vec<Part>, gap: f64, rect: &Rect) -> Vec<Part> {
    loop {
        let n = parts.len();
        let mut pair = None;
        'o: for i in 0..n {
            for j in i + 1..n {
                let d = polygon_distance(&parts[i].poly, &parts[j].poly);
                if d < gap || d == 0.0 {
                    pair = Some((i, j));
                    break 'o;
                }
            }
        }
        let Some((i, j)) = pair else { return parts };
        let b = parts.swap_remove(j);
        let a = &mut parts[i];
        let mut pts = std::mem::take(&mut a.poly);
        pts.extend(b.poly);
        a.poly = clip_to_rect(&convex_hull(&pts), rect);
        a.area_px += b.area_px;
        a.traced += b.traced;
        a.hull = signed_area(&a.poly).abs();
        a.touches |= b.touches;
    }
}
