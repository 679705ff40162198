"""Small environments for the bridge's own tests (``gym:nsrl_gym.testing:<Id>``).

* ``NsrlEcho-v0``: a ``Dict`` observation (``Discrete(3)`` and a ``uint8``
  2x2x3 image) that echoes the ``MultiDiscrete([3, 4])`` action, so the
  tests can check flattening and action decoding by hand; ends (terminated)
  on the third step, reward = sum of the action, ``info = {"k": 1.5}``.
* ``NsrlImage-v0``: only the image (``Box(0, 255, (2, 2, 3), uint8)``), action
  ``Discrete(4)`` added to it.
* ``NsrlTuple-v0``: a ``Tuple`` observation, a ``MultiBinary(3)`` action,
  truncated after every step.
* ``NsrlFaulty-v0``: ``Discrete(3)`` actions: 0 steps normally, 1 hangs (sleeps
  an hour), 2 crashes the worker process (exit code 3); each says so on
  stderr first.
"""

import os
import sys
import time

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class EchoEnv(gym.Env):
    """Echoes its action into a Dict observation (see the module docs)."""

    def __init__(self):
        self.observation_space = spaces.Dict(
            {"a": spaces.Discrete(3), "img": spaces.Box(0, 255, (2, 2, 3), np.uint8)}
        )
        self.action_space = spaces.MultiDiscrete([3, 4])
        self.t = 0

    def _obs(self, a0, a1):
        return {"a": int(a0), "img": (np.arange(12, dtype=np.uint8) + a1).reshape(2, 2, 3)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(0, 0), {"k": 0.5}

    def step(self, action):
        self.t += 1
        a0, a1 = int(action[0]), int(action[1])
        return self._obs(a0, a1), float(a0 + a1), self.t >= 3, False, {"k": 1.5, "note": "text"}


class FaultyEnv(gym.Env):
    """Steps, hangs or crashes on request (see the module docs)."""

    def __init__(self):
        self.observation_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.action_space = spaces.Discrete(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        if action == 1:
            print("NsrlFaulty: hanging now", file=sys.stderr, flush=True)
            time.sleep(3600)
        if action == 2:
            print("NsrlFaulty: crashing now", file=sys.stderr, flush=True)
            os._exit(3)
        return np.zeros(1, np.float32), 0.0, False, False, {}


class ImageEnv(EchoEnv):
    """The echo env with only its uint8 image as observation (a plain Box)."""

    def __init__(self):
        super().__init__()
        self.observation_space = self.observation_space["img"]
        self.action_space = spaces.Discrete(4)

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed)
        return obs["img"], info

    def step(self, action):
        obs, r, te, tr, info = super().step([0, action])
        return obs["img"], r, te, tr, info


class TupleEnv(gym.Env):
    """A ``Tuple(Discrete(2, start=1), Box(2))`` observation echoing a ``MultiBinary(3)`` action."""

    def __init__(self):
        self.observation_space = spaces.Tuple(
            (spaces.Discrete(2, start=1), spaces.Box(-10.0, 10.0, (2,), np.float64))
        )
        self.action_space = spaces.MultiBinary(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return (1, np.array([0.25, -0.5])), {}

    def step(self, action):
        assert action.dtype == np.int8 and action.shape == (3,), action
        bits = [int(b) for b in action]
        return (1 + bits[0], np.array([float(bits[1]), float(bits[2])])), 0.0, False, True, {}


gym.register(id="NsrlEcho-v0", entry_point=EchoEnv)
gym.register(id="NsrlTuple-v0", entry_point=TupleEnv)
gym.register(id="NsrlImage-v0", entry_point=ImageEnv)
gym.register(id="NsrlFaulty-v0", entry_point=FaultyEnv)
