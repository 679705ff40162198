"""Change detectors, river-style, implemented in Rust (nsrl-detect).

Every detector of ``nsrl detect --list`` is a class here, built from keyword
options with the command line's names, defaults, checks and messages
(a bad option raises ``ValueError``)::

    import nsrl.detect
    d = nsrl.detect.PageHinkley(delta=0.5, threshold=10)
    for t, x in enumerate(stream):
        if d.update(x):              # or: d.drift_detected
            print("change at", t)

    alarms = nsrl.detect.ADWIN().run(stream)   # batch: alarm indices

Per-row detectors (``structure == "per-row"``) take one number, or one 1-D
row, per :meth:`Detector.update`. Per-episode detectors (``mmd``,
``behaviour-w1``, ``surprise-welch``, ``dynamics-residual``, ``cell-residual``,
``transition-table``) take one
episode's rows per update (a 2-D array, without the episode column).
:meth:`Detector.run` reads a whole array exactly as ``nsrl detect --input``
reads a CSV file (with the episode index in column 0 for per-episode
detectors) and gives the same alarms. State carries over between calls.
"""

from __future__ import annotations

import json
import keyword
from typing import Any, ClassVar, Dict, List, NamedTuple, Optional

import numpy as np

from . import _nsrl
from ._checks import count, numeric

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
    """Row index (from 0) of the update that raised it (per-episode
    detectors: the episode's last row)."""
    episode: Optional[int]
    """The episode label, for per-episode detectors."""
    p_value: Optional[float]
    """The p-value of the update's test, for detectors that test."""
    score: Optional[float]
    """The detector's statistic at that update."""
    extent: Optional[float]
    """How big the change looks (detector-specific)."""


def list_detectors() -> List[Dict[str, Any]]:
    """Every detector as ``nsrl detect --list`` shows it: ``id``,
    ``summary``, ``rows``, ``structure`` and ``defaults`` (every option with
    its default value)."""
    return json.loads(_nsrl.list_detectors_json())


class Detector(_nsrl.Detector):
    """Any detector by its command-line id: ``Detector("cusum", h=5)``.

    ``seed`` seeds the detector's randomness (permutations, subsampling);
    every other keyword is an option of ``nsrl detect --set``.
    """

    def __new__(cls, id: str, seed: int = 0, **options: Any) -> "Detector":
        # An option named like a Python keyword (bocpd's `lambda`) is given
        # with a trailing underscore: BOCPD(lambda_=500).
        opts = {k[:-1] if k.endswith("_") and keyword.iskeyword(k[:-1]) else k: v for k, v in options.items()}
        return super().__new__(cls, id, opts, count("seed", seed))

    def alarms(self, x: Any) -> List[Alarm]:
        """Runs the detector over ``x`` (as :meth:`run`) and returns every
        alarm with its p-value, score and extent."""
        return [Alarm(*a) for a in self.run_alarms(x)]

    @property
    def options(self) -> Dict[str, Any]:
        """The options given (defaults not included)."""
        return json.loads(self.options_json)

    @property
    def defaults(self) -> Dict[str, Any]:
        """Every option of this detector with its default value."""
        return _DEFAULTS[self.id]

    def __repr__(self) -> str:
        args = [f"{k}={v!r}" for k, v in self.options.items()]
        if not isinstance(self, _ById):
            args.insert(0, repr(self.id))
        return f"{type(self).__name__}({', '.join(args)})"


_DEFAULTS: Dict[str, Dict[str, Any]] = {d["id"]: d["defaults"] for d in list_detectors()}


class _ById(Detector):
    ID: ClassVar[str] = ""

    def __new__(cls, seed: int = 0, **options: Any) -> "_ById":
        return Detector.__new__(cls, cls.ID, seed=seed, **options)


class PolicyDistance(_ById):
    """DARL's policy detector: d_c outside mean ± k·sd of the last S values
    (``policy-distance``; one number per update)."""

    ID = "policy-distance"


class MMD(_ById):
    """DARL's episodic detector: MMD² permutation test, last ``window``
    episodes against the ``window`` before (``mmd``; one episode's states
    per update)."""

    ID = "mmd"


class BehaviourW1(_ById):
    """BADA's behaviour detector: W1 permutation test between consecutive
    updates' embeddings (``behaviour-w1``; one update's embeddings per
    update)."""

    ID = "behaviour-w1"


class SurpriseWelch(_ById):
    """FDA's surprise detector: Welch's t-test between consecutive updates'
    surprise (``surprise-welch``; one update's surprise values per update)."""

    ID = "surprise-welch"


class BOCPD(_ById):
    """LLCD's Bayesian online change-point detection (Normal-Gamma,
    Student-t) with a MAP run-length rule (``bocpd``; one vector per
    update). The hazard option ``lambda`` is spelt ``lambda_`` here."""

    ID = "bocpd"


class CRLUnsup(_ById):
    """CRL-Unsup: short minus long moving average of reward below a
    threshold (``crl-unsup``; one reward per update)."""

    ID = "crl-unsup"


class ODCP(_ById):
    """ODCP: Dirichlet likelihood-ratio change test on compositional data,
    growing window (``odcp``; one vector per update)."""

    ID = "odcp"


class WMMD(_ById):
    """WMMD: weighted-MMD permutation test, recent window against the one
    before (``wmmd``; one vector per update)."""

    ID = "wmmd"


class PermKL(_ById):
    """Permutation-KL: k-NN KL estimate permutation test, recent window
    against the one before (``perm-kl``; one vector per update)."""

    ID = "perm-kl"


class CUSUM(_ById):
    """Two-sided CUSUM against a warm-up reference (``cusum``; one number
    per update)."""

    ID = "cusum"


class PageHinkley(_ById):
    """The Page-Hinkley test with river's semantics (``page-hinkley``; one
    number per update): the same alarms as ``river.drift.PageHinkley``."""

    ID = "page-hinkley"


class ADWIN(_ById):
    """ADWIN adaptive windowing with river's semantics (``adwin``; one
    number per update): the same alarms as ``river.drift.ADWIN``."""

    ID = "adwin"


def _transition_rows(s: Any, a: Any, s_next: Any) -> np.ndarray:
    s2 = numeric("s", s)
    a2 = numeric("a", a)
    n2 = numeric("s_next", s_next)
    s2, a2, n2 = (m.reshape(-1, 1) if m.ndim == 1 else m for m in (s2, a2, n2))
    if not (len(s2) == len(a2) == len(n2)):
        raise ValueError(
            f"bad input: s, a and s_next must have the same number of rows, got {len(s2)}, {len(a2)} and {len(n2)}"
        )
    return np.hstack([s2, a2, n2])


class _Transitions(_ById):
    """A detector fed an agent's transitions, one episode per update."""

    def update_transitions(self, s: Any, a: Any, s_next: Any, episode: Optional[int] = None) -> bool:
        """Feeds one episode's transitions (``s``: (T, state_dim), ``a``:
        (T,) or (T, action_dim), ``s_next``: (T, state_dim)); returns whether
        a change is declared at this episode."""
        return self.update(_transition_rows(s, a, s_next), episode)

    def run_transitions(self, episode: Any, s: Any, a: Any, s_next: Any) -> np.ndarray:
        """Feeds many episodes' transitions (``episode``: the label of each
        row, increasing, each episode contiguous) and returns the episode
        labels of the alarms, as ``nsrl detect`` on rows
        ``episode, s..., a..., s'...``."""
        rows = _transition_rows(s, a, s_next)
        ep = numeric("episode", episode, max_ndim=1)
        if len(ep) != len(rows):
            raise ValueError(f"bad input: {len(ep)} episode labels for {len(rows)} transitions")
        return self.run(np.column_stack([ep, rows]))


class DynamicsResidual(_Transitions):
    """A model-based detector of environment change (``dynamics-residual``):
    a one-step dynamics model (s, a) → s′ fitted on the transitions since
    the last alarm; each new episode's residuals are tested against it.

    Feed it an agent's own transitions, one episode per update:
    :meth:`update_transitions` (``s``, ``a``, ``s_next`` arrays of one
    episode) or :meth:`run_transitions` (many episodes, with their labels).
    ``state_dim`` and ``action_dim`` (or ``action_encoding="sign"`` /
    ``"one-hot"`` with the action index) fix the widths.
    """

    ID = "dynamics-residual"


class CellResidual(_Transitions):
    """A detector of environment change for state vectors whose dynamics
    switch with a discrete action and contact flags (``cell-residual``,
    LunarLander's legs): a least-squares model per cell (the action and the
    flag bits of s and s′, ``flag_dims``), and per group of ``group``
    episodes each cell's log upper-quartile absolute residual (``quantile``)
    against the reference groups' (a one-sided prediction t-test), each flag
    pattern's cells also pooled over the actions (``pool``); a change when
    the same cell or pool is anomalous in ``confirm`` groups in a row. Fed like
    :class:`DynamicsResidual`, the action as its index.
    """

    ID = "cell-residual"


class TransitionTable(_Transitions):
    """The count-based detector of environment change for discrete
    observations (``transition-table``): the table of transitions
    (s, a, s′) since the last alarm; an episode is anomalous when its known
    state–action pairs lead to successors never seen (or it starts from a
    first state never seen) more than chance allows, each pair's chance
    being the share of successors it has shown so far (Poisson-binomial
    test). Fed like :class:`DynamicsResidual`; ``action_dim`` is the number
    of action values (1 for a discrete action's index).
    """

    ID = "transition-table"


CLASSES: Dict[str, type] = {
    c.ID: c
    for c in (
        PolicyDistance,
        MMD,
        BehaviourW1,
        SurpriseWelch,
        BOCPD,
        CRLUnsup,
        ODCP,
        WMMD,
        PermKL,
        CUSUM,
        PageHinkley,
        ADWIN,
        DynamicsResidual,
        CellResidual,
        TransitionTable,
    )
}
"""The class of each command-line id."""
