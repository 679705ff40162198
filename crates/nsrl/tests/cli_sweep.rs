//! The bad-input sweep of issue 16: a table of command lines across every
//! subcommand, run against the built binary, each with the exit code it must
//! give and the word(s) its output must contain.
//!
//! For every row: no panic (no "panicked" on stderr, exit code not 101, not
//! killed by a signal), no hang (killed after [`DEADLINE`]), the expected exit
//! code, and for exit code 2 exactly one non-empty line on stderr (no usage
//! block after it) that contains every word. For exit code 0 the words must
//! be on stdout. All failing rows are reported together at the end.
//!
//! Rows are written as one string of whitespace-separated arguments:
//! `{d}` is the row's own temporary folder (its files are written there and
//! it is the working directory), `{s}` a folder shared by the rows marked
//! `shared` (run in table order), `''` an empty argument and `\xff` a
//! non-UTF-8 byte in an argument.

use std::ffi::OsString;
use std::os::unix::ffi::OsStringExt;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// A row that runs longer than this is killed and reported as a hang.
const DEADLINE: Duration = Duration::from_secs(20);

mod sweep;

use sweep::{table, Row};

/// Where a row ran, and what it gave.
struct Outcome {
    code: Option<i32>,
    signal: Option<i32>,
    hung: bool,
    stdout: String,
    stderr: String,
    secs: f64,
}

fn expand(tok: &str, d: &Path, s: &Path) -> OsString {
    if tok == "''" {
        return OsString::new();
    }
    os(&tok
        .replace("{d}", d.to_str().unwrap())
        .replace("{s}", s.to_str().unwrap()))
}

/// `t` with each `\xff` replaced by the byte 0xff (not UTF-8).
fn os(t: &str) -> OsString {
    let mut bytes = Vec::new();
    let mut rest = t;
    while let Some(i) = rest.find("\\xff") {
        bytes.extend_from_slice(&rest.as_bytes()[..i]);
        bytes.push(0xff);
        rest = &rest[i + 4..];
    }
    bytes.extend_from_slice(rest.as_bytes());
    OsString::from_vec(bytes)
}

fn run_row(r: &Row, d: &Path, s: &Path) -> Outcome {
    std::fs::create_dir_all(d).unwrap();
    let files_at = if r.shared { s } else { d };
    for (name, contents) in &r.files {
        let p = files_at.join(os(name));
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, contents).unwrap();
    }
    let args: Vec<OsString> = r.args.split_whitespace().map(|t| expand(t, d, s)).collect();
    let io = std::env::temp_dir().join(format!(
        "nsrl-sweep-io-{}-{}",
        std::process::id(),
        d.file_name().unwrap().to_str().unwrap()
    ));
    std::fs::create_dir_all(&io).unwrap();
    let (out_p, err_p) = (io.join("stdout"), io.join("stderr"));
    let stdin = match &r.stdin {
        Some(text) => {
            let p = io.join("stdin");
            std::fs::write(&p, text).unwrap();
            Stdio::from(std::fs::File::open(p).unwrap())
        }
        None => Stdio::null(),
    };
    let t0 = Instant::now();
    let bin = env!("CARGO_BIN_EXE_nsrl");
    let mut cmd = match r.vmem_kib {
        Some(kib) => {
            let mut c = Command::new("sh");
            c.arg("-c")
                .arg(format!("ulimit -v {kib} && exec \"$0\" \"$@\""))
                .arg(bin);
            c
        }
        None => Command::new(bin),
    };
    let mut child = cmd
        .args(&args)
        .current_dir(d)
        .env("RAYON_NUM_THREADS", "1")
        .env_remove("NSRL_LOG")
        .stdin(stdin)
        .stdout(std::fs::File::create(&out_p).unwrap())
        .stderr(std::fs::File::create(&err_p).unwrap())
        .spawn()
        .expect("the nsrl binary starts");
    let mut hung = false;
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if t0.elapsed() > DEADLINE {
            hung = true;
            child.kill().ok();
            break child.wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let read =
        |p: &Path| String::from_utf8_lossy(&std::fs::read(p).unwrap_or_default()).into_owned();
    let o = Outcome {
        code: status.code(),
        signal: status.signal(),
        hung,
        stdout: read(&out_p),
        stderr: read(&err_p),
        secs: t0.elapsed().as_secs_f64(),
    };
    std::fs::remove_dir_all(&io).ok();
    o
}

/// What is wrong with an outcome (empty: the row passes).
fn problems(r: &Row, o: &Outcome) -> Vec<String> {
    let mut p = Vec::new();
    if o.hung {
        p.push(format!("hang: killed after {} s", DEADLINE.as_secs()));
    }
    if let Some(sig) = o.signal {
        if !o.hung {
            p.push(format!("killed by signal {sig}"));
        }
    }
    if o.stderr.contains("panicked") || o.code == Some(101) {
        p.push("panic".to_string());
    }
    if o.code != Some(r.code) && !o.hung {
        p.push(format!("exit code {:?}, expected {}", o.code, r.code));
    }
    if r.code == 0 {
        for w in &r.words {
            if !o.stdout.contains(w.as_str()) {
                p.push(format!("`{w}` not on stdout"));
            }
        }
    } else {
        let lines: Vec<&str> = o.stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        if lines.len() != 1 {
            p.push(format!(
                "{} non-empty lines on stderr, expected 1",
                lines.len()
            ));
        }
        let first = lines.first().copied().unwrap_or("");
        for w in &r.words {
            if !first.contains(w.as_str()) {
                p.push(format!("`{w}` not in the stderr line"));
            }
        }
    }
    p
}

fn first_lines(text: &str, n: usize) -> String {
    let l: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let mut s = l.iter().take(n).copied().collect::<Vec<_>>().join(" ⏎ ");
    if l.len() > n {
        s.push_str(&format!(" ⏎ … ({} lines)", l.len()));
    }
    s
}

#[test]
fn bad_input_sweep_one_line_exit_2_no_panic_no_hang() {
    let rows = table();
    assert!(rows.len() >= 150, "only {} rows", rows.len());
    let root: PathBuf = std::env::temp_dir().join(format!("nsrl-cli-sweep-{}", std::process::id()));
    std::fs::remove_dir_all(&root).ok();
    let shared = root.join("shared");
    std::fs::create_dir_all(&shared).unwrap();

    let t0 = Instant::now();
    let results: Mutex<Vec<Option<Outcome>>> = Mutex::new((0..rows.len()).map(|_| None).collect());
    let next = AtomicUsize::new(0);
    let dir_of = |i: usize| root.join(format!("r{i:03}"));
    std::thread::scope(|sc| {
        // The shared rows, in table order, on one thread.
        sc.spawn(|| {
            for (i, r) in rows.iter().enumerate().filter(|(_, r)| r.shared) {
                let o = run_row(r, &dir_of(i), &shared);
                results.lock().unwrap()[i] = Some(o);
            }
        });
        // The others, two at a time.
        for _ in 0..2 {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= rows.len() {
                    break;
                }
                if rows[i].shared {
                    continue;
                }
                let o = run_row(&rows[i], &dir_of(i), &shared);
                results.lock().unwrap()[i] = Some(o);
            });
        }
    });
    let results = results.into_inner().unwrap();

    let mut failures = Vec::new();
    let mut clap_rows = Vec::new();
    let mut slow = Vec::new();
    for (i, (r, o)) in rows.iter().zip(&results).enumerate() {
        let o = o.as_ref().expect("every row ran");
        let p = problems(r, o);
        let cmd = r.args.split_whitespace().next().unwrap_or("");
        let shown = r.args.replace("{d}", "D").replace("{s}", "S");
        if r.clap {
            clap_rows.push(format!(
                "  [{}] nsrl {shown}",
                if p.is_empty() {
                    "complies"
                } else {
                    "usage block"
                }
            ));
        }
        if o.secs > 5.0 {
            slow.push(format!("  {:.1} s  nsrl {shown}", o.secs));
        }
        if !p.is_empty() {
            failures.push(format!(
                "#{i:03} [{cmd}]{} nsrl {shown}\n      expected exit {} with {:?}; {}\n      exit {:?}{}; stderr: {}\n      stdout: {}",
                if r.clap { " (clap)" } else { "" },
                r.code,
                r.words,
                p.join("; "),
                o.code,
                o.signal.map_or(String::new(), |s| format!(" signal {s}")),
                first_lines(&o.stderr, 3),
                first_lines(&o.stdout, 1).chars().take(200).collect::<String>(),
            ));
        }
    }
    let total = t0.elapsed().as_secs_f64();
    println!(
        "{} rows, {} pass, {} fail, {total:.1} s",
        rows.len(),
        rows.len() - failures.len(),
        failures.len()
    );
    println!("clap parse-error rows:\n{}", clap_rows.join("\n"));
    if !slow.is_empty() {
        println!("slow rows:\n{}", slow.join("\n"));
    }
    std::fs::remove_dir_all(&root).ok();
    assert!(
        failures.is_empty(),
        "{} of {} rows fail ({total:.1} s):\n{}",
        failures.len(),
        rows.len(),
        failures.join("\n")
    );
}
