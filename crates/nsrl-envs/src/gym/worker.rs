//! One Python worker process: spawn, framed requests with a timeout, the
//! tail of its stderr, and clean shutdown.
//!
//! Answers are read in the calling thread (no hand-off per message: a step
//! costs one round trip and no extra thread wake-up). A watchdog thread per
//! worker checks every [`WATCH_EVERY`] whether a request has outlived its
//! deadline and, if so, kills the worker, which ends the blocked read: a hung
//! worker is detected within the configured timeout instead of blocking
//! forever. A second thread keeps the last lines the worker wrote to stderr
//! so errors can quote them. Once a worker has failed (crashed, hung,
//! protocol error) every later request returns the same error: the run
//! stops, it never hangs.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde_json::Value;

use super::config::GymConfig;
use super::protocol::op;
use crate::env::EnvError;

/// How many stderr lines a worker keeps for error messages.
const STDERR_LINES: usize = 20;
/// The longest a worker may take to import Gymnasium and make its envs.
const MIN_STARTUP: Duration = Duration::from_secs(60);
/// How often the watchdog looks at the deadline.
const WATCH_EVERY: Duration = Duration::from_millis(20);

/// State shared with the watchdog thread.
struct Watch {
    child: Mutex<Child>,
    /// Deadline of the request in flight, in ms since `epoch` (0: none).
    deadline_ms: AtomicU64,
    epoch: Instant,
    timed_out: AtomicBool,
    closed: AtomicBool,
}

impl Watch {
    fn now_ms(&self) -> u64 {
        self.epoch.elapsed().as_millis() as u64 + 1
    }
}

/// A worker process serving some environments.
pub(crate) struct Worker {
    watch: Arc<Watch>,
    pid: u32,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    stderr: Arc<Mutex<VecDeque<String>>>,
    stderr_thread: Option<JoinHandle<()>>,
    timeout: Duration,
    label: String,
    python_path: String,
    failed: Option<String>,
}

impl Worker {
    /// Starts `python -m nsrl_gym.worker` and waits for its hello.
    pub(crate) fn spawn(cfg: &GymConfig, label: String) -> Result<Self, EnvError> {
        let python = cfg.python();
        let pythonpath = cfg.python_path();
        let path = match std::env::var_os("PYTHONPATH") {
            Some(old) if !old.is_empty() => {
                let mut p = std::ffi::OsString::from(&pythonpath);
                p.push(":");
                p.push(old);
                p
            }
            _ => std::ffi::OsString::from(&pythonpath),
        };
        let mut child = Command::new(&python)
            .args(["-m", "nsrl_gym.worker"])
            .env("PYTHONPATH", path)
            .env("PYTHONUNBUFFERED", "1")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                EnvError::Bridge(format!(
                    "cannot start the Python interpreter '{python}': {e}; install Python 3 with \
                     `python3 -m pip install -r python/requirements.txt`, or set NSRL_PYTHON to \
                     an interpreter that has gymnasium"
                ))
            })?;
        let stdin = child.stdin.take().expect("stdin is piped");
        let stdout = BufReader::new(child.stdout.take().expect("stdout is piped"));
        let stderr_pipe = child.stderr.take().expect("stderr is piped");
        let stderr = Arc::new(Mutex::new(VecDeque::with_capacity(STDERR_LINES)));
        let tail = Arc::clone(&stderr);
        let stderr_thread = std::thread::spawn(move || {
            for line in BufReader::new(stderr_pipe).lines() {
                let Ok(line) = line else { break };
                let mut t = tail.lock().expect("stderr tail lock");
                if t.len() == STDERR_LINES {
                    t.pop_front();
                }
                t.push_back(line);
            }
        });
        let pid = child.id();
        let watch = Arc::new(Watch {
            child: Mutex::new(child),
            deadline_ms: AtomicU64::new(0),
            epoch: Instant::now(),
            timed_out: AtomicBool::new(false),
            closed: AtomicBool::new(false),
        });
        let w2 = Arc::clone(&watch);
        std::thread::spawn(move || watchdog(&w2));
        let mut w = Worker {
            watch,
            pid,
            stdin,
            stdout,
            stderr,
            stderr_thread: Some(stderr_thread),
            timeout: Duration::from_secs_f64(cfg.timeout_s),
            label,
            python_path: pythonpath,
            failed: None,
        };
        let hello = w.recv_within(MIN_STARTUP.max(w.timeout))?;
        if hello.first() == Some(&b'E') {
            // Failed before serving (e.g. gymnasium is not installed).
            return Err(error_answer(&hello[1..]));
        }
        if hello.first() != Some(&b'H') {
            return Err(w.fail(format!("sent {:?} instead of its hello", hello.first())));
        }
        Ok(w)
    }

    /// The last line the worker wrote to stderr (empty when none).
    pub(crate) fn last_stderr(&self) -> String {
        let t = self.stderr.lock().expect("stderr tail lock");
        t.iter()
            .rev()
            .find(|l| !l.trim().is_empty())
            .cloned()
            .unwrap_or_default()
    }

    /// The worker's process id.
    pub(crate) fn pid(&self) -> u32 {
        self.pid
    }

    /// Marks the worker failed, kills it, and returns the error.
    fn fail(&mut self, what: String) -> EnvError {
        let status = {
            let mut c = self.watch.child.lock().expect("child lock");
            let _ = c.kill();
            c.wait().ok()
        };
        // The stderr pipe closes once the process is gone: let the reader
        // thread collect the tail (bounded wait: a grandchild could hold it).
        if let Some(h) = self.stderr_thread.take() {
            let deadline = Instant::now() + Duration::from_secs(1);
            while !h.is_finished() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        let last = self.last_stderr();
        let hint = if last.contains("No module named 'nsrl_gym'") {
            format!(
                " (the worker package is looked for in '{}'; set NSRL_GYM_PYTHONPATH to the \
                 repository's python/ folder)",
                self.python_path
            )
        } else {
            String::new()
        };
        let status = status.map(|s| format!(" ({s})")).unwrap_or_default();
        let msg = if last.is_empty() {
            format!("{} {what}{status}; it wrote nothing to stderr", self.label)
        } else {
            format!(
                "{} {what}{status}; its last stderr line: {last}{hint}",
                self.label
            )
        };
        self.failed = Some(msg.clone());
        EnvError::Bridge(msg)
    }

    /// Sends one request frame (opcode + body).
    pub(crate) fn send(&mut self, opcode: u8, body: &[u8]) -> Result<(), EnvError> {
        if let Some(msg) = &self.failed {
            return Err(EnvError::Bridge(msg.clone()));
        }
        if self.watch.timed_out.load(Ordering::Acquire) {
            // The watchdog fired just as the last answer arrived.
            return Err(self.fail("was killed by the watchdog (answered at its timeout)".into()));
        }
        let len = (body.len() + 1) as u32;
        let mut frame = Vec::with_capacity(body.len() + 5);
        frame.extend_from_slice(&len.to_le_bytes());
        frame.push(opcode);
        frame.extend_from_slice(body);
        if let Err(e) = self
            .stdin
            .write_all(&frame)
            .and_then(|_| self.stdin.flush())
        {
            // A dead worker: report how it ended, with its last words.
            return Err(self.fail(format!("could not be written to ({e}): it has exited")));
        }
        Ok(())
    }

    /// Waits for the answer to the last request, within the timeout. An `E`
    /// answer becomes an error carrying the worker's message.
    pub(crate) fn recv(&mut self) -> Result<Vec<u8>, EnvError> {
        let frame = self.recv_within(self.timeout)?;
        if frame.first() == Some(&b'E') {
            return Err(error_answer(&frame[1..]));
        }
        Ok(frame)
    }

    /// Sends a request and waits for its answer, which must start with `expect`.
    pub(crate) fn request(
        &mut self,
        opcode: u8,
        body: &[u8],
        expect: u8,
    ) -> Result<Vec<u8>, EnvError> {
        self.send(opcode, body)?;
        let a = self.recv()?;
        if a.first() != Some(&expect) {
            return Err(self.fail(format!(
                "answered opcode {:?} where {:?} was expected (protocol error)",
                a.first().map(|&b| b as char),
                expect as char
            )));
        }
        Ok(a)
    }

    fn read_frame(&mut self) -> std::io::Result<Vec<u8>> {
        let mut head = [0u8; 4];
        self.stdout.read_exact(&mut head)?;
        let mut body = vec![0u8; u32::from_le_bytes(head) as usize];
        self.stdout.read_exact(&mut body)?;
        Ok(body)
    }

    fn recv_within(&mut self, timeout: Duration) -> Result<Vec<u8>, EnvError> {
        if let Some(msg) = &self.failed {
            return Err(EnvError::Bridge(msg.clone()));
        }
        let w = &self.watch;
        w.deadline_ms
            .store(w.now_ms() + timeout.as_millis() as u64, Ordering::Release);
        let frame = self.read_frame();
        self.watch.deadline_ms.store(0, Ordering::Release);
        match frame {
            Ok(frame) => Ok(frame),
            Err(_) if self.watch.timed_out.load(Ordering::Acquire) => Err(self.fail(format!(
                "did not answer within {:.1} s (hung; killed it; raise the timeout with \
                 NSRL_GYM_TIMEOUT or the config's timeout_s)",
                timeout.as_secs_f64()
            ))),
            Err(e) => Err(self.fail(format!("exited unexpectedly (its stdout closed: {e})"))),
        }
    }
}

/// Kills the worker when a request outlives its deadline.
fn watchdog(w: &Watch) {
    while !w.closed.load(Ordering::Acquire) {
        std::thread::sleep(WATCH_EVERY);
        let d = w.deadline_ms.load(Ordering::Acquire);
        if d != 0 && w.now_ms() > d {
            w.timed_out.store(true, Ordering::Release);
            let _ = w.child.lock().expect("child lock").kill();
            return;
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.watch.closed.store(true, Ordering::Release);
        let mut child = self.watch.child.lock().expect("child lock");
        if self.failed.is_none() {
            let _ = self.stdin.write_all(&[1, 0, 0, 0, op::QUIT]);
            let _ = self.stdin.flush();
            let deadline = Instant::now() + Duration::from_secs(2);
            while Instant::now() < deadline {
                match child.try_wait() {
                    Ok(Some(_)) => return,
                    Ok(None) => std::thread::sleep(Duration::from_millis(2)),
                    Err(_) => break,
                }
            }
        }
        let _ = child.kill();
        let _ = child.wait();
    }
}

/// Turns an `E` answer's JSON (`{"kind", "message"}`) into an error.
fn error_answer(body: &[u8]) -> EnvError {
    let v: Value = serde_json::from_slice(body).unwrap_or(Value::Null);
    let message = v
        .get("message")
        .and_then(Value::as_str)
        .map(str::to_string)
        .unwrap_or_else(|| String::from_utf8_lossy(body).into_owned());
    match v.get("kind").and_then(Value::as_str) {
        Some("unsupported_space") => EnvError::Unsupported(message),
        Some("bad_request") => EnvError::Config(message),
        _ => EnvError::Bridge(message),
    }
}
