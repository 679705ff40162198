#!/usr/bin/env python3
"""Reference vectors for nsrl's DNN2GP on categorical policies.

Writes crates/nsrl-agents/tests/data/dnn2gp/reference.json: for an MLP policy
and a conv-encoder policy (laid out exactly as nsrl's actor nets: the flat
parameter vector is the Rust layout order, see `layout`), the float32 inputs
(params, prev_params, obs) and PyTorch-autograd references computed in float64
from those float32 values: logits, probs, the per-sample Jacobians J_i of the
logits (D x P), the diagonal GGN posterior precision
post_prec = delta + sum_i diag(J_i^T Lambda_i J_i) with Lambda_i = diag(p_i) -
p_i p_i^T, the per-class kernel variances var[i][d] = G_i[d] Sigma G_i[d]^T
(G_i = Lambda_i J_i, Sigma = diag(1/post_prec)), the noise p_d (1 - p_d), the
per-class B x B kernels K_d, and the functional regulariser
R = 1/2 sum_d (p_d - m_prev_d)^T (K_prev_d + eps I)^-1 (p_d - m_prev_d) with its
gradient with respect to params (m_prev, K_prev taken at prev_params as
constants). References carry 10 significant digits, inputs 9 (float32 values
round-trip exactly).

With --bench it instead times the DNN2GP pass per update (per-sample
Jacobians by vmap(jacrev), Lambda, the diagonal posterior precision, G, the
per-class variances and kernels) in PyTorch on one thread for a CartPole MLP
policy and a ViZDoom conv policy, in float32 and float64, and prints one JSON
object (median wall-clock ms per pass).

Usage:  python3 scripts/gen_dnn2gp_reference.py                 # write the data
        python3 scripts/gen_dnn2gp_reference.py --bench         # time PyTorch
        python3 scripts/gen_dnn2gp_reference.py --bench --iters 3
"""

import json
import math
import os
import statistics
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F
from torch.func import jacrev, vmap

OUT = os.path.join(
    os.path.dirname(os.path.abspath(__file__)),
    "..", "crates", "nsrl-agents", "tests", "data", "dnn2gp", "reference.json",
)

CONV_MAPS = 16
CONV_LAYERS = 4
DELTA = 0.5
EPS = 1e-6


def flat(t, digits=10):
    """Values as a flat list, rounded to `digits` significant digits (float32
    inputs need 9 to round-trip exactly)."""
    return [float(f"{v:.{digits}g}") for v in torch.as_tensor(t).detach().reshape(-1).tolist()]


def nested(t, digits=10):
    """Values as nested lists (the tensor's shape), `digits` significant digits."""
    t = torch.as_tensor(t).detach()
    return np.array(flat(t, digits), dtype=np.float64).reshape(tuple(t.shape)).tolist()


def conv_out(n):
    # kernel 3, stride 2, padding 1
    return (n + 2 - 3) // 2 + 1


def layout(obs_dim, image, feat, hidden, n_actions):
    """[(name, shape, kind)] in the Rust flat order. kind: 'bias', 'conv', 'linear'."""
    entries = []
    mlp_in = obs_dim
    if image is not None:
        h, w, c = image
        cin = c
        for k in range(CONV_LAYERS):
            entries.append((f"conv{k + 1}.bias", (CONV_MAPS,), "bias"))
            entries.append((f"conv{k + 1}.weight", (CONV_MAPS, cin, 3, 3), "conv"))
            cin = CONV_MAPS
            h, w = conv_out(h), conv_out(w)
        entries.append(("head.bias", (feat,), "bias"))
        entries.append(("head.weight", (feat, CONV_MAPS * h * w), "linear"))
        mlp_in = feat
    widths = [mlp_in] + list(hidden) + [n_actions]
    for k in range(len(widths) - 1):
        entries.append((f"actor.{k}.weight", (widths[k + 1], widths[k]), "linear"))
        entries.append((f"actor.{k}.bias", (widths[k + 1],), "bias"))
    return entries


def n_params(entries):
    return sum(math.prod(s) for _, s, _ in entries)


def unflatten(w, entries):
    out, o = {}, 0
    for name, shape, _ in entries:
        n = math.prod(shape)
        out[name] = w[o:o + n].reshape(shape)
        o += n
    return out


def make_forward(obs_dim, image, feat, hidden, n_actions, act=torch.tanh):
    """f(w_flat, x) -> logits [D] for one observation x [obs_dim]."""
    entries = layout(obs_dim, image, feat, hidden, n_actions)
    n_layers = len(hidden) + 1

    def f(w, x):
        p = unflatten(w, entries)
        h = x
        if image is not None:
            hh, ww, c = image
            z = h.reshape(hh, ww, c).permute(2, 0, 1).unsqueeze(0)  # (1, C, H, W)
            for k in range(CONV_LAYERS):
                z = F.relu(F.conv2d(z, p[f"conv{k + 1}.weight"], p[f"conv{k + 1}.bias"],
                                    stride=2, padding=1))
            h = act(p["head.weight"] @ z.flatten() + p["head.bias"])
        for k in range(n_layers):
            h = p[f"actor.{k}.weight"] @ h + p[f"actor.{k}.bias"]
            if k < n_layers - 1:
                h = act(h)
        return h

    return f, entries


def init_params(rng, entries, gains):
    """Weights N(0, (gain/sqrt(fan_in))^2), biases N(0, 0.1^2), as float32."""
    parts = []
    for name, shape, kind in entries:
        if kind == "bias":
            parts.append(rng.normal(0.0, 0.1, size=shape))
        else:
            fan_in = math.prod(shape[1:])
            gain = gains["conv"] if kind == "conv" else (
                gains["head"] if name.startswith("head") else gains["actor"])
            parts.append(rng.normal(0.0, gain / math.sqrt(fan_in), size=shape))
    return np.concatenate([p.reshape(-1) for p in parts]).astype(np.float32)


def dnn2gp(f, w, X, delta):
    """Probs, J, Lambda, post_prec, G, var, kernel at parameters w for obs X."""
    logits = vmap(f, in_dims=(None, 0))(w, X)                       # [B, D]
    probs = torch.softmax(logits, dim=-1)
    J = vmap(jacrev(f, argnums=0), in_dims=(None, 0))(w, X)         # [B, D, P]
    lam = torch.diag_embed(probs) - probs.unsqueeze(-1) * probs.unsqueeze(-2)
    G = torch.einsum("bde,bep->bdp", lam, J)                        # Lambda J
    post_prec = delta + torch.einsum("bdp,bdp->p", J, G)            # diag(J^T Lambda J)
    sigma = 1.0 / post_prec
    var = torch.einsum("bdp,p,bdp->bd", G, sigma, G)
    kernel = torch.einsum("idp,p,jdp->dij", G, sigma, G)            # [D, B, B]
    return logits, probs, J, post_prec, G, var, kernel


def make_case(rng, name, obs_dim, image, feat, hidden, n_actions, batch, gains):
    f, entries = make_forward(obs_dim, image, feat, hidden, n_actions)
    P = n_params(entries)
    params = init_params(rng, entries, gains)
    prev = (params + rng.normal(0.0, 0.05, size=P)).astype(np.float32)
    if image is None:
        obs = rng.normal(0.0, 1.0, size=(batch, obs_dim)).astype(np.float32)
    else:
        obs = rng.uniform(0.0, 1.0, size=(batch, obs_dim)).astype(np.float32)

    w = torch.tensor(params, dtype=torch.float64)
    wp = torch.tensor(prev, dtype=torch.float64)
    X = torch.tensor(obs, dtype=torch.float64)

    logits, probs, J, post_prec, G, var, kernel = dnn2gp(f, w, X, DELTA)
    noise = probs * (1.0 - probs)

    # Self-checks: Jacobian against central differences; K_d diagonal = var.
    chk = np.random.default_rng(7)
    for _ in range(12):
        i, d, k = int(chk.integers(batch)), int(chk.integers(n_actions)), int(chk.integers(P))
        h = 1e-6
        e = torch.zeros(P, dtype=torch.float64)
        e[k] = h
        fd = (f(w + e, X[i])[d] - f(w - e, X[i])[d]) / (2 * h)
        assert abs(fd - J[i, d, k]) <= 1e-6 * (1 + abs(J[i, d, k])), (name, i, d, k, fd, J[i, d, k])
    assert torch.allclose(torch.diagonal(kernel, dim1=1, dim2=2), var.T, rtol=1e-12, atol=1e-15)
    assert torch.allclose(torch.softmax(logits, -1).sum(-1), torch.ones(batch, dtype=torch.float64))

    # Functional regulariser against the previous parameters' GP.
    _, m_prev, _, _, _, _, k_prev = dnn2gp(f, wp, X, DELTA)
    m_prev, k_prev = m_prev.detach(), k_prev.detach()
    wr = w.clone().requires_grad_(True)
    p_now = torch.softmax(vmap(f, in_dims=(None, 0))(wr, X), dim=-1)  # [B, D]
    eye = torch.eye(batch, dtype=torch.float64)
    reg = 0.0
    for d in range(n_actions):
        r = p_now[:, d] - m_prev[:, d]
        reg = reg + 0.5 * r @ torch.linalg.solve(k_prev[d] + EPS * eye, r)
    reg.backward()

    return {
        "name": name,
        "obs_dim": obs_dim,
        "image": None if image is None else list(image),
        "encoder_features": 0 if image is None else feat,
        "hidden": list(hidden),
        "activation": "tanh",
        "n_actions": n_actions,
        "n_params": P,
        "batch": batch,
        "delta": DELTA,
        "eps": EPS,
        "obs": nested(torch.tensor(obs), 9),
        "params": flat(torch.tensor(params), 9),
        "prev_params": flat(torch.tensor(prev), 9),
        "logits": nested(logits),
        "probs": nested(probs),
        "jacobian": nested(J),
        "post_prec": flat(post_prec),
        "var": nested(var),
        "noise": nested(noise),
        "kernel": nested(kernel),
        "reg": {"value": float(f"{reg.item():.10g}"), "grad": flat(wr.grad)},
    }


def generate():
    rng = np.random.default_rng(20260522)
    cases = [
        make_case(rng, "mlp", 4, None, 0, [8, 8], 3, 6,
                  {"actor": 1.2, "conv": 1.0, "head": 1.0}),
        make_case(rng, "conv", 9 * 11 * 2, (9, 11, 2), 8, [8], 2, 3,
                  {"actor": 2.5, "conv": 1.6, "head": 2.0}),
    ]
    for c in cases:
        p = np.array(c["probs"])
        print(f"{c['name']}: P={c['n_params']} probs in [{p.min():.3f}, {p.max():.3f}] "
              f"reg={c['reg']['value']:.4g}")
    doc = {
        "generator": "scripts/gen_dnn2gp_reference.py",
        "torch": torch.__version__,
        "numpy": np.__version__,
        "python": sys.version.split()[0],
        "note": "inputs are float32 values; references computed by PyTorch autograd in float64; "
                "flat parameter order is nsrl's actor layout order",
        "cases": cases,
    }
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump(doc, f, separators=(",", ":"))
    print(f"wrote {len(cases)} cases to {os.path.normpath(OUT)} "
          f"({os.path.getsize(OUT) / 1e6:.2f} MB)")


def bench():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    iters_override = None
    if "--iters" in sys.argv:
        iters_override = int(sys.argv[sys.argv.index("--iters") + 1])
    batch = 64
    out = {"torch": torch.__version__, "threads": torch.get_num_threads()}

    workloads = [
        ("mlp", dict(obs_dim=4, image=None, feat=0, hidden=[64, 64], n_actions=2), 20),
        ("conv", dict(obs_dim=64 * 80 * 1, image=(64, 80, 1), feat=64, hidden=[64, 64],
                      n_actions=3), 10),
    ]
    rng = np.random.default_rng(0)
    for key, shape, iters in workloads:
        iters = iters_override or iters
        f, entries = make_forward(**shape)
        P = n_params(entries)
        out[f"{key}_params"] = P
        params = init_params(rng, entries, {"actor": 1.0, "conv": 1.4, "head": 1.0})
        if shape["image"] is None:
            obs = rng.normal(0.0, 1.0, size=(batch, shape["obs_dim"]))
        else:
            obs = rng.uniform(0.0, 1.0, size=(batch, shape["obs_dim"]))
        for dtype, tag in [(torch.float32, "f32"), (torch.float64, "f64")]:
            w = torch.tensor(params, dtype=dtype)
            X = torch.tensor(obs, dtype=dtype)
            with torch.no_grad():
                for _ in range(3):
                    dnn2gp(f, w, X, DELTA)
                times = []
                for _ in range(iters):
                    t0 = time.perf_counter()
                    dnn2gp(f, w, X, DELTA)
                    times.append((time.perf_counter() - t0) * 1e3)
            out[f"{key}_{tag}_ms"] = round(statistics.median(times), 2)
    out["batch"] = batch
    order = ["torch", "threads", "mlp_f32_ms", "mlp_f64_ms", "conv_f32_ms", "conv_f64_ms",
             "mlp_params", "conv_params", "batch"]
    print(json.dumps({k: out[k] for k in order}))


if __name__ == "__main__":
    if "--bench" in sys.argv:
        bench()
    else:
        generate()
