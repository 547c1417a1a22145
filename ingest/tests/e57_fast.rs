//! Our column-wise E57 decoder against the `e57` crate's point reader, on
//! every E57 fixture and on generated files: identical points and counts.

mod common;
use common::fixture;
use ingest::e57::{index, stream, stream_reference};
use ingest::e57_write::{write_e57, RawPoint, SetupSpec};
use ingest::{SetupStats, Source};
use scene::PointChunk;

fn collect(
    f: impl FnOnce(&mut ingest::Sink<'_>) -> ingest::Result<SetupStats>,
) -> ingest::Result<(PointChunk, SetupStats)> {
    let mut all = PointChunk::default();
    let stats = f(&mut |c: &PointChunk| {
        all.positions.extend_from_slice(&c.positions);
        all.intensity.extend_from_slice(&c.intensity);
        all.color.extend_from_slice(&c.color);
        all.row_column.extend_from_slice(&c.row_column);
        Ok(())
    })?;
    Ok((all, stats))
}

fn assert_same(path: &std::path::Path) -> usize {
    let src = Source::file(path);
    let idx = index(&src, false).unwrap();
    let mut n = 0;
    for s in 0..idx.setups.len() {
        let fast = collect(|sink| stream(&src, &idx, s, s as u32, 1000, sink));
        let reference = collect(|sink| stream_reference(&src, &idx, s, s as u32, 1000, sink));
        match (fast, reference) {
            (Ok((a, sa)), Ok((b, sb))) => {
                let name = path.display();
                assert_eq!(sa.valid, sb.valid, "{name} setup {s}");
                assert_eq!(sa.dropped, sb.dropped, "{name} setup {s}");
                assert_eq!(sa.bounds, sb.bounds, "{name} setup {s}");
                assert_eq!(a.positions, b.positions, "{name} setup {s}");
                assert_eq!(a.intensity, b.intensity, "{name} setup {s}");
                assert_eq!(a.color, b.color, "{name} setup {s}");
                assert_eq!(a.row_column, b.row_column, "{name} setup {s}");
                n += a.positions.len();
            }
            (Err(_), Err(_)) => {}
            (a, b) => panic!(
                "{}: setup {s}: fast {:?} vs reference {:?}",
                path.display(),
                a.map(|x| x.1),
                b.map(|x| x.1)
            ),
        }
    }
    n
}

#[test]
fn fixtures_decode_identically() {
    let mut total = 0;
    for name in [
        "A_B.e57",
        "A_B_different_dims.e57",
        "bunnyInt19.e57",
        "bunnyDouble.e57",
        "cartesian_invalid_state_single.e57",
        "integer_intensity.e57",
        "read_error.e57",
        "self_ColouredCubeFloat.e57",
        "tiny_pc_and_images.e57",
        "tiny_spherical.e57",
    ] {
        total += assert_same(&fixture(&format!("e57/{name}")));
    }
    assert!(total > 60_000, "{total}");
}

#[test]
fn generated_setups_decode_identically() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.e57");
    let pts = |n: u32, seed: u32| -> Box<dyn Iterator<Item = RawPoint>> {
        Box::new((0..n).map(move |i| {
            let h = i.wrapping_mul(2654435761).wrapping_add(seed);
            RawPoint {
                xyz: [
                    (h % 1000) as f64 * 0.0137 - 5.0,
                    ((h >> 10) % 1000) as f64 * -0.0071,
                    ((h >> 20) % 1000) as f64 * 0.003,
                ],
                invalid_state: [0, 0, 0, 0, 1, 2, 0][(h % 7) as usize],
                intensity: (h % 2048) as f32 / 2047.0,
                color: [(h % 256) as u8, (h >> 8) as u8, (h >> 16) as u8],
                row: i % 321,
                column: i / 321,
            }
        }))
    };
    let mut a = SetupSpec::new("scaled");
    a.rotation_wxyz = [0.9, 0.1, -0.2, 0.3];
    a.translation = [100.0, 200.0, 3.0];
    let mut b = SetupSpec::new("double, no colour");
    b.xyz_resolution = None;
    b.color = false;
    let mut c = SetupSpec::new("coarse, wide range");
    c.xyz_resolution = Some(0.01);
    c.xyz_limit = 1e7;
    c.row_column = false;
    write_e57(
        &path,
        vec![(a, pts(70_000, 1)), (b, pts(30_000, 2)), (c, pts(5_000, 3))],
    )
    .unwrap();
    // 105 000 records, 5 in 7 valid.
    assert!(assert_same(&path) > 70_000);
}
