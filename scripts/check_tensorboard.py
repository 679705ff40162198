#!/usr/bin/env python3
"""Checks a run folder's TensorBoard event file against its CSV files.

    python3 scripts/check_tensorboard.py RUN_FOLDER [RUN_FOLDER ...]

Loads RUN_FOLDER/tb with TensorBoard's own EventAccumulator (no sampling:
every scalar is kept) and checks that

* the tags are exactly: charts/episodic_return, charts/episodic_length and
  ground_truth/stage (one point per row of episodes.csv), every metric column
  of updates.csv (one point per row), and, if detections.csv has rows,
  detect/change (the `episode` column) plus detect/p_value, detect/score,
  detect/extent for the rows that have them;
* each tag's (step, value) sequence equals the CSV's (env_step, value) rows,
  in order, the value as float32 (TensorBoard's scalar type) of the CSV's
  float64.

Prints one JSON line per folder ({"dir", "tags": {tag: points}}) and exits
with 1 on the first mismatch, naming it. Fails (ImportError) when
tensorboard is not installed: `python3 -m pip install -r python/requirements.txt`.
Used by crates/nsrl/tests/cli_tensorboard.rs.
"""

import csv
import json
import math
import os
import sys

import numpy as np
from tensorboard.backend.event_processing import event_accumulator

EPISODE_TAGS = {
    "charts/episodic_return": "charts/episodic_return",
    "charts/episodic_length": "charts/episodic_length",
    "ground_truth/stage": "stage",
}
DETECTION_TAGS = {
    "detect/change": "episode",
    "detect/p_value": "detect/p_value",
    "detect/score": "detect/score",
    "detect/extent": "detect/extent",
}


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def f32(text):
    with np.errstate(over="ignore"):
        return float(np.float32(float(text)))


def same(a, b):
    return a == b or (math.isnan(a) and math.isnan(b))


def expected(run):
    """{tag: [(step, value)]} from the CSV files."""
    want = {}
    episodes = rows(os.path.join(run, "episodes.csv"))
    for tag, col in EPISODE_TAGS.items():
        want[tag] = [(int(r["env_step"]), f32(r[col])) for r in episodes]
    updates = rows(os.path.join(run, "updates.csv"))
    with open(os.path.join(run, "updates.csv")) as f:
        header = f.readline().strip().split(",")
    for col in header[3:]:
        want[col] = [(int(r["env_step"]), f32(r[col])) for r in updates]
    detections = rows(os.path.join(run, "detections.csv"))
    for tag, col in DETECTION_TAGS.items():
        points = [(int(r["env_step"]), f32(r[col])) for r in detections if r[col] != ""]
        if points:
            want[tag] = points
    return {t: p for t, p in want.items() if p}


def check(run):
    tb = os.path.join(run, "tb")
    files = sorted(f for f in os.listdir(tb) if "tfevents" in f)
    if len(files) != 1:
        raise SystemExit(f"{tb}: expected one event file, found {files}")
    acc = event_accumulator.EventAccumulator(tb, size_guidance={"scalars": 0})
    acc.Reload()
    got_tags = sorted(acc.Tags()["scalars"])
    want = expected(run)
    if got_tags != sorted(want):
        raise SystemExit(f"{run}: tags {got_tags}, CSV files give {sorted(want)}")
    for tag, points in want.items():
        got = [(e.step, e.value) for e in acc.Scalars(tag)]
        if len(got) != len(points):
            raise SystemExit(f"{run}: {tag} has {len(got)} points, the CSV {len(points)}")
        for i, ((gs, gv), (ws, wv)) in enumerate(zip(got, points)):
            if gs != ws or not same(gv, wv):
                raise SystemExit(
                    f"{run}: {tag} point {i}: (step {gs}, {gv!r}), the CSV (env_step {ws}, {wv!r})"
                )
    print(json.dumps({"dir": run, "tags": {t: len(p) for t, p in sorted(want.items())}}))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    for run in sys.argv[1:]:
        check(run)
