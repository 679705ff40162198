//! Progress reporting, behind a small trait so the library needs no
//! terminal: the command line implements it with progress bars; tests and
//! library users pass [`NoProgress`].

/// Receives an experiment's progress. Called from the runner's worker
/// threads.
pub trait Progress: Sync {
    /// An experiment of `runs` runs starts.
    fn experiment(&self, name: &str, runs: usize) {
        let _ = (name, runs);
    }
    /// A run starts (or is found finished); `episodes` is its budget.
    fn run(&self, label: &str, seed: u64, episodes: u64) -> Box<dyn RunProgress>;
}

/// One run's progress.
pub trait RunProgress: Send {
    /// `episodes` finished so far, at `steps_per_s`.
    fn update(&self, episodes: u64, steps_per_s: f64);
    /// The run ended; `message` says how (kept, its speed and time).
    fn finish(&self, message: &str);
    /// The run failed.
    fn fail(&self);
}

/// Reports nothing.
pub struct NoProgress;

impl Progress for NoProgress {
    fn run(&self, _: &str, _: u64, _: u64) -> Box<dyn RunProgress> {
        Box::new(NoProgress)
    }
}

impl RunProgress for NoProgress {
    fn update(&self, _: u64, _: f64) {}
    fn finish(&self, _: &str) {}
    fn fail(&self) {}
}
