#!/usr/bin/env python3
"""Reference trajectories of Gymnasium's classic-control environments.

Writes crates/nsrl-envs/tests/data/classic_control.json, which the test
crates/nsrl-envs/tests/gymnasium_match.rs replays through nsrl's native
environments (observations within 1e-6, identical rewards and flags).

For each of CartPole-v1, Acrobot-v1, MountainCar-v0, MountainCarContinuous-v0
and Pendulum-v1 it records several cases: an initial physical state (the one
`reset(seed)` drew, or one set by hand through `env.unwrapped.state`), hidden
parameter settings (for CartPole the three Table 3.1 stages, with
`total_mass` and `polemass_length` recomputed, which Gymnasium itself does not
do), and an action sequence (seeded random, or a simple feedback controller so
that episodes also terminate or reach the time limit). The environments are
made with `gymnasium.make`, so the registered time limits apply.

Usage: python3 scripts/gen_classic_control.py
"""
import json
import platform
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

OUT = Path(__file__).resolve().parent.parent / "crates/nsrl-envs/tests/data/classic_control.json"

# nsrl parameter name -> Gymnasium attribute on env.unwrapped
ATTRS = {
    "cartpole": {"gravity": "gravity", "masscart": "masscart", "masspole": "masspole",
                 "length": "length", "force_mag": "force_mag", "tau": "tau"},
    "acrobot": {"link_length_1": "LINK_LENGTH_1", "link_mass_1": "LINK_MASS_1",
                "link_mass_2": "LINK_MASS_2", "link_com_pos_1": "LINK_COM_POS_1",
                "link_com_pos_2": "LINK_COM_POS_2", "link_moi": "LINK_MOI", "dt": "dt"},
    "mountaincar": {"force": "force", "gravity": "gravity"},
    "mountaincar-continuous": {"power": "power"},
    "pendulum": {"gravity": "g", "mass": "m", "length": "l", "dt": "dt"},
}
GYM_IDS = {
    "cartpole": "CartPole-v1",
    "acrobot": "Acrobot-v1",
    "mountaincar": "MountainCar-v0",
    "mountaincar-continuous": "MountainCarContinuous-v0",
    "pendulum": "Pendulum-v1",
}


def policy(kind, env_id, obs, rng, space):
    """The next action: seeded random, or a feedback controller."""
    if kind == "random":
        if isinstance(space, gym.spaces.Discrete):
            return int(rng.integers(space.n))
        return rng.uniform(space.low, space.high).astype(np.float32)
    if kind == "alternate":
        return None  # filled by the caller
    # "control": drive the episode to its end
    if env_id == "cartpole":
        return int(obs[2] + 0.5 * obs[3] > 0)
    if env_id == "acrobot":
        return 2 if obs[4] + obs[5] > 0 else 0
    if env_id == "mountaincar":
        return 2 if obs[1] >= 0 else 0
    if env_id == "mountaincar-continuous":
        return np.array([1.0 if obs[1] >= 0 else -1.0], dtype=np.float32)
    if env_id == "pendulum":
        return np.array([np.clip(-2.0 * obs[2], -2.0, 2.0)], dtype=np.float32)
    raise ValueError(env_id)


def run_case(env_id, params, state, kind, seed, max_steps):
    env = gym.make(GYM_IDS[env_id])
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    for k, v in params.items():
        setattr(u, ATTRS[env_id][k], v)
    if env_id == "cartpole":
        # Gymnasium computes these once in __init__; nsrl recomputes them.
        u.total_mass = u.masspole + u.masscart
        u.polemass_length = u.masspole * u.length
    if state is not None:
        u.state = np.array(state, dtype=np.float64)
        if env_id == "cartpole" or env_id == "mountaincar" or env_id == "mountaincar-continuous":
            obs = np.array(u.state, dtype=np.float32)
        else:
            obs = u._get_obs() if env_id == "pendulum" else u._get_ob()
    init_state = [float(x) for x in np.asarray(u.state, dtype=np.float64)]
    rng = np.random.default_rng(seed + 1000)
    rec = {"env": env_id, "gym_id": GYM_IDS[env_id], "params": params, "policy": kind,
           "seed": seed, "state": init_state, "obs0": [float(x) for x in obs],
           "actions": [], "obs": [], "rewards": [], "terminated": [], "truncated": []}
    for t in range(max_steps):
        if kind == "alternate":
            a = t % env.action_space.n if isinstance(env.action_space, gym.spaces.Discrete) \
                else np.array([(-1.0) ** t * 0.75 * env.action_space.high[0]], dtype=np.float32)
        else:
            a = policy(kind, env_id, obs, rng, env.action_space)
        obs, r, term, trunc, _ = env.step(a)
        rec["actions"].append(int(a) if np.isscalar(a) else [float(x) for x in a])
        rec["obs"].append([float(x) for x in obs])
        rec["rewards"].append(float(r))
        rec["terminated"].append(bool(term))
        rec["truncated"].append(bool(trunc))
        if term or trunc:
            break
    env.close()
    return rec


def main():
    stages = [
        {"gravity": 9.8, "masspole": 0.1, "force_mag": 10.0},
        {"gravity": 20.0, "masspole": 10.0, "force_mag": 10.0},
        {"gravity": 9.8, "masspole": 0.1, "force_mag": 30.0},
    ]
    cases = []
    # CartPole: the Table 3.1 stages, random and alternating actions,
    # a balancing controller that reaches the 500-step limit, and set states.
    for i, st in enumerate(stages):
        cases.append(run_case("cartpole", st, None, "random", 10 + i, 500))
        cases.append(run_case("cartpole", st, [0.1, -0.3, 0.05, 0.4], "alternate", 20 + i, 500))
        cases.append(run_case("cartpole", st, None, "control", 30 + i, 500))
    cases.append(run_case("cartpole", {"length": 0.8, "masscart": 2.0, "tau": 0.01}, [-1.0, 0.5, -0.1, 0.0], "random", 40, 500))
    cases.append(run_case("cartpole", {}, [2.3, 1.0, 0.0, 0.0], "alternate", 41, 500))
    # Acrobot
    cases.append(run_case("acrobot", {}, None, "random", 50, 120))
    cases.append(run_case("acrobot", {}, None, "control", 51, 500))
    cases.append(run_case("acrobot", {"link_mass_2": 2.0, "link_com_pos_1": 0.3, "link_moi": 0.8}, [1.0, -2.0, 10.0, -25.0], "alternate", 52, 80))
    cases.append(run_case("acrobot", {}, [0.3, 0.2, 12.0, 27.0], "alternate", 54, 80))
    cases.append(run_case("acrobot", {"dt": 0.1, "link_length_1": 1.3}, None, "control", 53, 500))
    # MountainCar: random actions until the 200-step limit, a controller that
    # reaches the goal, the left wall, changed parameters.
    cases.append(run_case("mountaincar", {}, None, "random", 60, 200))
    cases.append(run_case("mountaincar", {}, None, "control", 61, 200))
    cases.append(run_case("mountaincar", {}, [-1.15, -0.06], "alternate", 62, 40))
    cases.append(run_case("mountaincar", {"force": 0.0015, "gravity": 0.002}, None, "control", 63, 200))
    # MountainCarContinuous
    cases.append(run_case("mountaincar-continuous", {}, None, "random", 70, 300))
    cases.append(run_case("mountaincar-continuous", {}, None, "control", 71, 999))
    cases.append(run_case("mountaincar-continuous", {"power": 0.002}, [-1.1, -0.07], "control", 72, 999))
    cases.append(run_case("mountaincar-continuous", {}, [0.3, 0.069], "alternate", 73, 60))
    # Pendulum
    cases.append(run_case("pendulum", {}, None, "random", 80, 200))
    cases.append(run_case("pendulum", {}, None, "control", 81, 200))
    cases.append(run_case("pendulum", {"gravity": 9.81, "mass": 1.5, "length": 0.8, "dt": 0.04}, [3.0, 7.5], "alternate", 82, 100))
    out = {
        "generator": "scripts/gen_classic_control.py",
        "gymnasium": gym.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "cases": cases,
    }
    OUT.write_text(json.dumps(out, separators=(",", ":")) + "\n")
    for c in cases:
        print(f"{c['env']:24s} {c['policy']:9s} steps={len(c['actions']):4d} "
              f"terminated={c['terminated'][-1]} truncated={c['truncated'][-1]}", file=sys.stderr)
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes)", file=sys.stderr)


if __name__ == "__main__":
    main()
