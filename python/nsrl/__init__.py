"""nsrl from Python: change detectors, two-sample statistics, non-stationary
Gymnasium environments and experiments, implemented in Rust.

* :mod:`nsrl.detect` — every detector of ``nsrl detect --list``, river-style
  (``d.update(x)`` → bool, ``d.drift_detected``) or over a whole NumPy array
  (``d.run(x)`` → alarm indices).
* :mod:`nsrl.stat` — ``mmd``, ``wasserstein`` and ``welch`` two-sample tests.
* :mod:`nsrl.envs` — the native environments as Gymnasium environments
  (``gymnasium.make("nsrl/CartPoleNS-v0")``) and a vector env stepping ``n``
  copies in Rust; registered when Gymnasium is installed.
* :func:`run` / :func:`run_preset` — ``nsrl run``'s experiments, returning the
  summary as a dict.
* :mod:`nsrl.sb3` — a Stable-Baselines3 callback feeding a detector.
"""

from __future__ import annotations

from . import _nsrl, detect, stat
from ._run import presets, run, run_preset

__version__: str = _nsrl.__version__

__all__ = ["detect", "stat", "run", "run_preset", "presets", "__version__"]

try:  # Gymnasium is optional: nsrl.envs needs it, nothing else does.
    import gymnasium as _gymnasium  # noqa: F401
except ImportError:  # pragma: no cover - exercised only without gymnasium
    pass
else:
    from . import envs as envs  # registers the nsrl/... ids

    __all__.append("envs")
