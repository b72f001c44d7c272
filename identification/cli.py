"""``pilotid identify``: the AR identification of one or more records from the command line.

The JSON it writes (``--json OUT``) is exactly
:meth:`~pilotid.identification.results.ARResults.to_dict`; without ``--json`` it prints
a readable summary.  Bad input raises a :class:`~pilotid.core.errors.PilotidError`, which
``pilotid.cli.main`` prints as one line with exit status 2.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import Any

from pilotid.core import jsonio

__all__ = ["add_commands", "forcing_argument", "read_records", "run_identify", "warn_lines"]

_EPILOG = """\
examples:
  pilotid identify rec.csv --dt 0.052 --pilot delta_w,delta_p --aircraft phi,psi,beta
  pilotid identify run1.csv run2.csv --criterion mfpe --json results.json --plot figures
  pilotid identify rec.parquet --omega log:0.1:30:200 --bands 0.9 --seed 1 --json -
  pilotid identify trk.csv --pilot u --aircraft e --forcing ft,fd   # a forced record

RECORD is a CSV, Parquet or MATLAB .mat table with an optional time column and an
optional JSON sidecar of the same stem ("format": "pilotid.record": dt, roles, units,
ground truth); options override the sidecar.  CSV as loggers write it: comma, semicolon,
tab or whitespace delimited, '#' comments, BOM, UTF-8/UTF-16/Windows-1252.  Rounded or
jittered time stamps are accepted (within half a step of a uniform grid); --dt wins over
a time column that agrees with it.  Several records are pooled into one model without
lagged pairs across records; records of different configurations or pilots, or part of
a run set, are refused unless --allow-mixed.  Outputs never overwrite an input.

Forcing channels (the sidecar's forcing role, or --forcing) are known inputs of the
aircraft rows (lags 0..order; the pilot rows keep the compensatory structure: the
aircraft channels must be what the pilot sees, e.g. the error e of a tracking task).  If
an aircraft channel has no innovation of its own (a deterministic forcing-driven error),
only the pilot rows are fitted (describing functions, remnant spectrum) and the
structure check is not computed.
"""


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``pilotid identify``."""
    p = subparsers.add_parser(
        "identify",
        help="identify pilot describing functions from records (multivariate AR method)",
        description=(
            "Fit a multivariate autoregressive model to pilot outputs and aircraft outputs\n"
            "(Akaike's method, TIMSAC conventions) and report the order, the normalized\n"
            "noise covariance with the structure check, rms values, spectra, relative power\n"
            "contributions, the pilot's describing functions and the aircraft's G_c, on a\n"
            "grid of omega in rad/s."
        ),
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "records", nargs="+", metavar="RECORD", help="record file(s): .csv, .parquet or .mat"
    )
    p.add_argument(
        "--dt",
        type=float,
        default=None,
        metavar="S",
        help="sampling interval in s (default: sidecar, else the time column)",
    )
    p.add_argument(
        "--pilot",
        default=None,
        metavar="LIST",
        help="pilot output channels, comma-separated (e.g. delta_w,delta_p)",
    )
    p.add_argument(
        "--aircraft",
        default=None,
        metavar="LIST",
        help="aircraft output channels, comma-separated (e.g. phi,psi,beta)",
    )
    p.add_argument(
        "--method",
        default="least-squares",
        metavar="least-squares|yule-walker|regularized|fourier",
        help="fitting method (default: least-squares); regularized: every row a "
        "kernel-regularized ARX regression on 30 lags tuned by empirical Bayes (TC/DC/DI/SS "
        "kernels, delay and kernel averaged by ABIC), with posterior bands; fourier: the "
        "Fourier-coefficient method at the forcing frequencies of a forced record (--bands "
        "LEVEL sets the level of its bands over periods, default 0.9)",
    )
    p.add_argument(
        "--forcing",
        default=None,
        metavar="LIST",
        help="forcing channels, comma-separated (e.g. ft,fd or psi_c; default: the "
        "sidecar's forcing role; 'none': no forcing inputs): known inputs of the aircraft "
        "rows of the AR model (lags 0..order), or the forcing of --method fourier",
    )
    p.add_argument(
        "--criterion",
        default="aic",
        metavar="aic|mfpe",
        help="order-selection criterion (default: aic)",
    )
    p.add_argument(
        "--max-order",
        type=int,
        default=None,
        metavar="K",
        help="largest order searched (default: 20, or --order)",
    )
    p.add_argument(
        "--order",
        type=int,
        default=None,
        metavar="K",
        help="use this order instead of selecting one",
    )
    p.add_argument(
        "--omega",
        default=None,
        metavar="SPEC",
        help="frequency grid in rad/s: log:START:STOP:N, lin:START:STOP:N or a file "
        "of values (default: 256 log-spaced points over 3 decades below Nyquist)",
    )
    p.add_argument(
        "--json",
        default=None,
        metavar="OUT",
        help="write the results as JSON to OUT, or to standard output with '-'",
    )
    p.add_argument(
        "--plot",
        default=None,
        metavar="DIR",
        help="write PNG figures (Bode plots, spectra, contributions, noise "
        "covariance, criteria) into DIR",
    )
    p.add_argument(
        "--bands",
        type=float,
        default=None,
        metavar="LEVEL",
        help="add parametric-bootstrap confidence bands at LEVEL (e.g. 0.9)",
    )
    p.add_argument(
        "--n-bootstrap",
        type=int,
        default=200,
        metavar="N",
        help="bootstrap replicates for --bands (default: 200)",
    )
    p.add_argument(
        "--seed", type=int, default=0, metavar="S", help="seed of the bootstrap (default: 0)"
    )
    p.add_argument(
        "--time-column",
        default=None,
        metavar="NAME",
        help="the time column (default: recognized by its header: time_s, time, t, "
        "Time [s], time_ms, timestamp, ...; 'none' ignores time columns)",
    )
    p.add_argument(
        "--time-unit",
        default=None,
        choices=("s", "ms", "us", "ns"),
        help="unit of a numeric time column (default: from its header, else s)",
    )
    p.add_argument(
        "--mat-struct",
        default=None,
        metavar="NAME",
        help="for .mat records: the struct whose fields are the channels "
        "(default: variables, and struct fields as STRUCT.FIELD)",
    )
    p.add_argument(
        "--no-sidecar",
        action="store_true",
        help="read the tables alone, ignoring their JSON sidecars",
    )
    p.add_argument(
        "--allow-mixed",
        action="store_true",
        help="pool records even if their configuration or pilot differ, or a run set is "
        "incomplete (refused otherwise)",
    )
    p.add_argument(
        "--rms-all",
        action="store_true",
        help="also report the rms of every channel, not only the model's (JSON: rms_all)",
    )
    p.add_argument(
        "--structure-threshold",
        type=float,
        default=0.2,
        metavar="X",
        help="largest pilot-aircraft noise correlation accepted (default: 0.2)",
    )
    add_regularized_arguments(p)
    p.set_defaults(handler=run_identify)


def add_regularized_arguments(p: argparse.ArgumentParser) -> None:
    """``--kernel``, ``--lag-window``, ``--delay``, ``--scale-spread`` (``--method
    regularized`` only)."""
    g = p.add_argument_group("regularized method (--method regularized)")
    g.add_argument("--kernel", default=None, metavar="tc-dc|tc|dc|di|ss|auto",
                   help="kernel design of every row (default: tc-dc, TC on the other "
                   "channels' lags and DC on the row's own; auto: per row, lowest ABIC)")
    g.add_argument("--lag-window", type=int, default=None, metavar="L",
                   help="lags of every row (default: 30)")
    g.add_argument("--delay", default=None, metavar="auto|none|K",
                   help="first lag, samples, of the aircraft channels in the pilot rows "
                   "(default: auto, chosen by the evidence and averaged; give K when the "
                   "pilot's effective delay is known, e.g. from pilotid fit-pilot: one "
                   "sample early costs less than one late)")
    g.add_argument("--scale-spread", default=None, metavar="S|none",
                   help="sd of the hyperprior on a row's log scales (default: 1; none: "
                   "pure type-II maximum likelihood)")


def regularized_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The regularized method's settings given on the command line.

    Raises
    ------
    SettingError
        For a setting given with another method, or a value that is not one.
    """
    from pilotid.identification.errors import SettingError

    given = {name: getattr(args, name, None)
             for name in ("kernel", "lag_window", "delay", "scale_spread")}
    given = {name: value for name, value in given.items() if value is not None}
    if given and args.method != "regularized":
        flags = ", ".join("--" + name.replace("_", "-") for name in given)
        raise SettingError(f"{flags} applies to --method regularized only (got --method "
                           f"{args.method})")
    delay = given.get("delay")
    if isinstance(delay, str) and delay.strip().lstrip("+-").isdigit():
        given["delay"] = int(delay)
    spread = given.get("scale_spread")
    if isinstance(spread, str):
        if spread.strip().lower() == "none":
            given["scale_spread"] = None
        else:
            try:
                given["scale_spread"] = float(spread)
            except ValueError:
                raise SettingError(f"--scale-spread must be a positive number or 'none'; "
                                   f"got {spread!r}") from None
    return given


def warn_lines(prog: str, caught: list[warnings.WarningMessage], extra: tuple[str, ...] = ()
               ) -> None:
    """Print each distinct pilotid warning (and ``extra`` note) once, one line each.

    Warnings of other libraries (numpy's overflow notes inside a valid computation) are
    not the user's business and are dropped, as before.
    """
    from pilotid.identification.errors import IdentificationWarning

    ours = [str(w.message) for w in caught if issubclass(w.category, IdentificationWarning)]
    seen: dict[str, None] = {}
    for note in [*ours, *extra]:
        seen.setdefault(" ".join(note.split()), None)
    for note in seen:
        print(f"{prog}: warning: {note}", file=sys.stderr)


def forcing_argument(args: argparse.Namespace) -> str | tuple[str, ...] | None:
    """``--forcing``: ``None`` (the records' forcing role), ``"none"`` or channel names."""
    from pilotid.identification.records import as_names

    value = getattr(args, "forcing", None)
    if value is None:
        return None
    if value.strip().lower() == "none":
        return "none"
    return as_names(value, "forcing channel")


def read_records(args: argparse.Namespace) -> list[Any]:
    """Read the records of a command line, refusing a mixed pool unless ``--allow-mixed``."""
    from pilotid.identification.record_files import read_record
    from pilotid.identification.run_sets import MixedRecordsError, pool_problems

    records = [
        read_record(
            path, dt=getattr(args, "dt", None), pilot=getattr(args, "pilot", None),
            aircraft=getattr(args, "aircraft", None),
            time_column=getattr(args, "time_column", None),
            time_unit=getattr(args, "time_unit", None),
            mat_struct=getattr(args, "mat_struct", None),
            sidecar=not getattr(args, "no_sidecar", False),
        )
        for path in args.records
    ]
    problems = pool_problems(records)
    if problems and not args.allow_mixed:
        raise MixedRecordsError(f"{problems[0]}; pass --allow-mixed to pool them anyway")
    return records


def run_identify(args: argparse.Namespace) -> int:
    """Handler of ``pilotid identify``; returns the exit status."""
    from pathlib import Path

    regularized = regularized_settings(args)     # refused before any branch, not ignored
    if args.method == "fourier":
        from pilotid.identification.fourier_cli import run_fourier

        return run_fourier(args)

    from pilotid.core.atomic import emit_text
    from pilotid.identification.estimator import ARIdentifier
    from pilotid.identification.overwrite import input_files, refuse_overwriting_inputs
    from pilotid.identification.plots import FIGURES

    outputs: list[tuple[Any, str]] = []
    if args.json is not None:
        outputs.append((args.json, "--json"))
    if args.plot is not None:
        outputs.append((args.plot, "--plot"))
        outputs.extend((Path(args.plot) / f"{name}.png", "--plot") for name in FIGURES)
    refuse_overwriting_inputs(outputs, input_files(args.records))
    identifier = ARIdentifier(
        method=args.method,
        criterion=args.criterion,
        max_order=args.max_order,
        order=args.order,
        omega_rad_s=args.omega,
        bands=args.bands,
        n_bootstrap=args.n_bootstrap,
        seed=args.seed,
        structure_threshold=args.structure_threshold,
        **regularized,
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        records = read_records(args)
        results = identifier.fit(records, forcing=forcing_argument(args))
        payload = None
        if args.json is not None:
            payload = results.to_dict()
            if args.rms_all:
                payload["rms_all"] = results.rms_all()
    warn_lines("pilotid identify", caught, results.warnings)
    to_stdout = args.json == "-"
    if payload is not None:
        emit_text(jsonio.dumps(payload), args.json)
    if not to_stdout:
        print(results.summary(include_warnings=False))
        if args.rms_all:
            units = {**results.records[0].units}
            cells = ", ".join(f"{c} {v:.4g}{' ' + units[c] if c in units else ''}"
                              for c, v in results.rms_all().items())
            print(f"rms of every channel: {cells}")
        if args.json is not None:
            print(f"wrote {args.json}")
    if args.plot is not None:
        from pilotid.identification.plots import save_figures

        paths = save_figures(results, args.plot)
        print(
            f"wrote {len(paths)} figures to {args.plot}",
            file=sys.stderr if to_stdout else sys.stdout,
        )
    return 0
