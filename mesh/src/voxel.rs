//! Streaming voxel down-sampling: the centroid of position, intensity and
//! colour per occupied voxel (Open3D's `voxel_down_sample` definition), with
//! the setup that contributed most points to the voxel.
//!
//! How: points are appended to a pending buffer (32-byte records: packed
//! voxel key + offset from the voxel's centre + attributes) and reduced in
//! batches: a radix partition on the key's top bits, then, per partition,
//! aggregation in a small in-cache hash table and a sort of its voxels.
//! Why not one hash map for the cloud: 8 M random probes into a table of
//! millions of voxels cost 0.6× Open3D's time; streaming records through
//! cache-sized partitions costs a fraction of it, in parallel, and sorted
//! runs merge setups linearly.
//!
//! Determinism: within a batch a voxel's points are summed in stream order;
//! batches, and then setups in setup order, are merged by key, and voxels
//! are emitted sorted by voxel index, so the output does not depend on
//! thread scheduling.

use rayon::prelude::*;
use scene::grid_hash::GridMap;

/// 40 bytes: positions are summed relative to the voxel's centre in f32
/// (exact enough: offsets are within ±size/2).
#[derive(Clone, Copy, Debug, Default)]
pub struct Cell {
    pub sum: [f32; 3],
    pub intensity: f32,
    pub color: [u32; 3],
    pub count: u32,
    /// (setup, points it put here): the majority setup after merging.
    pub setup: (u32, u32),
}

impl Cell {
    /// One more point: the latest setup's id, with the points counted so
    /// far (a grid's own points are all its setup's until merged).
    #[inline]
    fn add(&mut self, r: &Pending) {
        for k in 0..3 {
            self.sum[k] += r.offset[k];
            self.color[k] += r.color[k] as u32;
        }
        self.intensity += r.intensity;
        self.count += 1;
        self.setup = (r.setup, self.setup.1 + 1);
    }
}

/// A point waiting to be reduced: 32 bytes.
#[derive(Clone, Copy, Debug, Default)]
struct Pending {
    key: u64,
    offset: [f32; 3],
    intensity: f32,
    color: [u8; 4],
    setup: u32,
}

/// Packed keys hold 21 bits per axis around 0: ±10 km at 1 cm.
const BITS: u32 = 21;
const BIAS: i64 = 1 << (BITS - 1);
const MASK: u64 = (1 << BITS) - 1;

/// Packed keys: `(x, y, z)` biased by 2^20, x in the top bits, so their
/// order is the lexicographic order of the coordinates (see [`record`]).
fn unpack(key: u64) -> [i64; 3] {
    [
        (key >> (2 * BITS)) as i64 - BIAS,
        ((key >> BITS) & MASK) as i64 - BIAS,
        (key & MASK) as i64 - BIAS,
    ]
}

#[inline]
fn x_of(key: u64) -> u64 {
    key >> (2 * BITS)
}

#[inline]
fn y_of(key: u64) -> u64 {
    (key >> BITS) & MASK
}

/// Points buffered before a reduction: 256 MB of records at most, reused,
/// so a cloud of up to 8 M points is one batch and no merge.
const BATCH: usize = 1 << 23;

/// Reduced batches kept before they are merged into one.
const RUNS: usize = 8;

/// Marks a record whose voxel lies beyond the packed range (packed keys
/// stay below 2^63).
const FAR: u64 = u64::MAX;

/// A reduced batch: segments in key order, each sorted, keys unique.
type Run = Vec<Vec<(u64, Cell)>>;

/// Voxels of one setup (or of a merge).
pub struct VoxelGrid {
    pub size: f64,
    /// Grid origin (voxel (0,0,0) spans `[origin, origin + size)`).
    pub origin: [f64; 3],
    /// Reduced batches in stream order; merged into one when there are
    /// [`RUNS`] of them.
    runs: Vec<Run>,
    pending: Vec<Pending>,
    /// Lowest and highest (x, y) of the pending keys: the partitions' range.
    lo: [u64; 2],
    hi: [u64; 2],
    /// Voxels beyond the packed range (stray points kilometres away): rare,
    /// kept exactly in a map.
    far: GridMap<[i64; 3], Cell>,
    /// Pending points that trigger a reduction.
    batch: usize,
    /// The reduction's partitioned copy, kept between batches.
    scratch: Vec<Pending>,
}

impl VoxelGrid {
    pub fn new(size: f64, origin: [f64; 3]) -> Self {
        Self {
            size,
            origin,
            runs: Vec::new(),
            pending: Vec::new(),
            lo: [u64::MAX; 2],
            hi: [0; 2],
            far: GridMap::default(),
            batch: BATCH,
            scratch: Vec::new(),
        }
    }

    /// Voxel centres on multiples of `size`. Why not corners: surfaces built
    /// on round coordinates (virtual buildings, CAD) would straddle voxel
    /// faces and double the count (3.37 M vs 2.42 M voxels measured on a
    /// virtual scan); Open3D avoids this by anchoring at min − size/2, which
    /// a stream cannot know up front.
    pub fn centred(size: f64) -> Self {
        Self::new(size, [-size / 2.0; 3])
    }

    #[inline]
    pub fn key(&self, p: [f64; 3]) -> [i64; 3] {
        key_of(self.size, self.origin, p)
    }

    /// The centre of voxel `k`.
    #[inline]
    pub fn centre(&self, k: [i64; 3]) -> [f64; 3] {
        centre_of(self.size, self.origin, k)
    }

    /// `r`, the record of `p`, into the map of far voxels.
    fn add_far(&mut self, p: [f64; 3], r: &Pending) {
        let key = self.key(p);
        self.far.entry(key).or_default().add(r);
    }

    fn reserve(&mut self) {
        if self.pending.capacity() == 0 {
            // One allocation for the whole stream (pages are touched only
            // as used), not a doubling copy per growth.
            self.pending.reserve_exact(self.batch);
        }
    }

    #[inline]
    pub fn add(&mut self, p: [f64; 3], intensity: f32, color: [u8; 3], setup: u32) {
        let r = record(self.size, self.origin, p, intensity, color, setup);
        if r.key == FAR {
            return self.add_far(p, &r);
        }
        self.reserve();
        let (x, y) = (x_of(r.key), y_of(r.key));
        self.lo = [self.lo[0].min(x), self.lo[1].min(y)];
        self.hi = [self.hi[0].max(x), self.hi[1].max(y)];
        self.pending.push(r);
        if self.pending.len() >= self.batch {
            self.flush();
        }
    }

    /// [`add`](Self::add) for points `0..n` given by `point(i)` =
    /// (position, intensity, colour), in that order, for a whole cloud in
    /// memory: the keys are computed in parallel and the records written
    /// straight to their partitions (no pending buffer), `point` being
    /// called twice per point. The same voxels as adding the points one by
    /// one, bit for bit when nothing is added after (a later `add` starts a
    /// new batch where one by one it would have filled the last one).
    pub fn add_many(
        &mut self,
        n: usize,
        setup: u32,
        point: impl Fn(usize) -> ([f64; 3], f32, [u8; 3]) + Sync,
    ) {
        // Top up a started batch one by one, so batches end where `add`'s do.
        let mut done = 0;
        while done < n && !self.pending.is_empty() {
            let (p, intensity, color) = point(done);
            self.add(p, intensity, color, setup);
            done += 1;
        }
        let (size, origin) = (self.size, self.origin);
        let mut keys: Vec<u64> = Vec::new();
        while done < n {
            let m = (n - done).min(self.batch);
            keys.clear();
            keys.par_extend((done..done + m).into_par_iter().map(|i| {
                let (p, intensity, color) = point(i);
                record(size, origin, p, intensity, color, setup).key
            }));
            let (lo, hi, far) = keys
                .par_iter()
                .fold(
                    || ([u64::MAX; 2], [0u64; 2], false),
                    |(lo, hi, far), &k| {
                        if k == FAR {
                            return (lo, hi, true);
                        }
                        let (x, y) = (x_of(k), y_of(k));
                        (
                            [lo[0].min(x), lo[1].min(y)],
                            [hi[0].max(x), hi[1].max(y)],
                            far,
                        )
                    },
                )
                .reduce(
                    || ([u64::MAX; 2], [0u64; 2], false),
                    |a, b| {
                        (
                            [a.0[0].min(b.0[0]), a.0[1].min(b.0[1])],
                            [a.1[0].max(b.1[0]), a.1[1].max(b.1[1])],
                            a.2 || b.2,
                        )
                    },
                );
            if far {
                for (j, _) in keys.iter().enumerate().filter(|(_, &k)| k == FAR) {
                    let (p, intensity, color) = point(done + j);
                    self.add_far(p, &record(size, origin, p, intensity, color, setup));
                }
            }
            let keys = &keys;
            let run = reduce(
                m,
                |j| keys[j],
                |j| {
                    let (p, intensity, color) = point(done + j);
                    record(size, origin, p, intensity, color, setup)
                },
                lo,
                hi,
                &mut self.scratch,
            );
            self.runs.push(run);
            if self.runs.len() >= RUNS {
                self.collapse();
            }
            done += m;
        }
    }

    /// Reduce the pending points into a run.
    fn flush(&mut self) {
        if !self.pending.is_empty() {
            let pending = &self.pending;
            let run = reduce(
                pending.len(),
                |i| pending[i].key,
                |i| pending[i],
                self.lo,
                self.hi,
                &mut self.scratch,
            );
            self.pending.clear();
            (self.lo, self.hi) = ([u64::MAX; 2], [0; 2]);
            self.runs.push(run);
        }
        if self.runs.len() >= RUNS {
            self.collapse();
        }
    }

    /// Merge the runs into one. The same grid: the later run's setup id,
    /// counts added (as `add` does point by point).
    fn collapse(&mut self) {
        if self.runs.len() > 1 {
            let runs = std::mem::take(&mut self.runs);
            self.runs.push(merge_runs(runs));
        }
    }

    /// Reduce what is pending and let the buffers go: call it when a
    /// stream ends and the grid waits to be merged (`merge` and `centroids`
    /// call it themselves).
    pub fn finish(&mut self) {
        self.flush();
        self.collapse();
        self.pending = Vec::new();
        self.scratch = Vec::new();
    }

    /// Fold `other` (a later setup) into `self`.
    pub fn merge(&mut self, mut other: VoxelGrid) {
        self.finish();
        other.finish();
        // Strictly more wins, so ties keep the earlier setup.
        let majority = |a: (u32, u32), b: (u32, u32)| if b.1 > a.1 { b } else { a };
        let mine = self.runs.pop().unwrap_or_default();
        let theirs = other.runs.pop().unwrap_or_default();
        self.runs.push(vec![merge_sorted(&mine, &theirs, majority)]);
        let mut far: Vec<_> = other.far.into_iter().collect();
        far.sort_unstable_by_key(|(k, _)| *k);
        for (k, o) in far {
            let c = self.far.entry(k).or_default();
            *c = combine(*c, &o, majority);
        }
    }

    /// Centroids sorted by voxel index.
    pub fn centroids(&mut self) -> Vec<([f64; 3], f32, [u8; 3], u32)> {
        self.finish();
        let (size, origin) = (self.size, self.origin);
        let centroid = move |k: [i64; 3], c: &Cell| {
            let n = c.count as f64;
            let centre = centre_of(size, origin, k);
            (
                [0, 1, 2].map(|i| centre[i] + c.sum[i] as f64 / n),
                (c.intensity as f64 / n) as f32,
                // + 0.5 then truncation: `round` for these non-negative
                // means, without a libm call per channel.
                c.color.map(|s| (s as f64 / n + 0.5) as u8),
                c.setup.0,
            )
        };
        let run = self.runs.pop().unwrap_or_default();
        if !self.far.is_empty() {
            let mut all: Vec<([i64; 3], &Cell)> = run
                .iter()
                .flatten()
                .map(|(k, c)| (unpack(*k), c))
                .chain(self.far.iter().map(|(k, c)| (*k, c)))
                .collect();
            all.sort_unstable_by_key(|(k, _)| *k);
            return all.into_iter().map(|(k, c)| centroid(k, c)).collect();
        }
        // Each segment writes its own slice of the output, in parallel.
        let total = run.iter().map(Vec::len).sum();
        let mut out = Vec::with_capacity(total);
        let mut slices = Vec::with_capacity(run.len());
        let mut rest = &mut out.spare_capacity_mut()[..total];
        for seg in &run {
            let (head, tail) = rest.split_at_mut(seg.len());
            slices.push((seg, head));
            rest = tail;
        }
        slices.into_par_iter().for_each(|(seg, dst)| {
            for ((k, c), d) in seg.iter().zip(dst) {
                d.write(centroid(unpack(*k), c));
            }
        });
        // SAFETY: the slices cover `out[..total]` exactly and every element
        // of each was written above.
        unsafe { out.set_len(total) };
        out
    }
}

/// Voxel index along one axis: `floor((v - origin) / size)`, the floor by
/// hand (without SSE4.1 in the baseline target `floor` is a libm call).
#[inline(always)]
fn axis_key(v: f64, origin: f64, size: f64) -> i64 {
    let q = (v - origin) / size;
    let t = q as i64;
    t - ((t as f64) > q) as i64
}

#[inline(always)]
fn key_of(size: f64, origin: [f64; 3], p: [f64; 3]) -> [i64; 3] {
    [
        axis_key(p[0], origin[0], size),
        axis_key(p[1], origin[1], size),
        axis_key(p[2], origin[2], size),
    ]
}

#[inline(always)]
fn centre_of(size: f64, origin: [f64; 3], k: [i64; 3]) -> [f64; 3] {
    [
        origin[0] + (k[0] as f64 + 0.5) * size,
        origin[1] + (k[1] as f64 + 0.5) * size,
        origin[2] + (k[2] as f64 + 0.5) * size,
    ]
}

#[inline(always)]
fn record(
    size: f64,
    origin: [f64; 3],
    p: [f64; 3],
    intensity: f32,
    color: [u8; 3],
    setup: u32,
) -> Pending {
    let k = key_of(size, origin, p);
    let c = centre_of(size, origin, k);
    // One range test for all three axes: the biased values fit 21 bits.
    let biased = [
        (k[0] + BIAS) as u64,
        (k[1] + BIAS) as u64,
        (k[2] + BIAS) as u64,
    ];
    let key = if (biased[0] | biased[1] | biased[2]) >> BITS == 0 {
        (biased[0] << (2 * BITS)) | (biased[1] << BITS) | biased[2]
    } else {
        FAR
    };
    Pending {
        key,
        offset: [
            (p[0] - c[0]) as f32,
            (p[1] - c[1]) as f32,
            (p[2] - c[2]) as f32,
        ],
        intensity,
        color: [color[0], color[1], color[2], 0],
        setup,
    }
}

fn combine(a: Cell, b: &Cell, setup: impl Fn((u32, u32), (u32, u32)) -> (u32, u32)) -> Cell {
    Cell {
        sum: [0, 1, 2].map(|i| a.sum[i] + b.sum[i]),
        intensity: a.intensity + b.intensity,
        color: [0, 1, 2].map(|i| a.color[i] + b.color[i]),
        count: a.count + b.count,
        setup: if a.count == 0 {
            b.setup
        } else {
            setup(a.setup, b.setup)
        },
    }
}

/// Merge runs in stream order pairwise, halves in parallel.
fn merge_runs(mut runs: Vec<Run>) -> Run {
    if runs.len() <= 1 {
        return runs.pop().unwrap_or_default();
    }
    let right = runs.split_off(runs.len() / 2);
    let (a, b) = rayon::join(|| merge_runs(runs), || merge_runs(right));
    vec![merge_sorted(&a, &b, |a, b| (b.0, a.1 + b.1))]
}

/// Merge two key-sorted runs, combining equal keys (`a` first).
fn merge_sorted(
    a: &Run,
    b: &Run,
    setup: impl Fn((u32, u32), (u32, u32)) -> (u32, u32) + Copy,
) -> Vec<(u64, Cell)> {
    let mut out = Vec::with_capacity(a.iter().chain(b).map(Vec::len).sum());
    let (mut a, mut b) = (a.iter().flatten().peekable(), b.iter().flatten().peekable());
    loop {
        match (a.peek(), b.peek()) {
            (Some(x), Some(y)) => match x.0.cmp(&y.0) {
                std::cmp::Ordering::Less => out.push(*a.next().unwrap()),
                std::cmp::Ordering::Greater => out.push(*b.next().unwrap()),
                std::cmp::Ordering::Equal => {
                    out.push((x.0, combine(x.1, &y.1, setup)));
                    a.next();
                    b.next();
                }
            },
            (Some(_), None) => out.extend(a.by_ref().copied()),
            (None, Some(_)) => out.extend(b.by_ref().copied()),
            (None, None) => return out,
        }
    }
}

/// Sum the records of one partition per voxel (a hash table sized for the
/// partition, so it stays in cache; stream order kept within a voxel) and
/// append its voxels to `out` sorted by key.
fn reduce_partition(recs: &[Pending], table: &mut Vec<u32>, out: &mut Vec<(u64, Cell)>) {
    const EMPTY: u32 = u32::MAX;
    let bits = (recs.len() * 2).next_power_of_two().trailing_zeros().max(4);
    table.clear();
    table.resize(1 << bits, EMPTY);
    let slots = table.len() - 1;
    let start = out.len();
    for r in recs {
        // Fibonacci hashing: the top bits of the product mix every key bit.
        let mut h = (r.key.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (64 - bits)) as usize;
        loop {
            let slot = table[h];
            if slot == EMPTY {
                table[h] = (out.len() - start) as u32;
                out.push((r.key, Cell::default()));
            } else if out[start + slot as usize].0 != r.key {
                h = (h + 1) & slots;
                continue;
            }
            out[start + table[h] as usize].1.add(r);
            break;
        }
    }
    out[start..].sort_unstable_by_key(|c| c.0);
}

/// Partitions of the radix pass: 2^11 write streams, few enough for the
/// TLB and write-combining to keep up.
const PARTITION_BITS: u32 = 11;

/// Records `0..n` → a run: `key(i)` is record `i`'s key (cheap; [`FAR`]
/// ones are skipped), `rec(i)` the record itself, read once; the keys'
/// (x, y) lie within `lo..=hi`.
fn reduce(
    n: usize,
    key: impl Fn(usize) -> u64 + Sync,
    rec: impl Fn(usize) -> Pending + Sync,
    lo: [u64; 2],
    hi: [u64; 2],
    scratch: &mut Vec<Pending>,
) -> Run {
    if n < 1 << 16 {
        let recs: Vec<Pending> = (0..n).filter(|&i| key(i) != FAR).map(rec).collect();
        let mut out = Vec::new();
        reduce_partition(&recs, &mut Vec::new(), &mut out);
        return vec![out];
    }
    // Partition by (x, y) relative to the lowest: monotone in the key, so
    // partitions in order, each sorted, are sorted.
    let y_bits = 64 - (hi[1] - lo[1]).leading_zeros();
    let xy_bits = y_bits + (64 - (hi[0] - lo[0]).leading_zeros());
    let shift = xy_bits.saturating_sub(PARTITION_BITS);
    let part =
        move |key: u64| ((((x_of(key) - lo[0]) << y_bits) | (y_of(key) - lo[1])) >> shift) as usize;
    let parts = 1usize << (xy_bits - shift);

    // Histogram per chunk, exclusive prefix over (partition, chunk), then
    // each chunk scatters its records to its own slots: stable, disjoint.
    let chunk = n.div_ceil(rayon::current_num_threads() * 4).max(1 << 14);
    let chunks: Vec<std::ops::Range<usize>> = (0..n)
        .step_by(chunk)
        .map(|s| s..(s + chunk).min(n))
        .collect();
    let hists: Vec<Vec<u32>> = chunks
        .par_iter()
        .map(|c| {
            let mut h = vec![0u32; parts];
            for k in c.clone().map(&key).filter(|&k| k != FAR) {
                h[part(k)] += 1;
            }
            h
        })
        .collect();
    let mut starts = vec![0usize; parts + 1];
    let mut offsets: Vec<Vec<usize>> = vec![vec![0; parts]; hists.len()];
    let mut limits = offsets.clone();
    let mut at = 0usize;
    for p in 0..parts {
        starts[p] = at;
        for (c, h) in hists.iter().enumerate() {
            offsets[c][p] = at;
            at += h[p] as usize;
            limits[c][p] = at;
        }
    }
    starts[parts] = at;
    // Not zero-filled first: the scatter writes every slot, and the pages
    // are first touched by both threads in parallel.
    scratch.clear();
    scratch.reserve_exact(at);
    struct Slots(*mut Pending);
    // SAFETY: every (chunk, partition) pair owns the disjoint index range
    // its histogram counted, so no two threads write the same slot.
    unsafe impl Sync for Slots {}
    let slots = Slots(scratch.as_mut_ptr());
    chunks
        .par_iter()
        .zip(offsets.par_iter_mut())
        .zip(&limits)
        .for_each(|((c, off), limit)| {
            let slots = &slots;
            for i in c.clone().filter(|&i| key(i) != FAR) {
                let r = rec(i);
                let p = part(r.key);
                // A `rec` disagreeing with `key` (an impure `add_many`
                // closure) must not write out of its range.
                assert!(off[p] < limit[p], "records changed between passes");
                // SAFETY: see `Slots`; `off[p]` is below its range's end.
                unsafe { slots.0.add(off[p]).write(r) };
                off[p] += 1;
            }
        });
    assert!(offsets == limits, "records changed between passes");
    // SAFETY: every (chunk, partition) range was written up to its end
    // (checked just above), so all `at` slots of the reserved capacity are.
    unsafe { scratch.set_len(at) };
    let scattered = &scratch[..];
    (0..parts)
        .into_par_iter()
        .fold(
            || (Vec::new(), Vec::new()),
            |(mut table, mut out): (Vec<u32>, Vec<(u64, Cell)>), p| {
                reduce_partition(&scattered[starts[p]..starts[p + 1]], &mut table, &mut out);
                (table, out)
            },
        )
        .map(|(_, out)| out)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centroid_and_majority_setup_by_hand() {
        let mut a = VoxelGrid::new(1.0, [0.0; 3]);
        a.add([0.1, 0.1, 0.1], 0.2, [10, 20, 30], 0);
        a.add([0.3, 0.5, 0.9], 0.4, [30, 40, 50], 0);
        a.add([1.5, 0.5, 0.5], 1.0, [0, 0, 0], 0);
        let mut b = VoxelGrid::new(1.0, [0.0; 3]);
        for _ in 0..3 {
            b.add([0.5, 0.5, 0.5], 0.0, [0, 0, 0], 1);
        }
        a.merge(b);
        let c = a.centroids();
        assert_eq!(c.len(), 2);
        // Voxel (0,0,0): five points, mean of the hand-listed coordinates
        // (to f32 precision of the offsets from the voxel centre).
        let (p, i, col, setup) = c[0];
        assert!((p[0] - (0.1 + 0.3 + 1.5) / 5.0).abs() < 1e-7);
        assert!((p[2] - (0.1 + 0.9 + 1.5) / 5.0).abs() < 1e-7);
        assert!((i - 0.12).abs() < 1e-6);
        assert_eq!(col, [8, 12, 16]);
        assert_eq!(setup, 1, "setup 1 put 3 of 5 points here");
        assert!((0..3).all(|k| (c[1].0[k] - [1.5, 0.5, 0.5][k]).abs() < 1e-7));
        assert_eq!(c[1].3, 0);
    }

    /// (position, intensity, colour, setup) of an input point.
    type Input = ([f64; 3], f32, [u8; 3], u32);
    /// (voxel, centroid, intensity, colour, majority setup).
    type Expected = ([i64; 3], [f64; 3], f64, [u8; 3], u32);
    /// Per voxel: sums of position, intensity, colour; count; points per setup.
    type Sums = (
        [f64; 3],
        f64,
        [f64; 3],
        u32,
        std::collections::BTreeMap<u32, u32>,
    );

    /// The definition computed the obvious way: a map from voxel to f64 sums.
    fn brute(pts: &[Input], size: f64) -> Vec<Expected> {
        let g = VoxelGrid::centred(size);
        let mut m: std::collections::BTreeMap<[i64; 3], Sums> = Default::default();
        for (p, i, c, s) in pts {
            let e = m.entry(g.key(*p)).or_default();
            for k in 0..3 {
                e.0[k] += p[k];
                e.2[k] += c[k] as f64;
            }
            e.1 += *i as f64;
            e.3 += 1;
            *e.4.entry(*s).or_default() += 1;
        }
        m.into_iter()
            .map(|(k, (p, i, c, n, setups))| {
                let n = n as f64;
                // Most points wins; ties go to the lowest setup (the earlier one).
                let best = setups
                    .iter()
                    .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
                    .unwrap();
                (
                    k,
                    p.map(|v| v / n),
                    i / n,
                    c.map(|v| (v / n).round() as u8),
                    *best.0,
                )
            })
            .collect()
    }

    #[test]
    fn batched_parallel_reduction_equals_the_definition() {
        // 3 setups of 120 k points in a 1.2 × 0.3 × 0.4 m box at 1 cm
        // (137 k voxels: 2–3 points each, most shared by setups), plus points
        // far beyond the packed range; a partitioned batch and a small one per setup.
        let mut rng = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut pts = Vec::new();
        for s in 0..3u32 {
            for i in 0..120_000 {
                let p = if i % 40_000 == 7 {
                    [3.0e7 * (s as f64 + 1.0), -0.2, 4.0e6]
                } else {
                    [next() * 1.2 - 0.6, next() * 0.3 + 5.0, next() * 0.4 - 0.1]
                };
                let c = [(next() * 255.0) as u8, (i % 256) as u8, s as u8 * 60];
                pts.push((p, next() as f32, c, s));
            }
        }
        let mut merged = VoxelGrid::centred(0.01);
        for s in 0..3u32 {
            let mut g = VoxelGrid::centred(0.01);
            g.batch = 100_000;
            let mine: Vec<_> = pts.iter().filter(|x| x.3 == s).collect();
            if s == 1 {
                g.add_many(mine.len(), s, |i| (mine[i].0, mine[i].1, mine[i].2));
            } else {
                for (p, i, c, setup) in &mine {
                    g.add(*p, *i, *c, *setup);
                }
            }
            merged.merge(g);
        }
        let got = merged.centroids();
        let want = brute(&pts, 0.01);
        assert_eq!(got.len(), want.len());
        assert!(want.len() > 130_000, "{} voxels", want.len());
        for (g, w) in got.iter().zip(&want) {
            let centre = merged.centre(w.0);
            assert!(
                (0..3).all(|k| (g.0[k] - w.1[k]).abs() < 1e-6 * (1.0 + centre[k].abs() * 1e-3)),
                "{g:?} vs {w:?}"
            );
            assert!((g.1 as f64 - w.2).abs() < 1e-5);
            assert!(
                g.2.iter().zip(&w.3).all(|(a, b)| a.abs_diff(*b) <= 1),
                "{g:?} vs {w:?}"
            );
            assert_eq!(g.3, w.4, "majority setup of voxel {:?}", w.0);
        }
    }

    #[test]
    fn adding_many_in_parallel_equals_adding_one_by_one() {
        let pts: Vec<[f64; 3]> = (0..300_000)
            .map(|i| {
                let t = i as f64 * 0.618_034;
                [
                    t.sin() * 2.0,
                    (t * 0.37).cos(),
                    (i % 977) as f64 * 0.003 - 1.0,
                ]
            })
            .chain([[5.0e8, 0.0, 0.0]])
            .collect();
        let color = |i: usize| [(i % 251) as u8, (i % 13) as u8, 7];
        let (mut a, mut b) = (VoxelGrid::centred(0.005), VoxelGrid::centred(0.005));
        a.batch = 70_000;
        b.batch = 70_000;
        for (i, p) in pts.iter().enumerate() {
            a.add(*p, i as f32 * 1e-6, color(i), 4);
        }
        b.add_many(pts.len(), 4, |i| (pts[i], i as f32 * 1e-6, color(i)));
        let (a, b) = (a.centroids(), b.centroids());
        assert!(a.len() > 100_000);
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "bit for bit");
    }

    #[test]
    fn negative_coordinates_floor_into_their_own_voxel() {
        let g = VoxelGrid::new(0.5, [0.0; 3]);
        assert_eq!(g.key([-0.1, 0.1, -0.6]), [-1, 0, -2]);
    }
}
