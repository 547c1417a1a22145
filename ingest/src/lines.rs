//! Reading text in large blocks that end on line boundaries.

use crate::source::ReadSeek;
use std::io::{self, Read, Seek, SeekFrom};

/// Yields blocks of whole lines from `[start, start + len)` of a reader.
pub struct LineBlocks {
    reader: Box<dyn ReadSeek>,
    remaining: u64,
    carry: Vec<u8>,
    block: usize,
    /// Absolute offset of the next block's first byte.
    pub offset: u64,
}

impl LineBlocks {
    pub fn new(
        mut reader: Box<dyn ReadSeek>,
        start: u64,
        len: Option<u64>,
        block: usize,
    ) -> io::Result<Self> {
        reader.seek(SeekFrom::Start(start))?;
        Ok(Self {
            reader,
            remaining: len.unwrap_or(u64::MAX),
            carry: Vec::new(),
            block,
            offset: start,
        })
    }

    /// Next block of complete lines (the last one may lack its newline), or
    /// `None` at the end. The returned buffer always ends after a `\n` except
    /// at the end of the range.
    pub fn next_block(&mut self) -> io::Result<Option<Vec<u8>>> {
        let mut buf = std::mem::take(&mut self.carry);
        loop {
            if self.remaining == 0 {
                break;
            }
            let want = (self.block.saturating_sub(buf.len())).max(64 * 1024) as u64;
            let want = want.min(self.remaining) as usize;
            let old = buf.len();
            buf.resize(old + want, 0);
            let got = read_full(&mut self.reader, &mut buf[old..])?;
            buf.truncate(old + got);
            self.remaining -= got as u64;
            if got < want {
                self.remaining = 0;
            }
            if let Some(nl) = memchr::memrchr(b'\n', &buf[old..]) {
                let cut = old + nl + 1;
                if buf.len() >= self.block || self.remaining == 0 {
                    self.carry = buf[cut..].to_vec();
                    buf.truncate(cut);
                    break;
                }
            }
        }
        if buf.is_empty() {
            return Ok(None);
        }
        self.offset += buf.len() as u64;
        Ok(Some(buf))
    }
}

fn read_full(r: &mut dyn Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Iterate the lines of a block (without their `\n`).
pub fn lines(block: &[u8]) -> impl Iterator<Item = &[u8]> {
    let body = block.strip_suffix(b"\n").unwrap_or(block);
    let empty = block.is_empty();
    body.split(|&b| b == b'\n')
        .take(if empty { 0 } else { usize::MAX })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    #[test]
    fn blocks_end_on_newlines_and_cover_everything() {
        let text: Vec<u8> = (0..5000)
            .map(|i| format!("line {i}\n"))
            .collect::<String>()
            .into_bytes();
        let mut text2 = text.clone();
        text2.extend_from_slice(b"last-without-newline");
        let mut lb = LineBlocks::new(Box::new(Cursor::new(text2.clone())), 0, None, 1000).unwrap();
        let mut all = Vec::new();
        let mut n = 0;
        while let Some(b) = lb.next_block().unwrap() {
            all.extend_from_slice(&b);
            n += lines(&b).count();
        }
        assert_eq!(all, text2);
        assert_eq!(n, 5001);
    }
}
