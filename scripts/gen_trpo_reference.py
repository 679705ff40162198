#!/usr/bin/env python3
"""One TRPO update of sb3-contrib, recorded so that nsrl's TRPO can be
checked against it (crates/nsrl-agents/tests/trpo_sb3.rs; issue 12: TRPO as
the baseline of Chapter 4).

    python scripts/gen_trpo_reference.py --updates 5 --cg-damping 0.001 \
        --out crates/nsrl-agents/tests/data/trpo/trpo_update.json

sb3-contrib's TRPO on CartPole-v1, seed 0 (--seed), 1 env, n_steps 128,
critic minibatch 32, damping --cg-damping (default 0.1, sb3-contrib's;
rl-baselines3-zoo's CartPole config uses 1e-3), everything else its
defaults (critic lr 1e-3, gamma 0.99, GAE 0.95, 15 CG steps, line search
0.8 x 10, 10 critic epochs, target KL 0.01, MlpPolicy: separate 64-64 tanh
actor and critic, orthogonal init), learns for --updates rollouts and
records the last update (the first update of a run always accepts the full
step; the fifth with damping 1e-3 backtracks three times). Rerunning the
command above gives the committed file byte for byte (torch 2.x, CPU, one
thread). The JSON holds:

* the parameters before and after the recorded update (nsrl's names,
  torch's layout: weight [out, in]), and the critic's Adam state before it
  (step count, first and second moments);
* the rollout (observations, actions, rewards, episode starts, values,
  log-probabilities, the value after the last step) and its advantages and
  returns;
* every numpy permutation drawn (the first is the policy batch's order, one
  per critic epoch follows; recorded by wrapping np.random.permutation,
  which RolloutBuffer.get calls once per pass);
* conjugate gradient's right-hand side (the surrogate's gradient), its random
  start x0 = 1e-4 * randn (recorded by wrapping torch.randn_like during the
  solver), (F + damping I) x0 (its first Hessian-vector product), and its
  result, the search direction s;
* s^T (F + damping I) s (from the last Hessian-vector product, the one with
  retain_graph=False), the step size sqrt(2 target_kl / s^T F s), the number
  of line-search trials (policy.get_distribution calls in train minus the two
  before the search), and what train() logged.

Float vectors are stored as base64 of little-endian float32 (exact, and
small: the file is about 260 kB).
"""

import argparse
import base64
import json

import gymnasium as gym
import numpy as np
import sb3_contrib
import sb3_contrib.trpo.trpo as trpo_mod
import torch
from sb3_contrib import TRPO
from stable_baselines3.common.callbacks import BaseCallback

NAMES = [
    ("actor.0", "mlp_extractor.policy_net.0"),
    ("actor.1", "mlp_extractor.policy_net.2"),
    ("actor.2", "action_net"),
    ("critic.0", "mlp_extractor.value_net.0"),
    ("critic.1", "mlp_extractor.value_net.2"),
    ("critic.2", "value_net"),
]
OURS = {f"{t}.{k}": f"{o}.{k}" for o, t in NAMES for k in ("weight", "bias")}


def f32(x):
    a = np.ascontiguousarray(np.asarray(x, dtype="<f4").ravel())
    return base64.b64encode(a.tobytes()).decode("ascii")


def params(policy):
    sd = policy.state_dict()
    return {ours: f32(sd[theirs].detach().cpu().numpy()) for theirs, ours in OURS.items()}


def critic_adam(policy):
    """The Adam state of the critic's tensors (the actor's have none: TRPO
    drops their gradients before every optimizer step)."""
    opt, named = policy.optimizer, dict(policy.named_parameters())
    out = {"step": 0, "m": {}, "v": {}}
    for theirs, ours in OURS.items():
        if "value" not in theirs:
            continue
        st = opt.state.get(named[theirs], {})
        if not st:
            continue
        out["step"] = int(st["step"])
        out["m"][ours] = f32(st["exp_avg"].numpy())
        out["v"][ours] = f32(st["exp_avg_sq"].numpy())
    return out


def actor_named(policy, flat):
    """Splits a flat actor vector (sb3-contrib's order: named_parameters
    without 'value') into nsrl's named tensors."""
    out, i = {}, 0
    for name, p in policy.named_parameters():
        if "value" in name:
            continue
        n = p.numel()
        out[OURS[name]] = f32(flat[i : i + n].detach().cpu().numpy())
        i += n
    assert i == flat.numel()
    return out


class Capture(BaseCallback):
    """Copies the rollout buffer when the rollout ends (before training)."""

    def _on_step(self):
        return True

    def _on_rollout_end(self):
        b = self.model.rollout_buffer
        self.model.captured = {
            "obs": f32(b.observations),
            "actions": f32(b.actions),
            "rewards": f32(b.rewards),
            "episode_starts": f32(b.episode_starts),
            "values": f32(b.values),
            "log_probs": f32(b.log_probs),
            "advantages": f32(b.advantages),
            "returns": f32(b.returns),
            "last_value": float(self.locals["values"].reshape(-1)[0]),
            "last_done": bool(self.locals["dones"][0]),
        }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--cg-damping", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--updates", type=int, default=1,
                    help="learn for this many rollouts and record the last update")
    a = ap.parse_args()
    torch.set_num_threads(1)
    env = gym.make("CartPole-v1")
    model = TRPO(
        "MlpPolicy", env, n_steps=128, batch_size=32, cg_damping=a.cg_damping,
        seed=a.seed, device="cpu", verbose=0,
    )
    rec = {"trials": []}

    perm = np.random.permutation

    def recording_perm(n):
        p = perm(n)
        rec["orders"].append(p.tolist())
        return p

    solver = trpo_mod.conjugate_gradient_solver

    def recording_solver(fn, b, max_iter=10, residual_tol=1e-10):
        randn_like = torch.randn_like

        def recording_randn_like(t):
            r = randn_like(t)
            rec["x0"] = (1e-4 * r).detach().clone()
            return r

        torch.randn_like = recording_randn_like
        try:
            x = solver(fn, b, max_iter=max_iter, residual_tol=residual_tol)
        finally:
            torch.randn_like = randn_like
        rec["b"], rec["s"], rec["cg_max_iter"] = b.detach().clone(), x.detach().clone(), max_iter
        return x

    hvp = model.hessian_vector_product

    def recording_hvp(params_, grad_kl, vector, retain_graph=True):
        out = hvp(params_, grad_kl, vector, retain_graph=retain_graph)
        if "hvp_x0" not in rec:
            # The first product is conjugate gradient's with its start x0.
            rec["hvp_x0"] = out.detach().clone()
        if not retain_graph:
            rec["shs"] = float(torch.dot(vector.detach(), out.detach()))
        return out

    get_dist = model.policy.get_distribution

    def counting_get_distribution(obs):
        rec["dist_calls"] += 1
        return get_dist(obs)

    train = model.train

    def recording_train():
        # Only the last update's draws and numbers are kept.
        rec.pop("hvp_x0", None)
        rec.update(orders=[], dist_calls=0, before=params(model.policy),
                   adam=critic_adam(model.policy))
        model.policy.get_distribution = counting_get_distribution
        try:
            train()
        finally:
            model.policy.get_distribution = get_dist
        rec["logged"] = {k: float(v) for k, v in model.logger.name_to_value.items()}
        rec["trials"].append(rec["dist_calls"] - 2)

    np.random.permutation = recording_perm
    trpo_mod.conjugate_gradient_solver = recording_solver
    model.hessian_vector_product = recording_hvp
    model.train = recording_train
    try:
        model.learn(total_timesteps=128 * a.updates, callback=Capture())
    finally:
        np.random.permutation = perm
        trpo_mod.conjugate_gradient_solver = solver
    after = params(model.policy)
    max_step = float(np.sqrt(2 * model.target_kl / rec["shs"]))
    out = {
        "source": "scripts/gen_trpo_reference.py",
        "sb3_contrib": sb3_contrib.__version__,
        "torch": torch.__version__,
        "config": {
            "n_steps": 128, "batch_size": 32, "learning_rate": 1e-3, "gamma": 0.99,
            "gae_lambda": 0.95, "cg_max_steps": model.cg_max_steps, "cg_damping": model.cg_damping,
            "line_search_shrinking_factor": model.line_search_shrinking_factor,
            "line_search_max_iter": model.line_search_max_iter,
            "n_critic_updates": model.n_critic_updates, "target_kl": model.target_kl,
        },
        "seed": a.seed,
        "updates": a.updates,
        "before": rec["before"],
        "critic_adam_before": rec["adam"],
        "after": after,
        "rollout": model.captured,
        "orders": rec["orders"],
        "cg": {
            "rhs": actor_named(model.policy, rec["b"]),
            "x0": actor_named(model.policy, rec["x0"]),
            "hvp_x0": actor_named(model.policy, rec["hvp_x0"]),
            "direction": actor_named(model.policy, rec["s"]),
        },
        "shs": rec["shs"],
        "max_step": max_step,
        "line_search_steps": rec["dist_calls"] - 2,
        "logged": rec["logged"],
    }
    with open(a.out, "w") as f:
        json.dump(out, f)
    print(
        len(rec["orders"]), "permutations; line-search trials per update", rec["trials"],
        "trials; max step", max_step, "; logged", rec["logged"],
    )


if __name__ == "__main__":
    main()
