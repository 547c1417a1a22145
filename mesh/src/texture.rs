//! UV atlas and texture baking for reconstructed scans.
//!
//! Charts: faces are labelled by the axis their normal is closest to (±X,
//! ±Y, ±Z), isolated labels are smoothed away, and connected faces with the
//! same label form a chart, projected orthographically onto the plane of
//! its axis at one texel per `texel` metres, so texel density is the same
//! everywhere and walls, floors and table tops get one distortion-free chart
//! each. Charts larger than a page are split at the median. Charts are
//! shelf-packed onto pages of at most `max_size` texels, `padding` texels
//! apart.
//!
//! Baking: each texel inside a face takes the inverse-distance-weighted
//! colour of the nearest scan points that lie near it *and* were seen from
//! the face's front side (a thin table top gets its top colour above and its
//! underside below); with none near, the interpolated vertex colour. Empty
//! texels around charts are dilated from their neighbours so bilinear
//! filtering and mipmaps do not bleed the background into seams.

use crate::cleanup::{edge_faces, find};
use crate::neighbours::Neighbours;
use crate::tsdf::ColoredMesh;
use rayon::prelude::*;
use scene::vec3::{cross, dot, norm, sub};

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct TextureParams {
    /// Texel size, metres.
    pub texel: f32,
    /// Largest page side, texels.
    pub max_size: u32,
    /// Empty texels kept around each chart (filled by dilation).
    pub padding: u32,
    /// `None`: PNG pages; `Some(q)`: JPEG at quality q.
    pub jpeg_quality: Option<u8>,
    /// Scan points further than this from a texel (metres) are not used.
    pub search_radius: f32,
}

impl Default for TextureParams {
    fn default() -> Self {
        Self {
            texel: 0.01,
            max_size: 4096,
            padding: 2,
            jpeg_quality: Some(90),
            search_radius: 0.03,
        }
    }
}

/// Coloured scan points and where each was seen from.
#[derive(Clone, Debug, Default)]
pub struct ColourSamples {
    pub points: Vec<[f32; 3]>,
    pub colors: Vec<[u8; 3]>,
    /// Index into `origins` per point.
    pub setup: Vec<u16>,
    pub origins: Vec<[f32; 3]>,
}

/// The mesh with per-chart vertices, UVs (glTF convention: origin top-left)
/// and a page per triangle.
#[derive(Clone, Debug, Default)]
pub struct TexturedMesh {
    pub positions: Vec<[f32; 3]>,
    pub uvs: Vec<[f32; 2]>,
    pub triangles: Vec<[u32; 3]>,
    pub triangle_page: Vec<u32>,
    pub pages: Vec<image::RgbImage>,
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct TextureReport {
    pub charts: usize,
    pub pages: Vec<[u32; 2]>,
    /// Texels inside faces, coloured from scan points.
    pub texels_from_points: u64,
    /// Texels inside faces with no scan point near: vertex colours.
    pub texels_from_vertices: u64,
    /// Share of page texels inside a chart's box.
    pub occupancy: f64,
}

/// 0..6: axis · 2 + (1 if the normal points down that axis).
fn axis_label(n: [f32; 3]) -> u8 {
    let k = (0..3)
        .max_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()).then(b.cmp(&a)))
        .expect("three axes");
    k as u8 * 2 + (n[k] < 0.0) as u8
}

/// The unit vector of a label.
fn label_axis(l: u8) -> [f32; 3] {
    let mut a = [0f32; 3];
    a[(l / 2) as usize] = if l.is_multiple_of(2) { 1.0 } else { -1.0 };
    a
}

/// The two projection axes of a label's plane.
fn plane_axes(l: u8) -> (usize, usize) {
    match l / 2 {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

struct Chart {
    label: u8,
    faces: Vec<u32>,
    /// Texel-space origin (floor of the minimum), size with padding.
    min: [f32; 2],
    size: [u32; 2],
    /// Where it lands: page and top-left texel.
    page: u32,
    at: [u32; 2],
}

fn chart_box(
    m: &ColoredMesh,
    faces: &[u32],
    label: u8,
    texel: f32,
    pad: u32,
) -> ([f32; 2], [u32; 2]) {
    let (a, b) = plane_axes(label);
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    for &f in faces {
        for &v in &m.triangles[f as usize] {
            let q = m.positions[v as usize];
            let st = [q[a] / texel, q[b] / texel];
            for k in 0..2 {
                lo[k] = lo[k].min(st[k]);
                hi[k] = hi[k].max(st[k]);
            }
        }
    }
    let min = lo.map(f32::floor);
    let size = [0, 1].map(|k| (hi[k] - min[k]).ceil().max(1.0) as u32 + 2 * pad);
    (min, size)
}

/// Split a chart at its median face centroid along its longer side until
/// every piece fits a page.
fn split_to_fit(
    m: &ColoredMesh,
    faces: Vec<u32>,
    label: u8,
    p: &TextureParams,
    out: &mut Vec<Chart>,
) {
    let (min, size) = chart_box(m, &faces, label, p.texel, p.padding);
    if (size[0] <= p.max_size && size[1] <= p.max_size) || faces.len() == 1 {
        out.push(Chart {
            label,
            faces,
            min,
            size,
            page: 0,
            at: [0, 0],
        });
        return;
    }
    let (a, b) = plane_axes(label);
    let axis = if size[0] >= size[1] { a } else { b };
    let centroid = |f: u32| -> f32 {
        m.triangles[f as usize]
            .iter()
            .map(|&v| m.positions[v as usize][axis])
            .sum::<f32>()
    };
    let mut sorted = faces;
    sorted.sort_by(|&x, &y| centroid(x).total_cmp(&centroid(y)).then(x.cmp(&y)));
    let right = sorted.split_off(sorted.len() / 2);
    sorted.sort_unstable();
    let mut right = right;
    right.sort_unstable();
    split_to_fit(m, sorted, label, p, out);
    split_to_fit(m, right, label, p, out);
}

fn charts(m: &ColoredMesh, p: &TextureParams) -> Vec<Chart> {
    let n = m.triangles.len();
    let normals: Vec<[f32; 3]> = m
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            cross(sub(b, a), sub(c, a))
        })
        .collect();
    let mut label: Vec<u8> = normals.iter().map(|&n| axis_label(n)).collect();
    let edges = edge_faces(&m.triangles);
    let mut neighbours: Vec<[u32; 3]> = vec![[u32::MAX; 3]; n];
    let mut count = vec![0u8; n];
    for g in edges.chunk_by(|a, b| a.0 == b.0) {
        if let [x, y] = g {
            for (f, o) in [(x.1, y.1), (y.1, x.1)] {
                let c = &mut count[f as usize];
                if (*c as usize) < 3 {
                    neighbours[f as usize][*c as usize] = o;
                    *c += 1;
                }
            }
        }
    }
    // One smoothing pass (from the old labels, so face order does not
    // matter): a face whose neighbours all share another label takes it if
    // its normal still leans that way (the projection stays one-to-one).
    let old = label.clone();
    for f in 0..n {
        let nb = &neighbours[f][..count[f] as usize];
        if nb.len() < 2 {
            continue;
        }
        let l = old[nb[0] as usize];
        if l != old[f] && nb.iter().all(|&o| old[o as usize] == l) {
            let nf = normals[f];
            let len = norm(nf);
            if dot(nf, label_axis(l)) > 0.3 * len {
                label[f] = l;
            }
        }
    }
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for g in edges.chunk_by(|a, b| a.0 == b.0) {
        if let [x, y] = g {
            if label[x.1 as usize] == label[y.1 as usize] {
                let (rx, ry) = (find(&mut parent, x.1), find(&mut parent, y.1));
                if rx != ry {
                    parent[rx.max(ry) as usize] = rx.min(ry);
                }
            }
        }
    }
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); n];
    for f in 0..n as u32 {
        let r = find(&mut parent, f);
        members[r as usize].push(f);
    }
    let mut out = Vec::new();
    for (root, faces) in members.into_iter().enumerate() {
        if !faces.is_empty() {
            split_to_fit(m, faces, label[root], p, &mut out);
        }
    }
    out
}

/// Shelf packing, tallest first. Returns the page sizes.
fn pack(charts: &mut [Chart], max: u32) -> Vec<[u32; 2]> {
    let mut order: Vec<usize> = (0..charts.len()).collect();
    order.sort_by_key(|&i| {
        (
            std::cmp::Reverse(charts[i].size[1]),
            std::cmp::Reverse(charts[i].size[0]),
            i,
        )
    });
    let mut pages: Vec<[u32; 2]> = Vec::new();
    // Current shelf: top, height, next x.
    let (mut top, mut height, mut x) = (0u32, 0u32, 0u32);
    for i in order {
        let [w, h] = charts[i].size;
        if pages.is_empty() {
            pages.push([0, 0]);
        }
        if x + w > max {
            top += height;
            x = 0;
            height = 0;
        }
        if top + h > max {
            pages.push([0, 0]);
            top = 0;
            x = 0;
            height = 0;
        }
        let page = pages.len() - 1;
        charts[i].page = page as u32;
        charts[i].at = [x, top];
        x += w;
        height = height.max(h);
        let used = &mut pages[page];
        used[0] = used[0].max(x);
        used[1] = used[1].max(top + height);
    }
    // Multiples of 4 suit GPU block formats and JPEG's 8×8 blocks well enough.
    pages.iter().map(|s| s.map(|v| v.div_ceil(4) * 4)).collect()
}

/// Bake one chart into its own buffer: (colour, filled) per texel.
fn bake_chart(
    m: &ColoredMesh,
    chart: &Chart,
    samples: &ColourSamples,
    tree: Option<&Neighbours>,
    p: &TextureParams,
) -> (Vec<[u8; 3]>, u64, u64) {
    let [w, h] = chart.size;
    let (a, b) = plane_axes(chart.label);
    let pad = p.padding as f32;
    let mut img = vec![[0u8; 3]; (w * h) as usize];
    let mut filled = vec![false; (w * h) as usize];
    let (mut from_points, mut from_vertices) = (0u64, 0u64);
    let mut found = Vec::new();
    for &f in &chart.faces {
        let t = m.triangles[f as usize];
        let q = t.map(|v| m.positions[v as usize]);
        let st = q.map(|v| {
            [
                v[a] / p.texel - chart.min[0] + pad,
                v[b] / p.texel - chart.min[1] + pad,
            ]
        });
        let normal = cross(sub(q[1], q[0]), sub(q[2], q[0]));
        let det = (st[1][0] - st[0][0]) * (st[2][1] - st[0][1])
            - (st[2][0] - st[0][0]) * (st[1][1] - st[0][1]);
        if det.abs() < 1e-12 {
            continue;
        }
        let x0 = st
            .iter()
            .map(|v| v[0])
            .fold(f32::INFINITY, f32::min)
            .floor()
            .max(0.0) as u32;
        let x1 = (st
            .iter()
            .map(|v| v[0])
            .fold(f32::NEG_INFINITY, f32::max)
            .ceil() as u32)
            .min(w);
        let y0 = st
            .iter()
            .map(|v| v[1])
            .fold(f32::INFINITY, f32::min)
            .floor()
            .max(0.0) as u32;
        let y1 = (st
            .iter()
            .map(|v| v[1])
            .fold(f32::NEG_INFINITY, f32::max)
            .ceil() as u32)
            .min(h);
        for y in y0..y1 {
            for x in x0..x1 {
                let c = [x as f32 + 0.5, y as f32 + 0.5];
                let l1 = ((st[2][1] - st[0][1]) * (c[0] - st[0][0])
                    - (st[2][0] - st[0][0]) * (c[1] - st[0][1]))
                    / det;
                let l2 = ((st[0][0] - st[1][0]) * (c[1] - st[0][1])
                    - (st[0][1] - st[1][1]) * (c[0] - st[0][0]))
                    / -det;
                let l0 = 1.0 - l1 - l2;
                if l0 < -1e-4 || l1 < -1e-4 || l2 < -1e-4 {
                    continue;
                }
                let k = (y * w + x) as usize;
                if filled[k] {
                    continue;
                }
                let pos = [0, 1, 2].map(|i| l0 * q[0][i] + l1 * q[1][i] + l2 * q[2][i]);
                let mut acc = [0f32; 3];
                let mut wsum = 0f32;
                if let Some(tree) = tree {
                    tree.nearest_within(&pos, 8, p.search_radius, &mut found);
                    for &(i, d) in &found {
                        let o = samples.origins[samples.setup[i as usize] as usize];
                        if dot(sub(o, samples.points[i as usize]), normal) <= 0.0 {
                            continue;
                        }
                        let wt = 1.0 / (d + 0.25 * p.texel);
                        let col = samples.colors[i as usize];
                        for j in 0..3 {
                            acc[j] += wt * col[j] as f32;
                        }
                        wsum += wt;
                    }
                }
                img[k] = if wsum > 0.0 {
                    from_points += 1;
                    acc.map(|v| (v / wsum).round().clamp(0.0, 255.0) as u8)
                } else {
                    from_vertices += 1;
                    let cols = t.map(|v| m.colors.get(v as usize).copied().unwrap_or([128; 3]));
                    [0, 1, 2].map(|j| {
                        (l0 * cols[0][j] as f32 + l1 * cols[1][j] as f32 + l2 * cols[2][j] as f32)
                            .round()
                            .clamp(0.0, 255.0) as u8
                    })
                };
                filled[k] = true;
            }
        }
    }
    dilate(&mut img, &mut filled, w, h, p.padding + 1);
    (img, from_points, from_vertices)
}

/// Grow filled texels into empty neighbours (mean of the filled 8-neighbours),
/// `rounds` times; what stays empty takes the chart's mean colour.
fn dilate(img: &mut [[u8; 3]], filled: &mut [bool], w: u32, h: u32, rounds: u32) {
    let (w, h) = (w as i64, h as i64);
    for _ in 0..rounds {
        let mut grown = Vec::new();
        for y in 0..h {
            for x in 0..w {
                if filled[(y * w + x) as usize] {
                    continue;
                }
                let (mut acc, mut n) = ([0u32; 3], 0u32);
                for (dx, dy) in [
                    (-1, -1),
                    (0, -1),
                    (1, -1),
                    (-1, 0),
                    (1, 0),
                    (-1, 1),
                    (0, 1),
                    (1, 1),
                ] {
                    let (u, v) = (x + dx, y + dy);
                    if u >= 0 && v >= 0 && u < w && v < h && filled[(v * w + u) as usize] {
                        let c = img[(v * w + u) as usize];
                        for j in 0..3 {
                            acc[j] += c[j] as u32;
                        }
                        n += 1;
                    }
                }
                if n > 0 {
                    grown.push(((y * w + x) as usize, acc.map(|v| ((v + n / 2) / n) as u8)));
                }
            }
        }
        if grown.is_empty() {
            break;
        }
        for (k, c) in grown {
            img[k] = c;
            filled[k] = true;
        }
    }
    let (mut acc, mut n) = ([0u64; 3], 0u64);
    for (c, &f) in img.iter().zip(filled.iter()) {
        if f {
            for j in 0..3 {
                acc[j] += c[j] as u64;
            }
            n += 1;
        }
    }
    let mean = if n > 0 {
        acc.map(|v| (v / n) as u8)
    } else {
        [128; 3]
    };
    for (c, f) in img.iter_mut().zip(filled.iter()) {
        if !f {
            *c = mean;
        }
    }
}

/// Atlas and bake `m` (any frame; `samples` in the same frame).
pub fn texture(
    m: &ColoredMesh,
    samples: &ColourSamples,
    p: &TextureParams,
) -> (TexturedMesh, TextureReport) {
    let mut charts = charts(m, p);
    let page_sizes = pack(&mut charts, p.max_size);
    let tree = (!samples.points.is_empty()).then(|| Neighbours::new(&samples.points));
    let baked: Vec<(Vec<[u8; 3]>, u64, u64)> = charts
        .par_iter()
        .map(|c| bake_chart(m, c, samples, tree.as_ref(), p))
        .collect();
    let mut pages: Vec<image::RgbImage> = page_sizes
        .iter()
        .map(|s| image::RgbImage::from_pixel(s[0].max(4), s[1].max(4), image::Rgb([128; 3])))
        .collect();
    let mut report = TextureReport {
        charts: charts.len(),
        pages: page_sizes.clone(),
        ..Default::default()
    };
    let mut in_boxes = 0u64;
    for (c, (img, fp, fv)) in charts.iter().zip(&baked) {
        report.texels_from_points += fp;
        report.texels_from_vertices += fv;
        in_boxes += (c.size[0] * c.size[1]) as u64;
        let page = &mut pages[c.page as usize];
        for y in 0..c.size[1] {
            for x in 0..c.size[0] {
                page.put_pixel(
                    c.at[0] + x,
                    c.at[1] + y,
                    image::Rgb(img[(y * c.size[0] + x) as usize]),
                );
            }
        }
    }
    let total: u64 = page_sizes.iter().map(|s| s[0] as u64 * s[1] as u64).sum();
    report.occupancy = in_boxes as f64 / total.max(1) as f64;
    // Vertices: one per (chart, vertex), in chart order then first use.
    let mut out = TexturedMesh {
        pages,
        ..Default::default()
    };
    let mut local: Vec<u32> = vec![u32::MAX; m.positions.len()];
    let mut touched = Vec::new();
    for c in &charts {
        let (a, b) = plane_axes(c.label);
        let [pw, ph] = page_sizes[c.page as usize].map(|v| v.max(4) as f32);
        let pad = p.padding as f32;
        for &f in &c.faces {
            let t = m.triangles[f as usize].map(|v| {
                if local[v as usize] == u32::MAX {
                    let q = m.positions[v as usize];
                    let s = q[a] / p.texel - c.min[0] + pad + c.at[0] as f32;
                    let tt = q[b] / p.texel - c.min[1] + pad + c.at[1] as f32;
                    local[v as usize] = out.positions.len() as u32;
                    out.positions.push(q);
                    out.uvs.push([s / pw, tt / ph]);
                    touched.push(v);
                }
                local[v as usize]
            });
            out.triangles.push(t);
            out.triangle_page.push(c.page);
        }
        for v in touched.drain(..) {
            local[v as usize] = u32::MAX;
        }
    }
    (out, report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed axis-aligned box (1 × 2 × 0.5 m), 0.1 m cells, faces out.
    fn boxed() -> ColoredMesh {
        let mut m = ColoredMesh::default();
        let size = [1.0f32, 2.0, 0.5];
        for axis in 0..3 {
            for side in [0.0f32, 1.0] {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let (nu, nv) = (
                    (size[u] / 0.1).round() as u32,
                    (size[v] / 0.1).round() as u32,
                );
                let base = m.positions.len() as u32;
                for j in 0..=nv {
                    for i in 0..=nu {
                        let mut q = [0f32; 3];
                        q[axis] = side * size[axis];
                        q[u] = i as f32 * 0.1;
                        q[v] = j as f32 * 0.1;
                        m.positions.push(q);
                        m.colors.push([0; 3]);
                    }
                }
                let id = |i: u32, j: u32| base + j * (nu + 1) + i;
                for j in 0..nv {
                    for i in 0..nu {
                        let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                        if side == 1.0 {
                            m.triangles.push([a, b, c]);
                            m.triangles.push([a, c, d]);
                        } else {
                            m.triangles.push([a, c, b]);
                            m.triangles.push([a, d, c]);
                        }
                    }
                }
            }
        }
        m
    }

    /// Colour of the texture under a UV (nearest texel).
    fn sample(t: &TexturedMesh, page: u32, uv: [f32; 2]) -> [u8; 3] {
        let img = &t.pages[page as usize];
        let x = ((uv[0] * img.width() as f32) as u32).min(img.width() - 1);
        let y = ((uv[1] * img.height() as f32) as u32).min(img.height() - 1);
        img.get_pixel(x, y).0
    }

    #[test]
    fn a_box_gets_six_charts_and_each_face_bakes_its_own_colour() {
        let m = boxed();
        // Points on each face, coloured by face, each face's points seen
        // from a scanner on its outer side.
        let mut s = ColourSamples::default();
        let centre = [0.5f32, 1.0, 0.25];
        let mut face_colour = std::collections::HashMap::new();
        for axis in 0..3 {
            for side in [0usize, 1] {
                let col = [40 * axis as u8 + 20, if side == 1 { 200 } else { 60 }, 90];
                face_colour.insert(axis * 2 + (1 - side), col);
                let mut o = centre;
                o[axis] = if side == 1 { 10.0 } else { -10.0 };
                s.origins.push(o);
                let size = [1.0f32, 2.0, 0.5];
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                for j in 0..=(size[v] / 0.005) as u32 {
                    for i in 0..=(size[u] / 0.005) as u32 {
                        let mut q = [0f32; 3];
                        q[axis] = side as f32 * size[axis];
                        q[u] = i as f32 * 0.005;
                        q[v] = j as f32 * 0.005;
                        s.points.push(q);
                        s.colors.push(col);
                        s.setup.push((s.origins.len() - 1) as u16);
                    }
                }
            }
        }
        let p = TextureParams {
            texel: 0.01,
            ..Default::default()
        };
        let (t, r) = texture(&m, &s, &p);
        assert_eq!(r.charts, 6);
        assert_eq!(r.pages.len(), 1);
        assert_eq!(r.texels_from_vertices, 0);
        // Total chart area in texels ≈ surface area / texel² (7 m² → 70,000).
        assert!(
            (r.texels_from_points as f64 - 70_000.0).abs() < 2_000.0,
            "{}",
            r.texels_from_points
        );
        // Every face's centre samples its own face's colour, even at the
        // box's edges, where the nearest points belong to two faces.
        for (f, tri) in t.triangles.iter().enumerate() {
            let uv = [0, 1].map(|k| tri.iter().map(|&v| t.uvs[v as usize][k]).sum::<f32>() / 3.0);
            let [a, b, c] = tri.map(|v| t.positions[v as usize]);
            let l = axis_label(cross(sub(b, a), sub(c, a)));
            assert_eq!(
                sample(&t, t.triangle_page[f], uv),
                face_colour[&(l as usize)],
                "face {f}"
            );
        }
        for uv in &t.uvs {
            assert!((0.0..=1.0).contains(&uv[0]) && (0.0..=1.0).contains(&uv[1]));
        }
    }

    #[test]
    fn big_charts_are_split_to_fit_pages_and_packing_never_overlaps() {
        let m = boxed();
        let p = TextureParams {
            texel: 0.005,
            max_size: 128,
            ..Default::default()
        };
        let mut cs = charts(&m, &p);
        assert!(cs.len() > 6, "{}", cs.len());
        let sizes = pack(&mut cs, p.max_size);
        for c in &cs {
            assert!(c.size[0] <= 128 && c.size[1] <= 128);
            let page = sizes[c.page as usize];
            assert!(c.at[0] + c.size[0] <= page[0] && c.at[1] + c.size[1] <= page[1]);
        }
        for (i, x) in cs.iter().enumerate() {
            for y in &cs[i + 1..] {
                if x.page != y.page {
                    continue;
                }
                let apart = x.at[0] + x.size[0] <= y.at[0]
                    || y.at[0] + y.size[0] <= x.at[0]
                    || x.at[1] + x.size[1] <= y.at[1]
                    || y.at[1] + y.size[1] <= x.at[1];
                assert!(apart, "charts overlap");
            }
        }
        // Without points every texel falls back to vertex colours.
        let (_, r) = texture(&m, &ColourSamples::default(), &p);
        assert_eq!(r.texels_from_points, 0);
        assert!(r.texels_from_vertices > 0);
    }
}
