//! Reward statistics over seeds: mean, 95 % t-interval, cumulative reward, recovery.
