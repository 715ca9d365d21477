//! Raster figures drawn straight into `image` buffers (no fonts): the microstructure as a
//! grayscale image, found boundaries over the source image (the reference's Figure A.5), and
//! the mesh coloured by set with interface elements drawn as lines.
use crate::generate::Microstructure;
use crate::geometry::Point;
use image::{GrayImage, Luma, Rgb, RgbImage};
use multifrac::mesh::{Cell, Mesh};

/// Gray level of particles and matrix in rendered microstructures.
pub const PARTICLE_GRAY: u8 = 204;
pub const MATRIX_GRAY: u8 = 51;

/// Renders particles light on a dark matrix, `px_width` pixels wide (height by aspect),
/// anti-aliased by 4 × 4 supersampling so edge pixels carry the covered fraction.
pub fn render_microstructure(m: &Microstructure, px_width: u32) -> GrayImage {
    let s = px_width as f64 / m.rect.width();
    let px_height = (m.rect.height() * s).round().max(1.0) as u32;
    let mut img = GrayImage::from_pixel(px_width, px_height, Luma([MATRIX_GRAY]));
    // Each particle and its periodic images (generated microstructures are periodic).
    let images = m.particles.iter().flat_map(|p| {
        crate::generate::IMAGE_OFFSETS.iter().map(move |o| crate::generate::Particle { center: [p.center[0] + o[0] * m.rect.width(), p.center[1] + o[1] * m.rect.height()], ..*p })
    });
    for p in images {
        let p = &p;
        let [ex, ey] = p.half_extent();
        let (cx, cy) = ((p.center[0] - m.rect.x0) * s, (m.rect.y1 - p.center[1]) * s);
        let i0 = ((cx - ex * s).floor().max(0.0)) as u32;
        let i1 = ((cx + ex * s).ceil().min(px_width as f64 - 1.0)).max(0.0) as u32;
        let j0 = ((cy - ey * s).floor().max(0.0)) as u32;
        let j1 = ((cy + ey * s).ceil().min(px_height as f64 - 1.0)).max(0.0) as u32;
        for j in j0..=j1 {
            for i in i0..=i1 {
                let mut hits = 0;
                for a in 0..4 {
                    for b in 0..4 {
                        let x = m.rect.x0 + (i as f64 + (a as f64 + 0.5) / 4.0) / s;
                        let y = m.rect.y1 - (j as f64 + (b as f64 + 0.5) / 4.0) / s;
                        hits += p.contains([x, y]) as u32;
                    }
                }
                if hits > 0 {
                    let px = img.get_pixel_mut(i, j);
                    let cover = hits as f64 / 16.0;
                    let v = px.0[0] as f64 + cover * (PARTICLE_GRAY as f64 - MATRIX_GRAY as f64);
                    px.0[0] = v.min(PARTICLE_GRAY as f64).round() as u8;
                }
            }
        }
    }
    img
}

/// Draws a line segment (pixel coordinates) with simple DDA stepping.
pub fn draw_line(img: &mut RgbImage, a: Point, b: Point, color: [u8; 3]) {
    let n = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil() as usize).max(1);
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let (x, y) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
        if x >= 0.0 && y >= 0.0 && (x as u32) < img.width() && (y as u32) < img.height() {
            img.put_pixel(x as u32, y as u32, Rgb(color));
        }
    }
}

/// Fills a triangle (pixel coordinates) by testing pixel centres against its edges.
pub fn fill_triangle(img: &mut RgbImage, p: [Point; 3], color: [u8; 3]) {
    let x0 = p.iter().map(|q| q[0]).fold(f64::MAX, f64::min).floor().max(0.0) as u32;
    let x1 = p.iter().map(|q| q[0]).fold(f64::MIN, f64::max).ceil().min(img.width() as f64 - 1.0).max(0.0) as u32;
    let y0 = p.iter().map(|q| q[1]).fold(f64::MAX, f64::min).floor().max(0.0) as u32;
    let y1 = p.iter().map(|q| q[1]).fold(f64::MIN, f64::max).ceil().min(img.height() as f64 - 1.0).max(0.0) as u32;
    let e = |a: Point, b: Point, c: Point| (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    let area = e(p[0], p[1], p[2]);
    if area == 0.0 {
        return;
    }
    for y in y0..=y1 {
        for x in x0..=x1 {
            let c = [x as f64 + 0.5, y as f64 + 0.5];
            let (w0, w1, w2) = (e(p[1], p[2], c) / area, e(p[2], p[0], c) / area, e(p[0], p[1], c) / area);
            if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
                img.put_pixel(x, y, Rgb(color));
            }
        }
    }
}

/// The source image in colour with each polygon (pixel coordinates) drawn in red.
pub fn boundaries_over_image(gray: &GrayImage, polys_px: &[Vec<Point>]) -> RgbImage {
    boundaries_marked(gray, polys_px, &[])
}

/// Colour of the outlines and boxes of flagged particles.
pub const FLAGGED_COLOR: [u8; 3] = [255, 220, 0];

/// [`boundaries_over_image`] with the polygons listed in `flagged` drawn in yellow, three
/// pixels wide, inside a yellow box with a 3-pixel margin (doubtful particles of the
/// segmentation report).
pub fn boundaries_marked(gray: &GrayImage, polys_px: &[Vec<Point>], flagged: &[usize]) -> RgbImage {
    let mut img = RgbImage::from_fn(gray.width(), gray.height(), |x, y| {
        let g = gray.get_pixel(x, y).0[0];
        Rgb([g, g, g])
    });
    for (k, poly) in polys_px.iter().enumerate() {
        if flagged.contains(&k) {
            continue;
        }
        for i in 0..poly.len() {
            draw_line(&mut img, poly[i], poly[(i + 1) % poly.len()], [230, 30, 30]);
        }
    }
    for &k in flagged {
        let Some(poly) = polys_px.get(k) else { continue };
        for i in 0..poly.len() {
            for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                draw_line(&mut img, [a[0] + dx, a[1] + dy], [b[0] + dx, b[1] + dy], FLAGGED_COLOR);
            }
        }
        let b = crate::geometry::bbox(poly);
        let (x0, y0, x1, y1) = (b[0] - 3.0, b[1] - 3.0, b[2] + 3.0, b[3] + 3.0);
        for (a, c) in [([x0, y0], [x1, y0]), ([x1, y0], [x1, y1]), ([x1, y1], [x0, y1]), ([x0, y1], [x0, y0])] {
            draw_line(&mut img, a, c, FLAGGED_COLOR);
        }
    }
    img
}

/// Colour of a named set in mesh figures.
fn set_color(name: &str, k: usize) -> [u8; 3] {
    match name {
        "Phase1" => [170, 190, 215],
        "Phase2" => [235, 170, 90],
        _ => {
            const PAL: [[u8; 3]; 4] = [[150, 210, 150], [210, 150, 210], [200, 200, 120], [120, 200, 200]];
            PAL[k % PAL.len()]
        }
    }
}

/// The mesh, `px_width` wide: triangles filled by their first element set (light grey
/// when in none), edges in dark grey, `Cohesive` elements in red and `Adhesive` in blue
/// (other interface sets in black).
pub fn render_mesh(mesh: &Mesh, px_width: u32) -> RgbImage {
    let b = crate::geometry::bbox(&mesh.nodes);
    let (w, h) = ((b[2] - b[0]).max(1e-300), (b[3] - b[1]).max(1e-300));
    let margin = 4.0;
    let s = (px_width as f64 - 2.0 * margin) / w;
    let px_height = (h * s + 2.0 * margin).round().max(1.0) as u32;
    let to_px = |p: Point| [margin + (p[0] - b[0]) * s, margin + (b[3] - p[1]) * s];
    let mut img = RgbImage::from_pixel(px_width, px_height, Rgb([255, 255, 255]));
    let mut fill = vec![[220u8, 220, 220]; mesh.cells.len()];
    let mut line: Vec<Option<[u8; 3]>> = vec![None; mesh.cells.len()];
    for (k, (name, set)) in mesh.element_sets.iter().enumerate().rev() {
        let col = set_color(name, k);
        for &e in set {
            if e < fill.len() {
                fill[e] = col;
                line[e] = Some(match name.as_str() {
                    "Cohesive" => [220, 20, 20],
                    "Adhesive" => [20, 60, 220],
                    _ => [0, 0, 0],
                });
            }
        }
    }
    for (e, c) in mesh.cells.iter().enumerate() {
        if let Cell::Tri3(t) = c {
            fill_triangle(&mut img, t.map(|v| to_px(mesh.nodes[v])), fill[e]);
        }
    }
    for c in &mesh.cells {
        if let Cell::Tri3(t) = c {
            for k in 0..3 {
                draw_line(&mut img, to_px(mesh.nodes[t[k]]), to_px(mesh.nodes[t[(k + 1) % 3]]), [90, 90, 90]);
            }
        }
    }
    for (e, c) in mesh.cells.iter().enumerate() {
        if let Cell::Cohesive4(n) = c {
            draw_line(&mut img, to_px(mesh.nodes[n[0]]), to_px(mesh.nodes[n[1]]), line[e].unwrap_or([0, 0, 0]));
        }
    }
    img
}
