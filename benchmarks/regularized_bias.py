"""Where the regularized method's remaining error comes from: bias against frequency, and
the pilot rows' delay.

Configuration II, the default IFR multiloop pilot (``ifr-linear``), the paper's
turbulence.  For each record length and seed the pilot describing functions of

- ``least-squares``: least squares, order by AIC (the baseline, same records),
- ``regularized``: the regularized method as it is by default (delay by the evidence,
  model-averaged),
- ``regularized, onset k``: the same with the pilot rows' first aircraft lag fixed at
  ``k`` samples, for the pilot's true onset (its whole-sample delay plus the
  neuromuscular filter's one sample; an oracle a user does not have) and one sample either
  side,

are compared with the exact ones.  Printed per fit and loop:

- the **bias**: the mean over seeds of ``20 log10 |Ŷ/Y|`` (dB) and of ``arg(Ŷ/Y)`` (deg)
  at 0.3, 1 and 3 rad/s, with the standard deviation over seeds; a bias that does not
  shrink with the record length is the prior's, a spread that does is the variance;
- the accuracy benchmark's metric: the median over seeds of each record's median
  ``|dB|`` over 0.5-5 rad/s;
- for the default regularized fit, the delays the evidence chose (wheel and pedal rows)
  and how far (ABIC units, at the chosen prior's hyperparameters) the true onset lay
  behind the chosen one.

The records are not the accuracy campaign's (their seeds are ``1000 + seed``), so these
numbers are an independent look at the same estimator.

Usage::

    python benchmarks/regularized_bias.py                      # 10 seeds, 1200 and 12000
    python benchmarks/regularized_bias.py --seeds 20 --lengths 600,1200,12000
    python benchmarks/regularized_bias.py --quick               # 3 seeds, 1200 only
    python benchmarks/regularized_bias.py --json out.json
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from pilotid.agents.registry import make_pilot
from pilotid.core import vocabulary as vocab
from pilotid.core.atomic import write_text
from pilotid.core.jsonio import dumps
from pilotid.envs import ApproachTask
from pilotid.experiments import simulate
from pilotid.identification.results import pair_key
from pilotid.identification.validation import validate

WHEEL, PEDAL = vocab.PILOT_CHANNELS
BANK, HEADING, SIDESLIP = vocab.AIRCRAFT_CHANNELS
LOOPS = ((WHEEL, BANK), (WHEEL, HEADING), (WHEEL, SIDESLIP), (PEDAL, SIDESLIP))
PROBES_RAD_S = (0.3, 1.0, 3.0)
BAND_RAD_S = (0.5, 5.0)
SEED_OFFSET = 1000


def fits_for(onset: int) -> dict[str, dict[str, Any]]:
    """The fits compared: label -> identifier settings."""
    out: dict[str, dict[str, Any]] = {
        "least-squares": {"method": "least-squares", "criterion": "aic"},
        "regularized": {"method": "regularized"},
    }
    for k in (onset - 1, onset, onset + 1):
        tag = "true" if k == onset else f"{k - onset:+d}"
        out[f"regularized, onset {k} ({tag})"] = {"method": "regularized", "delay": k}
    return out


def one_record(records: list[Any], fits: dict[str, dict[str, Any]], onset: int
               ) -> dict[str, Any]:
    """Every fit's log-ratio to the truth at the probes and its band error, for one seed."""
    out: dict[str, Any] = {"ratio": {}, "error_db": {}}
    for label, settings in fits.items():
        v = validate(records, methods=("ar",), bands=False, band=BAND_RAD_S, **settings)
        omega = v.omega_rad_s
        probe = [int(np.argmin(np.abs(omega - w))) for w in PROBES_RAD_S]
        pilot, aircraft = list(v.results.pilot), list(v.results.aircraft)
        ratios, errors = {}, {}
        for out_ch, src in LOOPS:
            i, j = pilot.index(out_ch), aircraft.index(src)
            r = v.estimates["ar"][probe, i, j] / v.truth[probe, i, j]
            ratios[pair_key(out_ch, src)] = (20 * np.log10(np.abs(r)), np.degrees(np.angle(r)))
            errors[pair_key(out_ch, src)] = v.error("ar", pair_key(out_ch, src)).median_abs_db
        out["ratio"][label], out["error_db"][label] = ratios, errors
        if label == "regularized":
            rows = v.results.regularization.to_dict(list(v.results.channels))["rows"]
            picks, behind = [], []
            for row in rows[: len(pilot)]:
                picks.append(int(row["delay_samples"]))
                profile = {int(k): x for k, x in row["candidates"]["delay"].items()}
                best = min(profile.values())
                behind.append(profile[onset] - best if onset in profile else float("nan"))
            out["delays"], out["onset_behind_abic"] = picks, behind
    return out


def summarize(runs: list[dict[str, Any]], fits: dict[str, Any]) -> dict[str, Any]:
    """Mean and sd over seeds of the log-ratios, median of the band errors."""
    out: dict[str, Any] = {}
    for label in fits:
        per: dict[str, Any] = {}
        for out_ch, src in LOOPS:
            key = pair_key(out_ch, src)
            db = np.array([r["ratio"][label][key][0] for r in runs])
            deg = np.array([r["ratio"][label][key][1] for r in runs])
            err = np.array([r["error_db"][label][key] for r in runs])
            per[key] = {
                "bias_db": db.mean(axis=0).tolist(), "sd_db": db.std(axis=0).tolist(),
                "bias_deg": deg.mean(axis=0).tolist(), "sd_deg": deg.std(axis=0).tolist(),
                "median_error_db": float(np.median(err)),
            }
        out[label] = per
    return out


def print_tables(n: int, summary: dict[str, Any], runs: list[dict[str, Any]], onset: int
                 ) -> None:
    probes = " / ".join(f"{w:g}" for w in PROBES_RAD_S)
    print(f"\n### {n} samples, {len(runs)} seeds\n")
    print(f"Bias at {probes} rad/s, mean over seeds (± sd): dB; deg. Last column: median "
          f"over seeds of the median |dB| over {BAND_RAD_S[0]:g}-{BAND_RAD_S[1]:g} rad/s.\n")
    for out_ch, src in LOOPS:
        key = pair_key(out_ch, src)
        print(f"**{key}**\n")
        print("| fit | gain bias dB | phase bias deg | error dB |")
        print("|---|---|---|---|")
        for label, per in summary.items():
            s = per[key]
            gain = ", ".join(f"{b:+.2f} (±{d:.2f})" for b, d in zip(s["bias_db"], s["sd_db"],
                                                                     strict=True))
            phase = ", ".join(f"{b:+.1f} (±{d:.1f})" for b, d in zip(s["bias_deg"],
                                                                     s["sd_deg"], strict=True))
            print(f"| {label} | {gain} | {phase} | {s['median_error_db']:.2f} |")
        print()
    wheel = [r["delays"][0] for r in runs]
    pedal = [r["delays"][1] for r in runs]
    behind = np.array([r["onset_behind_abic"] for r in runs])
    print(f"Delays the evidence chose (true onset {onset}): wheel {sorted(wheel)}, pedal "
          f"{sorted(pedal)}; the true onset's ABIC behind the chosen one, median over seeds: "
          f"wheel {np.nanmedian(behind[:, 0]):.1f}, pedal {np.nanmedian(behind[:, 1]):.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds per length (default 10)")
    parser.add_argument("--lengths", default="1200,12000",
                        help="record lengths, samples, comma-separated (default 1200,12000)")
    parser.add_argument("--quick", action="store_true", help="3 seeds, 1200 samples only")
    parser.add_argument("--json", metavar="FILE", help="also write every number as JSON")
    args = parser.parse_args()
    seeds = 3 if args.quick else args.seeds
    lengths = [1200] if args.quick else [int(x) for x in args.lengths.split(",")]
    warnings.simplefilter("ignore")
    task = ApproachTask("II")
    pilot, name = make_pilot("ifr-linear", task)
    onset = int(pilot.params.delay_samples) + 1      # the neuromuscular filter adds one
    fits = fits_for(onset)
    t0 = time.perf_counter()
    print(f"regularized_bias: configuration II, {name}, true onset {onset} samples "
          f"({onset * task.dt_s:.3f} s), seeds {SEED_OFFSET}..{SEED_OFFSET + seeds - 1}")
    report: dict[str, Any] = {"onset_samples": onset, "probes_rad_s": list(PROBES_RAD_S),
                              "lengths": {}}
    for n in lengths:
        runs = []
        for s in range(seeds):
            records = simulate(pilot, task, seed=SEED_OFFSET + s, n_samples=n, pilot_name=name)
            runs.append(one_record(records, fits, onset))
            print(f"  {n} samples: seed {s + 1}/{seeds} done ({time.perf_counter() - t0:.0f} s)",
                  flush=True)
        summary = summarize(runs, fits)
        print_tables(n, summary, runs, onset)
        report["lengths"][str(n)] = {"summary": summary,
                                     "delays": [r["delays"] for r in runs],
                                     "onset_behind_abic": [r["onset_behind_abic"] for r in runs]}
    print(f"\n{time.perf_counter() - t0:.0f} s")
    if args.json:
        write_text(args.json, dumps(report))


if __name__ == "__main__":
    main()
