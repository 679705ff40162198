"""nsrl.sb3.DetectorCallback on an SB3 PPO learning nsrl/CartPoleNS-v0."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import torch  # noqa: E402  (requirements-test.txt installs it: no skip)
from stable_baselines3 import PPO  # noqa: E402

import nsrl  # noqa: E402,F401
import nsrl.detect as D  # noqa: E402
from nsrl.sb3 import DetectorCallback  # noqa: E402

# Table 3.1's stages at episodes 60 and 120 instead of 500 and 1000, so that
# the test takes seconds.
CHANGES = [60, 120]


def _ppo(env, seed):
    torch.set_num_threads(1)
    return PPO("MlpPolicy", env, n_steps=512, batch_size=64, seed=seed, device="cpu", verbose=0)


@pytest.mark.parametrize("seed", [0, 1])
def test_ppo_with_the_callback_alarms_at_the_true_changes(seed):
    env = gym.make("nsrl/CartPoleNS-v0", change_points=CHANGES)
    # darl-plus's rule (confirm 3: two episodes of delay by construction).
    det = D.DynamicsResidual(state_dim=4, action_encoding="sign", confirm=3, null_margin=0.9, refractory_episodes=50)
    cb = DetectorCallback(det)
    model = _ppo(env, seed)
    model.learn(7000, callback=cb)
    assert cb.episodes > CHANGES[-1] + 20
    # The callback's ground truth is the schedule's.
    st = cb.episode_stages
    assert [i for i in range(1, len(st)) if st[i] != st[i - 1]] == CHANGES
    alarms = [a.episode for a in cb.alarms]
    assert len(alarms) == len(CHANGES), cb.alarms
    for a, c in zip(alarms, CHANGES):  # noqa: B905 (lengths asserted above)
        assert c <= a <= c + 10, (alarms, CHANGES)
    assert [a.stage for a in cb.alarms] == [1, 2]
    assert all(a.p_value is not None and a.p_value < 0.05 for a in cb.alarms)
    assert model.logger.name_to_value.get("nsrl/alarms", len(alarms)) == len(alarms)


def test_episode_return_feed_with_a_per_row_detector():
    env = gym.make("nsrl/CartPole-v1")
    det = D.PageHinkley(delta=0.5, threshold=10)
    cb = DetectorCallback(det)
    assert cb.feed == "episode_return"
    _ppo(env, 0).learn(2048, callback=cb)
    assert cb.episodes == det.n_updates == len(cb.episode_stages) > 20


def test_callback_refuses_a_wrong_detector_or_feed():
    with pytest.raises(TypeError, match="nsrl.detect.Detector"):
        DetectorCallback(object())
    with pytest.raises(ValueError, match="per-row detector"):
        DetectorCallback(D.MMD(), feed="episode_return")
    with pytest.raises(ValueError, match="per-episode detector"):
        DetectorCallback(D.ADWIN(), feed="transitions")
    with pytest.raises(ValueError, match="feed must be one of"):
        DetectorCallback(D.ADWIN(), feed="nope")
    assert DetectorCallback(D.MMD()).feed == "states"
    assert DetectorCallback(D.DynamicsResidual(state_dim=4)).feed == "transitions"
    assert np is not None


def test_transitions_need_an_on_policy_learner():
    from stable_baselines3 import DQN

    model = DQN("MlpPolicy", gym.make("nsrl/CartPole-v1"), buffer_size=1000, learning_starts=10, device="cpu", seed=0)
    with pytest.raises(ValueError, match="on-policy rollout buffer"):
        model.learn(50, callback=DetectorCallback(D.DynamicsResidual(state_dim=4)))
    cb = DetectorCallback(D.CUSUM())
    model.learn(600, callback=cb)
    assert cb.episodes == D.CUSUM().n_updates + cb.detector.n_updates > 5
