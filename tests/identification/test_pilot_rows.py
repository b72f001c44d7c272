"""The pilot-rows fit of records whose aircraft side has no innovation of its own.

The loop is written here, independently of pilotid's environments and pilots: a discrete
integrator element ``y(k+1) = y(k) + g (u(k) + f_d(k))``, the displayed error
``e = f_t - y`` (multisine target and disturbance, no other disturbance: ``e`` is an exact
function of the forcing and the past) and an ARX pilot
``u(k) = a u(k-1) + b1 e(k-2) + b2 e(k-3) + w(k)``, whose describing function
``(b1 z^-2 + b2 z^-3) / (1 - a z^-1)`` and remnant spectrum ``dt σ² / |1 - a z^-1|²`` are
known in closed form.
"""

from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest

from pilotid.core.forcing import multisine
from pilotid.core.jsonio import dumps
from pilotid.identification import IdentificationWarning, Record, identify
from pilotid.identification.records import GroundTruth
from pilotid.identification.validation import validate

DT, N, G = 0.05, 4000, 1.0
A1, B1, B2, SIGMA_W = 0.5, 0.35, 0.15, 0.3
OMEGA = np.geomspace(0.3, 5.0, 25)


def _pilot_frf(omega: np.ndarray) -> np.ndarray:
    z = np.exp(1j * omega * DT)
    return (B1 * z**-2 + B2 * z**-3) / (1 - A1 / z)


def _remnant_spectrum(omega: np.ndarray) -> np.ndarray:
    z = np.exp(1j * omega * DT)
    return DT * SIGMA_W**2 / np.abs(1 - A1 / z) ** 2


def _record(seed: int) -> Record:
    rng = np.random.default_rng(seed)
    t = multisine((3, 11, 23, 41, 67, 97), rms=1.0, period_samples=N, dt_s=DT, rng=seed)
    d = multisine((5, 13, 29, 47, 71, 101), rms=0.5, period_samples=N, dt_s=DT, rng=seed + 1)
    ft, fd = t.sample(N + 200, start=-200), d.sample(N + 200, start=-200)
    u = np.zeros(N + 200)
    e = np.zeros(N + 200)
    y = 0.0
    for k in range(N + 200):
        e[k] = ft[k] - y
        past = (A1 * u[k - 1] if k >= 1 else 0.0) + (
            B1 * e[k - 2] + B2 * e[k - 3] if k >= 3 else 0.0)
        u[k] = past + SIGMA_W * rng.standard_normal()
        y = y + G * DT * (u[k] + fd[k])
    data = np.column_stack([u, e, ft, fd])[200:]
    return Record(data, ("u", "e", "ft", "fd"), dt=DT, pilot=("u",), aircraft=("e",),
                  forcing=("ft", "fd"))


def _median_errors(est: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    r = est / truth
    return (float(np.median(np.abs(20 * np.log10(np.abs(r))))),
            float(np.median(np.abs(np.degrees(np.angle(r))))))


@pytest.mark.parametrize("forcing", [None, "none"])
def test_deterministic_error_gets_the_pilot_rows_with_one_warning(forcing) -> None:
    rec = _record(0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = identify(rec, forcing=forcing)
    ours = [str(w.message) for w in caught if issubclass(w.category, IdentificationWarning)]
    notes = [m for m in ours if "structure check" in m]
    assert len(notes) == 1 and "\n" not in notes[0]
    assert "needs a stochastic disturbance and is not computed" in notes[0]
    assert "'e'" in notes[0]
    assert res.pilot_rows_only and res.forcing == ()
    check = res.structure_check()
    assert not check.computed and check.applicable is None
    assert "not computed" in str(check)
    out = json.loads(dumps(res.to_dict()))
    assert out["structure_check"] is None and out["model_rows"] == "pilot"
    assert out["aircraft_frf"] is None and out["spectra"] is None
    assert out["noise_covariance"][1] == [None, None]
    assert "u" in out["remnant_spectra"] and "pilot-rows fit" in res.summary()
    # What needs the aircraft rows says so in one line.
    with pytest.raises(ValueError, match="pilot-rows fit"):
        res.aircraft_frf()
    with pytest.raises(ValueError, match="pilot-rows fit"):
        res.spectra()


def test_pilot_rows_recover_the_describing_function_and_the_remnant() -> None:
    """Over 4 records: Y_π within 0.4 dB / 2.5 deg (median over 0.3-5 rad/s, median over
    seeds) and the remnant spectrum within 0.5 dB, against the closed forms."""
    y_err, r_err = [], []
    for seed in range(4):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IdentificationWarning)
            res = identify(_record(seed))
        y_err.append(_median_errors(res.pilot_frf(OMEGA)[:, 0, 0], _pilot_frf(OMEGA)))
        ratio = res.remnant_spectra(OMEGA)[:, 0] / _remnant_spectrum(OMEGA)
        r_err.append(float(np.median(np.abs(10 * np.log10(ratio)))))
    db, deg = np.median(y_err, axis=0)
    assert db < 0.4 and deg < 2.5
    assert np.median(r_err) < 0.5


def test_pilot_rows_bands_cover_the_truth_and_validate_reports_them() -> None:
    """90 % bands from the coefficients' asymptotic law: over 12 records they hold the
    truth 80-98 % of the in-band frequencies (magnitude and phase), and are narrow."""
    coverage, widths = [], []
    for seed in range(12):
        truth = GroundTruth(OMEGA, _pilot_frf(OMEGA)[:, None, None])
        rec = dataclasses.replace(_record(seed), truth=truth)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IdentificationWarning)
            v = validate(rec, band=(0.3, 5.0), methods=("ar", "open-loop"), n_bootstrap=200,
                         seed=seed)
        e = v.error("ar", "u/e")
        coverage.append((e.coverage_magnitude, e.coverage_phase))
        widths.append((e.band_width_db, e.band_width_deg))
    assert v.structure_applicable is None and np.isnan(v.max_abs_cross_correlation)
    assert v.bands.method == "asymptotic-normal"
    assert np.all(np.isnan(v.bands.aircraft_frf_magnitude_db))
    assert "structure check" not in v.table()  # not computed: no verdict line
    mag, phase = np.mean(coverage, axis=0)
    assert 0.8 <= mag <= 0.98 and 0.8 <= phase <= 0.98
    width_db, width_deg = np.median(widths, axis=0)
    assert width_db < 1.0 and width_deg < 8.0


def test_the_gram_screen_agrees_with_the_qr_and_leaves_deterministic_records_to_it() -> None:
    """The regularized method screens for channels without innovation with the lagged
    Gram matrix: on a record with innovations its covariances are the QR fit's; on the
    deterministic one it declines (the QR decides, and the pilot-rows fit follows)."""
    from pilotid.identification.autocov import demean
    from pilotid.identification.estimator import _screened_sigmas
    from pilotid.identification.least_squares import lagged_design, qr_r, residual_covariances

    def both(rec: Record) -> tuple[np.ndarray | None, np.ndarray]:
        segments, _ = demean([rec.columns(("u", "e"))])
        variances = np.diag(segments[0].T @ segments[0] / segments[0].shape[0])
        rows = segments[0].shape[0] - 30
        exact = residual_covariances(qr_r(lagged_design(segments, 30)), 2, rows)
        return _screened_sigmas(segments, 30, variances, [1]), exact

    rec = _record(0)
    stochastic = dataclasses.replace(rec, data=rec.data + np.column_stack(
        [np.zeros(N), 0.1 * np.random.default_rng(5).standard_normal(N), np.zeros((N, 2))]))
    screened, exact = both(stochastic)
    assert screened is not None
    np.testing.assert_allclose(screened, exact, rtol=1e-8, atol=0)
    screened, exact = both(rec)
    assert screened is None
    assert np.diagonal(exact, axis1=1, axis2=2)[:, 1].min() < 1e-10 * exact[0, 1, 1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        assert identify(rec, method="regularized", forcing="none").pilot_rows_only
