//! The agent from Clearpath's Husky URDF (tests/fixtures/husky.urdf, BSD,
//! licence in the file), against its dimensions computed by hand.

use landmarks::body::Body;
use std::path::Path;

fn husky() -> &'static Path {
    Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/husky.urdf"
    ))
}

#[test]
fn husky_dimensions_by_hand() {
    let a = Body::from_urdf(husky(), Some("imu_link")).unwrap();
    // base_link sits 0.14493 above base_footprint; its collision box
    // (1.0074 × 0.5709 × 0.2675) is centred 0.12498 above base_link:
    // top 0.14493 + 0.12498 + 0.13375; corners at (±0.5037, ±0.28545).
    let top = 0.14493 + 0.12498 + 0.2675 / 2.0;
    let corner = 0.5037f64.hypot(0.28545);
    // Wheels (r 0.17775, width 0.1143, axis along y) at (±0.256, ±0.2854):
    // their far plan corner (0.256 + 0.17775, 0.2854 + 0.05715) is nearer.
    let wheel = (0.256f64 + 0.17775).hypot(0.2854 + 0.1143 / 2.0);
    assert!(wheel < corner);
    assert!((a.radius - corner).abs() < 1e-6, "radius {}", a.radius);
    assert!((a.height - top).abs() < 1e-6, "height {}", a.height);
    // imu_link: the optenv default xyz 0.19 0 0.149 on base_link.
    assert!((a.camera_height - (0.14493 + 0.149)).abs() < 1e-9);
    assert!((a.camera_offset[0] - 0.19).abs() < 1e-9);
    assert!(a.warnings.is_empty(), "{:?}", a.warnings);
    assert_eq!(a.hfov_deg, 79.0);
}

#[test]
fn camera_on_top_without_a_camera_link() {
    let a = Body::from_urdf(husky(), None).unwrap();
    assert_eq!(a.camera_height, a.height);
}

#[test]
fn bad_urdfs_name_the_file_and_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let text = std::fs::read_to_string(husky()).unwrap();
    let cases = [
        (
            write(
                "find.urdf",
                &text.replace("$(optenv HUSKY_IMU_XYZ", "$(find HUSKY_IMU_XYZ"),
            ),
            "$(find HUSKY_IMU_XYZ",
        ),
        (
            write("cut.urdf", &text[..text.len() / 2]),
            "not a valid URDF",
        ),
        (write("nolink.urdf", &text), "no link `camera`"),
        (
            write(
                "visual.urdf",
                r#"<robot name="r"><link name="a"><visual><geometry><box size="1 1 1"/></geometry></visual></link></robot>"#,
            ),
            "no collision geometry",
        ),
        (
            write(
                "mesh.urdf",
                r#"<robot name="r"><link name="a"><collision><geometry><mesh filename="missing.stl"/></geometry></collision></link></robot>"#,
            ),
            "missing.stl",
        ),
    ];
    for (path, want) in cases {
        let camera = path.ends_with("nolink.urdf").then_some("camera");
        let e = Body::from_urdf(&path, camera).unwrap_err().to_string();
        assert!(
            e.contains(path.to_str().unwrap()) && e.contains(want),
            "{e}"
        );
    }
    let e = Body::from_urdf(&dir.path().join("absent.urdf"), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("absent.urdf"), "{e}");
}

#[test]
fn mesh_collision_bounds_from_stl() {
    let dir = tempfile::tempdir().unwrap();
    // ASCII STL spanning x −0.3…0.3, y −0.4…0.4, z 0…0.5, scaled by 2 in z.
    let stl = "solid s\nfacet normal 0 0 1\nouter loop\nvertex -0.3 -0.4 0\nvertex 0.3 0.4 0.5\nvertex 0 0 0\nendloop\nendfacet\nendsolid s\n";
    std::fs::write(dir.path().join("body.stl"), stl).unwrap();
    let urdf = r#"<robot name="r"><link name="a"><collision><geometry><mesh filename="body.stl" scale="1 1 2"/></geometry></collision></link></robot>"#;
    std::fs::write(dir.path().join("r.urdf"), urdf).unwrap();
    let a = Body::from_urdf(&dir.path().join("r.urdf"), None).unwrap();
    assert!((a.radius - 0.5).abs() < 1e-6, "{}", a.radius);
    assert!((a.height - 1.0).abs() < 1e-6, "{}", a.height);
}
