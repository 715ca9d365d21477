//! Minimum angle on geometries that provoke small input angles at the RVE border (issue 4:
//! "minimum angle ≥ 20°" for every triangle).
mod common;
use common::*;
use multifrac_pre::figure::render_microstructure;
use multifrac_pre::generate::{generate, GeneratorConfig, Orientation, Particle, Shape};
use multifrac_pre::geometry::{clip_to_rect, signed_area, Point, Rect};
use multifrac_pre::mesher::*;
use multifrac_pre::segment::{segment_file, SegmentConfig};

/// Smallest angle over all triangles, computed here from the node coordinates.
fn min_angle(mesh: &multifrac::mesh::Mesh) -> f64 {
    let mut m = 180.0f64;
    for (_, t) in tris(mesh) {
        let p = t.map(|v| mesh.nodes[v]);
        for k in 0..3 {
            let (a, b, c) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
            let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]]);
            let cos = (u[0] * v[0] + u[1] * v[1]) / ((u[0] * u[0] + u[1] * u[1]).sqrt() * (v[0] * v[0] + v[1] * v[1]).sqrt());
            m = m.min(cos.clamp(-1.0, 1.0).acos().to_degrees());
        }
    }
    m
}

fn disc(c: Point, r: f64) -> Vec<Point> {
    clip_to_rect(&Particle::circle(c, r).polygon(64), &Rect::new(1.0, 1.0))
}

/// Source: issue 4 (every triangle ≥ 20°; the shallow contacts a particle makes with the
/// border are the only input angles below it). Setup, in the unit square, max size 0.1,
/// growth 1.3, discs r = 0.1 as 64-gons: (a) centre 0.098 above the bottom (outline crossing
/// it at 11.5°, a matrix wedge); (b) tangent to the left side; (c) 1e-5 off the right side;
/// (d) two discs 0.002 apart, both crossing the top at 11.5°; (e) a disc covering the
/// bottom-left corner; (f) centre 0.0999 outside the top (a 2.6° particle cap); (g) a 10°
/// spike. Each at min_angle_deg 20° and 25°. Expected: every angle (recomputed here) ≥ the
/// target − 1e-6; the Phase2 area equals the input polygon area plus the reported change
/// (1e-9: the report accounts for every modification); the change is below 3 % of the input
/// particle area (flattened slivers are thin), except for the cap, which is dropped whole
/// (reported: one particle dropped, no Phase2 left), and the spike, which loses cut tips of
/// legs ≤ h (its boundary segment length), at most ½h² each for its 4 vertices.
#[test]
fn shallow_border_contacts_meet_the_angle_bound() {
    let spike: Vec<Point> = vec![[0.5, 0.4], [0.6, 0.45], [0.5, 0.5], [0.5 + 0.4 * 10f64.to_radians().cos(), 0.45 + 0.4 * 10f64.to_radians().sin() - 0.035]];
    let cases: Vec<(&str, Vec<Vec<Point>>)> = vec![
        ("barely crossing", vec![disc([0.5, 0.098], 0.1)]),
        ("tangent", vec![disc([0.1, 0.5], 0.1)]),
        ("near tangent", vec![disc([0.9 - 1e-5, 0.5], 0.1)]),
        ("two near the border", vec![disc([0.4, 0.902], 0.1), disc([0.602, 0.902], 0.1)]),
        ("corner", vec![disc([0.03, 0.02], 0.12)]),
        ("grazing cap", vec![disc([0.5, 1.0 + 0.0999], 0.1)]),
        ("spike", vec![spike]),
    ];
    for (name, particles) in cases {
        for target in [20.0, 25.0] {
            let particles: Vec<Vec<Point>> = particles.iter().filter(|p| p.len() >= 3).cloned().collect();
            let geo = Geometry { rect: Rect::new(1.0, 1.0), particles };
            let cfg = MeshConfig { max_size: 0.1, growth_rate: 1.3, min_angle_deg: target, min_boundary_segments: 24, periodic: false };
            let (mesh, st) = mesh_geometry(&geo, &cfg).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_conforming(&mesh);
            let a = min_angle(&mesh);
            assert!(a >= target - 1e-6, "{name}, target {target}: min angle {a}");
            let a0: f64 = geo.particles.iter().map(|p| signed_area(p).abs()).sum();
            let a1 = set_area(&mesh, "Phase2");
            let dc = st.conditioning.area_change;
            assert!((a1 - a0 - dc).abs() < 1e-9, "{name}: Phase2 area {a1} vs input {a0} + reported change {dc}");
            if name == "spike" {
                // Each of the 4 vertices cut at most once per pass by a triangle of legs ≤ h.
                let h = (multifrac_pre::geometry::perimeter(&geo.particles[0]) / 24.0).min(0.1);
                assert!(dc < 0.0 && dc.abs() <= 4.0 * 0.5 * h * h, "{name}: area change {dc}, h = {h}");
            } else if name == "grazing cap" {
                assert!(st.conditioning.particles_dropped == 1 && mesh.element_set("Phase2").is_none(), "{name}: cap not dropped");
            } else {
                assert!(dc.abs() <= 0.03 * a0, "{name}: area change {dc} of {a0}");
            }
            eprintln!("{name}, {target}°: min angle {a:.2}, area change {dc:.2e} of {a0:.4}, dropped {}", st.conditioning.particles_dropped);
        }
    }
}

/// Source: issue 4 benchmark image (200 random ellipses, fraction 0.4, rendered at 1024 px,
/// segmented with the defaults) that had 19 triangles below 20° (min 12.7°) where particles
/// meet the border. Setup: the bench's microstructure and mesh size 0.03, targets 20° and 25°,
/// and 25° with `periodic = true` (its border is re-meshed until the edges match: the hardest
/// case for the angle bound, since mirrored nodes land next to the other edge's own).
/// Expected: every angle (recomputed here) ≥ the target − 1e-6 and the conditioning changes
/// the particle area by under 0.5 % of it (slivers of pixel width); the periodic mesh is
/// accepted by the solver's `periodic_ties`.
#[test]
fn bench_image_meets_the_angle_bound() {
    let m = generate(&GeneratorConfig {
        width: 1.0,
        height: 1.0,
        count: 200,
        target_fraction: 0.4,
        radius_spread: 0.4,
        shape: Shape::Ellipse { aspect: 1.6, orientation: Orientation::Random },
        min_gap: 0.004,
        border_gap: 0.0,
        seed: 1,
    })
    .unwrap();
    let dir = std::env::temp_dir().join(format!("multifrac-angles-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("bench.png");
    render_microstructure(&m, 1024).save(&png).unwrap();
    let seg = segment_file(&png, &SegmentConfig::new(1.0, 1.0)).unwrap();
    for (target, periodic) in [(20.0, false), (25.0, false), (25.0, true)] {
        let cfg = MeshConfig { min_angle_deg: target, periodic, ..MeshConfig::new(0.03) };
        let (mesh, st) = mesh_geometry(&seg.geometry, &cfg).unwrap();
        let a = min_angle(&mesh);
        let area: f64 = seg.geometry.particles.iter().map(|p| signed_area(p).abs()).sum();
        eprintln!(
            "bench image, {target}° (periodic = {periodic}): {} triangles, min angle {a:.3}, mean {:.3}, area change {:.3e} of {area:.4}, neighbour ratio max {:.3} mean {:.3}",
            st.num_triangles, st.mean_angle_deg, st.conditioning.area_change, st.max_neighbour_ratio, st.mean_neighbour_ratio
        );
        assert!(a >= target - 1e-6, "target {target}: min angle {a}");
        assert!(st.conditioning.area_change.abs() < 0.005 * area);
        if periodic {
            multifrac::periodic::periodic_ties(&mesh, [0.0, 0.0], [1.0, 1.0], [0.5, 0.5]).unwrap();
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
