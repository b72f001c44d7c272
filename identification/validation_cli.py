"""``pilotid validate``: identified versus true pilot describing functions, side by side."""

from __future__ import annotations

import argparse
import dataclasses
import warnings

from pilotid.core import jsonio

__all__ = ["add_commands"]

_EPILOG = """\
examples:
  pilotid simulate --config II --out rec.csv && pilotid validate rec.csv
  pilotid validate long-*.csv --band 0.5:5 --json errors.json
  pilotid validate tracking.csv --methods fourier --band 0:8
  pilotid validate tracking.csv --methods ar,fourier --forcing ft,fd --band 0:8
  pilotid simulate --config II --forcing heading --out f.csv && pilotid validate f.csv

The records must carry ground truth in their sidecar (as 'pilotid simulate' writes it);
records of different configurations or pilots, or part of a run set, are refused unless
--allow-mixed;
the instrument method also needs measured disturbances (channels with the instrument
role, the gusts of a simulated record).  Several records are pooled.
"""


def _band(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"band must be LOW:HIGH in rad/s (e.g. 0.5:5), got {text!r}"
        ) from None
    return lo, hi


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``pilotid validate``."""
    from pilotid.identification.cli import add_regularized_arguments

    p = subparsers.add_parser(
        "validate",
        help="compare identified pilot describing functions with the record's ground truth",
        description=(
            "Identify the record(s) with the AR method and compare its pilot describing\n"
            "functions, and those of two spectral baselines (open-loop S_pi,theta/S_theta,theta\n"
            "and the instrument method with the measured turbulence), with the ground truth:\n"
            "median |dB| and |deg| errors over a band, and the AR bands' coverage."
        ),
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("records", nargs="+", metavar="RECORD", help="record file(s) with truth")
    p.add_argument("--band", type=_band, default=(0.5, 5.0), metavar="LOW:HIGH",
                   help="frequency band of the errors, rad/s (default: 0.5:5)")
    p.add_argument("--method", default="least-squares",
                   metavar="least-squares|yule-walker|regularized",
                   help="AR fitting method (default: least-squares)")
    p.add_argument("--methods", default="ar,open-loop,instrument", metavar="LIST",
                   help="estimators to compare, among ar, open-loop, instrument, fourier "
                   "(the Fourier-coefficient method of forced records, at the forcing "
                   "frequencies in the band); default: ar,open-loop,instrument")
    p.add_argument("--forcing", default=None, metavar="LIST",
                   help="forcing channels, comma-separated (default: the sidecar's forcing "
                   "role; 'none': no forcing inputs): known inputs of the AR model's "
                   "aircraft rows, and the forcing of the fourier method")
    p.add_argument("--criterion", default="aic", metavar="aic|mfpe",
                   help="order-selection criterion (default: aic)")
    p.add_argument("--max-order", type=int, default=None, metavar="K",
                   help="largest order searched (default: the identifier's)")
    p.add_argument("--no-bands", action="store_true",
                   help="skip the bootstrap bands (no coverage column; faster)")
    p.add_argument("--n-bootstrap", type=int, default=200, metavar="N",
                   help="bootstrap replicates for the bands (default: 200)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="seed of the bootstrap (default: 0)")
    p.add_argument("--json", default=None, metavar="OUT",
                   help="also write the errors as JSON to OUT, or to standard output with '-'")
    p.add_argument("--allow-mixed", action="store_true",
                   help="pool records even if their configuration or pilot differ, or a run "
                   "set is incomplete (refused otherwise)")
    add_regularized_arguments(p)
    p.set_defaults(handler=_run_validate)


def _run_validate(args: argparse.Namespace) -> int:
    from pilotid.core.atomic import emit_text
    from pilotid.identification.cli import (
        forcing_argument,
        read_records,
        regularized_settings,
        warn_lines,
    )
    from pilotid.identification.overwrite import input_files, refuse_overwriting_inputs
    from pilotid.identification.records import as_names
    from pilotid.identification.validation import validate

    if args.json is not None:
        refuse_overwriting_inputs([(args.json, "--json")], input_files(args.records))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        records = read_records(args)
        forcing = forcing_argument(args)
        if forcing is not None:
            names = () if forcing == "none" else forcing
            records = [dataclasses.replace(
                r, forcing=names, instrument=tuple(n for n in r.instrument if n not in names))
                for r in records]
        result = validate(
            records, band=args.band, bands=not args.no_bands, n_bootstrap=args.n_bootstrap,
            seed=args.seed, method=args.method, criterion=args.criterion,
            max_order=args.max_order, methods=as_names(args.methods, "method"),
            **regularized_settings(args),
        )
    warn_lines("pilotid validate", caught)
    if args.json != "-":
        print(result.table())
    if args.json is not None:
        emit_text(jsonio.dumps(result.to_dict(), indent=2), args.json)
    return 0
