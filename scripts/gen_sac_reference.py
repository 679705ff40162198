#!/usr/bin/env python3
"""Two gradient steps of Stable-Baselines3's SAC, recorded so that nsrl's SAC
update can be checked against them (crates/nsrl-agents/tests/sac_sb3.rs).

    python scripts/gen_sac_reference.py --out crates/nsrl-agents/tests/data/sac/sb3_sac_update.json \
        --discrete-out crates/nsrl-agents/tests/data/sac/discrete_torch_update.json

SB3 2.x's SAC with its defaults except a [32, 32] network (so that the JSON
stays small), lr 1e-3 (the RL-Zoo's Pendulum rate) and batch 64, on
Pendulum-v1 (seed 0). It collects 300 random transitions (learning_starts =
300: no training yet), then takes two gradient steps with `SAC.train`. The
batches are drawn from its replay buffer beforehand (every fifth transition
is marked terminal, so the target's (1 - done) term is exercised: Pendulum
never terminates) and handed to `train` by replacing `replay_buffer.sample`;
the reparameterisation noise is drawn beforehand too and handed to SB3 by
replacing `torch.distributions.Normal.rsample` with torch's own formula
(`loc + eps * scale`) on the recorded eps. Per step `train` draws two noise
tensors, first for the batch's observations (the actor loss and the
temperature loss), then for its next observations (the target).

The JSON holds the parameters before, after step 1 and after step 2 as
flat float32 lists in nsrl's layout (crates/nsrl-agents/src/sac/mod.rs):

* actor: latent_pi.0.weight, latent_pi.0.bias, latent_pi.2.weight,
  latent_pi.2.bias, then [mu.weight; log_std.weight] (rows stacked) and
  [mu.bias; log_std.bias];
* critic / target: qf0.0.weight, qf0.0.bias, qf0.2.*, qf0.4.*, then qf1;
* log_alpha (SB3's log_ent_coef).

Weights are torch's [out, in]. Floats are written as the shortest decimal
that reads back as the same float32.

With --discrete-out it also records two steps of discrete SAC
(Christodoulou 2019), for which SB3 has no implementation: a plain-torch
version of the update nsrl documents (crates/nsrl-agents/src/sac/update.rs:
SB3's order; V(s') = sum_a pi(a|s')(min_i Qbar_i(s', a) - alpha log pi(a|s'));
actor loss mean_s sum_a pi(a|s)(alpha log pi(a|s) - min_i Q_i(s, a)) with the
updated critics; temperature loss -mean(log alpha (sum_a pi log pi + H)),
H = 0.98 log|A|), written independently of nsrl's hand-derived gradients
(torch's autograd), on 300 random CartPole-v1 transitions, [16, 16] ReLU
networks with torch's default initialisation, lr 1e-3, batch 64.
"""

import argparse
import json

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import SAC

HIDDEN = [32, 32]
D_HIDDEN = [16, 16]
BATCH = 64
LR = 1e-3
STEPS = 2


def f32list(t):
    a = t.detach().cpu().numpy().astype(np.float32).ravel()
    return [float(np.format_float_positional(v, unique=True, trim="-")) for v in a]


def flat_actor(actor):
    sd = actor.state_dict()
    parts = []
    for l in range(0, 2 * len(HIDDEN), 2):
        parts += [sd[f"latent_pi.{l}.weight"], sd[f"latent_pi.{l}.bias"]]
    parts.append(torch.cat([sd["mu.weight"], sd["log_std.weight"]], dim=0))
    parts.append(torch.cat([sd["mu.bias"], sd["log_std.bias"]], dim=0))
    return sum((f32list(p) for p in parts), [])


def flat_critic(critic):
    sd = critic.state_dict()
    out = []
    for q in ("qf0", "qf1"):
        for l in range(0, 2 * len(HIDDEN) + 1, 2):
            out += f32list(sd[f"{q}.{l}.weight"]) + f32list(sd[f"{q}.{l}.bias"])
    return out


def snapshot(model):
    return {
        "actor": flat_actor(model.actor),
        "critic": flat_critic(model.critic),
        "target": flat_critic(model.critic_target),
        "log_alpha": f32list(model.log_ent_coef)[0],
    }


def mlp(sizes):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
        if i + 2 < len(sizes):
            layers.append(torch.nn.ReLU())
    return torch.nn.Sequential(*layers)


def flat(*nets):
    return sum((f32list(p) for n in nets for p in n.parameters()), [])


def discrete_reference(path):
    """Two discrete-SAC steps in plain torch (see the module docstring)."""
    import math

    torch.manual_seed(2)
    rng = np.random.default_rng(2)
    env = gym.make("CartPole-v1")
    obs, _ = env.reset(seed=2)
    trans = []
    for _ in range(300):
        a = int(rng.integers(2))
        nxt, r, term, trunc, _ = env.step(a)
        trans.append((obs, a, r, nxt, float(term)))
        obs = env.reset()[0] if (term or trunc) else nxt
    n_act, gamma, tau, lr = 2, 0.99, 0.005, 1e-3
    h = 0.98 * math.log(n_act)
    actor = mlp([4] + D_HIDDEN + [n_act])
    q1, q2 = mlp([4] + D_HIDDEN + [n_act]), mlp([4] + D_HIDDEN + [n_act])
    t1, t2 = mlp([4] + D_HIDDEN + [n_act]), mlp([4] + D_HIDDEN + [n_act])
    t1.load_state_dict(q1.state_dict())
    t2.load_state_dict(q2.state_dict())
    log_alpha = torch.zeros(1, requires_grad=True)
    a_opt = torch.optim.Adam(actor.parameters(), lr=lr)
    c_opt = torch.optim.Adam(list(q1.parameters()) + list(q2.parameters()), lr=lr)
    al_opt = torch.optim.Adam([log_alpha], lr=lr)

    def snap():
        return {
            "actor": flat(actor),
            "critic": flat(q1, q2),
            "target": flat(t1, t2),
            "log_alpha": f32list(log_alpha)[0],
        }

    rec = {
        "note": "generated by scripts/gen_sac_reference.py --discrete-out",
        "hidden_sizes": D_HIDDEN,
        "learning_rate": lr,
        "batch_size": BATCH,
        "target_entropy": h,
        "params": [snap()],
        "batches": [],
        "stats": [],
    }
    for _ in range(STEPS):
        idx = rng.integers(0, len(trans), BATCH)
        o = torch.tensor(np.array([trans[i][0] for i in idx]), dtype=torch.float32)
        a = torch.tensor([[trans[i][1]] for i in idx])
        r = torch.tensor([[trans[i][2]] for i in idx], dtype=torch.float32)
        o2 = torch.tensor(np.array([trans[i][3] for i in idx]), dtype=torch.float32)
        d = torch.tensor([[trans[i][4]] for i in idx], dtype=torch.float32)
        rec["batches"].append(
            {
                "obs": f32list(o),
                "actions": f32list(a.float()),
                "rewards": f32list(r),
                "next_obs": f32list(o2),
                "dones": f32list(d),
            }
        )
        alpha = log_alpha.detach().exp()
        logp = torch.log_softmax(actor(o), dim=1)
        p = logp.exp()
        ent_loss = -(log_alpha * ((p * logp).sum(1, keepdim=True) + h).detach()).mean()
        al_opt.zero_grad()
        ent_loss.backward()
        al_opt.step()
        with torch.no_grad():
            ln = torch.log_softmax(actor(o2), dim=1)
            v = (ln.exp() * (torch.min(t1(o2), t2(o2)) - alpha * ln)).sum(1, keepdim=True)
            y = r + (1 - d) * gamma * v
        c_loss = 0.5 * sum(torch.nn.functional.mse_loss(q(o).gather(1, a), y) for q in (q1, q2))
        c_opt.zero_grad()
        c_loss.backward()
        c_opt.step()
        qmin = torch.min(q1(o), q2(o)).detach()
        a_loss = (p * (alpha * logp - qmin)).sum(1).mean()
        a_opt.zero_grad()
        a_loss.backward()
        a_opt.step()
        with torch.no_grad():
            for t, q in ((t1, q1), (t2, q2)):
                for tp, qp in zip(t.parameters(), q.parameters()):
                    tp.mul_(1 - tau)
                    torch.add(tp, qp, alpha=tau, out=tp)
        rec["stats"].append(
            {
                "critic_loss": c_loss.item(),
                "actor_loss": a_loss.item(),
                "ent_coef": alpha.item(),
                "ent_coef_loss": ent_loss.item(),
            }
        )
        rec["params"].append(snap())
    with open(path, "w") as f:
        json.dump(rec, f, separators=(",", ":"))
    print(f"wrote {path}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--discrete-out")
    args = ap.parse_args()
    if args.discrete_out:
        discrete_reference(args.discrete_out)

    torch.manual_seed(0)
    env = gym.make("Pendulum-v1")
    model = SAC(
        "MlpPolicy",
        env,
        learning_rate=LR,
        batch_size=BATCH,
        learning_starts=300,
        policy_kwargs=dict(net_arch=HIDDEN),
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=300)
    assert model._n_updates == 0

    batches = []
    for _ in range(STEPS):
        s = model.replay_buffer.sample(BATCH)
        dones = s.dones.clone()
        dones[::5] = 1.0
        batches.append(s._replace(dones=dones))
    gen = torch.Generator().manual_seed(1)
    eps = [torch.randn(BATCH, 1, generator=gen) for _ in range(2 * STEPS)]

    queue_b = list(batches)
    queue_e = list(eps)
    model.replay_buffer.sample = lambda *a, **k: queue_b.pop(0)

    def rsample(self, sample_shape=torch.Size()):
        e = queue_e.pop(0)
        assert e.shape == self.loc.shape
        return self.loc + e * self.scale

    torch.distributions.Normal.rsample = rsample

    record = {
        "note": "generated by scripts/gen_sac_reference.py; see its docstring",
        "hidden_sizes": HIDDEN,
        "learning_rate": LR,
        "batch_size": BATCH,
        "tau": model.tau,
        "gamma": model.gamma,
        "target_entropy": model.target_entropy,
        "params": [snapshot(model)],
        "batches": [],
        "eps": [],
        "stats": [],
    }
    for k in range(STEPS):
        b = batches[k]
        record["batches"].append(
            {
                "obs": f32list(b.observations),
                "actions": f32list(b.actions),
                "rewards": f32list(b.rewards),
                "next_obs": f32list(b.next_observations),
                "dones": f32list(b.dones),
            }
        )
        record["eps"].append({"pi": f32list(eps[2 * k]), "next": f32list(eps[2 * k + 1])})
        model.train(gradient_steps=1, batch_size=BATCH)
        vals = model.logger.name_to_value
        record["stats"].append(
            {key.split("/")[1]: float(vals[key]) for key in vals if key.startswith("train/") and key != "train/n_updates"}
        )
        record["params"].append(snapshot(model))
    assert not queue_b and not queue_e

    with open(args.out, "w") as f:
        json.dump(record, f, separators=(",", ":"))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
