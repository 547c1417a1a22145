//! k-nearest-neighbour and radius queries over a cloud (kiddo's immutable
//! k-d tree; distances there are squared).

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use std::num::NonZero;

pub struct Neighbours {
    tree: ImmutableKdTree<f32, 3>,
}

impl Neighbours {
    pub fn new(points: &[[f32; 3]]) -> Self {
        let tree = ImmutableKdTree::new_from_slice(points).expect("a k-d tree over finite points");
        Self { tree }
    }

    /// The `k` nearest points to `p` (including `p` itself when it is in the
    /// cloud), as (index, distance) sorted by distance.
    pub fn nearest(&self, p: &[f32; 3], k: usize, out: &mut Vec<(u32, f32)>) {
        out.clear();
        let Some(k) = NonZero::new(k) else { return };
        for r in self
            .tree
            .query(p)
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .execute()
        {
            out.push((r.item, r.distance.sqrt()));
        }
    }

    /// Up to `max` nearest points within `radius` of `p` (Open3D's hybrid search).
    pub fn nearest_within(&self, p: &[f32; 3], max: usize, radius: f32, out: &mut Vec<(u32, f32)>) {
        out.clear();
        let Some(max) = NonZero::new(max) else { return };
        for r in self
            .tree
            .query(p)
            .nearest_n::<SquaredEuclidean<f32>>(max)
            .within(radius * radius)
            .execute()
        {
            out.push((r.item, r.distance.sqrt()));
        }
    }

    /// How many points lie within `radius` of `p` (inclusive).
    pub fn count_within(&self, p: &[f32; 3], radius: f32) -> usize {
        self.tree
            .query(p)
            .within::<SquaredEuclidean<f32>>(radius * radius)
            .unsorted()
            .execute()
            .len()
    }
}
