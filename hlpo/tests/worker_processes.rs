//! DD-PPO workers as processes of one machine (`hlpo train --workers 2
//! --worker-processes`, no MPI): they take the same steps as two worker
//! threads of one process, bit for bit; runs resume across the two; a
//! worker process that dies stops the run with a message instead of
//! leaving rank 0 waiting.
#![cfg(unix)]

mod common;

use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_hlpo");
/// cpu-small PointNav with 2 environments per worker: 2 × 2 × 32 steps.
const PER_UPDATE: u64 = 128;

/// The temporary folder (`TMPDIR`) of the run into `out`: rank 0 makes
/// its socket's folder there.
fn tmp_of(out: &Path) -> std::path::PathBuf {
    out.with_extension("tmp")
}

fn command(ds: &Path, out: &Path, updates: u64, extra: &[&str]) -> Command {
    let tmp = tmp_of(out);
    std::fs::create_dir_all(&tmp).unwrap();
    let mut c = Command::new(BIN);
    c.args([
        "train", "pointnav", "--split", "val", "--envs", "2", "--seed", "3",
    ])
    .args(["--workers", "2", "--checkpoint-every", "1", "--steps"])
    .arg((updates * PER_UPDATE).to_string())
    .arg("--dataset")
    .arg(ds)
    .arg("--out")
    .arg(out)
    .args(extra)
    .env("TMPDIR", tmp);
    c
}

fn train(ds: &Path, out: &Path, updates: u64, extra: &[&str]) -> Output {
    command(ds, out, updates, extra).output().unwrap()
}

/// Whether rank 0 left nothing of its socket in the run's `TMPDIR`.
fn no_socket_left(out: &Path) -> bool {
    std::fs::read_dir(tmp_of(out)).unwrap().next().is_none()
}

#[test]
fn worker_processes_take_the_steps_of_worker_threads() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[4], 5);
    let threads = dir.path().join("threads");
    let processes = dir.path().join("processes");
    common::ok(train(&ds, &threads, 3, &[]), "threads");
    common::ok(
        train(&ds, &processes, 3, &["--worker-processes"]),
        "processes",
    );
    common::assert_same_run(&threads, &processes);
    // Rank 1's experience reached rank 0 through the socket.
    common::assert_two_workers_apart(&processes);
    assert!(no_socket_left(&processes));

    // Stopped after one update, resumed as processes: the uninterrupted
    // bytes; and a process run resumed on threads.
    let resumed = dir.path().join("resumed");
    common::ok(
        train(&ds, &resumed, 1, &["--worker-processes"]),
        "first update",
    );
    common::ok(
        train(&ds, &resumed, 3, &["--worker-processes", "--resume"]),
        "resumed",
    );
    common::assert_same_run(&threads, &resumed);
    let mixed = dir.path().join("mixed");
    common::ok(
        train(&ds, &mixed, 2, &["--worker-processes"]),
        "two updates",
    );
    common::ok(train(&ds, &mixed, 3, &["--resume"]), "resumed on threads");
    common::assert_same_run(&threads, &mixed);
    assert!(no_socket_left(&resumed) && no_socket_left(&mixed));
}

#[test]
fn worker_processes_refuse_what_they_cannot_run() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[4], 5);
    let run = dir.path().join("r");
    let one = Command::new(BIN)
        .args(["train", "pointnav", "--split", "val", "--worker-processes"])
        .arg("--dataset")
        .arg(&ds)
        .arg("--out")
        .arg(&run)
        .output()
        .unwrap();
    assert!(!one.status.success());
    let err = String::from_utf8_lossy(&one.stderr);
    assert!(
        err.contains("--worker-processes needs --workers N"),
        "{err}"
    );
    assert!(!run.exists(), "nothing written");
    // Rank 0's refusal (a run already there) stops the worker process too:
    // the command returns.
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("config.json"), "{}").unwrap();
    let out = train(&ds, &run, 1, &["--worker-processes"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("already holds a run"), "{err}");
    // A worker that cannot join (a garbled rank) is an error naming it.
    let bad = command(&ds, &dir.path().join("bad"), 1, &["--worker-processes"])
        .env("HLPO_TRAIN_WORKER", "5/2/tmp/none")
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("HLPO_TRAIN_WORKER=5/2/tmp/none"), "{err}");
}

/// The worker processes of rank 0 `pid` (their environment names its
/// socket folder, `hlpo-workers-PID-…`).
#[cfg(target_os = "linux")]
fn workers_of(pid: u32) -> Vec<u32> {
    let mark = format!("hlpo-workers-{pid}-");
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|p| {
            std::fs::read(format!("/proc/{p}/environ"))
                .is_ok_and(|env| String::from_utf8_lossy(&env).contains(&mark))
        })
        .collect()
}

#[cfg(target_os = "linux")]
#[test]
fn a_killed_worker_process_stops_the_run_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[4], 5);
    let run = dir.path().join("r");
    // Long enough that the kill comes first (it follows the first
    // checkpoint, within 50 ms).
    const UPDATES: u64 = 20;
    let rank0 = command(&ds, &run, UPDATES, &["--worker-processes"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Once the first checkpoint is written both ranks are in the loop.
    let start = std::time::Instant::now();
    while !run.join("checkpoint/state.json").exists() {
        assert!(start.elapsed().as_secs() < 300, "no checkpoint");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let workers = workers_of(rank0.id());
    assert_eq!(workers.len(), 1, "one worker process besides rank 0");
    let killed = Command::new("kill")
        .args(["-9", &workers[0].to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let out = rank0.wait_with_output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the link to worker 1 broke"), "{err}");
    assert!(err.contains("--resume"), "{err}");
    // Resumed from its last checkpoint, it ends where an uninterrupted
    // run does.
    common::ok(
        train(&ds, &run, UPDATES, &["--worker-processes", "--resume"]),
        "resumed after the kill",
    );
    let whole = dir.path().join("whole");
    common::ok(train(&ds, &whole, UPDATES, &[]), "uninterrupted");
    common::assert_same_run(&whole, &run);
}
