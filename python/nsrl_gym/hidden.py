"""Hidden parameters and physical state of bridged environments.

A hidden parameter is a numeric attribute of the *unwrapped* environment
(``env.unwrapped.gravity``).  After a change, a per-class *recompute* hook
updates the derived quantities the environment computed once in ``__init__``
(Gymnasium's CartPole keeps ``total_mass`` and ``polemass_length``; leaving
them stale is a known trap).  ``set_state`` writes the exact physical state of
classic-control environments, for replaying trajectories.
"""

import math

import numpy as np

# Known ranges per unwrapped class name: {attribute: (min, max)}.  Attributes
# not listed are still settable, with an unbounded range.
RANGES = {
    "CartPoleEnv": {
        "gravity": (0.0, 100.0),
        "masscart": (1e-3, 100.0),
        "masspole": (1e-3, 100.0),
        "length": (1e-3, 10.0),
        "force_mag": (0.0, 100.0),
        "tau": (1e-4, 1.0),
    },
    "LunarLander": {
        "enable_wind": (0.0, 1.0),
        "wind_power": (0.0, 20.0),
        "turbulence_power": (0.0, 2.0),
        "gravity": (-12.0, 0.0),
    },
    "PendulumEnv": {"g": (0.0, 100.0), "m": (1e-3, 100.0), "l": (1e-3, 10.0), "max_speed": (0.0, 100.0)},
    "MountainCarEnv": {"force": (0.0, 1.0), "gravity": (0.0, 1.0)},
}


# Rendering bookkeeping, not physics: never offered as hidden parameters.
RENDER_ATTRS = {"isopen", "screen_width", "screen_height", "screen_dim", "render_fps"}


def _ranges(u):
    """Known ranges for the unwrapped env ``u``: the table above, or the
    class's own ``nsrl_param_ranges`` (nsrl's environments declare theirs)."""
    own = getattr(u, "nsrl_param_ranges", None)
    return dict(own) if own else RANGES.get(type(u).__name__, {})


def _recompute_cartpole(env):
    env.total_mass = env.masspole + env.masscart
    env.polemass_length = env.masspole * env.length


def _recompute_lunarlander(env):
    world = getattr(env, "world", None)
    if world is not None:
        world.gravity = (0.0, float(env.gravity))
    # Wind indices are drawn in reset() only when wind was enabled then. A
    # change that turns wind on mid-episode (a step-counted schedule) starts
    # them at 0 until the next reset draws them; the env's RNG is not touched,
    # so its stream stays Gymnasium's.
    if env.enable_wind and not hasattr(env, "wind_idx"):
        env.wind_idx = 0
        env.torque_idx = 0


RECOMPUTE = {"CartPoleEnv": _recompute_cartpole, "LunarLander": _recompute_lunarlander}


def _is_scalar(v):
    return isinstance(v, (bool, int, float, np.bool_, np.integer, np.floating)) and not isinstance(v, np.ndarray)


def list_params(env):
    """The numeric public instance attributes of ``env`` (unwrapped): [{name, value, min, max}]."""
    u = env.unwrapped
    ranges = _ranges(u)
    own = bool(getattr(u, "nsrl_param_ranges", None))
    out = []
    for name, v in sorted(vars(u).items()):
        if name.startswith("_") or not _is_scalar(v):
            continue
        if own and name not in ranges:  # nsrl's own envs offer only what they declare
            continue
        if name in RENDER_ATTRS:
            continue
        lo, hi = ranges.get(name, (None, None))
        out.append({"name": name, "value": float(v), "min": lo, "max": hi})
    return out


def set_param(env, name, value):
    """Sets ``env.unwrapped.<name> = value`` with the attribute's own type, then recomputes.

    Returns the value now stored.  Raises KeyError for an unknown or
    non-numeric attribute and ValueError for a value outside the known range.
    """
    u = env.unwrapped
    cls = type(u).__name__
    if name.startswith("_") or not hasattr(u, name) or not _is_scalar(getattr(u, name)):
        allowed = ", ".join(p["name"] for p in list_params(env))
        raise KeyError(f"environment {cls} has no numeric attribute '{name}'; allowed: {allowed}")
    lo, hi = _ranges(u).get(name, (None, None))
    lo = -math.inf if lo is None else lo
    hi = math.inf if hi is None else hi
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"parameter '{name}' = {value} is out of range [{lo}, {hi}]")
    old = getattr(u, name)
    if isinstance(old, (bool, np.bool_)):
        new = bool(value != 0.0)
    elif isinstance(old, (int, np.integer)):
        if value != int(value):
            raise ValueError(f"parameter '{name}' is an integer; got {value}")
        new = int(value)
    else:
        new = float(value)
    setattr(u, name, new)
    hook = RECOMPUTE.get(cls)
    if hook is not None:
        hook(u)
    elif callable(getattr(u, "nsrl_recompute", None)):
        u.nsrl_recompute()
    return float(new)


def _obs_of_state(u):
    get = getattr(u, "_get_obs", None)
    if callable(get):
        return get()
    return np.array(u.state, dtype=np.float32)


def state_dim(env):
    """Length of the settable physical state, or None when it cannot be set."""
    u = env.unwrapped
    st = getattr(u, "state", None)
    if st is None:
        # Before the first reset CartPole's state is None; its size is fixed.
        return {"CartPoleEnv": 4, "PendulumEnv": 2, "MountainCarEnv": 2,
                "Continuous_MountainCarEnv": 2, "AcrobotEnv": 4}.get(type(u).__name__)
    try:
        return int(np.asarray(st, dtype=np.float64).size)
    except (TypeError, ValueError):
        return None


def set_state(env, state):
    """Writes the physical state (after reset) and returns the matching observation."""
    u = env.unwrapped
    cls = type(u).__name__
    dim = state_dim(env)
    if dim is None or not hasattr(u, "state"):
        raise NotImplementedError(f"environment {cls} has no settable `state` attribute")
    if getattr(u, "state", None) is None:
        raise RuntimeError("set_state() called before reset()")
    if len(state) != dim:
        raise ValueError(f"state of {cls} has {dim} values, got {len(state)}")
    if not all(math.isfinite(x) for x in state):
        raise ValueError(f"state has non-finite values: {state}")
    u.state = np.array(state, dtype=np.float64)
    if hasattr(u, "steps_beyond_terminated"):
        u.steps_beyond_terminated = None
    return _obs_of_state(u)
