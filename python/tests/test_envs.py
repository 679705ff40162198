"""nsrl.envs: Gymnasium's checker, exact replays of Gymnasium's own
environments, the hidden schedule, and the vector env."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import nsrl
import nsrl.envs as E


@pytest.mark.parametrize("gym_id", sorted(E.ENV_IDS))
def test_registered_envs_pass_check_env(gym_id):
    env = gym.make(gym_id)
    assert isinstance(env.unwrapped, E.NsrlEnv)
    assert env.unwrapped.nsrl_id == E.ENV_IDS[gym_id]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Box bounds advice only
        check_env(env.unwrapped, skip_render_check=True)
    # The same seed gives the same episode.
    o1, _ = env.reset(seed=5)
    o2, _ = env.reset(seed=5)
    assert np.array_equal(o1, o2) and o1.dtype == np.float32


REPLAYS = [
    ("CartPole-v1", "nsrl/CartPole-v1"),
    ("MountainCar-v0", "nsrl/MountainCar-v0"),
    ("Acrobot-v1", "nsrl/Acrobot-v1"),
    ("Pendulum-v1", "nsrl/Pendulum-v1"),
]


def _actions(env, n, seed):
    env.action_space.seed(seed)
    return [env.action_space.sample() for _ in range(n)]


@pytest.mark.parametrize("gym_id,nsrl_id", REPLAYS)
@pytest.mark.parametrize("seed", [0, 42])
def test_replays_a_gymnasium_trajectory_exactly(gym_id, nsrl_id, seed):
    ref = gym.make(gym_id)
    ours = gym.make(nsrl_id)
    o_ref, _ = ref.reset(seed=seed)
    ours.reset(seed=seed)
    o = ours.unwrapped.set_state(np.asarray(ref.unwrapped.state, dtype=np.float64).tolist())
    assert np.array_equal(o, o_ref)
    steps = 0
    for a in _actions(ref, 600, seed):
        r1 = ref.step(a)
        r2 = ours.step(a)
        assert np.array_equal(r2[0], r1[0]), (steps, r2[0], r1[0])
        assert r2[0].dtype == r1[0].dtype
        assert r2[1:4] == tuple(r1[1:4]), steps
        steps += 1
        if r1[2] or r1[3]:
            break
    assert steps >= 10


def test_cartpole_replays_to_termination_under_a_controller():
    """A whole CartPole-v1 episode of a simple controller (hundreds of
    steps, to truncation at 500 or termination): identical, bit for bit."""
    ref, ours = gym.make("CartPole-v1"), gym.make("nsrl/CartPole-v1")
    o, _ = ref.reset(seed=3)
    ours.reset()
    ours.unwrapped.set_state(list(ref.unwrapped.state))
    for t in range(1000):
        a = int(o[2] + 0.5 * o[3] > 0)
        r1, r2 = ref.step(a), ours.step(a)
        assert np.array_equal(r1[0], r2[0]) and r1[1:4] == r2[1:4], t
        o = r1[0]
        if r1[2] or r1[3]:
            break
    assert t > 100


def test_cartpole_ns_schedule_and_ground_truth():
    env = gym.make("nsrl/CartPoleNS-v0", change_points=[3, 6])
    u = env.unwrapped
    assert u.change_points == [3, 6]
    assert E.schedule("cartpole-ns")["change_points"] == [500, 1000]
    assert gym.make("nsrl/CartPoleNS-v0").unwrapped.change_points == [500, 1000]
    stages, gravity = [], []
    for ep in range(8):
        _, info = env.reset(seed=ep)
        stages.append(info["stage"])
        gravity.append(u.hidden_params["gravity"][0])
        done = False
        while not done:
            _, _, te, tr, info = env.step(1)
            done = te or tr
        assert info["stage"] == stages[-1]
    assert stages == [0, 0, 0, 1, 1, 1, 2, 2]
    assert gravity == [9.8, 9.8, 9.8, 20.0, 20.0, 20.0, 9.8, 9.8]
    # The observation never carries the hidden parameters.
    assert env.observation_space.shape == (4,)
    assert gym.make("nsrl/CartPole-v1", params={"gravity": 12.0}).unwrapped.hidden_params["gravity"][0] == 12.0


def test_vector_env_steps_like_single_copies():
    n, seed = 4, 10
    venv = gym.make_vec("nsrl/CartPoleNS-v0", num_envs=n, vectorization_mode="vector_entry_point")
    assert isinstance(venv, E.NsrlVectorEnv) and venv.num_envs == n
    singles = [E.NsrlEnv("cartpole-ns") for _ in range(n)]
    obs, _ = venv.reset(seed=seed)
    assert obs.shape == (n, 4) and obs.dtype == np.float32
    for i, e in enumerate(singles):
        assert np.array_equal(e.reset(seed=seed + i)[0], obs[i])
    rng = np.random.default_rng(0)
    ended = 0
    for t in range(300):
        acts = rng.integers(0, 2, n)
        obs, rew, term, trunc, info = venv.step(acts)
        for i, e in enumerate(singles):
            o, r, te, tr, inf = e.step(int(acts[i]))
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
            if te or tr:
                ended += 1
                assert info["_final_obs"][i] and np.array_equal(info["final_obs"][i], o)
                assert info["episode"]["l"][i] > 0
                o, _ = e.reset()
            assert np.array_equal(obs[i], o), (t, i)
    assert ended > 10
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP


def test_bad_input_raises():
    env = E.NsrlEnv("cartpole")
    with pytest.raises(ValueError, match=r"step\(\) called before reset\(\)"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not in the action space"):
        env.step(2)
    with pytest.raises(TypeError):
        env.step("left")
    env.step(1)  # still usable
    with pytest.raises(ValueError, match="unknown native environment id 'nope'"):
        E.NsrlEnv("nope")
    with pytest.raises(ValueError, match="has no parameter 'nope'"):
        E.NsrlEnv("cartpole", params={"nope": 1.0})
    with pytest.raises(ValueError, match="out of range"):
        env.set_param("gravity", -5.0)
    with pytest.raises(ValueError, match="invalid state"):
        env.set_state([0.0, 0.0])
    with pytest.raises(ValueError, match="3 stages, so 2 change points"):
        E.NsrlEnv("cartpole-ns", change_points=[5])
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    v = E.NsrlVectorEnv("cartpole", 2)
    v.reset(seed=0)
    with pytest.raises(ValueError, match="expected 2 actions, got 3"):
        v.step(np.array([0, 1, 1]))
    with pytest.raises(ValueError, match="not an integer"):
        v.step(np.array([0.5, 1.0]))
    with pytest.raises(ValueError, match="num_envs"):
        E.NsrlVectorEnv("cartpole", 0)
    assert nsrl.envs is E
