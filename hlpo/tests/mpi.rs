//! DD-PPO across MPI processes (a build with `--features mpi`, OpenMPI's
//! `mpirun` on the PATH): two processes of one worker each take the same
//! steps as two worker threads of one process, bit for bit (parameters,
//! optimiser moments, every environment's state, the metrics); a run killed
//! and resumed under MPI ends where the uninterrupted one does; the replicas
//! are compared at every checkpoint (a divergence fails the run).
#![cfg(feature = "mpi")]

mod common;

use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_hlpo");
/// cpu-small PointNav with 2 environments per worker: 2 × 2 × 32 steps.
const PER_UPDATE: u64 = 128;

fn mpirun(np: usize) -> Command {
    let mut c = Command::new("mpirun");
    // CI runs as root in a container: allow it, do not ask for more slots
    // than cores, keep to shared memory without the kernel's single-copy
    // (often denied in containers).
    c.args(["--allow-run-as-root", "--oversubscribe", "-np"])
        .arg(np.to_string())
        .env("OMPI_MCA_btl", "self,vader")
        .env("OMPI_MCA_btl_vader_single_copy_mechanism", "none")
        .arg(BIN);
    c
}

fn train(mut cmd: Command, ds: &Path, out: &Path, updates: u64, extra: &[&str]) -> Output {
    cmd.args([
        "train", "pointnav", "--split", "val", "--envs", "2", "--seed", "3",
    ])
    .args(["--checkpoint-every", "1", "--steps"])
    .arg((updates * PER_UPDATE).to_string())
    .arg("--dataset")
    .arg(ds)
    .arg("--out")
    .arg(out)
    .args(extra);
    cmd.output()
        .expect("mpirun on the PATH (apt install openmpi-bin)")
}

#[test]
fn mpi_workers_take_the_steps_of_worker_threads() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[4], 5);
    let threads = dir.path().join("threads");
    let mpi = dir.path().join("mpi");
    common::ok(
        train(Command::new(BIN), &ds, &threads, 3, &["--workers", "2"]),
        "threads",
    );
    common::ok(train(mpirun(2), &ds, &mpi, 3, &[]), "mpirun -np 2");
    common::assert_same_run(&threads, &mpi);
    // The identical parameters come from the all-reduce, not from
    // identical experience.
    common::assert_two_workers_apart(&mpi);
    let metrics = std::fs::read_to_string(mpi.join("metrics.jsonl")).unwrap();
    assert_eq!(metrics.lines().count(), 3);

    // Killed after one update, resumed under MPI: the uninterrupted bytes.
    let resumed = dir.path().join("resumed");
    common::ok(train(mpirun(2), &ds, &resumed, 1, &[]), "first update");
    common::ok(train(mpirun(2), &ds, &resumed, 3, &["--resume"]), "resumed");
    common::assert_same_run(&threads, &resumed);
    // A thread run can resume an MPI run too (same checkpoint).
    let mixed = dir.path().join("mixed");
    common::ok(train(mpirun(2), &ds, &mixed, 2, &[]), "two updates");
    common::ok(
        train(
            Command::new(BIN),
            &ds,
            &mixed,
            3,
            &["--workers", "2", "--resume"],
        ),
        "resumed on threads",
    );
    common::assert_same_run(&threads, &mixed);
}

#[test]
fn mpi_runs_refuse_a_worker_count_other_than_their_processes() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[4], 5);
    let run = dir.path().join("r");
    let out = train(mpirun(2), &ds, &run, 1, &["--workers", "3"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--workers 3 under an MPI launcher of 2 processes"),
        "{err}"
    );
    assert!(!run.exists(), "nothing written");
    // Rank 0's refusal (a run already there) stops both processes.
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("config.json"), "{}").unwrap();
    let out = train(mpirun(2), &ds, &run, 1, &[]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("already holds a run"), "{err}");
}
