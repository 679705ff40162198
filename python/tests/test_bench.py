"""The benchmark runs and reports every comparison (its speed is measured
by running it, never asserted here)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "bench" / "bench_python.py"


def test_benchmark_quick_run_reports_every_comparison():
    r = subprocess.run([sys.executable, str(BENCH), "--quick", "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    names = [row["bench"] for row in rows]
    for want in [
        "adwin update (Python loop)",
        "page-hinkley update (Python loop)",
        "mmd permutation test",
        "gymnasium.make step",
        "vector env step, 16 copies",
    ]:
        assert want in names
    assert all(row["nsrl"] > 0 and row["reference_value"] > 0 for row in rows)
