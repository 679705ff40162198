#!/usr/bin/env python3
"""Reference vectors for nsrl's convolutions (crates/nsrl-agents/src/conv).

Writes crates/nsrl-agents/tests/data/conv/reference.json: for each case the
input x, weight w, bias b and an upstream gradient gy (all float32 values),
and PyTorch's output y = conv(x, w, b) and gradients of sum(y * gy) with
respect to x, w and b. The forward and backward are computed by PyTorch in
float64 from the float32 inputs, so the reference carries no float32 rounding;
the Rust test compares its float32 results at 1e-4 relative and its float64
results at 1e-8 (the stored references have 10 significant digits).

With --bench it instead times the two `nsrl bench conv` workloads in PyTorch
on one thread (the comparison figures of issue 7) and prints them as JSON:
wall-clock and process-CPU milliseconds per forward + backward + Adam step.

Usage:  python3 scripts/gen_conv_reference.py            # write the data
        python3 scripts/gen_conv_reference.py --bench    # time PyTorch
"""

import json
import os
import statistics
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

OUT = os.path.join(
    os.path.dirname(os.path.abspath(__file__)),
    "..", "crates", "nsrl-agents", "tests", "data", "conv", "reference.json",
)

# (name, kind, batch, c_in, c_out, h, w, kernel, stride, padding, output_padding)
CASES = [
    ("conv_b1_c1_7x7_k3_s2_p0", "conv", 1, 1, 1, 7, 7, 3, 2, 0, 0),
    ("conv_b1_c3_9x8_k3_s2_p1", "conv", 1, 3, 4, 9, 8, 3, 2, 1, 0),
    ("conv_b2_c2_11x10_k4_s2_p1", "conv", 2, 2, 3, 11, 10, 4, 2, 1, 0),
    ("conv_b1_c3_13x12_k5_s2_p0", "conv", 1, 3, 2, 13, 12, 5, 2, 0, 0),
    ("conv_b2_c2_12x13_k6_s2_p1", "conv", 2, 2, 2, 12, 13, 6, 2, 1, 0),
    ("conv_b1_c1_6x7_k3_s2_p0", "conv", 1, 1, 2, 6, 7, 3, 2, 0, 0),
    ("conv_b64_c2_5x5_k3_s2_p1", "conv", 64, 2, 3, 5, 5, 3, 2, 1, 0),
    ("conv_b64_c1_4x5_k4_s2_p0", "conv", 64, 1, 2, 4, 5, 4, 2, 0, 0),
    ("conv_b1_c2_8x8_k3_s1_p1", "conv", 1, 2, 2, 8, 8, 3, 1, 1, 0),
    ("conv_b3_c4_10x9_k4_s3_p1", "conv", 3, 4, 5, 10, 9, 4, 3, 1, 0),
    ("conv_thesis_b2_c1_15x19_k3_s2_p1", "conv", 2, 1, 16, 15, 19, 3, 2, 1, 0),
    ("deconv_b1_c2_3x3_k5_s2_p0", "deconv", 1, 2, 3, 3, 3, 5, 2, 0, 0),
    ("deconv_b2_c3_4x5_k6_s2_p0", "deconv", 2, 3, 2, 4, 5, 6, 2, 0, 0),
    ("deconv_b1_c1_5x4_k3_s2_p1_op1", "deconv", 1, 1, 1, 5, 4, 3, 2, 1, 1),
    ("deconv_b64_c2_2x2_k4_s2_p1", "deconv", 64, 2, 2, 2, 2, 4, 2, 1, 0),
    ("deconv_b2_c4_3x4_k4_s1_p1", "deconv", 2, 4, 3, 3, 4, 4, 1, 1, 0),
    ("deconv_b1_c3_3x3_k5_s3_p2_op2", "deconv", 1, 3, 2, 3, 3, 5, 3, 2, 2),
]


def flat(t, digits=10):
    """Values as a flat list, rounded to `digits` significant digits (float32
    inputs need 9 to round-trip exactly; the 10-digit float64 references keep
    a relative precision of 1e-10, far below the tests' tolerances)."""
    return [float(f"{v:.{digits}g}") for v in t.detach().reshape(-1).tolist()]


def make_case(rng, name, kind, b, cin, cout, h, w, k, s, p, op):
    x = rng.uniform(-1, 1, size=(b, cin, h, w)).astype(np.float32)
    if kind == "conv":
        wshape = (cout, cin, k, k)
    else:
        wshape = (cin, cout, k, k)
    wt = rng.uniform(-0.5, 0.5, size=wshape).astype(np.float32)
    bias = rng.uniform(-0.5, 0.5, size=(cout,)).astype(np.float32)
    xt = torch.tensor(x, dtype=torch.float64, requires_grad=True)
    wt_t = torch.tensor(wt, dtype=torch.float64, requires_grad=True)
    bt = torch.tensor(bias, dtype=torch.float64, requires_grad=True)
    if kind == "conv":
        y = F.conv2d(xt, wt_t, bt, stride=s, padding=p)
    else:
        y = F.conv_transpose2d(xt, wt_t, bt, stride=s, padding=p, output_padding=op)
    gy = rng.uniform(-1, 1, size=tuple(y.shape)).astype(np.float32)
    (y * torch.tensor(gy, dtype=torch.float64)).sum().backward()
    return {
        "name": name, "kind": kind, "stride": s, "padding": p, "output_padding": op,
        "x_shape": list(x.shape), "w_shape": list(wshape), "y_shape": list(y.shape),
        "x": flat(torch.tensor(x), 9), "w": flat(torch.tensor(wt), 9),
        "b": flat(torch.tensor(bias), 9), "gy": flat(torch.tensor(gy), 9),
        "y": flat(y), "gx": flat(xt.grad), "gw": flat(wt_t.grad), "gb": flat(bt.grad),
    }


def generate():
    rng = np.random.default_rng(20261214)
    cases = [make_case(rng, *c) for c in CASES]
    doc = {
        "generator": "scripts/gen_conv_reference.py",
        "torch": torch.__version__,
        "numpy": np.__version__,
        "python": sys.version.split()[0],
        "note": "inputs are float32 values; y and gradients computed by PyTorch in float64; "
                "gradients are of sum(y * gy)",
        "cases": cases,
    }
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump(doc, f, separators=(",", ":"))
    print(f"wrote {len(cases)} cases to {os.path.normpath(OUT)}")


class Thesis(torch.nn.Module):
    """The ViZDoom encoder as nsrl builds it (ThesisEncoder): 4 conv 3x3, 16 maps,
    stride 2, padding 1, ReLU, linear head."""

    def __init__(self, out_dim=32):
        super().__init__()
        chans = [1, 16, 16, 16, 16]
        self.convs = torch.nn.ModuleList(
            torch.nn.Conv2d(chans[i], chans[i + 1], 3, stride=2, padding=1) for i in range(4))
        self.head = torch.nn.Linear(16 * 4 * 5, out_dim)

    def forward(self, x):
        for c in self.convs:
            x = F.relu(c(x))
        return self.head(x.flatten(1))


class Planet(torch.nn.Module):
    """PlaNet's encoder + decoder as nsrl builds them (PlanetEncoder/PlanetDecoder)."""

    def __init__(self):
        super().__init__()
        e = [3, 32, 64, 128, 256]
        self.enc = torch.nn.ModuleList(torch.nn.Conv2d(e[i], e[i + 1], 4, stride=2) for i in range(4))
        self.fc = torch.nn.Linear(1024, 1024)
        d = [1024, 128, 64, 32, 3]
        ks = [5, 5, 6, 6]
        self.dec = torch.nn.ModuleList(
            torch.nn.ConvTranspose2d(d[i], d[i + 1], ks[i], stride=2) for i in range(4))

    def forward(self, x):
        h = x
        for c in self.enc:
            h = F.relu(c(h))
        e = h.flatten(1)
        r = self.fc(e).reshape(-1, 1024, 1, 1)
        for i, c in enumerate(self.dec):
            r = c(r)
            if i < 3:
                r = F.relu(r)
        return (e ** 2).mean() + ((r - x) ** 2).mean()


def bench():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    out = {"torch": torch.__version__, "threads": torch.get_num_threads()}

    def time_step(model, x, loss_fn, iters):
        # Per-step wall times; the median is the headline figure (steadier than
        # the mean on a shared VM), as in `nsrl bench conv`.
        opt = torch.optim.Adam(model.parameters(), lr=1e-3)
        for _ in range(2):
            opt.zero_grad()
            loss_fn(model, x).backward()
            opt.step()
        steps = []
        c0 = time.process_time()
        for _ in range(iters):
            t0 = time.perf_counter()
            opt.zero_grad()
            loss_fn(model, x).backward()
            opt.step()
            steps.append((time.perf_counter() - t0) * 1e3)
        cpu = (time.process_time() - c0) / iters * 1e3
        return statistics.median(steps), statistics.fmean(steps), cpu

    for key, model, shape, loss_fn, iters in [
        ("thesis_encoder_b64", Thesis(), (64, 1, 64, 80), lambda m, x: (m(x) ** 2).mean(), 50),
        ("planet_b64", Planet(), (64, 3, 64, 64), lambda m, x: m(x), 10),
    ]:
        med, mean, cpu = time_step(model, torch.rand(*shape), loss_fn, iters)
        out[key + "_ms"] = round(med, 2)
        out[key + "_mean_ms"] = round(mean, 2)
        out[key + "_cpu_ms"] = round(cpu, 1)
    print(json.dumps(out))


if __name__ == "__main__":
    if "--bench" in sys.argv:
        bench()
    else:
        generate()
