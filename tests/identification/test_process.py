"""ARProcess: construction checks, stationarity, simulation."""

from __future__ import annotations

import numpy as np
import pytest

from pilotid.identification import ARProcess, NotStationaryError, SettingError
from pilotid.identification.process import simulate_batch


@pytest.mark.parametrize(
    ("coefs", "sigma", "kwargs", "match"),
    [
        (np.zeros((1, 2, 2)), np.eye(3), {}, r"coefficients must have shape \(K, 3, 3\)"),
        (np.zeros((1, 2, 2)), np.ones(2), {}, "square"),
        (np.zeros((1, 2, 2)), [[1.0, 0.5], [0.0, 1.0]], {}, "symmetric"),
        (np.zeros((1, 2, 2)), [[1.0, 2.0], [2.0, 1.0]], {}, "positive semi-definite"),
        (np.full((1, 2, 2), np.nan), np.eye(2), {}, "finite"),
        (np.zeros((1, 2, 2)), np.eye(2), {"dt": 0.0}, "dt must be a positive"),
        (np.zeros((1, 2, 2)), np.eye(2), {"channels": ["a"]}, "expected 2 channel names"),
        (
            np.zeros((1, 2, 2)),
            np.eye(2),
            {"channels": ["a", "b"], "pilot": ["c"]},
            "role channel 'c' is not a channel",
        ),
        (
            np.zeros((1, 2, 2)),
            np.eye(2),
            {"channels": ["a", "b"], "pilot": ["a"], "aircraft": ["a"]},
            "both a pilot and an aircraft",
        ),
    ],
)
def test_invalid_construction(coefs, sigma, kwargs, match):
    with pytest.raises(SettingError, match=match):
        ARProcess.from_coefficients(coefs, sigma, **kwargs)


def test_defaults_and_structure(small_process):
    white = ARProcess.from_coefficients(np.zeros((0, 2, 2)), np.eye(2))
    assert white.channels == ("x1", "x2") and white.order == 0 and white.is_stable
    ar1 = ARProcess.from_coefficients(np.diag([0.5, -0.2]), np.eye(2))
    assert ar1.order == 1
    assert ar1.spectral_radius == pytest.approx(0.5)
    comp = small_process.companion()
    assert comp.shape == (6, 6)
    np.testing.assert_array_equal(comp[3:, :3], np.eye(3))
    assert not small_process.coefficients.flags.writeable


@pytest.mark.parametrize("padding", [0, 1, 7])
def test_spectral_radius_ignores_trailing_zero_lags(small_process, padding):
    """Zero lags at the end (a regularized row's window) add poles at zero only: the
    radius equals the full companion's largest eigenvalue modulus, with or without them."""
    coefs = np.concatenate([small_process.coefficients, np.zeros((padding, 3, 3))])
    padded = ARProcess.from_coefficients(coefs, small_process.noise_covariance)
    full = np.abs(np.linalg.eigvals(padded.companion())).max()
    assert padded.companion().shape == (3 * (2 + padding),) * 2
    assert padded.spectral_radius == pytest.approx(full, rel=1e-12)
    assert padded.spectral_radius == pytest.approx(small_process.spectral_radius, rel=1e-12)
    zero = ARProcess.from_coefficients(np.zeros((padding + 1, 3, 3)), np.eye(3))
    assert zero.spectral_radius == 0.0


def test_roles_are_needed_for_describing_functions():
    proc = ARProcess.from_coefficients(np.zeros((1, 2, 2)), np.eye(2), 0.1)
    with pytest.raises(SettingError, match="need pilot and aircraft channel roles"):
        proc.pilot_frf([1.0])


def test_omega_above_nyquist_is_rejected(small_process):
    with pytest.raises(SettingError, match="above the Nyquist frequency"):
        small_process.spectra([np.pi / small_process.dt * 1.01])


def test_simulation_is_reproducible_and_carries_roles(small_process):
    a = small_process.simulate(300, seed=5)
    b = small_process.simulate(300, seed=5)
    c = small_process.simulate(300, seed=6)
    np.testing.assert_array_equal(a.data, b.data)
    assert not np.array_equal(a.data, c.data)
    assert a.data.shape == (300, 3)
    assert (a.pilot, a.aircraft, a.dt) == (("u",), ("a", "b"), small_process.dt)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stationary_start_has_the_stationary_covariance(small_process, seed):
    """x(0) over 4000 independent draws: each variance has relative std √(2/4000) ≈ 2.2 %."""
    draws = simulate_batch(small_process, 1, 4000, np.random.default_rng(seed))[:, 0]
    expected = small_process.autocovariance(0)[0]
    np.testing.assert_allclose(np.var(draws, axis=0), np.diag(expected), rtol=5 * np.sqrt(2 / 4000))


def test_zero_start_begins_with_the_innovation(small_process):
    x = simulate_batch(small_process, 3, 2, np.random.default_rng(1), initial="zero")
    rng = np.random.default_rng(1)
    w, v = np.linalg.eigh(small_process.noise_covariance)
    noise = rng.standard_normal((2, 3, 3)) @ (v * np.sqrt(w)).T
    np.testing.assert_allclose(x[:, 0], noise[:, 0])
    with pytest.raises(SettingError, match="initial must be"):
        simulate_batch(small_process, 3, 1, np.random.default_rng(1), initial="cold")


def test_unstable_process_cannot_start_stationary():
    unstable = ARProcess.from_coefficients([[[1.01]]], [[1.0]], 0.1)
    assert not unstable.is_stable
    with pytest.raises(NotStationaryError, match="not stationary"):
        unstable.simulate(10, seed=0)
    assert unstable.simulate(10, seed=0, initial="zero").n_samples == 10


def test_theoretical_autocovariance_follows_the_recursion(small_process):
    cov = small_process.autocovariance(5)
    a = small_process.coefficients
    for lag in range(2, 6):
        np.testing.assert_allclose(cov[lag], a[0] @ cov[lag - 1] + a[1] @ cov[lag - 2], atol=1e-12)
    # Yule-Walker at lag 1 and the Lyapunov identity at lag 0.
    np.testing.assert_allclose(cov[1], a[0] @ cov[0] + a[1] @ cov[1].T, atol=1e-12)
    np.testing.assert_allclose(
        cov[0], a[0] @ cov[1].T + a[1] @ cov[2].T + small_process.noise_covariance, atol=1e-12
    )
