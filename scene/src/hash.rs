//! The workspace's one content hash: 64-bit FNV-1a. Byte by byte where the
//! value is recorded (scene.json's input hashes, E57 guids, training
//! fingerprints); by 8-byte words plus the length where only
//! speed matters (the pipeline's currency and output hashes, several GB/s).
//! Not cryptographic.

#[derive(Clone, Copy, Debug)]
pub struct Fnv1a64(u64);

impl Default for Fnv1a64 {
    fn default() -> Self {
        Fnv1a64(Self::OFFSET)
    }
}

impl Fnv1a64 {
    pub const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    pub const PRIME: u64 = 0x0000_0100_0000_01b3;

    /// FNV-1a over each byte.
    pub fn bytes(&mut self, bytes: &[u8]) -> &mut Self {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(Self::PRIME);
        }
        self
    }

    /// FNV-1a over little-endian 8-byte words, then the tail bytes, then
    /// the length (so "ab" + "c" and "a" + "bc" differ).
    pub fn words(&mut self, bytes: &[u8]) -> &mut Self {
        let mut words = bytes.chunks_exact(8);
        for w in &mut words {
            let v = u64::from_le_bytes(w.try_into().expect("8 bytes"));
            self.0 = (self.0 ^ v).wrapping_mul(Self::PRIME);
        }
        for &b in words.remainder() {
            self.0 = (self.0 ^ b as u64).wrapping_mul(Self::PRIME);
        }
        self.0 = (self.0 ^ bytes.len() as u64).wrapping_mul(Self::PRIME);
        self
    }

    pub fn finish(&self) -> u64 {
        self.0
    }

    /// The hash as 16 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// FNV-1a of `bytes` from the standard offset basis.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    Fnv1a64::default().bytes(bytes).finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn published_fnv1a64_values() {
        // The FNV reference test vectors (Fowler, Noll, Vo).
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
        // Words: 8 bytes as one word, then the length.
        let w = u64::from_le_bytes(*b"abcdefgh");
        let want =
            ((Fnv1a64::OFFSET ^ w).wrapping_mul(Fnv1a64::PRIME) ^ 8).wrapping_mul(Fnv1a64::PRIME);
        assert_eq!(Fnv1a64::default().words(b"abcdefgh").finish(), want);
        let (mut a, mut b) = (Fnv1a64::default(), Fnv1a64::default());
        a.words(b"ab").words(b"c");
        b.words(b"a").words(b"bc");
        assert_ne!(a.finish(), b.finish());
    }
}
