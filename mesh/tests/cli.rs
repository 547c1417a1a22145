//! The `scan2scene` contract, exercised through the binary.

use ingest::{ReadOptions, ScanFile};
use scene::{scan_to_scene, PointChunk};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(rel)
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_scan2scene"))
        .args(args)
        .output()
        .unwrap()
}

fn run_ok_json(args: &[&str]) -> Value {
    let out = run(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn read_points(path: &Path) -> PointChunk {
    let f = ScanFile::open(path, &ReadOptions::default()).unwrap();
    let mut all = PointChunk::default();
    for i in 0..f.setups.len() {
        f.read_setup(i, i as u32, &ReadOptions::default(), &mut |c| {
            all.positions.extend_from_slice(&c.positions);
            all.intensity.extend_from_slice(&c.intensity);
            all.color.extend_from_slice(&c.color);
            Ok(())
        })
        .unwrap();
    }
    all
}

#[test]
fn inspect_json_reports_the_pdal_ptx_expectations() {
    let v = run_ok_json(&[
        "inspect",
        "--json",
        fixture("ptx/complex-transform.ptx").to_str().unwrap(),
    ]);
    let f = &v["files"][0];
    assert_eq!(f["format"], "ptx");
    let s = &f["setups"][0];
    assert_eq!(s["points"], 4);
    assert_eq!(s["invalid"]["total"], 8);
    assert_eq!(s["invalid"]["missing_return"], 8);
    let fields: Vec<&str> = s["fields"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(
        fields,
        [
            "x",
            "y",
            "z",
            "intensity",
            "red",
            "green",
            "blue",
            "row",
            "column"
        ]
    );
    // The 4×4's fourth row, in the file's registered frame.
    let t: Vec<f64> = s["pose"]["translation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(t, [-3.028748, -3.819741, -1.384333]);
    let min: Vec<f64> = s["bounds"]["min"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let max: Vec<f64> = s["bounds"]["max"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (k, want) in [-3.034408, -3.173781, -1.823750].into_iter().enumerate() {
        assert!(min[k] - 1e-6 <= want && want <= max[k] + 1e-6);
    }
    assert_eq!(s["images"], 0);
}

#[test]
fn inspect_several_files_and_images() {
    let v = run_ok_json(&[
        "inspect",
        "--json",
        fixture("e57/A_B.e57").to_str().unwrap(),
        fixture("e57/bunnyInt19.e57").to_str().unwrap(),
        fixture("e57/tiny_pc_and_images.e57").to_str().unwrap(),
    ]);
    let files = v["files"].as_array().unwrap();
    assert_eq!(files.len(), 3);
    assert_eq!(files[0]["setups"].as_array().unwrap().len(), 2);
    assert_eq!(files[1]["setups"][0]["points"], 30571);
    assert_eq!(files[2]["setups"][0]["images"], 4);
    let images = files[2]["images"].as_array().unwrap();
    assert_eq!(images.len(), 4);
    let pinhole = images.iter().find(|i| i["name"] == "pinhole").unwrap();
    assert_eq!(pinhole["projection"]["model"], "pinhole");
    assert_eq!(pinhole["projection"]["focal_length"], 123.0);
    assert_eq!(
        (pinhole["width"].as_u64(), pinhole["height"].as_u64()),
        (Some(100), Some(100))
    );
    assert_eq!(
        pinhole["pose"]["rotation_xyzw"].as_array().unwrap().len(),
        4
    );
    assert_eq!(pinhole["setup"], 0);
}

#[test]
fn inspect_reports_corruption_with_the_file_name_and_fails() {
    let path = fixture("e57/corrupt_crc.e57");
    let out = run(&["inspect", "--json", "--check-crc", path.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(out.stdout.is_empty(), "no partial report on stdout");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("corrupt_crc.e57") && err.contains("corrupt"),
        "{err}"
    );
}

#[test]
fn cloud_is_in_the_scene_frame() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("ct.ply");
    let v = run_ok_json(&[
        "cloud",
        fixture("ptx/complex-transform.ptx").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["points_out"], 4);
    assert_eq!(v["offset_scene"], serde_json::json!([0.0, 0.0, 0.0]));
    let pts = read_points(&out);
    assert_eq!(pts.positions.len(), 4);
    // PDAL's registered point, Z-up → Y-up: (x, z, −y).
    let want = scan_to_scene([-3.034408, -3.173781, -1.823750]);
    assert_eq!(want, [-3.034408, -1.823750, 3.173781]);
    assert!(
        pts.positions
            .iter()
            .any(|p| (0..3).all(|k| (p[k] - want[k]).abs() < 1e-5)),
        "{:?}",
        pts.positions
    );
    assert_eq!(pts.color.len(), 4);
}

#[test]
fn cloud_keeps_large_coordinates_exact_through_the_offset() {
    let d = tempfile::tempdir().unwrap();
    let src = fixture("las/autzen_trim.laz");
    let out = d.path().join("a.ply");
    let v = run_ok_json(&[
        "cloud",
        src.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["points_out"], 110_000);
    let off: Vec<f64> = v["offset_scene"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(off[0].abs() > 1e5, "an offset was taken: {off:?}");
    let header = std::fs::read(&out).unwrap();
    let text = String::from_utf8_lossy(&header[..400]);
    assert!(
        text.contains(&format!("comment offset {} {} {}", off[0], off[1], off[2])),
        "{text}"
    );
    let orig = read_points(&src);
    let ours = read_points(&out);
    assert_eq!(orig.positions.len(), ours.positions.len());
    for (a, b) in orig.positions.iter().zip(&ours.positions).step_by(97) {
        let want = scan_to_scene(*a);
        for k in 0..3 {
            assert!(
                (b[k] + off[k] - want[k]).abs() < 1e-3,
                "{a:?} → {b:?} + {off:?}"
            );
        }
    }
    // LAZ output, read back through the las crate.
    let laz = d.path().join("a.laz");
    let v = run_ok_json(&[
        "cloud",
        src.to_str().unwrap(),
        "--out",
        laz.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["points_out"], 110_000);
    let back = read_points(&laz);
    assert_eq!(back.positions.len(), 110_000);
    let want = scan_to_scene(orig.positions[5]);
    assert!(
        (0..3).all(|k| (back.positions[5][k] - want[k]).abs() < 2e-4),
        "{:?} vs {want:?}",
        back.positions[5]
    );
}

#[test]
fn voxel_down_sampling_is_deterministic_across_thread_counts() {
    let d = tempfile::tempdir().unwrap();
    let src = fixture("las/autzen_trim.laz");
    let mut outputs = Vec::new();
    for threads in ["1", "2"] {
        let out = d.path().join(format!("v{threads}.ply"));
        let o = Command::new(env!("CARGO_BIN_EXE_scan2scene"))
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "cloud",
                src.to_str().unwrap(),
                fixture("ptx/1.2-with-color.ptx").to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--voxel",
                "2.0",
                "--json",
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        let n = v["points_out"].as_u64().unwrap();
        assert!(n > 1000 && n < 110_000 + 1065, "{n}");
        outputs.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(outputs[0], outputs[1]);
    // No two output points share a 2 m voxel of the grid centred on the offset.
    let pts = read_points(&d.path().join("v1.ply"));
    let mut keys: Vec<[i64; 3]> = pts
        .positions
        .iter()
        .map(|p| p.map(|v| ((v + 1.0) / 2.0).floor() as i64))
        .collect();
    keys.sort();
    keys.dedup();
    assert_eq!(keys.len(), pts.positions.len());
}

#[test]
fn failed_cloud_leaves_no_output_behind() {
    let d = tempfile::tempdir().unwrap();
    let bad = d.path().join("cut.ptx");
    let ptx = std::fs::read_to_string(fixture("ptx/no-color.ptx")).unwrap();
    std::fs::write(&bad, &ptx[..ptx.len() - 40]).unwrap();
    let out = d.path().join("o.ply");
    let o = run(&[
        "cloud",
        fixture("ptx/complex-transform.ptx").to_str().unwrap(),
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("cut.ptx"));
    let left: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 1, "only the input remains: {left:?}");
    // An unknown output extension is refused up front.
    let o = run(&[
        "cloud",
        fixture("ptx/complex-transform.ptx").to_str().unwrap(),
        "--out",
        d.path().join("o.xyz").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
}
