//! Restart: on a detected change, throw the network away and start again
//! from a fresh initialisation (ODCP's and `restart-oracle`'s adapter).
//!
//! Nothing is reshaped; the runner calls the learner's `reinit` with a seed
//! derived from the run seed and the change count, so a restarted run is as
//! deterministic as any other. This type only holds that derivation.

/// Seeds for successive restarts of one run.
#[derive(Debug, Clone)]
pub struct Restart {
    base_seed: u64,
    restarts: u64,
}

impl Restart {
    /// A restart schedule for a run with seed `base_seed`.
    pub fn new(base_seed: u64) -> Self {
        Self {
            base_seed,
            restarts: 0,
        }
    }

    /// The seed for the next re-initialisation (distinct per restart, fixed
    /// by the run seed), counting it.
    pub fn next_seed(&mut self) -> u64 {
        self.restarts += 1;
        // SplitMix64 finaliser: decorrelates consecutive seeds.
        let mut z = self
            .base_seed
            .wrapping_add(self.restarts.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// How many restarts were made.
    pub fn count(&self) -> u64 {
        self.restarts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_deterministic_and_distinct() {
        let mut a = Restart::new(7);
        let mut b = Restart::new(7);
        let sa: Vec<u64> = (0..3).map(|_| a.next_seed()).collect();
        let sb: Vec<u64> = (0..3).map(|_| b.next_seed()).collect();
        assert_eq!(sa, sb);
        assert!(sa[0] != sa[1] && sa[1] != sa[2]);
        assert_eq!(a.count(), 3);
    }
}
