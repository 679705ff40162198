//! Adapters: reshape the gradient or add a loss term after a detected change (DARL, GEM, EWC, restart).
