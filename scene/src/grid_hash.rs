//! A fast, deterministic hasher for small integer grid keys (voxel and grid
//! edge coordinates, the follower's search states). Why: SipHash, std's
//! default, dominated the TSDF and voxel stages; these keys are not
//! attacker-chosen in a way that matters for a batch tool, and a fixed
//! hasher keeps runs identical.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

#[derive(Default, Clone, Copy)]
pub struct GridHasher(u64);

impl Hasher for GridHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for c in bytes.chunks(4) {
            let mut w = [0u8; 4];
            w[..c.len()].copy_from_slice(c);
            self.0 = (self.0.rotate_left(5) ^ u32::from_le_bytes(w) as u64)
                .wrapping_mul(0x517c_c1b7_2722_0a95);
        }
    }

    #[inline]
    fn write_i32(&mut self, i: i32) {
        self.0 = (self.0.rotate_left(5) ^ i as u32 as u64).wrapping_mul(0x517c_c1b7_2722_0a95);
    }

    #[inline]
    fn write_i64(&mut self, i: i64) {
        self.write_i32(i as i32);
        self.write_i32((i >> 32) as i32);
    }

    #[inline]
    fn finish(&self) -> u64 {
        // Spread into the high bits too, which hashbrown uses for its tags.
        let h = self.0;
        (h ^ (h >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9) ^ (h >> 32)
    }
}

pub type GridMap<K, V> = HashMap<K, V, BuildHasherDefault<GridHasher>>;
