"""The maps Chapter 4's ViZDoom scenarios edit (``nsrl_gym.vizdoom_ns``):
deadly_corridor with 6, 5 and 4 enemies (counted in the running game), and
health_gathering's new rooms (other wall texture, other medkit sprite, the
same medkit)."""

from __future__ import annotations

import os
import sys
from collections import Counter

import pytest

from conftest import ROOT

vzd = pytest.importorskip("vizdoom")
omg = pytest.importorskip("omg")
# The bridge's environments live beside the nsrl package (the bridge puts
# this folder on the worker's path; the tests do the same).
sys.path.insert(0, str(ROOT / "python"))

from nsrl_gym.vizdoom_ns import MONSTERS, TASKS, VizdoomNSEnv, _edited  # noqa: E402


def _objects(cfg, wad_path):
    g = vzd.DoomGame()
    g.load_config(os.path.join(vzd.scenarios_path, cfg))
    g.set_doom_scenario_path(wad_path)
    g.set_window_visible(False)
    g.set_objects_info_enabled(True)
    g.init()
    try:
        g.new_episode()
        return Counter(o.name for o in g.get_state().objects)
    finally:
        g.close()


def _path(wad, edit):
    return _edited(vzd, wad, edit) if edit else os.path.join(vzd.scenarios_path, wad)


def test_corridor_variants_have_6_5_and_4_enemies():
    cfg, variants = TASKS["corridor"]
    enemies = []
    for wad, edit in variants:
        c = _objects(cfg, _path(wad, edit))
        enemies.append(sum(c[n] for n in ("Zombieman", "ShotgunGuy", "ChaingunGuy")))
        assert c["GreenArmor"] == 1 and c["DoomPlayer"] == 1
    assert enemies == [6, 5, 4]
    assert MONSTERS == {3004, 9, 65}


def test_health_rooms_change_walls_and_medkit_look_only():
    _, variants = TASKS["health"]
    iwad = omg.WAD(os.path.join(os.path.dirname(vzd.__file__), "freedoom2.wad"))
    for wad, edit in variants[1:]:
        w = omg.WAD(_path(wad, edit))
        text = w.udmfmaps["MAP01"]["TEXTMAP"].data.decode("latin-1")
        old, new = edit["walls"]
        assert f'"{new}"' in text and f'"{old}"' not in text
        assert w.sprites["MEDIA0"].data == iwad.sprites[edit["medkit_sprite"]].data
    # The same pick-up: the medkits still heal (the episode's reward and length
    # under one fixed action sequence are the original's).
    runs = []
    for v in range(3):
        env = VizdoomNSEnv(task="health", scenario=v)
        env.reset(seed=4)
        total, n = 0.0, 0
        while True:
            _, r, term, trunc, _ = env.step(2)  # MOVE_FORWARD
            total, n = total + r, n + 1
            if term or trunc:
                break
        env.close()
        runs.append((total, n))
    assert runs[0] == runs[1] == runs[2]


def test_unknown_task_and_scenario_are_refused():
    with pytest.raises(ValueError, match="allowed: basic, health, corridor, defend"):
        VizdoomNSEnv(task="maze")
    with pytest.raises(ValueError, match="outside 0..1"):
        VizdoomNSEnv(task="defend", scenario=2)
