//! One Python worker process: spawn, framed requests with a timeout, the
//! tail of its stderr, and clean shutdown.
//!
//! A reader thread turns the worker's stdout into frames on a channel, so a
//! request waits with `recv_timeout` and a hung worker is detected within the
//! configured timeout instead of blocking forever; a second thread keeps the
//! last lines the worker wrote to stderr so errors can quote them. Once a
//! worker has failed (crashed, hung, protocol error) every later request
//! returns the same error: the run stops, it never hangs.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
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

/// A worker process serving some environments.
pub(crate) struct Worker {
    child: Child,
    stdin: Option<ChildStdin>,
    frames: Receiver<Result<Vec<u8>, String>>,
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
        let stdout = child.stdout.take().expect("stdout is piped");
        let stderr_pipe = child.stderr.take().expect("stderr is piped");
        let (tx, frames) = mpsc::channel();
        std::thread::spawn(move || read_frames(stdout, tx));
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
        let mut w = Worker {
            child,
            stdin: None,
            frames,
            stderr,
            stderr_thread: Some(stderr_thread),
            timeout: Duration::from_secs_f64(cfg.timeout_s),
            label,
            python_path: pythonpath.clone(),
            failed: None,
        };
        w.stdin = w.child.stdin.take();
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
        self.child.id()
    }

    /// Marks the worker failed, kills it, and returns the error.
    fn fail(&mut self, what: String) -> EnvError {
        let _ = self.child.kill();
        let status = self.child.wait().ok();
        // The stderr pipe closes once the process is gone: let the reader
        // thread collect the tail (bounded wait: a grandchild could hold it).
        if let Some(h) = self.stderr_thread.take() {
            let deadline = Instant::now() + Duration::from_secs(1);
            while !h.is_finished() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        let last = self.last_stderr();
        let status = status.map(|s| format!(" ({s})")).unwrap_or_default();
        let hint = if last.contains("No module named 'nsrl_gym'") {
            format!(
                " (the worker package is looked for in '{}'; set NSRL_GYM_PYTHONPATH to the \
                 repository's python/ folder)",
                self.python_path
            )
        } else {
            String::new()
        };
        let last = format!("{last}{hint}");
        let msg = if last.is_empty() {
            format!("{} {what}{status}; it wrote nothing to stderr", self.label)
        } else {
            format!(
                "{} {what}{status}; its last stderr line: {last}",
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
        let len = (body.len() + 1) as u32;
        let mut frame = Vec::with_capacity(body.len() + 5);
        frame.extend_from_slice(&len.to_le_bytes());
        frame.push(opcode);
        frame.extend_from_slice(body);
        let stdin = self
            .stdin
            .as_mut()
            .expect("stdin open while the worker lives");
        if let Err(e) = stdin.write_all(&frame).and_then(|_| stdin.flush()) {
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

    fn recv_within(&mut self, timeout: Duration) -> Result<Vec<u8>, EnvError> {
        if let Some(msg) = &self.failed {
            return Err(EnvError::Bridge(msg.clone()));
        }
        match self.frames.recv_timeout(timeout) {
            Ok(Ok(frame)) => Ok(frame),
            Ok(Err(e)) => Err(self.fail(format!("exited unexpectedly ({e})"))),
            Err(RecvTimeoutError::Disconnected) => {
                Err(self.fail("exited unexpectedly".to_string()))
            }
            Err(RecvTimeoutError::Timeout) => Err(self.fail(format!(
                "did not answer within {:.1} s (hung; killed it; raise the timeout with \
                 NSRL_GYM_TIMEOUT or the config's timeout_s)",
                timeout.as_secs_f64()
            ))),
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        if self.failed.is_none() {
            if let Some(mut stdin) = self.stdin.take() {
                let _ = stdin.write_all(&[1, 0, 0, 0, op::QUIT]);
                let _ = stdin.flush();
            }
            let deadline = Instant::now() + Duration::from_secs(2);
            while Instant::now() < deadline {
                match self.child.try_wait() {
                    Ok(Some(_)) => return,
                    Ok(None) => std::thread::sleep(Duration::from_millis(2)),
                    Err(_) => break,
                }
            }
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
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

fn read_frames(mut out: impl Read, tx: mpsc::Sender<Result<Vec<u8>, String>>) {
    loop {
        let mut head = [0u8; 4];
        if let Err(e) = out.read_exact(&mut head) {
            let _ = tx.send(Err(format!("its stdout closed: {e}")));
            return;
        }
        let mut body = vec![0u8; u32::from_le_bytes(head) as usize];
        if let Err(e) = out.read_exact(&mut body) {
            let _ = tx.send(Err(format!("its stdout closed mid-answer: {e}")));
            return;
        }
        if tx.send(Ok(body)).is_err() {
            return;
        }
    }
}
