"""``nsrl.run`` and ``nsrl.run_preset``: ``nsrl run``'s experiments from
Python; each returns the experiment's ``summary.json`` as a dict."""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from . import _nsrl
from ._checks import optional_count

__all__ = ["run", "run_preset", "presets"]

PathLike = Union[str, "os.PathLike[str]"]


def _out(out: Optional[PathLike]) -> Optional[str]:
    return None if out is None else os.fspath(out)


def run(
    config: Union[Mapping[str, Any], str, "os.PathLike[str]"],
    *,
    out: Optional[PathLike] = None,
    jobs: Optional[int] = None,
) -> Dict[str, Any]:
    """Runs an experiment and returns its summary (``summary.json``: per
    method ``f1``, ``precision``, ``recall``, ``detections``,
    ``cumulative_reward``, ...; plus ``out``, the folder written).

    ``config``: a dict with an experiment file's fields (``name``, ``env``,
    ``episodes``, ``seeds``, ``methods``, ``[ppo]``, ``[method.<m>]``,
    ``[env_overrides]``, ...), TOML text, or the path of an experiment file.
    ``out``: the folder (default ``runs/<name>``); ``jobs``: runs side by
    side (default: the number of cores). Errors (an unknown field or method,
    a value out of range) raise ``ValueError`` with ``nsrl run``'s message.
    """
    if isinstance(config, Mapping):
        text = _nsrl.toml_from_json(json.dumps(dict(config)))
    elif isinstance(config, os.PathLike) or (
        isinstance(config, str) and "\n" not in config and config.endswith(".toml")
    ):
        with open(config, encoding="utf-8") as f:
            text = f.read()
    elif isinstance(config, str):
        text = config
    else:
        raise TypeError(f"config must be a dict, TOML text or a path, got {type(config).__name__}")
    return json.loads(_nsrl.run_experiment(text, _out(out), optional_count("jobs", jobs, 1, 4096)))


def run_preset(
    name: str,
    *,
    seeds: Optional[int] = None,
    episodes: Optional[int] = None,
    methods: Optional[Sequence[str]] = None,
    out: Optional[PathLike] = None,
    jobs: Optional[int] = None,
) -> Union[Dict[str, Any], List[Dict[str, Any]]]:
    """Runs preset ``name`` (``nsrl run --list``) as ``nsrl run --preset``
    with ``--seeds``, ``--episodes`` and ``--methods``, and returns its
    summary (a list of summaries for a preset of several experiments, each
    written into ``out/<experiment name>``). An ``episodes`` budget ending
    before some change points is a quick look: those are not scored."""
    if isinstance(methods, str):
        methods = [m.strip() for m in methods.split(",") if m.strip()]
    r = _nsrl.run_preset(
        name,
        optional_count("seeds", seeds, 1, 100),
        optional_count("episodes", episodes, 1),
        None if methods is None else [str(m) for m in methods],
        _out(out),
        optional_count("jobs", jobs, 1, 4096),
    )
    summaries = [json.loads(s) for s in r]
    return summaries[0] if len(summaries) == 1 else summaries


def presets() -> List[Tuple[str, str]]:
    """Every preset: ``(name, description)``."""
    return list(_nsrl.presets())
