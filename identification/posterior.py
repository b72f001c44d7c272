"""Posterior bands of the regularized VAR: draws of the coefficients, every quantity per draw.

The regularized fit (:mod:`pilotid.identification.regularized`) gives each row i a
mixture of Gaussian posteriors, one per candidate prior c (kernel, delay) with its
weight ``w_ic``: ``θ_i | y, c ~ N(θ̂_ic, σ̂_ic² H_ic⁻¹)`` (standardized units,
``H_ic = G + Q_ic`` with Cholesky factor ``R_ic``).  Bands come from ``n_draws`` joint
draws:

1. Coefficients: each draw of row i picks a candidate c with probability ``w_ic`` and sets
   ``θ_i* = θ̂_ic + σ̂_ic R_ic⁻¹ z_i``, where the standard normal vectors ``z_i`` of the
   rows are correlated coordinate by coordinate with the rows' residual correlation
   ρ_ij.  Each row's draws have exactly its (mixture) posterior; in the least-squares
   limit (no prior, ``H_i = G`` for every row) the joint covariance is the exact
   ``Σ ⊗ G⁻¹`` of the multivariate regression, so describing functions that mix rows
   (Eq. 10 mixes the pilot rows) get the cross-row covariance too.
2. Innovation covariance (for the spectra): ``Σ* ~ inverse-Wishart(ν, (ν - d - 1) Σ̂)``
   with ``ν = N - df`` (regression rows less the mean effective number of parameters),
   the posterior of a Gaussian covariance under the Jeffreys prior, centred on ``Σ̂``.
3. Every draw is evaluated on the grid: Y_π (Eq. 10), G_c (Eq. 3b) and the auto-spectra
   (Eq. 15), in chunks of :data:`CHUNK` draws, so memory stays at a few MB per chunk
   whatever ``n_draws``.
4. Bands as for the bootstrap (:mod:`pilotid.identification.uncertainty`): for the
   describing functions, pointwise percentile intervals of the draws' radial (gain) and
   tangential (phase) deviations from the estimate; for the spectra, pointwise
   percentiles.

The components are whatever the caller gives: :meth:`RegularizedFit.posterior
<pilotid.identification.regularized.RegularizedFit.posterior>` gives one per candidate
prior, or, with ``n_hyper``, one per draw of each candidate's hyperparameters from their
Laplace approximation (which :meth:`ARResults.bands
<pilotid.identification.results.ARResults.bands>` uses), so that the uncertainty of the
hyperparameters enters the bands too.  The prior's shrinkage is part of the estimate:
these are Bayesian credible bands, and their frequentist coverage is what
``benchmarks/identification_accuracy.py`` measures against the truth.  A draw
near the unit circle is kept as it is: the formulas of Eqs. (10) and (15) stay finite
on the unit circle unless a pole lies exactly on it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_triangular

from pilotid.identification import spectral
from pilotid.identification.errors import SettingError
from pilotid.identification.evidence import RowFit
from pilotid.identification.process import ARProcess
from pilotid.identification.threads import blas_threads
from pilotid.identification.uncertainty import Bands, _intervals, _response_bands

__all__ = ["CHUNK", "POSTERIOR_METHOD", "CoefficientPosterior", "posterior_bands"]

POSTERIOR_METHOD = "posterior"
"""``Bands.method`` of posterior bands."""
CHUNK = 32
"""Draws evaluated on the grid at once."""


@dataclass(frozen=True, eq=False)
class CoefficientPosterior:
    """The joint posterior draws of a regularized VAR's coefficients and Σ.

    Attributes
    ----------
    rows : tuple of (tuple of (RowFit, float) or None)
        Each row's mixture components (posterior given one candidate prior, standardized
        units) and their weights (summing to one); ``None`` for a row not fitted (its
        draws are NaN).
    scales : array, shape (d,)
        Channel rms of the standardization.
    n_lags : int
    sigma : array, shape (d, d)
        Innovation covariance Σ̂ (physical units; NaN in rows not fitted).
    dof : float
        ``ν`` of the inverse-Wishart draws of Σ.
    input_scales : array, shape (m,)
        Rms of the known inputs (none by default).
    """

    rows: tuple[tuple[tuple[RowFit, float], ...] | None, ...]
    scales: NDArray[np.float64]
    n_lags: int
    sigma: NDArray[np.float64]
    dof: float
    input_scales: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    @property
    def n_channels(self) -> int:
        """d."""
        return len(self.rows)

    @property
    def fitted(self) -> list[int]:
        """The rows with a posterior."""
        return [i for i, r in enumerate(self.rows) if r is not None]

    def _correlation_factor(self) -> NDArray[np.float64]:
        idx = self.fitted
        sub = self.sigma[np.ix_(idx, idx)]
        s = np.sqrt(np.diag(sub))
        corr = sub / np.outer(s, s)
        w, v = np.linalg.eigh(0.5 * (corr + corr.T))
        return v * np.sqrt(np.clip(w, 0.0, None))

    def draw(self, n_draws: int, rng: np.random.Generator
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``n_draws`` joint draws of ``A(1..L)`` (n, L, d, d) and ``B(0..L-1)`` (n, L, d, m).

        Physical units; NaN in rows not fitted.  The standard normal vectors are drawn on
        all ``(d + m) L`` columns, correlated across rows with the residual correlation,
        and each row uses those of its active lags.
        """
        d, big_l, m = self.n_channels, self.n_lags, self.input_scales.size
        width = (d + m) * big_l
        idx = self.fitted
        z = rng.standard_normal((n_draws, width, len(idx))) @ self._correlation_factor().T
        theta = np.full((n_draws, d, width), np.nan)
        for pos, i in enumerate(idx):
            components = self.rows[i]
            assert components is not None
            theta[:, i] = 0.0
            weights = np.array([w for _, w in components])
            pick = rng.choice(len(components), size=n_draws, p=weights / weights.sum())
            for c, (row, _) in enumerate(components):
                sel = np.flatnonzero(pick == c)
                if not sel.size:
                    continue
                zi = z[np.ix_(sel, row.active, [pos])][:, :, 0]
                dev = solve_triangular(row.cholesky, zi.T, lower=False, check_finite=False).T
                rows_i = theta[sel, i]
                rows_i[:, row.active] = row.mean[None, :] + np.sqrt(row.sigma2) * dev
                theta[sel, i] = rows_i
        ar = theta[:, :, : d * big_l].reshape(n_draws, d, d, big_l).transpose(0, 3, 1, 2)
        exo = theta[:, :, d * big_l:].reshape(n_draws, d, m, big_l).transpose(0, 3, 1, 2)
        ar = ar * (self.scales[:, None] / self.scales[None, :])
        if m:
            exo = exo * (self.scales[:, None] / self.input_scales[None, :])
        return ar, exo

    def draw_coefficients(self, n_draws: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """``n_draws`` joint draws of ``A(1..L)``, shape (n_draws, L, d, d) (see :meth:`draw`)."""
        return self.draw(n_draws, rng)[0]

    def draw_sigma(self, n_draws: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """``n_draws`` inverse-Wishart draws of Σ centred on Σ̂, shape (n_draws, d, d).

        Rows not fitted are NaN.
        """
        idx = self.fitted
        d = len(idx)
        nu = float(self.dof)
        scale = (nu - d - 1.0) * self.sigma[np.ix_(idx, idx)]
        lower = np.linalg.cholesky(np.linalg.inv(scale))          # S⁻¹ = L Lᵀ
        a = np.zeros((n_draws, d, d))
        diag = np.arange(d)
        a[:, diag, diag] = np.sqrt(rng.chisquare(nu - diag, size=(n_draws, d)))
        rows, cols = np.tril_indices(d, -1)
        a[:, rows, cols] = rng.standard_normal((n_draws, rows.size))
        factor = lower[None] @ a                                   # W = F Fᵀ ~ Wishart(ν, S⁻¹)
        inv_f = np.linalg.inv(factor)
        sub = np.swapaxes(inv_f, 1, 2) @ inv_f
        out = np.full((n_draws, self.n_channels, self.n_channels), np.nan)
        out[:, np.array(idx)[:, None], np.array(idx)[None, :]] = 0.5 * (
            sub + np.swapaxes(sub, 1, 2))
        return out


def posterior_bands(
    posterior: CoefficientPosterior,
    process: ARProcess,
    omega_rad_s: NDArray[np.float64],
    *,
    level: float = 0.9,
    n_draws: int = 200,
    seed: int | np.random.Generator | None = None,
) -> Bands:
    """Posterior bands of Y_π, G_c and the auto-spectra (see the module docstring).

    Parameters
    ----------
    posterior : CoefficientPosterior
    process : ARProcess
        The fitted process (posterior means; its roles select Y_π and G_c).
    omega_rad_s : array, shape (n_freqs,)
        Grid, rad/s.
    level : float
        Confidence level of the pointwise bands.
    n_draws : int
        Posterior draws.
    seed : int or numpy.random.Generator, optional
        The same seed gives the same bands.

    Returns
    -------
    Bands
        With ``method == "posterior"`` and ``n_bootstrap`` holding the number of draws.
    """
    if not (0.0 < float(level) < 1.0):
        raise SettingError(f"level must be between 0 and 1, got {level!r}")
    if int(n_draws) < 10:
        raise SettingError(f"n_draws must be at least 10, got {n_draws!r}")
    omega = np.asarray(omega_rad_s, dtype=float)
    rng = np.random.default_rng(seed)
    n_draws = int(n_draws)
    # draws of rows of at most (d + m) L coefficients, whatever the record length: one
    # BLAS thread made the bands 1.4x faster on two cores (224 against 310-319 ms)
    with blas_threads(0):
        coefs = posterior.draw_coefficients(n_draws, rng)
        pilot, aircraft = process.indices(process.pilot), process.indices(process.aircraft)
        # a fit of some rows (the pilot rows) gives bands of Y_π only (NaN for G_c and spectra)
        complete = len(posterior.fitted) == posterior.n_channels
        if not complete and not set(pilot) <= set(posterior.fitted):
            raise SettingError("posterior bands of Y_π need every pilot row fitted")
        factors = np.linalg.cholesky(posterior.draw_sigma(n_draws, rng)) if complete else None
        f = omega.size
        y = np.empty((n_draws, f, len(pilot), len(aircraft)), dtype=complex)
        g = np.full((n_draws, f, len(aircraft), len(pilot)), np.nan, dtype=complex)
        power = np.full((n_draws, f, posterior.n_channels), np.nan)
        if not complete:
            coefs = np.nan_to_num(coefs, nan=0.0)   # the rows not fitted do not enter Y_π
        for start in range(0, n_draws, CHUNK):
            part = slice(start, min(start + CHUNK, n_draws))
            poly = spectral.ar_polynomial(coefs[part], omega, process.dt)
            y[part] = spectral.pilot_frf(poly, pilot, aircraft)
            if factors is not None:
                g[part] = spectral.aircraft_frf(poly, pilot, aircraft)
                # P_ii = dt Σ_kl H_ik Σ_kl H̄_il = dt ‖(H C)_i‖² with Σ = C Cᵀ (Eq. 15's diagonal)
                weighted = spectral.transfer_matrix(poly) @ factors[part][:, None]
                power[part] = process.dt * np.sum(np.abs(weighted) ** 2, axis=-1)
    y_mag, y_phase = _response_bands(y, process.pilot_frf(omega), level)
    if complete:
        g_mag, g_phase = _response_bands(g, process.aircraft_frf(omega), level)
        spectra = _intervals(power, level)
    else:
        g_mag = g_phase = np.full((2, f, len(aircraft), len(pilot)), np.nan)
        spectra = np.full((2, f, posterior.n_channels), np.nan)
    return Bands(
        omega_rad_s=omega,
        level=float(level),
        n_bootstrap=n_draws,
        seed=seed if isinstance(seed, int) else None,
        pilot_frf_magnitude_db=y_mag,
        pilot_frf_phase_deg=y_phase,
        aircraft_frf_magnitude_db=g_mag,
        aircraft_frf_phase_deg=g_phase,
        spectra=spectra,
        method=POSTERIOR_METHOD,
    )
