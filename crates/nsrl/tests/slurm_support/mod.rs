//! A real one-node Slurm cluster for the tests (no mock of sbatch):
//! `munged`, `slurmctld` and `slurmd` started on this machine with every
//! file in a temporary folder (`slurm.conf`, state, spool, logs, pid
//! files, munge's key and socket), on free ports away from Slurm's
//! defaults, and stopped (by their pid files) when the last test using the
//! cluster drops it. Nothing outside the folder is touched; munged runs on
//! a socket of its own, so a munged already running is left alone.
//!
//! Steps from `findings/slurm-local-cluster.md` (Debian 12's slurm-wlm
//! 22.05 and munge, as root, no systemd).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Arc, Mutex, Weak};
use std::time::{Duration, Instant};

/// A running cluster.
pub struct Cluster {
    /// The folder holding all its files.
    pub dir: PathBuf,
    /// Its `slurm.conf` (every Slurm command gets it as `SLURM_CONF`).
    pub conf: PathBuf,
    /// A folder the tests fill once per cluster (inside [`Cluster::dir`],
    /// removed with it).
    pub once: std::sync::OnceLock<PathBuf>,
    pid_files: Vec<PathBuf>,
}

/// Whether these tests are skipped (`NSRL_SKIP_SLURM=1`); they fail if
/// Slurm is missing otherwise.
pub fn skipped() -> bool {
    if std::env::var("NSRL_SKIP_SLURM").as_deref() == Ok("1") {
        eprintln!("NSRL_SKIP_SLURM=1: the Slurm tests are skipped");
        return true;
    }
    false
}

static SHARED: Mutex<Weak<Cluster>> = Mutex::new(Weak::new());

/// The cluster the tests of this binary share (started by the first, stopped
/// when the last one drops it).
pub fn shared() -> Arc<Cluster> {
    let mut w = SHARED.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(c) = w.upgrade() {
        return c;
    }
    let c = Arc::new(Cluster::start());
    *w = Arc::downgrade(&c);
    c
}

fn found(cmd: &str) -> bool {
    std::env::var_os("PATH")
        .map(|p| {
            std::env::split_paths(&p).any(|d| d.join(cmd).is_file())
                || ["/usr/sbin", "/sbin"]
                    .iter()
                    .any(|d| Path::new(d).join(cmd).is_file())
        })
        .unwrap_or(false)
}

fn sbin(cmd: &str) -> PathBuf {
    for d in ["/usr/sbin", "/sbin", "/usr/bin", "/usr/local/sbin"] {
        let p = Path::new(d).join(cmd);
        if p.is_file() {
            return p;
        }
    }
    PathBuf::from(cmd)
}

/// A free TCP port (bound, then released).
fn free_port() -> u16 {
    std::net::TcpListener::bind("0.0.0.0:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn check(what: &str, o: std::io::Result<Output>) {
    let o = o.unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
    assert!(
        o.status.success(),
        "{what} failed: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Whether process `pid` is gone (or a zombie).
fn gone(pid: &str) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(s) => s
            .rsplit(')')
            .next()
            .and_then(|r| r.split_whitespace().next())
            .is_some_and(|st| st == "Z" || st == "X"),
    }
}

impl Cluster {
    fn start() -> Cluster {
        for cmd in [
            "munged",
            "slurmctld",
            "slurmd",
            "sbatch",
            "squeue",
            "sinfo",
            "scancel",
        ] {
            assert!(
                found(cmd),
                "Slurm is not installed ({cmd} not found): install it with `apt-get install -y slurm-wlm munge`, or set NSRL_SKIP_SLURM=1 to skip the Slurm tests"
            );
        }
        let uid = Command::new("id").arg("-u").output().expect("id -u");
        assert_eq!(
            String::from_utf8_lossy(&uid.stdout).trim(),
            "0",
            "the Slurm tests start slurmd, which needs root: run them as root, or set NSRL_SKIP_SLURM=1 to skip them"
        );
        let dir =
            std::env::temp_dir().join(format!("nsrl-slurm-{}-{}", std::process::id(), free_port()));
        std::fs::remove_dir_all(&dir).ok();
        for sub in ["state", "spool", "log", "munge"] {
            std::fs::create_dir_all(dir.join(sub)).unwrap();
        }
        use std::os::unix::fs::PermissionsExt;
        let munge = dir.join("munge");
        std::fs::set_permissions(&munge, std::fs::Permissions::from_mode(0o711)).unwrap();
        let key = munge.join("munge.key");
        let mut bytes = vec![0u8; 128];
        use std::io::Read;
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut bytes))
            .unwrap();
        std::fs::write(&key, &bytes).unwrap();
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
        let socket = munge.join("munge.sock");
        let p = |s: &str| dir.join(s).display().to_string();
        let node = String::from_utf8_lossy(&Command::new("hostname").output().unwrap().stdout)
            .trim()
            .to_string();
        let (ctld, slurmd) = (free_port(), free_port());
        let conf = dir.join("slurm.conf");
        let text = format!(
            "ClusterName=nsrltest
SlurmctldHost={node}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={socket}
StateSaveLocation={state}
SlurmdSpoolDir={spool}
SlurmctldPidFile={ctld_pid}
SlurmdPidFile={slurmd_pid}
SlurmctldLogFile={ctld_log}
SlurmdLogFile={slurmd_log}
SlurmctldPort={ctld}
SlurmdPort={slurmd}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName={node} CPUs=2 RealMemory=4000 State=UNKNOWN
PartitionName=debug Nodes={node} Default=YES MaxTime=INFINITE State=UP
",
            socket = socket.display(),
            state = p("state"),
            spool = p("spool"),
            ctld_pid = p("slurmctld.pid"),
            slurmd_pid = p("slurmd.pid"),
            ctld_log = p("log/slurmctld.log"),
            slurmd_log = p("log/slurmd.log"),
        );
        std::fs::write(&conf, text).unwrap();
        let mut c = Cluster {
            dir: dir.clone(),
            conf: conf.clone(),
            once: std::sync::OnceLock::new(),
            pid_files: Vec::new(),
        };
        // Pid files in the order they are stopped (reverse of starting).
        c.pid_files.push(munge.join("munged.pid"));
        check(
            "munged",
            Command::new(sbin("munged"))
                .arg("--force")
                .arg(format!("--socket={}", socket.display()))
                .arg(format!("--key-file={}", key.display()))
                .arg(format!("--log-file={}", munge.join("munged.log").display()))
                .arg(format!("--pid-file={}", munge.join("munged.pid").display()))
                .arg(format!(
                    "--seed-file={}",
                    munge.join("munged.seed").display()
                ))
                .output(),
        );
        c.pid_files.insert(0, dir.join("slurmctld.pid"));
        check(
            "slurmctld",
            Command::new(sbin("slurmctld"))
                .arg("-f")
                .arg(&conf)
                .env("SLURM_CONF", &conf)
                .output(),
        );
        c.pid_files.insert(0, dir.join("slurmd.pid"));
        check(
            "slurmd",
            Command::new(sbin("slurmd"))
                .arg("-f")
                .arg(&conf)
                .env("SLURM_CONF", &conf)
                .output(),
        );
        let t0 = Instant::now();
        loop {
            let o = c.slurm("sinfo", &["-h", "-o", "%t"]);
            let st = String::from_utf8_lossy(&o.stdout).trim().to_string();
            if o.status.success() && st == "idle" {
                break;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "the test cluster's node never became idle (sinfo: {st:?} {}); logs in {}",
                String::from_utf8_lossy(&o.stderr),
                dir.join("log").display()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        c
    }

    /// A Slurm command (or nsrl) with this cluster's `SLURM_CONF`.
    pub fn cmd(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf)
            .env("RAYON_NUM_THREADS", "1");
        c
    }

    /// Runs a Slurm command and returns its output.
    pub fn slurm(&self, program: &str, args: &[&str]) -> Output {
        self.cmd(program)
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("{program}: {e}"))
    }

    /// Waits (up to `secs`) until no job of this cluster is pending or
    /// running.
    pub fn wait_idle(&self, secs: u64) {
        let t0 = Instant::now();
        loop {
            let o = self.slurm("squeue", &["-h", "-o", "%i %T"]);
            let q = String::from_utf8_lossy(&o.stdout).trim().to_string();
            if o.status.success() && q.is_empty() {
                return;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(secs),
                "jobs still queued after {secs} s: {q}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Tasks of a failed test first: slurmstepd outlives slurmd.
        if self.slurm("scancel", &["--user=root"]).status.success() {
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(15) {
                let o = self.slurm("squeue", &["-h", "-o", "%i"]);
                if !o.status.success() || o.stdout.iter().all(u8::is_ascii_whitespace) {
                    break;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        for pf in &self.pid_files {
            let Ok(pid) = std::fs::read_to_string(pf) else {
                continue;
            };
            let pid = pid.trim().to_string();
            if pid.is_empty() {
                continue;
            }
            Command::new("kill").arg(&pid).output().ok();
            let t0 = Instant::now();
            while !gone(&pid) && t0.elapsed() < Duration::from_secs(20) {
                std::thread::sleep(Duration::from_millis(50));
            }
            if !gone(&pid) {
                Command::new("kill").args(["-9", &pid]).output().ok();
            }
        }
        std::fs::remove_dir_all(&self.dir).ok();
    }
}
