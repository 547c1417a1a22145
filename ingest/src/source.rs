//! Where bytes come from: a file on disk, or memory (tests and fuzzing).

use crate::error::{Error, Result};
use std::io::{self, Cursor, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub trait ReadSeek: Read + Seek + Send + Sync {}
impl<T: Read + Seek + Send + Sync> ReadSeek for T {}

/// A named byte source that can be opened many times, once per reader thread.
#[derive(Clone, Debug)]
pub enum Source {
    File(PathBuf),
    Memory { name: PathBuf, bytes: Arc<[u8]> },
}

impl Source {
    pub fn file(path: impl AsRef<Path>) -> Self {
        Source::File(path.as_ref().to_path_buf())
    }

    pub fn memory(name: impl AsRef<Path>, bytes: impl Into<Arc<[u8]>>) -> Self {
        Source::Memory {
            name: name.as_ref().to_path_buf(),
            bytes: bytes.into(),
        }
    }

    /// The name errors report.
    pub fn path(&self) -> &Path {
        match self {
            Source::File(p) => p,
            Source::Memory { name, .. } => name,
        }
    }

    pub fn open(&self) -> Result<Box<dyn ReadSeek>> {
        match self {
            Source::File(p) => {
                let f = std::fs::File::open(p).map_err(|e| Error::io(p, e))?;
                Ok(Box::new(SeekBuf::new(f, 1 << 20)))
            }
            Source::Memory { bytes, .. } => Ok(Box::new(Cursor::new(bytes.clone()))),
        }
    }

    pub fn len(&self) -> Result<u64> {
        match self {
            Source::File(p) => std::fs::metadata(p)
                .map(|m| m.len())
                .map_err(|e| Error::io(p, e)),
            Source::Memory { bytes, .. } => Ok(bytes.len() as u64),
        }
    }

    pub fn is_empty(&self) -> Result<bool> {
        Ok(self.len()? == 0)
    }

    /// The first `n` bytes (fewer if the source is shorter).
    pub fn head(&self, n: usize) -> Result<Vec<u8>> {
        let mut r = self.open()?;
        let mut buf = Vec::with_capacity(n);
        r.by_ref()
            .take(n as u64)
            .read_to_end(&mut buf)
            .map_err(|e| Error::io(self.path(), e))?;
        Ok(buf)
    }

    /// Whole contents; for formats that are small by nature (OBJ, MTL, glTF JSON).
    pub fn read_all(&self) -> Result<Vec<u8>> {
        match self {
            Source::File(p) => std::fs::read(p).map_err(|e| Error::io(p, e)),
            Source::Memory { bytes, .. } => Ok(bytes.to_vec()),
        }
    }
}

/// A read buffer that survives seeks landing inside it.
///
/// Why not `BufReader`: it drops its buffer on every `seek`, and the E57
/// reader seeks to each 1 KiB page, so a large buffer was refilled per page
/// (8 s of system time per 8 M points, measured).
pub struct SeekBuf<R> {
    inner: R,
    buf: Vec<u8>,
    /// File offset of `buf[0]`.
    start: u64,
    /// Valid bytes in `buf`.
    len: usize,
    pos: u64,
    cap: usize,
}

impl<R: Read + Seek> SeekBuf<R> {
    pub fn new(inner: R, cap: usize) -> Self {
        Self {
            inner,
            buf: Vec::new(),
            start: 0,
            len: 0,
            pos: 0,
            cap,
        }
    }
}

impl<R: Read + Seek> Read for SeekBuf<R> {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        let in_buf = self.pos >= self.start && self.pos < self.start + self.len as u64;
        if !in_buf {
            if out.len() >= self.cap {
                self.inner.seek(SeekFrom::Start(self.pos))?;
                let n = self.inner.read(out)?;
                self.pos += n as u64;
                self.len = 0;
                return Ok(n);
            }
            self.buf.resize(self.cap, 0);
            self.inner.seek(SeekFrom::Start(self.pos))?;
            let mut n = 0;
            while n < self.cap {
                match self.inner.read(&mut self.buf[n..]) {
                    Ok(0) => break,
                    Ok(k) => n += k,
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                    Err(e) => return Err(e),
                }
            }
            self.start = self.pos;
            self.len = n;
            if n == 0 {
                return Ok(0);
            }
        }
        let off = (self.pos - self.start) as usize;
        let k = out.len().min(self.len - off);
        out[..k].copy_from_slice(&self.buf[off..off + k]);
        self.pos += k as u64;
        Ok(k)
    }
}

impl<R: Read + Seek> Seek for SeekBuf<R> {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        self.pos = match to {
            SeekFrom::Start(p) => p,
            SeekFrom::Current(d) => self
                .pos
                .checked_add_signed(d)
                .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "seek before start"))?,
            SeekFrom::End(d) => {
                let end = self.inner.seek(SeekFrom::End(0))?;
                end.checked_add_signed(d).ok_or_else(|| {
                    io::Error::new(io::ErrorKind::InvalidInput, "seek before start")
                })?
            }
        };
        Ok(self.pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seekbuf_reads_like_the_file_whatever_the_seeks() {
        let data: Vec<u8> = (0..100_000u32).map(|i| (i * 7 % 251) as u8).collect();
        let mut r = SeekBuf::new(Cursor::new(data.clone()), 4096);
        let mut s: u64 = 12345;
        for _ in 0..2000 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
            let at = (s >> 33) % 100_000;
            let n = ((s >> 20) % 9000) as usize;
            r.seek(SeekFrom::Start(at)).unwrap();
            let mut got = vec![0u8; n];
            let mut k = 0;
            while k < n {
                let m = r.read(&mut got[k..]).unwrap();
                if m == 0 {
                    break;
                }
                k += m;
            }
            let end = (at as usize + n).min(data.len());
            assert_eq!(&got[..k], &data[at as usize..end]);
        }
        assert_eq!(r.seek(SeekFrom::End(-10)).unwrap(), 99_990);
    }
}
