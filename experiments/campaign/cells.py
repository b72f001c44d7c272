"""One cell of a campaign: simulate once, identify with each method, validate, make rows.

A **cell** is one combination of the cell-level grid values (configuration, pilot, seed,
record length, ...; :mod:`pilotid.experiments.campaign.keys`).  It flies one
:func:`~pilotid.experiments.rollout.simulate` request and fits every combination of the
fit-stage values (the identification ``method`` s) to those same records with
:func:`~pilotid.identification.validation.validate`; the spectral baselines
(``open-loop``, ``instrument``; :mod:`pilotid.identification.baselines`) are computed once
per cell.  Each estimate gives one **row** per pilot describing function (channel
``delta_w/phi`` ...): its errors against the truth over the band, the AR method's order,
structure verdict and bands, and the time it took.

Random streams derive from the cell's key alone (:func:`stream_seed`: a SHA-256 of the
key's canonical JSON feeds :class:`numpy.random.SeedSequence`), never from the order of
the cells, the worker that runs them or Python's ``hash()``; the rollout seed is stored in
each row (``sim_seed``), so ``pilotid simulate --seed SIM_SEED`` replays a cell's record.

An error of the user's kind (:class:`~pilotid.core.errors.PilotidError`: a pilot that
loses control, a record too short for the order searched) is recorded in the rows
(``error``) instead of stopping the campaign; anything else is a bug and propagates.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import sys
import time
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pilotid.core import vocabulary as vocab
from pilotid.core.errors import PilotidError, SettingError
from pilotid.experiments.campaign.keys import FIT_STAGE, GRID_KEYS, CellSetup

__all__ = [
    "BASELINES",
    "ROW_FIELDS",
    "TIMING_COLUMNS",
    "CampaignSettings",
    "Cell",
    "ValidateSettings",
    "build_pilot",
    "build_task",
    "channel_keys",
    "load_trained_pilot",
    "one_thread",
    "run_cell",
    "run_chunk",
    "simulate_cell",
    "stream_seed",
]

BASELINES = ("open-loop", "instrument")
"""Spectral estimators that may be validated beside the AR method (once per cell)."""

ROW_FIELDS: dict[str, str] = {
    "pilot_name": "string",
    "estimator": "string",
    "channel": "string",
    "zero_truth": "bool",
    "median_abs_db": "float64",
    "median_abs_deg": "float64",
    "median_estimate_db": "float64",
    "coverage_magnitude": "float64",
    "coverage_phase": "float64",
    "band_width_db": "float64",
    "band_width_deg": "float64",
    "band_level": "float64",
    "order": "int64",
    "structure_applicable": "bool",
    "max_abs_eps": "float64",
    "n_records": "int64",
    "n_samples_fitted": "int64",
    "runtime_s": "float64",
    "simulate_s": "float64",
    "cell_s": "float64",
    "sim_seed": "int64",
    "bootstrap_seed": "int64",
    "cell": "int64",
    "error": "string",
    "warning": "string",
}
"""Columns of a row after the grid keys, with their Parquet types.

``pilot_name`` is the pilot that flew (``auto`` resolved; ``trained:DIR`` for a trained
one).  ``estimator`` is ``ar`` for the AR method (then ``method`` is its identification method)
or a baseline's name (then ``method`` is that name too).  Errors over the band: median
``|dB|`` and ``|deg|`` against the truth (``nan`` where the truth is identically zero:
``zero_truth``, with ``median_estimate_db`` the estimate's level); ``coverage_*``: share
of in-band frequencies where the truth lies inside the AR method's pointwise bands of
level ``band_level``; ``band_width_*``: the median in-band width of those bands (dB may
be ``inf`` where the magnitude band reaches zero, deg then 360).  ``order``,
``structure_applicable`` and ``max_abs_eps`` (largest pilot-aircraft |ε|, Table 4) are
the AR fit's.  Times in s: ``runtime_s`` of this estimate, ``simulate_s`` of the cell's
rollout, ``cell_s`` of the whole cell.  ``cell`` is the cell's index in the plan.
"""

TIMING_COLUMNS = ("runtime_s", "simulate_s", "cell_s")
"""Columns that measure time: the only ones that differ between runs of one spec."""

_SEED_MASK = (1 << 63) - 1


@dataclass(frozen=True)
class ValidateSettings:
    """The spec's ``[validate]`` table (see :mod:`pilotid.experiments.campaign.spec`)."""

    band_rad_s: tuple[float, float] = (0.5, 5.0)
    bands: bool = True
    bands_max_samples: int | None = None
    n_bootstrap: int = 200
    level: float = 0.9
    baselines: tuple[str, ...] = BASELINES
    nperseg: int | None = None

    def bands_for(self, n_samples: int) -> bool:
        """Whether a cell of ``n_samples`` samples gets bootstrap bands."""
        return self.bands and (self.bands_max_samples is None
                               or n_samples <= self.bands_max_samples)


@dataclass(frozen=True)
class Cell:
    """One combination of cell-level grid values; ``key`` keeps the table's order."""

    index: int
    key: tuple[tuple[str, Any], ...]

    @property
    def values(self) -> dict[str, Any]:
        """The key as a dict."""
        return dict(self.key)


@dataclass(frozen=True)
class CampaignSettings:
    """Everything a worker needs besides the cells (plain, picklable data).

    Attributes
    ----------
    task
        The spec's ``[task]`` options, as ``(name, value)`` pairs.
    identify
        The spec's ``[identify]`` settings.
    validate
        The spec's ``[validate]`` table.
    fits
        Each combination of fit-stage values, e.g. ``((("method", "yule-walker"),), ...)``.
    pilot_paths
        Trained pilots: the name as written → the resolved directory.
    columns
        The grid columns of the rows, in order.
    """

    task: tuple[tuple[str, Any], ...]
    identify: tuple[tuple[str, Any], ...]
    validate: ValidateSettings
    fits: tuple[tuple[tuple[str, Any], ...], ...]
    pilot_paths: tuple[tuple[str, str], ...] = ()
    columns: tuple[str, ...] = field(default=())


def stream_seed(key: Sequence[tuple[str, Any]], purpose: str) -> int:
    """A seed in ``[0, 2**63)`` for one random stream of a cell, from its key alone.

    Parameters
    ----------
    key
        ``(name, value)`` pairs (JSON-able values).
    purpose
        Which stream (``"simulate"``, ``"bootstrap"``).
    """
    text = json.dumps([purpose, [[k, v] for k, v in key]], separators=(",", ":"))
    entropy = int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:16], "little")
    state = np.random.SeedSequence(entropy).generate_state(1, dtype=np.uint64)[0]
    return int(state) & _SEED_MASK


def channel_keys() -> list[str]:
    """Every pilot describing function ``output/source``, in the identifier's order."""
    from pilotid.identification.results import pair_key

    return [pair_key(o, s) for o in vocab.PILOT_CHANNELS for s in vocab.AIRCRAFT_CHANNELS]


# --- building what a cell flies ---------------------------------------------------------------
def setup_for(cell: Cell, settings: CampaignSettings) -> CellSetup:
    """The :class:`CellSetup` of ``cell``: the ``[task]`` options, then every key applied."""
    setup = CellSetup(task_options=dict(settings.task))
    for name, value in cell.key:
        GRID_KEYS[name].apply(setup, value)
    setup.pilot_path = dict(settings.pilot_paths).get(setup.pilot)
    return setup


def build_task(setup: CellSetup) -> Any:
    """The :class:`~pilotid.envs.task.ApproachTask` of a setup."""
    from pilotid.envs.task import ApproachTask

    return ApproachTask(setup.config, **setup.task_options)


_TRAINED: dict[str, Any] = {}


def load_trained_pilot(path: str) -> Any:
    """A trained pilot's directory, loaded once per process.

    Raises
    ------
    SettingError
        If the directory does not load (whatever the reason: a missing or foreign
        ``pilot.json``, a damaged ``model.zip``); the message names the directory.
    """
    if path not in _TRAINED:
        from pilotid.agents.rl.pilot import load_rl_pilot
        from pilotid.core.errors import MissingDependencyError

        try:
            _TRAINED[path] = load_rl_pilot(path)
        except MissingDependencyError:
            raise
        except Exception as exc:  # a user's file: any failure to load is bad input
            message = " ".join(str(exc).split()) or type(exc).__name__
            raise SettingError(f"the trained pilot {path} does not load: {message}") from None
    return _TRAINED[path]


def build_pilot(setup: CellSetup, task: Any) -> tuple[Any, str]:
    """The pilot of a setup, built for ``task``, and the name for the record's metadata.

    Raises
    ------
    SettingError
        For a pilot that does not fly the task (e.g. ``vfr-feedforward`` under IFR), a
        trained pilot that does not load, or a pilot-stage key (``remnant_share``) given
        for a pilot it does not apply to.
    TaskMismatchError
        For a trained pilot trained on another step or other observations.
    """
    from pilotid.agents.base import check_pilot_task
    from pilotid.agents.multiloop import MultiloopPilot, MultiloopPilotParams
    from pilotid.agents.registry import make_pilot
    from pilotid.envs.configurations import FlightRule

    if setup.params_transforms:
        name = setup.pilot
        if name == "auto":
            name = "vfr-feedforward" if task.flight_rule is FlightRule.VFR else "ifr-linear"
        if name != "ifr-linear":
            keys = ", ".join(f"grid.{k}" for k, _ in setup.params_transforms)
            raise SettingError(
                f"{keys} applies to the scripted feedback pilot ifr-linear only; the pilot "
                f"{setup.pilot!r} in configuration {setup.config} is "
                + (name if setup.pilot_path is None else "a trained pilot")
            )
        params = MultiloopPilotParams(dt_s=task.dt_s)
        for key, transform in setup.params_transforms:
            try:
                params = transform(params, setup)
            except SettingError as exc:
                raise SettingError(f"grid.{key}: {exc}") from None
        return MultiloopPilot.for_task(task, params=params), name
    if setup.pilot_path is not None:
        pilot = load_trained_pilot(setup.pilot_path)
        check_pilot_task(pilot, task)
        return pilot, f"trained:{Path(setup.pilot_path).name}"
    return make_pilot(setup.pilot, task)


# --- running a cell ---------------------------------------------------------------------------
def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value


def _median_width(bounds: np.ndarray, mask: np.ndarray, i: int, j: int) -> float:
    width = bounds[1, mask, i, j] - bounds[0, mask, i, j]
    return float(np.median(width))


def _error_rows(base: dict[str, Any], message: str) -> list[dict[str, Any]]:
    return [dict(base, channel=c, error=message) for c in channel_keys()]


def _base_row(cell: Cell, settings: CampaignSettings, estimator: str,
              fit: Mapping[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(settings.columns)
    row.update(dict.fromkeys(ROW_FIELDS))
    row.update(cell.values)
    row.update(fit)
    if estimator != "ar":
        row["method"] = estimator
    row["estimator"] = estimator
    row["cell"] = cell.index
    return row


def _fit_ar(records: list[Any], cell: Cell, settings: CampaignSettings,
            fit: tuple[tuple[str, Any], ...], n_samples: int) -> list[dict[str, Any]]:
    from pilotid.identification.validation import validate

    setup = CellSetup(identify=dict(settings.identify))
    for name, value in fit:
        GRID_KEYS[name].apply(setup, value)
    val = settings.validate
    boot_seed = stream_seed((*cell.key, *fit), "bootstrap")
    base = _base_row(cell, settings, "ar", dict(fit))
    base.update(bootstrap_seed=boot_seed, n_records=len(records))
    with_bands = val.bands_for(n_samples)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            v = validate(records, band=val.band_rad_s, methods=("ar",), bands=with_bands,
                         n_bootstrap=val.n_bootstrap, level=val.level, seed=boot_seed,
                         **setup.identify)
    except PilotidError as exc:
        return _error_rows(dict(base, runtime_s=time.perf_counter() - t0),
                           " ".join(str(exc).split()))
    runtime = time.perf_counter() - t0
    notes = sorted({" ".join(str(w.message).split()) for w in caught})
    base.update(
        runtime_s=runtime, order=int(v.order), structure_applicable=bool(v.structure_applicable),
        max_abs_eps=float(v.max_abs_cross_correlation), n_samples_fitted=int(v.n_samples),
        warning="; ".join(notes) or None,
    )
    pilot, aircraft = v.results.pilot, v.results.aircraft
    omega = v.omega_rad_s
    mask = (omega >= val.band_rad_s[0]) & (omega <= val.band_rad_s[1])
    rows = []
    for e in v.errors["ar"]:
        row = dict(base, channel=e.key, zero_truth=bool(e.zero_truth),
                   median_abs_db=e.median_abs_db, median_abs_deg=e.median_abs_deg,
                   median_estimate_db=e.median_estimate_db)
        if v.bands is not None:
            i, j = list(pilot).index(e.output), list(aircraft).index(e.source)
            row.update(
                coverage_magnitude=e.coverage_magnitude, coverage_phase=e.coverage_phase,
                band_width_db=_median_width(v.bands.pilot_frf_magnitude_db, mask, i, j),
                band_width_deg=_median_width(v.bands.pilot_frf_phase_deg, mask, i, j),
                band_level=val.level,
            )
        rows.append(row)
    return rows


def _fit_baseline(records: list[Any], cell: Cell, settings: CampaignSettings,
                  estimator: str) -> list[dict[str, Any]]:
    from pilotid.identification.baselines import instrument_frf, open_loop_frf
    from pilotid.identification.errors import RecordError
    from pilotid.identification.validation import default_nperseg, frf_errors

    val = settings.validate
    base = _base_row(cell, settings, estimator, {})
    base["n_records"] = len(records)
    first = records[0]
    pilot, aircraft, truth = first.pilot, first.aircraft, first.truth
    nperseg = val.nperseg or default_nperseg(min(r.n_samples for r in records))
    t0 = time.perf_counter()
    try:
        if estimator == "open-loop":
            est = open_loop_frf([r.select([*pilot, *aircraft]).data for r in records],
                                truth.omega_rad_s, first.dt, n_pilot=len(pilot),
                                nperseg=nperseg)
        else:
            inst = first.instrument
            if len(inst) != len(aircraft):
                raise RecordError(
                    f"the instrument method needs {len(aircraft)} measured disturbances; "
                    f"the records have {len(inst)}"
                )
            est = instrument_frf([r.select([*pilot, *aircraft, *inst]).data for r in records],
                                 truth.omega_rad_s, first.dt, n_pilot=len(pilot),
                                 n_aircraft=len(aircraft), nperseg=nperseg)
        errors = frf_errors(est, truth.pilot_frf, truth.omega_rad_s, pilot=pilot,
                            aircraft=aircraft, band=val.band_rad_s)
    except PilotidError as exc:
        return _error_rows(dict(base, runtime_s=time.perf_counter() - t0),
                           " ".join(str(exc).split()))
    except np.linalg.LinAlgError as exc:  # too few Welch segments for the 3x3 spectra
        shortest = min(r.n_samples for r in records)
        return _error_rows(
            dict(base, runtime_s=time.perf_counter() - t0),
            f"the {estimator} estimate failed ({exc}): records of {shortest} samples give "
            f"too few Welch segments of {nperseg} samples for the cross-spectral matrices",
        )
    base.update(runtime_s=time.perf_counter() - t0,
                n_samples_fitted=sum(r.n_samples for r in records))
    return [dict(base, channel=e.key, zero_truth=bool(e.zero_truth),
                 median_abs_db=e.median_abs_db, median_abs_deg=e.median_abs_deg,
                 median_estimate_db=e.median_estimate_db) for e in errors]


def simulate_cell(cell: Cell, settings: CampaignSettings) -> tuple[Any, str, list[Any]]:
    """The pilot, its name and the records of ``cell``, as :func:`run_cell` flies them
    (seed :func:`stream_seed` of the cell's key): the same records for any script that
    studies a campaign's cells."""
    from pilotid.experiments.rollout import simulate

    setup = setup_for(cell, settings)
    task = build_task(setup)
    pilot, pilot_name = build_pilot(setup, task)
    records = simulate(pilot, task, seed=stream_seed(cell.key, "simulate"),
                       pilot_name=pilot_name, **setup.simulate_options)
    return pilot, pilot_name, records


def run_cell(cell: Cell, settings: CampaignSettings) -> list[dict[str, Any]]:
    """Simulate ``cell``, fit and validate every estimate; its rows in a fixed order.

    Rows come per fit (in the spec's order), then per baseline, each with one row per
    channel (:func:`channel_keys`).
    """
    t_cell = time.perf_counter()
    sim_seed = stream_seed(cell.key, "simulate")
    rows: list[dict[str, Any]] = []
    estimates = [("ar", fit) for fit in settings.fits]
    estimates += [(b, ()) for b in settings.validate.baselines]
    t0 = time.perf_counter()
    pilot_name = None
    try:
        _, pilot_name, records = simulate_cell(cell, settings)
    except PilotidError as exc:
        message = " ".join(str(exc).split())
        for estimator, fit in estimates:
            rows += _error_rows(_base_row(cell, settings, estimator, dict(fit)), message)
    else:
        simulate_s = time.perf_counter() - t0
        n_samples = sum(r.n_samples for r in records)
        for estimator, fit in estimates:
            if estimator == "ar":
                new = _fit_ar(records, cell, settings, fit, n_samples)
            else:
                new = _fit_baseline(records, cell, settings, estimator)
            for row in new:
                row["simulate_s"] = simulate_s
            rows += new
    cell_s = time.perf_counter() - t_cell
    for row in rows:
        row.update(sim_seed=sim_seed, cell_s=cell_s, pilot_name=pilot_name)
    return [{k: _plain(v) for k, v in row.items()} for row in rows]


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """One BLAS/OpenMP thread (threadpoolctl) and one torch thread, restored afterwards.

    Every engine runs its chunks under it, so that results never depend on how many
    threads a process happened to have (and workers do not oversubscribe the CPUs).
    """
    from threadpoolctl import threadpool_limits

    torch = sys.modules.get("torch")
    saved = torch.get_num_threads() if torch is not None else None
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        if torch is not None and saved is not None:
            torch.set_num_threads(saved)


def run_chunk(settings: CampaignSettings, cells: Sequence[Cell]) -> list[dict[str, Any]]:
    """Run the cells of one chunk in order (the task of every engine's worker)."""
    rows: list[dict[str, Any]] = []
    with one_thread():
        for cell in cells:
            torch = sys.modules.get("torch")
            if torch is not None and torch.get_num_threads() != 1:
                torch.set_num_threads(1)
            rows += run_cell(cell, settings)
    return rows


def fit_combinations(grid: Mapping[str, Sequence[Any]]) -> tuple[tuple[tuple[str, Any], ...],
                                                                   ...]:
    """Every combination of the fit-stage values of ``grid``, in table order."""
    import itertools

    names = [k for k in GRID_KEYS if k in grid and GRID_KEYS[k].stage == FIT_STAGE]
    return tuple(tuple(zip(names, combo, strict=True))
                 for combo in itertools.product(*(grid[k] for k in names)))
