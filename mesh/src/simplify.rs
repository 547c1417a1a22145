//! Quadric-error simplification to a triangle budget and an absolute error
//! bound (meshoptimizer through the `meshopt` crate). Edges collapse onto
//! existing vertices, so per-vertex colours stay valid; flat walls and floors
//! collapse to few triangles while edges and doorways keep their shape
//! within the error bound.

use crate::tsdf::ColoredMesh;

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct SimplifyParams {
    pub max_triangles: usize,
    /// Largest allowed deviation, metres.
    pub max_error: f32,
}

impl Default for SimplifyParams {
    fn default() -> Self {
        Self {
            max_triangles: 1_000_000,
            max_error: 0.005,
        }
    }
}

/// Simplify an index buffer over `positions` towards `target` indices
/// within `max_error` (absolute); with `lock_border`, open borders (e.g.
/// between material groups) stay where they are. Returns the new index
/// buffer and the error reached.
pub fn simplify_indices(
    positions: &[[f32; 3]],
    indices: &[u32],
    target: usize,
    max_error: f32,
    lock_border: bool,
) -> (Vec<u32>, f32) {
    if indices.is_empty() {
        return (Vec::new(), 0.0);
    }
    let bytes: Vec<u8> = positions
        .iter()
        .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()))
        .collect();
    let adapter = meshopt::VertexDataAdapter::new(&bytes, 12, 0).expect("12-byte positions");
    let mut options = meshopt::SimplifyOptions::ErrorAbsolute;
    options |= if lock_border {
        meshopt::SimplifyOptions::LockBorder
    } else {
        meshopt::SimplifyOptions::Prune
    };
    let mut error = 0.0f32;
    let out = meshopt::simplify(
        indices,
        &adapter,
        target.min(indices.len()),
        max_error,
        options,
        Some(&mut error),
    );
    (out, error)
}

/// For each vertex, its index among the vertices `indices` uses (first use
/// order), `u32::MAX` if unused; and how many are used.
pub fn compact(indices: &[u32], n_vertices: usize) -> (Vec<u32>, usize) {
    let mut remap = vec![u32::MAX; n_vertices];
    let mut n = 0;
    for &i in indices {
        if remap[i as usize] == u32::MAX {
            remap[i as usize] = n as u32;
            n += 1;
        }
    }
    (remap, n)
}

/// A per-vertex attribute carried through [`compact`]'s `remap`; an absent
/// (empty) attribute stays empty.
pub fn remap_attribute<T: Copy + Default>(attr: &[T], remap: &[u32], n: usize) -> Vec<T> {
    if attr.is_empty() {
        return Vec::new();
    }
    let mut v = vec![T::default(); n];
    for (old, &new) in remap.iter().enumerate() {
        if new != u32::MAX {
            v[new as usize] = attr[old];
        }
    }
    v
}

/// The simplified mesh, with unused vertices dropped (order kept), and the
/// error meshoptimizer reports (metres).
pub fn simplify(m: &ColoredMesh, p: &SimplifyParams) -> (ColoredMesh, f32) {
    if m.triangles.is_empty() {
        return (m.clone(), 0.0);
    }
    let indices: Vec<u32> = m.triangles.iter().flatten().copied().collect();
    let (out, error) = simplify_indices(
        &m.positions,
        &indices,
        p.max_triangles * 3,
        p.max_error,
        false,
    );
    let (remap, n) = compact(&out, m.positions.len());
    let mut res = ColoredMesh {
        positions: remap_attribute(&m.positions, &remap, n),
        colors: remap_attribute(&m.colors, &remap, n),
        triangles: Vec::new(),
    };
    res.triangles = out
        .chunks_exact(3)
        .map(|t| {
            [
                remap[t[0] as usize],
                remap[t[1] as usize],
                remap[t[2] as usize],
            ]
        })
        .collect();
    (res, error)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_finely_tessellated_square_collapses_and_stays_flat() {
        let n = 50;
        let mut m = ColoredMesh::default();
        for j in 0..=n {
            for i in 0..=n {
                m.positions
                    .push([i as f32 / n as f32, j as f32 / n as f32, 0.0]);
                m.colors.push([i as u8, j as u8, 0]);
            }
        }
        let id = |i: u32, j: u32| j * (n + 1) + i;
        for j in 0..n {
            for i in 0..n {
                m.triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                m.triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let (s, err) = simplify(
            &m,
            &SimplifyParams {
                max_triangles: 10,
                max_error: 0.001,
            },
        );
        assert!(
            s.triangles.len() <= 10 && !s.triangles.is_empty(),
            "{}",
            s.triangles.len()
        );
        assert!(s.positions.iter().all(|p| p[2] == 0.0) && err <= 0.001);
        // Every kept vertex keeps its own colour.
        for (p, c) in s.positions.iter().zip(&s.colors) {
            assert_eq!(
                *c,
                [
                    (p[0] * n as f32).round() as u8,
                    (p[1] * n as f32).round() as u8,
                    0
                ]
            );
        }
    }
}
