#!/usr/bin/env python3
"""Stable-Baselines3's PPO on lunarlander-ns with the PPO settings of nsrl's
`chapter3-lunarlander` presets, the reference for nsrl's PPO curve there
(issue 19, "learners that learn within the budget").

    python scripts/sb3_lunarlander_ns.py --seeds 0-2 --out scripts/data/sb3_lunarlander_ns.json

lunarlander-ns is Gymnasium's LunarLander-v3 (discrete, Box2D) whose wind
level goes 0 -> 0.25 -> 0.5 at episodes 500 and 1000 of 1500: `enable_wind`
off, then on with `wind_power` = 20 * level = 5, then 10 (turbulence_power
stays Gymnasium's 1.5), as nsrl-envs' `lunarlander-ns`. The stage is set at
each reset from one episode counter shared by all sub-environments that
counts the episodes *started* (nsrl's SharedCounter), before the reset
itself, so the reset draws the wind indices when wind is on.

PPO (the values of `crates/nsrl-methods/src/presets.rs`'s
`lunarlander_ppo()`): 4 envs x 128 steps, minibatch 64, 4 epochs, lr 5e-4
constant, gamma 0.999, GAE 0.98, clip 0.2, no value clipping, ent 0.01,
vf 0.5, grad clip 0.5, MlpPolicy (separate 64-64 tanh actor and critic,
orthogonal init, Adam eps 1e-5). A run stops once 1500 episodes have ended
(counted in the order they end, env index breaking ties, as nsrl logs them);
the JSON holds each seed's episode returns, lengths, their sum (cumulative
reward), the env steps and the wall time. Needs stable-baselines3 2.x,
torch, gymnasium 1.x with box2d. One torch thread per process (as nsrl
runs one learner per core).
"""

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

LEVELS = [0.0, 0.25, 0.5]
CHANGES = [500, 1000]
EPISODES = 1500
N_ENVS = 4


class Counter:
    """Episodes started by all sub-environments together."""

    def __init__(self):
        self.started = 0


class LunarLanderNS(gym.Wrapper):
    """Sets the stage's wind at each reset, by the shared episode count."""

    def __init__(self, env, counter):
        super().__init__(env)
        self.counter = counter

    def reset(self, **kw):
        k = sum(self.counter.started >= c for c in CHANGES)
        level = LEVELS[k]
        u = self.env.unwrapped
        u.enable_wind = level > 0.0
        u.wind_power = 20.0 * level
        self.counter.started += 1
        return self.env.reset(**kw)


class Returns(BaseCallback):
    """Collects finished episodes' returns and lengths; stops after EPISODES."""

    def __init__(self):
        super().__init__()
        self.returns, self.lengths = [], []
        self.ret = np.zeros(N_ENVS)
        self.len = np.zeros(N_ENVS, dtype=np.int64)

    def _on_step(self):
        self.ret += self.locals["rewards"]
        self.len += 1
        for i, d in enumerate(self.locals["dones"]):
            if d and len(self.returns) < EPISODES:
                self.returns.append(float(self.ret[i]))
                self.lengths.append(int(self.len[i]))
            if d:
                self.ret[i], self.len[i] = 0.0, 0
        return len(self.returns) < EPISODES


def run(seed):
    torch.set_num_threads(1)
    counter = Counter()
    env = DummyVecEnv(
        [lambda: LunarLanderNS(gym.make("LunarLander-v3"), counter) for _ in range(N_ENVS)]
    )
    model = PPO(
        "MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=4, learning_rate=5e-4,
        gamma=0.999, gae_lambda=0.98, clip_range=0.2, ent_coef=0.01, vf_coef=0.5,
        max_grad_norm=0.5, seed=seed, device="cpu", verbose=0,
    )
    cb = Returns()
    t = time.time()
    model.learn(total_timesteps=10**8, callback=cb)
    return {"seed": seed, "returns": cb.returns, "lengths": cb.lengths,
            "env_steps": int(model.num_timesteps), "cumulative": float(np.sum(cb.returns)),
            "wall_s": time.time() - t}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-2", help="a range a-b or a comma list")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    if "-" in a.seeds:
        lo, hi = map(int, a.seeds.split("-"))
        seeds = list(range(lo, hi + 1))
    else:
        seeds = [int(s) for s in a.seeds.split(",")]
    runs = []
    for s in seeds:
        runs.append(run(s))
        r = runs[-1]
        print(r["seed"], round(r["cumulative"]), r["env_steps"], round(r["wall_s"]), "s", flush=True)
    out = {"source": "scripts/sb3_lunarlander_ns.py", "sb3": __import__("stable_baselines3").__version__,
           "torch": torch.__version__, "gymnasium": gym.__version__, "runs": runs}
    with open(a.out, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main()
