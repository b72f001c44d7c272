"""The stable-baselines3 VecEnv adapter."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv

from pilotid.agents.rl.training import attach_logger
from pilotid.envs.sb3 import SB3VecEnv
from pilotid.envs.vector import LandingApproachVectorEnv


def test_vecenv_step_contract():
    env = SB3VecEnv(num_envs=3, config="IV", max_episode_steps=4, info_keys=("step",))
    assert isinstance(env, VecEnv) and env.num_envs == 3
    env.seed(5)
    obs = env.reset()
    assert obs.shape == (3, 6) and obs.dtype == np.float32
    assert [i["step"] for i in env.reset_infos] == [0, 0, 0]
    for _ in range(4):
        obs, rewards, dones, infos = env.step(np.zeros((3, 2), np.float32))
        assert rewards.dtype == np.float32 and dones.dtype == np.bool_ and len(infos) == 3
    assert dones.all()  # the 4-step limit: truncated, and reset in the same call
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (6,)
        assert info["step"] == 4
    assert [i["step"] for i in env.reset_infos] == [0, 0, 0]
    # reset observations (IFR, at rest): only the vane's sideslip sees the gust
    np.testing.assert_array_equal(obs[:, [0, 1, 3, 4, 5]], 0.0)
    assert np.all(obs[:, 2] != 0.0)


def test_terminal_observation_on_loss_of_control():
    env = SB3VecEnv(num_envs=2, config="IV")
    env.seed(0)
    env.reset()
    for _ in range(1675):
        obs, _, dones, infos = env.step(np.array([[80.0, 0.0], [0.0, 0.0]], np.float32))
        if dones[0]:
            break
    assert dones[0] and not infos[0]["TimeLimit.truncated"]
    assert abs(infos[0]["terminal_observation"][1]) > 30.0  # heading beyond the limit
    assert obs[0][0] == 0.0 and obs[0][1] == 0.0  # already the next approach


def test_seed_makes_resets_reproducible_and_matches_the_native_env():
    env = SB3VecEnv(num_envs=2, config="VI")
    env.seed(42)
    first = env.reset()
    env.seed(42)
    np.testing.assert_array_equal(env.reset(), first)
    native, _ = LandingApproachVectorEnv(2, "VI").reset(seed=42)
    np.testing.assert_array_equal(first, native)


def test_attributes_and_methods_are_the_batch():
    env = SB3VecEnv(num_envs=3, config="II")
    assert env.get_attr("observation_names", indices=[0, 2]) == [env.venv.observation_names] * 2
    g = env.env_method("aircraft_frequency_response", [1.0], indices=1)
    assert len(g) == 1 and g[0].shape == (1, 3, 2)
    assert env.env_is_wrapped(object) == [False] * 3
    env.set_attr("max_episode_steps", 10)
    assert env.venv.max_episode_steps == 10
    with pytest.raises(ValueError, match="some sub-environments only"):
        env.set_attr("max_episode_steps", 5, indices=[0])
    with pytest.raises(ValueError, match="unknown info keys"):
        SB3VecEnv(num_envs=1, info_keys=("altitude",))


def test_ppo_learns_a_few_steps():
    env = SB3VecEnv(num_envs=4, config="II")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    attach_logger(model)  # no SB3 log folder in $TMPDIR
    assert model.learn(total_timesteps=256) is model
    action, _ = model.predict(env.reset(), deterministic=True)
    assert action.shape == (4, 2)
