//! The bad-input sweep's table: its row type ([`Row`]), the inputs it
//! writes ([`data`]) and the rows per command.

pub(crate) mod data;
pub(crate) mod rows_cli;
pub(crate) mod rows_run;

/// One command line of the sweep.
pub(crate) struct Row {
    pub(crate) args: String,
    pub(crate) files: Vec<(String, Vec<u8>)>,
    pub(crate) stdin: Option<Vec<u8>>,
    pub(crate) code: i32,
    pub(crate) words: Vec<String>,
    /// Runs in table order with the other shared rows (they use `{s}`).
    pub(crate) shared: bool,
    /// A clap parse error (clap prints a usage block after its line).
    pub(crate) clap: bool,
    /// Runs under `ulimit -v` of this many KiB (rows whose input would
    /// make today's binary allocate without bound).
    pub(crate) vmem_kib: Option<u64>,
}

impl Row {
    pub(crate) fn f(mut self, name: &str, contents: impl AsRef<[u8]>) -> Self {
        self.files
            .push((name.to_string(), contents.as_ref().to_vec()));
        self
    }
    pub(crate) fn stdin(mut self, contents: impl AsRef<[u8]>) -> Self {
        self.stdin = Some(contents.as_ref().to_vec());
        self
    }
    pub(crate) fn shared(mut self) -> Self {
        self.shared = true;
        self
    }
    pub(crate) fn clap(mut self) -> Self {
        self.clap = true;
        self
    }
    pub(crate) fn vmem_kib(mut self, kib: u64) -> Self {
        self.vmem_kib = Some(kib);
        self
    }
}

pub(crate) fn row(code: i32, args: &str, words: &[&str]) -> Row {
    Row {
        args: args.to_string(),
        files: Vec::new(),
        stdin: None,
        code,
        words: words.iter().map(|w| w.to_string()).collect(),
        shared: false,
        clap: false,
        vmem_kib: None,
    }
}

/// A user error: exit code 2, one line on stderr with every word.
pub(crate) fn err(args: &str, words: &[&str]) -> Row {
    row(2, args, words)
}

/// A valid quick command: exit code 0, every word on stdout.
pub(crate) fn ok(args: &str, words: &[&str]) -> Row {
    row(0, args, words)
}

/// Every row, in table order.
pub(crate) fn table() -> Vec<Row> {
    let mut t: Vec<Row> = Vec::new();
    rows_cli::top_level(&mut t);
    rows_cli::env(&mut t);
    rows_cli::train(&mut t);
    rows_cli::stat(&mut t);
    rows_run::detect(&mut t);
    rows_run::eval_f1(&mut t);
    rows_run::run(&mut t);
    rows_run::report(&mut t);
    rows_run::bench(&mut t);
    t
}
