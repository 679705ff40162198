"""nsrl.stat against SciPy, POT, a NumPy MMD and the `nsrl stat` CLI."""

from __future__ import annotations

import math

import numpy as np
import ot
import pytest
from scipy import stats
from scipy.spatial.distance import cdist, pdist

import nsrl.stat as S

rng = np.random.default_rng(20261215)


def mmd2_numpy(x, y, sigma=None):
    """Unbiased MMD² with exp(-d²/(2σ²)), σ the median pairwise distance of
    the pooled sample (NumPy's median) unless given."""
    if sigma is None:
        sigma = float(np.median(pdist(np.vstack([x, y]))))
    k = lambda a, b: np.exp(-cdist(a, b, "sqeuclidean") / (2 * sigma**2))  # noqa: E731
    kxx, kyy, kxy = k(x, x), k(y, y), k(x, y)
    n, m = len(x), len(y)
    return (kxx.sum() - np.trace(kxx)) / (n * (n - 1)) + (kyy.sum() - np.trace(kyy)) / (
        m * (m - 1)
    ) - 2 * kxy.mean(), sigma


def wasserstein_pot(x, y, p):
    cost = cdist(x, y, "euclidean" if p == 1 else "sqeuclidean")
    w = ot.emd2(np.full(len(x), 1 / len(x)), np.full(len(y), 1 / len(y)), cost)
    return w if p == 1 else math.sqrt(w)


SAMPLES = [
    (rng.normal(0, 1, (40, 3)), rng.normal(0.5, 1.2, (50, 3))),
    (rng.normal(0, 1, (25, 1)), rng.normal(0, 1, (25, 1))),
    (rng.uniform(-2, 2, (30, 5)), rng.normal(0, 1, (20, 5))),
]


@pytest.mark.parametrize("i", range(len(SAMPLES)))
def test_mmd_equals_numpy(i):
    x, y = SAMPLES[i]
    want, sigma = mmd2_numpy(x, y)
    r = S.mmd(x, y)
    assert r.p_value is None
    assert r.bandwidth == pytest.approx(sigma, rel=1e-12)
    assert r.statistic == pytest.approx(want, rel=1e-9, abs=1e-12)
    want2, _ = mmd2_numpy(x, y, sigma=0.7)
    assert S.mmd(x, y, bandwidth=0.7).statistic == pytest.approx(want2, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("i", range(len(SAMPLES)))
@pytest.mark.parametrize("order", [1, 2])
def test_wasserstein_equals_pot(i, order):
    x, y = SAMPLES[i]
    r = S.wasserstein(x, y, order=order)
    assert r.order == order and r.p_value is None
    assert r.statistic == pytest.approx(wasserstein_pot(x, y, order), rel=1e-9)


def test_one_dimensional_wasserstein_equals_scipy():
    x, y = rng.normal(0, 1, 30), rng.normal(1, 2, 30)
    assert S.wasserstein(x, y).statistic == pytest.approx(stats.wasserstein_distance(x, y), rel=1e-9)


@pytest.mark.parametrize("na,nb,shift", [(10, 12, 0.5), (5, 40, -1.0), (64, 64, 0.1)])
def test_welch_equals_scipy(na, nb, shift):
    a, b = rng.normal(0, 1, na), rng.normal(shift, 2, nb)
    want = stats.ttest_ind(a, b, equal_var=False)
    r = S.welch(a, b)
    assert r.statistic == pytest.approx(want.statistic, rel=1e-12)
    assert r.p_value == pytest.approx(want.pvalue, rel=1e-9)
    assert r.df == pytest.approx(want.df, rel=1e-12)
    # A column vector and a list read the same.
    assert S.welch(a[:, None], list(b)) == r


def test_permutation_tests_equal_the_cli(cli, tmp_path):
    x, y = SAMPLES[0]
    fa, fb = cli.csv(x), cli.csv(y)
    ga, gb = np.repeat(np.arange(8), 5), np.repeat(np.arange(10), 5)
    pa, pb = tmp_path / "ga.txt", tmp_path / "gb.txt"
    pa.write_text("\n".join(f"g{v}" for v in ga) + "\n")
    pb.write_text("\n".join(f"h{v}" for v in gb) + "\n")
    for perms, seed in [(99, 0), (200, 3)]:
        want = cli.run(
            ["stat", "mmd", "--a", str(fa), "--b", str(fb), "--permutations", str(perms), "--seed", str(seed)]
        )[0]
        r = S.mmd(x, y, permutations=perms, seed=seed)
        assert (r.statistic, r.p_value, r.bandwidth) == (want["statistic"], want["p_value"], want["bandwidth"])
        want = cli.run(
            [
                "stat",
                "wasserstein",
                "--a",
                str(fa),
                "--b",
                str(fb),
                "--order",
                "2",
                "--permutations",
                str(perms),
                "--seed",
                str(seed),
            ]
        )[0]
        r = S.wasserstein(x, y, order=2, permutations=perms, seed=seed)
        assert (r.statistic, r.p_value) == (want["statistic"], want["p_value"])
    groups = ["--groups", f"{pa},{pb}"]
    want = cli.run(["stat", "mmd", "--a", str(fa), "--b", str(fb), "--permutations", "100", *groups])[0]
    r = S.mmd(x, y, permutations=100, groups=([f"g{v}" for v in ga], [f"h{v}" for v in gb]))
    assert (r.statistic, r.p_value) == (want["statistic"], want["p_value"])
    want = cli.run(["stat", "welch", "--a", str(cli.csv(x[:, 0])), "--b", str(cli.csv(y[:, 0]))])[0]
    r = S.welch(x[:, 0], y[:, 0])
    assert (r.statistic, r.p_value, r.df) == (want["statistic"], want["p_value"], want["df"])


def test_a_shift_is_significant_and_no_shift_is_not():
    a = rng.normal(0, 1, (60, 2))
    assert S.mmd(a, rng.normal(1.0, 1, (60, 2)), permutations=199, seed=1).p_value == pytest.approx(1 / 200)
    assert S.mmd(a, rng.normal(0, 1, (60, 2)), permutations=199, seed=1).p_value > 0.05


def test_bad_input_raises_the_cli_message(cli, tmp_path):
    x, y = SAMPLES[0]
    fa, fb = cli.csv(x), cli.csv(y[:, :2])
    with pytest.raises(ValueError) as e:
        S.mmd(x, y[:, :2])
    assert "mismatched dimensions: `a` has 3 columns, `b` has 2" == str(e.value)
    assert "mismatched dimensions" in cli.error(["stat", "mmd", "--a", str(fa), "--b", str(fb)])
    with pytest.raises(ValueError) as e:
        S.mmd(x, y, bandwidth=-1)
    assert str(e.value) in cli.error(["stat", "mmd", "--a", str(fa), "--b", str(fa), "--bandwidth", "-1"]).replace(
        "--bandwidth", "bandwidth"
    )
    with pytest.raises(ValueError) as e:
        S.wasserstein(x, y, order=3)
    assert str(e.value) in cli.error(["stat", "wasserstein", "--a", str(fa), "--b", str(fa), "--order", "3"]).replace(
        "--order", "order"
    )
    with pytest.raises(ValueError, match="0..=100000"):
        S.mmd(x, y, permutations=100_001)
    with pytest.raises(ValueError, match="0..=100000"):
        S.mmd(x, y, permutations=-1)
    with pytest.raises(TypeError, match="permutations must be an int"):
        S.mmd(x, y, permutations=1.5)
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"`a`: row 3 column 2: `NaN` is not a finite number"):
        S.mmd(bad, y)
    with pytest.raises(ValueError, match="not a finite number"):
        S.welch(np.array([1.0, np.inf, 2.0]), np.array([1.0, 2.0]))
    with pytest.raises(TypeError, match="dtype"):
        S.mmd(np.array([["a"], ["b"]]), y)
    with pytest.raises(TypeError, match="dtype complex"):
        S.welch(np.array([1j, 2j]), np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="shape"):
        S.mmd(np.zeros((2, 2, 2)), y)
    with pytest.raises(ValueError, match="empty input"):
        S.mmd(np.zeros((0, 3)), y)
    with pytest.raises(ValueError, match="welch takes one column per sample, got 3"):
        S.welch(x, y)
    with pytest.raises(ValueError, match="at least 2"):
        S.welch([1.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="group labels for 40 data rows"):
        S.mmd(x, y, permutations=10, groups=([0] * 39, [0] * 50))
    with pytest.raises(ValueError, match="two label sequences"):
        S.mmd(x, y, permutations=10, groups=[1, 2, 3])
