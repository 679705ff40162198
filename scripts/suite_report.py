#!/usr/bin/env python3
"""One report for a robustness suite (issue 18): the folder `nsrl run
--preset robustness-cartpole[-dev]` wrote, one experiment folder per drawn
schedule, each with its summary.json (`nsrl report` writes it).

    python3 scripts/suite_report.py runs/robustness-cartpole [--method darl-plus] [--baseline DIR]

With --baseline, PPO's runs are read from the experiment folders of the same
names under DIR (a run of the same preset with `--methods ppo`).

Writes suite.md and suite.png (reward ratio per schedule; recall against
change size) into the folder and prints suite.md. Numbers:

* ratio: a method's cumulative reward over PPO's, paired by seed (both runs
  of a seed see the same environment stream), per schedule the sum over
  seeds; the mean over schedules with a 95 % t interval;
* detection: each true change matched to the earliest free detection in
  [c, c + tolerance] (nsrl-eval's rule); recall per change-size bin (sizes
  from the summary's "change sizes" note, crate nsrl_methods::suite); F1 on
  the changes above SIZE_MIN (detections matched to smaller changes count
  neither way); false alarms per run; alarms on stationary schedules;
* reuse: mean return over the 30 episodes after each change to a world seen
  before, the method's against PPO's.

Needs Python 3.11 (tomllib); the plot needs matplotlib (skipped without).
"""

import argparse
import json
import math
import statistics
import sys
import tomllib
from pathlib import Path

SIZE_MIN = 0.3
BINS = [0.0, 0.1, 0.3, 1.0, float("inf")]
AFTER = 30
# Two-sided 95 % t quantiles by degrees of freedom (scipy.stats.t.ppf(0.975, df)).
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
        9: 2.262, 10: 2.228, 12: 2.179, 15: 2.131, 19: 2.093, 20: 2.086, 25: 2.060, 30: 2.042}


def t975(df):
    keys = sorted(k for k in T975 if k <= df)
    return T975[keys[-1]] if keys else float("nan")


def match(detections, truth, tol):
    """nsrl-eval's greedy matching: change → earliest free detection in [c, c + tol]."""
    det = sorted(detections)
    used = [False] * len(det)
    hit = []
    for c in sorted(truth):
        j = next((i for i, d in enumerate(det) if not used[i] and c <= d <= c + tol), None)
        if j is not None:
            used[j] = True
        hit.append(j is not None)
    return hit, used.count(False)


def sizes_of(summary):
    for n in summary.get("notes", []):
        if n.startswith("change sizes"):
            return [float(v) for v in n.rsplit(":", 1)[1].split(",") if v.strip()]
    return None


def worlds_of(stages):
    return [next(j for j in range(k + 1) if stages[j] == stages[k]) for k in range(len(stages))]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--method", default="darl-plus")
    ap.add_argument("--baseline", type=Path, help="a suite folder holding the ppo runs")
    a = ap.parse_args()
    rows, changes, reuse = [], [], []
    fa_runs, stationary_alarms, stationary_runs = [], 0, 0
    for exp in sorted(p for p in a.folder.iterdir() if (p / "summary.json").is_file()):
        s = json.loads((exp / "summary.json").read_text())
        cfg = tomllib.loads((exp / "experiment.toml").read_text())
        ms = {m["method"]: m for m in s["methods"]}
        if a.baseline is not None:
            b = json.loads((a.baseline / exp.name / "summary.json").read_text())
            ms.update({m["method"]: m for m in b["methods"] if m["method"] == "ppo"})
        if "ppo" not in ms or a.method not in ms:
            continue
        ppo, me = ms["ppo"], ms[a.method]
        seeds = [sd for sd in me["seeds"] if sd in ppo["seeds"]]
        ret = lambda m, sd: m["returns"][m["seeds"].index(sd)]
        num = sum(sum(ret(me, sd)) for sd in seeds)
        den = sum(sum(ret(ppo, sd)) for sd in seeds)
        per_seed = [sum(ret(me, sd)) / sum(ret(ppo, sd)) for sd in seeds]
        cps = s["change_points"]
        sched = cfg.get("env_overrides", {}).get("schedule")
        stages = sched["stages"] if sched else [{}]
        worlds = worlds_of(stages)
        sizes = sizes_of(s) or [float("nan")] * len(cps)
        recurring = any(worlds[k] in worlds[:k] for k in range(1, len(worlds)))
        rows.append((exp.name, len(cps), recurring, cfg.get("velocity_noise", 0.0), num / den, per_seed))
        for sd in seeds:
            dets = me["detections"][me["seeds"].index(sd)]
            hit, fa = match(dets, cps, s["tolerance"])
            fa_runs.append(fa)
            if not cps:
                stationary_runs += 1
                stationary_alarms += len(dets)
            for k, c in enumerate(cps):
                changes.append((sizes[k], hit[k]))
                if worlds[k + 1] in worlds[: k + 1]:
                    r_me = statistics.mean(ret(me, sd)[c:c + AFTER])
                    r_ppo = statistics.mean(ret(ppo, sd)[c:c + AFTER])
                    reuse.append((exp.name, sd, c, r_me, r_ppo))
    if not rows:
        sys.exit(f"suite_report: no experiment with ppo and {a.method} under {a.folder}")
    ratios = [r[4] for r in rows]
    mean = statistics.mean(ratios)
    hw = t975(len(ratios) - 1) * statistics.stdev(ratios) / math.sqrt(len(ratios)) if len(ratios) > 1 else float("nan")
    big = [h for sz, h in changes if sz >= SIZE_MIN]
    tp = sum(big)
    fn = len(big) - tp
    fp = sum(fa_runs)
    f1_big = 2 * tp / (2 * tp + fp + fn) if (tp + fp + fn) else float("nan")
    out = [f"# Suite report: {a.folder.name}, {a.method} against ppo", ""]
    out.append(f"{len(rows)} schedules, {len(fa_runs)} paired runs. Ratio = cumulative reward / PPO's, paired by seed.")
    out.append("")
    out.append(f"* mean ratio over schedules: **{mean:.3f}** (95 % interval {mean - hw:.3f} to {mean + hw:.3f}); "
               f"lowest {min(ratios):.3f}; schedules below 0.97: {sum(r < 0.97 for r in ratios)}")
    out.append(f"* F1 on changes of size >= {SIZE_MIN}: {f1_big:.2f} ({tp} of {len(big)} detected, {fp} false alarms in all)")
    out.append(f"* false alarms per run: {statistics.mean(fa_runs):.2f}; alarms on stationary schedules: "
               f"{stationary_alarms} in {stationary_runs} runs")
    if reuse:
        out.append(f"* returns to a known world ({len(reuse)}): mean return over the next {AFTER} episodes "
                   f"{statistics.mean(r[3] for r in reuse):.1f} against PPO's {statistics.mean(r[4] for r in reuse):.1f}")
    rec = [r[4] for r in rows if r[2]]
    if rec:
        out.append(f"* schedules with recurring worlds ({len(rec)}): mean ratio {statistics.mean(rec):.3f}")
    out += ["", "| size bin | changes | recall |", "|---|---|---|"]
    for lo, hi in zip(BINS, BINS[1:]):
        hs = [h for sz, h in changes if lo <= sz < hi]
        if hs:
            out.append(f"| [{lo}, {hi}) | {len(hs)} | {sum(hs) / len(hs):.2f} |")
    out += ["", "| schedule | changes | recurring | noise | ratio | per seed |", "|---|---|---|---|---|---|"]
    for name, n, recur, noise, r, ps in rows:
        out.append(f"| {name} | {n} | {'yes' if recur else 'no'} | {noise:.3f} | {r:.3f} | "
                   + ", ".join(f"{p:.3f}" for p in ps) + " |")
    text = "\n".join(out) + "\n"
    (a.folder / "suite.md").write_text(text)
    print(text)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("suite_report: matplotlib not installed, no plot", file=sys.stderr)
        return
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4))
    ax1.bar(range(len(ratios)), ratios, color=["tab:orange" if r[2] else "tab:blue" for r in rows])
    ax1.axhline(1.0, color="k", lw=0.8)
    ax1.axhline(0.97, color="r", lw=0.8, ls="--")
    ax1.set_xlabel("schedule (orange: recurring worlds)")
    ax1.set_ylabel(f"{a.method} / ppo cumulative reward")
    xs = [sz for sz, _ in changes]
    ax2.scatter(xs, [1.0 * h + 0.02 * (i % 5 - 2) for i, (_, h) in enumerate(changes)], s=12)
    ax2.set_xscale("symlog", linthresh=0.01)
    ax2.set_xlabel("change size")
    ax2.set_ylabel("detected (1) / missed (0)")
    fig.tight_layout()
    fig.savefig(a.folder / "suite.png", dpi=100)


if __name__ == "__main__":
    main()
