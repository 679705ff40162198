"""Two-sample statistics of ``nsrl stat``, on NumPy arrays.

Each takes two samples (1-D: one value per sample; 2-D: one row per sample,
one column per dimension) and the command line's options, and returns a
named tuple with the statistic and, where a p-value was asked for
(``permutations`` > 0) or is analytic (Welch), the p-value::

    r = nsrl.stat.mmd(before, after, permutations=200, seed=0)
    r.statistic, r.p_value, r.bandwidth

Float64 arrays are read in place (no copy into Python objects); other
numeric dtypes are converted once; non-numeric input raises ``TypeError``,
non-finite values, wrong shapes and out-of-range options ``ValueError``
with ``nsrl stat``'s messages.
"""

from __future__ import annotations

from typing import Any, Hashable, Iterable, List, NamedTuple, Optional, Sequence, Tuple

from . import _nsrl
from ._checks import count, numeric

__all__ = ["MMDResult", "WassersteinResult", "WelchResult", "mmd", "wasserstein", "welch"]

MAX_PERMUTATIONS = 100_000
"""The most permutations of one test (the command line's limit)."""


class MMDResult(NamedTuple):
    """The result of :func:`mmd`."""

    statistic: float
    """Unbiased MMD² with the RBF kernel."""
    p_value: Optional[float]
    """Permutation p-value (None without permutations)."""
    bandwidth: float
    """The kernel bandwidth σ used."""


class WassersteinResult(NamedTuple):
    """The result of :func:`wasserstein`."""

    statistic: float
    """W_p by exact optimal transport."""
    p_value: Optional[float]
    """Permutation p-value (None without permutations)."""
    order: int
    """The order p."""


class WelchResult(NamedTuple):
    """The result of :func:`welch`."""

    statistic: float
    """The t statistic (positive when mean(a) > mean(b))."""
    p_value: float
    """Two-sided p-value."""
    df: float
    """Welch–Satterthwaite degrees of freedom."""


def _labels(what: str, g: Iterable[Hashable]) -> List[int]:
    """Group labels as ``nsrl stat --groups`` reads a label file: any values,
    numbered by first appearance."""
    ids: dict = {}
    out = []
    for v in g:
        key = v.item() if hasattr(v, "item") else v
        try:
            out.append(ids.setdefault(key, len(ids)))
        except TypeError:
            raise TypeError(f"groups of `{what}`: labels must be hashable, got {type(v).__name__}") from None
    return out


def _groups(groups: Optional[Tuple[Sequence[Hashable], Sequence[Hashable]]]) -> Optional[Tuple[List[int], List[int]]]:
    if groups is None:
        return None
    try:
        ga, gb = groups
    except (TypeError, ValueError):
        raise ValueError("groups takes two label sequences (labels_a, labels_b), one label per row") from None
    return _labels("a", ga), _labels("b", gb)


def mmd(
    a: Any,
    b: Any,
    *,
    bandwidth: Optional[float] = None,
    permutations: int = 0,
    seed: int = 0,
    groups: Optional[Tuple[Sequence[Hashable], Sequence[Hashable]]] = None,
) -> MMDResult:
    """Unbiased MMD² with an RBF kernel exp(−‖x − y‖²/(2σ²)), σ by the median
    heuristic on the pooled sample unless ``bandwidth`` (> 0) is given; with
    ``permutations`` > 0 its permutation p-value (seeded by ``seed``; rows
    with the same ``groups`` label on one side move together).
    ``nsrl stat mmd``."""
    r = _nsrl.mmd(
        numeric("a", a),
        numeric("b", b),
        None if bandwidth is None else float(bandwidth),
        count("permutations", permutations, 0, MAX_PERMUTATIONS),
        count("seed", seed),
        _groups(groups),
    )
    return MMDResult(*r)


def wasserstein(
    a: Any,
    b: Any,
    *,
    order: int = 1,
    permutations: int = 0,
    seed: int = 0,
    groups: Optional[Tuple[Sequence[Hashable], Sequence[Hashable]]] = None,
) -> WassersteinResult:
    """Wasserstein distance W_p (p = ``order``, 1 or 2) between the empirical
    distributions of ``a`` and ``b`` (exact optimal transport, Euclidean
    cost, rows weighted equally); with ``permutations`` > 0 its permutation
    p-value. ``nsrl stat wasserstein``."""
    order = count("order", order, 0, 2**32 - 1)
    r = _nsrl.wasserstein(
        numeric("a", a),
        numeric("b", b),
        order,
        count("permutations", permutations, 0, MAX_PERMUTATIONS),
        count("seed", seed),
        _groups(groups),
    )
    return WassersteinResult(r[0], r[1], order)


def welch(a: Any, b: Any) -> WelchResult:
    """Welch's unequal-variance t-test, two-sided (as
    ``scipy.stats.ttest_ind(a, b, equal_var=False)``). ``nsrl stat welch``."""
    return WelchResult(*_nsrl.welch(numeric("a", a), numeric("b", b)))
