"""``pilotid identify``: JSON contract, summary, figures, and one-line errors."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pilotid.cli import main
from pilotid.identification import identify, read_record, write_record
from pilotid.identification.examples import lateral_closed_loop
from pilotid.identification.plots import FIGURES

ROLES = ["--pilot", "delta_w,delta_p", "--aircraft", "phi,psi,beta"]


@pytest.fixture(scope="module")
def files(tmp_path_factory, lateral_record) -> dict[str, Path]:
    """Record files, good and bad, written once for the module."""
    root = tmp_path_factory.mktemp("cli")
    out = {"good": write_record(lateral_record, root / "rec.csv")}
    half = dataclasses.replace(lateral_record, data=lateral_record.data[:600])
    out["half"] = write_record(half, root / "half.csv")
    names = ",".join(lateral_record.channels)

    def bare(name: str, data: np.ndarray, time: np.ndarray | None = None) -> Path:
        path = root / name
        header = ("time_s," if time is not None else "") + names
        table = data if time is None else np.column_stack([time, data])
        np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.17g")
        return path

    data = np.array(lateral_record.data)
    nan = data.copy()
    nan[17, 2] = np.nan
    out["nan"] = bare("nan.csv", nan)
    time = 0.052 * np.arange(data.shape[0])
    time[40:] += 0.052
    out["gappy"] = bare("gappy.csv", data, time)
    out["short"] = bare("short.csv", data[:100])
    constant = data.copy()
    constant[:, 3] = 1.5
    out["constant"] = bare("constant.csv", constant)
    base = lateral_closed_loop()
    sigma = np.array(base.noise_covariance)
    sigma[1, 1] = 0.0
    out["no_remnant"] = bare(
        "no_remnant.csv",
        dataclasses.replace(base, noise_covariance=sigma).simulate(1200, seed=2).data,
    )
    return out


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_json_is_exactly_to_dict(files, capsys):
    code, out, err = _run(["identify", str(files["good"]), "--json", "-"], capsys)
    assert code == 0 and err == ""
    expected = identify(read_record(files["good"]), seed=0).to_dict()
    assert json.loads(out) == json.loads(json.dumps(expected))


def test_settings_reach_the_json(files, capsys):
    argv = [
        "identify",
        str(files["good"]),
        *ROLES,
        "--dt",
        "0.052",
        "--method",
        "yule-walker",
        "--criterion",
        "mfpe",
        "--max-order",
        "12",
        "--omega",
        "lin:0:10:11",
        "--json",
        "-",
    ]
    code, out, _ = _run(argv, capsys)
    d = json.loads(out)
    assert code == 0
    assert (d["method"], d["criterion"], d["max_order"]) == ("yule-walker", "mfpe", 12)
    assert len(d["criterion_values"]) == 13
    np.testing.assert_allclose(d["omega"], np.linspace(0, 10, 11))


def test_summary_and_json_file(files, tmp_path, capsys):
    code, out, _ = _run(["identify", str(files["good"])], capsys)
    assert code == 0
    for piece in ("order", "structure: compensatory structure applicable", "rms:", "Table 4"):
        assert piece in out
    target = tmp_path / "res.json"
    code, out, _ = _run(["identify", str(files["good"]), "--json", str(target)], capsys)
    assert code == 0 and f"wrote {target}" in out
    assert json.loads(target.read_text())["order"] >= 1


def test_pooled_records(files, capsys):
    code, out, _ = _run(["identify", str(files["good"]), str(files["half"]), "--json", "-"], capsys)
    d = json.loads(out)
    assert code == 0 and d["n_records"] == 2 and d["record_lengths"] == [1200, 600]
    assert d["sources"] == [str(files["good"]), str(files["half"])]


def test_plots_are_written(files, tmp_path, capsys):
    figures = tmp_path / "new" / "figures"  # created on demand
    argv = [
        "identify",
        str(files["good"]),
        "--bands",
        "0.9",
        "--n-bootstrap",
        "20",
        "--omega",
        "log:0.1:60:60",
        "--plot",
        str(figures),
        "--json",
        str(tmp_path / "r.json"),
    ]
    code, out, _ = _run(argv, capsys)
    assert code == 0 and f"wrote {len(FIGURES)} figures" in out
    for name in FIGURES:
        data = (figures / f"{name}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    d = json.loads((tmp_path / "r.json").read_text())
    assert d["bands"]["seed"] == 0 and d["bands"]["n_bootstrap"] == 20


def test_regularized_settings_reach_the_fit(files, capsys):
    argv = ["identify", str(files["good"]), *ROLES, "--method", "regularized", "--delay", "4",
            "--kernel", "dc", "--lag-window", "20", "--scale-spread", "none", "--json", "-"]
    code, out, err = _run(argv, capsys)
    assert code == 0, err
    reg = json.loads(out)["regularization"]
    assert (reg["kernel_setting"], reg["lag_window"], reg["scale_spread"]) == ("dc", 20, None)
    pilot_rows = [r for r in reg["rows"] if r["channel"] in ("delta_w", "delta_p")]
    assert [r["delay_samples"] for r in pilot_rows] == [4, 4]
    # the same numbers as the API with the same settings
    expected = identify(read_record(files["good"]), method="regularized", delay=4,
                        kernel="dc", lag_window=20, scale_spread=None, seed=0).to_dict()
    assert json.loads(out) == json.loads(json.dumps(expected))


@pytest.mark.parametrize(
    ("key", "extra", "message"),
    [
        ("missing", [], r"record file '.*missing.csv' not found"),
        ("good", ["--aircraft", "phi,psi,r"], r"channel 'r' not found in .*rec.csv; available:"),
        ("nan", [*ROLES, "--dt", "0.052"], r"channel 'phi' of .*nan.csv has NaN at row 17"),
        ("gappy", ROLES, r"time column of .*gappy.csv is not uniform: the step to row 40"),
        ("short", [*ROLES, "--dt", "0.052", "--max-order", "30"], r"needs more than 155 samples"),
        ("constant", [*ROLES, "--dt", "0.052"], r"channel 'psi' is constant"),
        (
            "no_remnant",
            [*ROLES, "--dt", "0.052"],
            r"innovation covariance is singular .* a pilot channel with no remnant",
        ),
        ("nan", ROLES, r"no sampling interval .* pass dt= \(--dt on the command line\)"),
        ("good", ["--method", "burg"], r"method must be one of 'least-squares', 'yule-walker'"),
        ("good", ["--omega", "log:1:2"], r"invalid omega 'log:1:2'"),
        ("good", ["--bands", "2"], r"bands must be a confidence level"),
        ("good", ["--delay", "4"], r"--delay applies to --method regularized only"),
        ("good", ["--method", "fourier", "--kernel", "tc"],
         r"--kernel applies to --method regularized only \(got --method fourier\)"),
        ("good", ["--method", "regularized", "--delay", "soon"],
         r"delay must be 'auto', 'none' or a whole number of samples; got 'soon'"),
        ("good", ["--method", "regularized", "--scale-spread", "wide"],
         r"--scale-spread must be a positive number or 'none'; got 'wide'"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(files, tmp_path, capsys, key, extra, message):
    path = files[key] if key in files else tmp_path / "missing.csv"
    code, out, err = _run(["identify", str(path), *extra], capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pilotid identify: error: ")
    assert __import__("re").search(message, lines[0]), lines[0]


def test_usage_errors_are_one_line(capsys):
    assert main(["identify", "rec.csv", "--max-order", "many"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "invalid int value: 'many'" in lines[0]


def test_help_lists_the_options(capsys):
    assert main(["identify", "--help"]) == 0
    text = capsys.readouterr().out
    for option in (
        "--dt",
        "--pilot",
        "--aircraft",
        "--criterion",
        "--method",
        "--max-order",
        "--omega",
        "--json",
        "--plot",
        "--bands",
        "--seed",
        "log:START:STOP:N",
        "--kernel",
        "--lag-window",
        "--delay",
        "--scale-spread",
    ):
        assert option in text


def test_help_states_the_regularized_defaults(capsys):
    from pilotid.identification.regularized import (
        DEFAULT_KERNEL,
        DEFAULT_LAG_WINDOW,
        DEFAULT_SCALE_SPREAD,
    )

    assert main(["identify", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert f"(default: {DEFAULT_KERNEL}," in text
    assert f"lags of every row (default: {DEFAULT_LAG_WINDOW})" in text
    assert f"(default: {DEFAULT_SCALE_SPREAD:g};" in text


def _console() -> list[str]:
    script = shutil.which(
        "pilotid", path=str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")
    )
    return [script] if script else [sys.executable, "-m", "pilotid"]


def test_console_script(files):
    good = subprocess.run(
        [*_console(), "identify", str(files["good"]), "--json", "-"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert good.returncode == 0, good.stderr
    assert json.loads(good.stdout)["channels"] == ["delta_w", "delta_p", "phi", "psi", "beta"]
    bad = subprocess.run(
        [*_console(), "identify", str(files["nan"]), *ROLES, "--dt", "0.052"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
