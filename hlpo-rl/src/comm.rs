//! How DD-PPO workers reach each other. Within one process they are
//! threads sharing an [`AllReduce`](crate::train::AllReduce); across
//! processes (`mpirun -np N hlpo train …`, a build with `--features mpi`)
//! each process is one worker and talks through MPI. Either way the mean of
//! the gradients is summed in rank order on every worker, so thread and MPI
//! runs take the same steps, bit for bit.

/// The processes of one run: this one's rank among them and the
/// collectives the trainer needs. A plain run is one process.
pub trait Processes {
    fn rank(&self) -> usize;
    fn size(&self) -> usize;
    /// Every process's bytes, in rank order, on every process.
    fn all_gather(&self, bytes: &[u8]) -> Vec<Vec<u8>>;
    /// Rank 0's bytes on every process (the others' argument is ignored).
    fn broadcast(&self, bytes: Vec<u8>) -> Vec<u8>;
    /// The mean of every process's vector: gathered, then summed in rank
    /// order and scaled, as the thread all-reduce does.
    fn mean(&self, v: Vec<f32>) -> Vec<f32> {
        if self.size() == 1 {
            return v;
        }
        let all = self.all_gather(&crate::flat::to_le_bytes(&v));
        let vectors: Vec<Vec<f32>> = all
            .iter()
            .map(|b| {
                assert_eq!(b.len(), v.len() * 4, "workers' gradients differ in length");
                crate::flat::from_le_bytes(b)
            })
            .collect();
        mean_in_rank_order(&vectors)
    }
}

/// Sum in rank order, then multiply by 1 / workers: the one definition
/// both the threads and MPI use.
pub fn mean_in_rank_order(vectors: &[Vec<f32>]) -> Vec<f32> {
    let k = 1.0 / vectors.len() as f32;
    let mut sum = vectors.first().cloned().unwrap_or_default();
    for s in vectors.iter().skip(1) {
        for (a, b) in sum.iter_mut().zip(s) {
            *a += b;
        }
    }
    sum.iter_mut().for_each(|x| *x *= k);
    sum
}

/// A run in one process (its workers, if several, are threads).
pub struct SingleProcess;

impl Processes for SingleProcess {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn all_gather(&self, bytes: &[u8]) -> Vec<Vec<u8>> {
        vec![bytes.to_vec()]
    }
    fn broadcast(&self, bytes: Vec<u8>) -> Vec<u8> {
        bytes
    }
}

/// Environment variables an MPI launcher sets (OpenMPI, MPICH/Hydra, PMIx).
const LAUNCHER_VARIABLES: [&str; 4] = [
    "OMPI_COMM_WORLD_SIZE",
    "PMI_SIZE",
    "PMIX_RANK",
    "MPI_LOCALNRANKS",
];

/// The launcher variable that is set, if this process was started by one.
pub fn launcher_variable() -> Option<&'static str> {
    LAUNCHER_VARIABLES
        .into_iter()
        .find(|v| std::env::var_os(v).is_some())
}

/// The processes of this run: MPI's world when an MPI launcher started us,
/// else `None` (one process). Under a launcher without MPI support built
/// in, an error: every process would otherwise train alone into the same
/// run folder.
pub fn from_launcher() -> Result<Option<Box<dyn Processes>>, String> {
    let Some(var) = launcher_variable() else {
        return Ok(None);
    };
    #[cfg(feature = "mpi")]
    {
        let _ = var;
        mpi_world::MpiWorld::init().map(|w| Some(Box::new(w) as Box<dyn Processes>))
    }
    #[cfg(not(feature = "mpi"))]
    Err(format!(
        "started by an MPI launcher ({var} is set) but this hlpo was built without MPI: \
         build it with `cargo build --release -p hlpo --features mpi` (needs OpenMPI: \
         apt install libopenmpi-dev openmpi-bin libclang-dev), or run without mpirun \
         and --workers N for threads"
    ))
}

#[cfg(feature = "mpi")]
pub mod mpi_world {
    use super::Processes;
    use mpi::datatype::PartitionMut;
    use mpi::traits::*;
    use mpi::Count;

    /// MPI's world communicator; finalised when dropped.
    pub struct MpiWorld {
        world: mpi::topology::SimpleCommunicator,
        _universe: mpi::environment::Universe,
    }

    impl MpiWorld {
        pub fn init() -> Result<MpiWorld, String> {
            let universe = mpi::initialize().ok_or("MPI was already initialised")?;
            Ok(MpiWorld {
                world: universe.world(),
                _universe: universe,
            })
        }
    }

    impl Processes for MpiWorld {
        fn rank(&self) -> usize {
            self.world.rank() as usize
        }

        fn size(&self) -> usize {
            self.world.size() as usize
        }

        fn all_gather(&self, bytes: &[u8]) -> Vec<Vec<u8>> {
            // One leading byte: no process sends an empty buffer (OpenMPI
            // refuses an empty slice's dangling pointer).
            let mut message = Vec::with_capacity(bytes.len() + 1);
            message.push(1u8);
            message.extend_from_slice(bytes);
            let n = self.size();
            let len = Count::try_from(message.len()).expect("an MPI message under 2 GiB");
            let mut counts = vec![0 as Count; n];
            self.world.all_gather_into(&len, &mut counts[..]);
            let displs: Vec<Count> = counts
                .iter()
                .scan(0 as Count, |at, &c| {
                    let d = *at;
                    *at += c;
                    Some(d)
                })
                .collect();
            let total: usize = counts.iter().map(|&c| c as usize).sum();
            let mut buf = vec![0u8; total];
            {
                let mut partition = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
                self.world
                    .all_gather_varcount_into(&message[..], &mut partition);
            }
            counts
                .iter()
                .zip(&displs)
                .map(|(&c, &d)| buf[d as usize + 1..(d + c) as usize].to_vec())
                .collect()
        }

        fn broadcast(&self, mut bytes: Vec<u8>) -> Vec<u8> {
            let root = self.world.process_at_rank(0);
            let mut len = bytes.len() as u64;
            root.broadcast_into(&mut len);
            bytes.resize(len as usize, 0);
            // OpenMPI refuses an empty slice's dangling pointer.
            if len > 0 {
                root.broadcast_into(&mut bytes[..]);
            }
            bytes
        }
    }
}

/// The environment variable that makes a process one of
/// `hlpo train --worker-processes`'s workers: `RANK/SIZE/SOCKET`.
pub const LOCAL_WORKER_VARIABLE: &str = "HLPO_TRAIN_WORKER";

/// DD-PPO workers as processes of this machine, without MPI
/// (`hlpo train --workers N --worker-processes`): the process the user
/// started is rank 0; it listens on a Unix socket in a private folder and
/// starts ranks 1.. as copies of itself (same arguments,
/// `LOCAL_WORKER_VARIABLE` set), which connect and say their rank.
/// Collectives go through rank 0: it gathers every rank's message in rank
/// order and sends each the whole. Worker threads share one process's
/// burn-autodiff lock, so their updates queue; processes each have their
/// own and update side by side, as under MPI, and take the same steps bit
/// for bit (the trainer's arithmetic does not know how it is connected).
#[cfg(unix)]
pub mod local {
    use super::{pack, unpack, Processes, LOCAL_WORKER_VARIABLE};
    use std::io::{Read, Write};
    use std::os::unix::net::{UnixListener, UnixStream};
    use std::process::{Child, Command, Stdio};
    use std::time::Duration;

    /// One end of a local run: rank 0 holds a link to every other rank
    /// (index rank − 1) and their processes; a worker holds its link to 0.
    pub struct LocalProcesses {
        rank: usize,
        size: usize,
        links: Vec<UnixStream>,
        children: Vec<Child>,
    }

    /// A collective cannot go on without every rank: like an MPI abort,
    /// the process ends (the run folder keeps its last checkpoint).
    fn broken(rank: usize, peer: &str, e: std::io::Error) -> ! {
        eprintln!(
            "hlpo train (rank {rank}): the link to {peer} broke ({e}): \
             a worker process ended; the run stops (continue it with --resume)"
        );
        std::process::exit(1)
    }

    impl LocalProcesses {
        /// This process's place in a local run: a worker's when
        /// `LOCAL_WORKER_VARIABLE` is set (it connects to rank 0), else
        /// rank 0's, starting `size − 1` copies of this process.
        pub fn join_or_start(size: usize) -> Result<LocalProcesses, String> {
            match std::env::var(LOCAL_WORKER_VARIABLE) {
                Ok(v) => Self::connect(&v),
                Err(_) => Self::start(size),
            }
        }

        fn connect(v: &str) -> Result<LocalProcesses, String> {
            let bad = || format!("{LOCAL_WORKER_VARIABLE}={v}: not RANK/SIZE/SOCKET");
            let mut parts = v.splitn(3, '/');
            let rank: usize = parts.next().and_then(|r| r.parse().ok()).ok_or_else(bad)?;
            let size: usize = parts.next().and_then(|r| r.parse().ok()).ok_or_else(bad)?;
            let socket = parts.next().ok_or_else(bad)?;
            if rank == 0 || rank >= size {
                return Err(bad());
            }
            let link = UnixStream::connect(socket).map_err(|e| {
                format!("worker process {rank}: cannot reach rank 0 at {socket}: {e}")
            })?;
            send_to(&mut &link, &(rank as u64).to_le_bytes())
                .map_err(|e| format!("worker process {rank}: {e}"))?;
            Ok(LocalProcesses {
                rank,
                size,
                links: vec![link],
                children: Vec::new(),
            })
        }

        fn start(size: usize) -> Result<LocalProcesses, String> {
            let nonce = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0);
            let dir =
                std::env::temp_dir().join(format!("hlpo-workers-{}-{nonce}", std::process::id()));
            {
                use std::os::unix::fs::DirBuilderExt;
                std::fs::DirBuilder::new()
                    .mode(0o700)
                    .create(&dir)
                    .map_err(|e| format!("{}: {e}", dir.display()))?;
            }
            let socket = dir.join("rank0");
            let joined = Self::start_in(size, &socket);
            let _ = std::fs::remove_file(&socket);
            let _ = std::fs::remove_dir(&dir);
            joined
        }

        fn start_in(size: usize, socket: &std::path::Path) -> Result<LocalProcesses, String> {
            let listener =
                UnixListener::bind(socket).map_err(|e| format!("{}: {e}", socket.display()))?;
            listener
                .set_nonblocking(true)
                .map_err(|e| format!("{}: {e}", socket.display()))?;
            let exe = std::env::current_exe().map_err(|e| format!("this program's path: {e}"))?;
            let args: Vec<std::ffi::OsString> = std::env::args_os().skip(1).collect();
            // RANK/SIZE/ then the path, slashes and all (`splitn(3, '/')`).
            let path = socket.display().to_string();
            let mut hub = LocalProcesses {
                rank: 0,
                size,
                links: Vec::new(),
                children: Vec::new(),
            };
            for r in 1..size {
                let child = Command::new(&exe)
                    .args(&args)
                    .env(LOCAL_WORKER_VARIABLE, format!("{r}/{size}/{path}"))
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .spawn()
                    .map_err(|e| format!("starting worker process {r} ({}): {e}", exe.display()))?;
                hub.children.push(child);
            }
            let mut links: Vec<Option<UnixStream>> = (1..size).map(|_| None).collect();
            while links.iter().any(Option::is_none) {
                match listener.accept() {
                    Ok((link, _)) => {
                        // A greeting: the rank, framed as every message.
                        let greeting = link
                            .set_nonblocking(false)
                            .and_then(|_| link.set_read_timeout(Some(Duration::from_secs(60))))
                            .and_then(|_| receive_from(&mut &link))
                            .map_err(|e| format!("worker link: {e}"))?;
                        let r = <[u8; 8]>::try_from(greeting.as_slice())
                            .map_or(usize::MAX, |b| u64::from_le_bytes(b) as usize);
                        match links.get_mut(r.wrapping_sub(1)) {
                            Some(slot @ None) => {
                                link.set_read_timeout(None)
                                    .map_err(|e| format!("worker link: {e}"))?;
                                *slot = Some(link);
                            }
                            _ => {
                                return Err(format!(
                                    "a worker process said it was rank {r} of {size}"
                                ))
                            }
                        }
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                        for (k, child) in hub.children.iter_mut().enumerate() {
                            if let Ok(Some(status)) = child.try_wait() {
                                return Err(format!(
                                    "worker process {} ended ({status}) before it joined the run",
                                    k + 1
                                ));
                            }
                        }
                        std::thread::sleep(Duration::from_millis(10));
                    }
                    Err(e) => return Err(format!("{}: {e}", socket.display())),
                }
            }
            hub.links = links
                .into_iter()
                .map(|l| l.expect("every rank joined"))
                .collect();
            Ok(hub)
        }
    }

    impl Drop for LocalProcesses {
        fn drop(&mut self) {
            // The workers leave the run with rank 0; a killed rank 0's
            // workers see their link close and end too.
            self.links.clear();
            for child in &mut self.children {
                let _ = child.wait();
            }
        }
    }

    impl Processes for LocalProcesses {
        fn rank(&self) -> usize {
            self.rank
        }

        fn size(&self) -> usize {
            self.size
        }

        fn all_gather(&self, bytes: &[u8]) -> Vec<Vec<u8>> {
            let links = &self.links;
            if self.rank == 0 {
                let mut all = vec![bytes.to_vec()];
                for (k, mut link) in links.iter().enumerate() {
                    let m = receive_from(&mut link)
                        .unwrap_or_else(|e| broken(0, &format!("worker {}", k + 1), e));
                    all.push(m);
                }
                let parts: Vec<&[u8]> = all.iter().map(Vec::as_slice).collect();
                let whole = pack(&parts);
                for (k, mut link) in links.iter().enumerate() {
                    send_to(&mut link, &whole)
                        .unwrap_or_else(|e| broken(0, &format!("worker {}", k + 1), e));
                }
                all
            } else {
                let mut link = &links[0];
                send_to(&mut link, bytes).unwrap_or_else(|e| broken(self.rank, "rank 0", e));
                let whole =
                    receive_from(&mut link).unwrap_or_else(|e| broken(self.rank, "rank 0", e));
                let parts = unpack(&whole).unwrap_or_else(|| {
                    broken(
                        self.rank,
                        "rank 0",
                        std::io::Error::other("a garbled gather"),
                    )
                });
                parts.into_iter().map(<[u8]>::to_vec).collect()
            }
        }

        fn broadcast(&self, bytes: Vec<u8>) -> Vec<u8> {
            if self.rank == 0 {
                for (k, mut link) in self.links.iter().enumerate() {
                    send_to(&mut link, &bytes)
                        .unwrap_or_else(|e| broken(0, &format!("worker {}", k + 1), e));
                }
                bytes
            } else {
                let mut link = &self.links[0];
                receive_from(&mut link).unwrap_or_else(|e| broken(self.rank, "rank 0", e))
            }
        }
    }

    // `&UnixStream` reads and writes: the collectives take `&self`.
    fn send_to(link: &mut &UnixStream, bytes: &[u8]) -> std::io::Result<()> {
        link.write_all(&(bytes.len() as u64).to_le_bytes())?;
        link.write_all(bytes)
    }

    fn receive_from(link: &mut &UnixStream) -> std::io::Result<Vec<u8>> {
        let mut len = [0u8; 8];
        link.read_exact(&mut len)?;
        let mut bytes = vec![0u8; u64::from_le_bytes(len) as usize];
        link.read_exact(&mut bytes)?;
        Ok(bytes)
    }
}

/// Rank 0's outcome of a step only it performs (file checks, writes), on
/// every process, so that all stop together instead of the others waiting
/// in the next collective: rank 0 keeps its own error, the others get its
/// message through `remote`.
pub fn agree<E: std::fmt::Display>(
    processes: &dyn Processes,
    outcome: Result<(), E>,
    remote: impl FnOnce(String) -> E,
) -> Result<(), E> {
    if processes.size() == 1 {
        return outcome;
    }
    let mine = match &outcome {
        Ok(()) => Vec::new(),
        Err(e) => {
            let mut m = e.to_string().into_bytes();
            m.insert(0, b'!');
            m
        }
    };
    let root = processes.broadcast(mine);
    match (outcome, root.first()) {
        (outcome, _) if processes.rank() == 0 => outcome,
        (_, Some(b'!')) => Err(remote(format!(
            "rank 0: {}",
            String::from_utf8_lossy(&root[1..])
        ))),
        _ => Ok(()),
    }
}

/// Length-prefixed parts in one message.
pub fn pack(parts: &[&[u8]]) -> Vec<u8> {
    let mut out = Vec::new();
    for p in parts {
        out.extend_from_slice(&(p.len() as u64).to_le_bytes());
        out.extend_from_slice(p);
    }
    out
}

pub fn unpack(mut bytes: &[u8]) -> Option<Vec<&[u8]>> {
    let mut parts = Vec::new();
    while !bytes.is_empty() {
        let len = u64::from_le_bytes(bytes.get(..8)?.try_into().ok()?) as usize;
        let part = bytes.get(8..8usize.checked_add(len)?)?;
        parts.push(part);
        bytes = &bytes[8 + len..];
    }
    Some(parts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_sums_in_rank_order_then_scales() {
        // 1e8 + 1 − 1e8 in f32 is 0 in this order, 1 in another: rank order
        // is part of the definition.
        let v = mean_in_rank_order(&[vec![1e8, 3.0], vec![1.0, 5.0], vec![-1e8, 1.0]]);
        let k = 1.0f32 / 3.0;
        assert_eq!(v, vec![((1e8f32 + 1.0) - 1e8) * k, 9.0 * k]);
        assert_eq!(v[0], 0.0);
    }

    #[test]
    fn packed_parts_come_back_and_truncation_is_refused() {
        let m = pack(&[b"state", b"", &[1, 2, 3]]);
        assert_eq!(
            unpack(&m).unwrap(),
            vec![&b"state"[..], &b""[..], &[1u8, 2, 3][..]]
        );
        assert!(unpack(&m[..m.len() - 1]).is_none());
        assert!(unpack(&[9, 0, 0]).is_none());
    }

    #[test]
    fn one_process_agrees_with_itself() {
        assert!(agree::<String>(&SingleProcess, Ok(()), |m| m).is_ok());
        let e = agree(&SingleProcess, Err("x: broken".to_string()), |m| m);
        assert_eq!(e.unwrap_err(), "x: broken");
    }
}
