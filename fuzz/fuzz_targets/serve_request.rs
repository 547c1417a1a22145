#![no_main]
//! Any bytes as a sequence of requests to the annotation server's handler
//! (`mklandmarks serve`) on a virtual building: requests are separated by
//! 0xFF; a request's first byte picks the route, the rest is its body (or
//! its URL). Whatever arrives, the handler must answer, and landmarks.json
//! and objects.json on disk must stay valid files of their kinds. Each input
//! starts from the same files and no pending edits.
use landmarks::file::Landmarks;
use landmarks::serve::{handle, own_hosts, Editor, Request};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

struct Fixture {
    editor: Editor,
    hosts: Vec<String>,
    original: Vec<u8>,
    objects: Vec<u8>,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("serve-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let t = scans::truth_scene(4, 4);
        scene::glb::write_glb(&dir.join("mesh.glb"), &t.mesh).unwrap();
        scene::output::write_json(&dir.join("objects.json"), &t.objects).unwrap();
        let editor = Editor::open(&dir, None).unwrap();
        // The automatic rooms, saved: the file every input starts from.
        let hosts = own_hosts("127.0.0.1:8765".parse().unwrap());
        let save = Request {
            method: "POST",
            url: "/api/save",
            host: Some(&hosts[0]),
            origin: None,
            content_type: Some("application/json"),
            body: b"{}",
        };
        assert_eq!(handle(&editor, &hosts, &save).status, 200);
        let original = std::fs::read(editor.landmarks_path()).unwrap();
        let objects = std::fs::read(dir.join("objects.json")).unwrap();
        Fixture { editor, hosts, original, objects }
    })
}

fuzz_target!(|data: &[u8]| {
    let f = fixture();
    let path = f.editor.landmarks_path();
    std::fs::write(path, &f.original).unwrap();
    let objects_path = path.with_file_name("objects.json");
    std::fs::write(&objects_path, &f.objects).unwrap();
    let call = |url: &str, body: &[u8]| {
        handle(
            &f.editor,
            &f.hosts,
            &Request {
                method: if url.starts_with("/api/state") || url.starts_with("/map") { "GET" } else { "POST" },
                url,
                host: Some(&f.hosts[0]),
                origin: None,
                content_type: Some("application/json"),
                body,
            },
        )
    };
    while call("/api/undo", b"{}").status == 200 {}
    for request in data.split(|&b| b == 0xFF) {
        let Some((&route, rest)) = request.split_first() else {
            continue;
        };
        let reply = match route % 5 {
            0 | 1 => call("/api/edit", rest),
            2 => call("/api/undo", rest),
            3 => call("/api/save", rest),
            _ => call(&String::from_utf8_lossy(rest), b""),
        };
        assert!(reply.status >= 200 && reply.status < 600);
        Landmarks::read(path).expect("landmarks.json stays valid");
        let objects = std::fs::read(&objects_path).unwrap();
        scene::objects::parse(&objects).expect("objects.json stays valid");
    }
});
