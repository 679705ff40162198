#!/usr/bin/env python3
"""Reference trajectories of dm_control's cartpole (MuJoCo physics + reward).

Writes crates/nsrl-envs/tests/data/dmc_cartpole/reference.json, which the
test crates/nsrl-envs/tests/dmc_cartpole.rs replays through nsrl's native
`control::DmcCartpole` (positions and velocities, observations and rewards).

For each case the environment is made with `suite.load('cartpole', task)`
(dm_control's own XML: RK4, timestep 0.01, soft slider limit at +-1.8),
`reset()` is called, the physical state is then overwritten inside
`physics.reset_context()` (so dm_control's derived quantities are in sync),
and a fixed control sequence is applied with `env.step`. Controls are
float32-representable (nsrl's actions are f32) and drawn from a seeded
NumPy generator. Recorded per step: qpos, qvel, dm_control's reward, the
`position` observation (cart x, pole xmat zz, xz) and a `limit` flag: the
slider was beyond +-1.8 before or after the step, or a constraint row was
present after it (the Rust test compares the unconstrained part on its own).

The model constants MuJoCo derived from the XML (body masses and inertias,
dof_invweight0) are written too, so the Rust test checks its own
derivation of them.

No rendering is needed. Usage:
    python3 scripts/gen_dmc_cartpole_reference.py
(needs `pip install dm_control`; the tests read the committed JSON only.)
"""
import json
import platform
from pathlib import Path

import mujoco
import numpy as np
from dm_control import suite

OUT = (
    Path(__file__).resolve().parent.parent
    / "crates/nsrl-envs/tests/data/dmc_cartpole/reference.json"
)
STEPS = 300


def controls(seed, n, kind):
    rng = np.random.RandomState(seed)
    if kind == "random":
        u = rng.uniform(-1.0, 1.0, size=n)
    elif kind == "push_right":
        # Full push right (cart reaches the +1.8 limit), then random.
        u = np.concatenate([np.ones(120), rng.uniform(-1.0, 1.0, size=n - 120)])
    elif kind == "smooth":
        # A slowly varying control: sum of two sines plus small noise.
        t = np.arange(n) * 0.01
        u = 0.7 * np.sin(2.0 * np.pi * 0.8 * t) + 0.25 * np.sin(2.0 * np.pi * 2.3 * t)
        u = np.clip(u + 0.05 * rng.randn(n), -1.0, 1.0)
    else:
        raise ValueError(kind)
    # float32-representable values in [-1, 1].
    return [float(np.float32(v)) for v in u]


CASES = [
    # name, task, qpos, qvel, control kind, seed
    ("balance_small_angle", "balance", [0.05, 0.02], [-0.01, 0.005], "random", 1),
    ("swingup_down", "swingup", [0.003, np.pi + 0.004], [0.01, -0.008], "smooth", 2),
    ("swingup_hits_limit", "swingup", [1.2, 0.5], [1.5, -2.0], "push_right", 3),
]


def run_case(name, task, qpos, qvel, kind, seed):
    env = suite.load("cartpole", task, task_kwargs={"random": 0})
    env.reset()
    physics = env.physics
    with physics.reset_context():
        physics.named.data.qpos["slider"] = qpos[0]
        physics.named.data.qpos["hinge_1"] = qpos[1]
        physics.named.data.qvel["slider"] = qvel[0]
        physics.named.data.qvel["hinge_1"] = qvel[1]
    u = controls(seed, STEPS, kind)
    out = {
        "name": name,
        "task": task,
        "qpos0": [float(v) for v in physics.data.qpos],
        "qvel0": [float(v) for v in physics.data.qvel],
        "controls": u,
        "qpos": [],
        "qvel": [],
        "reward": [],
        "position_obs": [],
        "limit": [],
    }
    for a in u:
        before = abs(float(physics.data.qpos[0])) > 1.8
        ts = env.step(np.array([a]))
        after = abs(float(physics.data.qpos[0])) > 1.8
        out["qpos"].append([float(v) for v in physics.data.qpos])
        out["qvel"].append([float(v) for v in physics.data.qvel])
        out["reward"].append(float(ts.reward))
        out["position_obs"].append([float(v) for v in ts.observation["position"]])
        out["limit"].append(bool(before or after or physics.data.nefc > 0))
    return out


def main():
    env = suite.load("cartpole", "swingup")
    m = env.physics.model
    data = {
        "generator": "scripts/gen_dmc_cartpole_reference.py",
        "versions": {
            "mujoco": mujoco.__version__,
            "python": platform.python_version(),
            "numpy": np.__version__,
        },
        "model": {
            "timestep": float(m.opt.timestep),
            "integrator": int(m.opt.integrator),
            "gravity": [float(v) for v in m.opt.gravity],
            "body_mass": [float(v) for v in m.body_mass],
            "body_inertia": [[float(v) for v in r] for r in m.body_inertia],
            "body_ipos": [[float(v) for v in r] for r in m.body_ipos],
            "dof_invweight0": [float(v) for v in m.dof_invweight0],
            "dof_damping": [float(v) for v in m.dof_damping],
            "dof_armature": [float(v) for v in m.dof_armature],
            "jnt_range": [[float(v) for v in r] for r in m.jnt_range],
            "jnt_solref": [[float(v) for v in r] for r in m.jnt_solref],
            "jnt_solimp": [[float(v) for v in r] for r in m.jnt_solimp],
            "actuator_gear": float(m.actuator_gear[0, 0]),
        },
        "cases": [run_case(*c) for c in CASES],
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(data, indent=None, separators=(",", ":")) + "\n")
    n_lim = [sum(c["limit"]) for c in data["cases"]]
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes); limit steps per case: {n_lim}")


if __name__ == "__main__":
    main()
