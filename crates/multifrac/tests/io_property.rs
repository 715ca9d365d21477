//! Property test of the mesh invariants under I/O: for random valid meshes (jittered grids,
//! random diagonals, cohesive elements on duplicated nodes, shuffled cell order, random
//! non-contiguous labels, random overlapping sets), write → read gives the identical mesh in
//! every format. A small deterministic generator (SplitMix64) keeps failures reproducible.
use std::collections::BTreeSet;

use multifrac::io::{parse_inp, parse_msh, read_vtu, write_inp, write_msh, write_vtu};
use multifrac::mesh::{Cell, Mesh};
use multifrac::voigt::Plane;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Distinct random labels in 1..=10^9.
fn labels(rng: &mut Rng, n: usize) -> Vec<u64> {
    let mut seen = BTreeSet::new();
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let l = 1 + rng.next() % 1_000_000_000;
        if seen.insert(l) {
            out.push(l);
        }
    }
    out
}

fn random_subset(rng: &mut Rng, n: usize) -> Vec<usize> {
    let mut s: Vec<usize> = (0..n).filter(|_| rng.below(3) == 0).collect();
    if s.is_empty() {
        s.push(rng.below(n));
    }
    s
}

fn random_mesh(rng: &mut Rng) -> Mesh {
    let (nx, ny) = (1 + rng.below(5), 1 + rng.below(5));
    let h = 0.1 + 10.0 * rng.unit();
    let (x0, y0) = (1e3 * (rng.unit() - 0.5), 1e3 * (rng.unit() - 0.5));
    let mut nodes = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            // Jitter below h/5 keeps every grid triangle counter-clockwise and well shaped.
            let jx = 0.2 * h * (rng.unit() - 0.5);
            let jy = 0.2 * h * (rng.unit() - 0.5);
            nodes.push([x0 + i as f64 * h + jx, y0 + j as f64 * h + jy]);
        }
    }
    let id = |i: usize, j: usize| j * (nx + 1) + i;
    let mut cells = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if rng.below(2) == 0 {
                cells.extend([Cell::Tri3([a, b, c]), Cell::Tri3([a, c, d])]);
            } else {
                cells.extend([Cell::Tri3([a, b, d]), Cell::Tri3([b, c, d])]);
            }
        }
    }
    // Cohesive elements on random triangle edges: bottom face a→b, top face on new duplicates.
    for _ in 0..rng.below(4) {
        let Cell::Tri3(t) = cells[rng.below(cells.len())] else { continue };
        let k = rng.below(3);
        let (a, b) = (t[k], t[(k + 1) % 3]);
        nodes.extend([nodes[b], nodes[a]]);
        let n = nodes.len();
        cells.push(Cell::Cohesive4([a, b, n - 2, n - 1]));
    }
    for k in (1..cells.len()).rev() {
        cells.swap(k, rng.below(k + 1));
    }
    let mut mesh = Mesh { node_labels: labels(rng, nodes.len()), cell_labels: labels(rng, cells.len()), nodes, cells, ..Mesh::default() };
    let names = ["Left", "Top Row", "phase_2", "CZ-1", "a.b"];
    for name in names.iter().take(rng.below(4)) {
        let s = random_subset(rng, mesh.num_nodes());
        mesh.node_sets.insert(name.to_string(), s);
    }
    for name in names.iter().rev().take(rng.below(4)) {
        let s = random_subset(rng, mesh.num_cells());
        mesh.element_sets.insert(name.to_string(), s);
    }
    mesh
}

// Source: the round-trip contract of the mesh formats (mesh invariants). Setup: 300
// random meshes (seeded). Expected: each is valid without warnings, and .inp (both planes),
// .msh and .vtu give back exactly the same Mesh (bit-equal coordinates, same order, labels,
// sets) — exact because coordinates are written in shortest round-trip form.
#[test]
fn random_meshes_round_trip_in_every_format() {
    let mut rng = Rng(20240601);
    let vtu = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_property.vtu");
    for case in 0..300 {
        let mesh = random_mesh(&mut rng);
        assert_eq!(mesh.validate().unwrap(), vec![], "case {case}");
        for plane in [Plane::Strain, Plane::Stress] {
            let mut buf = Vec::new();
            write_inp(&mesh, plane, &mut buf).unwrap();
            let back = parse_inp(std::str::from_utf8(&buf).unwrap(), "p.inp").unwrap();
            assert_eq!(back.mesh, mesh, "inp case {case}");
            assert_eq!(back.plane, Some(plane));
        }
        let mut buf = Vec::new();
        write_msh(&mesh, &mut buf).unwrap();
        assert_eq!(parse_msh(std::str::from_utf8(&buf).unwrap(), "p.msh").unwrap().mesh, mesh, "msh case {case}");
        let all: Vec<usize> = (0..mesh.num_cells()).collect();
        write_vtu(&vtu, &mesh, &all, &[], &[]).unwrap();
        assert_eq!(read_vtu(&vtu).unwrap().mesh, mesh, "vtu case {case}");
    }
}
