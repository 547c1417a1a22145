//! Deterministic mutations of the real fixtures (byte flips, truncations,
//! duplicated spans) through every reader: errors are fine, panics are not.
//! A cheap stable-toolchain complement to the cargo-fuzz targets.

mod common;
use common::fixture;

fn mutants(seed: u64, data: &[u8], n: usize) -> Vec<Vec<u8>> {
    let mut s = seed;
    let mut next = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        s >> 17
    };
    (0..n)
        .map(|_| {
            let mut d = data.to_vec();
            match next() % 4 {
                0 => {
                    for _ in 0..1 + next() % 8 {
                        let i = (next() as usize) % d.len();
                        d[i] ^= 1 << (next() % 8);
                    }
                }
                1 => d.truncate((next() as usize) % d.len()),
                2 => {
                    let i = (next() as usize) % d.len();
                    d[i] = [b'0', b'9', b'-', b'\n', b' ', 0xff, 0][(next() % 7) as usize];
                }
                _ => {
                    let a = (next() as usize) % d.len();
                    let b = (a + (next() as usize) % 64).min(d.len());
                    let span = d[a..b].to_vec();
                    d.splice(a..a, span);
                }
            }
            d
        })
        .collect()
}

#[test]
fn mutated_fixtures_never_panic() {
    let cases = [
        ("ptx/complex-transform.ptx", 300),
        ("ptx/multiple-and-transform.ptx", 300),
        ("pts/autzen.pts", 300),
        ("pts/bunny_8.pts", 200),
        ("las/1.2-with-color.las", 200),
        ("e57/A_B_different_dims.e57", 200),
        ("e57/tiny_pc_and_images.e57", 200),
        ("e57/cartesian_invalid_state_single.e57", 200),
    ];
    for (rel, n) in cases {
        let data = std::fs::read(fixture(rel)).unwrap();
        let name = format!("m.{}", rel.rsplit('.').next().unwrap());
        for (k, m) in mutants(k_seed(rel), &data, n).into_iter().enumerate() {
            let r = std::panic::catch_unwind(|| ingest::fuzzing::scan_bytes(&name, &m));
            assert!(r.is_ok(), "{rel}: mutant {k} panicked");
        }
    }
}

#[test]
fn mutated_ply_and_meshes_never_panic() {
    let ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    let mut bin = ply.to_vec();
    for i in 0..3 {
        for v in [i as f32, 1.0, 2.0] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
        bin.extend_from_slice(&[10, 20, 30]);
    }
    bin.push(3);
    for i in [0i32, 1, 2] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let obj = b"mtllib a.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl x\nf 1/1 2/2 3/3\n".to_vec();
    let gltf = br#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],"bufferViews":[{"buffer":0,"byteLength":36}],"buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA"}]}"#.to_vec();
    for (name, data) in [("m.ply", bin), ("m.obj", obj), ("m.gltf", gltf)] {
        assert!(std::panic::catch_unwind(|| ingest::fuzzing::mesh_bytes(name, &data)).is_ok());
        for (k, m) in mutants(k_seed(name), &data, 400).into_iter().enumerate() {
            let r = std::panic::catch_unwind(|| {
                ingest::fuzzing::mesh_bytes(name, &m);
                ingest::fuzzing::scan_bytes(name, &m);
            });
            assert!(r.is_ok(), "{name}: mutant {k} panicked");
        }
    }
}

fn k_seed(s: &str) -> u64 {
    scene::hash::fnv1a64(s.as_bytes())
}
