//! Random non-overlapping circles/ellipses at a target area fraction with a minimum gap.
//!
//! Random sequential addition jams near 0.5 for a finite gap, so particles are placed by a
//! *force-biased collective rearrangement*: all centres are drawn at once, the particles are
//! grown in stages to their final size, and after each stage every overlapping pair (or pair
//! closer than the gap) is pushed apart along its centre line until no conflict remains. The
//! separation test uses the support function of each ellipse along the centre line, which is a
//! sufficient condition for the gap (the two projections on that line are `gap` apart), exact for
//! circles and conservative for ellipses. The walk is deterministic for a given seed.
//!
//! The packing is *periodic*: distances are taken between nearest periodic images, so the RVE
//! border is not a wall and the layout is statistically uniform up to the border (hard walls
//! order the particles into layers along them). Particles may cross the border; the mesher and
//! the renderer use their periodic images clipped to the RVE, so the area fraction inside the
//! RVE is exactly the target. A particle either keeps `border_gap` from the border lines or
//! crosses them at ≥ [`BORDER_CROSSING_MIN_DEG`], so clipped pieces meet the border cleanly
//! (best effort: where this band traps a particle the stage finishes without it, and the
//! mesher flattens the shallow contact, see `mesher::condition_particles`).
use crate::error::{check, check_integer, check_positive, invalid, BadValue, Param, PreError, Range, Scope};
use crate::geometry::{Point, Rect};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// One elliptical particle (a circle when `a == b`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    pub center: Point,
    /// Semi-axis along the orientation direction.
    pub a: f64,
    /// Semi-axis across it.
    pub b: f64,
    /// Orientation of the `a` axis (radians, counter-clockwise from x).
    pub angle: f64,
}

impl Particle {
    /// A circle.
    pub fn circle(center: Point, r: f64) -> Self {
        Particle { center, a: r, b: r, angle: 0.0 }
    }

    pub fn area(&self) -> f64 {
        PI * self.a * self.b
    }

    /// Support function: half-width of the particle's projection on unit direction `u`.
    pub fn support(&self, u: Point) -> f64 {
        let (s, c) = self.angle.sin_cos();
        let p = u[0] * c + u[1] * s;
        let q = -u[0] * s + u[1] * c;
        (self.a * self.a * p * p + self.b * self.b * q * q).sqrt()
    }

    /// Half-extents of the axis-aligned bounding box.
    pub fn half_extent(&self) -> [f64; 2] {
        [self.support([1.0, 0.0]), self.support([0.0, 1.0])]
    }

    /// Whether the point lies inside the ellipse.
    pub fn contains(&self, p: Point) -> bool {
        let (s, c) = self.angle.sin_cos();
        let (dx, dy) = (p[0] - self.center[0], p[1] - self.center[1]);
        let u = (dx * c + dy * s) / self.a;
        let v = (-dx * s + dy * c) / self.b;
        u * u + v * v <= 1.0
    }

    /// Counter-clockwise polygon with `n` vertices and the same area as the ellipse (the
    /// vertices are pushed out by `sqrt(2π / (n sin(2π/n)))`, < 0.6 % for n ≥ 24), so the mesh
    /// keeps the generated area fraction.
    pub fn polygon(&self, n: usize) -> Vec<Point> {
        let n = n.max(3);
        let f = (2.0 * PI / (n as f64 * (2.0 * PI / n as f64).sin())).sqrt();
        let (s, c) = self.angle.sin_cos();
        (0..n)
            .map(|k| {
                let t = 2.0 * PI * k as f64 / n as f64;
                let (x, y) = (f * self.a * t.cos(), f * self.b * t.sin());
                [self.center[0] + x * c - y * s, self.center[1] + x * s + y * c]
            })
            .collect()
    }

    /// Perimeter (Ramanujan's approximation, exact for circles).
    pub fn perimeter(&self) -> f64 {
        let (a, b) = (self.a, self.b);
        let h = ((a - b) / (a + b)).powi(2);
        PI * (a + b) * (1.0 + 3.0 * h / (10.0 + (4.0 - 3.0 * h).sqrt()))
    }
}

/// Margin by which packing inflates every particle so its area-preserving polygon (≥ 24
/// vertices, pushed out < 0.6 %) still respects the gap.
pub const POLYGON_MARGIN: f64 = 0.01;

/// Smallest angle at which a generated particle's outline crosses the RVE border (circles:
/// the centre is at most `r·cos(40°)` from the border line when it crosses it).
pub const BORDER_CROSSING_MIN_DEG: f64 = 40.0;

/// A two-phase microstructure: particles in a rectangular matrix, periodic (a particle
/// crossing the border continues on the opposite side; centres lie in the RVE).
#[derive(Debug, Clone, PartialEq)]
pub struct Microstructure {
    pub rect: Rect,
    pub particles: Vec<Particle>,
}

impl Microstructure {
    /// Particle area over RVE area (exact ellipse areas; periodic images make up the parts
    /// outside the RVE).
    pub fn area_fraction(&self) -> f64 {
        self.particles.iter().map(Particle::area).sum::<f64>() / self.rect.area()
    }
}

/// Orientation of generated ellipses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Orientation {
    /// All ellipses at this angle (degrees from x).
    FixedDeg(f64),
    /// Uniform in [0°, 180°).
    Random,
}

/// Particle shape of the generator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    Circle,
    /// `aspect` = a / b ≥ 1 at equal area to the circle of the drawn radius.
    Ellipse {
        aspect: f64,
        orientation: Orientation,
    },
}

/// Parameters of [`generate`].
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratorConfig {
    pub width: f64,
    pub height: f64,
    /// Number of particles.
    pub count: usize,
    /// Target particle area fraction in (0, 0.8).
    pub target_fraction: f64,
    /// Relative spread of equivalent radii: drawn uniform in r̄·[1 − s, 1 + s], s ∈ [0, 0.9].
    pub radius_spread: f64,
    pub shape: Shape,
    /// Minimum distance between two particles (≥ 0).
    pub min_gap: f64,
    /// Minimum distance between a particle that does not cross a border line and that line
    /// (≥ 0).
    pub border_gap: f64,
    pub seed: u64,
}

impl GeneratorConfig {
    /// Monodisperse circles with the gap also kept to the border.
    pub fn circles(width: f64, count: usize, target_fraction: f64, min_gap: f64, seed: u64) -> Self {
        GeneratorConfig { width, height: width, count, target_fraction, radius_spread: 0.0, shape: Shape::Circle, min_gap, border_gap: min_gap, seed }
    }

    /// Checks every key; the error names the key (`generate.<key>`).
    pub fn validate(&self) -> Result<(), PreError> {
        let p = |name| Param::new(Scope::Generate, name);
        check_positive(p("width"), self.width)?;
        check_positive(p("height"), self.height)?;
        check_integer(p("count"), self.count as u64, 1, None)?;
        check(p("target_fraction"), self.target_fraction, Range::open(0.0, 0.8))?;
        check(p("radius_spread"), self.radius_spread, Range::closed(0.0, 0.9))?;
        check(p("min_gap"), self.min_gap, Range::at_least(0.0))?;
        check(p("border_gap"), self.border_gap, Range::at_least(0.0))?;
        if let Shape::Ellipse { aspect, orientation } = self.shape {
            check(p("aspect"), aspect, Range::closed(1.0, 20.0))?;
            if let Orientation::FixedDeg(d) = orientation {
                check(p("orientation_deg"), d, Range::closed(-360.0, 360.0))?;
            }
        }
        Ok(())
    }
}

/// Draws and packs the particles. Same config (seed included) → identical output.
pub fn generate(cfg: &GeneratorConfig) -> Result<Microstructure, PreError> {
    cfg.validate()?;
    let rect = Rect::new(cfg.width, cfg.height);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let s = cfg.radius_spread;
    let rel: Vec<f64> = (0..cfg.count).map(|_| if s > 0.0 { rng.random_range(1.0 - s..=1.0 + s) } else { 1.0 }).collect();
    let sum2: f64 = rel.iter().map(|r| r * r).sum();
    let scale = (cfg.target_fraction * rect.area() / (PI * sum2)).sqrt();
    let mut particles: Vec<Particle> = rel
        .iter()
        .map(|&r| {
            let req = r * scale;
            let (a, b, angle) = match cfg.shape {
                Shape::Circle => (req, req, 0.0),
                Shape::Ellipse { aspect, orientation } => {
                    let ang = match orientation {
                        Orientation::FixedDeg(d) => d.to_radians(),
                        Orientation::Random => rng.random_range(0.0..PI),
                    };
                    (req * aspect.sqrt(), req / aspect.sqrt(), ang)
                }
            };
            let c = [rng.random_range(0.0..cfg.width), rng.random_range(0.0..cfg.height)];
            Particle { center: c, a, b, angle }
        })
        .collect();
    // Larger particles first: a stable, seed-independent processing order.
    particles.sort_by(|p, q| q.area().total_cmp(&p.area()));
    pack(&mut particles, &rect, cfg)?;
    Ok(Microstructure { rect, particles })
}

/// Relaxation sweeps per growth stage during which the border band is enforced.
const BAND_SWEEPS: usize = 2_000;

/// Growth stages and relaxation of overlaps (see the module doc).
fn pack(ps: &mut [Particle], rect: &Rect, cfg: &GeneratorConfig) -> Result<(), PreError> {
    let fail = |reason: String| PreError::PackingFailed { count: cfg.count, fraction: cfg.target_fraction, gap: cfg.min_gap, reason };
    let (w, h) = (rect.width(), rect.height());
    let full: Vec<(f64, f64)> = ps.iter().map(|p| (p.a, p.b)).collect();
    let max_ext = ps.iter().map(|p| p.a.max(p.b)).fold(0.0, f64::max) * (1.0 + POLYGON_MARGIN);
    if 2.0 * max_ext + cfg.min_gap > w.min(h) {
        return Err(fail(format!("a particle of semi-axis {:.4} overlaps its own periodic image", max_ext / (1.0 + POLYGON_MARGIN))));
    }
    let stages = [0.5, 0.7, 0.85, 0.95, 1.0];
    let cell = 2.0 * max_ext + cfg.min_gap;
    let (nx, ny) = (((w / cell).floor() as usize).max(1), ((h / cell).floor() as usize).max(1));
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); nx * ny];
    // Neighbour cells of each cell, periodic, without repeats (fewer than 3 cells wrap onto
    // themselves).
    let neighbours: Vec<Vec<usize>> = (0..nx * ny)
        .map(|c| {
            let (i, j) = (c % nx, c / nx);
            let mut v: Vec<usize> = (0..9).map(|k| ((j + ny + k / 3 - 1) % ny) * nx + (i + nx + k % 3 - 1) % nx).collect();
            v.sort_unstable();
            v.dedup();
            v
        })
        .collect();
    let small_box = 2.0 * cell > w.min(h);
    // The band is set for the true (uninflated) extents at the last stage.
    let cos_cross = BORDER_CROSSING_MIN_DEG.to_radians().cos() / (1.0 + POLYGON_MARGIN);
    for &lambda in &stages {
        let inflate = lambda * (1.0 + POLYGON_MARGIN);
        let mut work: Vec<Particle> = ps.iter().zip(&full).map(|(p, &(a, b))| Particle { a: a * inflate, b: b * inflate, ..*p }).collect();
        let mut converged = false;
        for sweep in 0..20_000 {
            // The band can trap a particle between it and a neighbour (a 2-cycle of pushes):
            // then it is dropped for the rest of the stage and the mesher flattens that contact.
            let band = sweep < BAND_SWEEPS;
            for p in work.iter_mut() {
                wrap_and_keep_off_band(p, rect, cfg.border_gap, if band { cos_cross } else { f64::INFINITY });
            }
            for g in grid.iter_mut() {
                g.clear();
            }
            let cell_of = |p: &Point| {
                let i = ((p[0] - rect.x0) / w * nx as f64).floor().clamp(0.0, nx as f64 - 1.0) as usize;
                let j = ((p[1] - rect.y0) / h * ny as f64).floor().clamp(0.0, ny as f64 - 1.0) as usize;
                j * nx + i
            };
            for (k, p) in work.iter().enumerate() {
                grid[cell_of(&p.center)].push(k);
            }
            let mut worst: f64 = 0.0;
            for k in 0..work.len() {
                for &c in &neighbours[cell_of(&work[k].center)] {
                    for &m in &grid[c] {
                        if m <= k {
                            continue;
                        }
                        let (pk, pm) = (work[k], work[m]);
                        let d0 = nearest_image([pm.center[0] - pk.center[0], pm.center[1] - pk.center[1]], w, h);
                        // In a box under two interaction ranges wide, farther images can touch too.
                        let offsets: &[Point] = if small_box { &IMAGE_OFFSETS } else { &IMAGE_OFFSETS[..1] };
                        for o in offsets {
                            let d = [d0[0] + o[0] * w, d0[1] + o[1] * h];
                            let dist = (d[0] * d[0] + d[1] * d[1]).sqrt();
                            let u = if dist > 1e-14 { [d[0] / dist, d[1] / dist] } else { [1.0, 0.0] };
                            let need = pk.support(u) + pm.support(u) + cfg.min_gap;
                            if dist < need {
                                // Push slightly past contact so the relaxation makes progress.
                                let push = 0.5 * (need - dist) * 1.05 + 1e-12 * need;
                                worst = worst.max((need - dist) / need);
                                work[k].center[0] -= push * u[0];
                                work[k].center[1] -= push * u[1];
                                work[m].center[0] += push * u[0];
                                work[m].center[1] += push * u[1];
                            }
                        }
                    }
                }
            }
            if worst == 0.0 {
                converged = true;
                break;
            }
        }
        if !converged {
            return Err(fail(format!("overlaps remain at growth stage {lambda}")));
        }
        for (p, w) in ps.iter_mut().zip(&work) {
            p.center = w.center;
        }
    }
    Ok(())
}

/// Offsets (in box lengths) of the periodic images of a particle, the identity first.
pub const IMAGE_OFFSETS: [Point; 9] = [[0.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0], [-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]];

/// The periodic image of displacement `d` with the smallest components (|dx| ≤ w/2, |dy| ≤ h/2).
pub fn nearest_image(d: Point, w: f64, h: f64) -> Point {
    [d[0] - w * (d[0] / w).round(), d[1] - h * (d[1] / h).round()]
}

/// Wraps the centre into the RVE and moves it out of the band where the particle would
/// graze a border line: its distance δ to the nearest line (along x and along y) must be
/// ≥ half-extent + `gap` (clear) or ≤ half-extent·cos(crossing angle) (crossing cleanly); a
/// centre in between goes to the nearer of the two. An infinite `cos_cross` only wraps.
fn wrap_and_keep_off_band(p: &mut Particle, rect: &Rect, gap: f64, cos_cross: f64) {
    let ext = p.half_extent();
    for (axis, lo, len) in [(0, rect.x0, rect.width()), (1, rect.y0, rect.height())] {
        let mut t = (p.center[axis] - lo).rem_euclid(len);
        let (clear, cross) = (ext[axis] + gap, ext[axis] * cos_cross);
        // Distance to the nearer line and the direction away from it.
        let (delta, sign) = if t <= 0.5 * len { (t, 1.0) } else { (len - t, -1.0) };
        if cos_cross.is_finite() && delta > cross && delta < clear {
            let target = if delta - cross < clear - delta { cross } else { clear };
            t += sign * (target - delta);
        }
        p.center[axis] = lo + t.rem_euclid(len);
    }
}

/// Single-particle cells of the reference's chapter 5.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SingleCell {
    Circle,
    /// Ellipse with the long axis along x.
    HorizontalEllipse {
        aspect: f64,
    },
    /// Ellipse with the long axis along y.
    VerticalEllipse {
        aspect: f64,
    },
}

/// One centred particle of area fraction `fraction` in a `width × width` square.
pub fn single_particle(width: f64, fraction: f64, kind: SingleCell) -> Result<Microstructure, PreError> {
    let p = |name| Param::new(Scope::Single, name);
    check_positive(p("width"), width)?;
    check(p("fraction"), fraction, Range::open(0.0, 0.75))?;
    let req = (fraction * width * width / PI).sqrt();
    let (a, b, angle) = match kind {
        SingleCell::Circle => (req, req, 0.0),
        SingleCell::HorizontalEllipse { aspect } | SingleCell::VerticalEllipse { aspect } => {
            check(p("aspect"), aspect, Range::closed(1.0, 20.0))?;
            let ang = if matches!(kind, SingleCell::VerticalEllipse { .. }) { PI / 2.0 } else { 0.0 };
            (req * aspect.sqrt(), req / aspect.sqrt(), ang)
        }
    };
    if a * (1.0 + POLYGON_MARGIN) >= 0.5 * width {
        return Err(invalid(p("fraction"), BadValue::ParticleDoesNotFit { fraction, semi_axis: a * (1.0 + POLYGON_MARGIN), width }));
    }
    Ok(Microstructure { rect: Rect::new(width, width), particles: vec![Particle { center: [0.5 * width, 0.5 * width], a, b, angle }] })
}
