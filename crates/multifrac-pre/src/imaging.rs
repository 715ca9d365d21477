//! Pixel-level image operations of the segmentation: background (illumination) estimate, local
//! mean for adaptive thresholds, hole filling, binary opening/closing, and the split of
//! touching particles by a watershed on the distance transform. Images are row-major `f64` or
//! `bool` slices of `w × h`; imageproc supplies the Gaussian, the binary morphology and the
//! exact Euclidean distance transform.
use image::{GrayImage, ImageBuffer, Luma};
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
/// level), smoothed by a Gaussian of σ = r / 2 (imageproc) so its blocky steps do not print
/// into the corrected image. Like a rolling ball, it never lies above the image before
/// smoothing.
pub fn background(g: &[f64], w: usize, h: usize, r: f64) -> Vec<f64> {
    let k = r.round().max(1.0) as usize;
    let opened = square_filter(&square_filter(g, w, h, k, false), w, h, k, true);
    let img: ImageBuffer<Luma<f32>, Vec<f32>> = ImageBuffer::from_fn(w as u32, h as u32, |x, y| Luma([opened[y as usize * w + x as usize] as f32]));
    let sigma = (0.5 * r).max(0.5) as f32;
    let smooth = imageproc::filter::gaussian_blur_f32(&img, sigma);
    smooth.pixels().map(|p| p.0[0] as f64).collect()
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
