"""Seeded test streams with a known change for every detector of
`nsrl detect --list`: (detector id, options, data as `nsrl detect` reads
it, true change). Per-episode data has the episode index in column 0."""

from __future__ import annotations

from typing import Any, Dict, List, Tuple

import numpy as np


def scalar(seed: int, n: int = 300, shift: float = -3.0) -> np.ndarray:
    r = np.random.default_rng(seed)
    return np.r_[r.normal(0, 1, n), r.normal(shift, 1, n)]


def vector(seed: int, n: int = 200, d: int = 3, shift: float = 2.0) -> np.ndarray:
    r = np.random.default_rng(seed)
    return np.vstack([r.normal(0, 1, (n, d)), r.normal(shift, 1, (n, d))])


def episodes(seed: int, n_ep: int = 16, per: int = 30, d: int = 2, change: int = 8, shift: float = 1.5) -> np.ndarray:
    r = np.random.default_rng(seed)
    rows = []
    for e in range(n_ep):
        x = r.normal(shift if e >= change else 0.0, 1, (per, d))
        rows.append(np.column_stack([np.full(per, e), x]))
    return np.vstack(rows)


def transitions(seed: int, n_ep: int = 14, per: int = 80, change: int = 8) -> np.ndarray:
    """Rows `episode, s, a, s'` of s' = 0.5 s + a (then 0.5 s − a) with small noise."""
    r = np.random.default_rng(seed)
    rows = []
    for e in range(n_ep):
        s = 0.1
        for _ in range(per):
            a = 1.0 if r.random() < 0.5 else -1.0
            s2 = 0.5 * s + (a if e < change else -a) + 0.001 * r.normal()
            rows.append([e, s, a, s2])
            s = s2
    return np.array(rows)


def cells(seed: int, n_ep: int = 56, per: int = 80, change: int = 32) -> np.ndarray:
    """Rows `episode, s, a, s'` of s' = 0.5 s + (2a − 1) + noise, the action
    an index (0, 1); the noise's scale quadruples from episode `change`."""
    r = np.random.default_rng(seed)
    rows = []
    for e in range(n_ep):
        s = 0.1
        for _ in range(per):
            a = float(r.random() < 0.5)
            s2 = 0.5 * s + (2 * a - 1) + (0.04 if e >= change else 0.01) * r.normal()
            rows.append([e, s, a, s2])
            s = s2
    return np.array(rows)


def ring(seed: int, n_ep: int = 30, per: int = 40, change: int = 20) -> np.ndarray:
    """Rows `episode, s, a, s'` on a ring of 7 cells: action 1 steps one cell
    on (two from episode `change`), action 0 stays; random actions."""
    r = np.random.default_rng(seed)
    rows = []
    for e in range(n_ep):
        s = 0
        for _ in range(per):
            a = int(r.random() < 0.6)
            s2 = (s + a * (2 if e >= change else 1)) % 7
            rows.append([e, s, a, s2])
            s = s2
    return np.array(rows, dtype=float)


def cases() -> List[Tuple[str, Dict[str, Any], np.ndarray, int]]:
    return [
        ("policy-distance", {"window": 50, "k": 3.0}, scalar(1), 300),
        ("mmd", {"window": 5, "permutations": 200}, episodes(2, n_ep=20, change=10), 10),
        ("behaviour-w1", {"permutations": 100, "refractory": 3}, episodes(3), 8),
        ("surprise-welch", {"alpha": 0.001}, episodes(4, d=1), 8),
        ("bocpd", {}, vector(5), 200),
        ("crl-unsup", {}, scalar(6), 300),
        ("odcp", {}, vector(7, n=100), 100),
        ("wmmd", {"permutations": 100}, vector(8), 200),
        ("perm-kl", {"permutations": 100}, vector(9), 200),
        ("cusum", {}, scalar(10), 300),
        ("page-hinkley", {"delta": 0.5, "threshold": 10}, scalar(11), 300),
        ("adwin", {}, scalar(12), 300),
        ("dynamics-residual", {"state_dim": 1, "action_dim": 1}, transitions(13), 8),
        ("transition-table", {"confirm": 2}, ring(14), 20),
        ("cell-residual", {"group": 4}, cells(15), 32),
    ]
