"""Training RL pilot surrogates with stable-baselines3 on the landing approach.

:func:`train` trains a PPO or SAC policy through the human interface
(:mod:`pilotid.agents.rl.interface`) on the native vector env (through
:class:`pilotid.envs.sb3.SB3VecEnv`) or on SB3's ``DummyVecEnv``, with

- a human remnant at the interface, independent of the policy's exploration, held at a
  requested share of control power (``remnant_share``, default the paper's 50 % of the
  wheel's, and 50 % of the pedal's where the wheel's allows it): calibrated on the policy's
  linearization at the start
  and at every evaluation (:mod:`pilotid.agents.rl.remnant`), refined on the final pilot
  by paired flights, and measured there;
- periodic evaluations of the pilot *as a pilot* (raw observations through
  :meth:`RLPilot.predict <pilotid.agents.rl.pilot.RLPilot.predict>`) on fixed turbulence
  seeds, both as ``pilotid simulate`` flies it (policy sampling and remnant: the log's
  headline numbers, and the target's) and deterministically (``"deterministic"``):
  return, bank-angle rms over the data window, loss of control; the scripted multiloop IFR
  pilot is scored the same two ways on the same seeds as the reference;
- checkpoints at rollout boundaries (:mod:`pilotid.agents.rl.checkpoints`: weights,
  JSON and, for SAC, the replay buffer, never pickled) that ``resume`` continues from;
- optionally stopping once the bank rms is within a factor of the reference with no loss
  of control (the benchmark's time-to-target).

Steps are counted in whole rollouts (PPO: ``n_steps × n_envs``; SAC: ``n_envs``):
``timesteps``, ``eval_freq`` and ``checkpoint_freq`` are rounded up to them, training
runs in chunks that end on rollout boundaries, and a resumed run ends exactly where an
uninterrupted one would.

The reward is the env's.  For PPO it is divided by a running estimate of the discounted
return's std (SB3's ``VecNormalize(norm_obs=False, norm_reward=True)``): a positive
rescaling that leaves the optimal policy unchanged and keeps the loss-of-control penalty
(up to ~80 000 reward units in one step) from swamping the value function.  Observations
are *not* normalized: the interface's fixed reference scales are part of the pilot.

Output directory
----------------
``policy.safetensors`` + ``pilot.json`` (the pilot, :func:`~pilotid.agents.rl.pilot.load_rl_pilot`),
``run.json`` (settings), ``evaluations.json`` (the evaluation log), ``learning_curve.png``,
``checkpoints/step_<N>/``.  Every file is written atomically.  A directory that already
holds a run is refused unless ``resume`` (continue it: every setting but ``timesteps``
must equal ``run.json``'s) or ``force`` (replace it: the old run's files are removed
first, so the two never mix).
"""

from __future__ import annotations

import json
import math
import shutil
import sys
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from pilotid.agents.multiloop import MultiloopPilot, MultiloopPilotParams
from pilotid.agents.rl.checkpoints import (
    CHECKPOINT_DIR,
    Checkpoint,
    restore,
    save_checkpoint,
)
from pilotid.agents.rl.checkpoints import latest_checkpoint as _latest
from pilotid.agents.rl.evaluation import evaluate_pilot
from pilotid.agents.rl.imitation import collect_demonstrations, imitate
from pilotid.agents.rl.interface import InterfaceConfig
from pilotid.agents.rl.pilot import ALGORITHMS, PILOT_FILE, WEIGHTS_FILE, RLPilot
from pilotid.agents.rl.policies import POLICIES
from pilotid.agents.rl.remnant import (
    DEFAULT_REMNANT_SHARE,
    calibrate_rl_remnant,
    measure_remnant_shares,
)
from pilotid.agents.rl.safe_files import refuse_pickled
from pilotid.agents.rl.wrappers import (
    EVALUATION_INFO_KEYS,
    VECTORIZATIONS,
    env_observation_names,
    make_vec_env,
    set_remnant_std,
)
from pilotid.core import jsonio
from pilotid.core.atomic import atomic_path, write_text
from pilotid.core.checks import whole_number
from pilotid.core.errors import OutputError, SettingError
from pilotid.envs.task import ApproachTask

__all__ = [
    "DEFAULT_HYPERPARAMETERS",
    "RUN_FILES",
    "TrainingRun",
    "TrainingSettings",
    "attach_logger",
    "latest_checkpoint",
    "train",
]

DEFAULT_HYPERPARAMETERS: Mapping[str, Mapping[str, Any]] = {
    "ppo": {
        "n_steps": 512, "batch_size": 256, "n_epochs": 10, "learning_rate": 3e-4,
        "gamma": 0.99, "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.0,
        "use_sde": True, "sde_sample_freq": 8,
        "policy_kwargs": {"net_arch": {"pi": [64, 64], "vf": [64, 64]}, "log_std_init": -2.0},
    },
    "sac": {
        "learning_rate": 3e-4, "buffer_size": 300_000, "learning_starts": 10_000,
        "batch_size": 256, "gamma": 0.99, "tau": 0.005, "train_freq": 1,
        "gradient_steps": 1,
        "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.5, "activation_fn": "tanh"},
    },
}
"""Algorithm keyword arguments per algorithm (``activation_fn`` by name; SB3's PPO
default tanh, and tanh for SAC too so that its policy is smooth at trim).

PPO explores with gSDE, noise held for 8 samples (0.42 s): white per-step Gaussian noise
at 19 Hz barely moves this aircraft within one step, so its policy gradient is mostly
noise (with it PPO first learns the wrong sign of the bank loop); temporally
correlated exploration reaches the target in about half the steps."""

RUN_FILES = ("run.json", PILOT_FILE, WEIGHTS_FILE, "model.zip", "evaluations.json",
             "learning_curve.png", CHECKPOINT_DIR)
"""What a run directory holds (``model.zip``: the pickled format of earlier pilotids)."""

_ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}
_RESUMABLE = ("timesteps",)
"""Settings a resumed run may change (the target number of steps)."""


@dataclass(frozen=True)
class TrainingSettings:
    """What to train (stored in ``run.json`` and with the pilot).

    Parameters
    ----------
    config
        Table 3 configuration "I" ... "VI".
    algo
        ``"ppo"`` or ``"sac"``.
    timesteps
        Total env steps (over all parallel envs).
    seed
        Seed of the model, the training envs and the policy's sampling.
    n_envs
        Parallel training envs.
    vectorization
        ``"native"`` (the batched env through the SB3 adapter) or ``"dummy"``.
    eval_freq
        Env steps between evaluations (0: only at the end).
    eval_episodes
        Episodes per evaluation (one per evaluation env).
    eval_seed
        Turbulence seed of the evaluation episodes (the same at every evaluation).
    checkpoint_freq
        Env steps between checkpoints (0: only at the end).
    interface
        The human interface (delay, history, lag, inputs).
    hyperparameters
        Overrides of :data:`DEFAULT_HYPERPARAMETERS` (merged one level deep).
    normalize_reward
        Divide the reward by the running return std in training (see module docstring).
    target_bank_ratio
        The target: bank rms at most this multiple of the scripted pilot's with no loss
        of control (``None``: none); evaluations record whether they meet it.
    stop_at_target
        Stop training at the first evaluation that meets the target.
    odd_policy
        Train an odd policy, ``μ(-x) = -μ(x)`` (:mod:`pilotid.agents.rl.policies`).
    warm_start
        ``"scripted"``: before RL, fit the policy to the scripted multiloop pilot flying
        ``n_envs`` approaches (:mod:`pilotid.agents.rl.imitation`); ``None``: start from
        SB3's initialization.
    env_options
        Keyword arguments of the env (reward weights, ``max_episode_steps``, ...).
    remnant_share
        Share of wheel and pedal power the interface's human remnant is held at
        (:mod:`pilotid.agents.rl.remnant`), each in ``[0, 1)``; ``(0, 0)``: no remnant.
    remnant_approaches
        Approaches flown for each paired-flight measurement of the final pilot's shares
        (one set to refine the remnant, another to measure it).
    """

    config: str = "II"
    algo: str = "ppo"
    timesteps: int = 500_000
    seed: int = 0
    n_envs: int = 8
    vectorization: str = "native"
    eval_freq: int = 50_000
    eval_episodes: int = 10
    eval_seed: int = 10_000
    checkpoint_freq: int = 100_000
    interface: InterfaceConfig = field(default_factory=InterfaceConfig)
    hyperparameters: Mapping[str, Any] = field(default_factory=dict)
    normalize_reward: bool = True
    target_bank_ratio: float | None = None
    stop_at_target: bool = True
    odd_policy: bool = True
    warm_start: str | None = None
    env_options: Mapping[str, Any] = field(default_factory=dict)
    remnant_share: tuple[float, float] = DEFAULT_REMNANT_SHARE
    remnant_approaches: int = 16

    def __post_init__(self) -> None:
        from pilotid.envs import CONFIGURATIONS

        key = str(self.config).strip().upper()
        if key not in CONFIGURATIONS:
            raise SettingError(
                f"unknown configuration {self.config!r}; valid configurations are "
                f"{', '.join(CONFIGURATIONS)} (the paper's Table 3)"
            )
        object.__setattr__(self, "config", key)
        algo = str(self.algo).strip().lower()
        if algo not in ALGORITHMS:
            raise SettingError(
                f"unknown algorithm {self.algo!r}; expected one of {list(ALGORITHMS)}"
            )
        object.__setattr__(self, "algo", algo)
        for name, low in (("timesteps", 0), ("n_envs", 1), ("eval_freq", 0),
                          ("eval_episodes", 1), ("checkpoint_freq", 0),
                          ("remnant_approaches", 2)):
            object.__setattr__(self, name, whole_number(name, getattr(self, name), minimum=low))
        if self.vectorization not in VECTORIZATIONS:
            raise SettingError(
                f"unknown vectorization {self.vectorization!r}; expected one of "
                f"{list(VECTORIZATIONS)}"
            )
        if self.warm_start not in (None, "scripted"):
            raise SettingError(
                f"unknown warm_start {self.warm_start!r}; expected None or 'scripted'"
            )
        r = self.target_bank_ratio
        if r is not None and not (math.isfinite(r) and r > 0):
            raise SettingError(f"target_bank_ratio must be None or > 0, got {r!r}")
        if isinstance(self.interface, Mapping):
            object.__setattr__(self, "interface", InterfaceConfig.from_dict(self.interface))
        dt = self.env_options.get("dt_s", self.interface.dt_s)
        if dt != self.interface.dt_s:
            raise SettingError(
                f"env_options dt_s {dt} s differs from the interface's dt_s "
                f"{self.interface.dt_s} s; set both to the same step"
            )
        try:
            share = tuple(float(v) for v in self.remnant_share)
        except (TypeError, ValueError):
            share = ()
        if len(share) != 2 or not all(math.isfinite(v) and 0.0 <= v < 1.0 for v in share):
            raise SettingError(
                f"remnant_share must be two fractions in [0, 1) (wheel, pedal), got "
                f"{self.remnant_share!r}"
            )
        object.__setattr__(self, "remnant_share", share)
        kwargs = self.algorithm_kwargs()
        if self.algo == "ppo" and int(kwargs.get("n_steps", 2048)) < 1:
            raise SettingError("n_steps must be >= 1")
        if self.algo == "sac" and kwargs.get("train_freq", 1) != 1:
            raise SettingError("pilotid trains SAC with train_freq=1 (a rollout is one step "
                               "of every env)")

    @property
    def rollout_steps(self) -> int:
        """Env steps of one rollout: PPO's ``n_steps × n_envs``, SAC's ``n_envs``."""
        if self.algo == "ppo":
            return int(self.algorithm_kwargs().get("n_steps", 2048)) * self.n_envs
        return self.n_envs

    def whole_rollouts(self, steps: int) -> int:
        """``steps`` rounded up to a whole number of rollouts (0 stays 0)."""
        r = self.rollout_steps
        return -(-int(steps) // r) * r

    @property
    def total_steps(self) -> int:
        """The steps training runs to: ``timesteps`` in whole rollouts."""
        return self.whole_rollouts(self.timesteps)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (inverse of :meth:`from_dict`)."""
        d = asdict(self)
        d["interface"] = self.interface.to_dict()
        d["hyperparameters"] = json.loads(jsonio.dumps(dict(self.hyperparameters)))
        d["env_options"] = json.loads(jsonio.dumps(dict(self.env_options)))
        d["remnant_share"] = list(self.remnant_share)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainingSettings:
        """Rebuild from :meth:`to_dict`'s output (unknown keys refused)."""
        known = set(cls.__dataclass_fields__)
        extra = sorted(set(data) - known)
        if extra:
            raise SettingError(f"unknown training settings {extra}")
        kwargs = dict(data)
        if "remnant_share" in kwargs:
            kwargs["remnant_share"] = tuple(kwargs["remnant_share"])
        return cls(**kwargs)

    def algorithm_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for the SB3 algorithm (defaults merged with overrides)."""
        kwargs: dict[str, Any] = {}
        for source in (DEFAULT_HYPERPARAMETERS[self.algo], self.hyperparameters):
            for key, value in source.items():
                if isinstance(value, Mapping) and isinstance(kwargs.get(key), dict):
                    kwargs[key] = {**kwargs[key], **value}
                else:
                    kwargs[key] = dict(value) if isinstance(value, Mapping) else value
        policy = dict(kwargs.get("policy_kwargs", {}))
        act = policy.get("activation_fn")
        if isinstance(act, str):
            if act not in _ACTIVATIONS:
                raise SettingError(f"unknown activation_fn {act!r}; expected {list(_ACTIVATIONS)}")
            policy["activation_fn"] = _ACTIVATIONS[act]
        kwargs["policy_kwargs"] = policy
        return kwargs


@dataclass
class TrainingRun:
    """The outcome of :func:`train`.

    Attributes
    ----------
    pilot
        The trained pilot (also saved in ``directory``), with its calibrated remnant.
    log
        Evaluation records: ``timesteps``, ``wall_s``, the summary of the evaluation as
        ``pilotid simulate`` flies the pilot (:meth:`Evaluation.summary
        <pilotid.agents.rl.evaluation.Evaluation.summary>`'s entries), ``"deterministic"``
        (the same without sampling and remnant), ``remnant_std`` and ``target_met``.
    reference
        The scripted multiloop pilot's evaluation summary on the same seeds (as flown,
        with ``"deterministic"``).
    directory
        The output directory.
    target_reached_at
        The first log record meeting the target, if a target was set and met.
    remnant
        The final pilot's remnant: ``std`` (deg, cm), the ``target`` shares and the shares
        ``measured`` by paired flights (:func:`~pilotid.agents.rl.remnant.measure_remnant_shares`).
    """

    pilot: RLPilot
    log: list[dict[str, Any]]
    reference: dict[str, Any]
    directory: Path
    target_reached_at: dict[str, Any] | None = None
    remnant: dict[str, Any] = field(default_factory=dict)


def latest_checkpoint(directory: str | Path) -> tuple[Path, int] | None:
    """The newest checkpoint in a run directory, ``(path, steps)``, or None.

    Raises
    ------
    SettingError
        If the checkpoints are pickled (an earlier pilotid's or someone else's).
    """
    found = _latest(directory)
    return None if found is None else (found.path, found.steps)


def _differences(before: Mapping[str, Any], now: Mapping[str, Any]) -> list[str]:
    out = []
    for key in sorted(set(before) | set(now)):
        if key in _RESUMABLE:
            continue
        if before.get(key, "<missing>") != now.get(key, "<missing>"):
            out.append(f"{key} {before.get(key, '<missing>')!r} -> {now.get(key, '<missing>')!r}")
    return out


def _holds_run(directory: Path) -> list[str]:
    return [name for name in RUN_FILES if (directory / name).exists()]


def _prepare_directory(directory: Path, *, resume: bool, force: bool) -> None:
    """Refuse a used directory (unless resume/force); with force, clear the old run."""
    if resume and force:
        raise SettingError("give either --resume (continue the run) or --force (replace it)")
    if directory.exists() and not directory.is_dir():
        raise OutputError(f"output directory {directory} is not writable: it is a file")
    used = _holds_run(directory) if directory.is_dir() else []
    if used and not (resume or force):
        raise SettingError(
            f"{directory} already holds a training run ({', '.join(used)}); pass --resume to "
            "continue it, --force to replace it, or choose another --out"
        )
    if used and force:
        for name in used:
            target = directory / name
            if target.is_dir():
                shutil.rmtree(target)
            else:
                target.unlink()
    try:
        (directory / CHECKPOINT_DIR).mkdir(parents=True, exist_ok=True)
        with atomic_path(directory / ".write-test") as tmp:
            tmp.write_bytes(b"")
        (directory / ".write-test").unlink()
    except OSError as exc:
        raise OutputError(f"output directory {directory} is not writable: {exc}") from None


def _check_resume(directory: Path, settings: TrainingSettings) -> Checkpoint:
    """The checkpoint to resume from, after checking every setting against run.json."""
    run_file = directory / "run.json"
    if not run_file.is_file():
        raise SettingError(
            f"cannot resume: {directory} has no run.json (train without --resume first, or "
            "point --out at an earlier run)"
        )
    refuse_pickled(directory, what="part of a training run")
    try:
        before = json.loads(run_file.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SettingError(f"cannot resume: {run_file} is not valid JSON ({exc})") from None
    diffs = _differences(before, settings.to_dict())
    if diffs:
        raise SettingError(
            f"cannot resume: {directory}'s run was trained with other settings: "
            + "; ".join(diffs) + " (resume with the same settings, or start anew with --force)"
        )
    found = _latest(directory)
    if found is None:
        raise SettingError(
            f"cannot resume: no checkpoint in {directory / CHECKPOINT_DIR} (train without "
            "--resume first, or point --out at an earlier run)"
        )
    if _differences(found.settings, settings.to_dict()):
        raise SettingError(f"cannot resume: checkpoint {found.path} belongs to another run")
    if found.steps > settings.total_steps:
        raise SettingError(
            f"cannot resume: the checkpoint is at {found.steps} steps, beyond the "
            f"{settings.total_steps} asked for"
        )
    return found


class _Progress(BaseCallback):
    """One tqdm bar over the whole run, fed by every env step of every chunk."""

    def __init__(self, bar: Any) -> None:
        super().__init__()
        self.bar = bar

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True


@dataclass
class _Run:
    """Mutable state of one training run (kept out of the public API)."""

    settings: TrainingSettings
    directory: Path
    eval_env: VecEnv
    task: ApproachTask
    observation_names: tuple[str, ...]
    action_low: np.ndarray
    action_high: np.ndarray
    reference: dict[str, Any]
    log: list[dict[str, Any]]
    started: float
    wall_offset: float
    remnant_std: tuple[float, float]

    def pilot(self, model: BaseAlgorithm) -> RLPilot:
        s = self.settings
        return RLPilot(
            model, s.interface.with_remnant(self.remnant_std), self.observation_names,
            self.action_low, self.action_high, algo=s.algo, seed=s.seed,
            metadata={"config": s.config, "algo": s.algo, "seed": s.seed,
                      "timesteps": int(model.num_timesteps), "training": s.to_dict(),
                      "reference": self.reference},
        )

    def calibrate(self, model: BaseAlgorithm, venv: VecEnv) -> None:
        """Hold the remnant at its share for the current policy (linearized, exact)."""
        share = self.settings.remnant_share
        if not any(share):
            std = (0.0, 0.0)
        else:
            try:
                std = calibrate_rl_remnant(self.pilot(model), self.task, share)
            except SettingError:
                return  # the policy does not fly yet: keep the remnant in force
        self.remnant_std = std
        set_remnant_std(venv, std)

    def evaluate(self, model: BaseAlgorithm) -> bool:
        """Log one evaluation (as flown, and deterministic); True when the target is met."""
        s = self.settings
        pilot = self.pilot(model)
        flown = evaluate_pilot(pilot, self.eval_env, s.eval_episodes, seed=s.eval_seed,
                               deterministic=False).summary()
        det = evaluate_pilot(pilot, self.eval_env, s.eval_episodes, seed=s.eval_seed,
                             deterministic=True).summary()
        record = {"timesteps": int(model.num_timesteps),
                  "wall_s": self.wall_offset + time.perf_counter() - self.started,
                  **flown, "deterministic": det, "remnant_std": list(self.remnant_std)}
        record["target_met"] = self.target_met(record)
        self.log.append(record)
        self.write_log()
        return bool(record["target_met"])

    def target_met(self, record: Mapping[str, Any]) -> bool:
        ratio = self.settings.target_bank_ratio
        return ratio is not None and record["loss_of_control"] == 0 and (
            record["bank_rms_deg"] <= ratio * self.reference["bank_rms_deg"]
        )

    def write_log(self) -> None:
        doc = {"reference": self.reference, "evaluations": self.log,
               "evaluation": "as pilotid simulate flies the pilot (policy sampling and the "
                             "interface remnant); 'deterministic': neither"}
        write_text(self.directory / "evaluations.json", jsonio.dumps(doc, indent=2) + "\n")


def _scripted(
    settings: TrainingSettings, names: tuple[str, ...], seed: int | None = None
) -> MultiloopPilot:
    """The scripted multiloop pilot at the run's step: reference and warm-start teacher."""
    params = MultiloopPilotParams(dt_s=settings.interface.dt_s)
    return MultiloopPilot(params, observation_names=names, seed=seed)


def _training_env(settings: TrainingSettings, seed: int) -> VecEnv:
    venv = make_vec_env(
        settings.config, settings.n_envs, interface=settings.interface,
        vectorization=settings.vectorization, seed=seed, env_options=settings.env_options,
        remnant_seed=seed + 104_729,
    )
    if settings.normalize_reward and settings.algo == "ppo":
        gamma = float(settings.algorithm_kwargs().get("gamma", 0.99))
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=gamma)
    return venv


def attach_logger(model: BaseAlgorithm, verbose: int = 0) -> None:
    """SB3's table on standard output when ``verbose``, and no log folder: left to itself,
    ``learn()`` creates ``$TMPDIR/SB3-<date>`` on every call even to print to stdout only.
    Call it on any SB3 model before ``learn()``."""
    from stable_baselines3.common.logger import HumanOutputFormat, Logger

    formats = [HumanOutputFormat(sys.stdout)] if verbose else []
    model.set_logger(Logger(folder=None, output_formats=formats))


def _build_model(
    settings: TrainingSettings,
    venv: VecEnv,
    names: tuple[str, ...],
    checkpoint: Checkpoint | None,
    verbose: int,
) -> BaseAlgorithm:
    """A fresh model (warm-started if asked) or the checkpoint's, on ``venv``."""
    algo_cls = ALGORITHMS[settings.algo]
    policy = POLICIES[settings.algo] if settings.odd_policy else "MlpPolicy"
    model = algo_cls(policy, venv, seed=settings.seed, device="cpu", verbose=verbose,
                     **settings.algorithm_kwargs())
    attach_logger(model, verbose)
    if checkpoint is not None:
        restore(model, checkpoint)
        return model
    if settings.warm_start == "scripted":
        demo = collect_demonstrations(
            _scripted(settings, names, seed=settings.seed), settings.config,
            settings.interface, n_envs=settings.n_envs, seed=settings.seed + 7_919,
            env_options=dict(settings.env_options),
        )
        fit = imitate(model, *demo, seed=settings.seed)
        if verbose:
            print(f"warm start: {fit.n_samples} samples, r2 {fit.r2}")
    return model


def _boundaries(settings: TrainingSettings, start: int) -> list[tuple[int, bool, bool]]:
    """``(steps, evaluate, checkpoint)`` at the rollout boundaries after ``start``."""
    total = settings.total_steps
    marks: dict[int, list[bool]] = {}
    for freq, slot in ((settings.whole_rollouts(settings.eval_freq), 0),
                       (settings.whole_rollouts(settings.checkpoint_freq), 1)):
        if freq:
            for k in range((start // freq + 1) * freq, total, freq):
                marks.setdefault(k, [False, False])[slot] = True
    marks[total] = [True, True]
    return [(k, *v) for k, v in sorted(marks.items()) if k > start]


def _final_remnant(run: _Run, model: BaseAlgorithm, venv: VecEnv) -> dict[str, Any]:
    """Refine the remnant on the final policy by paired flights, then measure it."""
    s = run.settings
    out: dict[str, Any] = {"target": list(s.remnant_share)}
    if any(s.remnant_share):
        try:
            n = s.remnant_approaches
            run.remnant_std = calibrate_rl_remnant(run.pilot(model), run.task, s.remnant_share,
                                                   refine=True, seeds=tuple(range(n)))
            set_remnant_std(venv, run.remnant_std)
            shares = measure_remnant_shares(run.pilot(model), run.task,
                                            seeds=tuple(range(1000, 1000 + n)))
            out["measured"] = shares.to_dict()
        except SettingError as exc:
            out["measured"] = None
            out["note"] = str(exc)
    out["std"] = list(run.remnant_std)
    return out


def train(
    settings: TrainingSettings,
    directory: str | Path,
    *,
    resume: bool = False,
    force: bool = False,
    progress_bar: bool = True,
    verbose: int = 0,
    torch_threads: int | None = 1,
    time_limit_s: float | None = None,
) -> TrainingRun:
    """Train a pilot and write it, its log and its learning curve to ``directory``.

    Parameters
    ----------
    settings
        What to train.
    directory
        Output directory (created).  One that already holds a run is refused unless
        ``resume`` or ``force``.
    resume
        Continue from the latest checkpoint in ``directory`` up to ``settings.timesteps``;
        every other setting must be ``run.json``'s.  The evaluation log continues too.
    force
        Replace the run in ``directory``: its files are removed first.
    progress_bar
        Show a progress bar (tqdm).
    verbose
        SB3's verbosity.
    torch_threads
        ``torch.set_num_threads`` for the run (small networks run fastest on one
        thread); ``None`` leaves torch's setting alone.
    time_limit_s
        Stop training (at the next evaluation boundary, with a last evaluation) after
        this many seconds of this call.

    Raises
    ------
    SettingError
        If the directory holds a run and neither ``resume`` nor ``force`` is given; if
        resuming without a checkpoint or with any setting but ``timesteps`` changed; if
        a checkpoint is pickled.
    OutputError
        If the directory cannot be written.
    """
    started = time.perf_counter()
    out = Path(directory)
    _prepare_directory(out, resume=resume, force=force)
    if torch_threads is not None:
        torch.set_num_threads(int(torch_threads))
    checkpoint = _check_resume(out, settings) if resume else None
    task = ApproachTask(settings.config, **{k: v for k, v in settings.env_options.items()
                                            if k != "max_episode_steps"})

    eval_env = make_vec_env(settings.config, settings.eval_episodes,
                            vectorization=settings.vectorization,
                            info_keys=EVALUATION_INFO_KEYS, env_options=settings.env_options)
    names = env_observation_names(eval_env)
    scripted = _scripted(settings, names)
    reference = {
        **evaluate_pilot(scripted, eval_env, settings.eval_episodes, seed=settings.eval_seed,
                         deterministic=False).summary(),
        "deterministic": evaluate_pilot(scripted, eval_env, settings.eval_episodes,
                                        seed=settings.eval_seed, deterministic=True).summary(),
    }
    log: list[dict[str, Any]] = []
    if checkpoint is not None and (out / "evaluations.json").is_file():
        old = json.loads((out / "evaluations.json").read_text(encoding="utf-8"))
        log = [r for r in old.get("evaluations", []) if r["timesteps"] <= checkpoint.steps]
    start = checkpoint.steps if checkpoint else 0
    venv = _training_env(settings, settings.seed + start)
    model = _build_model(settings, venv, names, checkpoint, verbose)
    write_text(out / "run.json", jsonio.dumps(settings.to_dict(), indent=2) + "\n")

    action_space = eval_env.action_space
    initial_std = checkpoint.remnant_std if checkpoint else (
        MultiloopPilotParams().remnant_std if any(settings.remnant_share) else (0.0, 0.0))
    run = _Run(settings, out, eval_env, task, names,
               np.asarray(action_space.low, float), np.asarray(action_space.high, float),
               reference, log, started, log[-1]["wall_s"] if log else 0.0, initial_std)
    set_remnant_std(venv, run.remnant_std)
    if checkpoint is None:
        run.calibrate(model, venv)
    if not run.log:
        run.evaluate(model)  # the untrained policy: where the learning curve starts

    bar = None
    if progress_bar:
        from tqdm.auto import tqdm

        bar = tqdm(total=settings.total_steps, initial=start, unit="step",
                   desc=f"{settings.algo.upper()} {settings.config}")
    stop_at = None if time_limit_s is None else started + time_limit_s
    stopped = False
    first = checkpoint is None
    try:
        for steps, do_eval, do_checkpoint in _boundaries(settings, start):
            chunk = steps - int(model.num_timesteps)
            model.learn(chunk, callback=_Progress(bar) if bar is not None else None,
                        reset_num_timesteps=first, progress_bar=False)
            first = False
            if int(model.num_timesteps) != steps:
                raise RuntimeError(
                    f"training stopped at {model.num_timesteps} steps, not at the rollout "
                    f"boundary {steps}"
                )
            out_of_time = stop_at is not None and time.perf_counter() >= stop_at
            if do_eval or out_of_time:
                run.calibrate(model, venv)
                met = run.evaluate(model) and settings.stop_at_target
                stopped = met
                if met or out_of_time:
                    do_checkpoint = True
            if do_checkpoint:
                save_checkpoint(model, out, settings.to_dict(), run.remnant_std)
            if stopped or out_of_time:
                break
    finally:
        if bar is not None:
            bar.close()
    if not run.log or run.log[-1]["timesteps"] != model.num_timesteps:
        run.calibrate(model, venv)
        run.evaluate(model)
    remnant = _final_remnant(run, model, venv)
    save_checkpoint(model, out, settings.to_dict(), run.remnant_std)
    pilot = run.pilot(model)
    pilot.metadata["stopped_at_target"] = stopped
    pilot.metadata["remnant"] = remnant
    pilot.save(out)
    from pilotid.agents.rl.plots import plot_learning_curve

    plot_learning_curve(run.log, out / "learning_curve.png", reference=reference,
                        target_ratio=settings.target_bank_ratio)
    venv.close()
    eval_env.close()
    reached = next((r for r in run.log if r.get("target_met")), None)
    return TrainingRun(pilot, run.log, reference, out, reached, remnant)
