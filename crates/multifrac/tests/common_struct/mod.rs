//! Test support for the structural benchmarks: structured triangle grids split along one grid
//! line into two bodies whose facing nodes are duplicated; the split is joined by `Cohesive4`
//! elements where it is bonded and left free (a notch or pre-crack) elsewhere. Built here,
//! independently of the preprocessor, so that there is exactly one crack path.
#![allow(dead_code)]
use multifrac::mesh::{Cell, Mesh};

/// Which grid line the two bodies meet on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Split {
    /// The vertical line `x = xs[i]` (the left body is the cohesive bottom face).
    Vertical(usize),
    /// The horizontal line `y = ys[j]` (the lower body is the cohesive bottom face).
    Horizontal(usize),
}

/// A split grid: the mesh (element sets `Bulk` and `Interface`) and, per node, whether it is the
/// copy that belongs to the far body (right of a vertical split, above a horizontal one).
pub struct SplitGrid {
    pub mesh: Mesh,
    pub far_copy: Vec<bool>,
}

impl SplitGrid {
    /// Nodes within `tol` of `p` (both copies on the split line).
    pub fn nodes_at(&self, p: [f64; 2], tol: f64) -> Vec<usize> {
        self.nodes_where(|q| (q[0] - p[0]).abs() <= tol && (q[1] - p[1]).abs() <= tol)
    }

    /// Nodes whose coordinates satisfy `f`, sorted.
    pub fn nodes_where(&self, f: impl Fn([f64; 2]) -> bool) -> Vec<usize> {
        (0..self.mesh.num_nodes()).filter(|&n| f(self.mesh.nodes[n])).collect()
    }
}

/// Grid lines `xs × ys` (increasing), each cell split into two counter-clockwise triangles
/// (alternating diagonals); nodes on the `split` line are duplicated, and every split segment
/// whose midpoint coordinate along the line satisfies `bonded` gets one `Cohesive4`.
pub fn split_grid(xs: &[f64], ys: &[f64], split: Split, bonded: impl Fn(f64) -> bool) -> SplitGrid {
    let (nx, ny) = (xs.len(), ys.len());
    let mut mesh = Mesh::default();
    let mut far_copy = Vec::new();
    let mut index = vec![[usize::MAX; 2]; nx * ny];
    for j in 0..ny {
        for i in 0..nx {
            let on_line = match split {
                Split::Vertical(s) => i == s,
                Split::Horizontal(s) => j == s,
            };
            let copies = if on_line { 2 } else { 1 };
            for (copy, slot) in index[j * nx + i].iter_mut().enumerate().take(copies) {
                *slot = mesh.nodes.len();
                mesh.nodes.push([xs[i], ys[j]]);
                far_copy.push(copy == 1);
            }
        }
    }
    // Node (i, j) as seen from the cell with lower-left corner (ci, cj).
    let node = |i: usize, j: usize, ci: usize, cj: usize| -> usize {
        let far = match split {
            Split::Vertical(s) => ci >= s,
            Split::Horizontal(s) => cj >= s,
        };
        let [near_id, far_id] = index[j * nx + i];
        if far && far_id != usize::MAX {
            far_id
        } else {
            near_id
        }
    };
    for cj in 0..ny - 1 {
        for ci in 0..nx - 1 {
            let (a, b, c, d) = (node(ci, cj, ci, cj), node(ci + 1, cj, ci, cj), node(ci + 1, cj + 1, ci, cj), node(ci, cj + 1, ci, cj));
            if (ci + cj) % 2 == 0 {
                mesh.cells.push(Cell::Tri3([a, b, c]));
                mesh.cells.push(Cell::Tri3([a, c, d]));
            } else {
                mesh.cells.push(Cell::Tri3([a, b, d]));
                mesh.cells.push(Cell::Tri3([b, c, d]));
            }
        }
    }
    let bulk = mesh.cells.len();
    match split {
        Split::Vertical(s) => {
            for j in 0..ny - 1 {
                if bonded(0.5 * (ys[j] + ys[j + 1])) {
                    let (lo, hi) = (index[j * nx + s], index[(j + 1) * nx + s]);
                    // Bottom face on the left body running downwards: normal +x.
                    mesh.cells.push(Cell::Cohesive4([hi[0], lo[0], lo[1], hi[1]]));
                }
            }
        }
        Split::Horizontal(s) => {
            for i in 0..nx - 1 {
                if bonded(0.5 * (xs[i] + xs[i + 1])) {
                    let (l, r) = (index[s * nx + i], index[s * nx + i + 1]);
                    mesh.cells.push(Cell::Cohesive4([l[0], r[0], r[1], l[1]]));
                }
            }
        }
    }
    mesh.node_labels = (1..=mesh.nodes.len() as u64).collect();
    mesh.cell_labels = (1..=mesh.cells.len() as u64).collect();
    mesh.element_sets.insert("Bulk".into(), (0..bulk).collect());
    mesh.element_sets.insert("Interface".into(), (bulk..mesh.cells.len()).collect());
    SplitGrid { mesh, far_copy }
}

/// Grid coordinates on `[0, length]` with spacing `h0` at 0 growing by `ratio` per cell up to
/// `h_max`; all spacings are scaled by one factor so that the last line falls on `length`.
pub fn graded(length: f64, h0: f64, ratio: f64, h_max: f64) -> Vec<f64> {
    let mut steps = Vec::new();
    let (mut sum, mut h) = (0.0, h0);
    while sum < length * (1.0 - 1e-12) {
        steps.push(h);
        sum += h;
        h = (h * ratio).min(h_max);
    }
    let mut x = vec![0.0];
    for s in steps {
        x.push(x.last().unwrap() + s * length / sum);
    }
    x
}

/// Uniform grid coordinates `[0, length]` in `n` cells.
pub fn uniform(length: f64, n: usize) -> Vec<f64> {
    (0..=n).map(|k| length * k as f64 / n as f64).collect()
}

/// Notched three-point-bending beam: span `span` (supports at the bottom ends), depth `depth`,
/// a zero-width notch of depth `notch` at mid-span and the ligament above it bonded by cohesive
/// elements. Square cells of size `h` within `fine` of mid-span, then growing by `ratio` to `h_max`;
/// the top row is halved `top_halvings` times (the compressed hinge at the top is the last part
/// of the ligament to open, and a coarse row there leaves un-separated ligament).
/// Node sets: `Supports`, `Pin` (left support), `Load` (both copies of the top mid-span node).
#[allow(clippy::too_many_arguments)]
pub fn notched_beam(span: f64, depth: f64, notch: f64, h: f64, fine: f64, ratio: f64, h_max: f64, top_halvings: u32) -> SplitGrid {
    let half = span / 2.0;
    let n_fine = (fine / h).round() as usize;
    let mut outer = graded(half - n_fine as f64 * h, h * ratio, ratio, h_max);
    let right: Vec<f64> = (0..=n_fine).map(|k| k as f64 * h).chain(outer.drain(1..).map(|v| v + n_fine as f64 * h)).collect();
    let mut xs: Vec<f64> = right.iter().rev().map(|v| half - v).collect();
    xs.extend(right.iter().skip(1).map(|v| half + v));
    xs[0] = 0.0;
    let ny = (depth / h).round() as usize;
    let mut ys = uniform(depth - h, ny - 1);
    ys.extend((1..=top_halvings).map(|m| depth - h / 2f64.powi(m as i32)));
    ys.push(depth);
    let s = right.len() - 1;
    let mut g = split_grid(&xs, &ys, Split::Vertical(s), |y| y > notch);
    let tol = 1e-9 * span;
    let supports = g.nodes_where(|p| p[1].abs() <= tol && (p[0].abs() <= tol || (p[0] - span).abs() <= tol));
    let pin = g.nodes_at([0.0, 0.0], tol);
    let load = g.nodes_at([half, depth], tol);
    g.mesh.node_sets.insert("Supports".into(), supports);
    g.mesh.node_sets.insert("Pin".into(), pin);
    g.mesh.node_sets.insert("Load".into(), load);
    g
}

/// The `(displacement, load)` rows of `dir/load_displacement.csv`, the origin included.
pub fn load_displacement_curve(dir: &std::path::Path) -> Vec<(f64, f64)> {
    std::fs::read_to_string(dir.join("load_displacement.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[2], v[3])
        })
        .collect()
}

/// Petersson's notched beam (code_aster SSNP166): the ligament's exponential cohesive law and
/// the checks of a computed `(deflection, load)` curve against the published values and the
/// energy identity, shared by the displacement-, force- and CMOD-control tests.
pub mod petersson {
    /// Cohesive strength σ_c [MPa], fracture energy G_c [N/mm] (tail area), initial stiffness
    /// K0 [N/mm³], thickness b [mm], ligament length [mm].
    pub const SIGMA_C: f64 = 3.3;
    pub const G_C: f64 = 0.137;
    pub const K0: f64 = 1e5;
    pub const B: f64 = 50.0;
    pub const LIGAMENT: f64 = 100.0;

    /// Linear interpolation of the curve `(δ, P)` at `d`.
    pub fn load_at(curve: &[(f64, f64)], d: f64) -> f64 {
        let k = curve.iter().position(|p| p.0 >= d).expect("curve reaches d");
        let ((d0, p0), (d1, p1)) = (curve[k - 1], curve[k]);
        p0 + (p1 - p0) * (d - d0) / (d1 - d0)
    }

    /// Peak and the loads at δ = 0.365 and 0.607 mm against SSNP166 / Petersson (778, 778,
    /// 592 N) within 2.5 %; returns the peak.
    pub fn check_published_points(curve: &[(f64, f64)]) -> f64 {
        let peak = curve.iter().map(|p| p.1).fold(0.0, f64::max);
        let (p1, p2) = (load_at(curve, 0.365), load_at(curve, 0.607));
        println!("peak {peak:.1} N, P(0.365) = {p1:.1} N, P(0.607) = {p2:.1} N");
        for (what, got, reference) in [("peak", peak, 778.0), ("P(0.365 mm)", p1, 778.0), ("P(0.607 mm)", p2, 592.0)] {
            assert!((got / reference - 1.0).abs() < 0.025, "{what} = {got:.1} N, code_aster/Petersson {reference} N");
        }
        peak
    }

    /// The energy identity: the external work ∫P dδ (trapezoids) plus the power-law tail past
    /// the last point, P ∝ δ^−n fitted on the last two (n > 1.5 required), equals
    /// (G_c + σ_c²/(2K0))·b·ligament within 2 %.
    pub fn check_energy_identity(curve: &[(f64, f64)]) {
        let work: f64 = curve.windows(2).map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0)).sum();
        let ((da, pa), (db, pb)) = (curve[curve.len() - 2], curve[curve.len() - 1]);
        let n = (pa / pb).ln() / (db / da).ln();
        assert!(n > 1.5, "tail exponent {n}");
        let tail = pb * db / (n - 1.0);
        let expected = (G_C + SIGMA_C * SIGMA_C / (2.0 * K0)) * B * LIGAMENT;
        println!("work {work:.2} + tail {tail:.2} (n = {n:.2}) vs G_c·area {expected:.2}");
        assert!(((work + tail) / expected - 1.0).abs() < 0.02, "external work {:.2} vs {expected:.2}", work + tail);
    }
}
