"""The trained pilot: the same pilot in training and in use, saved and loaded unchanged."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC

from pilotid.agents.rl.interface import InterfaceConfig
from pilotid.agents.rl.pilot import RLPilot, load_rl_pilot
from pilotid.agents.rl.policies import OddActorCriticPolicy, OddSACPolicy
from pilotid.agents.rl.training import attach_logger
from pilotid.agents.rl.wrappers import make_vec_env

CFG = InterfaceConfig(delay_samples=3, history=4, lag_s=0.1)


def _trained(**kwargs) -> RLPilot:
    venv = make_vec_env("II", 2, interface=CFG, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=128, n_epochs=2, seed=0,
                device="cpu", **kwargs)
    attach_logger(model)  # no SB3 log folder in $TMPDIR
    model.learn(256)  # weights that are not the initial ones
    iface = venv.venv.interface
    return RLPilot(model, CFG, iface.observation_names, iface.action_low, iface.action_high,
                   seed=7)


@pytest.fixture(scope="module")
def pilot() -> RLPilot:
    return _trained()


@pytest.fixture(scope="module")
def sde_pilot() -> RLPilot:
    return _trained(use_sde=True, sde_sample_freq=4)


def _raw_observations(n_steps: int = 60) -> np.ndarray:
    """Raw observations (n_steps, 2, 6) of two approaches flown with a small wheel input."""
    env = make_vec_env("II", 2, seed=3)
    obs, out = env.reset(), []
    for k in range(n_steps):
        out.append(obs)
        obs, *_ = env.step(np.tile([[5.0 * np.sin(0.2 * k), 0.5]], (2, 1)))
    return np.array(out)


def _actions(p: RLPilot, observations: np.ndarray, deterministic: bool) -> np.ndarray:
    state, out = None, []
    for obs in observations:
        a, state = p.predict(obs, state=state, deterministic=deterministic)
        out.append(a)
    return np.array(out)


def test_pilot_acts_as_the_model_did_in_training(pilot: RLPilot) -> None:
    # The training env (native batch + vector wrapper, policy actions) beside the pilot
    # on raw observations: the same seeds must give the same flight, action for action.
    keys = ("wheel_deg", "pedal_cm")
    train_env = make_vec_env("II", 2, interface=CFG, seed=11, info_keys=keys)
    raw_env = make_vec_env("II", 2, seed=11)
    x, obs = train_env.reset(), raw_env.reset()
    state = None
    for _ in range(80):
        a_model, _ = pilot.model.predict(x, deterministic=True)
        a_pilot, state = pilot.predict(obs, state=state, deterministic=True)
        x, _, _, infos = train_env.step(a_model)
        obs, *_ = raw_env.step(a_pilot)
        applied = np.array([[info[k] for k in keys] for info in infos])
        np.testing.assert_array_equal(applied, a_pilot)
    assert np.abs(applied).max() > 0  # the pilot did fly


@pytest.mark.parametrize("which", ["pilot", "sde_pilot"])
def test_save_load_gives_identical_actions(which: str, request, tmp_path) -> None:
    pilot = request.getfixturevalue(which)
    observations = _raw_observations()
    pilot.save(tmp_path / "p")
    assert sorted(f.name for f in (tmp_path / "p").iterdir()) == ["pilot.json",
                                                                  "policy.safetensors"]
    for path in (tmp_path / "p", tmp_path / "p" / "pilot.json"):
        loaded = load_rl_pilot(path, seed=7)
        assert type(loaded.policy) is type(pilot.policy)
        np.testing.assert_array_equal(_actions(loaded, observations, True),
                                      _actions(pilot, observations, True))
        pilot.reset(7)
        np.testing.assert_array_equal(_actions(loaded, observations, False),
                                      _actions(pilot, observations, False))
        np.testing.assert_array_equal(loaded.linearization.taps, pilot.linearization.taps)
    settings = json.loads((tmp_path / "p" / "pilot.json").read_text())
    assert settings["interface"] == CFG.to_dict() and settings["algo"] == "ppo"
    assert settings["version"] == 2 and settings["weights"] == "policy.safetensors"
    assert len(settings["weights_sha256"]) == 64


def test_sac_pilot_saves_and_loads_as_weights(tmp_path) -> None:
    venv = make_vec_env("II", 1, interface=CFG)
    model = SAC(OddSACPolicy, venv, seed=2, device="cpu", buffer_size=10,
                policy_kwargs={"net_arch": [16, 16]})
    pilot = RLPilot(model, CFG, venv.venv.interface.observation_names, algo="sac", seed=4)
    pilot.save(tmp_path / "sac")
    loaded = load_rl_pilot(tmp_path / "sac", seed=4)
    observations = _raw_observations(25)
    for deterministic in (True, False):
        pilot.reset(4)
        loaded.reset(4)
        np.testing.assert_array_equal(_actions(loaded, observations, deterministic),
                                      _actions(pilot, observations, deterministic))
    assert loaded.algo == "sac" and type(loaded.policy) is OddSACPolicy


def test_remnant_is_independent_of_the_policy_and_leaves_its_linearization(pilot) -> None:
    noisy = pilot.with_remnant((5.0, 0.5))
    np.testing.assert_array_equal(noisy.linearization.taps, pilot.linearization.taps)
    np.testing.assert_array_equal(noisy.describing_function([0.5, 2.0]),
                                  pilot.describing_function([0.5, 2.0]))
    observations = _raw_observations(200)
    quiet = _actions(pilot, observations, True)
    # Deterministic: no remnant either; remnant=True adds it to the same policy actions.
    np.testing.assert_array_equal(_actions(noisy, observations, True), quiet)
    noisy.reset(0)
    state, out = None, []
    for obs in observations:
        a, state = noisy.predict(obs, state=state, deterministic=True, remnant=True)
        out.append(a)
    diff = np.array(out, dtype=float) - quiet
    # With the limb lag τ = 0.1 s the remnant reaches the output filtered: its part of the
    # output is NM ρ; ρ's own std is 5 deg / 0.5 cm, NM ≈ 1 at the remnant's low frequency
    # (T_r 0.1 s and 0.5 s), so the difference has about that std (150 samples of two rows).
    assert 3.0 < diff[50:, :, 0].std() < 7.0 and 0.25 < diff[50:, :, 1].std() < 0.75
    with pytest.raises(ValueError, match="remnant_std must be two finite values >= 0"):
        pilot.with_remnant((-1.0, 0.0))


def test_stochastic_actions_are_seeded_and_leave_torch_alone(pilot: RLPilot) -> None:
    observations = _raw_observations(20)
    torch_state = torch.get_rng_state()
    pilot.reset(1)
    first = _actions(pilot, observations, False)
    pilot.reset(1)
    np.testing.assert_array_equal(_actions(pilot, observations, False), first)
    assert torch.equal(torch.get_rng_state(), torch_state)
    pilot.reset(2)
    assert not np.array_equal(_actions(pilot, observations, False), first)


def test_sde_remnant_is_redrawn_on_the_training_schedule(sde_pilot: RLPilot) -> None:
    observations = 3.0 * _raw_observations(13)
    k = sde_pilot.state_size - sde_pilot.noise_size
    state, mats = None, []
    for obs in observations:
        _, state = sde_pilot.predict(obs, state=state)
        mats.append(state[:, k + 1 :].copy())
    changed = [not np.array_equal(mats[i], mats[i - 1]) for i in range(1, len(mats))]
    assert changed == [i % 4 == 0 for i in range(1, len(mats))]  # every 4 steps, per row
    assert not np.array_equal(mats[0][0], mats[0][1])           # each row its own noise
    sde_pilot.reset(3)
    again = _actions(sde_pilot, observations, False)
    sde_pilot.reset(3)
    np.testing.assert_array_equal(_actions(sde_pilot, observations, False), again)
    assert np.abs(again - _actions(sde_pilot, observations, True)).max() > 1e-3


def test_predict_contract(pilot: RLPilot) -> None:
    observations = _raw_observations(15)
    batch = _actions(pilot, observations, True)
    single = _actions(pilot, observations[:, 1], True)
    np.testing.assert_allclose(single, batch[:, 1], rtol=1e-6, atol=1e-7)  # batched BLAS
    assert single.shape == (15, 2) and single.dtype == np.float32
    # episode_start returns a row to trim: the same actions as a fresh state.
    _, state = pilot.predict(observations[5], deterministic=True)
    a_reset, _ = pilot.predict(observations[0], state=state, deterministic=True,
                               episode_start=np.array([True, True]))
    np.testing.assert_array_equal(a_reset, batch[0])
    with pytest.raises(ValueError, match="pilot state of shape"):
        pilot.predict(observations[0], state=np.zeros((3, pilot.state_size)))
    with pytest.raises(ValueError, match=r"shape \(6,\) or \(n_envs, 6\)"):
        pilot.predict(np.zeros(5))


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_odd_policy_mirrors_and_trims_at_zero(algo: str, tmp_path) -> None:
    venv = make_vec_env("II", 1, interface=CFG)
    cls, policy = (PPO, OddActorCriticPolicy) if algo == "ppo" else (SAC, OddSACPolicy)
    kwargs = {} if algo == "ppo" else {"buffer_size": 10}
    model = cls(policy, venv, seed=1, device="cpu", **kwargs)
    model.save(tmp_path / "m.zip")  # and it loads back as the same odd policy
    odd = RLPilot(cls.load(tmp_path / "m.zip", device="cpu"), CFG,
                  venv.venv.interface.observation_names, algo=algo)
    observations = 3.0 * _raw_observations(30)
    a = _actions(odd, observations, True)
    np.testing.assert_allclose(_actions(odd, -observations, True), -a, atol=1e-5)
    assert np.abs(a).max() > 0.1
    np.testing.assert_array_equal(odd.linearization.trim_action, [0.0, 0.0])


def test_load_errors(pilot: RLPilot, tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="no trained pilot"):
        load_rl_pilot(tmp_path / "missing")
    (tmp_path / "pilot.json").write_text('{"format": "something else"}')
    with pytest.raises(ValueError, match="is not a pilotid RL pilot"):
        load_rl_pilot(tmp_path)
    (tmp_path / "pilot.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_rl_pilot(tmp_path)
    pilot.save(tmp_path / "p")
    doc = json.loads((tmp_path / "p" / "pilot.json").read_text())
    (tmp_path / "p" / "pilot.json").write_text(json.dumps({**doc, "version": 1}))
    with pytest.raises(ValueError, match=r"reads version 2.*no longer unpickles"):
        load_rl_pilot(tmp_path / "p")
    (tmp_path / "p" / "pilot.json").write_text(json.dumps({**doc, "weights": "../w"}))
    with pytest.raises(ValueError, match="must be a file beside it"):
        load_rl_pilot(tmp_path / "p")
    (tmp_path / "p" / "pilot.json").write_text(
        json.dumps({**doc, "policy": {**doc["policy"], "class": "os.system"}}))
    with pytest.raises(ValueError, match="incomplete or not pilotid's"):
        load_rl_pilot(tmp_path / "p")
    (tmp_path / "p" / "pilot.json").write_text(json.dumps({**doc, "weights_sha256": "0" * 64}))
    with pytest.raises(ValueError, match="SHA-256 differs"):
        load_rl_pilot(tmp_path / "p")
    (tmp_path / "p" / "pilot.json").write_text(json.dumps(doc))
    (tmp_path / "p" / "policy.safetensors").unlink()
    with pytest.raises(FileNotFoundError, match="weights"):
        load_rl_pilot(tmp_path / "p")
    with pytest.raises(ValueError, match="model observes shape"):
        RLPilot(pilot.model, InterfaceConfig(history=2), pilot.observation_names)
