"""nsrl.detect against the `nsrl detect` command line and river."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
import river
from river import drift

import nsrl.detect as D
from streams import cases, scalar

CASES = cases()


def test_every_detector_of_the_cli_has_a_class(cli):
    out = subprocess.run([cli.exe, "detect", "--list"], capture_output=True, text=True, check=True).stdout
    cli_ids = [line.strip() for line in out.splitlines() if line and not line.startswith(" ")]
    assert len(cli_ids) == 15
    assert [d["id"] for d in D.list_detectors()] == cli_ids
    assert sorted(D.CLASSES) == sorted(cli_ids)
    assert sorted(c[0] for c in CASES) == sorted(cli_ids)
    for id_, cls in D.CLASSES.items():
        d = cls()
        assert d.id == id_ and isinstance(d, D.Detector)
        assert d.defaults == next(x["defaults"] for x in D.list_detectors() if x["id"] == id_)


@pytest.mark.parametrize("id_,options,x,change", CASES, ids=[c[0] for c in CASES])
def test_batch_alarms_equal_the_cli(cli, id_, options, x, change):
    want = cli.detect(id_, x, options)
    assert want, f"{id_}: the test stream must raise an alarm"
    # The first alarm at or after the change comes within a short delay.
    assert any(change <= t <= change + 60 for t in want), (id_, want)
    got = D.CLASSES[id_](**options).run(x)
    assert got.dtype == np.int64
    assert got.tolist() == want
    # The generic constructor is the same detector.
    assert D.Detector(id_, **options).run(x).tolist() == want
    # alarms() carries the same times with the decision's numbers.
    al = D.CLASSES[id_](**options).alarms(x)
    assert [a.episode if a.episode is not None else a.t for a in al] == want


@pytest.mark.parametrize("id_,options,x,change", CASES, ids=[c[0] for c in CASES])
def test_river_style_updates_equal_the_batch(id_, options, x, change):
    d = D.CLASSES[id_](**options)
    want = D.CLASSES[id_](**options).run(x).tolist()
    got = []
    if d.structure == "per-row":
        for t, row in enumerate(x):
            v = float(row) if np.ndim(row) == 0 else row
            fired = d.update(v)
            assert fired == d.drift_detected
            if fired:
                got.append(t)
        assert d.n_updates == len(x)
    else:
        labels = x[:, 0].astype(int)
        for e in np.unique(labels):
            if d.update(x[labels == e, 1:], episode=int(e)):
                got.append(int(e))
    assert got == want


def test_state_carries_over_between_runs():
    x = scalar(21)
    whole = D.PageHinkley(delta=0.5, threshold=10).run(x).tolist()
    d = D.PageHinkley(delta=0.5, threshold=10)
    first = d.run(x[:310]).tolist()
    second = (d.run(x[310:]) + 310).tolist()
    assert first + second == whole and whole
    d.reset()
    assert d.n_updates == 0 and d.run(x).tolist() == whole


def test_dynamics_residual_transitions_api():
    x = next(c[2] for c in CASES if c[0] == "dynamics-residual")
    opts = {"state_dim": 1, "action_dim": 1}
    want = D.DynamicsResidual(**opts).run(x).tolist()
    assert want == [8]
    ep, s, a, s2 = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    assert D.DynamicsResidual(**opts).run_transitions(ep, s, a, s2).tolist() == want
    d = D.DynamicsResidual(**opts)
    got = [int(e) for e in np.unique(ep) if d.update_transitions(s[ep == e], a[ep == e], s2[ep == e])]
    assert got == want
    assert d.score is not None and d.p_value is not None
    with pytest.raises(ValueError, match="same number of rows"):
        d.update_transitions(s[:5], a[:4], s2[:5])
    with pytest.raises(ValueError, match="columns"):
        d.update_transitions(np.zeros((5, 2)), a[:5], np.zeros((5, 2)))


# river: Page-Hinkley and ADWIN.

RIVER_PH = {"min_instances": 30, "delta": 0.005, "threshold": 50.0, "alpha": 1 - 0.0001, "mode": "both"}


def _river_alarms(det, x):
    out = []
    for t, v in enumerate(x):
        det.update(float(v))
        if det.drift_detected:
            out.append(t)
    return out


def test_page_hinkley_alarms_where_river_does(river_streams):
    n_alarms = 0
    for s in river_streams["streams"]:
        x = np.array(s["x"])
        got = D.PageHinkley(**RIVER_PH).run(x).tolist()
        assert got == s["page_hinkley"], s["name"]  # committed river 0.27 / 0.21
        assert got == _river_alarms(drift.PageHinkley(**RIVER_PH), x), s["name"]  # river installed now
        n_alarms += len(got)
    # Fresh seeded streams with other options, against river installed now.
    for seed, opts in enumerate(
        [
            {"delta": 0.5, "threshold": 10.0, "mode": "down"},
            {"delta": 0.1, "threshold": 20.0, "mode": "up", "min_instances": 10},
        ]
    ):
        x = -scalar(100 + seed) if opts["mode"] == "up" else scalar(100 + seed)
        got = D.PageHinkley(**opts).run(x).tolist()
        assert got and got == _river_alarms(drift.PageHinkley(**opts), x), opts
        n_alarms += len(got)
    assert n_alarms > 3


def test_adwin_alarms_where_river_does(river_streams):
    for s in river_streams["streams"]:
        x = np.array(s["x"])
        got = D.ADWIN().run(x).tolist()
        # nsrl ports river <= 0.21's ADWIN (committed alarm indices).
        assert got == s["adwin_river_0_21_0"], s["name"]
        live = _river_alarms(drift.ADWIN(), x)
        # river 0.27 rewrote ADWIN in Rust; it cuts earlier on some of these
        # streams (committed as `adwin`). Where both versions agree, so must we.
        if river.__version__ == river_streams["versions"]["river"]:
            assert live == s["adwin"], s["name"]
        if s["adwin"] == s["adwin_river_0_21_0"]:
            assert got == live, s["name"]
    assert any(s["adwin"] == s["adwin_river_0_21_0"] and s["adwin"] for s in river_streams["streams"])


# Bad input: the CLI's messages, never a crash.

BAD_OPTIONS = [
    ("page-hinkley", {"nope": 1}, "nope=1", "unknown field `nope`"),
    ("cusum", {"h": -1}, "h=-1", "invalid value for `h`"),
    ("cusum", {"h": "abc"}, "h=abc", "allowed: a number"),
    ("mmd", {"window": -3}, "window=-3", "non-negative integer"),
    ("adwin", {"delta": 2.0}, "delta=2.0", "`delta`"),
]


@pytest.mark.parametrize("id_,options,set_arg,fragment", BAD_OPTIONS)
def test_bad_options_raise_the_cli_message(cli, tmp_path, id_, options, set_arg, fragment):
    with pytest.raises(ValueError) as e:
        D.CLASSES[id_](**options)
    msg = str(e.value)
    assert fragment in msg
    p = tmp_path / "x.csv"
    p.write_text("1\n2\n")
    err = cli.error(["detect", "--detector", id_, "--set", set_arg, "--input", str(p)])
    assert msg in err, (msg, err)


def test_unknown_detector_and_bad_values():
    with pytest.raises(ValueError, match="unknown detector `nope`.*dynamics-residual"):
        D.Detector("nope")
    with pytest.raises(ValueError, match="not a finite number"):
        D.PageHinkley(threshold=float("nan"))
    with pytest.raises(TypeError, match="option `threshold`"):
        D.PageHinkley(threshold=object())
    with pytest.raises(ValueError, match="seed"):
        D.PageHinkley(seed=-1)
    with pytest.raises(TypeError, match="seed"):
        D.PageHinkley(seed=1.5)


def test_bad_input_raises_and_the_detector_survives():
    d = D.PageHinkley()
    assert d.update(0.0) is False
    with pytest.raises(ValueError, match=r"row t=1, column 1: not a finite number"):
        d.update(float("nan"))
    with pytest.raises(TypeError, match="dtype <U"):
        d.update("abc")
    with pytest.raises(TypeError, match="dtype"):
        d.run(np.array(["a", "b"]))
    with pytest.raises(ValueError, match="not a finite number"):
        d.run(np.array([0.0, np.inf]))
    with pytest.raises(ValueError, match="expected 1 columns|expects 1"):
        d.update(np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        d.run(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="empty input"):
        d.run(np.zeros(0))
    with pytest.raises(ValueError):
        d.update(np.zeros((2, 1)))
    assert d.update(0.0) is False  # still usable
    b = D.BOCPD()
    b.update([0.0, 1.0])
    with pytest.raises(ValueError, match="expects 2"):
        b.update([0.0, 1.0, 2.0])
    m = D.MMD()
    m.update(np.zeros((5, 2)), episode=3)
    with pytest.raises(ValueError, match="episode index 2 after episode 3"):
        m.update(np.zeros((5, 2)), episode=2)
    with pytest.raises(ValueError, match="at least one row"):
        m.update(np.zeros((0, 2)))
    with pytest.raises(ValueError, match="episode index 1.5 is not an integer"):
        D.MMD().run(np.array([[1.5, 0.0, 0.0]]))
    # NumPy scalars and 0-d arrays are numbers.
    ph = D.PageHinkley(delta=0.5, threshold=10)
    vals = [np.float32(0.0), np.int64(0), np.array(0.0), np.float64(0.0)]
    assert [ph.update(v) for v in vals] == [False] * 4 and ph.n_updates == 4
    # Integer and float32 arrays are converted, not refused.
    assert D.CUSUM().run(np.r_[np.zeros(100, dtype=np.int64), np.full(100, 5, dtype=np.int64)]).tolist()
    assert D.CUSUM().run(np.r_[np.zeros(100), np.full(100, 5.0)].astype(np.float32)).tolist()
