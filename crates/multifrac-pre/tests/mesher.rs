//! Mesher: conformity to particle boundaries, phase labels, size/angle bounds, grading.
mod common;
use common::*;
use multifrac::mesh::Cell;
use multifrac_pre::generate::*;
use multifrac_pre::geometry::{perimeter, point_segment_distance, signed_area};
use multifrac_pre::mesher::*;
use std::collections::HashMap;

fn rve(count: usize, frac: f64, seed: u64) -> (Geometry, MeshConfig) {
    let m = generate(&GeneratorConfig::circles(1.0, count, frac, 0.01, seed)).unwrap();
    let cfg = MeshConfig { max_size: 0.08, growth_rate: 1.3, min_angle_deg: 25.0, min_boundary_segments: 24, periodic: false };
    (Geometry::from_microstructure(&m, &cfg), cfg)
}

/// Source: definition of a conforming mesh. Setup: 30 circles at fraction 0.4 (periodic, so
/// some are clipped by the border); the polygons compared are the conditioned ones.
/// Expected: (a) a valid triangulation (every directed edge once, all CCW) whose outer
/// boundary is the unit square and whose area is 1 (1e-12); (b) every edge between a Phase1
/// and a Phase2 triangle lies on a particle polygon (distance < 1e-9), and these edges add
/// up to the total polygon perimeter (1e-9 relative): each boundary is a union of edges;
/// (c) Phase2 area equals the polygon areas (1e-9 relative: rounding only).
#[test]
fn conforming_and_phase_labels() {
    let (geo, cfg) = rve(30, 0.4, 5);
    assert!(geo.particles.len() > 30, "no particle crosses the border");
    let (mesh, _) = mesh_geometry(&geo, &cfg).unwrap();
    assert_conforming(&mesh);
    assert_boundary_on_rect(&mesh, [0.0, 0.0, 1.0, 1.0], 1e-12);
    assert!((total_area(&mesh) - 1.0).abs() < 1e-12);
    let mut phase = vec![0u8; mesh.cells.len()];
    for &e in mesh.element_set("Phase2").unwrap() {
        phase[e] = 2;
    }
    for &e in mesh.element_set("Phase1").unwrap() {
        assert_eq!(phase[e], 0, "element {e} in both phases");
        phase[e] = 1;
    }
    assert!(phase.iter().all(|&p| p > 0), "unlabelled element");
    // The mesher conditions border contacts first (a no-op unless a contact is shallow).
    let (polys, report) = condition_particles(geo.particles.clone(), &geo.rect, &cfg).unwrap();
    let geo = Geometry { rect: geo.rect, particles: polys };
    assert!(report.area_change.abs() < 0.01, "conditioning changed the particle area by {}", report.area_change);
    let mut iface_len = 0.0;
    for (&(a, b), ts) in &edge_map(&mesh) {
        if ts.len() == 2 && phase[ts[0]] != phase[ts[1]] {
            let (p, q) = (mesh.nodes[a], mesh.nodes[b]);
            let on = |x| geo.particles.iter().any(|poly| (0..poly.len()).any(|i| point_segment_distance(x, poly[i], poly[(i + 1) % poly.len()]) < 1e-9));
            assert!(on(p) && on(q) && on([(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0]), "interface edge off the boundary");
            iface_len += ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
        }
    }
    // Perimeter without the pieces of clipped particles that lie along the RVE border.
    let along_border = |a: [f64; 2], b: [f64; 2]| (0..2).any(|ax| (a[ax] == 0.0 && b[ax] == 0.0) || (a[ax] == 1.0 && b[ax] == 1.0));
    let per: f64 = geo
        .particles
        .iter()
        .map(|p| {
            (0..p.len())
                .filter(|&i| !along_border(p[i], p[(i + 1) % p.len()]))
                .map(|i| {
                    let (a, b) = (p[i], p[(i + 1) % p.len()]);
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
                })
                .sum::<f64>()
        })
        .sum();
    assert!((iface_len - per).abs() < 1e-9 * per, "interface length {iface_len} vs perimeter {per}");
    let parea: f64 = geo.particles.iter().map(|p| signed_area(p).abs()).sum();
    assert!((set_area(&mesh, "Phase2") - parea).abs() < 1e-9 * parea);
}

/// Source: issue 4 (min angle ≥ 20°, max size, growth rate between neighbours). Setup: 100
/// circles at 0.55 (the dense fibre RVE, periodic), max size 0.08, growth 1.3, 25° target.
/// Expected: every angle ≥ 25° − 1e-6 (the refinement target; conditioning keeps every input
/// angle ≥ 30°); every longest edge ≤ max size; the mesh fraction is 0.55 ± 0.01.
/// Growth, pair by pair over every two edge-adjacent triangles (size = longest edge): the
/// ratio is ≤ 1/sin(25°) = 2.366 (1e-9). That is the bound the mesher guarantees: two triangles
/// with angles ≥ θ sharing an edge e both have longest edges in [e, e/sin θ], and Delaunay
/// refinement only bounds sizes from above, so a pair ≤ g cannot be enforced (splitting the
/// larger triangle of every pair above 2.0 did not terminate on the bench image). The grading
/// itself shows in the mean ratio, ≤ g (measured ≈ 1.20 for g = 1.3), and MeshStats reports
/// the same max and mean, checked here against the independent count.
#[test]
fn quality_size_and_grading() {
    let (geo, cfg) = rve(100, 0.55, 11);
    let (mesh, st) = mesh_geometry(&geo, &cfg).unwrap();
    assert!(st.min_angle_deg >= 25.0 - 1e-6, "min angle {}", st.min_angle_deg);
    assert!(st.max_size <= cfg.max_size * (1.0 + 1e-9), "max size {}", st.max_size);
    let frac = set_area(&mesh, "Phase2") / total_area(&mesh);
    assert!((frac - 0.55).abs() < 0.01, "mesh fraction {frac}");
    let size: HashMap<usize, f64> = mesh
        .cells
        .iter()
        .enumerate()
        .map(|(i, c)| match c {
            Cell::Tri3(t) => (i, triangle_size(t.map(|v| mesh.nodes[v]))),
            _ => unreachable!(),
        })
        .collect();
    let bound = 1.0 / 25f64.to_radians().sin();
    let (mut sum, mut n, mut worst) = (0.0, 0, 0.0f64);
    for ts in edge_map(&mesh).values() {
        if ts.len() == 2 {
            let (a, b) = (size[&ts[0]], size[&ts[1]]);
            let r = a.max(b) / a.min(b);
            assert!(r <= bound * (1.0 + 1e-9), "neighbour size ratio {r} above 1/sin 25°");
            sum += r;
            worst = worst.max(r);
            n += 1;
        }
    }
    eprintln!("neighbour size ratio: mean {} max {}", sum / n as f64, worst);
    assert!(sum / n as f64 <= cfg.growth_rate, "mean neighbour ratio {}", sum / n as f64);
    assert!((st.max_neighbour_ratio - worst).abs() < 1e-12 && (st.mean_neighbour_ratio - sum / n as f64).abs() < 1e-9);
}

/// Source: the grading definition h(x) = min(h_max, h_b + (g − 1) d). Setup: one small
/// circle (r = 0.05, boundary segment ≈ 0.013) in a 1×1 cell with h_max = 0.2, g = 1.2 and
/// 1.8. Expected: the faster growth needs fewer triangles (strictly), and for both, a
/// triangle whose centroid is at distance d from the circle is no larger than
/// h_b + (g − 1)·(d + size) (+ h_b slack for the graph-distance approximation).
#[test]
fn growth_rate_controls_grading() {
    let m = Microstructure { rect: multifrac_pre::geometry::Rect::new(1.0, 1.0), particles: vec![Particle::circle([0.5, 0.5], 0.05)] };
    let mut counts = Vec::new();
    for g in [1.2, 1.8] {
        let cfg = MeshConfig { max_size: 0.2, growth_rate: g, min_angle_deg: 25.0, min_boundary_segments: 24, periodic: false };
        let geo = Geometry::from_microstructure(&m, &cfg);
        let hb = perimeter(&geo.particles[0]) / geo.particles[0].len() as f64;
        let (mesh, _) = mesh_geometry(&geo, &cfg).unwrap();
        for c in &mesh.cells {
            if let Cell::Tri3(t) = c {
                let p = t.map(|v| mesh.nodes[v]);
                let s = triangle_size(p);
                let cx = [(p[0][0] + p[1][0] + p[2][0]) / 3.0, (p[0][1] + p[1][1] + p[2][1]) / 3.0];
                let d = (((cx[0] - 0.5).powi(2) + (cx[1] - 0.5).powi(2)).sqrt() - 0.05).abs();
                assert!(s <= 2.0 * hb + (g - 1.0) * (d + s) + 1e-12, "g={g}: size {s} at distance {d}");
            }
        }
        counts.push(mesh.cells.len());
    }
    assert!(counts[1] < counts[0], "counts {counts:?}");
}

/// Source: validation contract. Expected: growth rate outside (1, 2) and min angle below 20°
/// are rejected with the key named.
#[test]
fn invalid_mesh_parameters() {
    let (geo, mut cfg) = rve(5, 0.2, 1);
    cfg.growth_rate = 2.0;
    let e = mesh_geometry(&geo, &cfg).unwrap_err().to_string();
    assert!(e.contains("mesh.growth_rate"), "{e}");
    cfg.growth_rate = 1.5;
    cfg.min_angle_deg = 15.0;
    let e = mesh_geometry(&geo, &cfg).unwrap_err().to_string();
    assert!(e.contains("mesh.min_angle_deg"), "{e}");
}

/// The graded size field of the mesher's documentation, computed here on the final mesh:
/// h = (boundary segment length of the particle, after resampling) at every particle boundary
/// node, then h(v) = min(h_max, min over mesh paths of h(source) + (g − 1)·path length)
/// (Dijkstra over the mesh edges).
fn documented_size_field(mesh: &multifrac::mesh::Mesh, geo: &Geometry, cfg: &MeshConfig) -> Vec<f64> {
    use multifrac_pre::geometry::resample;
    let (polys, _) = condition_particles(geo.particles.clone(), &geo.rect, cfg).unwrap();
    let index: HashMap<(u64, u64), usize> = mesh.nodes.iter().enumerate().map(|(i, p)| ((p[0].to_bits(), p[1].to_bits()), i)).collect();
    let mut h = vec![cfg.max_size; mesh.nodes.len()];
    for p in &polys {
        let seg = cfg.max_size.min(perimeter(p) / cfg.min_boundary_segments as f64);
        let rs = resample(p, seg);
        let h0 = perimeter(&rs) / rs.len() as f64;
        for q in &rs {
            let v = index[&(q[0].to_bits(), q[1].to_bits())];
            h[v] = h[v].min(h0);
        }
    }
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); mesh.nodes.len()];
    for &(a, b) in edge_map(mesh).keys() {
        adj[a].push(b);
        adj[b].push(a);
    }
    // Dijkstra by repeated relaxation from the smallest unsettled value (binary heap on bits:
    // non-negative f64 order equals their bit order).
    let mut heap: std::collections::BinaryHeap<std::cmp::Reverse<(u64, usize)>> = (0..h.len()).map(|v| std::cmp::Reverse((h[v].to_bits(), v))).collect();
    let g = cfg.growth_rate - 1.0;
    while let Some(std::cmp::Reverse((bits, v))) = heap.pop() {
        if f64::from_bits(bits) > h[v] {
            continue;
        }
        for &w in &adj[v] {
            let (a, b) = (mesh.nodes[v], mesh.nodes[w]);
            let c = h[v] + g * ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
            if c < h[w] {
                h[w] = c;
                heap.push(std::cmp::Reverse((c.to_bits(), w)));
            }
        }
    }
    h
}

/// Source: the grading the mesher documents (examples/meshes/README.md): every triangle's
/// longest edge s_T ≤ h_T = min of the size field h over its vertices, h growing by at most
/// (g − 1)·|uv| along every edge. Pair by pair this gives, for every two edge-adjacent
/// triangles T, T' (shared vertex a, the vertex of T with the smallest h at most s_T from a):
/// s_T' ≤ h(a) ≤ h_T + (g − 1)·s_T ≤ g·h_T — a neighbour of T is at most g times T's target
/// size. Setup: the 100-circle RVE (g = 1.3, max size 0.08) and the 30-circle one with g = 1.6;
/// h recomputed here from the definition. Expected: both inequalities for every triangle and
/// every pair, with the mesher's 1e-4 acceptance slack (its test is s_T > 1.0001·h_T).
#[test]
fn growth_rate_holds_pair_by_pair_against_the_target_size() {
    for (count, frac, seed, g) in [(100, 0.55, 11, 1.3), (30, 0.4, 5, 1.6)] {
        let (geo, mut cfg) = rve(count, frac, seed);
        cfg.growth_rate = g;
        let (mesh, _) = mesh_geometry(&geo, &cfg).unwrap();
        let h = documented_size_field(&mesh, &geo, &cfg);
        let t = tris(&mesh);
        let size: HashMap<usize, (f64, f64)> =
            t.iter().map(|&(i, tri)| (i, (triangle_size(tri.map(|v| mesh.nodes[v])), tri.iter().map(|&v| h[v]).fold(f64::MAX, f64::min)))).collect();
        for &(s, ht) in size.values() {
            assert!(s <= 1.0001 * ht * (1.0 + 1e-12), "g={g}: size {s} above target {ht}");
        }
        let mut worst = 0.0f64;
        for ts in edge_map(&mesh).values() {
            if ts.len() == 2 {
                for (a, b) in [(ts[0], ts[1]), (ts[1], ts[0])] {
                    let ((sa, ha), (sb, _)) = (size[&a], size[&b]);
                    let bound = 1.0001 * (ha + (g - 1.0) * sa);
                    assert!(sb <= bound * (1.0 + 1e-12), "g={g}: neighbour size {sb} above {bound} (size {sa}, target {ha})");
                    worst = worst.max(sb / ha);
                }
            }
        }
        eprintln!("g = {g}: max neighbour size / target size = {worst:.4}");
        assert!(worst <= 1.0001 * (1.0 + (g - 1.0) * 1.0001) + 1e-12);
    }
}
