"""Speed of the AR identifier against statsmodels, in a plain process and a tuned one.

On a 5-channel, 1200-sample record (the paper's data window) the full pipeline is timed
for every method in ``pilotid.identification.METHODS``: orders 0..30 by AIC, the fit,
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

Each timing, statsmodels' included, is the best of several repeats (as many calls per
repeat as fill 0.2 s, and repeats and throughput records cut to a time budget for slow
methods; statsmodels once had fewer repeats than pilotid, which a busy machine turned into a
larger ratio); other processes on
the machine inflate all of them alike, which is why the ratios, not the times, are the
result.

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


BUDGET_S = 20.0
"""Time budget of one method's timing and of its throughput run (slow methods get fewer
repeats and records, so every method in METHODS is timed within minutes)."""


def best_time(func: Callable[[], object], repeats: int, number: int | None = None) -> float:
    """Best mean time of ``number`` calls over ``repeats`` repeats, seconds.

    ``number=None`` takes as many calls as fill 0.2 s; repeats are cut to the budget.
    """
    start = time.perf_counter()
    func()
    once = time.perf_counter() - start
    if number is None:
        number = max(1, int(0.2 / max(once, 1e-9)))
    repeats = max(1, min(repeats, int(BUDGET_S / max(number * once, 1e-9))))
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            func()
        best = min(best, (time.perf_counter() - start) / number)
    return best


def measure(records: int, repeats: int) -> dict[str, object]:
    """Every timing of one setting (run in the child process)."""
    from pilotid.identification import METHODS, Record, identify
    from pilotid.identification.examples import lateral_closed_loop
    from pilotid.identification.process import simulate_batch

    warnings.simplefilter("ignore")
    process = lateral_closed_loop()
    batch = simulate_batch(process, N_SAMPLES, records, np.random.default_rng(0))
    recs = [
        Record(data=x, channels=process.channels, dt=process.dt, pilot=process.pilot,
               aircraft=process.aircraft)
        for x in batch
    ]

    def pipeline(record: Record, method: str) -> int:
        res = identify(record, method=method, criterion="aic", max_order=MAX_ORDER,
                       omega_rad_s=OMEGA)
        res.spectra()
        res.relative_power_contribution()
        res.pilot_frf()
        res.aircraft_frf()
        return res.order

    out: dict[str, object] = {"methods": {}, "throughput": {}, "errors": {}}
    try:
        from statsmodels.tsa.api import VAR
    except ModuleNotFoundError:
        out["statsmodels_s"] = None
    else:
        centred = recs[0].data - recs[0].data.mean(axis=0)

        def baseline() -> object:
            model = VAR(centred)
            return model.fit(model.select_order(MAX_ORDER, trend="n").aic, trend="n")

        out["statsmodels_s"] = best_time(baseline, repeats)   # the methods' own rule
    for method in METHODS:
        try:
            out["methods"][method] = best_time(lambda m=method: pipeline(recs[0], m), repeats)
            start = time.perf_counter()
            orders = []
            for r in recs:  # every record, or as many as the budget allows
                orders.append(pipeline(r, method))
                if time.perf_counter() - start > BUDGET_S:
                    break
            out["throughput"][method] = [time.perf_counter() - start, len(orders),
                                         min(orders), max(orders)]
        except Exception as exc:  # a method that cannot run this record is reported, not fatal
            out["errors"][method] = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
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
    parser.add_argument("--repeats", type=int, default=7, help="repeats of each timing")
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
