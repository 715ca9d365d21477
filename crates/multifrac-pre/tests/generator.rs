//! Generator: target fraction, no overlap, minimum gap, seed reproducibility.
use multifrac_pre::generate::*;
use multifrac_pre::geometry::{polygon_distance, signed_area};

/// Source: issue 4 ("must reach 0.55 area fraction of monodisperse circles within ±0.01",
/// the reference's fibre composite). Setup: 100 circles, unit square, gap 0.01, periodic.
/// Expected: exact ellipse-area fraction within 1e-9 of 0.55 (the radius is set from the
/// target, so only rounding remains; periodic images fill in what crosses the border); every
/// pair of circles ≥ gap apart between nearest periodic images, analytically (centre distance
/// − r_i − r_j), to 1e-12; centres inside the RVE; along x and y, every circle is either ≥ the
/// border gap clear of the nearest border line or crosses it with its centre ≤ r·cos 40° from
/// it (outline crossing at ≥ 40°), to 1e-12.
#[test]
fn dense_circles_reach_055_with_gap() {
    let cfg = GeneratorConfig::circles(1.0, 100, 0.55, 0.01, 42);
    let m = generate(&cfg).expect("packing at 0.55");
    assert_eq!(m.particles.len(), 100);
    assert!((m.area_fraction() - 0.55).abs() < 1e-9, "fraction {}", m.area_fraction());
    let cos40 = 40f64.to_radians().cos();
    let mut crossing = 0;
    for (i, p) in m.particles.iter().enumerate() {
        for q in &m.particles[i + 1..] {
            let d = nearest_image([p.center[0] - q.center[0], p.center[1] - q.center[1]], 1.0, 1.0);
            let d = (d[0] * d[0] + d[1] * d[1]).sqrt();
            assert!(d - p.a - q.a >= 0.01 - 1e-12, "gap {} < 0.01", d - p.a - q.a);
        }
        for x in p.center {
            assert!((0.0..1.0).contains(&x), "centre {:?} outside the RVE", p.center);
            let delta = x.min(1.0 - x);
            let clear = delta - p.a >= 0.01 - 1e-12;
            let crosses = delta <= p.a * cos40 + 1e-12;
            assert!(clear || crosses, "circle at {:?} grazes a border line (δ = {delta}, r = {})", p.center, p.a);
            crossing += crosses as usize;
        }
    }
    assert!(crossing > 0, "no circle crosses the border: the packing is not periodic");
}

/// Source: issue 4 follow-up (hard walls layered the fibres along them). Setup: 100
/// monodisperse circles at 0.55 (gap 0.005) for seeds 1..=32; the particle area fraction is
/// measured on a 500 × 500 point grid (periodic images included) in the strip within one
/// diameter of the border (31 % of the area) and in the rest. Expected: the mean strip
/// fraction over the seeds equals the mean interior fraction within 0.025. Why: a single seed
/// scatters by up to ±0.06 (voids of the near-jammed packing fall in or out of the strip;
/// measured on seeds 1..=8), so the 32-seed mean difference has a spread of ~0.009 and 0.025 is
/// ~3 of it; a systematic layer along the border shifts the strip by more.
#[test]
fn packing_is_uniform_up_to_the_border() {
    let (mut strip, mut inner) = (0.0, 0.0);
    let seeds = 1..=32u64;
    for seed in seeds.clone() {
        let m = generate(&GeneratorConfig::circles(1.0, 100, 0.55, 0.005, seed)).unwrap();
        let d = 2.0 * m.particles[0].a;
        let n = 500;
        let (mut s_in, mut s_n, mut i_in, mut i_n) = (0usize, 0usize, 0usize, 0usize);
        for j in 0..n {
            for i in 0..n {
                let x = [(i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64];
                let hit = m.particles.iter().any(|p| {
                    let r = nearest_image([x[0] - p.center[0], x[1] - p.center[1]], 1.0, 1.0);
                    r[0] * r[0] + r[1] * r[1] <= p.a * p.a
                });
                let in_strip = x[0].min(x[1]).min(1.0 - x[0]).min(1.0 - x[1]) < d;
                if in_strip {
                    s_n += 1;
                    s_in += hit as usize;
                } else {
                    i_n += 1;
                    i_in += hit as usize;
                }
            }
        }
        let (fs, fi) = (s_in as f64 / s_n as f64, i_in as f64 / i_n as f64);
        eprintln!("seed {seed}: strip {fs:.4} interior {fi:.4}");
        strip += fs;
        inner += fi;
    }
    let k = seeds.count() as f64;
    let (strip, inner) = (strip / k, inner / k);
    eprintln!("mean strip {strip:.4} interior {inner:.4}");
    assert!((strip - inner).abs() < 0.025, "strip fraction {strip} vs interior {inner}");
}

/// 40 random ellipses (aspect 2.5, sizes ±30 %) at fraction 0.4 with gap 0.01, seed 3.
fn forty_ellipses() -> GeneratorConfig {
    GeneratorConfig {
        width: 1.0,
        height: 1.0,
        count: 40,
        target_fraction: 0.4,
        radius_spread: 0.3,
        shape: Shape::Ellipse { aspect: 2.5, orientation: Orientation::Random },
        min_gap: 0.01,
        border_gap: 0.0,
        seed: 3,
    }
}

/// Source: definition of the gap on the polygons the mesher receives. Setup: 40 random
/// ellipses, aspect 2.5, random orientation, radius spread 0.3, fraction 0.4, gap 0.01.
/// Expected: the 32-gon of every pair (area-preserving, slightly outside the ellipse) is at
/// least the gap apart (exact segment distances; tolerance 1e-12 is rounding only).
#[test]
fn ellipses_polygons_respect_gap() {
    let cfg = forty_ellipses();
    let m = generate(&cfg).expect("packing");
    assert!((m.area_fraction() - 0.4).abs() < 1e-9);
    let polys: Vec<_> = m.particles.iter().map(|p| p.polygon(32)).collect();
    for i in 0..polys.len() {
        for j in i + 1..polys.len() {
            // Particle j moved to its periodic image nearest to particle i.
            let (ci, cj) = (m.particles[i].center, m.particles[j].center);
            let d = nearest_image([cj[0] - ci[0], cj[1] - ci[1]], 1.0, 1.0);
            let shift = [ci[0] + d[0] - cj[0], ci[1] + d[1] - cj[1]];
            let pj: Vec<_> = polys[j].iter().map(|v| [v[0] + shift[0], v[1] + shift[1]]).collect();
            let dist = polygon_distance(&polys[i], &pj);
            assert!(dist >= 0.01 - 1e-12, "pair {i},{j}: distance {dist}");
        }
    }
}

/// Source: periodicity (the clipped images tile the particles). Setup: the 40 ellipses above
/// (aspect 2.5, fraction 0.4) as mesher polygons (periodic images clipped to the RVE).
/// Expected: every vertex inside the unit square (1e-12) and the polygon area fraction equal to
/// the area fraction of the unclipped polygons (1e-9: clipping only redistributes area).
#[test]
fn clipped_periodic_images_keep_the_fraction() {
    let cfg = forty_ellipses();
    let m = generate(&cfg).unwrap();
    let mc = multifrac_pre::mesher::MeshConfig::new(0.05);
    let geo = multifrac_pre::mesher::Geometry::from_microstructure(&m, &mc);
    assert!(geo.particles.len() > m.particles.len(), "no particle crosses the border");
    let whole: f64 = m.particles.iter().map(|p| signed_area(&p.polygon(((p.perimeter() / 0.05).ceil() as usize).max(24))).abs()).sum();
    let pieces: f64 = geo.particles.iter().map(|p| signed_area(p).abs()).sum();
    assert!((whole - pieces).abs() < 1e-9, "pieces {pieces} vs whole polygons {whole}");
    for p in &geo.particles {
        for v in p {
            assert!(v[0] >= -1e-12 && v[0] <= 1.0 + 1e-12 && v[1] >= -1e-12 && v[1] <= 1.0 + 1e-12);
        }
    }
}

/// Source: reproducibility requirement. Setup: same config twice, then another seed.
/// Expected: bitwise-identical particles for the same seed; a different seed moves them.
#[test]
fn same_seed_same_output() {
    let cfg = GeneratorConfig::circles(2.0, 30, 0.5, 0.02, 9);
    let a = generate(&cfg).unwrap();
    let b = generate(&cfg).unwrap();
    assert_eq!(a, b);
    let c = generate(&GeneratorConfig { seed: 10, ..cfg }).unwrap();
    assert_ne!(a, c);
}

/// Source: validation contract (errors name the key). Setup: growth of invalid values.
/// Expected: InvalidValue naming `generate.target_fraction` / `generate.count`.
#[test]
fn invalid_parameters_name_the_key() {
    let mut cfg = GeneratorConfig::circles(1.0, 10, 0.9, 0.0, 1);
    let e = generate(&cfg).unwrap_err().to_string();
    assert!(e.contains("generate.target_fraction"), "{e}");
    cfg.target_fraction = 0.3;
    cfg.count = 0;
    let e = generate(&cfg).unwrap_err().to_string();
    assert!(e.contains("generate.count"), "{e}");
}

/// Source: chapter 5 single-particle cells. Setup: fraction 0.2 circle and aspect-2
/// ellipses. Expected: area fraction 0.2 (1e-12), horizontal ellipse wider than tall,
/// vertical taller than wide (bounding box half-extents a vs b).
#[test]
fn single_particle_cells() {
    let c = single_particle(1.0, 0.2, SingleCell::Circle).unwrap();
    assert!((c.area_fraction() - 0.2).abs() < 1e-12);
    let h = single_particle(1.0, 0.2, SingleCell::HorizontalEllipse { aspect: 2.0 }).unwrap();
    let [hx, hy] = h.particles[0].half_extent();
    assert!(hx > 1.9 * hy && (h.area_fraction() - 0.2).abs() < 1e-12);
    let v = single_particle(1.0, 0.2, SingleCell::VerticalEllipse { aspect: 2.0 }).unwrap();
    let [vx, vy] = v.particles[0].half_extent();
    assert!(vy > 1.9 * vx);
}
