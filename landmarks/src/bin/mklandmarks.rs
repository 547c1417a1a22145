//! `mklandmarks`: the agent, navigability, rooms and landmarks of a scene
//! folder; hand edits; imports from Matterport3D `.house` and AI2-THOR.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use landmarks::auto::{self, BodyChoice};
use landmarks::body::{Body, BodyArgs};
use landmarks::file::{Landmarks, FILE_NAME};
use landmarks::import;
use landmarks::object_edit::ObjectEdit;
use scene::room_stats::RoomStats;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "mklandmarks",
    version,
    about = "Rooms and landmarks of a scene folder"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the agent model a URDF (or the default) gives.
    Agent {
        #[command(flatten)]
        agent: BodyArgs,
        #[arg(long)]
        json: bool,
    },
    /// Navigability, rooms, centres and types; writes landmarks.json and
    /// landmarks.png into the scene folder, keeping hand edits. The robot
    /// body and grid are recorded there for every later stage; a rerun
    /// keeps them unless --urdf, --default-agent or --cell chooses again.
    Auto {
        scene: PathBuf,
        #[command(flatten)]
        agent: BodyArgs,
        /// Derive for Habitat's ObjectNav agent, replacing a recorded body.
        #[arg(long, conflicts_with = "urdf")]
        default_agent: bool,
        /// room_stats.json (from `roomstats`): types rooms by their objects.
        #[arg(long)]
        stats: Option<PathBuf>,
        /// Objects file (default: the folder's objects.json, if any).
        #[arg(long)]
        objects: Option<PathBuf>,
        /// Grid cell in metres (default: the recorded one, else 0.05).
        #[arg(long)]
        cell: Option<f64>,
        #[arg(long)]
        json: bool,
    },
    /// Set a room's type.
    Set {
        scene: PathBuf,
        #[arg(long)]
        room: u32,
        #[arg(long = "type")]
        room_type: String,
        #[arg(long)]
        json: bool,
    },
    /// Add a room by hand at a point x,y,z (scene frame).
    Add {
        scene: PathBuf,
        #[arg(long = "type")]
        room_type: String,
        #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
        at: [f64; 3],
        #[arg(long)]
        json: bool,
    },
    /// Remove a room (a rerun of `auto` does not bring it back).
    Remove {
        scene: PathBuf,
        #[arg(long)]
        room: u32,
        #[arg(long)]
        json: bool,
    },
    /// Move a room's centre to x,y,z.
    Move {
        scene: PathBuf,
        #[arg(long)]
        room: u32,
        #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
        to: [f64; 3],
        #[arg(long)]
        json: bool,
    },
    /// An annotation page for the scene in the browser: select, retype,
    /// move, add and delete rooms; label, draw, move, resize, turn and
    /// delete object boxes; undo; save to landmarks.json and objects.json
    /// (and the semantic files of a folder scan2scene built).
    Serve {
        scene: PathBuf,
        /// Port (0: any free one; the address is printed).
        #[arg(long, default_value_t = 8765)]
        port: u16,
        /// Address to listen on. Anything but loopback lets other machines
        /// edit the file: the page has no login.
        #[arg(long, default_value = "127.0.0.1")]
        bind: std::net::IpAddr,
        #[command(flatten)]
        agent: BodyArgs,
    },
    /// Objects of the scene folder (objects.json): proposals from the mesh.
    Object {
        #[command(subcommand)]
        command: ObjectCommand,
    },
    /// Rooms and objects from a Matterport3D ASCII .house file (1.1).
    ImportHouse {
        file: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Rooms and objects from an AI2-THOR / ProcTHOR house JSON.
    ImportAi2thor {
        file: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum ObjectCommand {
    /// The things standing in the rooms (not walls, floor or ceiling) as
    /// oriented boxes of category `unknown`, written into objects.json as
    /// candidates for a person to label; objects already placed or labelled
    /// stay, and a rerun replaces only unlabelled proposals.
    Propose {
        scene: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Add an object: a box at x,y,z (its centre, scene frame) of sizes
    /// sx,sy,sz (metres; sy is the height), turned --yaw degrees about +y.
    Add {
        scene: PathBuf,
        /// One of the 21 ObjectNav categories or another mpcat40 class.
        #[arg(long)]
        category: String,
        #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
        center: [f64; 3],
        #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
        size: [f64; 3],
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        yaw: f64,
        #[arg(long)]
        json: bool,
    },
    /// Label an object (a proposal, say), or resize or turn its box.
    Set {
        scene: PathBuf,
        #[arg(long)]
        id: u32,
        #[arg(long)]
        category: Option<String>,
        #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
        size: Option<[f64; 3]>,
        #[arg(long, allow_hyphen_values = true)]
        yaw: Option<f64>,
        #[arg(long)]
        json: bool,
    },
    /// Move an object's centre to x,y,z.
    Move {
        scene: PathBuf,
        #[arg(long)]
        id: u32,
        #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
        to: [f64; 3],
        #[arg(long)]
        json: bool,
    },
    /// Remove an object.
    Remove {
        scene: PathBuf,
        #[arg(long)]
        id: u32,
        #[arg(long)]
        json: bool,
    },
}

fn parse_point(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{t}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!("expected x,y,z (three finite numbers), got `{s}`")),
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn agent_of(a: &BodyArgs) -> Result<Body> {
    Ok(a.given()?.unwrap_or_default())
}

fn print(json: bool, value: serde_json::Value, text: String) {
    if json {
        println!("{}", serde_json::to_string_pretty(&value).expect("JSON"));
    } else {
        println!("{text}");
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Agent { agent, json } => {
            let a = agent_of(&agent)?;
            for w in &a.warnings {
                eprintln!("warning: {w}");
            }
            print(
                json,
                serde_json::to_value(&a)?,
                format!(
                    "{}: radius {:.3} m, height {:.3} m, camera at {:.3} m, hfov {}°, depth {}–{} m",
                    a.source, a.radius, a.height, a.camera_height, a.hfov_deg, a.depth_min, a.depth_max
                ),
            );
            Ok(())
        }
        Command::Auto {
            scene,
            agent,
            default_agent,
            stats,
            objects,
            cell,
            json,
        } => {
            let body = match agent.given()? {
                Some(b) => BodyChoice::Derive(b),
                None if default_agent => BodyChoice::Derive(Body::default()),
                None => BodyChoice::Recorded,
            };
            auto_command(
                &scene,
                body,
                stats.as_deref(),
                objects.as_deref(),
                cell,
                json,
            )
        }
        Command::Set {
            scene,
            room,
            room_type,
            json,
        } => edit(&scene, json, |l| {
            l.set_type(room, &room_type)?;
            Ok(format!(
                "room {room} is now a {}",
                l.rooms
                    .iter()
                    .find(|r| r.id == room)
                    .expect("edited")
                    .room_type
            ))
        }),
        Command::Add {
            scene,
            room_type,
            at,
            json,
        } => edit(&scene, json, |l| {
            let id = l.add(&room_type, at)?;
            Ok(format!("added room {id}"))
        }),
        Command::Remove { scene, room, json } => edit(&scene, json, |l| {
            l.remove(room)?;
            Ok(format!("removed room {room}"))
        }),
        Command::Move {
            scene,
            room,
            to,
            json,
        } => edit(&scene, json, |l| {
            l.move_room(room, to)?;
            Ok(format!("moved room {room}"))
        }),
        Command::Serve {
            scene,
            port,
            bind,
            agent,
        } => serve_command(&scene, port, bind, &agent),
        Command::Object { command } => object_command(command),
        Command::ImportHouse { file, out, json } => {
            let imported = import::house::read(&file)?;
            write_import(&out, imported, json)
        }
        Command::ImportAi2thor { file, out, json } => {
            let imported = import::ai2thor::read(&file)?;
            write_import(&out, imported, json)
        }
    }
}

fn object_command(command: ObjectCommand) -> Result<()> {
    let (scene, json, edit) = match command {
        ObjectCommand::Propose { scene, json } => {
            let done = landmarks::propose::propose_folder(&scene, &Default::default())?;
            print(
                json,
                serde_json::to_value(&done)?,
                format!(
                    "{} proposals written to {} (earlier ones keep their ids, new ones from {}; boxes and ids drawn in {}); {} objects kept, {} earlier proposals replaced, {} left out as kept objects, {} as removed before",
                    done.proposed,
                    done.objects_path.display(),
                    done.first_id,
                    done.picture_path.display(),
                    done.kept,
                    done.replaced,
                    done.covered,
                    done.rejected
                ),
            );
            return Ok(());
        }
        ObjectCommand::Add {
            scene,
            category,
            center,
            size,
            yaw,
            json,
        } => (
            scene,
            json,
            ObjectEdit::Add {
                category,
                center,
                size,
                yaw_deg: yaw,
            },
        ),
        ObjectCommand::Set {
            scene,
            id,
            category,
            size,
            yaw,
            json,
        } => (
            scene,
            json,
            ObjectEdit::Set {
                id,
                category,
                size,
                yaw_deg: yaw,
            },
        ),
        ObjectCommand::Move {
            scene,
            id,
            to,
            json,
        } => (scene, json, ObjectEdit::Move { id, to }),
        ObjectCommand::Remove { scene, id, json } => (scene, json, ObjectEdit::Remove { id }),
    };
    object_edit(&scene, json, edit)
}

fn object_edit(scene: &Path, json: bool, edit: ObjectEdit) -> Result<()> {
    let id = landmarks::object_edit::edit_folder(scene, &edit)?;
    let what = match edit {
        ObjectEdit::Add { .. } => "added",
        ObjectEdit::Set { .. } => "set",
        ObjectEdit::Move { .. } => "moved",
        ObjectEdit::Remove { .. } => "removed",
    };
    let path = scene.join(scene::folder::OBJECTS);
    print(
        json,
        json!({"id": id, "edit": what, "objects": path}),
        format!("{what} object {id} in {}", path.display()),
    );
    Ok(())
}

fn landmarks_path(scene: &Path) -> PathBuf {
    scene.join(FILE_NAME)
}

fn auto_command(
    scene: &Path,
    body: BodyChoice,
    stats: Option<&Path>,
    objects: Option<&Path>,
    cell: Option<f64>,
    json: bool,
) -> Result<()> {
    let stats = match stats {
        Some(p) => {
            let bytes =
                std::fs::read(p).with_context(|| format!("{}: cannot read", p.display()))?;
            Some(RoomStats::parse(&bytes).with_context(|| format!("{}", p.display()))?)
        }
        None => None,
    };
    let done = auto::auto_folder(
        scene,
        &auto::FolderOptions {
            body,
            cell,
            stats: stats.as_ref(),
            objects,
            tool: concat!("mklandmarks ", env!("CARGO_PKG_VERSION")),
        },
    )?;
    let marks = &done.marks;
    let summary = json!({
        "landmarks": done.landmarks_path,
        "picture": done.picture_path,
        "levels": marks.levels,
        "rooms": marks.rooms.iter().map(|r| json!({"id": r.id, "type": r.room_type, "center": r.center, "area_m2": r.area_m2, "source": r.source, "objects": r.objects.len()})).collect::<Vec<_>>(),
        "objects": done.objects,
    });
    let text = marks
        .rooms
        .iter()
        .map(|r| {
            format!(
                "room {:>2} {:<12} {:>6.1} m² at ({:.2}, {:.2}, {:.2}) [{:?}]",
                r.id, r.room_type, r.area_m2, r.center[0], r.center[1], r.center[2], r.source
            )
        })
        .collect::<Vec<_>>()
        .join("\n");
    print(
        json,
        summary,
        format!(
            "{}\nwrote {} and {}",
            text,
            done.landmarks_path.display(),
            done.picture_path.display()
        ),
    );
    Ok(())
}

fn edit(scene: &Path, json: bool, f: impl FnOnce(&mut Landmarks) -> Result<String>) -> Result<()> {
    let path = landmarks_path(scene);
    if !path.exists() {
        bail!(
            "{}: no landmarks yet; run `mklandmarks auto {}` or an import first",
            path.display(),
            scene.display()
        );
    }
    // The annotation server may be saving the same file.
    let _lock = scene::output::lock_folder_of(&path)
        .with_context(|| format!("{}: cannot lock", scene.display()))?;
    let mut marks = Landmarks::read(&path)?;
    let message = f(&mut marks)?;
    marks
        .write(&path)
        .with_context(|| format!("{}", path.display()))?;
    print(json, serde_json::to_value(&marks)?, message);
    Ok(())
}

fn serve_command(scene: &Path, port: u16, bind: std::net::IpAddr, agent: &BodyArgs) -> Result<()> {
    let editor = landmarks::serve::Editor::open(scene, agent.given()?)?;
    if !bind.is_loopback() {
        eprintln!("warning: listening on {bind}: anyone who can reach it can edit the landmarks and objects");
    }
    let folder = scene.to_owned();
    landmarks::serve::serve(
        std::sync::Arc::new(editor),
        std::net::SocketAddr::new(bind, port),
        |addr| {
            let host = landmarks::serve::own_hosts(addr).remove(0);
            println!(
                "serving http://{host}/ (editing landmarks.json and objects.json of {}; Ctrl+C stops)",
                folder.display()
            );
            use std::io::Write;
            let _ = std::io::stdout().flush();
        },
    )
    .map_err(|e| anyhow::anyhow!(e))
}

fn write_import(out: &Path, imported: import::Imported, json: bool) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let path = landmarks_path(out);
    let mut marks = if path.exists() {
        Landmarks::read(&path)?
    } else {
        Landmarks::default()
    };
    marks.rooms = imported.rooms;
    marks.removed.clear();
    marks.levels = imported.levels;
    marks.made_with = imported.made_with;
    let objects_path = out.join("objects.json");
    scene::output::write_json(&objects_path, &imported.objects)
        .with_context(|| format!("{}", objects_path.display()))?;
    marks
        .write(&path)
        .with_context(|| format!("{}", path.display()))?;
    print(
        json,
        json!({"landmarks": path, "objects": objects_path, "rooms": marks.rooms.len(), "object_count": imported.object_count}),
        format!(
            "{} rooms, {} objects → {}",
            marks.rooms.len(),
            imported.object_count,
            out.display()
        ),
    );
    Ok(())
}
