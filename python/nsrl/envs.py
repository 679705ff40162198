"""nsrl's native environments as Gymnasium environments.

Importing :mod:`nsrl` (with Gymnasium installed) registers them (or name
the module in the id: ``gymnasium.make("nsrl:nsrl/CartPoleNS-v0")``)::

    import gymnasium, nsrl
    env = gymnasium.make("nsrl/CartPoleNS-v0")          # Table 3.1's CartPole
    env = gymnasium.make("nsrl/CartPoleNS-v0", change_points=[100, 200])
    envs = gymnasium.make_vec("nsrl/CartPoleNS-v0", num_envs=8,
                              vectorization_mode="vector_entry_point")

| id | nsrl id |
|---|---|
| ``nsrl/CartPole-v1`` | ``cartpole`` (Gymnasium's CartPole-v1 dynamics) |
| ``nsrl/CartPoleNS-v0`` | ``cartpole-ns`` (changes at episodes 500, 1000) |
| ``nsrl/CartPoleNS3-v0``, ``-NS5-``, ``-NS10-`` | ``cartpole-ns-3``, ``-5``, ``-10`` |
| ``nsrl/Acrobot-v1`` | ``acrobot`` |
| ``nsrl/MountainCar-v0`` | ``mountaincar`` |
| ``nsrl/MountainCarContinuous-v0`` | ``mountaincar-continuous`` |
| ``nsrl/Pendulum-v1`` | ``pendulum`` |

The hidden parameters (gravity, pole mass, force, ...) change at the
schedule's change points and never reach the observation; ``info["stage"]``
carries the stage in force (ground truth, for logging only). The episode
time limits are the environments' own (CartPole: 500 steps), applied in
Rust. :class:`NsrlVectorEnv` steps ``num_envs`` copies in one call into
Rust, with same-step autoreset (as SB3's ``VecEnv``).
"""

from __future__ import annotations

import json
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _nsrl
from ._checks import count

__all__ = ["ENV_IDS", "NsrlEnv", "NsrlVectorEnv", "register_envs", "schedule"]

ENV_IDS: Dict[str, str] = {
    "nsrl/CartPole-v1": "cartpole",
    "nsrl/CartPoleNS-v0": "cartpole-ns",
    "nsrl/CartPoleNS3-v0": "cartpole-ns-3",
    "nsrl/CartPoleNS5-v0": "cartpole-ns-5",
    "nsrl/CartPoleNS10-v0": "cartpole-ns-10",
    "nsrl/Acrobot-v1": "acrobot",
    "nsrl/MountainCar-v0": "mountaincar",
    "nsrl/MountainCarContinuous-v0": "mountaincar-continuous",
    "nsrl/Pendulum-v1": "pendulum",
}
"""Gymnasium id → nsrl id (``nsrl env list``)."""


def schedule(nsrl_id: str) -> Optional[Dict[str, Any]]:
    """The hidden schedule of a native id (stages, change points, unit), or
    None for a stationary one."""
    return json.loads(_nsrl.schedule_json(nsrl_id))


def _space(js: str) -> spaces.Space:
    d = json.loads(js)
    t = d["type"]
    if t == "discrete":
        return spaces.Discrete(int(d["n"]), start=int(d["start"]))
    if t == "box":
        # JSON has no infinity: serde writes ±inf bounds as null.
        low = np.array([-np.inf if v is None else v for v in d["low"]], dtype=np.float32)
        high = np.array([np.inf if v is None else v for v in d["high"]], dtype=np.float32)
        shape = tuple(d["shape"])
        return spaces.Box(low.reshape(shape), high.reshape(shape), dtype=np.float32)
    if t == "multi_discrete":
        return spaces.MultiDiscrete(np.array(d["nvec"], dtype=np.int64))
    raise ValueError(f"unknown space type {t!r}")  # pragma: no cover


def _overrides(
    nsrl_id: str,
    params: Optional[Mapping[str, float]],
    schedule_: Optional[Mapping[str, Any]],
    change_points: Optional[Sequence[int]],
    max_episode_steps: Optional[int],
) -> Optional[str]:
    o: Dict[str, Any] = {}
    if params:
        o["params"] = {str(k): float(v) for k, v in params.items()}
    if change_points is not None:
        if schedule_ is not None:
            raise ValueError("give schedule or change_points, not both")
        base = schedule(nsrl_id)
        if base is None:
            raise ValueError(
                f"'{nsrl_id}' is stationary: give a schedule (stages and change points) instead of change_points"
            )
        cps = [count("change_points", c) for c in change_points]
        if len(cps) != len(base["change_points"]):
            raise ValueError(
                f"change_points: '{nsrl_id}' has {len(base['stages'])} stages, so {len(base['change_points'])} change points, got {len(cps)}"
            )
        schedule_ = dict(base, change_points=cps)
        schedule_.pop("total", None)
    if schedule_ is not None:
        o["schedule"] = dict(schedule_)
    if max_episode_steps is not None:
        o["max_episode_steps"] = count("max_episode_steps", max_episode_steps)
    return json.dumps(o) if o else None


class NsrlEnv(gym.Env):
    """A native nsrl environment with Gymnasium's API.

    ``nsrl_id``: an id of ``nsrl env list`` (native ones). ``params``: hidden
    parameter values (e.g. ``{"gravity": 12}``); ``change_points``: the id's
    stages at other change points (in episodes); ``schedule``: a whole
    schedule (``{"stages": [...], "change_points": [...], "unit":
    "episodes"}``); ``max_episode_steps``: another time limit; ``seed``:
    the RNG seed until the first ``reset(seed=...)``.
    """

    metadata: Dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        nsrl_id: str = "cartpole-ns",
        *,
        params: Optional[Mapping[str, float]] = None,
        change_points: Optional[Sequence[int]] = None,
        schedule: Optional[Mapping[str, Any]] = None,
        max_episode_steps: Optional[int] = None,
        seed: int = 0,
        render_mode: Optional[str] = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"nsrl environments do not render; render_mode must be None, got {render_mode!r}")
        self.render_mode = None
        self.nsrl_id = nsrl_id
        self._env = _nsrl.NativeEnv(
            nsrl_id, count("seed", seed), _overrides(nsrl_id, params, schedule, change_points, max_episode_steps)
        )
        self.observation_space = _space(self._env.observation_space_json)
        self.action_space = _space(self._env.action_space_json)

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Starts an episode; ``seed`` reseeds the environment (Gymnasium's
        semantics: the same seed gives the same first observation)."""
        if seed is not None:
            seed = count("seed", seed)
        super().reset(seed=seed)
        return self._env.reset(seed)

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Applies ``action``; ``info["stage"]`` is the hidden stage (ground truth)."""
        return self._env.step(action)

    def set_state(self, state: Sequence[float]) -> np.ndarray:
        """Sets the exact physical state (after ``reset``), e.g. to replay a
        Gymnasium trajectory; returns its observation."""
        return self._env.set_state([float(v) for v in state])

    def set_param(self, name: str, value: float) -> None:
        """Sets a hidden parameter (checked against its range)."""
        self._env.set_param(name, float(value))

    @property
    def hidden_params(self) -> Dict[str, Tuple[float, float, float]]:
        """Hidden parameters: name → (value, min, max)."""
        return {n: (v, lo, hi) for n, v, lo, hi in self._env.hidden_params()}

    @property
    def stage(self) -> int:
        """The hidden stage in force (ground truth)."""
        return self._env.stage

    @property
    def change_points(self) -> List[int]:
        """The schedule's change points in episodes (ground truth)."""
        return list(self._env.change_points)

    @property
    def max_episode_steps(self) -> Optional[int]:
        """The time limit applied in Rust."""
        return self._env.max_episode_steps


class NsrlVectorEnv(VectorEnv):
    """``num_envs`` copies of a native environment stepped in Rust (one call
    per step for all copies), with same-step autoreset: where an episode
    ends, ``obs[i]`` is the next episode's first observation and
    ``infos["final_obs"][i]`` the finished one's last. ``infos["episode"]``
    (``r``, ``l``, masked by ``_episode``) holds finished episodes' return and
    length, ``infos["stage"]`` each copy's hidden stage. Copy ``i`` is seeded
    ``seed + i``; each copy keeps its own schedule unless
    ``share_schedule``. Other keywords as :class:`NsrlEnv`.
    """

    metadata: Dict[str, Any] = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        nsrl_id: str = "cartpole-ns",
        num_envs: int = 1,
        *,
        params: Optional[Mapping[str, float]] = None,
        change_points: Optional[Sequence[int]] = None,
        schedule: Optional[Mapping[str, Any]] = None,
        max_episode_steps: Optional[int] = None,
        share_schedule: bool = False,
        seed: int = 0,
        render_mode: Optional[str] = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"nsrl environments do not render; render_mode must be None, got {render_mode!r}")
        self.render_mode = None
        self.nsrl_id = nsrl_id
        self.num_envs = count("num_envs", num_envs, 1, 100_000)
        self._env = _nsrl.NativeVectorEnv(
            nsrl_id,
            self.num_envs,
            count("seed", seed),
            _overrides(nsrl_id, params, schedule, change_points, max_episode_steps),
            bool(share_schedule),
        )
        self.single_observation_space = _space(self._env.observation_space_json)
        self.single_action_space = _space(self._env.action_space_json)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Resets every copy (copy ``i`` with ``seed + i``)."""
        if seed is not None:
            seed = count("seed", seed)
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seed)
        obs = self._env.reset(seed)
        return obs, {"stage": np.asarray(self._env.stages(), dtype=np.int64)}

    def step(self, actions: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        """Steps every copy with its action."""
        obs, rew, term, trunc, final_obs, ret, length, ep_stage, stage = self._env.step(actions)
        infos: Dict[str, Any] = {"stage": stage}
        done = term | trunc
        if done.any():
            fo = np.empty(self.num_envs, dtype=object)
            for i in range(self.num_envs):
                fo[i] = final_obs[i] if done[i] else None
            infos["final_obs"] = fo
            infos["_final_obs"] = done
            infos["episode"] = {"r": ret, "l": length, "stage": ep_stage}
            infos["_episode"] = done
        return obs, rew, term, trunc, infos

    def stages(self) -> List[int]:
        """The hidden stage in force in each copy (ground truth)."""
        return list(self._env.stages())


def register_envs() -> None:
    """Registers the ``nsrl/…`` ids with Gymnasium (done on ``import nsrl``)."""
    for gym_id, nsrl_id in ENV_IDS.items():
        if gym_id in gym.registry:
            continue
        gym.register(
            id=gym_id,
            entry_point="nsrl.envs:NsrlEnv",
            vector_entry_point="nsrl.envs:NsrlVectorEnv",
            kwargs={"nsrl_id": nsrl_id},
            disable_env_checker=False,
        )


register_envs()
