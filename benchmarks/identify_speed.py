"""Speed of the AR identifier against statsmodels, in a plain process and a tuned one.

On 5-channel, 1200-sample records (the paper's data window; the mean over
:data:`TIMED_RECORDS` fixed records) the full pipeline is timed for every method in
``pilotid.identification.METHODS``: orders 0..30 by AIC, the fit,
spectra, relative power contributions and both sets of describing functions on 256
frequencies, no bands.  The baseline is statsmodels' ``VAR.select_order(30)`` plus
``VAR.fit`` of the selected order (which computes no frequency-domain quantity at all),
measured in the same process.  Then 1000 such records are identified one by one.

Each measurement runs in a child process, twice:

- **plain**: the environment without ``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS`` and
  ``MKL_NUM_THREADS``, i.e. what ``python -c`` or a notebook gets: BLAS starts one
  thread per core, and pilotid limits itself to one thread around its small dense work
  (:mod:`pilotid.identification.threads`), statsmodels does not;
- **tuned**: those variables set to 1 for both sides (``make test``'s setting).

Each timing is the best over rounds that time statsmodels and every method in turn (as
many calls per round as fill 0.2 s; rounds and throughput records cut to a time budget),
so a busy moment of the machine slows the baseline and the methods of its round alike: on
this 2-core machine, whose load from elsewhere comes and goes, timing them one after the
other gave regularized-to-statsmodels ratios from 1.4x to 7.9x in eight runs of one hour.
The ratios, not the times, are the result.

Run: ``python benchmarks/identify_speed.py [--records 1000] [--repeats 7]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import warnings
from collections.abc import Callable

import numpy as np

N_SAMPLES, MAX_ORDER, N_FREQ = 1200, 30, 256
OMEGA = np.geomspace(0.06, np.pi / 0.052, N_FREQ)
TARGET, GOAL = 20.0, 50.0
METHOD_TARGETS = {"regularized": (4.0, 10.0)}
"""Per-method (target, goal) where they differ from the least-squares ones: the regularized
fit is asked to be at least 4x faster than statsmodels, 10x as its target."""
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
TIMED_RECORDS, TIMED_SEED = 5, 1
"""The timings run over these records, simulated apart from the throughput's (so that
``--records`` does not change them), and report the mean per record: one record's time
depends on its optimizer path (the regularized fit took 41-44 ms on one record, 45-48 ms
on another)."""


BUDGET_S = 20.0
"""Time budget of one method's timing and of its throughput run (slow methods get fewer
repeats and records, so every method in METHODS is timed within minutes)."""


def interleaved_best(funcs: dict[str, Callable[[], object]], repeats: int
                     ) -> dict[str, float]:
    """Best mean time of each function, seconds, over ``repeats`` rounds that time them in
    turn (a busy moment of the machine slows every function of its round alike).

    Each function gets as many calls per round as fill 0.2 s; rounds stop once they have
    used :data:`BUDGET_S` per function.
    """
    numbers = {}
    for name, func in funcs.items():
        start = time.perf_counter()
        func()
        numbers[name] = max(1, int(0.2 / max(time.perf_counter() - start, 1e-9)))
    best = dict.fromkeys(funcs, float("inf"))
    begun = time.perf_counter()
    for _ in range(repeats):
        for name, func in funcs.items():
            start = time.perf_counter()
            for _ in range(numbers[name]):
                func()
            best[name] = min(best[name], (time.perf_counter() - start) / numbers[name])
        if time.perf_counter() - begun > BUDGET_S * len(funcs):
            break
    return best


def measure(records: int, repeats: int) -> dict[str, object]:
    """Every timing of one setting (run in the child process)."""
    from pilotid.identification import METHODS, Record, identify
    from pilotid.identification.examples import lateral_closed_loop
    from pilotid.identification.process import simulate_batch

    warnings.simplefilter("ignore")
    process = lateral_closed_loop()

    def as_records(batch: np.ndarray) -> list[Record]:
        return [Record(data=x, channels=process.channels, dt=process.dt,
                       pilot=process.pilot, aircraft=process.aircraft) for x in batch]

    recs = as_records(simulate_batch(process, N_SAMPLES, records, np.random.default_rng(0)))
    timed = as_records(simulate_batch(process, N_SAMPLES, TIMED_RECORDS,
                                      np.random.default_rng(TIMED_SEED)))

    def pipeline(record: Record, method: str) -> int:
        res = identify(record, method=method, criterion="aic", max_order=MAX_ORDER,
                       omega_rad_s=OMEGA)
        res.spectra()
        res.relative_power_contribution()
        res.pilot_frf()
        res.aircraft_frf()
        return res.order

    out: dict[str, object] = {"methods": {}, "throughput": {}, "errors": {}}
    funcs: dict[str, Callable[[], object]] = {}
    try:
        from statsmodels.tsa.api import VAR
    except ModuleNotFoundError:
        out["statsmodels_s"] = None
    else:
        centred = [r.data - r.data.mean(axis=0) for r in timed]

        def baseline() -> object:
            for x in centred:
                model = VAR(x)
                model.fit(model.select_order(MAX_ORDER, trend="n").aic, trend="n")
            return None

        funcs["statsmodels"] = baseline
    for method in METHODS:
        try:
            pipeline(timed[0], method)
        except Exception as exc:  # a method that cannot run this record is reported, not fatal
            out["errors"][method] = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
        else:
            funcs[method] = lambda m=method: [pipeline(r, m) for r in timed]
    best = {name: t / TIMED_RECORDS for name, t in interleaved_best(funcs, repeats).items()}
    if "statsmodels" in best:
        out["statsmodels_s"] = best.pop("statsmodels")
    out["methods"] = best
    for method in best:
        start = time.perf_counter()
        orders = []
        for r in recs:  # every record, or as many as the budget allows
            orders.append(pipeline(r, method))
            if time.perf_counter() - start > BUDGET_S:
                break
        out["throughput"][method] = [time.perf_counter() - start, len(orders),
                                     min(orders), max(orders)]
    return out


def child_env(tuned: bool) -> dict[str, str]:
    """The environment of a plain (no thread variables) or tuned (one thread) child."""
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    if tuned:
        env.update(dict.fromkeys(THREAD_VARIABLES, "1"))
    return env


def run_child(tuned: bool, records: int, repeats: int) -> dict[str, object]:
    """Run :func:`measure` in a fresh process and return its results."""
    cmd = [sys.executable, __file__, "--child", "--records", str(records), "--repeats",
           str(repeats)]
    done = subprocess.run(cmd, env=child_env(tuned), capture_output=True, text=True,
                          check=True, timeout=3600)
    return json.loads(done.stdout.strip().splitlines()[-1])


def report(name: str, result: dict[str, object], records: int) -> list[tuple[str, str, float]]:
    """Print one setting's table; return (setting, method, ratio) rows."""
    t_sm = result["statsmodels_s"]
    print(f"{name}:")
    rows = []
    for method, t in result["methods"].items():  # type: ignore[union-attr]
        ratio = t_sm / t if t_sm else float("nan")
        note = " (default)" if method == "least-squares" else ""
        print(f"  pilotid {method + note:<28} {1e3 * t:8.2f} ms   {ratio:6.1f}x faster")
        rows.append((name, method, ratio))
    for method, error in result["errors"].items():  # type: ignore[union-attr]
        print(f"  pilotid {method:<28} failed: {error}")
    if t_sm:
        print(f"  statsmodels select_order(30) + fit     {1e3 * t_sm:8.2f} ms")
    for method, (total, done, lo, hi) in result["throughput"].items():  # type: ignore[union-attr]
        cut = "" if done == records else f" of {records} (time budget {BUDGET_S:.0f} s)"
        print(f"  {done}{cut} records, {method}: {total:.2f} s ({1e3 * total / done:.2f} ms "
              f"per record; orders {lo}-{hi})")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=1000, help="records for the throughput")
    parser.add_argument("--repeats", type=int, default=15, help="rounds of the timings")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.records, args.repeats)))
        return
    print(
        f"identify_speed: 5 channels x {N_SAMPLES} samples, orders 0..{MAX_ORDER} by AIC, "
        f"{N_FREQ} frequencies, no bands; {os.cpu_count()} CPUs"
    )
    rows = []
    results = {}
    for name, tuned in (("plain process (default BLAS threads)", False),
                        ("tuned (OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1)", True)):
        results[tuned] = run_child(tuned, args.records, args.repeats)
        rows += report(name, results[tuned], args.records)
    # The stricter reading: pilotid in a plain process against statsmodels at its best.
    best_sm = results[True]["statsmodels_s"]
    if best_sm:
        for method, t in results[False]["methods"].items():  # type: ignore[union-attr]
            rows.append(("plain pilotid vs tuned statsmodels", method, best_sm / t))
    for name, method, ratio in rows:
        target, goal = METHOD_TARGETS.get(method, (TARGET, GOAL))
        verdict = (
            "goal met" if ratio >= goal
            else "target met, goal not" if ratio >= target
            else "target NOT met"
        )
        print(f"  {name.split(' (')[0]}, {method}: {ratio:.1f}x (target >= {target:.0f}x, "
              f"goal >= {goal:.0f}x): {verdict}")


if __name__ == "__main__":
    main()
