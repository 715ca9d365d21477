//! Case II import of shapes that are not full rectangles (issue 33): an L-panel (one quadrant
//! removed: no node at the top-right corner of its bounding box), a notched beam and a disk
//! with a hole (no node at any bounding-box corner). Each mesh is built here as a structured
//! grid, written as Abaqus `.inp` or Gmsh 2.2 `.msh` text, and imported with a `CZ` band.
mod common;
use common::*;
use multifrac::mesh::{Cell, Mesh};
use multifrac::voigt::Plane;
use multifrac_pre::cohesive::CohesiveConfig;
use multifrac_pre::mesher::MeshConfig;
use multifrac_pre::pipeline::*;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac-pre-import-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// A triangle mesh given as nodes, triangles (node indices, counter-clockwise) and sets.
struct Grid {
    nodes: Vec<[f64; 2]>,
    tris: Vec<[usize; 3]>,
    elsets: BTreeMap<String, Vec<usize>>,
    nsets: BTreeMap<String, Vec<usize>>,
}

impl Grid {
    /// The `nx × ny` squares of side `h` for which `keep(i, j)`, each split along its
    /// lower-left → upper-right diagonal; nodes used by no kept square are left out.
    fn squares(nx: usize, ny: usize, h: f64, keep: impl Fn(usize, usize) -> bool) -> (Grid, Vec<(usize, usize)>) {
        let mut index = vec![usize::MAX; (nx + 1) * (ny + 1)];
        let mut g = Grid { nodes: Vec::new(), tris: Vec::new(), elsets: BTreeMap::new(), nsets: BTreeMap::new() };
        let mut node = |i: usize, j: usize, g: &mut Grid| {
            let k = j * (nx + 1) + i;
            if index[k] == usize::MAX {
                index[k] = g.nodes.len();
                g.nodes.push([i as f64 * h, j as f64 * h]);
            }
            index[k]
        };
        let mut square_of = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                if keep(i, j) {
                    let (a, b, c, d) = (node(i, j, &mut g), node(i + 1, j, &mut g), node(i + 1, j + 1, &mut g), node(i, j + 1, &mut g));
                    g.tris.push([a, b, c]);
                    g.tris.push([a, c, d]);
                    square_of.push((i, j));
                    square_of.push((i, j));
                }
            }
        }
        (g, square_of)
    }

    fn nodes_where(&self, f: impl Fn([f64; 2]) -> bool) -> Vec<usize> {
        (0..self.nodes.len()).filter(|&n| f(self.nodes[n])).collect()
    }

    /// Abaqus text: CPS3 triangles, labels from 1.
    fn inp(&self) -> String {
        let mut s = String::from("*Node\n");
        for (k, p) in self.nodes.iter().enumerate() {
            s += &format!("{}, {:?}, {:?}\n", k + 1, p[0], p[1]);
        }
        s += "*Element, type=CPS3\n";
        for (k, t) in self.tris.iter().enumerate() {
            s += &format!("{}, {}, {}, {}\n", k + 1, t[0] + 1, t[1] + 1, t[2] + 1);
        }
        for (kw, sets) in [("Elset, elset", &self.elsets), ("Nset, nset", &self.nsets)] {
            for (name, members) in sets {
                s += &format!("*{kw}={name}\n");
                for chunk in members.chunks(8) {
                    s += &chunk.iter().map(|m| (m + 1).to_string()).collect::<Vec<_>>().join(", ");
                    s += "\n";
                }
            }
        }
        s
    }

    /// Gmsh 2.2 text as Gmsh writes it: one copy of a triangle per physical surface group it
    /// is in, every element numbered in file order; node sets as line elements (type 1) along
    /// consecutive members, as Gmsh writes a physical curve.
    fn msh22(&self) -> String {
        let e: Vec<&String> = self.elsets.keys().collect();
        let n: Vec<&String> = self.nsets.keys().collect();
        let mut s = format!("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n{}\n", e.len() + n.len());
        for (k, name) in n.iter().enumerate() {
            s += &format!("1 {} \"{name}\"\n", k + 1);
        }
        for (k, name) in e.iter().enumerate() {
            s += &format!("2 {} \"{name}\"\n", n.len() + k + 1);
        }
        s += &format!("$EndPhysicalNames\n$Nodes\n{}\n", self.nodes.len());
        for (k, p) in self.nodes.iter().enumerate() {
            s += &format!("{} {:?} {:?} 0\n", k + 1, p[0], p[1]);
        }
        let mut rows = Vec::new();
        for (k, name) in n.iter().enumerate() {
            for w in self.nsets[*name].windows(2) {
                rows.push(format!("1 2 {} 1 {} {}", k + 1, w[0] + 1, w[1] + 1));
            }
        }
        for (t, tri) in self.tris.iter().enumerate() {
            for (k, name) in e.iter().enumerate() {
                if self.elsets[*name].contains(&t) {
                    rows.push(format!("2 2 {} 1 {} {} {}", n.len() + k + 1, tri[0] + 1, tri[1] + 1, tri[2] + 1));
                }
            }
        }
        s += &format!("$EndNodes\n$Elements\n{}\n", rows.len());
        for (k, r) in rows.iter().enumerate() {
            s += &format!("{} {r}\n", k + 1);
        }
        s + "$EndElements\n"
    }
}

fn import(file: &str, text: &str) -> PrepOutput {
    let path = tmp(file);
    std::fs::write(&path, text).unwrap();
    run(&PrepConfig { source: Source::Import { path }, mesh: MeshConfig::new(1.0), cohesive: Some(CohesiveConfig::default()), renumber: true }).unwrap()
}

/// Nodes of `m` satisfying `f`, counted from the coordinates alone.
fn count(m: &Mesh, f: impl Fn([f64; 2]) -> bool) -> usize {
    m.nodes.iter().filter(|p| f(**p)).count()
}

/// The written mesh reads back as it is (the import used to fail here, on an empty set).
fn round_trips(m: &Mesh, name: &str) {
    let path = tmp(name);
    export_mesh(&path, m, Plane::Stress).unwrap();
    assert_eq!(&multifrac::io::read_mesh(&path).unwrap().mesh, m);
}

/// Edges shared by two triangles of which at least one is in `zone` (the rule of the
/// insertion), counted on the input grid.
fn zone_edges(g: &Grid, zone: &[usize]) -> usize {
    let mut edges: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
    for (t, tri) in g.tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            edges.entry((a.min(b), a.max(b))).or_default().push(t);
        }
    }
    edges.values().filter(|ts| ts.len() == 2 && ts.iter().any(|t| zone.contains(t))).count()
}

// Source: issue 33 (Winkler's L-panel refused with "node set 'BottomRight' is empty") and the
// boundary-set rule (a set only where it has members; sets from the file kept). Setup: 500 mm
// square on an 8 × 8 grid of 62.5 mm squares with the top-right quadrant removed (96
// triangles), `CZ` = the 4 squares left of the re-entrant corner (row y ∈ [187.5, 250]), sets
// `Concrete` (all) and `CZ`, file node sets `Left` (only y ≤ 250, not the bounding-box side) and
// `Fixed` (bottom, x ≤ 250), written as Gmsh 2.2 (CZ triangles twice, as Gmsh writes a surface
// in two groups). Expected, counted by hand: 96 triangles; cohesive elements = the 16 grid
// edges touching the band (4 diagonals, 3 + 1 vertical, 4 + 4 horizontal); nodes 65 + 3 × 8
// copies = 89; no `TopRight` (no node at (500, 500)); `BottomLeft`, `BottomRight`, `TopLeft`
// present with the nodes at those points; `Top`, `Right`, `Bottom` hold exactly the nodes on
// y = 500, x = 500, y = 0 (counted from coordinates); `Left` and `Fixed` kept as the file gave
// them (on x = 0 with y ≤ 250 / y = 0 with x ≤ 250, every copy included).
#[test]
fn l_panel_imports_from_gmsh22() {
    let h = 62.5;
    let (mut g, square) = Grid::squares(8, 8, h, |i, j| i < 4 || j < 4);
    let cz: Vec<usize> = (0..g.tris.len()).filter(|&t| square[t].1 == 3 && square[t].0 < 4).collect();
    assert_eq!((g.tris.len(), cz.len(), g.nodes.len()), (96, 8, 65));
    assert_eq!(zone_edges(&g, &cz), 16);
    g.elsets.insert("Concrete".into(), (0..g.tris.len()).collect());
    g.elsets.insert("CZ".into(), cz);
    let mut left = g.nodes_where(|p| p[0] == 0.0 && p[1] <= 250.0);
    left.sort_by(|&a, &b| g.nodes[a][1].total_cmp(&g.nodes[b][1]));
    let mut fixed = g.nodes_where(|p| p[1] == 0.0 && p[0] <= 250.0);
    fixed.sort_by(|&a, &b| g.nodes[a][0].total_cmp(&g.nodes[b][0]));
    g.nsets.insert("Left".into(), left);
    g.nsets.insert("Fixed".into(), fixed);
    let out = import("l_panel.msh", &g.msh22());
    let m = &out.mesh;
    let report = out.cohesive.unwrap();
    assert_eq!((report.zone_elements, report.cohesive, report.adhesive), (8, 16, 0));
    assert_eq!(m.cells.iter().filter(|c| matches!(c, Cell::Tri3(_))).count(), 96);
    assert_eq!(m.num_nodes(), 89);
    assert!(m.node_set("TopRight").is_none(), "{:?}", m.node_sets.keys());
    for (name, at) in [("BottomLeft", [0.0, 0.0]), ("BottomRight", [500.0, 0.0]), ("TopLeft", [0.0, 500.0])] {
        let set = m.node_set(name).unwrap_or_else(|| panic!("no {name}"));
        assert!(!set.is_empty() && set.iter().all(|&n| m.nodes[n] == at), "{name}");
        assert_eq!(set.len(), count(m, |p| p == at), "{name}");
    }
    for (name, on) in [("Top", (1, 500.0)), ("Right", (0, 500.0)), ("Bottom", (1, 0.0))] {
        let set = m.node_set(name).unwrap();
        assert_eq!(set.len(), count(m, |p| p[on.0] == on.1), "{name}");
        assert!(set.iter().all(|&n| m.nodes[n][on.0] == on.1), "{name}");
    }
    let left = m.node_set("Left").unwrap();
    assert_eq!(left.len(), count(m, |p| p[0] == 0.0 && p[1] <= 250.0));
    assert!(left.len() < count(m, |p| p[0] == 0.0), "Left replaced by the bounding-box side");
    assert_eq!(m.node_set("Fixed").unwrap().len(), count(m, |p| p[1] == 0.0 && p[0] <= 250.0));
    assert!((set_area(m, "Concrete") - 0.75 * 500.0 * 500.0).abs() < 1e-6);
    round_trips(m, "l_panel_out.inp");
}

// Source: issue 33 (a notched beam imports). Setup: 16 × 4 unit squares with the two bottom
// squares at mid-span removed (a notch 2 wide, 1 deep: 124 triangles), `CZ` = the 6 squares
// above the notch, file node sets `Supports` (the two bottom corners) and `Load` (top
// mid-span node), Abaqus `.inp`. Expected: cohesive elements = grid edges touching the band,
// counted on the input (zone_edges); `Supports` and `Load` kept (2 and 1 nodes: none is in the
// band); all four corner sets present (the bounding box corners are nodes); `Bottom` = the
// nodes on y = 0 only (not the notch tip at y = 1).
#[test]
fn notched_beam_imports_from_inp() {
    let (mut g, square) = Grid::squares(16, 4, 1.0, |i, j| !(j == 0 && (i == 7 || i == 8)));
    assert_eq!(g.tris.len(), 124);
    let cz: Vec<usize> = (0..g.tris.len()).filter(|&t| square[t].1 >= 1 && (square[t].0 == 7 || square[t].0 == 8)).collect();
    let expected = zone_edges(&g, &cz);
    // By hand: 6 diagonals, 3 middle verticals + 2 × 3 side verticals, 2 × 2 interior
    // horizontals + 2 on the notch roof (boundary, not shared) … + 0 on top: 6 + 9 + 4 = 19.
    assert_eq!(expected, 19);
    g.elsets.insert("Beam".into(), (0..g.tris.len()).collect());
    g.elsets.insert("CZ".into(), cz);
    g.nsets.insert("Supports".into(), g.nodes_where(|p| p[1] == 0.0 && (p[0] == 0.0 || p[0] == 16.0)));
    g.nsets.insert("Load".into(), g.nodes_where(|p| p == [8.0, 4.0]));
    let out = import("notched.inp", &g.inp());
    let m = &out.mesh;
    assert_eq!(out.cohesive.unwrap().cohesive, expected);
    assert_eq!(m.node_set("Supports").unwrap().len(), 2);
    assert_eq!(m.node_set("Load").unwrap().len(), count(m, |p| p == [8.0, 4.0]));
    for name in ["BottomLeft", "BottomRight", "TopRight", "TopLeft"] {
        assert_eq!(m.node_set(name).map(<[usize]>::len), Some(1), "{name}");
    }
    let bottom = m.node_set("Bottom").unwrap();
    assert_eq!(bottom.len(), count(m, |p| p[1] == 0.0));
    assert_eq!(bottom.len(), 16, "17 grid nodes on y = 0 less the notch's middle one");
    round_trips(m, "notched_out.msh");
}

// Source: issue 33 (a disk with a hole imports). Setup: annulus r ∈ [0.3, 1] on 3 rings × 24
// sectors (144 triangles; a node at θ = 0, 90°, 180°, 270° on the outer circle, where cos and
// sin are exactly ±1), `CZ` = the two sectors either side of θ = 0, `.inp`. Expected: no
// corner set at all (no node at a bounding-box corner); `Left`, `Top`, `Bottom` = the one outer
// node at (−1, 0), (·, 1), (·, −1); `Right` = the 3 copies at (1, 0) (the node is only in band
// triangles: one of sector 0, two of sector 23);
// cohesive elements = the grid edges touching the band (zone_edges; by hand 2 × 3 diagonals,
// 3 radial edges between the two sectors + 2 × 3 at the band's sides, 2 × 2 ring edges:
// 6 + 9 + 4 = 19).
#[test]
fn disk_with_hole_imports() {
    let (nr, nt) = (3, 24);
    let mut g = Grid { nodes: Vec::new(), tris: Vec::new(), elsets: BTreeMap::new(), nsets: BTreeMap::new() };
    for r in 0..=nr {
        let rad = 0.3 + 0.7 * (r as f64 / nr as f64);
        for k in 0..nt {
            let th = 2.0 * std::f64::consts::PI * k as f64 / nt as f64;
            g.nodes.push([rad * th.cos(), rad * th.sin()]);
        }
    }
    let id = |r: usize, k: usize| r * nt + k % nt;
    let mut cz = Vec::new();
    for r in 0..nr {
        for k in 0..nt {
            if k == 0 || k == nt - 1 {
                cz.extend([g.tris.len(), g.tris.len() + 1]);
            }
            g.tris.push([id(r, k), id(r + 1, k), id(r + 1, k + 1)]);
            g.tris.push([id(r, k), id(r + 1, k + 1), id(r, k + 1)]);
        }
    }
    assert_eq!(zone_edges(&g, &cz), 19);
    g.elsets.insert("Phase1".into(), (0..g.tris.len()).collect());
    g.elsets.insert("CZ".into(), cz);
    let out = import("disk.inp", &g.inp());
    let m = &out.mesh;
    assert_eq!(out.cohesive.unwrap().cohesive, 19);
    for name in ["BottomLeft", "BottomRight", "TopRight", "TopLeft"] {
        assert!(m.node_set(name).is_none(), "{name} should not exist");
    }
    assert_eq!(m.node_set("Left").unwrap().len(), 1);
    assert_eq!(m.node_set("Top").unwrap().len(), 1);
    assert_eq!(m.node_set("Bottom").unwrap().len(), 1);
    let right = m.node_set("Right").unwrap();
    assert_eq!(right.len(), count(m, |p| p == [1.0, 0.0]));
    assert_eq!(right.len(), 3, "one copy per band triangle at (1, 0): one of sector 0, two of sector 23");
    round_trips(m, "disk_out.inp");
}
