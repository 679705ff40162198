"""``nsrl_gym/VizdoomNS-v0``: ViZDoom's basic scenarios with hidden visual changes.

Headless ViZDoom (``vizdoom`` package), the ``basic`` task (a monster on the
opposite wall; buttons MOVE_LEFT, MOVE_RIGHT, ATTACK, one per action), frame
skip 12 (each step repeats the action for 12 tics, §4.4.1).  Hidden
parameters:

* ``scenario``: 0 = ``simpler_basic.wad`` (high-contrast textures),
  1 = ``basic.wad`` (the original, darker textures); the game is restarted
  with the other map at the next ``reset``;
* ``light``: a light level in [0.1, 1] that scales the rendered screen's
  brightness (ViZDoom exposes no sector-light control for these maps, so the
  darker light level of Fig. 3.4 is rendered as a dimmer screen).

Observations: the screen downscaled (nearest neighbour) to ``height`` x
``width`` (default 64 x 80, sizes a strided conv divides evenly), ``uint8``
H x W x C with C = 1 (``grey=True``, default) or 3 (RGB).  ``terminated`` when
the monster dies or the player does; ``truncated`` when the scenario's
300-tic timeout ends the episode.
"""

import os
import tempfile

import gymnasium as gym
import numpy as np
from gymnasium import spaces

SCENARIOS = ("simpler_basic.wad", "basic.wad")


class VizdoomNSEnv(gym.Env):
    """ViZDoom basic / simpler_basic with hidden scenario and light level."""

    metadata = {"render_modes": []}
    nsrl_param_ranges = {"scenario": (0, len(SCENARIOS) - 1), "light": (0.1, 1.0)}

    def __init__(self, frame_skip=12, height=64, width=80, grey=True, scenario=0, light=1.0):
        try:
            import vizdoom as vzd
        except ModuleNotFoundError as e:
            raise ModuleNotFoundError("vizdoom-ns needs the vizdoom package", name="vizdoom") from e
        self._vzd = vzd
        self.frame_skip = int(frame_skip)
        self.scenario = int(scenario)
        self.light = float(light)
        self._grey = bool(grey)
        self._game = None
        self._loaded = None
        c = 1 if self._grey else 3
        self.observation_space = spaces.Box(0, 255, (int(height), int(width), c), np.uint8)
        self.action_space = spaces.Discrete(3)
        self._rows = np.linspace(0, 120, int(height), endpoint=False).astype(np.int64)
        self._cols = np.linspace(0, 160, int(width), endpoint=False).astype(np.int64)
        self._start()

    def _start(self):
        vzd = self._vzd
        if self._game is not None:
            self._game.close()
        g = vzd.DoomGame()
        g.load_config(os.path.join(vzd.scenarios_path, "basic.cfg"))
        g.set_doom_scenario_path(os.path.join(vzd.scenarios_path, SCENARIOS[self.scenario]))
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
        self._buttons = np.eye(g.get_available_buttons_size(), dtype=np.int64).tolist()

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
