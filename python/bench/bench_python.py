#!/usr/bin/env python3
"""nsrl from Python beside the Python libraries, in one run:

* nsrl.detect per-update cost (a Python loop calling ``update(x)``, and the
  batch ``run(array)``) beside river's ``update`` for ADWIN and Page-Hinkley;
* nsrl.stat.mmd (MMD² permutation test) beside a NumPy implementation of
  the same test (kernel matrix once, permutations by index);
* the ``nsrl/CartPoleNS-v0`` Gymnasium step rate beside Gymnasium's
  ``CartPole-v1`` (both through ``gymnasium.make``, with its checker and
  order wrappers), and the vector envs (16 copies) beside Gymnasium's
  NumPy-vectorised CartPole.

Run: .venv/bin/python python/bench/bench_python.py [--quick] [--json]
Speed is measured here, never in tests (tests/test_bench.py only runs
``--quick`` to check that every line is produced).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Callable, Dict, List

import gymnasium as gym
import numpy as np
import river
from river import drift
from scipy.spatial.distance import cdist, pdist

import nsrl  # noqa: F401  (registers nsrl/... ids)
import nsrl.detect as D
import nsrl.stat as S


def best_of(reps: int, f: Callable[[], object]) -> float:
    """The fastest of ``reps`` timed calls of ``f`` (seconds)."""
    f()
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def mmd_numpy(x: np.ndarray, y: np.ndarray, permutations: int, seed: int) -> tuple:
    """Unbiased MMD² (RBF, median heuristic) and its permutation p-value in
    NumPy: the pooled kernel matrix once, each permutation by index sums."""
    z = np.vstack([x, y])
    n, m = len(x), len(y)
    sigma = float(np.median(pdist(z)))
    k = np.exp(-cdist(z, z, "sqeuclidean") / (2 * sigma**2))
    np.fill_diagonal(k, 0.0)

    def stat(idx: np.ndarray) -> float:
        a, b = idx[:n], idx[n:]
        return (
            k[np.ix_(a, a)].sum() / (n * (n - 1))
            + k[np.ix_(b, b)].sum() / (m * (m - 1))
            - 2 * k[np.ix_(a, b)].sum() / (n * m)
        )

    rng = np.random.default_rng(seed)
    s0 = stat(np.arange(n + m))
    hits = sum(stat(rng.permutation(n + m)) >= s0 for _ in range(permutations))
    return s0, (hits + 1) / (permutations + 1)


def steps_per_s(env: gym.Env, steps: int) -> float:
    acts = np.random.default_rng(0).integers(0, 2, steps).tolist()
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in acts:
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            env.reset()
    return steps / (time.perf_counter() - t0)


def vec_steps_per_s(env: gym.vector.VectorEnv, steps: int) -> float:
    n = env.num_envs
    acts = np.random.default_rng(0).integers(0, 2, (steps, n))
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in acts:
        env.step(a)
    return steps * n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    ap.add_argument("--json", action="store_true", help="one JSON object per line instead of a table")
    args = ap.parse_args()
    q = args.quick
    rows: List[Dict[str, object]] = []

    def report(what: str, size: str, nsrl_v: float, ref_name: str, ref_v: float, unit: str) -> None:
        faster = ref_v / nsrl_v if unit.endswith("s") and not unit.endswith("/s") else nsrl_v / ref_v
        rows.append(
            {
                "bench": what,
                "size": size,
                "nsrl": nsrl_v,
                "reference": ref_name,
                "reference_value": ref_v,
                "unit": unit,
                "nsrl_speedup": faster,
            }
        )

    # Detectors: per update from Python.
    n = 20_000 if q else 200_000
    r = np.random.default_rng(1)
    stream = np.r_[r.normal(0, 1, n // 2), r.normal(0.5, 1, n // 2)]
    xs = stream.tolist()
    for name, ours, theirs in [
        ("adwin", lambda: D.ADWIN(), lambda: drift.ADWIN()),
        ("page-hinkley", lambda: D.PageHinkley(delta=0.005, threshold=50), lambda: drift.PageHinkley()),
    ]:

        def loop_ours(ours: Callable[[], D.Detector] = ours) -> None:
            d = ours()
            u = d.update
            for x in xs:
                u(x)

        def loop_river(theirs: Callable[[], object] = theirs) -> None:
            d = theirs()
            u = d.update
            for x in xs:
                u(x)

        reps = 1 if q else 3
        t_ours = best_of(reps, loop_ours) / n * 1e6
        t_river = best_of(reps, loop_river) / n * 1e6
        t_batch = best_of(reps, lambda ours=ours: ours().run(stream)) / n * 1e6
        report(f"{name} update (Python loop)", f"{n} floats", t_ours, f"river {river.__version__}", t_river, "us")
        report(f"{name} run (batch)", f"{n} floats", t_batch, f"river {river.__version__} (Python loop)", t_river, "us")

    # MMD² permutation test.
    rng = np.random.default_rng(2)
    size, perms = (200, 50) if q else (500, 200)
    x, y = rng.normal(0, 1, (size, 4)), rng.normal(0.1, 1, (size, 4))
    t_ours = best_of(1 if q else 3, lambda: S.mmd(x, y, permutations=perms, seed=0))
    t_np = best_of(1, lambda: mmd_numpy(x, y, perms, 0))
    report("mmd permutation test", f"2x{size}x4, {perms} permutations", t_ours * 1e3, "NumPy", t_np * 1e3, "ms")
    t_ours = best_of(3, lambda: S.mmd(x, y))
    t_np = best_of(3, lambda: mmd_numpy(x, y, 0, 0))
    report("mmd statistic", f"2x{size}x4", t_ours * 1e3, "NumPy", t_np * 1e3, "ms")

    # Environments.
    steps = 20_000 if q else 200_000
    report(
        "gymnasium.make step",
        f"{steps} steps",
        steps_per_s(gym.make("nsrl/CartPoleNS-v0"), steps),
        "gymnasium CartPole-v1",
        steps_per_s(gym.make("CartPole-v1"), steps),
        "steps/s",
    )
    report(
        "unwrapped step",
        f"{steps} steps",
        steps_per_s(gym.make("nsrl/CartPoleNS-v0").unwrapped, steps),
        "gymnasium CartPole-v1 (unwrapped)",
        steps_per_s(gym.make("CartPole-v1").unwrapped, steps),
        "steps/s",
    )
    vsteps = 2_000 if q else 20_000
    report(
        "vector env step, 16 copies",
        f"{vsteps} steps",
        vec_steps_per_s(
            gym.make_vec("nsrl/CartPoleNS-v0", num_envs=16, vectorization_mode="vector_entry_point"), vsteps
        ),
        "gymnasium CartPoleVectorEnv (NumPy)",
        vec_steps_per_s(gym.make_vec("CartPole-v1", num_envs=16, vectorization_mode="vector_entry_point"), vsteps),
        "steps/s",
    )

    if args.json:
        for row in rows:
            print(json.dumps(row))
        return
    print(f"{'benchmark':34} {'size':28} {'nsrl':>12} {'reference':>12}  unit      nsrl speed-up  reference")
    for row in rows:
        print(
            f"{row['bench']:34} {row['size']:28} {row['nsrl']:12.4g} {row['reference_value']:12.4g}  {row['unit']:9} {row['nsrl_speedup']:8.1f}x     {row['reference']}"
        )


if __name__ == "__main__":
    main()
