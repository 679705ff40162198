//! One module per subcommand, and the one writer all of them print through.
//!
//! # Output that never panics (issue 16)
//!
//! `println!` panics when stdout is closed (`nsrl detect --list | head -1`)
//! or full. Every command prints through [`emit`] (one line), [`emit_text`]
//! (text as is) or an [`Out`] (buffered, for many lines): on a broken pipe
//! the program ends quietly with exit code 0, as ripgrep does; on any other
//! write error (a full disk, `/dev/full`) it prints one line on stderr and
//! exits with code 2.

use std::fmt::Display;
use std::io::{BufWriter, StdoutLock, Write};

pub mod baseline;
pub mod bench;
pub mod conv;
pub mod detect;
pub mod dnn2gp;
pub mod env;
pub mod eval;
pub mod learners;
pub mod planet;
pub mod run;
pub mod run_task;
pub mod stat;
pub mod status;
pub mod train;

/// Ends the program after a failed write to stdout: quietly with exit code 0
/// on a broken pipe, else with one line on stderr and exit code 2.
pub(crate) fn write_failed(e: &std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    eprintln!("error: cannot write to stdout: {e}");
    std::process::exit(2);
}

/// Whether an error chain holds a broken-pipe I/O error (for `main`, which
/// then exits 0 quietly instead of printing it).
pub(crate) fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Prints `line` and a newline on stdout (flushed: stdout is line-buffered).
/// Never panics; see [`write_failed`] for what a failed write does.
pub(crate) fn emit(line: impl Display) {
    let mut out = std::io::stdout().lock();
    if let Err(e) = writeln!(out, "{line}").and_then(|()| out.flush()) {
        write_failed(&e);
    }
}

/// Prints `text` as is (no newline added) on stdout, like [`emit`] (for
/// `print!`-style output such as `cmd/run.rs`'s F1 table).
#[allow(dead_code)]
pub(crate) fn emit_text(text: impl Display) {
    let mut out = std::io::stdout().lock();
    if let Err(e) = write!(out, "{text}").and_then(|()| out.flush()) {
        write_failed(&e);
    }
}

/// A buffered stdout writer for commands that print many lines; write
/// errors end the program as in [`emit`]. Flushed by [`Out::finish`] or on
/// drop.
pub(crate) struct Out {
    w: BufWriter<StdoutLock<'static>>,
}

impl Out {
    /// A buffered writer on stdout (holds the stdout lock).
    pub(crate) fn new() -> Self {
        Out {
            w: BufWriter::new(std::io::stdout().lock()),
        }
    }

    /// Writes `line` and a newline.
    pub(crate) fn line(&mut self, line: impl Display) {
        if let Err(e) = writeln!(self.w, "{line}") {
            write_failed(&e);
        }
    }

    /// Flushes what is buffered.
    pub(crate) fn finish(mut self) {
        self.flush_or_exit();
    }

    fn flush_or_exit(&mut self) {
        if let Err(e) = self.w.flush() {
            write_failed(&e);
        }
    }
}

impl Drop for Out {
    fn drop(&mut self) {
        self.flush_or_exit();
    }
}
