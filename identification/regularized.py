"""Regularized multivariate AR(X): every row a kernel-regularized ARX regression tuned by
empirical Bayes.

Each channel i of ``x(t) = Σ_{k=1..L} A(k) x(t-k) + Σ_{k=0..L-1} B(k) u(t-k) + w(t)``
(pilot and aircraft rows alike; ``u`` optional known inputs, e.g. forcing functions) is
regressed on every channel at lags 1..L (the lag window) and on every input at lags
0..L-1 with a Gaussian prior on its coefficients, as in regularized ARX (Chen, Ohlsson
and Ljung, Automatica 48 (2012); Pillonetto, Dinuzzo, Chen, De Nicolao and Ljung,
Automatica 50 (2014); MATLAB's ``arxRegul``):

- **Kernels.**  Input channel j's coefficients in row i have the prior covariance
  ``σ_i² λ_ij K(η_ij)`` (:mod:`pilotid.identification.kernels`): its own scale λ_ij and
  decay (and correlation, for DC).  Channels are standardized by their rms first, so the
  prior is scaled by the channel variances.  The default design ``"tc-dc"`` puts TC (the
  literature's default for impulse responses: smooth, exponentially decaying) on the lags
  of the *other* channels and DC on the row's *own* lags: those are the autoregressive
  polynomial, which for a pilot (a lag times a lightly damped neuromuscular mode,
  ``2.07, -1.62, 0.44, 0, …`` for the scripted pilot) alternates in sign, which TC's
  positive correlation of neighbouring lags rules out and DC's ρ (free in (-1, 1); TC is
  DC with ``ρ = √α``) allows.  On configuration II (30 seeds not used by the benchmark)
  it lowered the pedal loop's error from 0.76 to 0.65 dB at N = 6000 and from 0.57 to
  0.40 dB at 12000 and changed no other loop beyond its spread.  ``"tc"``, ``"dc"``,
  ``"di"`` and ``"ss"`` use one kernel everywhere; ``"auto"`` fits every design and
  takes the lowest ABIC per row.
- **Hyperprior on the scales.**  The log scales of a row's inputs are tied loosely to a
  common value: ``log λ_ij ~ N(μ_i, s²)`` with μ_i free and ``s = scale_spread`` (default
  1).  Pure type-II maximum likelihood with a free scale per input is automatic relevance
  determination, which switches off an input whose contribution to the one-step
  prediction is small (λ → 0) even where its loop is real: on configuration II it removed
  the wheel's sideslip loop (error 100 dB, a band of zero width).  ``scale_spread=None``
  gives that pure ML-II.
- **Type-II ML (MAP-II).**  The hyperparameters of each row maximize its marginal
  likelihood times the hyperprior (:mod:`pilotid.identification.evidence`: Newton's method
  with the exact Hessian, in log coordinates).
- **Delay and window** (:mod:`pilotid.identification.tuning`).  With ``delay="auto"``
  the aircraft inputs of each pilot row start at a lag δ chosen by the evidence among
  1..:data:`MAX_DELAY` (the kernel's first lag is then δ): a pilot responds after an
  effective delay of a few samples, which no kernel decaying from lag 1 describes.  The
  delay is profiled, not re-optimized for every candidate: the evidence of every δ is
  evaluated at the hyperparameters of the current optimum (one Cholesky factor each), a
  δ that beats the optimum there is re-optimized from it, until none does.  Each aircraft
  row's window (its last lag) is chosen the same way among 15, 20, … L lags; pilot rows
  take 15 (their evidence is flat over the windows).  Aircraft rows keep lag 1 for the
  pilot inputs (the controls act over the next interval); an integer ``delay`` applies to
  the pilot rows the same way.
- **Model averaging.**  The delays of a row within ``DELAY_MARGIN`` (14) ABIC units of
  the best at its hyperparameters (:mod:`~pilotid.identification.tuning`) are averaged
  with the optimized ones, with weights ``exp(-ABIC/2)`` normalized (uniform prior over the
  delays; Bayesian model averaging, Hoeting, Madigan, Raftery and Volinsky, Statistical
  Science 14 (1999); Akaike, "Likelihood and the Bayes procedure" (1980) reads
  ``exp(-ABIC/2)`` as the likelihood of a Bayesian model), ABIC being ``-2 log ML - 2 log
  p(hyperparameters) + 2 × (free hyperparameters)``; a candidate evaluated at another's
  hyperparameters enters with that (lower) evidence.  Candidates with weights below
  :data:`~pilotid.identification.tuning.MIN_WEIGHT` are dropped.
- **Estimates.**  The coefficients are the (model-averaged) posterior means.  The
  innovation covariance is the residual covariance of those coefficients, element ij
  divided by ``N - (df_i + df_j)/2`` with df the effective numbers of parameters
  ``tr(H⁻¹ G)`` (model-averaged).
- **Rows.**  ``rows`` restricts the fit to some rows (e.g. the pilot rows when an
  aircraft channel has no innovation of its own); the other rows' coefficients and
  innovation covariance are NaN.

Everything is computed from one lagged Gram matrix (:mod:`pilotid.identification.gram`),
so a hyperparameter evaluation costs O((dW)³) whatever the record length, and the rows'
problems are solved in batches (:class:`~pilotid.identification.evidence.RowBatch`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pilotid.identification.errors import SettingError
from pilotid.identification.evidence import RowBatch, RowFit
from pilotid.identification.gram import lagged_gram, least_squares_sigmas, regression_columns
from pilotid.identification.posterior import CoefficientPosterior
from pilotid.identification.threads import blas_threads
from pilotid.identification.tuning import (
    MAX_DELAY,
    ROW_DESIGNS,
    Candidate,
    Tuner,
    average,
    design_kernels,
)

__all__ = [
    "DEFAULT_KERNEL",
    "DEFAULT_LAG_WINDOW",
    "DEFAULT_SCALE_SPREAD",
    "DELAY_CHOICES",
    "KERNEL_CHOICES",
    "MAX_DELAY",
    "ROW_DESIGNS",
    "Candidate",
    "RegularizedFit",
    "fit_regularized",
]

DEFAULT_LAG_WINDOW = 30
"""Lags of the regularized model: 30 × 0.052 s = 1.56 s, the pilot's effective delay
(searched up to :data:`MAX_DELAY` = 0.52 s) with its lead-lag and neuromuscular dynamics
behind it, and more than the AR terms a lightly damped Dutch roll needs.  The kernels'
fitted decay makes a longer window cost time rather than accuracy: on configuration II
(30 seeds not used by the benchmark, N = 1200-12000) windows of 20, 25 and 30 lags gave
the same errors within their spread except the wheel's sideslip loop, 1.73 dB at 12000
with 30 lags against 1.84 (25) and 1.96 (20)."""

DEFAULT_SCALE_SPREAD = 1.0
"""Standard deviation of ``log λ`` of a row's inputs about their common value."""

DEFAULT_KERNEL = "tc-dc"
"""The default design (see the module docstring)."""

KERNEL_CHOICES: tuple[str, ...] = ("auto", *ROW_DESIGNS)
"""``kernel`` settings: one design for every row, or ``"auto"`` (per row, lowest ABIC)."""

DELAY_CHOICES = ("auto", "none")
"""``delay`` settings besides a whole number of samples (``"none"``: 1, no delay)."""

MAX_HYPER_SD = 2.0
"""Largest standard deviation of a free log hyperparameter in the Laplace draws."""

LAPLACE_MIN_WEIGHT = 0.05
"""Smallest weight of a candidate whose hyperparameters get Laplace draws for the bands."""

@dataclass(frozen=True, eq=False)
class RegularizedFit:
    """The regularized model: coefficients, innovation covariance and the tuned priors.

    Attributes
    ----------
    coefficients : array, shape (L, d, d)
        Posterior means ``A(1..L)`` in physical units (NaN in rows not fitted).
    sigma : array, shape (d, d)
        Innovation covariance from the residuals (NaN in rows not fitted).
    exogenous : array, shape (L, d, m)
        Posterior means ``B(0..L-1)`` of the known inputs (``m = 0`` without any).
    rows : tuple of RowFit
        The best (lowest-ABIC) prior and its posterior of each fitted row (standardized).
    delays : tuple of int
        First lag of each fitted row's aircraft inputs in the best candidate.
    mixtures : tuple of tuple of Candidate
        Per fitted row, the candidates averaged.
    candidates : tuple of dict
        Per fitted row, the ABIC of every design and every delay optimized, as
        ``{"kernel": {...}, "delay": {...}}``.
    fitted : tuple of int
        The rows fitted (all of them unless ``rows`` was given).
    scales : array, shape (d,)
        Channel rms used for standardization.
    input_scales : array, shape (m,)
        Input rms used for standardization.
    n_lags : int
    n_rows : int
        Regression rows.
    kernel_setting : str
    scale_spread : float or None
    least_squares_sigmas : array, shape (K + 1, d, d)
        Least-squares innovation covariances of orders 0..K on the same rows (no inputs).
    n_pilot : int
    statistics : tuple of arrays
        ``(G, b, yy)`` of the standardized regression (for the hyperparameters' Laplace
        approximation in :meth:`posterior`).
    """

    coefficients: NDArray[np.float64]
    sigma: NDArray[np.float64]
    exogenous: NDArray[np.float64]
    rows: tuple[RowFit, ...]
    delays: tuple[int, ...]
    mixtures: tuple[tuple[Candidate, ...], ...]
    candidates: tuple[dict[str, dict[str, float]], ...]
    fitted: tuple[int, ...]
    scales: NDArray[np.float64]
    input_scales: NDArray[np.float64]
    n_lags: int
    n_rows: int
    kernel_setting: str
    scale_spread: float | None
    least_squares_sigmas: NDArray[np.float64] = field(repr=False)
    n_pilot: int = 0
    statistics: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = (
        field(default=None, repr=False))

    @property
    def kernels(self) -> tuple[str, ...]:
        """The kernel design of each fitted row."""
        return tuple(r.kernel for r in self.rows)

    @property
    def n_inputs(self) -> int:
        """m, the known inputs."""
        return int(self.exogenous.shape[2])

    @property
    def effective_parameters(self) -> NDArray[np.float64]:
        """``tr(H⁻¹ G)`` of each fitted row (model-averaged)."""
        return np.array([sum(c.weight * c.fit.effective_parameters for c in mix)
                         for mix in self.mixtures])

    @property
    def log_marginal_likelihood(self) -> NDArray[np.float64]:
        """``log p(y_i | λ̂, η̂)`` of each fitted row for the data in their own units."""
        return np.array([
            -0.5 * r.objective - self.n_rows * math.log(self.scales[i])
            for i, r in zip(self.fitted, self.rows, strict=True)
        ])

    def posterior(self, n_hyper: int = 0, rng: np.random.Generator | None = None
                  ) -> CoefficientPosterior:
        """The joint posterior of the coefficients and Σ (for bands).

        Parameters
        ----------
        n_hyper : int
            With ``n_hyper > 0`` each candidate's hyperparameters are not taken as known
            but drawn ``n_hyper`` times (in proportion to the candidate's weight, at least
            two) from a Laplace approximation of their posterior, ``N(ẑ, 2 ∇²f⁻¹)`` with f
            the minimized ``-2 log ML - 2 log p(hyper)`` in the free log coordinates (its
            exact Hessian at the optimum; coordinates at a bound stay there, and no
            direction is given a standard deviation above :data:`MAX_HYPER_SD`), and the
            posterior becomes the mixture over those draws (MacKay, "Bayesian
            interpolation", Neural Computation 4 (1992)).  Empirical Bayes alone
            understates the uncertainty of loops the evidence barely constrains.
        rng : numpy.random.Generator, optional
        """
        df = float(self.effective_parameters.mean())
        d = self.coefficients.shape[1]
        rows: list[tuple[tuple[RowFit, float], ...] | None] = [None] * d
        rng = np.random.default_rng() if rng is None else rng
        with blas_threads(0):   # the rows' factors at the draws: the tuning's small work
            for i, mix in zip(self.fitted, self.mixtures, strict=True):
                parts: list[tuple[RowFit, float]] = []
                for c in mix:
                    if n_hyper > 0 and c.weight >= LAPLACE_MIN_WEIGHT:
                        parts.extend(self._hyper_draws(
                            i, c, max(2, round(n_hyper * c.weight)), rng))
                    else:
                        parts.append((c.fit, c.weight))
                rows[i] = tuple(parts)
        return CoefficientPosterior(
            rows=tuple(rows), scales=self.scales, input_scales=self.input_scales,
            n_lags=self.n_lags, sigma=self.sigma, dof=max(self.n_rows - df, d + 3.0),
        )

    def tuner(self) -> Tuner:
        """The row problems of this fit (for re-evaluating candidates)."""
        assert self.statistics is not None
        gram, cross, yy = self.statistics
        d = self.coefficients.shape[1]
        return Tuner(gram, cross, yy, self.n_rows, d=d, m=self.n_inputs, n_lags=self.n_lags,
                     n_pilot=self.n_pilot, spread=self.scale_spread, noise=np.ones(d))

    def _hyper_draws(self, i: int, cand: Candidate, n_hyper: int, rng: np.random.Generator
                     ) -> list[tuple[RowFit, float]]:
        """Posteriors at ``n_hyper`` Laplace draws of a candidate's hyperparameters."""
        row = cand.fit
        if row.hessian.size == 0 or self.statistics is None:
            return [(row, cand.weight)]
        key = (i, cand.design, cand.delay, cand.window or self.n_lags)
        batch = self.tuner().batch([key])
        lo3, hi3 = batch.bounds()
        c, slots = batch.c, batch.slots
        lo = np.append(lo3.ravel(), -np.inf)
        hi = np.append(hi3.ravel(), np.inf)
        usable = np.append(batch.valid.ravel(), self.scale_spread is not None)
        z0 = row.free
        step = 1e-3
        inner = np.flatnonzero(usable & (z0 > lo + step) & (z0 < hi - step))
        if not inner.size:
            return [(row, cand.weight)]
        hess = row.hessian[np.ix_(inner, inner)]
        w, v = np.linalg.eigh(0.5 * (hess + hess.T))
        w = np.maximum(w, 2.0 / MAX_HYPER_SD**2)
        factor = v * np.sqrt(2.0 / w)                    # cov = 2 H⁻¹ = F Fᵀ
        z = np.repeat(z0[None], n_hyper, axis=0)
        z[:, inner] += rng.standard_normal((n_hyper, inner.size)) @ factor.T
        z = np.clip(z, lo, hi)
        big = RowBatch(*_batch_args(batch, n_hyper))
        big.columns = batch.columns    # report the regression's columns
        f = big.factor(z[:, :-1].reshape(n_hyper, c, slots), order=0)
        posts = big.fits(f, [cand.design] * n_hyper, n_free=[row.n_free] * n_hyper,
                         penalty=np.full(n_hyper, row.penalty), free=z, hessian=None,
                         converged=np.ones(n_hyper, dtype=bool))
        return [(p if ok else row, cand.weight / n_hyper)
                for p, ok in zip(posts, f["ok"], strict=True)]

    def to_dict(self, channels: Sequence[str], inputs: Sequence[str] | None = None
                ) -> dict[str, Any]:
        """JSON form: settings, and per row its kernel, delay, hyperparameters and evidence.

        ``channels`` names the d modelled channels, ``inputs`` the m known inputs
        (default ``u1 … um``).
        """
        d = self.coefficients.shape[1]
        names = [*channels, *(inputs or [f"u{k + 1}" for k in range(self.n_inputs)])]
        lml = self.log_marginal_likelihood
        out_rows = []
        for pos, (i, row) in enumerate(zip(self.fitted, self.rows, strict=True)):
            best = self.mixtures[pos][0]
            kernels = design_kernels(best.design, i, d + self.n_inputs)
            hyper = {}
            for j, (source, kernel) in enumerate(zip(names, kernels, strict=True)):
                entry: dict[str, Any] = {"kernel": kernel.name,
                                         "scale": math.exp(float(row.log_scale[j]))}
                for k, coord in enumerate(kernel.coordinates):
                    value = float(row.coordinates[j, k])
                    if coord == "log_tau":
                        entry["tau_samples"] = math.exp(value)
                        entry["alpha"] = math.exp(-math.exp(-value))
                    else:
                        entry["rho"] = math.tanh(value)
                hyper[source] = entry
            out_rows.append({
                "channel": channels[i],
                "kernel": row.kernel,
                "delay_samples": int(self.delays[pos]),
                "window_lags": int(best.window or self.n_lags),
                "log_marginal_likelihood": float(lml[pos]),
                "abic": float(row.criterion + 2.0 * self.n_rows * math.log(self.scales[i])),
                "effective_parameters": float(self.effective_parameters[pos]),
                "model_average": [
                    {"kernel": c.design, "delay_samples": int(c.delay),
                     "window_lags": int(c.window or self.n_lags), "weight": float(c.weight)}
                    for c in self.mixtures[pos]
                ],
                "noise_variance": float(row.sigma2 * self.scales[i] ** 2),
                "hyperparameters": hyper,
                "candidates": {
                    what: {str(k): float(v) for k, v in values.items()}
                    for what, values in self.candidates[pos].items()
                },
                "converged": bool(row.converged),
            })
        return {
            "lag_window": self.n_lags,
            "kernel_setting": self.kernel_setting,
            "scale_spread": self.scale_spread,
            "n_rows": self.n_rows,
            "inputs": list(names[d:]),
            "fitted_rows": [channels[i] for i in self.fitted],
            "effective_parameters": float(self.effective_parameters.sum()),
            "log_marginal_likelihood": float(lml.sum()),
            "rows": out_rows,
        }


# -- the whole model ----------------------------------------------------------------------
def _batch_args(batch: RowBatch, copies: int) -> tuple[Any, ...]:
    """Constructor arguments of a batch of ``copies`` of a one-problem batch."""
    cols = batch.columns.ravel()
    real = cols >= 0
    n = int(batch.n_rows)
    gram = np.zeros((cols.size, cols.size))
    gram[np.ix_(real, real)] = batch.gram[np.ix_(real, real)]
    idx = np.arange(cols.size).reshape(batch.columns.shape)
    idx = np.where(batch.columns >= 0, idx, -1)
    return (gram, np.repeat(batch.cross, copies, axis=0), np.repeat(batch.yy, copies), n,
            idx, np.repeat(batch.first, copies, axis=0), batch.kernels * copies, None,
            None, batch.slots)


def _check_setting(kernel: str, delay: int | str, spread: float | None, n_lags: int) -> None:
    if kernel not in KERNEL_CHOICES:
        raise SettingError(
            f"kernel must be one of {', '.join(map(repr, KERNEL_CHOICES))}; got {kernel!r}"
        )
    if isinstance(delay, str):
        if delay not in DELAY_CHOICES:
            raise SettingError(
                f"delay must be 'auto', 'none' or a whole number of samples 1..lag_window; "
                f"got {delay!r}"
            )
    elif not 1 <= int(delay) <= n_lags:
        raise SettingError(f"delay must be between 1 and lag_window={n_lags}; got {delay!r}")
    if spread is not None and not (math.isfinite(spread) and spread > 0):
        raise SettingError(f"scale_spread must be a positive number or None; got {spread!r}")


def _check_inputs(segments: Sequence[NDArray[np.float64]],
                  exogenous: Sequence[NDArray[np.float64]] | None) -> list[NDArray[np.float64]]:
    if exogenous is None:
        return []
    if len(exogenous) != len(segments):
        raise SettingError(
            f"exogenous must hold one input array per record segment: got {len(exogenous)} "
            f"for {len(segments)} segments"
        )
    out = []
    for r, (s, u) in enumerate(zip(segments, exogenous, strict=True)):
        u = np.asarray(u, dtype=float)
        if u.ndim == 1:
            u = u[:, None]
        if u.ndim != 2 or u.shape[0] != s.shape[0]:
            raise SettingError(
                f"exogenous[{r}] must be an (n_samples, m) array aligned with its segment "
                f"({s.shape[0]} samples); got shape {np.shape(exogenous[r])}"
            )
        if not np.all(np.isfinite(u)):
            raise SettingError(f"exogenous[{r}] holds NaN or infinite values")
        out.append(u)
    widths = {u.shape[1] for u in out}
    if len(widths) != 1:
        raise SettingError(f"every exogenous array needs the same inputs; got widths {widths}")
    return out


def _check_rows(rows: Sequence[int] | None, d: int) -> tuple[int, ...]:
    if rows is None:
        return tuple(range(d))
    picked = sorted({int(r) for r in rows})
    if not picked or picked[0] < 0 or picked[-1] >= d or len(picked) != len(list(rows)):
        raise SettingError(
            f"rows must be distinct row indices 0..{d - 1} (at least one); got {list(rows)!r}"
        )
    return tuple(picked)


def fit_regularized(
    segments: Sequence[NDArray[np.float64]],
    n_lags: int,
    *,
    n_pilot: int,
    kernel: str = DEFAULT_KERNEL,
    delay: int | str = "auto",
    scale_spread: float | None = DEFAULT_SCALE_SPREAD,
    max_order: int | None = None,
    exogenous: Sequence[NDArray[np.float64]] | None = None,
    rows: Sequence[int] | None = None,
) -> RegularizedFit:
    """Fit the regularized VAR (or VARX) to demeaned records (see the module docstring).

    Parameters
    ----------
    segments : sequence of arrays, each (n_samples_r, d)
        Demeaned records (pilot channels first), each longer than ``n_lags``.
    n_lags : int
        Lag window L.
    n_pilot : int
        Number of pilot channels (the first ``n_pilot`` columns).
    kernel : {"tc-dc", "tc", "dc", "di", "ss", "auto"}
        Kernel design of every row (``"auto"``: per row, lowest ABIC).
    delay : "auto", "none" or int
        First lag of the aircraft inputs in each pilot row (see the module docstring).
    scale_spread : float or None
        Standard deviation of the hyperprior on ``log λ`` (None: pure ML-II).
    max_order : int, optional
        Largest order of the least-squares criteria reported alongside (default L).
    exogenous : sequence of arrays, each (n_samples_r, m), optional
        Known inputs aligned with ``segments`` (demeaned like them): every row then also
        regresses on ``u(t), u(t-1), … u(t-L+1)`` of each input, with its own TC block.
    rows : sequence of int, optional
        Fit only these rows (the others are reported as NaN).

    Returns
    -------
    RegularizedFit
    """
    delay = 1 if delay == "none" else delay
    _check_setting(kernel, delay, scale_spread, n_lags)
    d = segments[0].shape[1]
    inputs = _check_inputs(segments, exogenous)
    fitted = _check_rows(rows, d)
    m = inputs[0].shape[1] if inputs else 0
    n_total = sum(s.shape[0] for s in segments)
    scales = np.sqrt(sum((s**2).sum(axis=0) for s in segments) / n_total)
    input_scales = (np.sqrt(sum((u**2).sum(axis=0) for u in inputs) / n_total) if inputs
                    else np.zeros(0))
    if m and np.any(input_scales == 0):
        raise SettingError("an exogenous input is identically zero; leave it out")
    series = [s / scales for s in segments] if not inputs else [
        np.hstack([s / scales, u / input_scales]) for s, u in zip(segments, inputs, strict=True)]
    # one BLAS thread for the tuning's small dense work (rows of at most (d + m) L
    # coefficients, whatever the record length): several threads made it 2.5x slower
    with blas_threads(0):
        blocks, n_rows = lagged_gram(series, n_lags)
        gram, cross = regression_columns(blocks, d)
        yy = np.diag(blocks[0, 0])[:d].copy()
        k_max = n_lags if max_order is None else min(int(max_order), n_lags)
        ls_sigmas = least_squares_sigmas(blocks[:, :, :d, :d], k_max, n_rows)
        reference = np.clip(np.diag(ls_sigmas[min(10, k_max)]), 1e-12, None)
        tuner = Tuner(gram, cross, yy, n_rows, d=d, m=m, n_lags=n_lags, n_pilot=n_pilot,
                      spread=scale_spread, noise=reference)
        designs = ROW_DESIGNS if kernel == "auto" else (kernel,)
        tuned = {design: tuner.tune(fitted, design, delay) for design in designs}
        mixtures, candidates = [], []
        for pos, _ in enumerate(fitted):
            pool = [(f, design, k, w) for design in designs for f, k, w in tuned[design][pos][0]]
            best_of = {design: min(f.criterion for f, _, _ in tuned[design][pos][0])
                       for design in designs}
            chosen = min(best_of, key=lambda k: best_of[k])
            mixtures.append(tuple(average(pool)))
            candidates.append({"kernel": best_of, "delay": tuned[chosen][pos][1]})
    width = (d + m) * n_lags
    theta = np.full((d, width), np.nan)
    for i, mix in zip(fitted, mixtures, strict=True):
        theta[i] = sum(c.weight * c.fit.full_mean(width) for c in mix)
    sigma = np.full((d, d), np.nan)
    idx = list(fitted)
    th = theta[idx]
    # residual cross products e_iᵀ e_j from the Gram matrix
    yx = blocks[0, 0][np.ix_(idx, idx)]
    products = yx - th @ cross[idx].T - cross[idx] @ th.T + th @ gram @ th.T
    df = np.array([sum(c.weight * c.fit.effective_parameters for c in mix) for mix in mixtures])
    divisor = n_rows - 0.5 * (df[:, None] + df[None, :])
    sigma[np.ix_(idx, idx)] = 0.5 * (products + products.T) / divisor * np.outer(
        scales[idx], scales[idx])
    ar = theta[:, : d * n_lags].reshape(d, d, n_lags).transpose(2, 0, 1)
    coefs = ar * (scales[:, None] / scales[None, :])
    exo = theta[:, d * n_lags:].reshape(d, m, n_lags).transpose(2, 0, 1)
    exo = exo * (scales[:, None] / input_scales[None, :]) if m else np.zeros((n_lags, d, 0))
    return RegularizedFit(
        coefficients=coefs,
        sigma=sigma,
        exogenous=exo,
        rows=tuple(mix[0].fit for mix in mixtures),
        delays=tuple(mix[0].delay for mix in mixtures),
        mixtures=tuple(mixtures),
        candidates=tuple(candidates),
        fitted=fitted,
        scales=scales,
        input_scales=input_scales,
        n_lags=int(n_lags),
        n_rows=int(n_rows),
        kernel_setting=kernel,
        scale_spread=scale_spread,
        least_squares_sigmas=ls_sigmas * np.outer(scales, scales),
        n_pilot=int(n_pilot),
        statistics=(gram, cross, yy),
    )
