//! Matching nodes on opposite RVE edges for periodic boundary conditions (`mesh.periodic`):
//! particle outlines are paired with their periodic images where they meet the border, and
//! border node positions are collected per edge and mirrored between opposite edges, which the
//! mesher re-meshes with until both edges of each pair hold the same positions.
use crate::geometry::{perimeter, Point, Rect};

/// Positions of border points along each edge, sorted, coincident ones (within a tolerance)
/// merged: abscissae on Bottom and Top, heights on Left and Right. Corners are on two edges.
pub(crate) struct BorderSides {
    bottom: Vec<f64>,
    top: Vec<f64>,
    left: Vec<f64>,
    right: Vec<f64>,
}

/// See [`BorderSides::mirrored`].
const MERGE_FRACTION: f64 = 0.3;

/// Smaller gap from `v[i]` to its neighbours in the sorted list `v`.
fn local_spacing(v: &[f64], i: usize) -> f64 {
    let before = if i > 0 { v[i] - v[i - 1] } else { f64::INFINITY };
    let after = if i + 1 < v.len() { v[i + 1] - v[i] } else { f64::INFINITY };
    before.min(after)
}

/// The positions `fixed` (sorted; particle vertices, which are nodes in any case) plus those of
/// `a` and then `b` (each sorted) that are not within [`MERGE_FRACTION`] of their own list's
/// local spacing (or `tol`) of a position already taken.
fn merge_positions(fixed: &[f64], a: &[f64], b: &[f64], tol: f64) -> Vec<f64> {
    let mut out = fixed.to_vec();
    for list in [a, b] {
        for (j, &q) in list.iter().enumerate() {
            let i = out.partition_point(|&p| p < q);
            let gap = [i.checked_sub(1), (i < out.len()).then_some(i)].into_iter().flatten().map(|k| (out[k] - q).abs()).fold(f64::INFINITY, f64::min);
            if gap > tol.max(MERGE_FRACTION * local_spacing(list, j)) {
                out.insert(i, q);
            }
        }
    }
    out
}

fn sorted_within(mut v: Vec<f64>, tol: f64) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() <= tol);
    v
}

impl BorderSides {
    pub(crate) fn of(r: &Rect, pts: &[Point], tol: f64) -> BorderSides {
        let on = |axis: usize, at: f64, along: usize| sorted_within(pts.iter().filter(|p| p[axis] == at).map(|p| p[along]).collect(), tol);
        BorderSides { bottom: on(1, r.y0, 0), top: on(1, r.y1, 0), left: on(0, r.x0, 1), right: on(0, r.x1, 1) }
    }

    /// Opposite edges hold the same positions.
    pub(crate) fn is_periodic(&self, tol: f64) -> bool {
        let same = |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol);
        same(&self.bottom, &self.top) && same(&self.left, &self.right)
    }

    /// Each edge holds the `fixed` positions of both edges (particle vertices), and its own
    /// and the opposite edge's other positions, except one within [`MERGE_FRACTION`] of the
    /// local spacing of a position already taken: refinement placed both where it needed a
    /// node, so one serves both edges, and keeping both would make a sliver segment whose
    /// triangles refinement must split again.
    pub(crate) fn mirrored(self, fixed: &BorderSides, tol: f64) -> BorderSides {
        let union = |a: &[f64], b: &[f64]| sorted_within(a.iter().chain(b).copied().collect(), tol);
        let (fx, fy) = (union(&fixed.bottom, &fixed.top), union(&fixed.left, &fixed.right));
        let (x, y) = (merge_positions(&fx, &self.bottom, &self.top, tol), merge_positions(&fy, &self.left, &self.right, tol));
        BorderSides { bottom: x.clone(), top: x, left: y.clone(), right: y }
    }

    pub(crate) fn points(&self, r: &Rect) -> Vec<Point> {
        let mut pts: Vec<Point> = Vec::new();
        pts.extend(self.bottom.iter().map(|&x| [x, r.y0]));
        pts.extend(self.top.iter().map(|&x| [x, r.y1]));
        pts.extend(self.left.iter().map(|&y| [r.x0, y]));
        pts.extend(self.right.iter().map(|&y| [r.x1, y]));
        pts
    }
}

/// Prepares particle outlines for a periodic border.
///
/// First the vertices inside a stretch of outline that runs along the border are removed: they
/// only set the mesh density there, and a piece and its periodic image, being of different
/// sizes, place them differently; the border division and the mirroring set that density
/// for both edges alike. Then each remaining border vertex on the Left (Bottom) edge — where an
/// outline meets the border — and its nearest partner on the Right (Top) edge are put at one
/// height (abscissa), the Left (Bottom) one's, when they are mutually nearest and closer than a
/// quarter of the finer of the two particles' segment lengths: the two crossings of a particle
/// and its periodic image, which segmentation or clipping round differently. Corners are left
/// alone. Returns (vertices moved, vertices without a partner).
pub(crate) fn pair_border_vertices(polys: &mut [Vec<Point>], r: &Rect) -> (usize, usize) {
    let seg: Vec<f64> = polys.iter().map(|p| perimeter(p) / p.len() as f64).collect();
    for poly in polys.iter_mut() {
        let n = poly.len();
        let along_border = |a: &Point, b: &Point| (a[0] == b[0] && (a[0] == r.x0 || a[0] == r.x1)) || (a[1] == b[1] && (a[1] == r.y0 || a[1] == r.y1));
        let keep: Vec<bool> = (0..n).map(|i| !(along_border(&poly[(i + n - 1) % n], &poly[i]) && along_border(&poly[i], &poly[(i + 1) % n]) && !is_corner(&poly[i], r))).collect();
        let mut k = keep.iter();
        poly.retain(|_| *k.next().expect("one flag per vertex"));
    }
    let (mut moved, mut unpaired) = (0, 0);
    for (axis, lo, hi) in [(0, r.x0, r.x1), (1, r.y0, r.y1)] {
        let along = 1 - axis;
        let (alo, ahi) = if axis == 0 { (r.y0, r.y1) } else { (r.x0, r.x1) };
        let on = |at: f64| -> Vec<(usize, usize)> {
            let mut v = Vec::new();
            for (k, poly) in polys.iter().enumerate() {
                for (i, q) in poly.iter().enumerate() {
                    if q[axis] == at && q[along] != alo && q[along] != ahi {
                        v.push((k, i));
                    }
                }
            }
            v
        };
        let (minus, plus) = (on(lo), on(hi));
        let at = |polys: &[Vec<Point>], (k, i): (usize, usize)| polys[k][i][along];
        let nearest = |from: (usize, usize), among: &[(usize, usize)]| {
            among.iter().copied().min_by(|&a, &b| (at(polys, a) - at(polys, from)).abs().total_cmp(&(at(polys, b) - at(polys, from)).abs()))
        };
        let mut partner_of_plus = vec![false; plus.len()];
        let mut pairs = Vec::new();
        for &m in &minus {
            let Some(p) = nearest(m, &plus) else { continue };
            let close = (at(polys, m) - at(polys, p)).abs() <= 0.25 * seg[m.0].min(seg[p.0]);
            if close && nearest(p, &minus) == Some(m) {
                pairs.push((m, p));
                partner_of_plus[plus.iter().position(|&x| x == p).expect("p is in plus")] = true;
            }
        }
        unpaired += (minus.len() - pairs.len()) + partner_of_plus.iter().filter(|&&b| !b).count();
        for (m, p) in pairs {
            let y = at(polys, m);
            if polys[p.0][p.1][along] != y {
                polys[p.0][p.1][along] = y;
                moved += 1;
            }
        }
    }
    (moved, unpaired)
}

fn is_corner(p: &Point, r: &Rect) -> bool {
    (p[0] == r.x0 || p[0] == r.x1) && (p[1] == r.y0 || p[1] == r.y1)
}
