//! Pixel-level image operations of the segmentation: background (illumination) estimate, local
//! mean for adaptive thresholds, hole filling, binary opening/closing, and the split of
//! touching particles by a watershed on the distance transform. Images are row-major `f64` or
//! `bool` slices of `w × h`; imageproc supplies the binary morphology and the exact Euclidean
//! distance transform.
use image::{GrayImage, Luma};
use imageproc::distance_transform::{euclidean_squared_distance_transform, Norm};
use std::collections::VecDeque;

/// Sliding-window minimum (`max = false`) or maximum of a line, window `[i − r, i + r]`
/// clipped to the line (monotonic deque, O(n)).
fn sliding_extreme(line: &[f64], r: usize, max: bool, out: &mut [f64]) {
    let n = line.len();
    let better = |a: f64, b: f64| if max { a >= b } else { a <= b };
    let mut dq: VecDeque<usize> = VecDeque::new();
    let mut next = 0;
    for (i, o) in out.iter_mut().enumerate().take(n) {
        let hi = (i + r).min(n - 1);
        while next <= hi {
            while dq.back().is_some_and(|&b| better(line[next], line[b])) {
                dq.pop_back();
            }
            dq.push_back(next);
            next += 1;
        }
        while dq.front().is_some_and(|&f| f + r < i) {
            dq.pop_front();
        }
        *o = line[*dq.front().expect("window holds i")];
    }
}

/// Gray erosion (`max = false`) or dilation by a square of half-width `r`, separable.
fn square_filter(g: &[f64], w: usize, h: usize, r: usize, max: bool) -> Vec<f64> {
    let mut tmp = vec![0.0; w * h];
    let mut row = vec![0.0; w];
    for y in 0..h {
        sliding_extreme(&g[y * w..(y + 1) * w], r, max, &mut row);
        tmp[y * w..(y + 1) * w].copy_from_slice(&row);
    }
    let mut out = vec![0.0; w * h];
    let (mut col, mut res) = (vec![0.0; h], vec![0.0; h]);
    for x in 0..w {
        for y in 0..h {
            col[y] = tmp[y * w + x];
        }
        sliding_extreme(&col, r, max, &mut res);
        for y in 0..h {
            out[y * w + x] = res[y];
        }
    }
    out
}

/// Large-scale background of light particles on a darker matrix: the gray opening by a square
/// of half-width `r` (erosion then dilation: it removes every bright feature that cannot hold
/// that square, i.e. particles of radius below about 1.4 r, and keeps the slowly varying matrix
/// level), smoothed by a Gaussian of σ = r / 2 ([`gaussian_smooth`]) so its blocky steps do not
/// print into the corrected image. Like a rolling ball, it never lies above the image before
/// smoothing.
pub fn background(g: &[f64], w: usize, h: usize, r: f64) -> Vec<f64> {
    let k = r.round().max(1.0) as usize;
    let opened = square_filter(&square_filter(g, w, h, k, false), w, h, k, true);
    gaussian_smooth(&opened, w, h, (0.5 * r).max(0.5))
}

/// Gaussian smoothing of standard deviation `sigma` (pixels) as three passes of a box mean of
/// half-width b with 3·((2b + 1)² − 1)/12 closest to σ² (the central limit: three boxes match
/// the Gaussian to a few per cent; O(N) whatever σ, where a sampled kernel of 6σ taps
/// (imageproc's `gaussian_blur_f32`) costs seconds on a photograph at σ ≈ 50 px).
pub fn gaussian_smooth(g: &[f64], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    let b = (((4.0 * sigma * sigma + 1.0).sqrt() - 1.0) / 2.0).round().max(0.0) as usize;
    if b == 0 {
        return g.to_vec();
    }
    let mut out = g.to_vec();
    for _ in 0..3 {
        out = local_mean(&out, w, h, b);
    }
    out
}

/// Mean gray level over the square window of side `2r + 1` centred on each pixel, clipped to
/// the image (summed-area table in `f64`, so no quantization of the levels).
pub fn local_mean(g: &[f64], w: usize, h: usize, r: usize) -> Vec<f64> {
    // sat[(y) (w + 1) + x] = sum of g over [0, x) × [0, y).
    let mut sat = vec![0.0f64; (w + 1) * (h + 1)];
    for y in 0..h {
        let mut row = 0.0;
        for x in 0..w {
            row += g[y * w + x];
            sat[(y + 1) * (w + 1) + x + 1] = sat[y * (w + 1) + x + 1] + row;
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let s = sat[y1 * (w + 1) + x1] - sat[y0 * (w + 1) + x1] - sat[y1 * (w + 1) + x0] + sat[y0 * (w + 1) + x0];
            out[y * w + x] = s / ((y1 - y0) * (x1 - x0)) as f64;
        }
    }
    out
}

/// Fills the holes of a mask: matrix pixels not 4-connected to the image border become
/// particle (a particle's dark relief or pores are not matrix). Returns the number filled.
pub fn fill_holes(mask: &mut [bool], w: usize, h: usize) -> usize {
    let mut outside = vec![false; w * h];
    let mut stack: Vec<usize> = Vec::new();
    for x in 0..w {
        stack.push(x);
        stack.push((h - 1) * w + x);
    }
    for y in 0..h {
        stack.push(y * w);
        stack.push(y * w + w - 1);
    }
    while let Some(p) = stack.pop() {
        if mask[p] || outside[p] {
            continue;
        }
        outside[p] = true;
        let (x, y) = (p % w, p / w);
        if x > 0 {
            stack.push(p - 1);
        }
        if x + 1 < w {
            stack.push(p + 1);
        }
        if y > 0 {
            stack.push(p - w);
        }
        if y + 1 < h {
            stack.push(p + w);
        }
    }
    let mut n = 0;
    for p in 0..w * h {
        if !mask[p] && !outside[p] {
            mask[p] = true;
            n += 1;
        }
    }
    n
}

fn to_gray(mask: &[bool], w: usize, h: usize) -> GrayImage {
    GrayImage::from_fn(w as u32, h as u32, |x, y| Luma([if mask[y as usize * w + x as usize] { 255 } else { 0 }]))
}

/// Binary opening (`open = true`: removes protrusions and specks thinner than `2r`) or
/// closing (fills notches and cracks narrower than `2r`) with a Euclidean disk of radius `r`
/// (imageproc morphology).
pub fn open_close(mask: &mut [bool], w: usize, h: usize, r: u8, open: bool) {
    if r == 0 {
        return;
    }
    let img = to_gray(mask, w, h);
    let out = if open { imageproc::morphology::open(&img, Norm::L2, r) } else { imageproc::morphology::close(&img, Norm::L2, r) };
    for (m, p) in mask.iter_mut().zip(out.pixels()) {
        *m = p.0[0] > 0;
    }
}

/// Distance of every particle pixel centre to the nearest matrix pixel centre, in pixels
/// (0 on matrix pixels); the image frame is not matrix, so a particle cut by the border keeps
/// its full depth there.
pub fn distance_to_matrix(mask: &[bool], w: usize, h: usize) -> Vec<f64> {
    if mask.iter().all(|&m| m) {
        return vec![f64::INFINITY; w * h];
    }
    let matrix = GrayImage::from_fn(w as u32, h as u32, |x, y| Luma([if mask[y as usize * w + x as usize] { 0 } else { 255 }]));
    euclidean_squared_distance_transform(&matrix).pixels().map(|p| p.0[0].sqrt()).collect()
}

/// A watershed basin of the distance transform may stand alone only if its peak (the radius
/// of the largest disc inside it) is at least this many pixels.
pub const MIN_SPLIT_PEAK_PX: f64 = 2.0;

/// Two basins are split only where the neck between them is narrower than this fraction of
/// the smaller basin's peak (neck half-width < 0.5 × the smaller inscribed radius): two discs
/// of radius R overlap at most to a centre distance of 1.73 R before they are taken as one. A
/// convex particle has a single maximum and is never split.
pub const NECK_RATIO: f64 = 0.5;

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Splits touching particles: a priority flood of the distance transform `d` from its maxima
/// (pixels in decreasing distance), merging two basins when they meet unless the meeting point
/// is a neck (distance below [`NECK_RATIO`] × the smaller peak, both peaks ≥
/// [`MIN_SPLIT_PEAK_PX`]). Sets a watershed line between split basins to matrix in `mask`
/// and returns the number of line pixels. Only
/// splits: every basin is a part of one connected particle region, so no particle is created
/// where the mask has none, and a region without a neck stays whole.
pub fn split_touching(mask: &mut [bool], w: usize, h: usize) -> usize {
    // Each 8-connected region on its own, in its bounding box with a one-pixel frame (matrix
    // where it lies inside the image): the distance transform then costs the particles' area,
    // not the image's.
    let mut seen = vec![false; w * h];
    let mut lines = 0;
    let mut stack = Vec::new();
    for s in 0..w * h {
        if !mask[s] || seen[s] {
            continue;
        }
        let mut pix = Vec::new();
        let mut bb = [usize::MAX, usize::MAX, 0, 0];
        seen[s] = true;
        stack.push(s);
        while let Some(p) = stack.pop() {
            pix.push(p);
            let (x, y) = (p % w, p / w);
            bb = [bb[0].min(x), bb[1].min(y), bb[2].max(x), bb[3].max(y)];
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx >= 0 && ny >= 0 && nx < w as i64 && ny < h as i64 {
                        let q = ny as usize * w + nx as usize;
                        if mask[q] && !seen[q] {
                            seen[q] = true;
                            stack.push(q);
                        }
                    }
                }
            }
        }
        let (x0, y0) = (bb[0].saturating_sub(1), bb[1].saturating_sub(1));
        let (x1, y1) = ((bb[2] + 1).min(w - 1), (bb[3] + 1).min(h - 1));
        let (cw, ch) = (x1 - x0 + 1, y1 - y0 + 1);
        let mut local = vec![false; cw * ch];
        for &p in &pix {
            local[(p / w - y0) * cw + (p % w - x0)] = true;
        }
        let kept = local.clone();
        lines += split_region(&mut local, cw, ch);
        for (i, (&k, &l)) in kept.iter().zip(&local).enumerate() {
            if k && !l {
                mask[(y0 + i / cw) * w + x0 + i % cw] = false;
            }
        }
    }
    lines
}

/// [`split_touching`] on one region (the whole mask is one or more regions).
fn split_region(mask: &mut [bool], w: usize, h: usize) -> usize {
    let d = distance_to_matrix(mask, w, h);
    let mut order: Vec<usize> = (0..w * h).filter(|&p| mask[p]).collect();
    order.sort_by(|&a, &b| d[b].total_cmp(&d[a]).then(a.cmp(&b)));
    const NONE: usize = usize::MAX;
    let mut set = vec![NONE; w * h];
    let mut parent: Vec<usize> = Vec::new();
    let mut peak: Vec<f64> = Vec::new();
    let mut at: Vec<(f64, f64)> = Vec::new();
    for &p in &order {
        let (x, y) = ((p % w) as i64, (p / w) as i64);
        let mut roots: Vec<usize> = Vec::with_capacity(8);
        for dy in -1..=1 {
            for dx in -1..=1 {
                let (nx, ny) = (x + dx, y + dy);
                if (dx, dy) == (0, 0) || nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                    continue;
                }
                let q = ny as usize * w + nx as usize;
                if set[q] != NONE {
                    let r = find(&mut parent, set[q]);
                    if !roots.contains(&r) {
                        roots.push(r);
                    }
                }
            }
        }
        if roots.is_empty() {
            parent.push(parent.len());
            peak.push(d[p]);
            at.push((x as f64, y as f64));
            set[p] = parent.len() - 1;
            continue;
        }
        // Highest peak first; the others merge into it unless they meet it at a neck.
        roots.sort_by(|&a, &b| peak[b].total_cmp(&peak[a]).then(a.cmp(&b)));
        let main = roots[0];
        let mut apart: Vec<usize> = vec![main];
        for &r in &roots[1..] {
            let small = peak[r].min(peak[main]);
            let neck = d[p] < NECK_RATIO * small && small >= MIN_SPLIT_PEAK_PX;
            if neck {
                apart.push(r);
            } else {
                let (a, b) = (find(&mut parent, r), find(&mut parent, main));
                if a != b {
                    parent[a] = b;
                    if peak[a] > peak[b] {
                        peak[b] = peak[a];
                        at[b] = at[a];
                    }
                }
            }
        }
        // Between basins kept apart, the pixel goes to the one of least power distance
        // |x − c|² − R² (c, R its peak's place and depth): for two overlapping discs that is the
        // line through their intersection points, whatever the order pixels come in.
        let power = |k: usize| (x as f64 - at[k].0).powi(2) + (y as f64 - at[k].1).powi(2) - peak[k] * peak[k];
        set[p] = apart.iter().copied().min_by(|&a, &b| power(a).total_cmp(&power(b)).then(a.cmp(&b))).expect("main is in apart");
    }
    // Compact labels, then a one-pixel line where two different basins meet (4-neighbours).
    let mut label = vec![0usize; w * h];
    let mut ids: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
    for &p in &order {
        let r = find(&mut parent, set[p]);
        let n = ids.len() + 1;
        label[p] = *ids.entry(r).or_insert(n);
    }
    // Any two 8-adjacent pixels of different basins: the one of the later basin goes to the
    // matrix, so the parts stay apart under the 8-connected labelling that follows.
    let mut lines = 0;
    for p in 0..w * h {
        if label[p] == 0 {
            continue;
        }
        let (x, y) = ((p % w) as i64, (p / w) as i64);
        let mut cut = false;
        for (dx, dy) in [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
            let (nx, ny) = (x + dx, y + dy);
            if nx >= 0 && ny >= 0 && nx < w as i64 && ny < h as i64 {
                let q = ny as usize * w + nx as usize;
                cut |= label[q] != 0 && label[q] < label[p];
            }
        }
        if cut {
            mask[p] = false;
            lines += 1;
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Source: definition of the box mean. Setup: a 7 × 5 ramp-and-noise image, r = 2.
    /// Expected: each value equals the brute-force mean over the clipped window (1e-12: sums of
    /// a few numbers of order 1).
    #[test]
    fn local_mean_matches_brute_force() {
        let (w, h) = (7, 5);
        let g: Vec<f64> = (0..w * h).map(|i| ((i * 37) % 11) as f64 / 11.0 + 0.01 * i as f64).collect();
        let m = local_mean(&g, w, h, 2);
        for y in 0..h {
            for x in 0..w {
                let (mut s, mut n) = (0.0, 0.0);
                for yy in y.saturating_sub(2)..(y + 3).min(h) {
                    for xx in x.saturating_sub(2)..(x + 3).min(w) {
                        s += g[yy * w + xx];
                        n += 1.0;
                    }
                }
                assert!((m[y * w + x] - s / n).abs() < 1e-12);
            }
        }
    }

    /// Source: variance of a sum of three independent uniform box kernels, 3·((2b + 1)² − 1)/12.
    /// Setup: a unit impulse in the middle of a 201² image, σ = 10 → b = 10. Expected: the
    /// smoothed impulse keeps its mass (1e-12) and its variance along x is 3·(21² − 1)/12 = 110
    /// (1e-9), i.e. σ² = 100 to the 10 % that an integer half-width allows at σ = 10.
    #[test]
    fn gaussian_smooth_has_the_box_cascade_variance() {
        let n = 201;
        let mut g = vec![0.0; n * n];
        g[100 * n + 100] = 1.0;
        let s = gaussian_smooth(&g, n, n, 10.0);
        let mass: f64 = s.iter().sum();
        assert!((mass - 1.0).abs() < 1e-12, "mass {mass}");
        let var: f64 = (0..n * n).map(|i| s[i] * ((i % n) as f64 - 100.0).powi(2)).sum();
        assert!((var - 110.0).abs() < 1e-9, "variance {var}");
    }

    /// Source: definition of the gray opening (erosion then dilation by a square). Setup: a flat
    /// level 0.2 with a bright 5 × 5 block (0.9) and a 30 × 30 bright plateau (0.7), r = 4.
    /// Expected: the opening (before smoothing) removes the block (it cannot hold a 9 × 9 square)
    /// and keeps the plateau: 0.2 at the block's centre, 0.7 at the plateau's (exact).
    #[test]
    fn opening_removes_small_bright_features_only() {
        let (w, h) = (80, 60);
        let mut g = vec![0.2; w * h];
        for y in 10..15 {
            for x in 10..15 {
                g[y * w + x] = 0.9;
            }
        }
        for y in 20..50 {
            for x in 40..70 {
                g[y * w + x] = 0.7;
            }
        }
        let o = square_filter(&square_filter(&g, w, h, 4, false), w, h, 4, true);
        assert_eq!(o[12 * w + 12], 0.2);
        assert_eq!(o[35 * w + 55], 0.7);
    }
}
