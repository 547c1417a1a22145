//! Entry points for the cargo-fuzz targets under `fuzz/`: in-memory input,
//! every reader path exercised, errors swallowed (only panics matter there).

use crate::resolve::NoFiles;
use crate::source::Source;
use crate::{read_mesh_from, ReadOptions, ScanFile};

/// Open `data` as a scan file named `name` and stream every setup.
pub fn scan_bytes(name: &str, data: &[u8]) {
    for check_crc in [false, true] {
        let opts = ReadOptions {
            chunk_size: 1000,
            check_crc,
        };
        let Ok(f) = ScanFile::from_source(Source::memory(name, data.to_vec()), &opts) else {
            continue;
        };
        for i in 0..f.setups.len() {
            let _ = f.read_setup(i, i as u32, &opts, &mut |c| {
                assert!(c.intensity.is_empty() || c.intensity.len() == c.len());
                assert!(c.positions.iter().all(|p| p.iter().all(|v| v.is_finite())));
                Ok(())
            });
        }
        if name.ends_with(".ply") {
            mesh_bytes(name, data);
        }
    }
}

/// Read `data` as a mesh named `name`; referenced files do not exist.
pub fn mesh_bytes(name: &str, data: &[u8]) {
    let src = Source::memory(name, data.to_vec());
    if let Ok((m, _)) = read_mesh_from(&src, &NoFiles(name.into())) {
        assert!(m.validate().is_ok());
    }
}
