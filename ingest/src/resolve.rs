//! Files a mesh refers to (MTL, textures, glTF buffers and images), resolved
//! inside the referring file's folder and nowhere else.

use crate::error::{Error, ErrorKind, Result};
use std::path::{Component, Path, PathBuf};

/// Reads files a mesh refers to.
pub trait Resolver {
    fn read(&self, uri: &str) -> Result<Vec<u8>>;
    /// A resolver for files referred to by `uri` (an MTL's textures are
    /// relative to the MTL).
    fn child(&self, uri: &str) -> Result<Box<dyn Resolver>>;
}

/// Resolves relative paths inside `root`, the input file's folder.
pub struct FolderResolver {
    pub root: PathBuf,
    /// Sub-folder of `root` that relative paths start from.
    pub base: PathBuf,
    /// The referring file, for messages.
    pub file: PathBuf,
}

impl FolderResolver {
    pub fn for_file(file: &Path) -> Self {
        let root = file.parent().map(Path::to_path_buf).unwrap_or_default();
        Self {
            root: root.clone(),
            base: PathBuf::new(),
            file: file.to_path_buf(),
        }
    }

    fn relative(&self, uri: &str) -> Result<PathBuf> {
        let decoded = percent_decode(uri);
        let refused = || Error::new(&self.file, ErrorKind::EscapingPath(uri.to_string()));
        let p = Path::new(&decoded);
        if decoded.contains("://")
            || p.is_absolute()
            || decoded.starts_with('\\')
            || decoded.contains(':')
        {
            return Err(refused());
        }
        let mut out = PathBuf::new();
        for c in self
            .base
            .join(p.to_string_lossy().replace('\\', "/"))
            .components()
        {
            match c {
                Component::Normal(n) => out.push(n),
                Component::CurDir => {}
                Component::ParentDir => {
                    if !out.pop() {
                        return Err(refused());
                    }
                }
                _ => return Err(refused()),
            }
        }
        Ok(out)
    }
}

impl Resolver for FolderResolver {
    fn read(&self, uri: &str) -> Result<Vec<u8>> {
        let rel = self.relative(uri)?;
        let full = self.root.join(&rel);
        // A symlink must not lead outside either.
        if let (Ok(root), Ok(real)) = (
            std::fs::canonicalize(if self.root.as_os_str().is_empty() {
                Path::new(".")
            } else {
                &self.root
            }),
            std::fs::canonicalize(&full),
        ) {
            if !real.starts_with(&root) {
                return Err(Error::new(
                    &self.file,
                    ErrorKind::EscapingPath(uri.to_string()),
                ));
            }
        }
        std::fs::read(&full).map_err(|e| {
            Error::new(
                &self.file,
                ErrorKind::Io(std::io::Error::new(
                    e.kind(),
                    format!("{}: {e}", full.display()),
                )),
            )
        })
    }

    fn child(&self, uri: &str) -> Result<Box<dyn Resolver>> {
        let rel = self.relative(uri)?;
        Ok(Box::new(FolderResolver {
            root: self.root.clone(),
            base: rel.parent().map(Path::to_path_buf).unwrap_or_default(),
            file: self.root.join(&rel),
        }))
    }
}

/// For in-memory inputs (fuzzing): nothing outside the bytes exists.
pub struct NoFiles(pub PathBuf);

impl Resolver for NoFiles {
    fn read(&self, uri: &str) -> Result<Vec<u8>> {
        Err(Error::new(
            &self.0,
            ErrorKind::Unsupported(format!(
                "external file {uri:?} is not available for in-memory input"
            )),
        ))
    }
    fn child(&self, _uri: &str) -> Result<Box<dyn Resolver>> {
        Ok(Box::new(NoFiles(self.0.clone())))
    }
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && i + 2 < b.len()
            && b[i + 1].is_ascii_hexdigit()
            && b[i + 2].is_ascii_hexdigit()
        {
            let hex = |c: u8| (c as char).to_digit(16).unwrap_or(0) as u8;
            out.push(hex(b[i + 1]) * 16 + hex(b[i + 2]));
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Decode a `data:` URI's payload (base64 or percent-encoded).
pub fn decode_data_uri(file: &Path, uri: &str) -> Result<Vec<u8>> {
    let bad = |m: &str| Error::malformed(file, "glTF", format!("data URI: {m}"));
    let rest = uri
        .strip_prefix("data:")
        .ok_or_else(|| bad("missing 'data:'"))?;
    let (meta, payload) = rest.split_once(',').ok_or_else(|| bad("missing ','"))?;
    if meta.ends_with(";base64") {
        base64_decode(payload.as_bytes()).ok_or_else(|| bad("invalid base64"))
    } else {
        Ok(percent_decode(payload).into_bytes())
    }
}

fn base64_decode(s: &[u8]) -> Option<Vec<u8>> {
    fn val(c: u8) -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => return None,
        } as u32)
    }
    let s: Vec<u8> = s
        .iter()
        .copied()
        .filter(|c| !c.is_ascii_whitespace())
        .collect();
    let s = s
        .strip_suffix(b"==")
        .or_else(|| s.strip_suffix(b"="))
        .unwrap_or(&s);
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    for q in s.chunks(4) {
        if q.len() == 1 {
            return None;
        }
        let mut acc = 0u32;
        for (i, &c) in q.iter().enumerate() {
            acc |= val(c)? << (18 - 6 * i);
        }
        let bytes = acc.to_be_bytes();
        out.extend_from_slice(&bytes[1..q.len()]);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_known_vectors() {
        // RFC 4648 test vectors.
        for (plain, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(
                base64_decode(enc.as_bytes()).unwrap(),
                plain.as_bytes(),
                "{enc}"
            );
        }
        assert!(base64_decode(b"Z").is_none());
    }

    #[test]
    fn paths_outside_the_folder_are_refused() {
        let r = FolderResolver {
            root: PathBuf::from("/data/scene"),
            base: PathBuf::new(),
            file: PathBuf::from("/data/scene/a.obj"),
        };
        for bad in [
            "../secret.png",
            "/etc/passwd",
            "tex/../../x.png",
            "%2e%2e/x.png",
            "C:\\x.png",
            "file:///etc/passwd",
            "..\\x.png",
        ] {
            assert!(
                matches!(
                    r.relative(bad),
                    Err(Error {
                        kind: ErrorKind::EscapingPath(_),
                        ..
                    })
                ),
                "{bad}"
            );
        }
        assert_eq!(
            r.relative("tex/../wood.png").unwrap(),
            PathBuf::from("wood.png")
        );
        assert_eq!(
            r.relative("tex/wood%20oak.png").unwrap(),
            PathBuf::from("tex/wood oak.png")
        );
    }
}
