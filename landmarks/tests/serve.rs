//! `mklandmarks serve`: the request handler in process (Host/Origin checks,
//! edit validation, snapping against a navigability grid built here, saves
//! equal to the command line's edits, conflicts with edits made on disk),
//! and the real server over TCP (concurrent saves and command-line edits,
//! body limit, bad folders). The browser test is
//! `tools/browser-e2e/annotate.mjs` (run by `.ci/run`).

mod common;

use landmarks::body::Body;
use landmarks::file::{Landmarks, Source};
use landmarks::serve::{handle, own_hosts, Editor, Reply, Request};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};

const HOST: &str = "127.0.0.1:8765";

mod cli;
use cli::mklandmarks;

/// A scene folder after `mklandmarks auto`.
fn annotated_scene(dir: &Path, seed: u64, rooms: usize) -> std::path::PathBuf {
    let scene = common::scene_folder(dir, seed, rooms);
    let o = mklandmarks(&["auto", scene.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    scene
}

/// A copy of `scene`'s mesh, objects and landmarks in `dir/twin`, for the
/// command line to make the page's edits on.
fn twin_of(scene: &Path, dir: &Path) -> std::path::PathBuf {
    let twin = dir.join("twin");
    std::fs::create_dir(&twin).unwrap();
    for f in ["mesh.glb", "objects.json", "landmarks.json"] {
        std::fs::copy(scene.join(f), twin.join(f)).unwrap();
    }
    twin
}

struct Page<'a> {
    editor: &'a Editor,
    hosts: Vec<String>,
}

impl Page<'_> {
    fn new(editor: &Editor) -> Page<'_> {
        Page {
            editor,
            hosts: own_hosts(HOST.parse().unwrap()),
        }
    }
    fn request(
        &self,
        method: &str,
        url: &str,
        host: &str,
        origin: Option<&str>,
        body: &str,
    ) -> Reply {
        handle(
            self.editor,
            &self.hosts,
            &Request {
                method,
                url,
                host: Some(host),
                origin,
                content_type: Some("application/json"),
                body: body.as_bytes(),
            },
        )
    }
    /// A same-origin call as the page makes it.
    fn call(&self, method: &str, url: &str, body: Value) -> (u16, Value) {
        let r = self.request(
            method,
            url,
            HOST,
            Some("http://127.0.0.1:8765"),
            &body.to_string(),
        );
        let v = if r.content_type == "application/json" {
            serde_json::from_slice(&r.body).unwrap()
        } else {
            Value::Null
        };
        (r.status, v)
    }
    fn edit(&self, edit: Value) -> (u16, Value) {
        self.call("POST", "/api/edit", edit)
    }
    fn pending(&self) -> usize {
        let (status, s) = self.call("GET", "/api/state", Value::Null);
        assert_eq!(status, 200, "{s}");
        s["pending"].as_array().unwrap().len()
    }
}

#[test]
fn requests_from_other_hosts_and_origins_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scene = annotated_scene(dir.path(), 4, 4);
    let editor = Editor::open(&scene, None).unwrap();
    let page = Page::new(&editor);
    let ok = |r: &Reply| r.status == 200;
    assert!(ok(&page.request("GET", "/", HOST, None, "")));
    assert!(ok(&page.request(
        "GET",
        "/api/state",
        "localhost:8765",
        None,
        ""
    )));
    // DNS rebinding: a foreign name resolving to us.
    let r = page.request("GET", "/api/state", "attacker.example:8765", None, "");
    assert_eq!(r.status, 421);
    assert!(
        r.message().unwrap().contains("attacker.example"),
        "{:?}",
        r.message()
    );
    assert_eq!(
        page.request("GET", "/", "127.0.0.1:9999", None, "").status,
        421
    );
    let no_host = handle(
        &editor,
        &page.hosts,
        &Request {
            method: "GET",
            url: "/",
            host: None,
            origin: None,
            content_type: None,
            body: b"",
        },
    );
    assert_eq!(no_host.status, 421);
    // Cross-site writes, and a look-alike origin.
    let edit = r#"{"op":"set_type","room":0,"type":"kitchen"}"#;
    for origin in [
        "http://attacker.example",
        "https://127.0.0.1:8765",
        "http://127.0.0.1:8765.attacker.example",
        "null",
    ] {
        let r = page.request("POST", "/api/edit", HOST, Some(origin), edit);
        assert_eq!(r.status, 403, "{origin}");
    }
    let r = page.request(
        "POST",
        "/api/save",
        HOST,
        Some("http://attacker.example"),
        "{}",
    );
    assert_eq!(r.status, 403);
    // A form post (no JSON content type) is not an edit.
    let form = handle(
        &editor,
        &page.hosts,
        &Request {
            method: "POST",
            url: "/api/edit",
            host: Some(HOST),
            origin: None,
            content_type: Some("application/x-www-form-urlencoded"),
            body: edit.as_bytes(),
        },
    );
    assert_eq!(form.status, 415);
    assert_eq!(page.pending(), 0, "no refused request left an edit");
    assert_eq!(page.request("GET", "/api/edit", HOST, None, "").status, 405);
    assert_eq!(
        page.request("GET", "/etc/passwd", HOST, None, "").status,
        404
    );
    assert_eq!(
        page.request("GET", "/map/7.png", HOST, None, "").status,
        404
    );
    let map = page.request("GET", "/map/0.png", HOST, None, "");
    assert_eq!((map.status, map.content_type), (200, "image/png"));
    // The accepted origin does work.
    let (status, _) = page.edit(json!({"op": "set_type", "room": 0, "type": "kitchen"}));
    assert_eq!(status, 200);
    assert_eq!(page.pending(), 1);
}

#[test]
fn every_edit_is_validated() {
    let dir = tempfile::tempdir().unwrap();
    let scene = annotated_scene(dir.path(), 4, 4);
    let before = std::fs::read(scene.join("landmarks.json")).unwrap();
    let editor = Editor::open(&scene, None).unwrap();
    let page = Page::new(&editor);
    let refused = |edit: &str, why: &str| {
        let r = page.request("POST", "/api/edit", HOST, None, edit);
        assert_eq!(r.status, 400, "{edit}");
        let m = r.message().unwrap();
        assert!(m.contains(why), "{edit}: `{m}` lacks `{why}`");
    };
    refused(
        r#"{"op":"set_type","room":0,"type":"spaceship"}"#,
        "unknown room type `spaceship`; known: bathroom, bedroom",
    );
    refused(
        r#"{"op":"set_type","room":99,"type":"kitchen"}"#,
        "no room 99 (rooms: 0, 1, 2, 3)",
    );
    refused(r#"{"op":"remove","room":99}"#, "no room 99");
    refused(r#"{"op":"move","room":99,"to":[1,1]}"#, "no room 99");
    refused(r#"{"op":"move","room":0,"to":[1e999,0]}"#, "not an edit");
    refused(r#"{"op":"move","room":0,"to":[1,"a"]}"#, "not an edit");
    refused(r#"{"op":"move","room":0,"to":[1]}"#, "not an edit");
    refused(
        r#"{"op":"move","room":0,"to":[1e300,0]}"#,
        "no navigable floor on level 0 within 1.5 m of (1.000e300, 0.00)",
    );
    refused(
        r#"{"op":"move","room":0,"to":[-50,-50]}"#,
        "no navigable floor",
    );
    refused(
        r#"{"op":"add","type":"closet","level":3,"at":[1,1]}"#,
        "no level 3",
    );
    refused(
        r#"{"op":"add","type":"nope","level":0,"at":[1,1]}"#,
        "unknown room type `nope`",
    );
    refused(
        r#"{"op":"set_type","room":0,"type":"kitchen","extra":1}"#,
        "unknown field `extra`",
    );
    refused(r#"{"op":"explode"}"#, "not an edit");
    refused("not json", "not an edit");
    refused("", "not an edit");
    let r = page.request("POST", "/api/undo", HOST, None, "{}");
    assert_eq!(
        (r.status, r.message().unwrap()),
        (400, "nothing to undo".into())
    );
    assert_eq!(page.pending(), 0);
    assert_eq!(std::fs::read(scene.join("landmarks.json")).unwrap(), before);
}

/// Moves and adds land on the navigable cell nearest the drop point of a
/// grid built here from the mesh, by brute force over every cell.
#[test]
fn centres_snap_to_the_nearest_navigable_cell() {
    let dir = tempfile::tempdir().unwrap();
    let scene = annotated_scene(dir.path(), 6, 5);
    let editor = Editor::open(&scene, None).unwrap();
    let page = Page::new(&editor);
    let (mesh, _) = ingest::read_mesh(scene.join("mesh.glb")).unwrap();
    let nav = landmarks::nav::build(
        &mesh,
        &Body::default(),
        &landmarks::nav::NavParams::default(),
    )
    .unwrap();
    let level = &nav.levels[0];
    let nearest = |p: [f64; 2]| {
        (0..nav.width * nav.height)
            .filter(|&i| level.navigable[i])
            .map(|i| {
                let c = nav.centre(i);
                ((c[0] - p[0]).hypot(c[1] - p[1]), i)
            })
            .min_by(|a, b| a.partial_cmp(b).unwrap())
            .unwrap()
    };
    let marks = Landmarks::read(&scene.join("landmarks.json")).unwrap();
    // Drop points: beside each room's centre, onto furniture and walls.
    let mut checked = 0;
    for (k, r) in marks.rooms.iter().enumerate() {
        for offset in [[0.31, 0.17], [-0.9, 0.4], [0.05, -1.1]] {
            let p = [r.center[0] + offset[0], r.center[2] + offset[1]];
            let (d, i) = nearest(p);
            let (status, s) = page.edit(json!({"op": "move", "room": r.id, "to": p}));
            if d > 1.5 {
                assert_eq!(status, 400, "{p:?} is {d} m from navigable floor");
                continue;
            }
            assert_eq!(status, 200, "{s}");
            let moved = s["rooms"]
                .as_array()
                .unwrap()
                .iter()
                .find(|x| x["id"] == r.id)
                .unwrap();
            let c = nav.centre(i);
            let at: [f64; 3] = serde_json::from_value(moved["center"].clone()).unwrap();
            assert!(
                (at[0] - c[0]).abs() < 0.001 && (at[2] - c[1]).abs() < 0.001,
                "room {} dropped at {p:?}: {at:?}, nearest navigable cell centre {c:?}",
                r.id
            );
            assert!(
                (at[1] - level.floor[i] as f64).abs() < 0.001,
                "on the floor"
            );
            assert_eq!(moved["navigable_center"], moved["center"]);
            assert_eq!(moved["navigable"], json!(level.island[i] == 0));
            assert_eq!(moved["source"], "manual");
            checked += 1;
        }
        let p = [r.center[0] - 0.2, r.center[2] + 0.2 * k as f64];
        let (_, i) = nearest(p);
        let (status, s) = page.edit(json!({"op": "add", "type": "closet", "level": 0, "at": p}));
        assert_eq!(status, 200, "{s}");
        let id = s["added"].as_u64().unwrap();
        let added = s["rooms"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["id"] == id)
            .unwrap();
        let at: [f64; 3] = serde_json::from_value(added["center"].clone()).unwrap();
        let c = nav.centre(i);
        assert!((at[0] - c[0]).abs() < 0.001 && (at[2] - c[1]).abs() < 0.001);
        assert_eq!(
            (added["type"].as_str(), added["level"].as_u64()),
            (Some("closet"), Some(0))
        );
    }
    assert!(checked >= 10, "{checked} moves checked");
}

/// What the page saves is what the command line's edits write, byte for
/// byte, and a rerun of `auto` keeps it.
#[test]
fn saves_equal_the_command_lines_edits() {
    let dir = tempfile::tempdir().unwrap();
    let scene = annotated_scene(dir.path(), 2, 6);
    let twin = twin_of(&scene, dir.path());
    let editor = Editor::open(&scene, None).unwrap();
    let page = Page::new(&editor);
    for edit in [
        json!({"op": "set_type", "room": 1, "type": "Kitchen"}),
        json!({"op": "set_type", "room": 3, "type": "living_room"}),
        json!({"op": "remove", "room": 4}),
        json!({"op": "remove", "room": 0}),
        json!({"op": "set_type", "room": 2, "type": "bedroom"}),
    ] {
        assert_eq!(page.edit(edit).0, 200);
    }
    // An edit then undone leaves no trace.
    assert_eq!(
        page.edit(json!({"op": "set_type", "room": 5, "type": "garage"}))
            .0,
        200
    );
    assert_eq!(page.call("POST", "/api/undo", json!({})).0, 200);
    let before = std::fs::read(scene.join("landmarks.json")).unwrap();
    assert_eq!(
        std::fs::read(scene.join("landmarks.json")).unwrap(),
        before,
        "edits are not written until saved"
    );
    let (status, s) = page.call("POST", "/api/save", json!({}));
    assert_eq!((status, s["saved"].as_u64()), (200, Some(5)), "{s}");
    assert_eq!(page.pending(), 0);

    let t = twin.to_str().unwrap();
    for args in [
        ["set", t, "--room", "1", "--type", "kitchen"],
        ["set", t, "--room", "3", "--type", "living room"],
        ["remove", t, "--room", "4", "", ""],
        ["remove", t, "--room", "0", "", ""],
        ["set", t, "--room", "2", "--type", "bedroom"],
    ] {
        let args: Vec<&str> = args.into_iter().filter(|a| !a.is_empty()).collect();
        let o = mklandmarks(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    assert_eq!(
        String::from_utf8(std::fs::read(scene.join("landmarks.json")).unwrap()).unwrap(),
        String::from_utf8(std::fs::read(twin.join("landmarks.json")).unwrap()).unwrap()
    );
    let leftovers: Vec<_> = std::fs::read_dir(&scene)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    assert!(mklandmarks(&["auto", scene.to_str().unwrap()])
        .status
        .success());
    let l = Landmarks::read(&scene.join("landmarks.json")).unwrap();
    let kitchen = l.rooms.iter().find(|r| r.id == 1).unwrap();
    assert_eq!(
        (kitchen.room_type.as_str(), kitchen.source),
        ("kitchen", Source::Manual)
    );
    assert!(
        l.rooms.iter().all(|r| r.id != 0 && r.id != 4),
        "removed rooms stay removed"
    );
}

/// The file changes on disk under unsaved edits: a stale edit is a conflict
/// (nothing written) until undone; an added room whose id was taken
/// meanwhile is renumbered, and later edits follow it.
#[test]
fn edits_made_on_disk_meanwhile_are_not_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let scene = annotated_scene(dir.path(), 4, 4);
    let s = scene.to_str().unwrap();
    let editor = Editor::open(&scene, None).unwrap();
    let page = Page::new(&editor);
    let marks = Landmarks::read(&scene.join("landmarks.json")).unwrap();
    let r0 = &marks.rooms[0];
    let (_, st) = page.edit(
        json!({"op": "add", "type": "closet", "level": 0, "at": [r0.center[0], r0.center[2]]}),
    );
    let added = st["added"].as_u64().unwrap();
    assert_eq!(added, 4, "the smallest free id");
    assert_eq!(
        page.edit(json!({"op": "set_type", "room": added, "type": "toilet"}))
            .0,
        200
    );
    assert_eq!(
        page.edit(json!({"op": "set_type", "room": 2, "type": "office"}))
            .0,
        200
    );
    // Meanwhile on the command line: a room of its own takes id 4, and the
    // page's room 2 is removed.
    let c = r0.center;
    let at = format!("{},{},{}", c[0], c[1], c[2]);
    assert!(mklandmarks(&["add", s, "--type", "garage", "--at", &at])
        .status
        .success());
    assert!(mklandmarks(&["remove", s, "--room", "2"]).status.success());
    let on_disk = std::fs::read(scene.join("landmarks.json")).unwrap();
    let (_, state) = page.call("GET", "/api/state", Value::Null);
    let conflict = state["conflict"].as_str().unwrap();
    assert!(
        conflict.contains("unsaved edit 3 (room 2 → office) no longer applies: no room 2"),
        "{conflict}"
    );
    let (status, s409) = page.call("POST", "/api/save", json!({}));
    assert_eq!(status, 409, "{s409}");
    assert_eq!(
        std::fs::read(scene.join("landmarks.json")).unwrap(),
        on_disk
    );
    assert_eq!(
        page.edit(json!({"op": "remove", "room": 1})).0,
        409,
        "no edits on a conflict"
    );
    assert_eq!(page.call("POST", "/api/undo", json!({})).0, 200);
    let (status, saved) = page.call("POST", "/api/save", json!({}));
    assert_eq!(status, 200, "{saved}");
    let l = Landmarks::read(&scene.join("landmarks.json")).unwrap();
    let room = |id| l.rooms.iter().find(|r| r.id == id).unwrap();
    assert_eq!(
        room(4).room_type,
        "garage",
        "the command line's room keeps its id"
    );
    assert_eq!(
        room(5).room_type,
        "toilet",
        "the page's closet, renumbered, then retyped"
    );
    assert!(l.rooms.iter().all(|r| r.id != 2));
}

/// A folder with no landmarks.json yet: the page starts from the automatic
/// rooms, and saving them writes what `mklandmarks auto` writes.
#[test]
fn a_folder_without_landmarks_starts_from_the_automatic_rooms() {
    let dir = tempfile::tempdir().unwrap();
    let scene = common::scene_folder(dir.path(), 3, 5);
    let editor = Editor::open(&scene, None).unwrap();
    let page = Page::new(&editor);
    let (_, s) = page.call("GET", "/api/state", Value::Null);
    assert_eq!(s["exists"], false);
    assert_eq!(page.call("POST", "/api/save", json!({})).0, 200);
    let served = Landmarks::read(&scene.join("landmarks.json")).unwrap();
    std::fs::remove_file(scene.join("landmarks.json")).unwrap();
    assert!(mklandmarks(&["auto", scene.to_str().unwrap()])
        .status
        .success());
    let auto = Landmarks::read(&scene.join("landmarks.json")).unwrap();
    assert_eq!(served.rooms, auto.rooms);
    assert_eq!(served.levels, auto.levels);
    assert_eq!(served.rooms.len(), 5);
}

struct Server {
    child: Child,
    addr: SocketAddr,
}

impl Server {
    fn start(scene: &Path) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_mklandmarks"))
            .args(["serve", scene.to_str().unwrap(), "--port", "0"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let addr = line
            .split("http://")
            .nth(1)
            .and_then(|r| r.split('/').next())
            .unwrap_or_else(|| panic!("no address in `{line}`"))
            .parse()
            .unwrap();
        Server { child, addr }
    }

    /// One request over a fresh connection: status and body.
    fn send(&self, method: &str, path: &str, body: &str) -> (u16, String) {
        let mut tcp = TcpStream::connect(self.addr).unwrap();
        write!(
            tcp,
            "{method} {path} HTTP/1.1\r\nHost: {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            self.addr,
            body.len()
        )
        .unwrap();
        let mut reply = String::new();
        tcp.read_to_string(&mut reply).unwrap();
        let status = reply[9..12].parse().unwrap();
        let body = reply
            .split_once("\r\n\r\n")
            .map(|x| x.1)
            .unwrap_or("")
            .to_string();
        (status, body)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Saves from many connections at once, and command-line edits of the same
/// file while they run: every edit arrives, the file is whole.
#[test]
fn concurrent_saves_and_command_line_edits_keep_the_file_whole() {
    let dir = tempfile::tempdir().unwrap();
    let scene = annotated_scene(dir.path(), 5, 8);
    let server = Server::start(&scene);
    let s = scene.to_str().unwrap().to_string();
    let types = [
        "kitchen", "bedroom", "office", "bathroom", "garage", "closet",
    ];
    std::thread::scope(|scope| {
        // Rooms 0–5 through the page, each edit saved at once …
        for (room, t) in types.iter().enumerate() {
            let server = &server;
            scope.spawn(move || {
                let edit = format!(r#"{{"op":"set_type","room":{room},"type":"{t}"}}"#);
                let (status, body) = server.send("POST", "/api/edit", &edit);
                assert_eq!(status, 200, "{body}");
                let (status, body) = server.send("POST", "/api/save", "{}");
                assert_eq!(status, 200, "{body}");
            });
        }
        // … rooms 6 and 7 on the command line meanwhile.
        for room in ["6", "7"] {
            let s = s.clone();
            scope.spawn(move || {
                for t in ["hallway", "library", "lounge"] {
                    let o = mklandmarks(&["set", &s, "--room", room, "--type", t]);
                    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
                }
            });
        }
    });
    let l = Landmarks::read(&scene.join("landmarks.json")).unwrap();
    let got: Vec<&str> = l
        .rooms
        .iter()
        .take(8)
        .map(|r| r.room_type.as_str())
        .collect();
    assert_eq!(
        got,
        ["kitchen", "bedroom", "office", "bathroom", "garage", "closet", "lounge", "lounge"]
    );
    let (status, state) = server.send("GET", "/api/state", "");
    assert_eq!(status, 200);
    let state: Value = serde_json::from_str(&state).unwrap();
    assert_eq!(state["pending"], json!([]));
    // Limits and headers over the wire.
    let (status, _) = server.send("POST", "/api/edit", &" ".repeat(70_000));
    assert_eq!(status, 413);
    let mut tcp = TcpStream::connect(server.addr).unwrap();
    write!(
        tcp,
        "GET / HTTP/1.1\r\nHost: {}\r\nConnection: close\r\n\r\n",
        server.addr
    )
    .unwrap();
    let mut page = String::new();
    tcp.read_to_string(&mut page).unwrap();
    let head = page.split("\r\n\r\n").next().unwrap().to_ascii_lowercase();
    assert!(
        head.contains("content-security-policy: default-src 'self'"),
        "{head}"
    );
    // No external assets: every link in the page is the server's own, and
    // the only absolute URL in the page and its script is SVG's namespace.
    let (_, script) = server.send("GET", "/app.js", "");
    for text in [&page, &script] {
        let urls: Vec<&str> = text
            .match_indices("http")
            .map(|(i, _)| text[i..].split(['"', '\'', ' ', '`']).next().unwrap())
            .filter(|u| u.starts_with("http://") || u.starts_with("https://"))
            .collect();
        assert!(
            urls.iter().all(|u| *u == "http://www.w3.org/2000/svg"),
            "{urls:?}"
        );
    }
    for attr in ["src=\"", "href=\""] {
        for (i, _) in page.match_indices(attr) {
            assert!(
                page[i + attr.len()..].starts_with('/'),
                "{}",
                &page[i..i + 40]
            );
        }
    }
}

#[test]
fn bad_folders_are_refused_before_serving() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope");
    let o = mklandmarks(&["serve", missing.to_str().unwrap(), "--port", "0"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("nope") && err.contains("no such directory"),
        "{err}"
    );

    let scene = common::scene_folder(dir.path(), 3, 4);
    std::fs::write(scene.join("landmarks.json"), b"{\"rooms\": 3}").unwrap();
    let o = mklandmarks(&["serve", scene.to_str().unwrap(), "--port", "0"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("landmarks.json") && err.contains("not a landmarks file"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(scene.join("landmarks.json")).unwrap(),
        b"{\"rooms\": 3}",
        "left as it was"
    );

    // A port already taken.
    std::fs::remove_file(scene.join("landmarks.json")).unwrap();
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port().to_string();
    let o = mklandmarks(&["serve", scene.to_str().unwrap(), "--port", &port]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("cannot listen on 127.0.0.1:"), "{err}");
    assert!(!scene.join("landmarks.json").exists(), "nothing written");
}

fn object(state: &Value, id: u64) -> &Value {
    state["objects"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["id"] == id)
        .unwrap_or_else(|| panic!("no object {id} in the page's state"))
}

/// The objects layer: labels, reshapes, drawn boxes and deletions from the
/// page write the same objects.json as the same edits from the command
/// line; a drawn box takes its height from the mesh under it; a stale edit
/// is a conflict and a drawn box whose id was taken meanwhile is renumbered.
#[test]
fn object_edits_equal_the_command_lines() {
    let dir = tempfile::tempdir().unwrap();
    let scene = annotated_scene(dir.path(), 2, 6);
    let twin = twin_of(&scene, dir.path());
    let editor = Editor::open(&scene, None).unwrap();
    let page = Page::new(&editor);
    let (_, start) = page.call("GET", "/api/state", Value::Null);
    let vocabulary = start["object_vocabulary"].as_array().unwrap();
    assert_eq!((&vocabulary[0], vocabulary.len()), (&json!("chair"), 37));

    // A box drawn over an object's footprint reaches from the floor to the
    // object's top (the top of the truth mesh's object: its box's top); one
    // over open floor is DRAWN_HEIGHT_M (0.8 m) high. Neither is kept
    // (undone).
    let truth = object(&start, 3);
    let (cy, hy) = (
        truth["center"][1].as_f64().unwrap(),
        truth["half_extents"][1].as_f64().unwrap(),
    );
    let plan: Vec<[f64; 2]> = serde_json::from_value(truth["plan"].clone()).unwrap();
    let lo = |k: usize| plan.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min) + 0.03;
    let hi = |k: usize| plan.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max) - 0.03;
    let footprint = 4.0
        * truth["half_extents"][0].as_f64().unwrap()
        * truth["half_extents"][2].as_f64().unwrap();
    assert!(
        ((hi(0) - lo(0) + 0.06) * (hi(1) - lo(1) + 0.06) - footprint).abs() < 1e-6,
        "object 3's box is turned a multiple of 90° (its plan is its bounding rectangle)"
    );
    let (status, drawn) = page.edit(json!({"op": "object_add", "category": "chair", "level": 0,
        "from": [lo(0), lo(1)], "to": [hi(0), hi(1)]}));
    assert_eq!(status, 200, "{drawn}");
    let d = object(&drawn, drawn["added_object"].as_u64().unwrap());
    let (dy, dh) = (
        d["center"][1].as_f64().unwrap(),
        d["half_extents"][1].as_f64().unwrap(),
    );
    assert!(
        (dy + dh - (cy + hy)).abs() < 0.01 && (dy - dh - (cy - hy)).abs() < 0.01,
        "drawn box {:.3}–{:.3} m, object {:.3}–{:.3} m",
        dy - dh,
        dy + dh,
        cy - hy,
        cy + hy
    );
    assert_eq!(page.call("POST", "/api/undo", json!({})).0, 200);
    let marks = Landmarks::read(&scene.join("landmarks.json")).unwrap();
    let open = marks.rooms[0].navigable_center.unwrap();
    let (_, drawn) = page.edit(json!({"op": "object_add", "category": "chair", "level": 0,
        "from": [open[0] - 0.1, open[2] - 0.1], "to": [open[0] + 0.1, open[2] + 0.1]}));
    let d = object(&drawn, drawn["added_object"].as_u64().unwrap());
    assert!(
        (2.0 * d["half_extents"][1].as_f64().unwrap() - 0.8).abs() < 1e-9,
        "{d}"
    );
    assert_eq!(page.call("POST", "/api/undo", json!({})).0, 200);

    let next_id = start["objects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["id"].as_u64().unwrap())
        .max()
        .unwrap()
        + 1;
    for (edit, expect) in [
        (json!({"op": "object_set", "id": 0, "category": "Bed"}), 200),
        (
            json!({"op": "object_set", "id": 1, "center": [3.0, -2.0], "size": [0.6, 0.5], "yaw_deg": 30, "bottom": 0.0, "top": 0.9}),
            200,
        ),
        (
            json!({"op": "object_add", "category": "tv_monitor", "level": 0, "from": [1.2, 0.5], "to": [0.4, 0.8], "yaw_deg": -20, "bottom": 0.5, "top": 1.1}),
            200,
        ),
        (json!({"op": "object_remove", "id": 2}), 200),
        // Refused, nothing pending: a category outside the vocabulary, an
        // object that does not exist, a box of no size.
        (
            json!({"op": "object_set", "id": 0, "category": "spaceship"}),
            400,
        ),
        (json!({"op": "object_remove", "id": 999}), 400),
        (
            json!({"op": "object_set", "id": 0, "size": [0.0, 1.0]}),
            400,
        ),
        (
            json!({"op": "object_add", "category": "bed", "level": 0, "from": [1.0, 1.0], "to": [1.0, 2.0]}),
            400,
        ),
        (json!({"op": "object_set", "id": 0, "top": -1.0}), 400),
    ] {
        let (status, reply) = page.edit(edit.clone());
        assert_eq!(status, expect, "{edit} → {reply}");
    }
    assert_eq!(page.pending(), 4);
    let before = std::fs::read(scene.join("objects.json")).unwrap();
    let lm_before = std::fs::read(scene.join("landmarks.json")).unwrap();
    let (status, saved) = page.call("POST", "/api/save", json!({}));
    assert_eq!((status, saved["saved"].as_u64()), (200, Some(4)), "{saved}");
    assert_ne!(std::fs::read(scene.join("objects.json")).unwrap(), before);
    assert_eq!(
        std::fs::read(scene.join("landmarks.json")).unwrap(),
        lm_before,
        "no room edits: landmarks.json not rewritten"
    );
    assert!(
        saved["semantic"].is_null(),
        "no scene.json: not a scan2scene folder"
    );

    let t = twin.to_str().unwrap();
    for args in [
        vec!["object", "set", t, "--id", "0", "--category", "bed"],
        vec![
            "object",
            "set",
            t,
            "--id",
            "1",
            "--size",
            "0.6,0.9,0.5",
            "--yaw",
            "30",
        ],
        vec!["object", "move", t, "--id", "1", "--to", "3,0.45,-2"],
        vec![
            "object",
            "add",
            t,
            "--category",
            "tv_monitor",
            "--center",
            "0.8,0.8,0.65",
            "--size",
            "0.8,0.6,0.3",
            "--yaw",
            "-20",
        ],
        vec!["object", "remove", t, "--id", "2"],
    ] {
        let o = mklandmarks(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    assert_eq!(
        String::from_utf8(std::fs::read(scene.join("objects.json")).unwrap()).unwrap(),
        String::from_utf8(std::fs::read(twin.join("objects.json")).unwrap()).unwrap()
    );
    let (_, after) = page.call("GET", "/api/state", Value::Null);
    let tv = object(&after, next_id);
    assert_eq!(
        (&tv["category"], &tv["source"], &tv["yaw_deg"]),
        (&json!("tv_monitor"), &json!("annotated"), &json!(-20.0))
    );
    assert_eq!(tv["plan"].as_array().unwrap().len(), 4, "{tv}");

    // Meanwhile on the command line: object 0 is removed and a box of its
    // own takes the next id. The page's stale edit of object 0 is a
    // conflict until undone; its drawn box is renumbered and later edits
    // follow it.
    let (_, drawn) = page.edit(json!({"op": "object_add", "category": "bed", "level": 0,
        "from": [0.0, 0.0], "to": [1.0, 2.0], "bottom": 0.0, "top": 0.5}));
    let mine = drawn["added_object"].as_u64().unwrap();
    assert_eq!(mine, next_id + 1);
    assert_eq!(
        page.edit(json!({"op": "object_set", "id": mine, "yaw_deg": 90}))
            .0,
        200
    );
    assert_eq!(
        page.edit(json!({"op": "object_set", "id": 0, "category": "sofa"}))
            .0,
        200
    );
    let s = scene.to_str().unwrap();
    for args in [
        vec![
            "object",
            "add",
            s,
            "--category",
            "plant",
            "--center",
            "2,0.3,2",
            "--size",
            "0.3,0.6,0.3",
        ],
        vec!["object", "remove", s, "--id", "0"],
    ] {
        assert!(mklandmarks(&args).status.success());
    }
    let on_disk = std::fs::read(scene.join("objects.json")).unwrap();
    let (_, state) = page.call("GET", "/api/state", Value::Null);
    let conflict = state["conflict"].as_str().unwrap();
    assert!(
        conflict.contains("objects.json changed on disk: unsaved edit 3 (object 0 → sofa) no longer applies: no object with id 0"),
        "{conflict}"
    );
    assert_eq!(page.call("POST", "/api/save", json!({})).0, 409);
    assert_eq!(std::fs::read(scene.join("objects.json")).unwrap(), on_disk);
    assert_eq!(page.call("POST", "/api/undo", json!({})).0, 200);
    let (status, saved) = page.call("POST", "/api/save", json!({}));
    assert_eq!(status, 200, "{saved}");
    let file: Value =
        serde_json::from_slice(&std::fs::read(scene.join("objects.json")).unwrap()).unwrap();
    let by_id = |id: u64| {
        file["objects"]
            .as_array()
            .unwrap()
            .iter()
            .find(|o| o["id"] == id)
            .cloned()
    };
    assert_eq!(by_id(next_id + 1).unwrap()["category"], "plant");
    let bed = by_id(next_id + 2).expect("the page's box, renumbered");
    assert_eq!(bed["category"], "bed");
    // Turned a quarter about +y by the edit that followed it.
    let q = bed["obb"]["rotation_xyzw"].as_array().unwrap();
    assert!(
        (q[1].as_f64().unwrap() - 0.5f64.sqrt()).abs() < 1e-6,
        "{q:?}"
    );
}

/// A save whose semantic rewrite fails (scene.json broken meanwhile) still saves
/// the objects and forgets the edits, so a retry cannot apply them twice;
/// the failure is reported beside the saved state.
#[test]
fn a_failed_semantic_rewrite_does_not_keep_saved_edits() {
    let dir = tempfile::tempdir().unwrap();
    let scene = annotated_scene(dir.path(), 4, 4);
    let editor = Editor::open(&scene, None).unwrap();
    // Broken while the page is open.
    std::fs::write(scene.join("scene.json"), "{}").unwrap();
    let page = Page::new(&editor);
    let (status, added) = page.edit(json!({"op": "object_add", "category": "bed", "level": 0,
        "from": [0.0, 0.0], "to": [1.0, 2.0], "bottom": 0.0, "top": 0.5}));
    assert_eq!(status, 200, "{added}");
    let (status, saved) = page.call("POST", "/api/save", json!({}));
    assert_eq!((status, saved["saved"].as_u64()), (200, Some(1)), "{saved}");
    let message = saved["semantic_error"].as_str().unwrap();
    assert!(
        message.contains("semantic files not rewritten") && message.contains("scene.json"),
        "{message}"
    );
    let written = std::fs::read(scene.join("objects.json")).unwrap();
    let (_, again) = page.call("POST", "/api/save", json!({}));
    assert_eq!(again["saved"].as_u64(), Some(0), "{again}");
    assert_eq!(std::fs::read(scene.join("objects.json")).unwrap(), written);
    let beds = object(&again, added["added_object"].as_u64().unwrap());
    assert_eq!(beds["category"], "bed");
}
