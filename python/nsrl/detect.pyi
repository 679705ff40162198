"""Type stub of nsrl.detect (written by python/tools/gen_stubs.py from the
detector registry: do not edit by hand)."""

from typing import Any, ClassVar, Dict, List, NamedTuple, Optional

import numpy as np
import numpy.typing as npt

from . import _nsrl

__all__ = [
    "Alarm",
    "Detector",
    "list_detectors",
    "PolicyDistance",
    "MMD",
    "BehaviourW1",
    "SurpriseWelch",
    "BOCPD",
    "CRLUnsup",
    "ODCP",
    "WMMD",
    "PermKL",
    "CUSUM",
    "PageHinkley",
    "ADWIN",
    "DynamicsResidual",
    "TransitionTable",
    "CLASSES",
]

class Alarm(NamedTuple):
    """One alarm of :meth:`Detector.alarms`, as a line of ``nsrl detect``."""

    t: int
    episode: Optional[int]
    p_value: Optional[float]
    score: Optional[float]
    extent: Optional[float]

def list_detectors() -> List[Dict[str, Any]]:
    """Every detector as ``nsrl detect --list`` shows it."""

class Detector(_nsrl.Detector):
    """Any detector by its command-line id: ``Detector("cusum", h=5)``."""

    def __new__(cls, id: str, seed: int = 0, **options: Any) -> "Detector": ...
    def alarms(self, x: npt.ArrayLike) -> List[Alarm]:
        """Runs the detector over ``x`` and returns every alarm."""
    @property
    def options(self) -> Dict[str, Any]:
        """The options given (defaults not included)."""
    @property
    def defaults(self) -> Dict[str, Any]:
        """Every option of this detector with its default value."""

class _ById(Detector):
    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, **options: Any) -> "_ById": ...

class PolicyDistance(_ById):
    """DARL's policy detector: d_c outside mean ± k·sd of the last S values
    (``policy-distance``; one number per update)."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, k: float = 3.0, window: int = 250) -> "PolicyDistance": ...

class MMD(_ById):
    """DARL's episodic detector: MMD² permutation test, last ``window``
    episodes against the ``window`` before (``mmd``; one episode's states
    per update)."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, alpha: float = 0.05, bandwidth: Optional[float] = None, grouped: bool = True, max_per_side: int = 250, permutations: int = 200, window: int = 5) -> "MMD": ...

class BehaviourW1(_ById):
    """BADA's behaviour detector: W1 permutation test between consecutive
    updates' embeddings (``behaviour-w1``; one update's embeddings per
    update)."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, alpha: float = 0.05, factor: float = 3.0, history: int = 100, permutations: int = 200, refractory: int = 100, rule: str = 'p-value') -> "BehaviourW1": ...

class SurpriseWelch(_ById):
    """FDA's surprise detector: Welch's t-test between consecutive updates'
    surprise (``surprise-welch``; one update's surprise values per update)."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, alpha: float = 0.05) -> "SurpriseWelch": ...

class BOCPD(_ById):
    """LLCD's Bayesian online change-point detection (Normal-Gamma,
    Student-t) with a MAP run-length rule (``bocpd``; one vector per
    update). The hazard option ``lambda`` is spelt ``lambda_`` here."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, lambda_: float = 1000.0, max_run_length: int = 1000, min_drop: int = 20, prior_alpha: float = 1.0, prior_beta: float = 1.0, prior_kappa: float = 1.0, prior_mu: float = 0.0, rule: str = 'map-drop', window: int = 50) -> "BOCPD": ...

class CRLUnsup(_ById):
    """CRL-Unsup: short minus long moving average of reward below a
    threshold (``crl-unsup``; one reward per update)."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, long: int = 50, short: int = 6, threshold: float = -1.5) -> "CRLUnsup": ...

class ODCP(_ById):
    """ODCP: Dirichlet likelihood-ratio change test on compositional data,
    growing window (``odcp``; one vector per update)."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, alpha: float = 0.01, jitter: float = 0.0, max_window: int = 120, min_seg: int = 5, min_window: int = 30, permutations: int = 199, step: int = 9) -> "ODCP": ...

class WMMD(_ById):
    """WMMD: weighted-MMD permutation test, recent window against the one
    before (``wmmd``; one vector per update)."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, alpha: float = 0.01, decay: float = 0.97, permutations: int = 200, stride: int = 25, window: int = 50) -> "WMMD": ...

class PermKL(_ById):
    """Permutation-KL: k-NN KL estimate permutation test, recent window
    against the one before (``perm-kl``; one vector per update)."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, alpha: float = 0.01, k: int = 1, permutations: int = 200, stride: int = 25, window: int = 50) -> "PermKL": ...

class CUSUM(_ById):
    """Two-sided CUSUM against a warm-up reference (``cusum``; one number
    per update)."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, h: float = 8.0, k: float = 0.5, warmup: int = 30) -> "CUSUM": ...

class PageHinkley(_ById):
    """The Page-Hinkley test with river's semantics (``page-hinkley``; one
    number per update): the same alarms as ``river.drift.PageHinkley``."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, alpha: float = 0.9999, delta: float = 0.5, min_instances: int = 30, mode: str = 'both', threshold: float = 10.0) -> "PageHinkley": ...

class ADWIN(_ById):
    """ADWIN adaptive windowing with river's semantics (``adwin``; one
    number per update): the same alarms as ``river.drift.ADWIN``."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, clock: int = 32, delta: float = 0.002, grace_period: int = 10, max_buckets: int = 5, min_window_length: int = 5) -> "ADWIN": ...

class DynamicsResidual(_ById):
    """A model-based detector of environment change (``dynamics-residual``):
    a one-step dynamics model (s, a) → s′ fitted on the transitions since
    the last alarm; each new episode's residuals are tested against it.

    Feed it an agent's own transitions, one episode per update:
    :meth:`update_transitions` (``s``, ``a``, ``s_next`` arrays of one
    episode) or :meth:`run_transitions` (many episodes, with their labels).
    ``state_dim`` and ``action_dim`` (or ``action_encoding="sign"`` /
    ``"one-hot"`` with the action index) fix the widths."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, action_dim: int = 1, action_encoding: str = 'raw', alpha: float = 0.05, bonferroni_n: int = 1000, confirm: int = 1, empirical_null: bool = True, features: str = 'linear', log10_threshold: float = 4.0, match_window: int = 30, max_reference_episodes: int = 0, min_episodes: int = 5, min_q: float = 10.0, min_transitions: int = 300, null_margin: float = 0.0, refractory_episodes: int = 0, remember_worlds: int = 0, reset_test: bool = False, ridge: float = 1e-09, rule: str = 'f-test', state_dim: int = 0, target: str = 'delta', var_floor: float = 1e-10) -> "DynamicsResidual": ...
    def update_transitions(
        self, s: npt.ArrayLike, a: npt.ArrayLike, s_next: npt.ArrayLike, episode: Optional[int] = None
    ) -> bool:
        """Feeds one episode's transitions; returns whether a change is declared."""
    def run_transitions(
        self, episode: npt.ArrayLike, s: npt.ArrayLike, a: npt.ArrayLike, s_next: npt.ArrayLike
    ) -> npt.NDArray[np.int64]:
        """Feeds many episodes' transitions; returns the alarms' episode labels."""

class CellResidual(_ById):
    """A detector of environment change for state vectors whose dynamics
    switch with a discrete action and contact flags (``cell-residual``,
    LunarLander's legs): a least-squares model per cell (the action and the
    flag bits of s and s′, ``flag_dims``), and per group of ``group``
    episodes each cell's log upper-quartile absolute residual (``quantile``)
    against the reference groups' (a one-sided prediction t-test), each flag
    pattern's cells also pooled over the actions (``pool``); a change when
    the same cell or pool is anomalous in ``confirm`` groups in a row. Fed like
    :class:`DynamicsResidual`, the action as its index."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, confirm: int = 2, flag_dims: Any = [], group: int = 8, level: float = 1e-06, max_reference_groups: int = 64, min_cell_transitions: int = 500, min_group_transitions: int = 20, min_reference_groups: int = 5, pool: bool = True, quantile: float = 0.75, ridge: float = 1e-09, state_dim: int = 0) -> "CellResidual": ...
    def update_transitions(
        self, s: npt.ArrayLike, a: npt.ArrayLike, s_next: npt.ArrayLike, episode: Optional[int] = None
    ) -> bool:
        """Feeds one episode's transitions; returns whether a change is declared."""
    def run_transitions(
        self, episode: npt.ArrayLike, s: npt.ArrayLike, a: npt.ArrayLike, s_next: npt.ArrayLike
    ) -> npt.NDArray[np.int64]:
        """Feeds many episodes' transitions; returns the alarms' episode labels."""

class TransitionTable(_ById):
    """The count-based detector of environment change for discrete
    observations (``transition-table``): the table of transitions
    (s, a, s′) since the last alarm; an episode is anomalous when its known
    state–action pairs lead to successors never seen (or it starts from a
    first state never seen) more than chance allows, each pair's chance
    being the share of successors it has shown so far (Poisson-binomial
    test). Fed like :class:`DynamicsResidual`; ``action_dim`` is the number
    of action values (1 for a discrete action's index)."""

    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, *, action_dim: int = 1, alpha: float = 0.05, bonferroni_n: int = 1000, confirm: int = 1, initial_state: bool = True, lag_episodes: int = 5, match_window: int = 30, min_episodes: int = 5, min_rate: float = 0.0, min_transitions: int = 200, refractory_episodes: int = 0, remember_worlds: int = 0, state_dim: int = 0) -> "TransitionTable": ...
    def update_transitions(
        self, s: npt.ArrayLike, a: npt.ArrayLike, s_next: npt.ArrayLike, episode: Optional[int] = None
    ) -> bool:
        """Feeds one episode's transitions; returns whether a change is declared."""
    def run_transitions(
        self, episode: npt.ArrayLike, s: npt.ArrayLike, a: npt.ArrayLike, s_next: npt.ArrayLike
    ) -> npt.NDArray[np.int64]:
        """Feeds many episodes' transitions; returns the alarms' episode labels."""

CLASSES: Dict[str, type]
