"""The tracking env trains through the same human interface as the approach."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.vec_env import DummyVecEnv

import pilotid.envs  # noqa: F401  (registers the envs)
from pilotid.agents.rl.interface import InterfaceConfig
from pilotid.agents.rl.training import attach_logger
from pilotid.agents.rl.wrappers import HumanInterfaceWrapper, env_observation_names
from pilotid.envs.tracking import TRACKING_ENV_ID
from pilotid.envs.tracking_task import TrackingTask

OPTIONS = {"period_samples": 256, "lead_in_s": 0.5, "target_harmonics": (3, 7, 19),
           "disturbance_harmonics": (4, 9, 23), "crest_candidates": 1,
           "control_limit_deg": 10.0}
CONFIG = InterfaceConfig(inputs=("e_deg",), scales=(1.0,), delay_samples=25, history=5,
                         dt_s=0.01)


def _env() -> gym.Env:
    steps = TrackingTask.resolve(None, OPTIONS).n_steps
    return HumanInterfaceWrapper(gym.make(TRACKING_ENV_ID, max_episode_steps=steps, **OPTIONS),
                                 CONFIG)


def test_interface_reads_the_error_by_name_and_delays_it() -> None:
    env = _env()
    assert env_observation_names(env.env) == ("e_deg",)
    check_env(env, warn=False)
    obs, info = env.reset(seed=0)
    assert obs.shape == (5,) and np.all(obs == 0.0)       # trim history, 25 samples late
    errors = [info["e_deg"]]
    for _ in range(40):
        obs, _, _, _, info = env.step(np.array([0.0], dtype=np.float32))
        errors.append(info["e_deg"])
    # The newest sample the policy sees is e(k - 25), in units of its scale (1 deg).
    assert abs(obs[0] - errors[-1 - 25]) < 1e-6
    # Its action [-1, 1] spans the control travel (±10 deg).
    _, _, _, _, info = env.step(np.array([0.5], dtype=np.float32))
    assert abs(info["u_deg"] - 5.0) < 1e-6


def test_a_tiny_ppo_run_trains_on_the_tracking_task() -> None:
    venv = DummyVecEnv([_env, _env])
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0,
                device="cpu")
    attach_logger(model)  # no SB3 log folder in $TMPDIR
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (2, 1) and np.all(np.abs(action) <= 1.0)
