"""Shared fixtures: the repository root and the `nsrl` command line (the
binary `cargo test --workspace` builds; NSRL_BIN overrides it)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any, Dict, List, Sequence

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _find_cli() -> str:
    env = os.environ.get("NSRL_BIN")
    if env:
        return env
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    for profile in ("debug", "release"):
        p = target / profile / "nsrl"
        if p.exists():
            return str(p)
    if shutil.which("cargo"):
        subprocess.run(["cargo", "build", "-q", "-p", "nsrl"], cwd=ROOT, check=True)
        return str(target / "debug" / "nsrl")
    pytest.skip("the nsrl command line is not built (run cargo test --workspace first, or set NSRL_BIN)")


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


class Cli:
    """Runs `nsrl detect` / `nsrl stat` on arrays written to CSV files."""

    def __init__(self, exe: str, tmp: Path) -> None:
        self.exe = exe
        self.tmp = tmp
        self.n = 0

    def csv(self, x: np.ndarray) -> Path:
        self.n += 1
        p = self.tmp / f"in{self.n}.csv"
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 1:
            x = x[:, None]
        # repr-exact floats: the CLI reads the same doubles.
        p.write_text("\n".join(",".join(repr(float(v)) for v in row) for row in x) + "\n")
        return p

    def call(self, args: Sequence[str]) -> str:
        """Runs the CLI, checks it succeeded, returns its stdout."""
        r = subprocess.run([self.exe, *args], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        return r.stdout

    def run(self, args: Sequence[str]) -> List[Dict[str, Any]]:
        """Runs the CLI and parses its JSON lines."""
        return [json.loads(line) for line in self.call(args).splitlines() if line.strip()]

    def error(self, args: Sequence[str]) -> str:
        r = subprocess.run([self.exe, *args], capture_output=True, text=True)
        assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
        return r.stderr.strip()

    def detect(self, detector: str, x: np.ndarray, options: Dict[str, Any], seed: int = 0) -> List[int]:
        args = ["detect", "--detector", detector, "--input", str(self.csv(x)), "--seed", str(seed)]
        for k, v in options.items():
            args += ["--set", f"{k}={json.dumps(v) if isinstance(v, bool) else v}"]
        out = self.run(args)
        summary = out[-1]
        assert summary["summary"] is True
        return list(summary["alarm_times"])


@pytest.fixture(scope="session")
def cli(tmp_path_factory: pytest.TempPathFactory) -> Cli:
    return Cli(_find_cli(), tmp_path_factory.mktemp("cli"))


@pytest.fixture(scope="session")
def river_streams(root: Path) -> Dict[str, Any]:
    """Committed river alarm indices (scripts/gen_detect_reference.py)."""
    with open(root / "crates" / "nsrl-detect" / "tests" / "data" / "river_streams.json") as f:
        return json.load(f)
