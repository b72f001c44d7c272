"""How well does each identification method recover a known pilot?  Configuration II,
every method side by side, 600 … 24000 samples, 20 seeds — run as two campaigns.

The grid is a campaign spec, ``benchmarks/campaigns/accuracy.toml`` (configuration II, the
IFR multiloop pilot ``ifr-linear``, the paper's turbulence; beyond one 1200-sample data
window the runs are pooled), run with :func:`pilotid.experiments.campaign.run_campaign`
(local process pool, resumable).  For each seed and record length the pilot describing
functions of

- ``least-squares``: least squares, order by AIC (TIMSAC's MULBAR),
- ``yule-walker``: Whittle's recursion, order by AIC (TIMSAC's MULMAR),
- ``regularized``: kernel-regularized rows tuned by empirical Bayes,
- ``open-loop`` and ``instrument``: the spectral baselines (the second uses the measured
  turbulence),

are compared with the exact ones over 0.5-5 rad/s.  Printed per method, channel and
length: the median over seeds of each record's median |gain error| (dB) and |phase error|
(deg) with the 10th-90th percentile of the gain error over seeds; the 90 % bands' coverage
of the truth (magnitude / phase, mean over seeds) and their median width (dB / deg); the
structure-check verdicts and the AR orders.  The structure check's other half is the second
spec, ``benchmarks/campaigns/accuracy_vfr.toml``: configuration I (VFR) flown by the
felt-gust feedforward pilot, where every method must say "not applicable".  Then the
regularized method's targets and the default-method criterion are checked.

The campaign's own HTML report (error against length with the spread over seeds, verdict
rates, band coverage and width, runtimes) is written to ``OUT/ifr/report/index.html``; the
README's Validation table is this script's output.

Usage::

    python benchmarks/identification_accuracy.py                  # 20 seeds, 600-24000
    python benchmarks/identification_accuracy.py --quick          # 3 seeds, 3 lengths
    python benchmarks/identification_accuracy.py --seeds 5 --lengths 1200,12000
    python benchmarks/identification_accuracy.py --json out.json  # also write every number

The full run took 96 s on the 2-core machine (2 workers).

A rerun with the same settings resumes from ``--out`` (finished chunks are skipped); other
settings need another ``--out`` (or ``--force``, which replaces the old results).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from pilotid.core import vocabulary as vocab
from pilotid.core.atomic import write_text
from pilotid.core.jsonio import dumps
from pilotid.experiments.campaign import load_campaign, run_campaign
from pilotid.experiments.campaign.report import write_report
from pilotid.experiments.campaign.spec import parse_spec
from pilotid.experiments.campaign.summary import band_summary, error_summary, verdict_summary
from pilotid.identification.results import pair_key

HERE = Path(__file__).resolve().parent
IFR_SPEC = HERE / "campaigns" / "accuracy.toml"
VFR_SPEC = HERE / "campaigns" / "accuracy_vfr.toml"
WHEEL, PEDAL = vocab.PILOT_CHANNELS
BANK, HEADING, SIDESLIP = vocab.AIRCRAFT_CHANNELS
# the loops the IFR pilot closes (its pedal answers sideslip only)
CHANNELS = tuple(pair_key(o, s) for o, s in
                 ((WHEEL, BANK), (WHEEL, HEADING), (WHEEL, SIDESLIP), (PEDAL, SIDESLIP)))
AR_METHODS = ("least-squares", "yule-walker", "regularized")
BASELINES = ("open-loop", "instrument")
METHODS = (*AR_METHODS, *BASELINES)
LENGTHS = (600, 1200, 2400, 6000, 12000, 24000)
# Targets of the regularized method (dB, deg; None: no phase target)
TARGETS = {
    1200: dict(zip(CHANNELS, ((0.8, 6.0), (2.5, 30.0), (4.0, 35.0), (8.0, None)), strict=True)),
    12000: dict(zip(CHANNELS, ((0.3, 2.0), (1.5, None), (2.5, None), (2.5, None)), strict=True)),
}
RATIO_TARGET = 0.6
COVERAGE_TARGET = (0.85, 0.95)


def spec_text(path: Path, seeds: int, lengths: list[int]) -> str:
    """The spec at ``path`` with its ``[grid]`` seeds and record lengths replaced."""
    text = path.read_text(encoding="utf-8")
    for key, value in (("seed", f"{{ start = 0, stop = {seeds} }}"),
                       ("n_samples", "[" + ", ".join(str(n) for n in lengths) + "]")):
        text, count = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        if count != 1:
            raise RuntimeError(f"{path.name}: expected one '{key} = ...' line in [grid]")
    return text


def _row(frame: Any, method: str, channel: str, n: int) -> Any:
    try:
        return frame.xs((method, channel, n), level=("method", "channel", "n_samples")).iloc[0]
    except KeyError:
        return None


def summarize(ifr: Any, vfr: Any, lengths: list[int]) -> dict:
    """Medians, spreads, coverage and widths per length, method and channel."""
    err, bands = error_summary(ifr), band_summary(ifr)
    v_ifr, v_vfr = verdict_summary(ifr), verdict_summary(vfr)
    out: dict = {}
    for n in lengths:
        out[n] = {}
        for m in METHODS:
            entry: dict[str, Any] = {}
            for ch in CHANNELS:
                e, b = _row(err, m, ch, n), _row(bands, m, ch, n)
                entry[ch] = {
                    "median_db": math.nan if e is None else float(e["db_median"]),
                    "median_deg": math.nan if e is None else float(e["deg_median"]),
                    "db_p10": math.nan if e is None else float(e["db_p10"]),
                    "db_p90": math.nan if e is None else float(e["db_p90"]),
                    "n_seeds": 0 if e is None else int(e["n_seeds"]),
                    "coverage_magnitude": math.nan if b is None else float(b["coverage_magnitude"]),
                    "coverage_phase": math.nan if b is None else float(b["coverage_phase"]),
                    "width_db": math.nan if b is None else float(b["width_db_median"]),
                    "width_deg": math.nan if b is None else float(b["width_deg_median"]),
                }
            if m in AR_METHODS:
                a = v_ifr.xs((m, n), level=("method", "n_samples")).iloc[0]
                z = v_vfr.xs((m, n), level=("method", "n_samples")).iloc[0]
                entry["_model"] = {
                    "ifr_applicable": float(a["applicable_share"]),
                    "vfr_not_applicable": 1.0 - float(z["applicable_share"]),
                    "ifr_max_eps": float(a["eps_median"]),
                    "vfr_max_eps": float(z["eps_median"]),
                    "order_median": float(a["order_median"]),
                    "order_at_limit_share": float(a["order_at_limit_share"]),
                }
            out[n][m] = entry
    return out


def _cell(e: dict) -> str:
    return (f"{e['median_db']:5.2f}/{e['median_deg']:5.1f} "
            f"[{e['db_p10']:4.2f}-{e['db_p90']:4.2f}]")


def print_tables(summary: dict, lengths: list[int]) -> None:
    """The error, band and structure tables."""
    print("\nmedian over seeds of each record's median error over 0.5-5 rad/s: dB / deg "
          "[10th-90th percentile of dB over seeds]")
    for ch in CHANNELS:
        print(f"\n  {ch}")
        print(f"  {'N':>6}  " + "".join(f"{m:>26}" for m in METHODS))
        for n in lengths:
            print(f"  {n:>6}  " + "".join(f"{_cell(summary[n][m][ch]):>26}" for m in METHODS))
    print("\n90 % bands: coverage of the truth magnitude/phase (mean over seeds), median "
          "width dB/deg")
    for ch in CHANNELS:
        print(f"\n  {ch}")
        print(f"  {'N':>6}  " + "".join(f"{m:>30}" for m in AR_METHODS))
        for n in lengths:
            cells = []
            for m in AR_METHODS:
                e = summary[n][m][ch]
                if math.isnan(e["coverage_magnitude"]):
                    cells.append(f"{'-':>30}")
                else:
                    cells.append(f"{100 * e['coverage_magnitude']:5.0f}%/"
                                 f"{100 * e['coverage_phase']:3.0f}%  "
                                 f"{e['width_db']:5.1f} dB/{e['width_deg']:5.1f}deg".rjust(30))
            print(f"  {n:>6}  " + "".join(cells))
    print("\nstructure check (share of runs right: IFR applicable | VFR feedforward not "
          "applicable; median max |eps| IFR / VFR), median AR order (regularized: the "
          "longest lag), share of fits at the order search limit")
    for n in lengths:
        parts = []
        for m in AR_METHODS:
            d = summary[n][m]["_model"]
            parts.append(
                f"{m}: {100 * d['ifr_applicable']:.0f}% | {100 * d['vfr_not_applicable']:.0f}% "
                f"({d['ifr_max_eps']:.2f}/{d['vfr_max_eps']:.2f}), order "
                f"{d['order_median']:.0f}, at limit {100 * d['order_at_limit_share']:.0f}%")
        print(f"  N={n:>5}: " + ";  ".join(parts))


def check_targets(summary: dict, lengths: list[int]) -> dict:
    """The regularized method's targets and the default-method criterion."""
    verdict: dict = {"targets": {}, "ratio": {}, "coverage": {}, "structure": {}}
    print("\nregularized-method targets (median over seeds):")
    for n, targets in TARGETS.items():
        if n not in lengths:
            continue
        for ch, (db_max, deg_max) in targets.items():
            e = summary[n]["regularized"][ch]
            ok = e["median_db"] <= db_max and (deg_max is None or e["median_deg"] <= deg_max)
            verdict["targets"][f"{n}:{ch}"] = ok
            goal = f"<= {db_max} dB" + ("" if deg_max is None else f", <= {deg_max} deg")
            print(f"  N={n:>5} {ch:<14} {e['median_db']:5.2f} dB / {e['median_deg']:5.1f} deg"
                  f"  ({goal}): {'met' if ok else 'NOT met'}")
    print(f"\nregularized / least-squares median gain error (target <= {RATIO_TARGET}; "
          "< 1 beats least squares):")
    for n in lengths:
        ratios = {ch: summary[n]["regularized"][ch]["median_db"]
                  / summary[n]["least-squares"][ch]["median_db"] for ch in CHANNELS}
        verdict["ratio"][n] = ratios
        print(f"  N={n:>5}: " + "  ".join(f"{ch} {r:.2f}" for ch, r in ratios.items()))
    lo, hi = COVERAGE_TARGET
    print(f"\nregularized 90 % band coverage within {100 * lo:.0f}-{100 * hi:.0f} % "
          "(magnitude and phase):")
    for n in lengths:
        cov = {ch: (summary[n]["regularized"][ch]["coverage_magnitude"],
                    summary[n]["regularized"][ch]["coverage_phase"]) for ch in CHANNELS}
        verdict["coverage"][n] = cov
        print(f"  N={n:>5}: " + "  ".join(
            f"{ch} not computed" if math.isnan(a) else
            f"{ch} {100 * a:.0f}/{100 * b:.0f}{'' if lo <= a <= hi and lo <= b <= hi else '!'}"
            for ch, (a, b) in cov.items()))
    for m in AR_METHODS:
        verdict["structure"][m] = all(
            summary[n][m]["_model"]["ifr_applicable"] == 1.0
            and summary[n][m]["_model"]["vfr_not_applicable"] == 1.0 for n in lengths)
    beats = all(r < 1.0 for rs in verdict["ratio"].values() for r in rs.values())
    calibrated = all(lo <= a <= hi and lo <= b <= hi
                     for cs in verdict["coverage"].values() for a, b in cs.values()
                     if not math.isnan(a))  # NaN: no bands at that length
    verdict["default_criterion"] = {
        "beats_least_squares_everywhere": beats,
        "structure_check_right": verdict["structure"]["regularized"],
        "bands_calibrated": calibrated,
    }
    print("\ndefault-method criterion: regularized beats least squares on every channel and "
          f"length: {beats}; structure check right on every run: "
          f"{verdict['structure']['regularized']}; bands calibrated: {calibrated}")
    print("  -> " + ("make regularized the default" if beats and calibrated
                     and verdict["structure"]["regularized"] else "keep least squares"))
    return verdict


_MD_NAMES = {"least-squares": "least squares", "yule-walker": "Yule-Walker",
             "regularized": "regularized", "open-loop": "open-loop spectral",
             "instrument": "instrument (gusts)"}
_MD_CHANNELS = {c: c.replace("delta_w", "δw").replace("delta_p", "δp").replace("phi", "φ")
                .replace("psi", "ψ").replace("beta", "β") for c in CHANNELS}


def markdown_tables(summary: dict, lengths: list[int]) -> str:
    """The README's Validation tables: errors per method and bands per AR method."""
    head = "| N | method | " + " | ".join(f"{_MD_CHANNELS[c]} dB / deg" for c in CHANNELS) + " |"
    lines = [head, "|" + "---|" * (len(CHANNELS) + 2)]
    for n in lengths:
        for k, m in enumerate(METHODS):
            cells = [f"{e['median_db']:.2f} / {e['median_deg']:.1f} "
                     f"({e['db_p10']:.2f}–{e['db_p90']:.2f})"
                     for e in (summary[n][m][c] for c in CHANNELS)]
            lines.append(f"| {n if k == 0 else ''} | {_MD_NAMES[m]} | " + " | ".join(cells) + " |")
    lines += ["", "| N | method | " + " | ".join(_MD_CHANNELS[c] for c in CHANNELS)
              + " | structure check right (IFR / VFR) |", "|" + "---|" * (len(CHANNELS) + 3)]
    for n in lengths:
        for k, m in enumerate(AR_METHODS):
            cells = []
            for c in CHANNELS:
                e = summary[n][m][c]
                cov_m, cov_p = 100 * e["coverage_magnitude"], 100 * e["coverage_phase"]
                cells.append("—" if math.isnan(cov_m) else
                             f"{cov_m:.0f}/{cov_p:.0f} %, {e['width_db']:.1f} dB / "
                             f"{e['width_deg']:.0f}°")
            d = summary[n][m]["_model"]
            ok_ifr, ok_vfr = 100 * d["ifr_applicable"], 100 * d["vfr_not_applicable"]
            cells.append(f"{ok_ifr:.0f} % / {ok_vfr:.0f} %")
            lines.append(f"| {n if k == 0 else ''} | {_MD_NAMES[m]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    """Run the benchmark (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="3 seeds, 3 lengths")
    parser.add_argument("--seeds", type=int, default=20, help="seeds 0 .. SEEDS-1")
    parser.add_argument("--lengths", type=str, default=None,
                        help="comma-separated record lengths (default 600..24000)")
    parser.add_argument("--out", type=Path, default=Path("runs/accuracy"),
                        help="campaign directories OUT/ifr and OUT/vfr (default runs/accuracy)")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default: the engine's, one per core)")
    parser.add_argument("--force", action="store_true",
                        help="replace results of other settings in --out")
    parser.add_argument("--json", type=Path, default=None, help="write every number here")
    args = parser.parse_args()
    n_seeds = 3 if args.quick else args.seeds
    lengths = [600, 1200, 6000] if args.quick else list(LENGTHS)
    if args.lengths:
        lengths = [int(v) for v in args.lengths.split(",")]
    t0 = time.perf_counter()
    print(f"identification accuracy: configuration II (IFR pilot) and I (VFR feedforward "
          f"pilot), {n_seeds} seeds, lengths {lengths}, band 0.5-5 rad/s, campaigns in "
          f"{args.out}/ifr and {args.out}/vfr")
    frames = {}
    for name, path in (("ifr", IFR_SPEC), ("vfr", VFR_SPEC)):
        spec = parse_spec(spec_text(path, n_seeds, lengths), path)
        run = run_campaign(spec, args.out / name, workers=args.workers, force=args.force,
                           log=print)
        print(f"  {name}: {run.cells_run} cells run, {run.cells_skipped} resumed, "
              f"{run.failed_cells} failed, {run.wall_s:.0f} s on {run.workers} workers")
        frames[name] = load_campaign(args.out / name)
    summary = summarize(frames["ifr"], frames["vfr"], lengths)
    print_tables(summary, lengths)
    verdict = check_targets(summary, lengths)
    print("\nREADME tables (Markdown):\n")
    print(markdown_tables(summary, lengths))
    page = write_report(args.out / "ifr")
    print(f"\ncampaign report: {page}\ntotal {time.perf_counter() - t0:.0f} s")
    if args.json is not None:
        payload = {"lengths": lengths, "seeds": list(range(n_seeds)), "band_rad_s": [0.5, 5.0],
                   "summary": summary, "verdict": verdict}
        write_text(args.json, dumps(payload))


if __name__ == "__main__":
    main()
