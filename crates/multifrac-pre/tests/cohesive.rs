//! Cohesive insertion topology invariants (Algorithm 1 of the reference, generalized) and
//! RCM renumbering, on several meshes.
mod common;
use common::*;
use multifrac::mesh::{Cell, Mesh};
use multifrac_pre::cohesive::*;
use multifrac_pre::generate::*;
use multifrac_pre::geometry::Rect;
use multifrac_pre::mesher::*;
use multifrac_pre::renumber::*;
use multifrac_pre::sets::add_boundary_sets;
use multifrac_pre::templates::*;
use std::collections::{HashMap, HashSet};

fn rve_mesh(count: usize, frac: f64, seed: u64) -> Mesh {
    let m = generate(&GeneratorConfig::circles(1.0, count, frac, 0.01, seed)).unwrap();
    let cfg = MeshConfig::new(0.1);
    mesh_geometry(&Geometry::from_microstructure(&m, &cfg), &cfg).unwrap().0
}

fn ellipse_mesh() -> Mesh {
    let m = single_particle(1.0, 0.3, SingleCell::HorizontalEllipse { aspect: 2.0 }).unwrap();
    let cfg = MeshConfig::new(0.1);
    mesh_geometry(&Geometry::from_microstructure(&m, &cfg), &cfg).unwrap().0
}

fn zone_of(mesh: &Mesh, cfg: &CohesiveConfig) -> Vec<bool> {
    let mut z = vec![false; mesh.cells.len()];
    for s in &cfg.zone_sets {
        for &e in mesh.element_set(s).unwrap() {
            z[e] = true;
        }
    }
    if let Some(r) = cfg.core {
        for (e, c) in mesh.cells.iter().enumerate() {
            let n = c.nodes();
            let cx = [n.iter().map(|&v| mesh.nodes[v][0]).sum::<f64>() / 3.0, n.iter().map(|&v| mesh.nodes[v][1]).sum::<f64>() / 3.0];
            z[e] &= r.contains(cx);
        }
    }
    z
}

/// Bitwise key of a coordinate pair.
type PointKey = (u64, u64);

fn key(p: [f64; 2]) -> PointKey {
    (p[0].to_bits(), p[1].to_bits())
}

/// All invariants of one insertion; `before` is the input triangle mesh.
fn check_invariants(before: &Mesh, cfg: &CohesiveConfig) {
    let (after, rep) = insert_cohesive(before, cfg).unwrap();
    let zone = zone_of(before, cfg);
    // Bulk cells keep their index; cohesive cells are appended.
    let nb = before.cells.len();
    assert!(after.cells[..nb].iter().all(|c| matches!(c, Cell::Tri3(_))));
    // (1) No two zone elements share a node.
    let mut owner: HashMap<usize, usize> = HashMap::new();
    for e in (0..nb).filter(|&e| zone[e]) {
        for &v in after.cells[e].nodes() {
            if let Some(o) = owner.insert(v, e) {
                panic!("node {v} shared by zone elements {o} and {e}");
            }
        }
    }
    // (2) Node pairs coincide: b0 with t0 (index 3), b1 with t1 (index 2).
    let coh = cohesives(&after);
    for (_, c) in &coh {
        assert_eq!(after.nodes[c[0]], after.nodes[c[3]]);
        assert_eq!(after.nodes[c[1]], after.nodes[c[2]]);
        assert_ne!(after.nodes[c[0]], after.nodes[c[1]]);
    }
    // (3) Merging coincident nodes and dropping cohesive cells gives the original
    // triangulation: same triangles as coordinate triples, conforming, same area.
    let merged = merge_coincident(&after);
    assert_conforming(&merged);
    assert!((total_area(&merged) - total_area(before)).abs() < 1e-12 * total_area(before));
    let tri_keys = |m: &Mesh| -> HashSet<Vec<(u64, u64)>> {
        tris(m)
            .into_iter()
            .map(|(_, t)| {
                let mut k: Vec<_> = t.iter().map(|&v| key(m.nodes[v])).collect();
                k.sort();
                k
            })
            .collect()
    };
    assert_eq!(tri_keys(&merged), tri_keys(before));
    // (4) Every interior edge with a zone element on one side has exactly one interface
    // element; no other edge has one.
    let mut on_edge: HashMap<(PointKey, PointKey), usize> = HashMap::new();
    for (_, c) in &coh {
        let (a, b) = (key(after.nodes[c[0]]), key(after.nodes[c[1]]));
        *on_edge.entry((a.min(b), a.max(b))).or_default() += 1;
    }
    let mut expected = 0;
    for (&(a, b), ts) in &edge_map(before) {
        let (ka, kb) = (key(before.nodes[a]), key(before.nodes[b]));
        let n = on_edge.get(&(ka.min(kb), ka.max(kb))).copied().unwrap_or(0);
        if ts.len() == 2 && (zone[ts[0]] || zone[ts[1]]) {
            assert_eq!(n, 1, "zone edge {a}-{b} has {n} interface elements");
            expected += 1;
        } else {
            assert_eq!(n, 0, "edge {a}-{b} outside the zone has {n} interface elements");
        }
    }
    assert_eq!(coh.len(), expected);
    assert_eq!(rep.cohesive + rep.adhesive + rep.particle_cohesive, expected);
    // (5) Normal n = (−t_y, t_x) points into the top element (owner of t0, t1) and away
    // from the bottom element (owner of b0, b1).
    let mut elem_of_node: HashMap<usize, Vec<usize>> = HashMap::new();
    for (e, t) in tris(&after) {
        for v in t {
            elem_of_node.entry(v).or_default().push(e);
        }
    }
    let owner_of = |p: usize, q: usize| -> usize {
        let ep = &elem_of_node[&p];
        *ep.iter().find(|e| elem_of_node[&q].contains(e)).expect("face nodes belong to one triangle")
    };
    let centroid = |e: usize| {
        let n = after.cells[e].nodes();
        [n.iter().map(|&v| after.nodes[v][0]).sum::<f64>() / 3.0, n.iter().map(|&v| after.nodes[v][1]).sum::<f64>() / 3.0]
    };
    for (_, c) in &coh {
        let (p, q) = (after.nodes[c[0]], after.nodes[c[1]]);
        let t = [q[0] - p[0], q[1] - p[1]];
        let n = [-t[1], t[0]];
        let m = [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0];
        let side = |e: usize| {
            let g = centroid(e);
            (g[0] - m[0]) * n[0] + (g[1] - m[1]) * n[1]
        };
        assert!(side(owner_of(c[3], c[2])) > 0.0, "normal does not point into the top element");
        assert!(side(owner_of(c[0], c[1])) < 0.0, "normal does not point away from the bottom");
    }
    // (6) Set classification by the phases on either side.
    let particle: HashSet<usize> = before.element_set("Phase2").map(|s| s.iter().copied().collect()).unwrap_or_default();
    for (name, want) in [(COHESIVE_SET, 0usize), (ADHESIVE_SET, 1), (PARTICLE_COHESIVE_SET, 2)] {
        for &c in after.element_set(name).unwrap_or(&[]) {
            let Cell::Cohesive4(n) = after.cells[c] else { panic!("set {name} holds a triangle") };
            let np = [owner_of(n[0], n[1]), owner_of(n[3], n[2])].iter().filter(|e| particle.contains(e)).count();
            assert_eq!(np, want, "{name} element with {np} particle sides");
        }
    }
}

/// Source: reference §5.1.2 / Algorithm 1 and COH2D4 conventions (DESIGN §3). Setup:
/// a 20-circle RVE with the default zone (matrix). Expected: all invariants (1)–(6) above,
/// exactly (topology is integer; coordinates are copied, so coincidence is bitwise).
#[test]
fn invariants_matrix_zone_rve() {
    let mesh = rve_mesh(20, 0.4, 2);
    check_invariants(&mesh, &CohesiveConfig::default());
    let (_, rep) = insert_cohesive(&mesh, &CohesiveConfig::default()).unwrap();
    assert!(rep.cohesive > 0 && rep.adhesive > 0 && rep.particle_cohesive == 0);
}

/// Source: as above, generalized zone. Setup: single ellipse cell with matrix + particle in
/// the zone (particle–particle interfaces too), and a 20-circle RVE with a central core
/// 0.5 × 0.5 (the reference's CZw × CZh). Expected: invariants (1)–(6).
#[test]
fn invariants_generalized_zones() {
    let e = ellipse_mesh();
    let all = CohesiveConfig { zone_sets: vec!["Phase1".into(), "Phase2".into()], core: None };
    check_invariants(&e, &all);
    let (_, rep) = insert_cohesive(&e, &all).unwrap();
    assert!(rep.particle_cohesive > 0);
    let m = rve_mesh(20, 0.4, 4);
    let core = CohesiveConfig { core: Some(Rect { x0: 0.25, y0: 0.25, x1: 0.75, y1: 0.75 }), ..Default::default() };
    check_invariants(&m, &core);
}

/// Source: as above, on a structured template mesh. Setup: notched three-point bending beam
/// with a mid-span band as zone. Expected: invariants (1)–(6); every interface is
/// matrix–matrix (no Phase2 set).
#[test]
fn invariants_template_band_zone() {
    let mut cfg = TemplateConfig::new(Specimen::ThreePointBending { span: 4.0, height: 1.0, overhang: 0.5, notch: Some(Notch { width: 0.1, depth: 0.2 }) }, 0.1);
    cfg.band_width = Some(0.6);
    let mesh = build_specimen(&cfg).unwrap();
    check_invariants(&mesh, &CohesiveConfig { zone_sets: vec!["Midline".into()], core: None });
}

/// Source: boundary-set definition (issue 4: corner and side sets contain every duplicate).
/// Setup: 20-circle RVE, matrix zone, sets computed after insertion. Expected: each side set
/// holds exactly the nodes on that side (counted independently by exact coordinate), the
/// corner set holds every node located at the corner, and the left side does contain
/// duplicated positions (so the sets really include the copies).
#[test]
fn boundary_sets_contain_duplicates() {
    let (mut m, _) = insert_cohesive(&rve_mesh(20, 0.4, 2), &CohesiveConfig::default()).unwrap();
    add_boundary_sets(&mut m, &Rect::new(1.0, 1.0), 1e-12);
    let count = |f: &dyn Fn([f64; 2]) -> bool| m.nodes.iter().filter(|p| f(**p)).count();
    assert_eq!(m.node_set("Left").unwrap().len(), count(&|p| p[0] == 0.0));
    assert_eq!(m.node_set("Top").unwrap().len(), count(&|p| p[1] == 1.0));
    let bl = m.node_set("BottomLeft").unwrap();
    assert_eq!(bl.len(), count(&|p| p == [0.0, 0.0]));
    assert!(!bl.is_empty());
    let left_duplicates = m.node_set("Left").unwrap().len() - {
        let mut s: Vec<_> = m.node_set("Left").unwrap().iter().map(|&v| m.nodes[v][1].to_bits()).collect();
        s.sort();
        s.dedup();
        s.len()
    };
    assert!(left_duplicates > 0, "expected duplicated nodes on the left side");
}

/// Source: Liu & Sherman (1976), RCM minimizes bandwidth heuristically; a random
/// relabelling of a mesh has bandwidth ~N. Setup: RVE with cohesive elements, nodes
/// shuffled by a fixed permutation (LCG), then RCM. Expected: bandwidth after < 1/5 of the
/// scrambled one, the mesh is the same up to relabelling (coordinates of every cell's nodes
/// unchanged), and node sets follow their nodes.
#[test]
fn rcm_lowers_bandwidth_of_scrambled_mesh() {
    let (mut m, _) = insert_cohesive(&rve_mesh(20, 0.4, 2), &CohesiveConfig::default()).unwrap();
    add_boundary_sets(&mut m, &Rect::new(1.0, 1.0), 1e-12);
    let n = m.nodes.len();
    let mut perm: Vec<usize> = (0..n).collect();
    let mut s = 12345u64;
    for i in (1..n).rev() {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        perm.swap(i, (s >> 33) as usize % (i + 1));
    }
    apply_node_permutation(&mut m, &perm);
    let cell_coords = |m: &Mesh| -> Vec<Vec<[f64; 2]>> { m.cells.iter().map(|c| c.nodes().iter().map(|&v| m.nodes[v]).collect()).collect() };
    let before = cell_coords(&m);
    let scrambled = bandwidth(&m);
    let rep = renumber_rcm(&mut m);
    assert_eq!(rep.bandwidth_before, scrambled);
    assert!(rep.bandwidth_after * 5 < rep.bandwidth_before, "{rep:?}");
    assert_eq!(bandwidth(&m), rep.bandwidth_after);
    assert_eq!(cell_coords(&m), before);
    for &v in m.node_set("Left").unwrap() {
        assert_eq!(m.nodes[v][0], 0.0);
    }
}
