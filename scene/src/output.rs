//! Atomic output: write beside the target, rename over it when complete, so a
//! failed run never leaves a partial file.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file being written; it appears at `path` only on [`AtomicFile::commit`].
/// Dropped without commit, the temporary file is removed.
pub struct AtomicFile {
    path: PathBuf,
    tmp: Option<tempfile::NamedTempFile>,
    writer: Option<BufWriter<File>>,
}

impl AtomicFile {
    pub fn create(path: impl AsRef<Path>) -> io::Result<Self> {
        let path = path.as_ref().to_path_buf();
        let dir = folder_of(&path).to_path_buf();
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(".partial")
            .permissions(output_permissions())
            .tempfile_in(dir)?;
        let writer = BufWriter::with_capacity(1 << 20, tmp.reopen()?);
        Ok(Self {
            path,
            tmp: Some(tmp),
            writer: Some(writer),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flush, sync and rename into place.
    pub fn commit(mut self) -> io::Result<()> {
        let writer = self.writer.take().expect("writer present until commit");
        let file = writer.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        let tmp = self.tmp.take().expect("temp present until commit");
        tmp.persist(&self.path).map_err(|e| e.error)?;
        Ok(())
    }
}

/// The folder a file at `path` lives in (`.` for a bare file name): where
/// its temporary sibling goes.
pub fn folder_of(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}

/// Pretty-printed JSON with a final newline, atomically.
pub fn write_json(path: &Path, v: &serde_json::Value) -> io::Result<()> {
    let mut text = serde_json::to_vec_pretty(v).map_err(io::Error::other)?;
    text.push(b'\n');
    write_atomic(path, &text)
}

/// Outputs are ordinary files (rw-r--r--), not the 0600 of a temp file.
pub fn output_permissions() -> std::fs::Permissions {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::Permissions::from_mode(0o644)
    }
    #[cfg(not(unix))]
    {
        std::fs::metadata(".")
            .map(|m| m.permissions())
            .unwrap_or_else(|_| unreachable!("current dir exists"))
    }
}

/// An exclusive advisory lock on the folder holding `path`, for a
/// read-modify-write of a file there that other processes may also edit
/// (`mklandmarks` edits and its annotation server): the rename of an atomic
/// write swaps the file's inode, so the lock sits on the folder instead.
/// Released when dropped.
pub struct FolderLock {
    _folder: File,
}

pub fn lock_folder_of(path: &Path) -> io::Result<FolderLock> {
    let folder = File::open(folder_of(path))?;
    #[cfg(unix)]
    folder.lock()?;
    Ok(FolderLock { _folder: folder })
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.writer
            .as_mut()
            .expect("writer present until commit")
            .write(buf)
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.writer
            .as_mut()
            .expect("writer present until commit")
            .write_all(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.writer
            .as_mut()
            .expect("writer present until commit")
            .flush()
    }
}

impl io::Seek for AtomicFile {
    fn seek(&mut self, pos: io::SeekFrom) -> io::Result<u64> {
        self.writer
            .as_mut()
            .expect("writer present until commit")
            .seek(pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_appears_until_commit_and_nothing_is_left_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.bin");
        {
            let mut f = AtomicFile::create(&target).unwrap();
            f.write_all(b"partial").unwrap();
            assert!(!target.exists());
        }
        assert!(!target.exists());
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "temp file left behind"
        );
        let mut f = AtomicFile::create(&target).unwrap();
        f.write_all(b"whole").unwrap();
        f.commit().unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"whole");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
