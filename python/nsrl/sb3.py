"""A Stable-Baselines3 callback that feeds an nsrl detector from the
rollout buffer and logs its alarms::

    import gymnasium, nsrl, nsrl.sb3
    from stable_baselines3 import PPO
    det = nsrl.detect.DynamicsResidual(state_dim=4, action_encoding="sign",
                                       confirm=3, null_margin=0.9,
                                       refractory_episodes=50)
    cb = nsrl.sb3.DetectorCallback(det)
    PPO("MlpPolicy", gymnasium.make("nsrl/CartPoleNS-v0")).learn(200_000, callback=cb)
    cb.alarms      # [Alarm(episode=500, timestep=..., stage=1, ...), ...]

What is fed (``feed``):

* ``"transitions"`` (default for ``dynamics-residual`` and
  ``transition-table``): each finished
  episode's transitions (s, a, s′), read from the rollout buffer at the end
  of every rollout (the buffer's next observation within the episode is s′;
  an episode's last transition, whose s′ the buffer does not keep, is left
  out), one update per episode;
* ``"states"`` (default for the other per-episode detectors, e.g. ``mmd``):
  each finished episode's observations, one update per episode;
* ``"episode_return"`` (default for per-row detectors): each finished
  episode's return, one update per episode (from the environment's rewards
  at each step, before SB3 adds its bootstrap for time-outs).

``"transitions"`` and ``"states"`` need an on-policy learner (PPO, A2C);
``"episode_return"`` works with any. Only sub-environment ``env_index`` (default 0) is watched: with several
copies each keeps its own hidden schedule. The logger gets
``nsrl/alarms`` (count so far), ``nsrl/score`` and ``nsrl/p_value`` (last
update's) at every rollout; with ``verbose`` ≥ 1 each alarm is printed.
"""

from __future__ import annotations

from typing import List, NamedTuple, Optional, cast

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from .detect import Detector

__all__ = ["DetectorAlarm", "DetectorCallback"]


class DetectorAlarm(NamedTuple):
    """One alarm raised during training."""

    episode: int
    """Index (from 0) of the watched sub-environment's episode that raised it."""
    timestep: int
    """The model's ``num_timesteps`` when it was raised."""
    stage: Optional[int]
    """The hidden stage of that episode (ground truth from ``info["stage"]``,
    when the environment reports it)."""
    p_value: Optional[float]
    """The detector's p-value at the alarm."""
    score: Optional[float]
    """The detector's score at the alarm."""


class DetectorCallback(BaseCallback):
    """Feeds ``detector`` (an :class:`nsrl.detect.Detector`) from an SB3
    on-policy learner's rollout buffer and logs its alarms (see the module
    docs for ``feed``)."""

    FEEDS = ("transitions", "states", "episode_return")

    def __init__(self, detector: Detector, feed: str = "auto", env_index: int = 0, verbose: int = 0) -> None:
        super().__init__(verbose)
        if not isinstance(detector, Detector):
            raise TypeError(f"detector must be an nsrl.detect.Detector, got {type(detector).__name__}")
        if feed == "auto":
            if detector.id in ("dynamics-residual", "transition-table"):
                feed = "transitions"
            elif detector.structure == "per-episode":
                feed = "states"
            else:
                feed = "episode_return"
        if feed not in self.FEEDS:
            raise ValueError(f"feed must be one of {', '.join(self.FEEDS)} or auto, got {feed!r}")
        if feed == "episode_return" and detector.structure != "per-row":
            raise ValueError(f"feed episode_return needs a per-row detector; `{detector.id}` is per-episode")
        if feed != "episode_return" and detector.structure != "per-episode":
            raise ValueError(f"feed {feed} needs a per-episode detector; `{detector.id}` is per-row")
        self.detector = detector
        self.feed = feed
        self.env_index = int(env_index)
        self.alarms: List[DetectorAlarm] = []
        """Every alarm so far."""
        self.episodes = 0
        """Episodes of the watched sub-environment fed so far."""
        self.episode_stages: List[Optional[int]] = []
        """The hidden stage of each finished episode (ground truth)."""
        self._ret = 0.0
        self._stage: Optional[int] = None
        self._obs: List[np.ndarray] = []
        self._act: List[np.ndarray] = []

    def _init_callback(self) -> None:
        if self.feed != "episode_return" and getattr(self.model, "rollout_buffer", None) is None:
            raise ValueError(
                f"feed {self.feed} reads an on-policy rollout buffer (PPO, A2C); "
                f"{type(self.model).__name__} has none: use feed='episode_return' with a per-row detector"
            )

    # Per step: rewards and the stage of the watched copy.
    def _on_step(self) -> bool:
        infos = self.locals.get("infos")
        dones = self.locals.get("dones")
        rewards = self.locals.get("rewards")
        i = self.env_index
        if infos is not None and i < len(infos):
            st = infos[i].get("stage")
            if st is not None:
                self._stage = int(st)
        if self.feed == "episode_return" and rewards is not None:
            self._ret += float(rewards[i])
            if dones is not None and dones[i]:
                self._finish(np.array([self._ret]))
                self._ret = 0.0
        elif dones is not None and dones[i]:
            self.episode_stages.append(self._stage)
        return True

    def _finish(self, x: np.ndarray) -> None:
        ep = self.episodes
        if self.feed == "episode_return":
            self.episode_stages.append(self._stage)
            changed = self.detector.update(float(x[0]))
        else:
            changed = self.detector.update(x, episode=ep)
        self.episodes += 1
        if changed:
            stage = self.episode_stages[ep] if ep < len(self.episode_stages) else self._stage
            a = DetectorAlarm(ep, int(self.num_timesteps), stage, self.detector.p_value, self.detector.score)
            self.alarms.append(a)
            if self.verbose >= 1:
                print(
                    f"nsrl: {self.detector.id} declared a change at episode {ep} (timestep {a.timestep}, true stage {stage})"
                )

    def _on_rollout_end(self) -> None:
        if self.feed != "episode_return":
            buf = cast(OnPolicyAlgorithm, self.model).rollout_buffer  # checked in _init_callback
            i = self.env_index
            obs = np.asarray(buf.observations)[:, i].reshape(buf.buffer_size, -1)
            act = np.asarray(buf.actions)[:, i].reshape(buf.buffer_size, -1)
            starts = np.asarray(buf.episode_starts)[:, i]
            for t in range(buf.buffer_size):
                if starts[t] and self._obs:
                    self._episode_done()
                self._obs.append(obs[t].astype(np.float64))
                self._act.append(act[t].astype(np.float64))
        self.logger.record("nsrl/alarms", len(self.alarms))
        if self.detector.score is not None:
            self.logger.record("nsrl/score", self.detector.score)
        if self.detector.p_value is not None:
            self.logger.record("nsrl/p_value", self.detector.p_value)

    def _episode_done(self) -> None:
        o = np.stack(self._obs)
        a = np.stack(self._act)
        self._obs, self._act = [], []
        if self.feed == "transitions":
            if len(o) < 2:
                self.episodes += 1  # no transition to feed; keep the count
                return
            rows = np.hstack([o[:-1], a[:-1], o[1:]])
            self._finish(rows)
        else:
            self._finish(o)
