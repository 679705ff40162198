"""``nsrl_gym/VizdoomNS-v0``: ViZDoom scenarios with hidden changes (thesis
§3.4.1, §4.4.1, §5.4).

Headless ViZDoom (``vizdoom`` package), frame skip 12 (each step repeats the
action for 12 tics, §4.4.1), one button per action.  ``task`` picks the
scenario family; the hidden parameter ``scenario`` picks its variant (the
game is restarted with the variant's map at the next ``reset``):

* ``basic`` (default; MOVE_LEFT, MOVE_RIGHT, ATTACK): 0 = ``simpler_basic.wad``
  (high-contrast textures), 1 = ``basic.wad`` (the original, darker textures);
* ``health`` (``health_gathering``; TURN_LEFT, TURN_RIGHT, MOVE_FORWARD):
  0 = the original; 1 and 2 = new rooms: the walls' texture replaced
  (GSTONE1 -> BRICK12, -> BIGBRIK1) and the medkits drawn with another
  sprite (the stimpack's, the soul sphere's, from ``freedoom2.wad``) — the
  medkit is still a medkit (same pick-up, same health), only its look and
  the walls change, as §4.4.1 describes;
* ``corridor`` (``deadly_corridor``, 7 buttons): 0, 1, 2 = 6, 5, 4 enemies
  (§5.4: "reducing the number of enemies from 6 to 5 and 4"); the removed
  ones are the last monsters of the map's thing list;
* ``defend`` (TURN_LEFT, TURN_RIGHT, ATTACK): 0 = ``defend_the_line``,
  1 = ``defend_the_center``.

The edited maps (``health``, ``corridor``) are written once into a cache
folder by the ``omgifol`` WAD library (their UDMF TEXTMAP edited, a sprite
lump added); nothing is post-processed on the screen.  A second hidden
parameter, ``light`` in [0.1, 1], scales the rendered screen's brightness
(ViZDoom exposes no sector-light control for these maps, so the darker
light level of Fig. 3.4 / 5.3 is rendered as a dimmer screen).

Observations: the screen downscaled (nearest neighbour) to ``height`` x
``width`` (default 64 x 80, sizes a strided conv divides evenly), ``uint8``
H x W x C with C = 1 (``grey=True``, default) or 3 (RGB).  ``terminated`` when
the monster dies or the player does; ``truncated`` when the scenario's
300-tic timeout ends the episode.
"""

import hashlib
import os
import re
import tempfile

import gymnasium as gym
import numpy as np
from gymnasium import spaces

SCENARIOS = ("simpler_basic.wad", "basic.wad")

# task -> (config file, one entry per variant: (wad, edit)), edit being None
# (the shipped map) or what _edited() changes.
TASKS = {
    "basic": ("basic.cfg", [("simpler_basic.wad", None), ("basic.wad", None)]),
    "health": (
        "health_gathering.cfg",
        [
            ("health_gathering.wad", None),
            ("health_gathering.wad", {"walls": ("GSTONE1", "BRICK12"), "medkit_sprite": "STIMA0"}),
            ("health_gathering.wad", {"walls": ("GSTONE1", "BIGBRIK1"), "medkit_sprite": "SOULA0"}),
        ],
    ),
    "corridor": (
        "deadly_corridor.cfg",
        [("deadly_corridor.wad", None), ("deadly_corridor.wad", {"remove_monsters": 1}),
         ("deadly_corridor.wad", {"remove_monsters": 2})],
    ),
    "defend": (
        ["defend_the_line.cfg", "defend_the_center.cfg"],
        [("defend_the_line.wad", None), ("defend_the_center.wad", None)],
    ),
}

# Doom editor numbers of the monsters deadly_corridor places (zombieman,
# shotgun guy, chaingunner).
MONSTERS = {3004, 9, 65}


def _thing_blocks(textmap):
    """(start, end, type) of every ``thing { ... }`` block of a UDMF TEXTMAP."""
    out = []
    for m in re.finditer(r"thing\s*\{([^}]*)\}\s*", textmap):
        t = re.search(r"type\s*=\s*(\d+)\s*;", m.group(1))
        out.append((m.start(), m.end(), int(t.group(1)) if t else None))
    return out


def _edited(vzd, wad, edit):
    """The path of ``wad`` with ``edit`` applied, written once into a cache folder."""
    try:
        import omg
    except ModuleNotFoundError as e:
        raise ModuleNotFoundError("vizdoom-ns's health and corridor tasks need the omgifol package (pip install omgifol)", name="omg") from e
    key = hashlib.sha256(repr((wad, sorted(edit.items()))).encode()).hexdigest()[:16]
    cache = os.path.join(tempfile.gettempdir(), "nsrl_vizdoom", "maps")
    os.makedirs(cache, exist_ok=True)
    path = os.path.join(cache, f"{os.path.splitext(wad)[0]}-{key}.wad")
    if os.path.exists(path):
        return path
    w = omg.WAD(os.path.join(vzd.scenarios_path, wad))
    level = w.udmfmaps["MAP01"]
    text = level["TEXTMAP"].data.decode("latin-1")
    if "walls" in edit:
        old, new = edit["walls"]
        text = text.replace(f'"{old}"', f'"{new}"')
    k = edit.get("remove_monsters", 0)
    if k:
        monsters = [b for b in _thing_blocks(text) if b[2] in MONSTERS]
        for start, end, _ in sorted(monsters[-k:], reverse=True):
            text = text[:start] + text[end:]
    level["TEXTMAP"] = omg.Lump(text.encode("latin-1"))
    if "medkit_sprite" in edit:
        iwad = omg.WAD(os.path.join(os.path.dirname(vzd.__file__), "freedoom2.wad"))
        w.sprites["MEDIA0"] = iwad.sprites[edit["medkit_sprite"]]
    tmp = f"{path}.{os.getpid()}.tmp"
    w.to_file(tmp)
    os.replace(tmp, path)
    return path


class VizdoomNSEnv(gym.Env):
    """A ViZDoom task with a hidden scenario variant and light level."""

    metadata = {"render_modes": []}
    nsrl_param_ranges = {"scenario": (0, len(SCENARIOS) - 1), "light": (0.1, 1.0)}

    def __init__(self, frame_skip=12, height=64, width=80, grey=True, scenario=0, light=1.0, task="basic"):
        if task not in TASKS:
            raise ValueError(f"unknown vizdoom-ns task {task!r}; allowed: {', '.join(TASKS)}")
        try:
            import vizdoom as vzd
        except ModuleNotFoundError as e:
            raise ModuleNotFoundError("vizdoom-ns needs the vizdoom package", name="vizdoom") from e
        self._vzd = vzd
        self._task = task
        self._variants = TASKS[task][1]
        # An instance's own ranges (the bridge reads them from the instance).
        self.nsrl_param_ranges = {"scenario": (0, len(self._variants) - 1), "light": (0.1, 1.0)}
        self.frame_skip = int(frame_skip)
        self.scenario = int(scenario)
        if not 0 <= self.scenario < len(self._variants):
            raise ValueError(f"vizdoom-ns task {task!r}: scenario {scenario} outside 0..{len(self._variants) - 1}")
        self.light = float(light)
        self._grey = bool(grey)
        self._game = None
        self._loaded = None
        c = 1 if self._grey else 3
        self.observation_space = spaces.Box(0, 255, (int(height), int(width), c), np.uint8)
        self.action_space = None  # set by _start from the task's buttons
        self._rows = np.linspace(0, 120, int(height), endpoint=False).astype(np.int64)
        self._cols = np.linspace(0, 160, int(width), endpoint=False).astype(np.int64)
        self._start()

    def _start(self):
        vzd = self._vzd
        if self._game is not None:
            self._game.close()
        g = vzd.DoomGame()
        cfgs = TASKS[self._task][0]
        cfg = cfgs[self.scenario] if isinstance(cfgs, list) else cfgs
        wad, edit = self._variants[self.scenario]
        g.load_config(os.path.join(vzd.scenarios_path, cfg))
        wad_path = _edited(vzd, wad, edit) if edit else os.path.join(vzd.scenarios_path, wad)
        g.set_doom_scenario_path(wad_path)
        g.set_window_visible(False)
        g.set_sound_enabled(False)
        g.set_screen_resolution(vzd.ScreenResolution.RES_160X120)
        g.set_screen_format(vzd.ScreenFormat.GRAY8 if self._grey else vzd.ScreenFormat.RGB24)
        g.set_mode(vzd.Mode.PLAYER)
        # ViZDoom writes _vizdoom.ini and a _vizdoom/ folder into the working
        # directory at init: keep them in a temporary folder instead.
        scratch = os.path.join(tempfile.gettempdir(), "nsrl_vizdoom")
        os.makedirs(scratch, exist_ok=True)
        g.set_doom_config_path(os.path.join(scratch, "_vizdoom.ini"))
        cwd = os.getcwd()
        os.chdir(scratch)
        try:
            g.init()
        finally:
            os.chdir(cwd)
        self._game, self._loaded = g, self.scenario
        n = g.get_available_buttons_size()
        if self.action_space is not None and self.action_space.n != n:
            raise ValueError(f"vizdoom-ns task {self._task!r}: variant {self.scenario} has {n} buttons, not {self.action_space.n}")
        self.action_space = spaces.Discrete(n)
        self._buttons = np.eye(n, dtype=np.int64).tolist()

    def nsrl_recompute(self):
        """Called by the bridge after a hidden-parameter change (see hidden.py)."""
        # The map is swapped at the next reset; the light applies at once.

    def _obs(self):
        state = self._game.get_state()
        if state is None:  # after the last tic there is no screen: repeat the last one
            return self._last
        buf = state.screen_buffer
        img = buf[self._rows][:, self._cols]
        img = img[..., None] if self._grey else img
        if self.light < 1.0:
            img = (img.astype(np.float32) * self.light).astype(np.uint8)
        self._last = np.ascontiguousarray(img)
        return self._last

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if self._loaded != self.scenario:
            self._start()
        self._game.set_seed(int(self.np_random.integers(0, 2**31 - 1)))
        self._game.new_episode()
        return self._obs(), {}

    def step(self, action):
        g = self._game
        reward = g.make_action(self._buttons[int(action)], self.frame_skip)
        done = g.is_episode_finished()
        obs = self._obs()
        timeout = g.get_episode_timeout()
        truncated = done and not g.is_player_dead() and timeout > 0 and g.get_episode_time() >= timeout
        terminated = done and not truncated
        return obs, float(reward), terminated, truncated, {}

    def close(self):
        if self._game is not None:
            self._game.close()
            self._game = None
