//! Plane polygons (particle outlines): area, centroid, containment, hull, simplification,
//! clipping and distances. Polygons are closed implicitly (last vertex connects to the first).

/// A point `[x, y]`.
pub type Point = [f64; 2];

/// Axis-aligned rectangle `[x0, y0] – [x1, y1]`, the RVE or specimen outline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    /// Rectangle `[0, w] × [0, h]`.
    pub fn new(width: f64, height: f64) -> Self {
        Rect { x0: 0.0, y0: 0.0, x1: width, y1: height }
    }
    pub fn width(&self) -> f64 {
        self.x1 - self.x0
    }
    pub fn height(&self) -> f64 {
        self.y1 - self.y0
    }
    pub fn area(&self) -> f64 {
        self.width() * self.height()
    }
    pub fn contains(&self, p: Point) -> bool {
        p[0] >= self.x0 && p[0] <= self.x1 && p[1] >= self.y0 && p[1] <= self.y1
    }
}

/// Signed area (positive for counter-clockwise).
pub fn signed_area(poly: &[Point]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        * 0.5
}

/// Area centroid of a simple polygon.
pub fn centroid(poly: &[Point]) -> Point {
    let n = poly.len();
    let a = signed_area(poly);
    let (mut cx, mut cy) = (0.0, 0.0);
    for i in 0..n {
        let (p, q) = (poly[i], poly[(i + 1) % n]);
        let w = p[0] * q[1] - q[0] * p[1];
        cx += (p[0] + q[0]) * w;
        cy += (p[1] + q[1]) * w;
    }
    [cx / (6.0 * a), cy / (6.0 * a)]
}

/// Makes the polygon counter-clockwise.
pub fn make_ccw(poly: &mut [Point]) {
    if signed_area(poly) < 0.0 {
        poly.reverse();
    }
}

/// Even–odd point-in-polygon test.
pub fn contains(poly: &[Point], p: Point) -> bool {
    let n = poly.len();
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (poly[i], poly[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// Bounding box `[xmin, ymin, xmax, ymax]`.
pub fn bbox(poly: &[Point]) -> [f64; 4] {
    poly.iter().fold([f64::MAX, f64::MAX, f64::MIN, f64::MIN], |b, p| [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])])
}

fn cross(o: Point, a: Point, b: Point) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Convex hull (Andrew's monotone chain), counter-clockwise, collinear points dropped.
pub fn convex_hull(points: &[Point]) -> Vec<Point> {
    let mut pts: Vec<Point> = points.to_vec();
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut hull: Vec<Point> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Point>> = if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Distance from `p` to segment `a–b`.
pub fn point_segment_distance(p: Point, a: Point, b: Point) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 { (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let q = [a[0] + t * d[0] - p[0], a[1] + t * d[1] - p[1]];
    (q[0] * q[0] + q[1] * q[1]).sqrt()
}

fn segments_intersect(a: Point, b: Point, c: Point, d: Point) -> bool {
    let d1 = cross(c, d, a);
    let d2 = cross(c, d, b);
    let d3 = cross(a, b, c);
    let d4 = cross(a, b, d);
    ((d1 > 0.0) != (d2 > 0.0)) && ((d3 > 0.0) != (d4 > 0.0))
}

/// Smallest distance between two polygons' boundaries; 0 when they intersect or one
/// contains the other; infinite when either is empty (a particle clipped away entirely).
pub fn polygon_distance(p: &[Point], q: &[Point]) -> f64 {
    if p.is_empty() || q.is_empty() {
        return f64::INFINITY;
    }
    if contains(q, p[0]) || contains(p, q[0]) {
        return 0.0;
    }
    let mut best = f64::MAX;
    for i in 0..p.len() {
        let (a, b) = (p[i], p[(i + 1) % p.len()]);
        for j in 0..q.len() {
            let (c, d) = (q[j], q[(j + 1) % q.len()]);
            if segments_intersect(a, b, c, d) {
                return 0.0;
            }
            best = best.min(point_segment_distance(a, c, d)).min(point_segment_distance(c, a, b));
        }
    }
    best
}

/// Douglas–Peucker simplification of a closed polygon: drops vertices closer than `tol`
/// to the chord of their neighbours. Vertex 0 and the vertex farthest from it anchor the two
/// chains; a result with fewer than 3 vertices falls back to the input.
pub fn simplify(poly: &[Point], tol: f64) -> Vec<Point> {
    let n = poly.len();
    if n <= 4 || tol <= 0.0 {
        return poly.to_vec();
    }
    // Anchor at vertex 0 and the vertex farthest from it.
    let far = (1..n).max_by(|&i, &j| dist2(poly[0], poly[i]).total_cmp(&dist2(poly[0], poly[j]))).unwrap_or(n / 2);
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[far] = true;
    dp(poly, 0, far, tol, &mut keep);
    dp(poly, far, n, tol, &mut keep);
    let out: Vec<Point> = (0..n).filter(|&i| keep[i]).map(|i| poly[i]).collect();
    if out.len() < 3 {
        poly.to_vec()
    } else {
        out
    }
}

fn dist2(a: Point, b: Point) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// Recursive Douglas–Peucker on the chain `i..=j` (index `j == n` means vertex 0).
fn dp(poly: &[Point], i: usize, j: usize, tol: f64, keep: &mut [bool]) {
    if j <= i + 1 {
        return;
    }
    let n = poly.len();
    let (a, b) = (poly[i], poly[j % n]);
    let (mut worst, mut k) = (0.0, i);
    for (m, &p) in poly.iter().enumerate().take(j).skip(i + 1) {
        let d = point_segment_distance(p, a, b);
        if d > worst {
            worst = d;
            k = m;
        }
    }
    if worst > tol {
        keep[k] = true;
        dp(poly, i, k, tol, keep);
        dp(poly, k, j, tol, keep);
    }
}

/// Sutherland–Hodgman clip of a polygon to a rectangle. Returns the clipped polygon
/// (empty when nothing remains).
pub fn clip_to_rect(poly: &[Point], r: &Rect) -> Vec<Point> {
    let mut out = poly.to_vec();
    // Each half-plane: (axis, bound, keep_greater).
    for (axis, bound, greater) in [(0, r.x0, true), (0, r.x1, false), (1, r.y0, true), (1, r.y1, false)] {
        if out.is_empty() {
            break;
        }
        let inside = |p: &Point| if greater { p[axis] >= bound } else { p[axis] <= bound };
        let input = std::mem::take(&mut out);
        let n = input.len();
        for i in 0..n {
            let (cur, prev) = (input[i], input[(i + n - 1) % n]);
            let cut = |a: Point, b: Point| {
                let t = (bound - a[axis]) / (b[axis] - a[axis]);
                let mut p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                p[axis] = bound;
                p
            };
            match (inside(&cur), inside(&prev)) {
                (true, true) => out.push(cur),
                (true, false) => {
                    out.push(cut(prev, cur));
                    out.push(cur);
                }
                (false, true) => out.push(cut(prev, cur)),
                (false, false) => {}
            }
        }
    }
    out.dedup_by(|a, b| dist2(*a, *b) < 1e-24);
    if out.len() >= 2 && dist2(out[0], out[out.len() - 1]) < 1e-24 {
        out.pop();
    }
    if out.len() < 3 {
        out.clear();
    }
    out
}

/// Splits every edge into equal pieces no longer than `h` (boundary discretization).
pub fn resample(poly: &[Point], h: f64) -> Vec<Point> {
    let n = poly.len();
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let m = ((dist2(a, b).sqrt() / h).ceil() as usize).max(1);
        for k in 0..m {
            let t = k as f64 / m as f64;
            out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
    }
    out
}

/// Perimeter of a closed polygon.
pub fn perimeter(poly: &[Point]) -> f64 {
    let n = poly.len();
    (0..n).map(|i| dist2(poly[i], poly[(i + 1) % n]).sqrt()).sum()
}

/// Where a polygon's boundary leaves a border line of `r` (a vertex on the line, its
/// neighbour off it) at less than `min_deg` from the line, the neighbour is projected onto
/// the line; repeated until every such contact angle is ≥ `min_deg`. A shallow contact is an
/// input angle of the mesh (in the particle for a grazing cap, in the matrix for a nearly
/// tangent particle) that no triangle at that vertex can exceed, so it is flattened instead:
/// the sliver between the boundary and the border changes phase. Vertices must lie exactly on
/// the line to count as on it.
pub fn flatten_border_contacts(poly: &mut [Point], r: &Rect, min_deg: f64) {
    let tan_min = min_deg.to_radians().tan();
    let n = poly.len();
    for _pass in 0..=n {
        let mut changed = false;
        for k in 0..n {
            for (axis, line) in [(1, r.y0), (1, r.y1), (0, r.x0), (0, r.x1)] {
                if poly[k][axis] != line {
                    continue;
                }
                for nb in [(k + 1) % n, (k + n - 1) % n] {
                    let q = poly[nb];
                    let (off, along) = ((q[axis] - line).abs(), (q[1 - axis] - poly[k][1 - axis]).abs());
                    if off > 0.0 && off < tan_min * along {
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
}

/// Angle (degrees, in [0°, 180°]) between the edges from `v` to `a` and to `b`.
pub fn vertex_angle(a: Point, v: Point, b: Point) -> f64 {
    let (u, w) = ([a[0] - v[0], a[1] - v[1]], [b[0] - v[0], b[1] - v[1]]);
    (u[0] * w[1] - u[1] * w[0]).abs().atan2(u[0] * w[0] + u[1] * w[1]).to_degrees()
}

/// Cuts every vertex whose two edges meet at less than `min_deg` (a spike of the particle or
/// a crack of the matrix into it): the vertex is replaced by two points at the same distance
/// along both edges (half the shorter edge, at most `max_cut`), whose angles are 90° + α/2.
/// Returns the cut polygon; the area changes by the cut-off triangles only.
pub fn cut_sharp_vertices(poly: &[Point], min_deg: f64, max_cut: f64) -> Vec<Point> {
    let mut p = poly.to_vec();
    for _pass in 0..8 {
        let n = p.len();
        if n < 3 {
            break;
        }
        let mut out = Vec::with_capacity(n + 4);
        let mut changed = false;
        for k in 0..n {
            let (a, v, b) = (p[(k + n - 1) % n], p[k], p[(k + 1) % n]);
            let (la, lb) = (dist2(a, v).sqrt(), dist2(b, v).sqrt());
            if la > 0.0 && lb > 0.0 && vertex_angle(a, v, b) < min_deg {
                let t = (0.5 * la.min(lb)).min(max_cut);
                out.push([v[0] + t * (a[0] - v[0]) / la, v[1] + t * (a[1] - v[1]) / la]);
                out.push([v[0] + t * (b[0] - v[0]) / lb, v[1] + t * (b[1] - v[1]) / lb]);
                changed = true;
            } else {
                out.push(v);
            }
        }
        p = out;
        if !changed {
            break;
        }
    }
    p
}
