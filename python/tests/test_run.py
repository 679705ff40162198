"""nsrl.run / nsrl.run_preset: the same summaries as `nsrl run`."""

from __future__ import annotations

import json

import pytest

import nsrl

CFG = {
    "name": "tiny",
    "env": "cartpole-ns",
    "episodes": 40,
    "seeds": 1,
    "methods": ["ppo", "darl"],
    "env_overrides": {
        "schedule": {"unit": "episodes", "change_points": [20], "stages": [{"gravity": 9.8}, {"gravity": 20.0}]}
    },
}

TOML = """name = "tiny"
env = "cartpole-ns"
episodes = 40
seeds = 1
methods = ["ppo", "darl"]

[env_overrides.schedule]
unit = "episodes"
change_points = [20]
stages = [{ gravity = 9.8 }, { gravity = 20.0 }]
"""

# Timing fields differ from run to run.
VOLATILE = {"wall_s", "steps_per_s", "wall_s_per_run", "time_vs_ppo", "out"}


def _stable(s):
    if isinstance(s, dict):
        return {k: _stable(v) for k, v in s.items() if k not in VOLATILE}
    if isinstance(s, list):
        return [_stable(v) for v in s]
    return s


def test_run_equals_the_cli(cli, tmp_path):
    got = nsrl.run(CFG, out=tmp_path / "py", jobs=1)
    assert got["out"] == str(tmp_path / "py")
    assert [m["method"] for m in got["methods"]] == ["ppo", "darl"]
    assert got["change_points"] == [20] and got["episodes"] == 40
    assert len(got["methods"][0]["returns"][0]) == 40
    f = tmp_path / "tiny.toml"
    f.write_text(TOML)
    cli.call(["run", str(f), "--out", str(tmp_path / "cli"), "--jobs", "1"])
    with open(tmp_path / "cli" / "summary.json") as fh:
        want = json.load(fh)
    assert _stable(got) == _stable(want)
    # TOML text and a file path give the same.
    assert _stable(nsrl.run(TOML, out=tmp_path / "text", jobs=1)) == _stable(want)
    assert _stable(nsrl.run(str(f), out=tmp_path / "path", jobs=1)) == _stable(want)
    assert (tmp_path / "py" / "report.md").exists()


def test_run_preset_equals_the_cli(cli, tmp_path):
    got = nsrl.run_preset("chapter3-cartpole", seeds=1, episodes=30, methods=["ppo"], out=tmp_path / "py", jobs=1)
    cli.call(
        [
            "run",
            "--preset",
            "chapter3-cartpole",
            "--seeds",
            "1",
            "--episodes",
            "30",
            "--methods",
            "ppo",
            "--out",
            str(tmp_path / "cli"),
            "--jobs",
            "1",
        ]
    )
    with open(tmp_path / "cli" / "summary.json") as fh:
        want = json.load(fh)
    assert _stable(got) == _stable(want)
    assert got["methods"][0]["method"] == "ppo"
    assert any("not scored" in n or "budget" in n.lower() for n in got["notes"])


def test_bad_configs_raise_the_cli_message(cli, tmp_path):
    with pytest.raises(ValueError, match="unknown field `bogus`"):
        nsrl.run(dict(CFG, bogus=1), out=tmp_path / "a")
    with pytest.raises(ValueError, match="unknown method 'nope'; known methods: ppo"):
        nsrl.run(dict(CFG, methods=["nope"]), out=tmp_path / "b")
    f = tmp_path / "bad.toml"
    f.write_text(TOML.replace("episodes = 40", "episodes = 5"))
    err = cli.error(["run", str(f), "--out", str(tmp_path / "c")])
    with pytest.raises(ValueError) as e:
        nsrl.run(str(f), out=tmp_path / "d")
    assert str(e.value) in err and "episodes" in str(e.value)
    with pytest.raises(ValueError, match="unknown preset|no preset|known"):
        nsrl.run_preset("nope")
    with pytest.raises(ValueError, match="is not part of experiment"):
        nsrl.run_preset("chapter3-cartpole", methods=["restart-oracle"], episodes=20, out=tmp_path / "e")
    with pytest.raises(ValueError, match="TOML has no null"):
        nsrl.run(dict(CFG, tolerance=None), out=tmp_path / "f")
    with pytest.raises(ValueError, match="jobs"):
        nsrl.run(CFG, out=tmp_path / "g", jobs=0)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    names = [p[0] for p in nsrl.presets()]
    assert "chapter3-cartpole" in names
