"""Kernel priors for the lag coefficients of a regularized ARX row (TC, DC, SS).

A kernel gives the prior covariance ``K`` of one input channel's lag coefficients
``g_1 … g_L`` (lag k = 1..L samples).  With ``α ∈ (0, 1)`` the decay per sample and
``k, l`` the lags (Chen, Ohlsson and Ljung, "On the estimation of transfer functions,
regularizations and Gaussian processes — revisited", Automatica 48 (2012); Pillonetto,
Dinuzzo, Chen, De Nicolao and Ljung, "Kernel methods in system identification, machine
learning and function estimation: a survey", Automatica 50 (2014)):

``"tc"`` (tuned/correlated)
    ``K_kl = α^max(k,l)``.  Equivalently ``g_k = Σ_{m≥k} v_m`` with independent
    ``v_m`` of variance ``α^m (1 - α)`` (``α^L`` for the last), so ``K⁻¹`` is
    tridiagonal: ``gᵀK⁻¹g = Σ_m (g_m - g_{m+1})² / var v_m``.
``"dc"`` (diagonal/correlated)
    ``K_kl = α^((k+l)/2) ρ^|k-l|`` with ``ρ ∈ (-1, 1)``: ``g_k = α^(k/2) h_k`` with
    ``h`` a unit-variance AR(1) of coefficient ρ, so ``K⁻¹`` is tridiagonal as well.
    TC is DC with ``ρ = √α``.
``"di"`` (diagonal)
    ``K_kl = α^k δ_kl``: independent lags with exponentially decaying variance (DC with
    ``ρ = 0``).
``"ss"`` (second-order stable spline)
    ``K_kl = α^(k+l+max(k,l)) / 2 - α^(3 max(k,l)) / 6``: the integrated Wiener process
    on the warped time ``α^k`` (Pillonetto and De Nicolao, Automatica 46 (2010)).  Its
    inverse is dense; it is computed from the Cholesky factor of the correlation matrix
    ``K_kl / √(K_kk K_ll)`` (condition number below 1e10 within the bounds below).

Hyperparameters are optimized in unconstrained coordinates: the decay as
``log τ`` with ``α = exp(-1/τ)`` (τ the decay time constant in samples) and the DC
correlation as ``atanh ρ``.  Each kernel returns, for a batch of channels, the
precision ``K⁻¹``, ``log det K`` and their derivatives with respect to those
coordinates, which is everything the marginal likelihood and its gradient need
(:mod:`pilotid.identification.evidence`).  The channel's scale λ (``P = σ² λ K``) is
handled by the caller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve

from pilotid.identification.errors import SettingError

__all__ = [
    "KERNELS",
    "Kernel",
    "KernelTerms",
    "covariance",
    "get_kernel",
    "tc_framed",
]

KERNELS: tuple[str, ...] = ("tc", "dc", "di", "ss")
"""Kernel names."""

TAU_MIN_SAMPLES = 0.5
"""Shortest decay time constant allowed, samples (α = e^-2 ≈ 0.135)."""
TAU_MAX_WINDOWS = 4.0
"""Longest decay time constant allowed, in lag windows (α = e^(-1/(4 L)))."""
RHO_MAX = 0.99
"""Largest |ρ| of the DC kernel."""


_NONE = np.zeros(0)
"""Placeholder of derivatives not computed (``order=0``)."""


@dataclass(frozen=True)
class KernelTerms:
    """A kernel evaluated for a batch of ``c`` channels with ``L`` lags each.

    Attributes
    ----------
    precision : array, shape (c, L, L)
        ``K⁻¹``.
    logdet : array, shape (c,)
        ``log det K``.
    d_precision : array, shape (c, p, L, L)
        ``∂K⁻¹/∂η_q`` for each of the kernel's ``p`` coordinates η.
    d_logdet : array, shape (c, p)
        ``∂ log det K/∂η_q``.
    dd_precision : array, shape (c, p, p, L, L), or None
        ``∂²K⁻¹/∂η_q∂η_r`` (analytic for TC, DC and DI; None for SS).
    dd_logdet : array, shape (c, p, p), or None
        ``∂² log det K/∂η_q∂η_r``.
    """

    precision: NDArray[np.float64]
    logdet: NDArray[np.float64]
    d_precision: NDArray[np.float64]
    d_logdet: NDArray[np.float64]
    dd_precision: NDArray[np.float64] | None = None
    dd_logdet: NDArray[np.float64] | None = None


def _alpha(log_tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``α = exp(-1/τ)`` and ``dα/d log τ = α / τ`` (τ = exp(log_tau))."""
    tau = np.exp(log_tau)
    alpha = np.exp(-1.0 / tau)
    return alpha, alpha / tau


def _tridiagonal(diag: NDArray[np.float64], off: NDArray[np.float64]) -> NDArray[np.float64]:
    """Symmetric tridiagonal matrices (..., L, L) from diagonals (..., L) and (..., L-1)."""
    n = diag.shape[-1]
    out = np.zeros((*diag.shape[:-1], n * n))
    out[..., :: n + 1] = diag
    if n > 1:
        out[..., 1:: n + 1] = off
        out[..., n:: n + 1] = off
    return out.reshape(*diag.shape, n)


def _tc(log_tau: NDArray[np.float64], n_lags: int, order: int = 2) -> KernelTerms:
    """TC kernel: tridiagonal precision from ``v_m = g_m - g_{m+1}``.

    ``var v_m = α^m (1 - α)`` (``α^L`` for the last), ``α = e^{-β}``, ``β = 1/τ = e^{-u}``
    with ``u = log τ``: ``d log var_m/du = m β - α β/(1 - α)`` and
    ``d² log var_m/du² = -m β - α β²/(1 - α)² + α β/(1 - α)`` (``L β`` and ``-L β`` for
    the last).  The precision is linear in ``w = 1/var``, so its derivatives are the
    difference matrices of ``∂w = -w D₁`` and ``∂²w = w (D₁² - D₂)``.  One frame per
    channel of :func:`tc_framed`.
    """
    c = np.shape(log_tau)[0]
    return tc_framed(log_tau, np.zeros(c, dtype=np.intp), np.full(c, n_lags), n_lags, order)


def tc_framed(log_tau: NDArray[np.float64], first: NDArray[np.intp],
              length: NDArray[np.intp], width: int, order: int = 2) -> KernelTerms:
    """TC terms of G blocks of different lengths and onsets in one frame of ``width``.

    Block g's kernel (:func:`_tc` with ``length[g]`` lags) sits on frame positions
    ``first[g] .. first[g] + length[g] - 1``; the matrices are zero elsewhere and
    ``log det K`` sums its own lags only.  One evaluation for every TC block of a batch,
    whatever its delay and window (the same formulas as :func:`_tc`, position by
    position, with each block's last lag and the frame outside it masked).

    Returns
    -------
    KernelTerms
        Matrices (G, width, width) and derivatives (G, 1, width, width),
        (G, 1, 1, width, width).
    """
    beta = np.exp(-np.asarray(log_tau, dtype=float))[:, None]        # (G, 1)
    one_minus = -np.expm1(-beta)
    lag = np.arange(1, width + 1)[None, :] - np.asarray(first)[:, None]   # 1-based lag
    length = np.asarray(length)[:, None]
    inside = (lag >= 1) & (lag <= length)
    last = lag == length
    lb = lag * beta
    log_var = np.where(last, -lb, np.log(one_minus) - lb) * inside
    w = np.exp(-log_var) * inside
    logdet = log_var.sum(axis=1)
    keep_off = (inside & ~last)[..., :-1]

    def bands(v: NDArray[np.float64]) -> NDArray[np.float64]:
        diag = v.copy()
        diag[..., 1:] += v[..., :-1]
        return _tridiagonal(diag * inside[:, None], -v[..., :-1] * keep_off[:, None])

    if order == 0:
        return KernelTerms(bands(w[:, None])[:, 0], logdet, _NONE, _NONE)
    ratio = (1.0 - one_minus) * beta / one_minus
    d1 = np.where(last, lb, lb - ratio) * inside
    d2 = np.where(last, -lb, ratio - lb - ratio * beta / one_minus) * inside
    mats = bands(np.stack([w, -w * d1, w * (d1**2 - d2)], axis=1))    # (G, 3, W, W)
    return KernelTerms(mats[:, 0], logdet, mats[:, 1:2], d1.sum(axis=1)[:, None],
                       mats[:, 2:3, None], d2.sum(axis=1)[:, None, None])


_G_OF = np.array([0, 1, 0, 2, 1, 0])
_H_OF = np.array([0, 0, 1, 0, 1, 2])
"""Entries [Q, Q_u, Q_v, Q_uu, Q_uv, Q_vv] of the DC bands as products g_· h_·."""


def _dc(log_tau: NDArray[np.float64], atanh_rho: NDArray[np.float64], n_lags: int,
        order: int = 2) -> KernelTerms:
    """DC kernel: ``g_k = α^(k/2) h_k``, h a unit-variance AR(1) of coefficient ρ.

    The AR(1) precision of h is ``T = (1/(1-ρ²)) tridiag(-ρ, [1, 1+ρ², …, 1+ρ², 1], -ρ)``
    and ``K⁻¹ = S T S`` with ``S = diag(α^(-k/2))``: band entry ``g(u) h(v)`` with
    ``g = e^{c β}`` (c = k on the diagonal, k + ½ beside it; ``β = 1/τ = e^{-u}``) and h an
    entry of T as a function of ``v = atanh ρ``; every first and second derivative is a
    product of those of g and h.
    """
    beta = np.exp(-np.asarray(log_tau, dtype=float))[:, None]        # (c, 1)
    rho = np.tanh(np.asarray(atanh_rho, dtype=float))[:, None]
    c = beta.shape[0]
    lags = np.arange(1, n_lags + 1, dtype=float)
    rv = 1.0 - rho**2                                                  # dρ/dv
    a = 1.0 / rv
    big = n_lags * (n_lags + 1) / 2.0
    logdet = -beta[:, 0] * big + (n_lags - 1) * np.log(rv[:, 0])
    # g and its u-derivatives on the diagonal (c = k) and beside it (c = k + ½)
    kk = np.concatenate([lags, lags[:-1] + 0.5])                       # (2L - 1,)
    kb = kk * beta                                                     # (c, 2L - 1)
    g = np.exp(kb)
    if n_lags == 1:
        hd0 = np.ones((c, 1))
    else:
        hd0 = np.concatenate([a, np.repeat(a * (1 + rho**2), n_lags - 2, axis=1), a], axis=1)
    ho0 = np.repeat(-rho * a, n_lags - 1, axis=1)
    if order == 0:
        return KernelTerms(_tridiagonal(g[:, :n_lags] * hd0, g[:, n_lags:] * ho0), logdet,
                           _NONE, _NONE)
    gs = np.stack([g, -kb * g, (kb * kb + kb) * g], axis=1)           # (c, 3, 2L - 1)
    rvv = -2.0 * rho * rv
    a1 = 2.0 * rho * a**2
    a2 = 2.0 * a**2 + 8.0 * rho**2 * a**3
    e1 = a1 * (1 + rho**2) + 2 * rho * a
    e2 = a2 * (1 + rho**2) + 4 * rho * a1 + 2 * a
    o1, o2 = -a - rho * a1, -2 * a1 - rho * a2
    # h and its v-derivatives: (c, 3) for the ends, the inner diagonal and the off-diagonal
    ends = np.concatenate([a, a1 * rv, a2 * rv**2 + a1 * rvv], axis=1)
    inner = np.concatenate([a * (1 + rho**2), e1 * rv, e2 * rv**2 + e1 * rvv], axis=1)
    offd = np.concatenate([-rho * a, o1 * rv, o2 * rv**2 + o1 * rvv], axis=1)
    hs = np.empty((c, 3, 2 * n_lags - 1))
    if n_lags == 1:
        hs[:, :, 0] = [1.0, 0.0, 0.0]
    else:
        hs[:, :, 0] = hs[:, :, n_lags - 1] = ends
        hs[:, :, 1:n_lags - 1] = inner[:, :, None]
    hs[:, :, n_lags:] = offd[:, :, None]
    ent = gs[:, _G_OF] * hs[:, _H_OF]                                  # (c, 6, 2L - 1)
    mats = _tridiagonal(ent[..., :n_lags], ent[..., n_lags:])          # (c, 6, L, L)
    d_logdet = np.concatenate([beta * big, -2.0 * (n_lags - 1) * rho], axis=1)
    dd_logdet = np.zeros((c, 2, 2))
    dd_logdet[:, 0, 0] = -beta[:, 0] * big
    dd_logdet[:, 1, 1] = -2.0 * (n_lags - 1) * rv[:, 0]
    dd = mats[:, [[3, 4], [4, 5]]]
    return KernelTerms(mats[:, 0], logdet, mats[:, 1:3], d_logdet, dd, dd_logdet)


def _di(log_tau: NDArray[np.float64], n_lags: int) -> KernelTerms:
    """Diagonal kernel ``K = diag(α^k)``: precision ``e^{kβ}``, derivatives in closed form."""
    beta = np.exp(-np.asarray(log_tau, dtype=float))[:, None]
    lags = np.arange(1, n_lags + 1)
    w = np.exp(lags * beta)                                            # (c, L)
    stack = np.stack([w, -lags * beta * w, (lags**2 * beta**2 + lags * beta) * w], axis=1)
    c = beta.shape[0]
    mats = np.zeros((c, 3, n_lags, n_lags))
    idx = np.arange(n_lags)
    mats[:, :, idx, idx] = stack
    total = float(lags.sum())
    return KernelTerms(mats[:, 0], -beta[:, 0] * total, mats[:, 1:2],
                       (beta[:, 0] * total)[:, None], mats[:, 2:3, None],
                       (-beta[:, 0] * total)[:, None, None])


def _ss_matrix(alpha: NDArray[np.float64], n_lags: int
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """SS kernel matrices (c, L, L) and their derivative with respect to α."""
    lags = np.arange(1, n_lags + 1)
    hi = np.maximum.outer(lags, lags)
    e1 = (lags[:, None] + lags[None, :] + hi).astype(float)
    e2 = 3.0 * hi
    a = alpha[:, None, None]
    k = a**e1 / 2.0 - a**e2 / 6.0
    dk = e1 * a ** (e1 - 1.0) / 2.0 - e2 * a ** (e2 - 1.0) / 6.0
    return k, dk


def _ss(log_tau: NDArray[np.float64], n_lags: int) -> KernelTerms:
    """Stable-spline kernel: dense precision from the scaled Cholesky factor."""
    alpha, d_alpha = _alpha(log_tau)
    k, dk = _ss_matrix(alpha, n_lags)
    dk = dk * d_alpha[:, None, None]
    c = alpha.size
    q = np.empty_like(k)
    logdet = np.empty(c)
    for i in range(c):
        sd = np.sqrt(np.diag(k[i]))
        factor = cho_factor(k[i] / np.outer(sd, sd), lower=True, check_finite=False)
        inv = cho_solve(factor, np.eye(n_lags), check_finite=False)
        q[i] = inv / np.outer(sd, sd)
        logdet[i] = 2.0 * np.log(np.diag(factor[0])).sum() + 2.0 * np.log(sd).sum()
    q = 0.5 * (q + np.swapaxes(q, 1, 2))
    dq = -q @ dk @ q
    dlog = np.einsum("cij,cji->c", q, dk)
    return KernelTerms(q, logdet, dq[:, None], dlog[:, None])


@dataclass(frozen=True)
class Kernel:
    """One kernel family: its coordinates, bounds and evaluation.

    Attributes
    ----------
    name : str
        ``"tc"``, ``"dc"`` or ``"ss"``.
    coordinates : tuple of str
        Names of the per-channel coordinates η (besides the scale): ``"log_tau"``,
        ``"atanh_rho"``.
    """

    name: str
    coordinates: tuple[str, ...]

    @property
    def n_coordinates(self) -> int:
        """Number of kernel coordinates per channel (1 for TC and SS, 2 for DC)."""
        return len(self.coordinates)

    def bounds(self, n_lags: int) -> list[tuple[float, float]]:
        """Bounds of each coordinate (log τ from 0.5 samples to 4 windows; |ρ| ≤ 0.99)."""
        tau = (math.log(TAU_MIN_SAMPLES), math.log(TAU_MAX_WINDOWS * max(n_lags, 1)))
        out = []
        for name in self.coordinates:
            out.append(tau if name == "log_tau" else (-math.atanh(RHO_MAX), math.atanh(RHO_MAX)))
        return out

    def evaluate(self, eta: NDArray[np.float64], n_lags: int, order: int = 2) -> KernelTerms:
        """Terms for ``eta`` of shape (c, n_coordinates): one row per channel.

        ``order=0`` computes only the precision and ``log det K`` (TC and DC; the
        derivatives are then empty).
        """
        eta = np.asarray(eta, dtype=float).reshape(-1, self.n_coordinates)
        if self.name == "tc":
            return _tc(eta[:, 0], n_lags, order)
        if self.name == "dc":
            return _dc(eta[:, 0], eta[:, 1], n_lags, order)
        if self.name == "di":
            return _di(eta[:, 0], n_lags)
        return _ss(eta[:, 0], n_lags)

    def second_derivatives(self, eta: NDArray[np.float64], n_lags: int, step: float = 1e-4
                           ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``∂²K⁻¹/∂η_q∂η_r`` (c, p, p, L, L) and ``∂² log det K/∂η_q∂η_r`` (c, p, p).

        Analytic for TC, DC and DI; for SS central differences of the analytic first
        derivatives (relative error about ``step²``): they only shape the Newton steps of
        the optimizer (:mod:`pilotid.identification.evidence`), whose optimum the analytic
        gradient fixes.
        """
        eta = np.asarray(eta, dtype=float).reshape(-1, self.n_coordinates)
        terms = self.evaluate(eta, n_lags)
        if terms.dd_precision is not None and terms.dd_logdet is not None:
            return terms.dd_precision, terms.dd_logdet
        c, p = eta.shape
        dd = np.empty((c, p, p, n_lags, n_lags))
        dl = np.empty((c, p, p))
        for q in range(p):
            up, down = eta.copy(), eta.copy()
            up[:, q] += step
            down[:, q] -= step
            t_up, t_down = self.evaluate(up, n_lags), self.evaluate(down, n_lags)
            dd[:, q] = (t_up.d_precision - t_down.d_precision) / (2.0 * step)
            dl[:, q] = (t_up.d_logdet - t_down.d_logdet) / (2.0 * step)
        dd = 0.5 * (dd + np.swapaxes(dd, 1, 2))
        return dd, 0.5 * (dl + np.swapaxes(dl, 1, 2))

    def from_tc(self, log_tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """Coordinates (c, p) whose kernel has the same diagonal decay as TC with ``log_tau``.

        DC with ``ρ = √α`` *is* TC; SS's diagonal ``α³ᵏ/3`` decays like TC's ``αᵏ`` for
        ``α_SS = α_TC^(1/3)``, i.e. ``τ_SS = 3 τ_TC``.  Used as warm starts.
        """
        log_tau = np.asarray(log_tau, dtype=float)
        if self.name in ("tc", "di"):
            return log_tau[:, None]
        if self.name == "dc":
            alpha, _ = _alpha(log_tau)
            rho = np.clip(np.sqrt(alpha), -RHO_MAX, RHO_MAX)
            return np.stack([log_tau, np.arctanh(rho)], axis=1)
        return (log_tau + math.log(3.0))[:, None]

    def scale_from_tc(self) -> float:
        """Factor on TC's scale λ that gives the same lag-1 prior variance (3 for SS)."""
        return 3.0 if self.name == "ss" else 1.0


_KERNELS = {
    "tc": Kernel("tc", ("log_tau",)),
    "dc": Kernel("dc", ("log_tau", "atanh_rho")),
    "di": Kernel("di", ("log_tau",)),
    "ss": Kernel("ss", ("log_tau",)),
}


def get_kernel(name: str) -> Kernel:
    """The kernel called ``name`` (one of :data:`KERNELS`)."""
    try:
        return _KERNELS[name]
    except KeyError:
        raise SettingError(
            f"kernel must be one of {', '.join(map(repr, KERNELS))} or 'auto'; got {name!r}"
        ) from None


def covariance(name: str, eta: NDArray[np.float64], n_lags: int) -> NDArray[np.float64]:
    """The kernel matrices ``K`` themselves, (c, L, L), from their defining formulas.

    Independent of the precision code paths above (it is their test oracle).
    """
    kernel = get_kernel(name)
    eta = np.asarray(eta, dtype=float).reshape(-1, kernel.n_coordinates)
    alpha, _ = _alpha(eta[:, 0])
    lags = np.arange(1, n_lags + 1)
    a = alpha[:, None, None]
    if name == "tc":
        return a ** np.maximum.outer(lags, lags)
    if name == "di":
        return a ** lags[None, :] * np.eye(n_lags)
    if name == "dc":
        rho = np.tanh(eta[:, 1])[:, None, None]
        return a ** ((lags[:, None] + lags[None, :]) / 2.0) * rho ** np.abs(
            lags[:, None] - lags[None, :]
        )
    return _ss_matrix(alpha, n_lags)[0]
