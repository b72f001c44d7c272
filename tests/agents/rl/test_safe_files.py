"""Loading never unpickles: poisoned pilots and checkpoints are refused, their payload never runs.

Each poisoned file carries a harmless payload that, if unpickled, writes a file.  The
control case shows the payload is live: stable-baselines3's own reader runs it.
"""

from __future__ import annotations

import base64
import io
import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.save_util import json_to_data

import pilotid.cli
from pilotid.agents.rl.checkpoints import Checkpoint, latest_checkpoint, restore, save_checkpoint
from pilotid.agents.rl.interface import InterfaceConfig
from pilotid.agents.rl.pilot import RLPilot, load_rl_pilot
from pilotid.agents.rl.safe_files import load_arrays, refuse_pickled
from pilotid.agents.rl.training import TrainingSettings, attach_logger, train
from pilotid.agents.rl.wrappers import make_vec_env
from pilotid.core.errors import SettingError

CFG = InterfaceConfig(delay_samples=2, history=2)


class _Payload:
    """Unpickling this calls ``exec`` with code that writes ``marker``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (exec, (f"open({str(self.marker)!r}, 'w').write('pwned')",))


def _poisoned_model_zip(path: Path, marker: Path) -> Path:
    """A genuine SB3 model.zip whose ``data`` names a cloudpickled payload."""
    venv = make_vec_env("II", 1, interface=CFG)
    PPO("MlpPolicy", venv, n_steps=16, batch_size=16, device="cpu").save(path)
    with zipfile.ZipFile(path) as zf:
        entries = {n: zf.read(n) for n in zf.namelist()}
    data = json.loads(entries["data"])
    data["policy_class"] = {":type:": "<class 'abc.ABCMeta'>", ":serialized:": base64.b64encode(
        pickle.dumps(_Payload(marker))).decode()}
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(path, "w") as zf:
        for name, blob in entries.items():
            zf.writestr(name, blob)
    return path


def test_the_payload_is_live(tmp_path) -> None:
    marker = tmp_path / "pwned.txt"
    zpath = _poisoned_model_zip(tmp_path / "model.zip", marker)
    with zipfile.ZipFile(zpath) as zf:
        json_to_data(zf.read("data").decode())  # what PPO.load would do
    assert marker.read_text() == "pwned"


def _refused_in_one_line(excinfo: pytest.ExceptionInfo, *words: str) -> None:
    text = str(excinfo.value)
    assert "\n" not in text
    for w in words:
        assert w in text, text


def test_a_poisoned_model_zip_is_refused_and_its_payload_does_not_run(tmp_path, capsys) -> None:
    marker = tmp_path / "pwned.txt"
    # 1. the zip itself, offered as the pilot
    zpath = _poisoned_model_zip(tmp_path / "zip" / "model.zip", marker)
    with pytest.raises(SettingError) as refused:
        load_rl_pilot(zpath)
    _refused_in_one_line(refused, "zip archive", "runs code when loaded", "never unpickles")
    # 2. a directory of the earlier format (pilot.json version 1 + model.zip)
    old = tmp_path / "old"
    old.mkdir()
    (old / "model.zip").write_bytes(zpath.read_bytes())
    (old / "pilot.json").write_text(json.dumps({"format": "pilotid.rl_pilot", "version": 1,
                                                "algo": "ppo", "model": "model.zip"}))
    with pytest.raises(SettingError) as refused:
        load_rl_pilot(old)
    _refused_in_one_line(refused, "model.zip", "cloudpickled")
    # 3. a current pilot with a poisoned model.zip slipped in beside it
    venv = make_vec_env("II", 1, interface=CFG)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, device="cpu")
    good = RLPilot(model, CFG, venv.venv.interface.observation_names).save(tmp_path / "good")
    load_rl_pilot(good)  # loads while it holds only weights and JSON
    (good / "model.zip").write_bytes(zpath.read_bytes())
    with pytest.raises(SettingError):
        load_rl_pilot(good / "pilot.json")
    # 4. the same through the command line: one line, exit status 2
    for pilot_dir in (old, good):
        code = pilotid.cli.main(["simulate", "--config", "II", "--pilot", str(pilot_dir),
                                 "--out", str(tmp_path / "rec.csv")])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "never unpickles" in err, err
    assert not marker.exists()
    assert not (tmp_path / "rec.csv").exists()


def test_weights_swapped_for_a_pickle_are_refused(tmp_path) -> None:
    marker = tmp_path / "pwned.txt"
    venv = make_vec_env("II", 1, interface=CFG)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, device="cpu")
    out = RLPilot(model, CFG, venv.venv.interface.observation_names).save(tmp_path / "p")
    torch.save({"w": _Payload(marker)}, out / "policy.safetensors")  # a pickle, renamed
    with pytest.raises(SettingError):
        load_rl_pilot(out)
    assert not marker.exists()


def _short_run(tmp_path: Path, **kw) -> tuple[Path, TrainingSettings]:
    settings = TrainingSettings(timesteps=256, n_envs=2, eval_episodes=1, eval_freq=0,
                                checkpoint_freq=0, remnant_share=(0.0, 0.0),
                                interface=CFG, hyperparameters={"n_steps": 64}, **kw)
    out = tmp_path / "run"
    train(settings, out, progress_bar=False)
    return out, settings


def test_a_poisoned_checkpoint_is_refused_and_its_payload_does_not_run(tmp_path, capsys) -> None:
    marker = tmp_path / "pwned.txt"
    out, settings = _short_run(tmp_path)
    # An earlier pilotid's checkpoint files (SB3 zip + VecNormalize pickle) with payloads.
    ckpt = out / "checkpoints"
    _poisoned_model_zip(ckpt / "rl_model_4096_steps.zip", marker)
    (ckpt / "rl_model_vecnormalize_4096_steps.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    bigger = TrainingSettings.from_dict({**settings.to_dict(), "timesteps": 512})
    with pytest.raises(SettingError) as refused:
        train(bigger, out, resume=True, progress_bar=False)
    _refused_in_one_line(refused, "refusing", "runs code when loaded")
    code = pilotid.cli.main(["train", "--out", str(out), "--resume", "--timesteps", "512",
                             "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    for f in ckpt.glob("rl_model_*"):
        f.unlink()
    # A current checkpoint whose replay arrays were swapped for pickled objects.
    (step,) = [p for p in ckpt.iterdir() if p.name.startswith("step_")]
    np.savez(step / "replay.npz", observations=np.array([_Payload(marker)], dtype=object))
    with pytest.raises(SettingError):
        load_arrays(step / "replay.npz")
    # ... and whose JSON was swapped for a pickle.
    (step / "checkpoint.json").write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(SettingError):
        latest_checkpoint(out)
    with pytest.raises(SettingError):
        train(bigger, out, resume=True, progress_bar=False)
    assert not marker.exists()


def test_refuse_pickled_names_the_file_and_why(tmp_path) -> None:
    (tmp_path / "stats.pkl").write_bytes(pickle.dumps({"a": 1}))
    with pytest.raises(SettingError, match=r"stats.pkl as a thing: it is a .pkl file"):
        refuse_pickled(tmp_path, what="a thing")
    disguised = tmp_path / "data.bin"
    disguised.write_bytes(pickle.dumps([1, 2]))
    with pytest.raises(SettingError, match="it is a pickle"):
        refuse_pickled(disguised, what="a thing")
    buf = io.BytesIO()
    np.savez(buf, a=np.arange(3))
    (tmp_path / "ok.npz").write_bytes(buf.getvalue())
    refuse_pickled(tmp_path / "ok.npz", what="a thing")  # plain arrays: fine


def test_sac_checkpoint_restores_weights_optimizers_and_replay_buffer(tmp_path) -> None:
    venv = make_vec_env("II", 2, interface=CFG, seed=0)
    kw = {"buffer_size": 400, "learning_starts": 50, "batch_size": 32, "device": "cpu",
          "policy_kwargs": {"net_arch": [16, 16]}}
    model = SAC("MlpPolicy", venv, seed=0, **kw)
    attach_logger(model)  # no SB3 log folder in $TMPDIR
    model.learn(120)
    path = save_checkpoint(model, tmp_path, {"algo": "sac"}, (1.0, 0.1))
    assert sorted(f.name for f in path.iterdir()) == ["checkpoint.json", "replay.npz",
                                                      "weights.safetensors"]
    fresh = SAC("MlpPolicy", make_vec_env("II", 2, interface=CFG, seed=1), seed=5, **kw)
    checkpoint = Checkpoint(path)
    assert checkpoint.steps == 120 and checkpoint.remnant_std == (1.0, 0.1)
    restore(fresh, checkpoint)
    assert fresh.num_timesteps == 120 and fresh._n_updates == model._n_updates
    for k, v in model.policy.state_dict().items():
        assert torch.equal(fresh.policy.state_dict()[k], v), k
    assert torch.equal(fresh.log_ent_coef, model.log_ent_coef)
    for name in ("actor", "critic"):
        a = getattr(model, name).optimizer.state_dict()
        b = getattr(fresh, name).optimizer.state_dict()
        for pid, entry in a["state"].items():
            for key, value in entry.items():
                assert torch.equal(b["state"][pid][key], value), (name, pid, key)
    rb_a, rb_b = model.replay_buffer, fresh.replay_buffer
    assert (rb_b.pos, rb_b.full) == (rb_a.pos, rb_a.full) == (60, False)
    for key in ("observations", "next_observations", "actions", "rewards", "dones",
                "timeouts"):
        np.testing.assert_array_equal(getattr(rb_b, key)[:60], getattr(rb_a, key)[:60])
