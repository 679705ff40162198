//! A whole training run (placeholder until written).
