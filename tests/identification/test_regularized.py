"""Regularized AR: kernels, the marginal likelihood, its gradient and Hessian against
independent oracles, the batched engine against single problems, the optimizer against
scipy, the lagged Gram matrix, convergence to a known process, and the estimator."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.optimize import minimize

from pilotid.identification import ARProcess, SettingError, identify
from pilotid.identification.evidence import DECREMENT_TOL, LOG_2PI_1, RowBatch, RowProblem
from pilotid.identification.gram import (
    lagged_gram,
    least_squares_sigmas,
    regression,
    regression_columns,
)
from pilotid.identification.kernels import KERNELS, covariance, get_kernel, tc_framed
from pilotid.identification.least_squares import lagged_design, qr_r, residual_covariances
from pilotid.identification.regularized import fit_regularized
from pilotid.identification.tuning import ROW_DESIGNS, START_SPREADS, design_kernels


def _blocks(c: int, n_lags: int, first: list[int]) -> list[np.ndarray]:
    return [j * n_lags + np.arange(first[j] - 1, n_lags) for j in range(c)]


def _coordinates(name: str, rng: np.random.Generator, c: int) -> np.ndarray:
    kernel = get_kernel(name)
    return np.column_stack([rng.uniform(0.0, 2.0, c)] + (
        [rng.uniform(-1.5, 1.5, c)] if kernel.n_coordinates > 1 else []))


@pytest.mark.parametrize("name", KERNELS)
@pytest.mark.parametrize("n_lags", [1, 2, 7])
def test_kernel_precision_logdet_and_derivatives(name, n_lags):
    rng = np.random.default_rng(1)
    eta = _coordinates(name, rng, 3)
    kernel = get_kernel(name)
    terms = kernel.evaluate(eta, n_lags)
    k = covariance(name, eta, n_lags)
    for i in range(3):
        np.testing.assert_allclose(terms.precision[i] @ k[i], np.eye(n_lags), atol=1e-9)
        assert terms.logdet[i] == pytest.approx(np.linalg.slogdet(k[i])[1], abs=1e-9)
    low = kernel.evaluate(eta, n_lags, order=0)
    np.testing.assert_allclose(low.precision, terms.precision, rtol=1e-12)
    np.testing.assert_allclose(low.logdet, terms.logdet, rtol=1e-12)
    h = 1e-5
    dd, dl = kernel.second_derivatives(eta, n_lags)
    for q in range(kernel.n_coordinates):
        up, down = eta.copy(), eta.copy()
        up[:, q] += h
        down[:, q] -= h
        t_up, t_down = kernel.evaluate(up, n_lags), kernel.evaluate(down, n_lags)
        fd = (t_up.precision - t_down.precision) / (2 * h)
        np.testing.assert_allclose(terms.d_precision[:, q], fd, atol=1e-6 * np.abs(fd).max())
        np.testing.assert_allclose(terms.d_logdet[:, q], (t_up.logdet - t_down.logdet) / (2 * h),
                                   atol=1e-6)
        fd2 = (t_up.d_precision - t_down.d_precision) / (2 * h)
        np.testing.assert_allclose(dd[:, q], fd2, atol=1e-5 * max(np.abs(fd2).max(), 1.0))
        np.testing.assert_allclose(dl[:, q], (t_up.d_logdet - t_down.d_logdet) / (2 * h),
                                   atol=1e-5)


@pytest.mark.parametrize("order", [0, 2])
def test_framed_tc_places_every_block_as_its_own_kernel(order):
    """Blocks of different onsets and lengths evaluated in one frame: each is the
    kernel's own precision (checked against the covariance it inverts) on its positions
    and zero elsewhere, with the per-length evaluation's derivatives."""
    rng = np.random.default_rng(4)
    width = 16
    first = np.array([0, 3, 9, 15, 5])
    length = np.array([16, 13, 4, 1, 7])          # the last lag at or before the frame end
    log_tau = rng.uniform(-0.6, 2.5, first.size)
    framed = tc_framed(log_tau, first, length, width, order=order)
    kernel = get_kernel("tc")
    for g in range(first.size):
        s, e = first[g], first[g] + length[g]
        k = covariance("tc", log_tau[g:g + 1], int(length[g]))[0]
        block = framed.precision[g]
        np.testing.assert_allclose(block[s:e, s:e] @ k, np.eye(length[g]), atol=1e-9)
        outside = np.ones((width, width), dtype=bool)
        outside[s:e, s:e] = False
        assert not block[outside].any()
        assert framed.logdet[g] == pytest.approx(np.linalg.slogdet(k)[1], abs=1e-9)
        if order:
            own = kernel.evaluate(log_tau[g:g + 1, None], int(length[g]))
            np.testing.assert_allclose(framed.d_precision[g][..., s:e, s:e],
                                       own.d_precision[0], rtol=1e-12)
            np.testing.assert_allclose(framed.dd_precision[g][..., s:e, s:e],
                                       own.dd_precision[0], rtol=1e-12)
            np.testing.assert_allclose(framed.d_logdet[g], own.d_logdet[0], rtol=1e-12)
            np.testing.assert_allclose(framed.dd_logdet[g], own.dd_logdet[0], rtol=1e-12)
            assert not framed.d_precision[g][..., outside].any()


def test_tc_is_dc_with_rho_sqrt_alpha():
    log_tau = np.array([0.3, 1.7])
    tc = get_kernel("tc").evaluate(log_tau[:, None], 6)
    coords = get_kernel("dc").from_tc(log_tau)
    dc = get_kernel("dc").evaluate(coords, 6)
    np.testing.assert_allclose(dc.precision, tc.precision, rtol=1e-9)


def _regression_problem(rng, n=90, c=3, n_lags=5):
    phi = rng.standard_normal((n, c * n_lags))
    y = phi @ (0.3 * rng.standard_normal(c * n_lags)) + rng.standard_normal(n)
    return phi, y


def _brute_force(phi, y, kernels, x, blocks):
    """-2 log max_σ² N(y; 0, σ²(I + Φ P Φᵀ)) from the N x N covariance."""
    c = len(blocks)
    cols = np.concatenate(blocks)
    p = np.zeros((cols.size, cols.size))
    start, pos = 0, c
    for j, b in enumerate(blocks):
        eta = x[pos: pos + kernels[j].n_coordinates][None]
        pos += kernels[j].n_coordinates
        k = covariance(kernels[j].name, eta, len(b))[0]
        p[start:start + len(b), start:start + len(b)] = math.exp(x[j]) * k
        start += len(b)
    f = phi[:, cols]
    n = y.size
    s = np.eye(n) + f @ p @ f.T
    sigma2 = float(y @ np.linalg.solve(s, y)) / n
    chol = np.linalg.cholesky(sigma2 * s)
    alpha = np.linalg.solve(chol, y)
    return float(alpha @ alpha + 2 * np.log(np.diag(chol)).sum() + n * math.log(2 * math.pi))


@pytest.mark.parametrize("name", [*KERNELS, "mixed"])
def test_marginal_likelihood_gradient_and_hessian_against_oracles(name):
    rng = np.random.default_rng(7)
    c, n_lags = 3, 5
    phi, y = _regression_problem(rng, c=c, n_lags=n_lags)
    blocks = _blocks(c, n_lags, [1, 3, 2])  # delays drop leading lags of two inputs
    problem = RowProblem(phi.T @ phi, phi.T @ y, float(y @ y), y.size, blocks)
    kernels = ([get_kernel("dc"), get_kernel("tc"), get_kernel("ss")] if name == "mixed"
               else [get_kernel(name)] * c)
    x = np.concatenate([rng.uniform(-1.0, 1.0, c)]
                       + [rng.uniform(0.2, 1.5, k.n_coordinates) for k in kernels])
    value, grad = problem.objective(kernels, x)
    n = y.size
    assert value + n * LOG_2PI_1 == pytest.approx(_brute_force(phi, y, kernels, x, blocks),
                                                  rel=1e-10)
    h = 1e-6
    fd = np.array([
        (problem.objective(kernels, x + h * e)[0] - problem.objective(kernels, x - h * e)[0])
        / (2 * h) for e in np.eye(x.size)
    ])
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6)
    hess = problem.hessian(kernels, x)
    fd_h = np.array([
        (problem.objective(kernels, x + 1e-5 * e)[1] - problem.objective(kernels, x - 1e-5 * e)[1])
        / 2e-5 for e in np.eye(x.size)
    ])
    np.testing.assert_allclose(hess, fd_h, rtol=1e-4, atol=1e-4 * np.abs(fd_h).max())
    fit = problem.row_fit(kernels, x)
    assert fit.objective == pytest.approx(value + n * LOG_2PI_1)
    cols = np.concatenate(blocks)
    h_mat = np.linalg.inv(fit.cholesky.T @ fit.cholesky)
    np.testing.assert_allclose(fit.mean, h_mat @ (phi[:, cols].T @ y), rtol=1e-8)
    g = phi[:, cols].T @ phi[:, cols]
    assert fit.effective_parameters == pytest.approx(np.trace(h_mat @ g), rel=1e-8)
    np.testing.assert_array_equal(fit.active, cols)


def test_a_batch_gives_every_problem_its_own_value_and_gradient():
    """Problems of one batch (rows, delays, shorter windows, designs) equal the same
    problems solved alone (their blocks given explicitly)."""
    rng = np.random.default_rng(11)
    c, n_lags, n = 4, 6, 200
    phi = rng.standard_normal((n, c * n_lags))
    ys = phi @ (0.2 * rng.standard_normal((c * n_lags, 3))) + rng.standard_normal((n, 3))
    gram, cross = phi.T @ phi, (phi.T @ ys).T
    yy = np.sum(ys**2, axis=0)
    columns = np.array([j * n_lags + np.arange(n_lags) for j in range(c)])
    # (row, design, first per block, last per block)
    specs = [(0, "tc-dc", [0, 0, 2, 2], [6] * 4), (1, "tc", [0, 0, 0, 0], [4] * 4),
             (2, "dc", [0, 3, 0, 0], [6] * 4), (0, "ss", [1, 1, 1, 1], [5] * 4)]
    batch = RowBatch(gram, cross[[s[0] for s in specs]], yy[[s[0] for s in specs]], n,
                     columns, np.array([s[2] for s in specs]),
                     [design_kernels(s[1], s[0], c) for s in specs],
                     last=np.array([s[3] for s in specs]))
    slots = rng.uniform(-0.5, 1.0, (len(specs), c, batch.slots))
    f = batch.factor(slots)
    grad, _, _ = batch.derivatives(f, hessian=False)
    for a, (row, design, first, last) in enumerate(specs):
        blocks = [j * n_lags + np.arange(first[j], last[j]) for j in range(c)]
        single = RowProblem(gram, cross[row], float(yy[row]), n, blocks)
        kernels = design_kernels(design, row, c)
        x = np.concatenate([slots[a, :, 0]]
                           + [slots[a, j, 1:1 + k.n_coordinates] for j, k in enumerate(kernels)])
        value, g = single.objective(kernels, x)
        assert f["value"][a] == pytest.approx(value, rel=1e-11)
        mine = single.slots(kernels, g)[0]
        np.testing.assert_allclose(mine, grad[a][:, : mine.shape[1]], rtol=1e-8, atol=1e-8)
        assert not grad[a][:, mine.shape[1]:].any()


@pytest.mark.parametrize("start_scale, start_tau", [(0.0, 1.0), (-8.0, 1.0), (8.0, -0.6)])
def test_newton_reaches_the_optimum_scipy_finds(start_scale, start_tau):
    """From the prior's middle and from starts far out (every scale e^8 too small or too
    large, where the first Newton steps overshoot and the trust radius must shrink), the
    optimizer ends at least as low as L-BFGS-B run to tight tolerances, within its stopping
    rule (a predicted further decrease below DECREMENT_TOL; from far out the last steps'
    quadratic model is less exact, so three times that)."""
    rng = np.random.default_rng(3)
    c, n_lags = 3, 6
    phi, y = _regression_problem(rng, n=150, c=c, n_lags=n_lags)
    problem = RowProblem(phi.T @ phi, phi.T @ y, float(y @ y), y.size,
                         _blocks(c, n_lags, [1] * c))
    kernels = [get_kernel("dc")] * c
    spread = 1.0
    start = np.concatenate([np.full(c, start_scale), np.tile([start_tau, 0.2], c)])
    fit = problem.optimize(kernels, start, spread)
    assert fit.converged and fit.n_free == 2 * c + c + 1

    bounds = ([(-30.0, 30.0)] * c + [(-30.0, 30.0)]
              + [b for _ in range(c) for b in kernels[0].bounds(n_lags)])

    def total(z):  # z = [log λ (c), μ, η (2c)], the same criterion built independently
        x = np.concatenate([z[:c], z[c + 1:]])
        value, grad = problem.objective(kernels, x)
        dev = (z[:c] - z[c]) / spread
        g = np.concatenate([grad[:c] + 2 * dev / spread, [-2 * dev.sum() / spread],
                            grad[c:]])
        return value + dev @ dev, g

    best = minimize(total, np.concatenate([np.zeros(c), [0.0], np.tile([1.0, 0.2], c)]),
                    jac=True, method="L-BFGS-B", bounds=bounds,
                    options={"ftol": 1e-13, "gtol": 1e-9, "maxiter": 2000})
    ours = fit.objective - y.size * LOG_2PI_1 + fit.penalty
    assert ours <= best.fun + (1.0 if start_scale == 0.0 else 3.0) * DECREMENT_TOL


def _three_channels(n: int, seed: int) -> np.ndarray:
    """x0 driven strongly by x1 at lag 1 and not at all by x2; x1, x2 own AR(1)s."""
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 3))
    w = rng.standard_normal((n, 3))
    for t in range(1, n):
        x[t, 0] = 0.5 * x[t - 1, 0] + 0.9 * x[t - 1, 1] + w[t, 0]
        x[t, 1] = 0.7 * x[t - 1, 1] + w[t, 1]
        x[t, 2] = -0.6 * x[t - 1, 2] + w[t, 2]
    return x - x.mean(axis=0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_scaled_start_follows_the_data_and_reaches_the_same_optimum(seed):
    """The optimizer's start takes each block's scale from a short least-squares fit: the
    real loop (x1 -> x0) starts far above the absent one (x2 -> x0); with the hyperprior
    no scale starts more than START_SPREADS of its standard deviations below the row's
    mean; and Newton from it ends where Newton from the fixed prior ends (a unimodal
    problem)."""
    fit = fit_regularized([_three_channels(3000, seed)], 10, n_pilot=1, kernel="tc-dc",
                          delay="none")
    tuner = fit.tuner()
    slots = tuner.slots
    scaled = tuner.start(0, "tc-dc", scaled=True)
    fixed = tuner.start(0, "tc-dc")
    log_scale = scaled[:-1].reshape(3, slots)[:, 0]
    spread, tuner.spread = tuner.spread, None
    raw = tuner.start(0, "tc-dc", scaled=True)[:-1].reshape(3, slots)[:, 0]
    tuner.spread = spread
    assert raw[1] - raw[2] > math.log(100.0)
    floor = raw.mean() - START_SPREADS * spread
    assert raw[2] < floor
    np.testing.assert_allclose(log_scale, np.maximum(raw, floor), rtol=0, atol=1e-12)
    assert log_scale[1] > log_scale[2]
    # the fixed prior gives both other channels the same scale
    assert fixed[:-1].reshape(3, slots)[1, 0] == fixed[:-1].reshape(3, slots)[2, 0]
    key = [(0, "tc-dc", 1, 10)]
    from_scaled = tuner.optimize(key, [scaled])[0]
    from_fixed = tuner.optimize(key, [fixed])[0]
    assert from_scaled.converged and from_fixed.converged
    assert from_scaled.criterion == pytest.approx(from_fixed.criterion, abs=1e-2)
    np.testing.assert_allclose(from_scaled.mean, from_fixed.mean, rtol=0, atol=1e-3)


def test_lagged_gram_matches_the_explicit_regression_and_least_squares():
    rng = np.random.default_rng(5)
    segments = [rng.standard_normal((60, 3)), rng.standard_normal((45, 3))]
    n_lags = 6
    blocks, n_rows = lagged_gram(segments, n_lags)
    z = np.vstack([np.hstack([s[n_lags - k: s.shape[0] - k] for k in range(n_lags + 1)])
                   for s in segments])
    assert n_rows == z.shape[0] == 60 + 45 - 2 * n_lags
    expected = (z.T @ z).reshape(n_lags + 1, 3, n_lags + 1, 3).transpose(0, 2, 1, 3)
    np.testing.assert_allclose(blocks, expected, atol=1e-12)
    gram, cross = regression(blocks)
    # channel-major columns: channel j, lag k at j L + k - 1
    phi = np.column_stack([z[:, k * 3 + j] for j in range(3) for k in range(1, n_lags + 1)])
    np.testing.assert_allclose(gram, phi.T @ phi, atol=1e-12)
    np.testing.assert_allclose(cross, (phi.T @ z[:, :3]).T, atol=1e-12)
    ls = residual_covariances(qr_r(lagged_design(segments, n_lags)), 3, n_rows)
    np.testing.assert_allclose(least_squares_sigmas(blocks, n_lags, n_rows), ls, atol=1e-12)
    # two of the channels as outputs, the third an input at lags 0..L-1
    g2, c2 = regression_columns(blocks, 2)
    phi2 = np.column_stack([z[:, k * 3 + j] for j in range(2) for k in range(1, n_lags + 1)]
                           + [z[:, k * 3 + 2] for k in range(n_lags)])
    np.testing.assert_allclose(g2, phi2.T @ phi2, atol=1e-12)
    np.testing.assert_allclose(c2, (phi2.T @ z[:, :2]).T, atol=1e-12)


def _two_by_two() -> ARProcess:
    coefs = np.array([[[0.5, 0.3], [-0.2, 0.6]], [[-0.25, 0.0], [0.1, -0.2]]])
    return ARProcess.from_coefficients(coefs, [[1.0, 0.2], [0.2, 0.5]], 0.05,
                                       channels=["u", "a"], pilot=["u"], aircraft=["a"])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_posterior_mean_converges_to_the_true_process(seed):
    truth = _two_by_two()
    errors = []
    for n in (500, 20000):
        data = truth.simulate(n, seed=seed).data
        fit = fit_regularized([data - data.mean(axis=0)], 8, n_pilot=1, kernel="tc",
                              delay="none")
        est = np.zeros((8, 2, 2))
        est[:2] = truth.coefficients
        errors.append(np.linalg.norm(fit.coefficients - est))
        if n == 20000:
            np.testing.assert_allclose(fit.sigma, truth.noise_covariance, rtol=0.05, atol=0.02)
    assert errors[1] < 0.05
    assert errors[1] < 0.35 * errors[0]


def _arx(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x(t) = A(1) x(t-1) + B(0) u(t) + B(1) u(t-1) + w(t), u a known AR(1) input."""
    rng = np.random.default_rng(seed)
    a1 = np.array([[0.6, 0.2], [-0.3, 0.5]])
    b = np.array([[[0.8], [0.0]], [[0.3], [-0.5]]])           # B(0), B(1): (2, d, m)
    u = np.zeros((n, 1))
    e = rng.standard_normal((n, 1))
    for t in range(1, n):
        u[t] = 0.7 * u[t - 1] + e[t]
    x = np.zeros((n, 2))
    w = rng.standard_normal((n, 2)) * [0.5, 0.4]
    for t in range(1, n):
        x[t] = a1 @ x[t - 1] + b[0] @ u[t] + b[1] @ u[t - 1] + w[t]
    return x - x.mean(axis=0), u - u.mean(axis=0), a1, b


@pytest.mark.parametrize("seed", [0, 1])
def test_exogenous_posterior_mean_converges_to_the_true_arx(seed):
    errors = []
    for n in (400, 20000):
        x, u, a1, b = _arx(n, seed)
        fit = fit_regularized([x], 6, n_pilot=1, kernel="tc", delay="none", exogenous=[u])
        assert fit.exogenous.shape == (6, 2, 1) and fit.coefficients.shape == (6, 2, 2)
        truth_a = np.zeros((6, 2, 2))
        truth_a[0] = a1
        truth_b = np.zeros((6, 2, 1))
        truth_b[:2] = b
        errors.append(np.linalg.norm(fit.coefficients - truth_a)
                      + np.linalg.norm(fit.exogenous - truth_b))
    assert errors[1] < 0.05
    assert errors[1] < 0.35 * errors[0]


def test_exogenous_fit_agrees_with_least_squares_on_a_long_record():
    x, u, _, _ = _arx(30000, 5)
    n_lags = 4
    fit = fit_regularized([x], n_lags, n_pilot=1, kernel="tc-dc", delay="none", exogenous=[u])
    # least squares on the same regression: x(t) on x(t-1..L), u(t..t-L+1), t = L..N-1
    rows = np.arange(n_lags, x.shape[0])
    phi = np.column_stack([x[rows - k] for k in range(1, n_lags + 1)]
                          + [u[rows - k] for k in range(n_lags)])
    beta = np.linalg.lstsq(phi, x[rows], rcond=None)[0]
    ls_a = beta[: 2 * n_lags].reshape(n_lags, 2, 2).transpose(0, 2, 1)
    ls_b = beta[2 * n_lags:].reshape(n_lags, 1, 2).transpose(0, 2, 1)
    np.testing.assert_allclose(fit.coefficients, ls_a, atol=0.02)
    np.testing.assert_allclose(fit.exogenous, ls_b, atol=0.02)
    resid = x[rows] - phi @ beta
    np.testing.assert_allclose(fit.sigma, resid.T @ resid / rows.size, rtol=0.02)


def test_rows_restricts_the_fit_and_reports_the_others_as_nan(small_process):
    data = small_process.simulate(1500, seed=6).data
    seg = [data - data.mean(axis=0)]
    full = fit_regularized(seg, 6, n_pilot=1, delay="none")
    part = fit_regularized(seg, 6, n_pilot=1, delay="none", rows=[0])
    assert part.fitted == (0,) and len(part.rows) == 1
    np.testing.assert_allclose(part.coefficients[:, 0], full.coefficients[:, 0], rtol=1e-9)
    assert np.all(np.isnan(part.coefficients[:, 1:])) and np.isnan(part.sigma[1, 1])
    assert part.sigma[0, 0] == pytest.approx(full.sigma[0, 0], rel=1e-9)
    d = part.to_dict(["u", "a", "b"])
    assert d["fitted_rows"] == ["u"] and len(d["rows"]) == 1


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"exogenous": [np.zeros((10, 1))]}, "aligned with its segment"),
        ({"exogenous": [np.ones((300, 1)), np.ones((300, 1))]}, "one input array per"),
        ({"rows": [0, 0]}, "distinct row indices"),
        ({"rows": [5]}, "distinct row indices"),
        ({"kernel": "gaussian"}, "kernel must be one of"),
    ],
)
def test_bad_fit_arguments_are_one_line_errors(small_process, kwargs, match):
    data = small_process.simulate(300, seed=0).data
    with pytest.raises(SettingError, match=match):
        fit_regularized([data - data.mean(axis=0)], 4, n_pilot=1, **kwargs)


def test_delay_is_found_by_the_evidence():
    """A pilot row answering the aircraft channel after 4 samples: the profile over delays
    puts the best candidate at delay 4 (its first lag) on a long record."""
    rng = np.random.default_rng(2)
    n = 8000
    a = np.zeros(n)
    p = np.zeros(n)
    for t in range(1, n):
        a[t] = 0.9 * a[t - 1] + 0.3 * p[t - 1] + rng.standard_normal()
        p[t] = 0.5 * p[t - 1] + (-0.6 * a[t - 4] if t >= 4 else 0.0) + rng.standard_normal()
    x = np.column_stack([p, a])
    fit = fit_regularized([x - x.mean(axis=0)], 12, n_pilot=1)
    assert fit.delays[0] == 4
    assert fit.mixtures[0][0].weight > 0.5


def test_regularized_through_identify_reports_its_priors(small_process):
    record = small_process.simulate(1500, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a stable, converged fit warns about nothing
        res = identify(record, method="regularized", lag_window=12, kernel="auto")
    reg = res.regularization
    assert res.method == "regularized" and res.order == 12 and res.max_order == 12
    assert set(reg.kernels) <= set(ROW_DESIGNS) and len(reg.rows) == 3
    assert reg.delays[1:] == (1, 1)  # aircraft rows keep lag 1
    assert np.all(reg.effective_parameters > 0) and np.all(reg.effective_parameters < 36)
    d = res.to_dict()
    lsq = identify(record, max_order=12).to_dict()
    assert set(d) == set(lsq)  # the same keys for every method
    assert lsq["regularization"] is None
    row = d["regularization"]["rows"][0]
    assert row["kernel"] in ROW_DESIGNS and set(row["hyperparameters"]) == {"u", "a", "b"}
    assert {"scale", "tau_samples", "alpha"} <= set(row["hyperparameters"]["a"])
    assert row["candidates"]["kernel"].keys() == set(ROW_DESIGNS)
    assert 1 <= row["window_lags"] <= 12
    assert d["regularization"]["effective_parameters"] == pytest.approx(
        reg.effective_parameters.sum())
    assert len(d["ar_coefficients"]) == 12 and len(d["criteria"]["aic"]) == 13
    text = res.summary()
    assert "regularized, lag window 12" in text and "effective parameters" in text
    refit = res.refit(method="least-squares")
    assert refit.method == "least-squares" and refit.regularization is None


@pytest.mark.parametrize(
    ("settings", "match"),
    [
        ({"kernel": "gaussian"}, "kernel must be one of"),
        ({"order": 3}, "does not apply to method='regularized'"),
        ({"lag_window": 0}, "lag_window must be an integer >= 1"),
        ({"lag_window": 5, "max_order": 8}, "must not exceed lag_window=5"),
        ({"delay": "late"}, "delay must be 'auto', 'none'"),
        ({"delay": 50, "lag_window": 10}, "delay=50 must not exceed lag_window=10"),
        ({"scale_spread": -1.0}, "scale_spread must be a positive number"),
    ],
)
def test_bad_settings_are_one_line_errors(small_process, settings, match):
    record = small_process.simulate(300, seed=0)
    with pytest.raises(SettingError, match=match):
        identify(record, method="regularized", **settings)


def test_too_short_a_record_for_the_lag_window(small_process):
    record = small_process.simulate(100, seed=0)
    with pytest.raises(ValueError, match=r"too few|needs more than"):
        identify(record, method="regularized", lag_window=40)


def test_unstable_fit_warns():
    explosive = ARProcess.from_coefficients(
        [[[1.03, 0.0], [0.2, 0.5]]], np.eye(2), 0.1, channels=["p", "a"], pilot=["p"],
        aircraft=["a"],
    )
    record = explosive.simulate(300, seed=2, initial="zero")
    with pytest.warns(UserWarning, match="regularized model is unstable"):
        res = identify(record, method="regularized", lag_window=4, delay="none")
    assert not res.process.is_stable


def test_the_tuning_runs_on_one_blas_thread_whatever_the_caller_set(monkeypatch):
    """A direct call of fit_regularized with BLAS on two threads tunes on one: the rows'
    matrices are small whatever the record length, and two threads made the tuning 2.5x
    slower on two cores."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from pilotid.identification import tuning

    seen: list[set[int]] = []
    original = tuning.Tuner.tune

    def tune(self, *args, **kwargs):
        seen.append({i["num_threads"] for i in threadpoolctl.threadpool_info()
                     if i["user_api"] == "blas"})
        return original(self, *args, **kwargs)

    monkeypatch.setattr(tuning.Tuner, "tune", tune)
    with threadpoolctl.threadpool_limits(2, user_api="blas"):
        outside = {i["num_threads"] for i in threadpoolctl.threadpool_info()
                   if i["user_api"] == "blas"}
        fit_regularized([_three_channels(400, 0)], 5, n_pilot=1, delay="none")
    assert seen and all(s == {1} for s in seen)
    if outside != {2}:
        pytest.skip(f"BLAS would not take two threads here ({outside})")


@pytest.mark.parametrize("dt, warns", [(0.01, True), (0.02, True), (0.052, False)])
def test_a_delay_search_shorter_than_a_human_delay_warns(dt, warns):
    """The pilot rows search delays up to MAX_DELAY samples: at 100 or 50 Hz that ends
    before a human operator's 0.2-0.3 s, and the fit says so; at the approach's 0.052 s
    (0.52 s) it does not.  A fixed delay is the user's choice and does not warn."""
    process = ARProcess.from_coefficients(
        [[[0.5, 0.3], [0.0, 0.7]]], np.eye(2), dt, channels=["p", "a"], pilot=["p"],
        aircraft=["a"])
    record = process.simulate(600, seed=1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        identify(record, method="regularized", lag_window=15)
        identify(record, method="regularized", lag_window=15, delay=2)
    short = [w for w in caught if "search delays up to" in str(w.message)]
    assert len(short) == (1 if warns else 0)
    if warns:
        assert f"at dt = {dt:g} s" in str(short[0].message)
        assert f"({10 * dt:.2f} s)" in str(short[0].message)
