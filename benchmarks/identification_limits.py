"""What the accuracy benchmark's records allow: the AR methods beside estimators told the truth.

``benchmarks/identification_accuracy.py`` compares every method with the exact describing
functions on configuration II's campaign cells.  This script flies **the same cells** (the
same simulation seeds, :func:`~pilotid.experiments.campaign.cells.simulate_cell`) and adds
estimators that know what no user knows, to tell how much of the remaining error any
estimator could remove:

- ``known support``: least squares of each pilot row on exactly its nonzero lags
  (:meth:`~pilotid.agents.multiloop.MultiloopPilot.arx_rows`: the own lags 1-3 and each
  aircraft output's lags ``d + 1`` and ``d + 2``, 9 coefficients of the wheel row's 75;
  :meth:`~pilotid.agents.multiloop.PilotARXRows.least_squares`): the row's conditional
  maximum-likelihood estimate once its structure is given;
- ``oracle`` (``--oracle``, slow): the fit in the pilot's own parametric family
  (lead-lag, zoh-matched, delay, limb and lag shared per limb; the time route of
  :func:`~pilotid.identification.pilot_api.fit_pilot_model`), as in
  ``benchmarks/pilot_model_accuracy.py --part oracle``.

Printed per record length and loop: the median over seeds of each record's median
``|dB|`` error over 0.5-5 rad/s with a bootstrap 90 % interval of that median, and each
method's ratio to least squares + AIC (ratio of the medians) with its bootstrap interval
(seeds resampled, 4000 draws): the accuracy benchmark's ``≤ 0.6×`` target is within reach
of an estimator only where its ratio is.

Usage::

    python benchmarks/identification_limits.py                    # 20 seeds, 600/1200/12000
    python benchmarks/identification_limits.py --seeds 60
    python benchmarks/identification_limits.py --oracle --lengths 12000
    python benchmarks/identification_limits.py --quick            # 3 seeds, 1200 only
    python benchmarks/identification_limits.py --json out.json
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
from identification_accuracy import IFR_SPEC, spec_text  # the accuracy benchmark's grid
from pilot_model_accuracy import _oracle_fit, oracle_errors  # the oracle as defined there

from pilotid.agents.multiloop import MultiloopPilot
from pilotid.core.atomic import write_text
from pilotid.core.jsonio import dumps
from pilotid.experiments.campaign.cells import simulate_cell
from pilotid.experiments.campaign.spec import parse_spec
from pilotid.identification.validation import frf_errors, validate

CHANNELS = ("delta_w/phi", "delta_w/psi", "delta_w/beta", "delta_p/beta")
BAND = (0.5, 5.0)
RATIO_TARGET = 0.6
DRAWS = 4000


def _errors(estimate: np.ndarray, records: list) -> dict[str, float]:
    truth = records[0].truth
    errs = frf_errors(estimate, truth.pilot_frf, truth.omega_rad_s, pilot=records[0].pilot,
                      aircraft=records[0].aircraft, band=BAND)
    return {e.key: e.median_abs_db for e in errs if e.key in CHANNELS}


def run(seeds: int, lengths: list[int], oracle: bool) -> dict[int, list[dict[str, Any]]]:
    """Per length, one row per seed: every method's error per loop (dB)."""
    spec = parse_spec(spec_text(IFR_SPEC, seeds, lengths), IFR_SPEC)
    out: dict[int, list[dict[str, Any]]] = {n: [] for n in lengths}
    for cell in spec.cells():
        values = cell.values
        pilot, _, records = simulate_cell(cell, spec.settings)
        if not isinstance(pilot, MultiloopPilot):
            raise RuntimeError(f"{values['pilot']}: not a scripted multiloop pilot")
        row: dict[str, Any] = {"seed": int(values["seed"])}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for method in ("least-squares", "regularized"):
                v = validate(records, band=BAND, methods=("ar",), method=method, bands=False,
                             **dict(spec.settings.identify))
                row[method] = {e.key: e.median_abs_db for e in v.errors["ar"]
                               if e.key in CHANNELS}
            rows = pilot.arx_rows().least_squares(records)
            row["known support"] = _errors(
                rows.describing_function(records[0].truth.omega_rad_s), records)
            if oracle:
                fit = _oracle_fit(records, row["seed"])
                row["oracle"] = {ch: db for ch, (db, _) in oracle_errors(fit, records).items()}
        out[int(values["n_samples"])].append(row)
        print(f"  seed {row['seed']:>3}, N {values['n_samples']:>6}: δw/φ " + ", ".join(
            f"{m} {row[m]['delta_w/phi']:.2f}" for m in row if m != "seed") + " dB", flush=True)
    return out


def summarize(data: dict[int, list[dict[str, Any]]], methods: list[str]) -> dict[str, Any]:
    """Medians, bootstrap intervals and ratios to least squares (see the docstring)."""
    rng = np.random.default_rng(0)
    summary: dict[str, Any] = {}
    for n, rows in data.items():
        draws = rng.integers(0, len(rows), (DRAWS, len(rows)))
        summary[str(n)] = {}
        for ch in CHANNELS:
            base = np.array([r["least-squares"][ch] for r in rows])
            entry = {}
            for m in methods:
                e = np.array([r[m][ch] for r in rows])
                med = np.median(e[draws], axis=1)
                ratio = med / np.median(base[draws], axis=1)
                entry[m] = {"db": float(np.median(e)),
                            "db_90": [float(v) for v in np.percentile(med, [5, 95])],
                            "ratio": float(np.median(e) / np.median(base)),
                            "ratio_90": [float(v) for v in np.percentile(ratio, [5, 95])]}
            summary[str(n)][ch] = entry
    return summary


def print_summary(summary: dict[str, Any], methods: list[str], n_seeds: int) -> None:
    for n, by_channel in summary.items():
        print(f"\nN = {n}, {n_seeds} seeds: median |dB| over 0.5-5 rad/s [bootstrap 90 %], "
              "ratio to least squares + AIC [bootstrap 90 %]")
        print(f"  {'method':<15}" + "".join(f"{c:>30}" for c in CHANNELS))
        for m in methods:
            cells = []
            for ch in CHANNELS:
                e = by_channel[ch][m]
                cells.append(f"{e['db']:.2f} dB [{e['db_90'][0]:.2f}-{e['db_90'][1]:.2f}]"
                             if m == "least-squares" else
                             f"{e['db']:.2f} x{e['ratio']:.2f} "
                             f"[{e['ratio_90'][0]:.2f}-{e['ratio_90'][1]:.2f}]")
            print(f"  {m:<15}" + "".join(f"{c:>30}" for c in cells))
        reach = [ch for ch in CHANNELS if by_channel[ch]["known support"]["ratio"] > RATIO_TARGET]
        if reach:
            print(f"  known support above {RATIO_TARGET}x least squares on: " + ", ".join(reach))


def _seeds(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 2:
        raise argparse.ArgumentTypeError(f"need a whole number of seeds >= 2, got {text!r}")
    return value


def _lengths(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",")]
    except ValueError:
        values = []
    if not values or min(values) < 200:
        raise argparse.ArgumentTypeError(
            f"need comma-separated record lengths of at least 200 samples, got {text!r}")
    return values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=_seeds, default=20, help="seeds 0 .. SEEDS-1")
    parser.add_argument("--lengths", type=_lengths, default=[600, 1200, 12000],
                        help="comma-separated record lengths (default 600,1200,12000)")
    parser.add_argument("--oracle", action="store_true",
                        help="add the parametric oracle (30-50 s per 12000-sample fit)")
    parser.add_argument("--quick", action="store_true", help="3 seeds, 1200 samples")
    parser.add_argument("--json", type=Path, default=None, help="write every number here")
    args = parser.parse_args()
    seeds = 3 if args.quick else args.seeds
    lengths = [1200] if args.quick else args.lengths
    methods = ["least-squares", "regularized", "known support"] + (
        ["oracle"] if args.oracle else [])
    t0 = time.perf_counter()
    print(f"identification limits: the accuracy campaign's cells (configuration II, "
          f"ifr-linear), {seeds} seeds, lengths {lengths}")
    data = run(seeds, lengths, args.oracle)
    summary = summarize(data, methods)
    print_summary(summary, methods, seeds)
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    if args.json is not None:
        write_text(args.json, dumps({"seeds": seeds, "lengths": lengths, "band_rad_s": BAND,
                                     "per_seed": {str(n): r for n, r in data.items()},
                                     "summary": summary}))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
