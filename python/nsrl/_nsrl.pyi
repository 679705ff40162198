"""Type stubs of the native module ``nsrl._nsrl`` (crates/nsrl-py). Use the
Python modules (``nsrl.detect``, ``nsrl.stat``, ``nsrl.envs``, ``nsrl.run``)
rather than this module directly."""

from os import PathLike
from typing import Any, Dict, List, Optional, Tuple, Union, final

import numpy as np
import numpy.typing as npt
from typing_extensions import disjoint_base

__all__ = [
    "__version__",
    "Detector",
    "list_detectors_json",
    "mmd",
    "wasserstein",
    "welch",
    "NativeEnv",
    "NativeVectorEnv",
    "native_env_ids",
    "schedule_json",
    "run_experiment",
    "run_preset",
    "presets",
    "toml_from_json",
]

__version__: str

_ArrayLike = npt.ArrayLike
_Alarm = Tuple[int, Optional[int], Optional[float], Optional[float], Optional[float]]

@disjoint_base
class Detector:
    """Any detector of ``nsrl detect --list`` (see ``nsrl.detect``)."""

    def __new__(cls, id: str, options: Optional[Dict[str, Any]] = None, seed: int = 0) -> "Detector": ...
    def update(self, x: Union[float, _ArrayLike], episode: Optional[int] = None) -> bool:
        """Feeds one update; returns whether a change is declared at it."""
    def run(self, x: _ArrayLike) -> npt.NDArray[np.int64]:
        """Feeds a whole array as ``nsrl detect`` reads a CSV; returns the alarm times."""
    def run_alarms(self, x: _ArrayLike) -> List[_Alarm]:
        """As ``run``, with each alarm's ``(t, episode, p_value, score, extent)``."""
    def reset(self) -> None:
        """Forgets everything seen (keeps the options)."""
    @property
    def drift_detected(self) -> bool:
        """Whether the last update declared a change."""
    @property
    def p_value(self) -> Optional[float]:
        """The p-value of the last update's test."""
    @property
    def score(self) -> Optional[float]:
        """The detector's score at the last update."""
    @property
    def extent(self) -> Optional[float]:
        """How big the last change looks."""
    @property
    def id(self) -> str:
        """The command-line id."""
    @property
    def structure(self) -> str:
        """``"per-row"`` or ``"per-episode"``."""
    @property
    def width(self) -> Optional[int]:
        """Data columns per row, once known."""
    @property
    def n_updates(self) -> int:
        """Updates seen so far."""
    @property
    def seed(self) -> int:
        """The seed."""
    @property
    def options_json(self) -> str:
        """The options given, as JSON text."""

def list_detectors_json() -> str:
    """Every detector (id, summary, rows, structure, defaults) as JSON text."""

def mmd(
    a: npt.NDArray[np.float64],
    b: npt.NDArray[np.float64],
    bandwidth: Optional[float] = None,
    permutations: int = 0,
    seed: int = 0,
    groups: Optional[Tuple[List[int], List[int]]] = None,
) -> Tuple[float, Optional[float], float]:
    """``(statistic, p_value, bandwidth)`` of the unbiased MMD² test."""

def wasserstein(
    a: npt.NDArray[np.float64],
    b: npt.NDArray[np.float64],
    order: int = 1,
    permutations: int = 0,
    seed: int = 0,
    groups: Optional[Tuple[List[int], List[int]]] = None,
) -> Tuple[float, Optional[float]]:
    """``(statistic, p_value)`` of the W_p test."""

def welch(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> Tuple[float, float, float]:
    """``(statistic, p_value, df)`` of Welch's t-test."""

@final
class NativeEnv:
    """One native environment (see ``nsrl.envs.NsrlEnv``)."""

    def __new__(cls, id: str, seed: int = 0, overrides_json: Optional[str] = None) -> "NativeEnv": ...
    def reset(self, seed: Optional[int] = None) -> Tuple[npt.NDArray[np.float32], Dict[str, Any]]: ...
    def step(self, action: Any) -> Tuple[npt.NDArray[np.float32], float, bool, bool, Dict[str, Any]]: ...
    def set_state(self, state: List[float]) -> npt.NDArray[np.float32]: ...
    def set_param(self, name: str, value: float) -> None: ...
    def hidden_params(self) -> List[Tuple[str, float, float, float]]: ...
    @property
    def id(self) -> str: ...
    @property
    def observation_space_json(self) -> str: ...
    @property
    def action_space_json(self) -> str: ...
    @property
    def stage(self) -> int: ...
    @property
    def change_points(self) -> List[int]: ...
    @property
    def episodes_started(self) -> Optional[int]: ...
    @property
    def max_episode_steps(self) -> Optional[int]: ...

@final
class NativeVectorEnv:
    """``n`` copies of a native environment (see ``nsrl.envs.NsrlVectorEnv``)."""

    def __new__(
        cls, id: str, n: int, seed: int = 0, overrides_json: Optional[str] = None, share_schedule: bool = False
    ) -> "NativeVectorEnv": ...
    def reset(self, seed: Optional[int] = None) -> npt.NDArray[np.float32]: ...
    def step(
        self, actions: _ArrayLike
    ) -> Tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.int64],
        npt.NDArray[np.int64],
        npt.NDArray[np.int64],
    ]: ...
    def stages(self) -> List[int]: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def observation_space_json(self) -> str: ...
    @property
    def action_space_json(self) -> str: ...

def native_env_ids() -> List[Tuple[str, str]]:
    """The native environment ids with their descriptions."""

def schedule_json(id: str) -> str:
    """The hidden schedule of a native id as JSON text (``null`` when stationary)."""

def run_experiment(toml_text: str, out: Optional[Union[str, PathLike[str]]] = None, jobs: Optional[int] = None) -> str:
    """Runs an experiment (TOML text); returns its summary as JSON text."""

def run_preset(
    name: str,
    seeds: Optional[int] = None,
    episodes: Optional[int] = None,
    methods: Optional[List[str]] = None,
    out: Optional[Union[str, PathLike[str]]] = None,
    jobs: Optional[int] = None,
) -> List[str]:
    """Runs a preset; returns one summary (JSON text) per experiment."""

def presets() -> List[Tuple[str, str]]:
    """Every preset: ``(name, description)``."""

def toml_from_json(json_text: str) -> str:
    """An experiment given as JSON text, as TOML text."""
