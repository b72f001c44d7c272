"""Posterior bands of the regularized method: the draws have the posterior's moments, the
bands are reproducible and well formed, memory stays bounded, and they cover the truth
over seeds."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from pilotid.identification import ARProcess, identify
from pilotid.identification.posterior import CHUNK, CoefficientPosterior
from pilotid.identification.regularized import fit_regularized
from pilotid.identification.uncertainty import magnitude_db
from pilotid.identification.validation import band_coverage, band_width

OMEGA = np.geomspace(0.5, 20.0, 12)


@pytest.fixture(scope="module")
def regularized(small_process):
    return identify(small_process.simulate(1000, seed=11), method="regularized",
                    lag_window=8, omega_rad_s=OMEGA)


def test_draws_have_each_rows_posterior_moments(small_process):
    data = small_process.simulate(800, seed=3).data
    fit = fit_regularized([data - data.mean(axis=0)], 6, n_pilot=1, kernel="dc", delay="none")
    post = fit.posterior()
    draws = post.draw_coefficients(6000, np.random.default_rng(0))
    assert draws.shape == (6000, 6, 3, 3)
    for i, row in enumerate(fit.rows):
        standardized = draws[:, :, i, :] * (fit.scales[None, None, :] / fit.scales[i])
        flat = standardized.transpose(0, 2, 1).reshape(6000, -1)[:, row.active]
        h_inv = np.linalg.inv(row.cholesky.T @ row.cholesky)
        np.testing.assert_allclose(flat.mean(axis=0), row.mean,
                                   atol=4 * np.sqrt(row.sigma2 * np.diag(h_inv).max() / 6000))
        cov = np.cov(flat.T)
        expected = row.sigma2 * h_inv
        scale = np.sqrt(np.outer(np.diag(expected), np.diag(expected)))
        assert np.abs(cov - expected).max() / scale.max() < 0.1
    sigmas = post.draw_sigma(4000, np.random.default_rng(1))
    np.testing.assert_allclose(sigmas.mean(axis=0), fit.sigma, rtol=0.05,
                               atol=0.05 * np.abs(fit.sigma).max())
    assert np.all(np.linalg.eigvalsh(sigmas) > 0)


def test_rows_are_coupled_through_the_residual_correlation():
    # Two outputs driven by the same noise (correlation 0.9) and a common regressor:
    # least-squares-like rows; their coefficient errors are correlated like the noise.
    coefs = np.array([[[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.6]]])
    sigma = np.array([[1.0, 0.9, 0.0], [0.9, 1.0, 0.0], [0.0, 0.0, 1.0]])
    proc = ARProcess.from_coefficients(coefs, sigma, 0.1, channels=["u", "v", "a"],
                                       pilot=["u", "v"], aircraft=["a"])
    data = proc.simulate(3000, seed=5).data
    fit = fit_regularized([data - data.mean(axis=0)], 2, n_pilot=2, kernel="tc",
                          delay="none", scale_spread=None)
    draws = fit.posterior().draw_coefficients(4000, np.random.default_rng(2))
    # coefficient of a(n-1) in rows u and v
    r = np.corrcoef(draws[:, 0, 0, 2], draws[:, 0, 1, 2])[0, 1]
    assert r == pytest.approx(0.9, abs=0.1)


def test_results_use_posterior_bands_reproducibly(regularized):
    a = regularized.bands(level=0.9, n_bootstrap=60, seed=4)
    b = regularized.bands(level=0.9, n_bootstrap=60, seed=4)
    c = regularized.bands(level=0.9, n_bootstrap=60, seed=5)
    assert a is b and a.method == "posterior" and a.n_bootstrap == 60 and a.seed == 4
    fresh = regularized.refit().bands(level=0.9, n_bootstrap=60, seed=4)
    np.testing.assert_array_equal(a.pilot_frf_magnitude_db, fresh.pilot_frf_magnitude_db)
    assert not np.array_equal(a.spectra, c.spectra)
    assert a.pilot_frf_magnitude_db.shape == (2, OMEGA.size, 1, 2)
    assert a.aircraft_frf_phase_deg.shape == (2, OMEGA.size, 2, 1)
    assert a.spectra.shape == (2, OMEGA.size, 3)
    for values in (a.pilot_frf_magnitude_db, a.pilot_frf_phase_deg, a.spectra):
        assert np.all(values[0] <= values[1])
    est = magnitude_db(regularized.pilot_frf(OMEGA))
    inside = (est >= a.pilot_frf_magnitude_db[0]) & (est <= a.pilot_frf_magnitude_db[1])
    assert inside.mean() >= 0.9
    d = regularized.to_dict()  # the same JSON shape as bootstrap bands when requested
    assert d["bands"] is None
    with_bands = regularized.refit(bands=0.9, n_bootstrap=20, seed=0).to_dict()
    assert with_bands["bands"]["method"] == "posterior"
    assert set(with_bands["bands"]["pilot_frf"]["u/a"]) == {"magnitude_db", "phase_deg"}


def test_many_draws_stay_within_bounded_memory(regularized, tmp_path):
    """4000 draws on 96 frequencies in a process allowed 120 MB of address space beyond
    what the fit needs: evaluated at once, the draws' polynomial and transfer matrices
    would take 110 MB and their products as much again; in chunks of CHUNK draws they
    take 1 MB, and the draws' responses and spectra 34 MB."""
    script = textwrap.dedent(f"""
        import resource, numpy as np
        from pilotid.identification import ARProcess, identify
        coefs = np.array([[[0.5, -0.4, 0.2], [0.3, 0.6, 0.0], [0.0, 0.25, 0.5]]])
        proc = ARProcess.from_coefficients(coefs, np.eye(3), 0.05, channels=["u", "a", "b"],
                                           pilot=["u"], aircraft=["a", "b"])
        res = identify(proc.simulate(600, seed=1), method="regularized", lag_window=6,
                       delay="none", kernel="tc")
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        with open("/proc/self/status") as f:
            vm = [int(l.split()[1]) * 1024 for l in f if l.startswith("VmSize")][0]
        resource.setrlimit(resource.RLIMIT_AS, (vm + 120_000_000, hard))
        b = res.bands(np.geomspace(0.1, 60.0, 96), n_bootstrap=4000, seed=0)
        print(b.pilot_frf_magnitude_db.shape, {CHUNK})
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=300, env={"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                                           "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr[-2000:]
    assert "(2, 96, 1, 2)" in out.stdout


@pytest.mark.slow
def test_bands_cover_the_truth_over_seeds(small_process):
    """Nominal 90 % bands of Y_π, G_c and the spectra hold the truth 80-98 % of the time
    over 12 records, and are not uselessly wide: for a calibrated Gaussian error the 90 %
    band is 4.9 median absolute errors wide; allow at most 7."""
    omega = np.geomspace(0.5, 20.0, 16)
    band = (omega.min(), omega.max())
    truth_y = small_process.pilot_frf(omega)
    truth_g = small_process.aircraft_frf(omega)
    truth_p = small_process.power_spectra(omega)
    covered, widths, errors = [], [], []
    for seed in range(12):
        res = identify(small_process.simulate(800, seed=100 + seed), method="regularized",
                       lag_window=6, omega_rad_s=omega)
        bands = res.bands(n_bootstrap=200, seed=seed)
        for mag, ph, truth, est in (
            (bands.pilot_frf_magnitude_db, bands.pilot_frf_phase_deg, truth_y,
             res.pilot_frf()),
            (bands.aircraft_frf_magnitude_db, bands.aircraft_frf_phase_deg, truth_g,
             res.aircraft_frf()),
        ):
            cm, cp = band_coverage(mag, ph, truth, omega, band=band)
            wm, _ = band_width(mag, ph, omega, band=band)
            covered.extend([cm.ravel(), cp.ravel()])
            widths.append(wm.ravel())
            errors.append(np.median(np.abs(magnitude_db(est) - magnitude_db(truth)), axis=0)
                          .ravel())
        inside = (truth_p >= bands.spectra[0]) & (truth_p <= bands.spectra[1])
        covered.append(inside.mean(axis=0))
    coverage = float(np.mean(np.concatenate(covered)))
    assert 0.80 <= coverage <= 0.98, coverage
    ratio = np.median(np.concatenate(widths)) / np.median(np.concatenate(errors))
    assert ratio < 7.0, ratio


def test_posterior_of_a_mixture_draws_every_component(small_process):
    data = small_process.simulate(600, seed=2).data
    fit = fit_regularized([data - data.mean(axis=0)], 5, n_pilot=1, kernel="tc", delay="none")
    row = fit.rows[0]
    shifted = dataclasses.replace(row, mean=row.mean + 10.0)
    post = CoefficientPosterior(
        rows=((( row, 0.5), (shifted, 0.5)), *(((r, 1.0),) for r in fit.rows[1:])),
        scales=fit.scales, n_lags=fit.n_lags, sigma=fit.sigma, dof=500.0,
    )
    draws = post.draw_coefficients(2000, np.random.default_rng(0))
    first = draws[:, 0, 0, 0] / (fit.scales[0] / fit.scales[0])
    high = first > (row.mean[0] + 5.0)
    assert 0.4 < high.mean() < 0.6


def test_posterior_bands_are_drawn_on_one_blas_thread(regularized, monkeypatch):
    """Whatever BLAS the caller left on: the draws are small dense work (one thread was
    1.4x faster on two cores)."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from pilotid.identification import evidence, spectral

    seen: list[set[int]] = []

    def spy(original):
        def wrapped(*args, **kwargs):
            seen.append({i["num_threads"] for i in threadpoolctl.threadpool_info()
                         if i["user_api"] == "blas"})
            return original(*args, **kwargs)
        return wrapped

    # the hyperparameter draws' factors and the coefficient draws' work, chunk by chunk
    monkeypatch.setattr(evidence.RowBatch, "factor", spy(evidence.RowBatch.factor))
    monkeypatch.setattr(spectral, "ar_polynomial", spy(spectral.ar_polynomial))
    with threadpoolctl.threadpool_limits(2, user_api="blas"):
        regularized.bands(OMEGA, n_bootstrap=40, seed=5)
    assert seen and all(s == {1} for s in seen)
