#!/usr/bin/env python3
"""Reference trajectories for the Gymnasium bridge's tests.

Writes crates/nsrl-envs/tests/data/gym_bridge_reference.json: Gymnasium's own
CartPole-v1 trajectory from reset(seed=42) under a fixed action sequence (run
to termination), and one from the set state [0.01, -0.02, 0.03, 0.04], so the
bridge's numbers can be compared with Gymnasium's bit for bit (observations
are float32, stored as exact decimal repr of the float32 values).

Run: python3 scripts/gym_bridge_reference.py
"""

import json
import os

import gymnasium as gym
import numpy as np


def actions(n):
    # A fixed, irregular action pattern: 1 where (3 t + t // 4) is odd.
    return [int((3 * t + t // 4) % 2) for t in range(n)]


def run(env, first_obs, acts):
    obs, rew, term, trunc = [first_obs.tolist()], [], [], []
    for a in acts:
        o, r, te, tr, _ = env.step(a)
        obs.append(o.tolist())
        rew.append(float(r))
        term.append(bool(te))
        trunc.append(bool(tr))
        if te or tr:
            break
    return {"actions": acts[: len(rew)], "obs": obs, "reward": rew, "terminated": term, "truncated": trunc}


def main():
    env = gym.make("CartPole-v1")
    o, _ = env.reset(seed=42)
    seeded = run(env, o, actions(200))
    env.reset(seed=0)
    state = [0.01, -0.02, 0.03, 0.04]
    env.unwrapped.state = np.array(state, dtype=np.float64)
    from_state = run(env, np.array(state, dtype=np.float32), actions(200))
    out = {
        "generator": "scripts/gym_bridge_reference.py",
        "gymnasium": gym.__version__,
        "numpy": np.__version__,
        "cartpole_seed42": seeded,
        "cartpole_from_state": {"state": state, **from_state},
    }
    path = os.path.join(os.path.dirname(__file__), "..", "crates", "nsrl-envs", "tests", "data",
                        "gym_bridge_reference.json")
    with open(path, "w") as f:
        json.dump(out, f)
        f.write("\n")
    print(path, len(seeded["reward"]), len(from_state["reward"]))


if __name__ == "__main__":
    main()
