#!/usr/bin/env python3
"""One PPO update of Stable-Baselines3, recorded so that nsrl's update can be
checked against it (crates/nsrl-agents/tests/sb3_update.rs; issue 18: find
the difference between nsrl's PPO and SB3's, or show there is none).

    python scripts/gen_sb3_update_reference.py --out crates/nsrl-agents/tests/data/sb3/ppo_update.json

SB3's PPO with nsrl's `thesis` preset (1 env, n_steps 128, batch 32, 4
epochs, lr 1e-3, gamma 0.99, GAE 0.95, clip 0.2, no value clipping, ent 0,
vf 0.5, grad clip 0.5, Adam eps 1e-5, MlpPolicy: separate 64-64 tanh actor
and critic, orthogonal init) on CartPole-v1, seed 0, learns for one
rollout: the JSON holds the parameters before and after the update (torch's
layout: weight [out, in]), the rollout (observations, actions, rewards,
episode starts, values, log-probabilities, the value after the last step) and
SB3's advantages and returns, and the minibatch order SB3 drew (recorded by
wrapping numpy's permutation, which SB3's RolloutBuffer.get calls once per
epoch).
"""

import argparse
import json

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

NAMES = [
    ("actor.0", "mlp_extractor.policy_net.0"),
    ("actor.1", "mlp_extractor.policy_net.2"),
    ("actor.2", "action_net"),
    ("critic.0", "mlp_extractor.value_net.0"),
    ("critic.1", "mlp_extractor.value_net.2"),
    ("critic.2", "value_net"),
]


def params(policy):
    sd = policy.state_dict()
    out = {}
    for ours, theirs in NAMES:
        for kind in ("weight", "bias"):
            out[f"{ours}.{kind}"] = sd[f"{theirs}.{kind}"].detach().cpu().numpy().astype(np.float32).ravel().tolist()
    return out


class Capture(BaseCallback):
    """Copies the rollout buffer when the rollout ends (before training)."""

    def _on_step(self):
        return True

    def _on_rollout_end(self):
        b = self.model.rollout_buffer
        self.model.captured = {
            "obs": b.observations.reshape(-1).astype(np.float32).tolist(),
            "actions": b.actions.reshape(-1).astype(np.float32).tolist(),
            "rewards": b.rewards.reshape(-1).astype(np.float32).tolist(),
            "episode_starts": b.episode_starts.reshape(-1).astype(np.float32).tolist(),
            "values": b.values.reshape(-1).astype(np.float32).tolist(),
            "log_probs": b.log_probs.reshape(-1).astype(np.float32).tolist(),
            "advantages": b.advantages.reshape(-1).astype(np.float32).tolist(),
            "returns": b.returns.reshape(-1).astype(np.float32).tolist(),
            # After the loop, collect_rollouts' `values` is V(obs after the
            # last step) and `dones` whether that step ended an episode.
            "last_value": float(self.locals["values"].reshape(-1)[0]),
            "last_done": bool(self.locals["dones"][0]),
        }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    torch.set_num_threads(1)
    env = gym.make("CartPole-v1")
    model = PPO(
        "MlpPolicy", env, n_steps=128, batch_size=32, n_epochs=4, learning_rate=1e-3,
        gamma=0.99, gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, vf_coef=0.5,
        max_grad_norm=0.5, seed=0, device="cpu", verbose=0,
    )
    before = params(model.policy)
    orders = []
    perm = np.random.permutation

    def recording(n):
        p = perm(n)
        orders.append(p.tolist())
        return p

    np.random.permutation = recording
    model.learn(total_timesteps=128, callback=Capture())
    np.random.permutation = perm
    after = params(model.policy)
    out = {
        "source": "scripts/gen_sb3_update_reference.py",
        "sb3": __import__("stable_baselines3").__version__,
        "torch": torch.__version__,
        "before": before,
        "after": after,
        "rollout": model.captured,
        "orders": orders,
    }
    with open(a.out, "w") as f:
        json.dump(out, f)
    print(len(orders), "epochs;", len(model.captured["obs"]) // 4, "steps")


if __name__ == "__main__":
    main()
