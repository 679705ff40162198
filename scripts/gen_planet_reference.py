"""Reference vectors for nsrl's PlaNet world model (crates/nsrl-agents/src/planet).

A PyTorch transcription of Kaixhin/PlaNet's models and loss (encoder,
TransitionModel with a GRUCell, ObservationModel, RewardModel; the loss of
main.py with free nats per step and a reward-loss scale) at small widths,
with nsrl's variable names. For each case it writes the float32 weights,
a batch (observations as 5-bit integers, dequantised as q/32 - 0.5 + 1/64),
the posterior noise, and, computed in float64 from those float32 values,
the three loss parts and the gradient of the total loss for every weight.

Usage: python scripts/gen_planet_reference.py
       (writes crates/nsrl-agents/tests/data/planet/reference.json)
       python scripts/gen_planet_reference.py --bench [--config planet|quick]
           [--size 64|32] [--iters N]
       (times one world-model update and one CEM plan on one thread and
       prints JSON; `nsrl bench planet` runs this)
"""
import json
import os
import statistics
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


class Encoder(nn.Module):
    def __init__(self, c, size, depth):
        super().__init__()
        mult = [1, 2, 4, 8] if size == 64 else [2, 4, 8]
        ch = c
        for i, m in enumerate(mult):
            setattr(self, f"conv{i + 1}", nn.Conv2d(ch, m * depth, 4, stride=2))
            ch = m * depth
        self.n = len(mult)

    def forward(self, x):
        for i in range(self.n):
            x = F.relu(getattr(self, f"conv{i + 1}")(x))
        return x.flatten(1)


class Decoder(nn.Module):
    def __init__(self, latent, c, size, depth):
        super().__init__()
        self.embed = 32 * depth
        self.fc = nn.Linear(latent, self.embed)
        if size == 64:
            chans, ks = [self.embed, 4 * depth, 2 * depth, depth, c], [5, 5, 6, 6]
        else:
            chans, ks = [self.embed, 2 * depth, depth, c], [5, 6, 6]
        for i, k in enumerate(ks):
            setattr(self, f"deconv{i + 1}", nn.ConvTranspose2d(chans[i], chans[i + 1], k, stride=2))
        self.n = len(ks)

    def forward(self, z):
        h = self.fc(z).view(-1, self.embed, 1, 1)
        for i in range(self.n):
            h = getattr(self, f"deconv{i + 1}")(h)
            if i < self.n - 1:
                h = F.relu(h)
        return h


class Transition(nn.Module):
    def __init__(self, belief, state, hidden, action, embedding, min_std):
        super().__init__()
        self.min_std = min_std
        self.fc_embed_state_action = nn.Linear(state + action, belief)
        self.rnn = nn.GRUCell(belief, belief)
        self.fc_embed_belief_prior = nn.Linear(belief, hidden)
        self.fc_state_prior = nn.Linear(hidden, 2 * state)
        self.fc_embed_belief_posterior = nn.Linear(belief + embedding, hidden)
        self.fc_state_posterior = nn.Linear(hidden, 2 * state)

    def gauss(self, out):
        m, s = torch.chunk(out, 2, dim=1)
        return m, F.softplus(s) + self.min_std

    def forward(self, s, h, actions, embeds, noise):
        out = {k: [] for k in ["h", "s", "qm", "qs", "pm", "ps"]}
        for t in range(actions.shape[0]):
            x = F.relu(self.fc_embed_state_action(torch.cat([s, actions[t]], 1)))
            h = self.rnn(x, h)
            pm, ps = self.gauss(self.fc_state_prior(F.relu(self.fc_embed_belief_prior(h))))
            qm, qs = self.gauss(
                self.fc_state_posterior(F.relu(self.fc_embed_belief_posterior(torch.cat([h, embeds[t]], 1))))
            )
            s = qm + qs * noise[t]
            for k, v in zip(out, [h, s, qm, qs, pm, ps]):
                out[k].append(v)
        return {k: torch.stack(v) for k, v in out.items()}


class Reward(nn.Module):
    def __init__(self, latent, layers, units):
        super().__init__()
        w = latent
        for i in range(layers):
            setattr(self, f"fc{i + 1}", nn.Linear(w, units))
            w = units
        setattr(self, f"fc{layers + 1}", nn.Linear(w, 1))
        self.n = layers + 1

    def forward(self, x):
        for i in range(self.n):
            x = getattr(self, f"fc{i + 1}")(x)
            if i < self.n - 1:
                x = F.relu(x)
        return x.squeeze(1)


class World(nn.Module):
    def __init__(self, cfg, c, size, action):
        super().__init__()
        self.cfg = cfg
        self.encoder = Encoder(c, size, cfg["cnn_depth"])
        emb = 32 * cfg["cnn_depth"]  # depth·8 channels × 2 × 2 at 64 and at 32
        self.transition = Transition(
            cfg["belief_size"], cfg["state_size"], cfg["hidden_size"], action, emb, cfg["min_std"]
        )
        latent = cfg["belief_size"] + cfg["state_size"]
        self.observation = Decoder(latent, c, size, cfg["cnn_depth"])
        self.reward = Reward(latent, cfg["reward_layers"], cfg["reward_units"])

    def parts(self, obs, actions, rewards, noise, free_nats):
        L, B = obs.shape[:2]
        T = L - 1
        target = obs[1:].reshape(T * B, *obs.shape[2:])
        emb = self.encoder(target).view(T, B, -1)
        z = torch.zeros(B, self.cfg["state_size"], dtype=obs.dtype)
        h = torch.zeros(B, self.cfg["belief_size"], dtype=obs.dtype)
        o = self.transition(z, h, actions, emb, noise)
        lat = torch.cat([o["h"].reshape(T * B, -1), o["s"].reshape(T * B, -1)], 1)
        obs_loss = ((self.observation(lat) - target) ** 2).flatten(1).sum(1).mean()
        rew_loss = ((self.reward(lat) - rewards.reshape(-1)) ** 2).mean()
        kl = (
            torch.log(o["ps"] / o["qs"])
            + (o["qs"] ** 2 + (o["qm"] - o["pm"]) ** 2) / (2 * o["ps"] ** 2)
            - 0.5
        ).sum(2)
        return obs_loss, rew_loss, kl


def case(name, seed, size, batch, length, action, cfg):
    torch.manual_seed(seed)
    model = World(cfg, 3, size, action)
    weights = {k: v.detach().clone() for k, v in model.state_dict().items()}
    q = torch.randint(0, 32, (length, batch, 3, size, size))
    obs = q.float() / 32 - 0.5 + 1 / 64
    actions = torch.rand(length - 1, batch, action) * 2 - 1
    rewards = torch.randn(length - 1, batch)
    noise = torch.randn(length - 1, batch, cfg["state_size"])
    # Free nats between the per-step KLs, so the max clamps some steps and not others.
    with torch.no_grad():
        _, _, kl0 = model.double().parts(obs.double(), actions.double(), rewards.double(), noise.double(), 0.0)
    free_nats = float(kl0.flatten().sort().values[kl0.numel() // 2 - 1:kl0.numel() // 2 + 1].mean())
    cfg = dict(cfg, free_nats=free_nats)
    model.zero_grad()
    o, r, kl = model.parts(obs.double(), actions.double(), rewards.double(), noise.double(), free_nats)
    kl_loss = torch.clamp(kl, min=free_nats).mean()
    total = o + cfg["reward_scale"] * r + cfg["kl_scale"] * kl_loss
    total.backward()
    grads = {k: p.grad.detach().clone() for k, p in model.named_parameters()}
    # float32 values with 9 significant digits (exact); float64 results with 12.
    flt = lambda t: [float(f"{x:.9g}") for x in t.flatten().tolist()]
    f64 = lambda t: [float(f"{x:.12g}") for x in t.flatten().tolist()]
    return {
        "name": name,
        "size": size,
        "batch": batch,
        "length": length,
        "action_dim": action,
        "config": cfg,
        "observations_q": [int(x) for x in q.flatten().tolist()],
        "actions": flt(actions),
        "rewards": flt(rewards),
        "noise": flt(noise),
        "weights": {k: {"shape": list(v.shape), "values": flt(v)} for k, v in weights.items()},
        "observation_loss": float(o.detach()),
        "reward_loss": float(r.detach()),
        "kl_loss": float(kl_loss.detach()),
        "clamped_steps": int((kl < free_nats).sum()),
        "steps": int(kl.numel()),
        "grads": {k: f64(v) for k, v in grads.items()},
    }


def main():
    cfg = dict(
        belief_size=8, state_size=4, hidden_size=8, min_std=0.1, cnn_depth=2,
        reward_layers=2, reward_units=8, kl_scale=1.0, reward_scale=10.0,
    )
    cases = [
        case("planet64", 0, 64, 2, 3, 2, cfg),
        case("planet32", 1, 32, 2, 4, 1, dict(cfg, belief_size=6, state_size=3, kl_scale=0.5)),
    ]
    out = os.path.join(os.path.dirname(__file__), "..", "crates", "nsrl-agents", "tests", "data", "planet")
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "reference.json"), "w") as f:
        json.dump({"torch": torch.__version__, "cases": cases}, f, separators=(",", ":"))
    for c in cases:
        print(c["name"], c["observation_loss"], c["reward_loss"], c["kl_loss"], c["clamped_steps"], "/", c["steps"])


# The presets of nsrl's PlanetConfig (crates/nsrl-agents/src/planet/config.rs).
PRESETS = {
    "planet": dict(belief_size=200, state_size=30, hidden_size=200, min_std=0.1, cnn_depth=32,
                   reward_layers=3, reward_units=300, kl_scale=1.0, reward_scale=10.0, free_nats=3.0,
                   batch=50, chunk=50, horizon=12, iters=10, candidates=1000, top=100),
    "quick": dict(belief_size=64, state_size=16, hidden_size=64, min_std=0.1, cnn_depth=8,
                  reward_layers=2, reward_units=100, kl_scale=1.0, reward_scale=10.0, free_nats=3.0,
                  batch=16, chunk=32, horizon=12, iters=5, candidates=200, top=20),
}


def arg(name, default):
    return sys.argv[sys.argv.index(name) + 1] if name in sys.argv else default


def bench():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    cfg = PRESETS[arg("--config", "planet")]
    size, iters = int(arg("--size", "64")), int(arg("--iters", "3"))
    action = 1
    model = World(cfg, 3, size, action)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3, eps=1e-4)
    B, L = cfg["batch"], cfg["chunk"]
    obs = torch.rand(L, B, 3, size, size) - 0.5
    actions = torch.rand(L - 1, B, action) * 2 - 1
    rewards = torch.randn(L - 1, B)

    def update():
        noise = torch.randn(L - 1, B, cfg["state_size"])
        o, r, kl = model.parts(obs, actions, rewards, noise, cfg["free_nats"])
        loss = o + cfg["reward_scale"] * r + cfg["kl_scale"] * torch.clamp(kl, min=cfg["free_nats"]).mean()
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(model.parameters(), 1000.0)
        opt.step()

    tr = model.transition
    J, H, K = cfg["candidates"], cfg["horizon"], cfg["top"]

    @torch.no_grad()
    def plan():
        # Kaixhin/PlaNet's MPCPlanner for one state, plus the filter step before it.
        h = torch.zeros(1, cfg["belief_size"])
        s = torch.zeros(1, cfg["state_size"])
        e = model.encoder(torch.rand(1, 3, size, size) - 0.5)
        h = tr.rnn(F.relu(tr.fc_embed_state_action(torch.cat([s, torch.zeros(1, action)], 1))), h)
        qm, qs = tr.gauss(tr.fc_state_posterior(F.relu(tr.fc_embed_belief_posterior(torch.cat([h, e], 1)))))
        s = qm + qs * torch.randn_like(qm)
        mean, std = torch.zeros(H, 1, action), torch.ones(H, 1, action)
        for _ in range(cfg["iters"]):
            acts = (mean + std * torch.randn(H, J, action)).clamp(-1, 1)
            hb, sb = h.expand(J, -1), s.expand(J, -1)
            ret = torch.zeros(J)
            for t in range(H):
                x = F.relu(tr.fc_embed_state_action(torch.cat([sb, acts[t]], 1)))
                hb = tr.rnn(x, hb)
                pm, ps = tr.gauss(tr.fc_state_prior(F.relu(tr.fc_embed_belief_prior(hb))))
                sb = pm + ps * torch.randn_like(pm)
                ret += model.reward(torch.cat([hb, sb], 1))
            top = ret.topk(K, largest=True, sorted=False).indices
            best = acts[:, top]
            mean, std = best.mean(1, keepdim=True), best.std(1, unbiased=False, keepdim=True)
        return mean[0, 0]

    out = {"torch": torch.__version__, "threads": torch.get_num_threads()}
    for key, f in [("update_ms", update), ("plan_ms", plan)]:
        f()
        times = []
        for _ in range(iters):
            t0 = time.perf_counter()
            f()
            times.append((time.perf_counter() - t0) * 1e3)
        out[key] = round(statistics.median(times), 2)
    out["params"] = sum(p.numel() for p in model.parameters())
    print(json.dumps(out))


if __name__ == "__main__":
    if "--bench" in sys.argv:
        bench()
    else:
        main()
