//! Matching detections to true change points: precision, recall, F1, delay.
