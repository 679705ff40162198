#!/usr/bin/env python3
"""Stable-Baselines3's PPO on cartpole-ns with nsrl's `thesis` PPO preset,
the reference for nsrl's PPO (issue 18, "a baseline as strong as SB3's").

    python scripts/sb3_cartpole_ns.py --seeds 0-7 --out scripts/data/sb3_cartpole_ns.json

(The committed file holds seeds 0-10: 0-7 from that command, 8, 9 and 10
each from `--seeds N --out` of its own, their `runs` appended.)

cartpole-ns is Gymnasium's CartPole-v1 whose (gravity, masspole, force_mag)
are (9.8, 0.1, 10) for episodes 0-499, (20, 10, 10) for 500-999 and
(9.8, 0.1, 30) for 1000-1499 (thesis Table 3.1; nsrl-envs' `cartpole-ns`),
set at each reset, with the derived total_mass and polemass_length
recomputed. PPO: 1 env, n_steps 128, batch 32, 4 epochs, lr 1e-3 constant,
gamma 0.99, GAE 0.95, clip 0.2, no value clipping, ent 0, vf 0.5, grad
clip 0.5, MlpPolicy (separate 64-64 tanh actor and critic, orthogonal
init) - the values of nsrl's PpoConfig::thesis(). A run stops after 1500
episodes; the JSON holds each seed's 1500 episode returns, their sum
(cumulative reward) and the wall time. Needs stable-baselines3 2.x, torch,
gymnasium 1.x. One torch thread per process (as nsrl runs one learner per
core).
"""

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

STAGES = [(9.8, 0.1, 10.0), (20.0, 10.0, 10.0), (9.8, 0.1, 30.0)]
CHANGES = [500, 1000]
EPISODES = 1500


class CartPoleNS(gym.Wrapper):
    """Sets the stage's hidden parameters at each reset (episode count)."""

    def __init__(self, env):
        super().__init__(env)
        self.episodes = 0

    def reset(self, **kw):
        k = sum(self.episodes >= c for c in CHANGES)
        g, mp, f = STAGES[k]
        u = self.env.unwrapped
        u.gravity, u.masspole, u.force_mag = g, mp, f
        u.total_mass = u.masspole + u.masscart
        u.polemass_length = u.masspole * u.length
        self.episodes += 1
        return self.env.reset(**kw)


class Returns(BaseCallback):
    """Collects finished episodes' returns; stops after EPISODES."""

    def __init__(self):
        super().__init__()
        self.returns = []
        self.ret = 0.0

    def _on_step(self):
        self.ret += float(self.locals["rewards"][0])
        if self.locals["dones"][0]:
            self.returns.append(self.ret)
            self.ret = 0.0
        return len(self.returns) < EPISODES


def run(seed):
    torch.set_num_threads(1)
    env = CartPoleNS(gym.make("CartPole-v1"))
    model = PPO(
        "MlpPolicy", env, n_steps=128, batch_size=32, n_epochs=4, learning_rate=1e-3,
        gamma=0.99, gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, vf_coef=0.5,
        max_grad_norm=0.5, seed=seed, device="cpu", verbose=0,
    )
    cb = Returns()
    t = time.time()
    model.learn(total_timesteps=10**8, callback=cb)
    return {"seed": seed, "returns": cb.returns, "cumulative": float(np.sum(cb.returns)),
            "wall_s": time.time() - t}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-7", help="a range a-b or a comma list")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    if "-" in a.seeds:
        lo, hi = map(int, a.seeds.split("-"))
        seeds = list(range(lo, hi + 1))
    else:
        seeds = [int(s) for s in a.seeds.split(",")]
    runs = [run(s) for s in seeds]
    out = {"source": "scripts/sb3_cartpole_ns.py", "sb3": __import__("stable_baselines3").__version__,
           "torch": torch.__version__, "gymnasium": gym.__version__, "runs": runs}
    with open(a.out, "w") as f:
        json.dump(out, f)
    for r in runs:
        print(r["seed"], round(r["cumulative"]), round(r["wall_s"]), "s")


if __name__ == "__main__":
    main()
