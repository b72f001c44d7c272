"""Type-II maximum likelihood (empirical Bayes) of regularized ARX rows, many at once.

One row of the regularized VAR regresses ``y(t)`` (one channel) on lagged regressors
``φ(t)`` (input channel j at its active lags) with a Gaussian prior ``θ ~ N(0, σ² P)`` and
white noise of variance σ².  ``P`` is block diagonal, one block ``λ_j K_j`` per input
channel (its scale λ_j and kernel coordinates η_j, :mod:`pilotid.identification.kernels`;
the kernel's lag 1 is the block's first active lag).  With ``Q = P⁻¹``, the Gram matrix
``G = Σ φ φᵀ``, ``b = Σ φ y``, ``yy = Σ y²`` over the N regression rows and ``H = G + Q``
(the posterior precision over σ⁻²), the marginal likelihood with σ² profiled out (its
maximizer ``σ̂² = q / N``) is

``-2 log p(y | λ, η) = N log(q / N) + log det H - log det Q + N (1 + log 2π)``,
``q = yy - bᵀ H⁻¹ b``

(Rasmussen and Williams, "Gaussian Processes for Machine Learning" (2006), Eq. 2.30, with
the matrix-determinant lemma and the Woodbury identity, which move the N x N covariance
``σ²(I + Φ P Φᵀ)`` to the n x n ``H``; Chen and Ljung, Automatica 49 (2013)).  With
``Q_a = ∂Q/∂x_a`` for a hyperparameter ``x_a``, ``θ̂ = H⁻¹ b``, ``u_a = θ̂ᵀ Q_a θ̂`` and
``v_a = Q_a θ̂`` the gradient and the Hessian are

``g_a = (N/q) u_a + tr(H⁻¹ Q_a) - ∂_a log det Q``,
``H_ab = -(N/q²) u_a u_b + (N/q)(θ̂ᵀ Q_ab θ̂ - 2 v_aᵀ H⁻¹ v_b) + tr(H⁻¹ Q_ab)
- tr(H⁻¹ Q_a H⁻¹ Q_b) - ∂²_ab log det Q``

(``∂θ̂ = -H⁻¹ Q_b θ̂``, ``∂q = u``).  Every ``Q_a`` lives in one block, so both need only
the L x L blocks of ``H⁻¹``.  The posterior of the coefficients is ``θ | y ~ N(θ̂, σ̂²
H⁻¹)``, and ``tr(H⁻¹ G)`` is the effective number of parameters.

**Batches.**  The rows of one model share ``G``; their problems (each row, and each
candidate delay or window of a row) are solved together: a :class:`RowBatch` holds B
problems on one column universe, c blocks of W lags each; a problem leaves out some
leading lags of a block (its delay) as *decoupled unit coordinates* (zero in ``G`` and
``b``, one on the diagonal, no prior), which changes neither ``log det H - log det Q``
nor ``q`` nor the rest of ``θ̂`` and ``H⁻¹``, so every problem of the batch is an n x n
matrix with n = c W, and every step is one batched operation (numpy's stacked Cholesky
factors and matrix products) rather than B loops of small ones: on rows of 75-150
coefficients the arithmetic is a few hundred microseconds, and a loop of small numpy
calls costs as much again per problem.  ``q`` is evaluated as
``r² + ‖c - R θ̂‖² + θ̂ᵀ Q θ̂`` from the Cholesky factor ``[G b; bᵀ yy] = Sᵀ S``,
``S = [R c; 0 r]`` (R shared by the batch), a sum of squares rather than the
difference ``yy - bᵀ θ̂``, which cancels catastrophically when the prior is weak, the
regressors nearly collinear and the channel nearly predictable (heading: cond G ≈ 1e13
and a one-step error 1e-4 of its variance).

**Optimizer.**  Newton's method with the exact Hessian (:func:`optimize`) in log
coordinates (``log λ``, ``log τ``, ``atanh ρ``) with box bounds, the Hessian's
eigenvalues taken in absolute value (a saddle's negative curvature still gives a descent
direction), and a trust radius on the step: the Newton step is shortened to the radius
(largest change of one log coordinate), every accepted step decreases the criterion
(Armijo's condition), a rejected step quarters the radius, and the radius grows again
after steps the quadratic model predicted well (:data:`GOOD_GAIN`, :data:`POOR_GAIN`;
the radius update of trust-region methods, Nocedal and Wright, "Numerical Optimization"
(2006), Algorithm 4.1).  The radius is kept from one iteration to the next: along the
flat direction that raises all of a row's scales together the quadratic model can ask
for steps of 6-9 units where 2 already overshoot, and a Levenberg-Marquardt damping that
was dropped after each short good step had the long step rejected again at every
iteration (16 records of 1200 samples of the lateral example process,
:func:`~pilotid.identification.examples.lateral_closed_loop`: 24.4 batched evaluations
per record with that damping, 22.3 with the radius, the rows' evidence equal or
higher).  It stops when the predicted decrease
``½ gᵀ |H|⁻¹ g`` of ``-2 log ML`` falls below :data:`DECREMENT_TOL`.  A quasi-Newton
method (L-BFGS-B) took 45-85 evaluations per row on configuration II, this 4-15.  A
Gaussian hyperprior on the log scales, ``log λ_j ~ N(μ, s²)`` with μ free, adds
``Σ_j (log λ_j - μ)²/s²`` (MAP-II).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

from pilotid.identification.kernels import Kernel, tc_framed

__all__ = [
    "DECREMENT_TOL",
    "LOG_2PI_1",
    "LOG_SCALE_BOUNDS",
    "MAX_ITERATIONS",
    "RowBatch",
    "RowFit",
    "RowProblem",
    "optimize",
]

LOG_SCALE_BOUNDS = (-30.0, 30.0)
"""Bounds of ``log λ_j`` (prior variance over noise variance, standardized channels)."""

DECREMENT_TOL = 1e-3
"""Convergence: the predicted further decrease of ``-2 log ML`` (O(N)) is below this, so
model-averaging weights ``exp(-ABIC/2)`` are resolved to about 1e-3."""

MAX_ITERATIONS = 60
"""Newton iterations per problem (a fit from a warm start takes 2-5)."""

MAX_STEP = 2.0
"""Largest trust radius: change of one log coordinate in one step (a factor e² ≈ 7.4)."""

MAX_TRIALS = 30
"""Trial steps per iteration before a problem is declared stuck."""

SHRINK = 0.25
"""A rejected step sets the radius to this share of its length."""

ARMIJO = 1e-4
"""Sufficient decrease of an accepted step: at least this share of the directional
derivative times the step (Nocedal and Wright, "Numerical Optimization", Eq. 3.4)."""

GOOD_GAIN = 0.75
"""An accepted step that reached the radius and whose actual decrease is at least this
share of the quadratic model's prediction doubles the radius (up to :data:`MAX_STEP`)."""

POOR_GAIN = 0.25
"""An accepted step whose decrease is below this share of the prediction halves it."""

LOG_2PI_1 = 1.0 + math.log(2.0 * math.pi)
"""``1 + log 2π``: the constant per row of the profiled ``-2 log ML``."""


@dataclass(frozen=True)
class RowFit:
    """The tuned prior of one row and its posterior (standardized units).

    Attributes
    ----------
    kernel : str
        The kernel design of the row.
    log_scale : array, shape (c,)
        ``log λ_j`` of each input channel.
    coordinates : array, shape (c, p)
        Kernel coordinates of each input channel (``log τ`` [, ``atanh ρ``]; zero where a
        block's kernel has fewer).
    n_free : int
        Free hyperparameters (with μ of the hyperprior).
    objective : float
        ``-2 log p(y | λ, η)`` at the optimum.
    mean : array, shape (n,)
        Posterior mean ``θ̂`` of the active coefficients.
    active : array of int, shape (n,)
        Their column indices in the full regression.
    sigma2 : float
        ``σ̂² = q / N``.
    cholesky : array, shape (n, n)
        Upper Cholesky factor ``R`` of ``H = Rᵀ R``; ``cov θ = σ̂² H⁻¹``.
    effective_parameters : float
        ``tr(H⁻¹ G)``.
    n_evaluations : int
        Factorizations the optimizer made for this problem.
    converged : bool
    penalty : float
        The hyperprior's ``Σ (log λ_j - μ)²/s²`` at the optimum (0 without one).
    free : array
        The free coordinates at the optimum (``[slots (c·P), μ]``, see :class:`RowBatch`).
    hessian : array, shape (m, m)
        Hessian of the minimized criterion in the free coordinates that are not held at a
        bound or unused (rows and columns of the others are zero), for a Laplace
        approximation of the hyperparameters' posterior; empty where not computed.
    """

    kernel: str
    log_scale: NDArray[np.float64]
    coordinates: NDArray[np.float64]
    n_free: int
    objective: float
    mean: NDArray[np.float64]
    active: NDArray[np.intp]
    sigma2: float
    cholesky: NDArray[np.float64]
    effective_parameters: float
    n_evaluations: int
    converged: bool
    penalty: float = 0.0
    free: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)
    hessian: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)), repr=False)

    @property
    def criterion(self) -> float:
        """ABIC of the tuned prior: ``-2 log ML + penalty + 2 n_free`` (Akaike 1980)."""
        return self.objective + self.penalty + 2.0 * self.n_free

    def full_mean(self, n_columns: int) -> NDArray[np.float64]:
        """``θ̂`` on all ``n_columns`` columns (zero where a lag is inactive)."""
        out = np.zeros(n_columns)
        out[self.active] = self.mean
        return out


def _sym_inverse(factor: NDArray[np.float64]) -> NDArray[np.float64]:
    """``H⁻¹`` from the lower Cholesky factor L of H (LAPACK ``potri`` on ``Lᵀ``, which is
    Fortran-ordered as it stands), symmetric."""
    inv, info = lapack.dpotri(factor.T, lower=0)
    if info != 0:  # pragma: no cover - the factor came from a successful Cholesky
        raise FloatingPointError("the posterior precision is singular")
    out = inv + inv.T          # the other triangle of Lᵀ is zero
    out.flat[:: out.shape[0] + 1] *= 0.5
    return out


class RowBatch:
    """B row problems on one column universe of c blocks x W lags (module docstring).

    Parameters
    ----------
    gram : array, shape (M, M)
        ``G`` of the full regression.
    cross : array, shape (B, M)
        ``b`` of each problem's row.
    yy : array, shape (B,)
        ``Σ y²`` of each problem's row.
    n_rows : int
        N.
    columns : array of int, shape (c, W)
        The full regression's column at each universe position (-1: none, a dummy).
    first : array of int, shape (B, c)
        Leading positions of each block a problem leaves out (its delay less one).
    last : array of int, shape (B, c), optional
        End (exclusive) of each block's active positions (default W: a problem with a
        shorter window leaves the trailing positions out).
    slots : int, optional
        Slots per block (at least 1 + the most coordinates of a kernel used).
    kernels : sequence of sequence of Kernel, (B, c)
        Each problem's kernel per block.
    data : tuple, optional
        ``(G_U, R, c, r², b)`` precomputed for these problems (see :meth:`universe`): the
        universe's Gram matrix and data factor, shared by every batch on it.
    """

    def __init__(self, gram: NDArray[np.float64], cross: NDArray[np.float64],
                 yy: NDArray[np.float64], n_rows: int, columns: NDArray[np.intp],
                 first: NDArray[np.intp], kernels: Sequence[Sequence[Kernel]],
                 data: tuple[NDArray[np.float64], ...] | None = None,
                 last: NDArray[np.intp] | None = None, slots: int | None = None) -> None:
        columns = np.asarray(columns, dtype=np.intp)
        self.c, self.w = columns.shape
        self.size = self.c * self.w
        flat = columns.ravel()
        real = flat >= 0
        self.n_rows = int(n_rows)
        self.batch = len(kernels)
        self.first = np.asarray(first, dtype=np.intp).reshape(self.batch, self.c)
        self.kernels = [tuple(k) for k in kernels]
        self.columns = columns
        self.yy = np.asarray(yy, dtype=float).reshape(self.batch)
        if data is None:
            self.gram, self.cross = self._gather(gram, cross, flat, real)
        # activity of each position per problem: real, and not before the block's first
        pos = np.arange(self.w)
        end = np.full_like(self.first, self.w) if last is None else np.asarray(
            last, dtype=np.intp).reshape(self.batch, self.c)
        self.active = (real.reshape(self.c, self.w)[None]
                       & (pos[None, None, :] >= self.first[:, :, None])
                       & (pos[None, None, :] < end[:, :, None])).reshape(self.batch, self.size)
        # a block's kernel sits on its first active position onwards
        blk = self.active.reshape(self.batch, self.c, self.w)
        self.start = np.where(blk.any(axis=2), blk.argmax(axis=2), 0)
        self.lengths = self.active.reshape(self.batch, self.c, self.w).sum(axis=2)
        self.p = np.array([[k.n_coordinates for k in ks] for ks in self.kernels])
        self.slots = max(1 + int(self.p.max()), 0 if slots is None else int(slots))
        self.valid = np.arange(self.slots)[None, None, :] <= self.p[:, :, None]
        if data is None:
            self._data_factor()
        else:
            self.gram, self._r, self._c, self._r2, self.cross = data
        self.n_evaluations = np.zeros(self.batch, dtype=int)

    def _gather(self, gram: NDArray[np.float64], cross: NDArray[np.float64],
                flat: NDArray[np.intp], real: NDArray[np.bool_]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        pick = np.where(real, flat, 0)
        g = np.asarray(gram, dtype=float)[np.ix_(pick, pick)]
        g[~real, :] = 0.0
        g[:, ~real] = 0.0
        g[~real, ~real] = 1.0
        b = np.asarray(cross, dtype=float).reshape(self.batch, -1)[:, pick]
        b[:, ~real] = 0.0
        return 0.5 * (g + g.T), b

    @staticmethod
    def universe(gram: NDArray[np.float64], cross: NDArray[np.float64],
                 yy: NDArray[np.float64], columns: NDArray[np.intp]
                 ) -> tuple[NDArray[np.float64], ...]:
        """``(G_U, R, c, r², b)`` of every row of ``cross`` (d, M) on the universe
        ``columns`` (all real): the ``data`` of batches of those rows (select rows of the
        last three)."""
        cols = np.asarray(columns, dtype=np.intp).ravel()
        g = np.asarray(gram, dtype=float)[np.ix_(cols, cols)]
        g = 0.5 * (g + g.T)
        probe = RowBatch.__new__(RowBatch)
        probe.gram = g
        probe.cross = np.asarray(cross, dtype=float)[:, cols]
        probe.yy = np.asarray(yy, dtype=float)
        probe.batch, probe.size = probe.cross.shape
        probe._data_factor()
        return g, probe._r, probe._c, probe._r2, probe.cross

    # -- the data part: q as a sum of squares ---------------------------------------------
    def _data_factor(self) -> None:
        """``R`` of ``G = Rᵀ R`` (upper, shared), and per problem ``c = R⁻ᵀ b``, ``r²``.

        For a problem that leaves positions out the columns are still in ``G``: its θ̂ is
        zero there, so ``‖y - Φθ̂‖² = r² + ‖c - R θ̂‖²`` holds unchanged.
        """
        r, info = lapack.dpotrf(self.gram, lower=0, clean=1)
        if info != 0:  # exactly collinear: the eigenvalue-clipped square root, triangularized
            w, v = np.linalg.eigh(self.gram)
            r = np.linalg.qr((v * np.sqrt(np.clip(w, 0.0, None))).T, mode="r")
            good = np.abs(np.diag(r)) > 1e-300
            c = np.zeros((self.batch, self.size))
            for k in range(self.batch):
                c[k, good] = np.linalg.lstsq(r[np.ix_(good, good)].T, self.cross[k, good],
                                             rcond=None)[0]
        else:
            c = np.linalg.solve(r.T, self.cross.T).T if self.batch > 1 else \
                lapack.dtrtrs(r, self.cross[0], lower=0, trans=1)[0][None]
        self._r = np.ascontiguousarray(r)
        self._c = c
        self._r2 = np.maximum(self.yy - np.sum(c * c, axis=1), 0.0)

    def _cross_rows(self, idx: NDArray[np.intp]) -> NDArray[np.float64]:
        """``b`` of problems ``idx`` on the universe."""
        return self.cross[idx]

    # -- kernels ------------------------------------------------------------------------
    def terms(self, x: NDArray[np.float64], idx: NDArray[np.intp], order: int
              ) -> dict[str, NDArray[np.float64]]:
        """Kernel terms of problems ``idx`` at slots ``x`` (len(idx), c, P), block-aligned.

        Each block's matrices sit on its active positions (zero elsewhere).
        ``order`` 0: precision and ``log det K``; 1: + first derivatives; 2: + second.
        """
        k, c, w, p1 = idx.size, self.c, self.w, self.slots - 1
        out = {"prec": np.zeros((k, c, w, w)), "logdet": np.zeros((k, c))}
        if order >= 1:
            out["d_prec"] = np.zeros((k, c, p1, w, w))
            out["d_logdet"] = np.zeros((k, c, p1))
        if order >= 2:
            out["dd_prec"] = np.zeros((k, c, p1, p1, w, w))
            out["dd_logdet"] = np.zeros((k, c, p1, p1))
        groups: dict[tuple[str, int, int], list[tuple[int, int]]] = {}
        kern: dict[str, Kernel] = {}
        framed: list[tuple[int, int]] = []     # TC blocks: one evaluation for all of them
        for a, i in enumerate(idx):
            for j in range(c):
                kj = self.kernels[i][j]
                if kj.name == "tc" and self.lengths[i, j] > 0:
                    framed.append((a, j))
                    continue
                kern[kj.name] = kj
                groups.setdefault((kj.name, int(self.lengths[i, j]), int(self.start[i, j])),
                                  []).append((a, j))
        if framed:
            rows, cols = np.array(framed).T
            t = tc_framed(x[rows, cols, 1], self.start[idx[rows], cols],
                          self.lengths[idx[rows], cols], w, order=0 if order == 0 else 2)
            out["prec"][rows, cols] = t.precision
            out["logdet"][rows, cols] = t.logdet
            if order >= 1:
                out["d_prec"][rows, cols, :1] = t.d_precision
                out["d_logdet"][rows, cols, :1] = t.d_logdet
            if order >= 2:
                out["dd_prec"][rows, cols, :1, :1] = t.dd_precision
                out["dd_logdet"][rows, cols, :1, :1] = t.dd_logdet
        for (name, length, s), members in groups.items():
            if length <= 0:
                continue
            kernel = kern[name]
            pk = kernel.n_coordinates
            rows = np.array([m[0] for m in members])
            cols = np.array([m[1] for m in members])
            eta = x[rows, cols, 1:1 + pk]
            t = kernel.evaluate(eta, length, order=0 if order == 0 else 2)
            e = s + length
            out["prec"][rows, cols, s:e, s:e] = t.precision
            out["logdet"][rows, cols] = t.logdet
            if order >= 1:
                out["d_prec"][rows, cols, :pk, s:e, s:e] = t.d_precision
                out["d_logdet"][rows, cols, :pk] = t.d_logdet
            if order >= 2:
                if t.dd_precision is None or t.dd_logdet is None:
                    dd, dl = kernel.second_derivatives(eta, length)
                else:
                    dd, dl = t.dd_precision, t.dd_logdet
                out["dd_prec"][rows, cols, :pk, :pk, s:e, s:e] = dd
                out["dd_logdet"][rows, cols, :pk, :pk] = dl
        return out

    # -- factor, value -----------------------------------------------------------------
    def factor(self, x: NDArray[np.float64], idx: NDArray[np.intp] | None = None,
               order: int = 2) -> dict[str, Any]:
        """Cholesky factors, posterior means and values of problems ``idx`` at slots ``x``.

        ``value`` is ``-2 log ML - N(1 + log 2π)``, ``inf`` where ``H`` is not positive
        definite or the fit is exact.
        """
        idx = np.arange(self.batch) if idx is None else np.asarray(idx, dtype=np.intp)
        x = np.asarray(x, dtype=float)
        k, c, w = idx.size, self.c, self.w
        self.n_evaluations[idx] += 1
        t = self.terms(x, idx, order)
        inv_scale = np.exp(-x[:, :, 0])                                   # (k, c)
        qb = t["prec"] * inv_scale[:, :, None, None]
        h = np.repeat(self.gram[None], k, axis=0)
        h5 = h.reshape(k, c, w, c, w)
        blocks = np.arange(c)
        h5[:, blocks, :, blocks, :] += qb.transpose(1, 0, 2, 3)
        act = self.active[idx]
        off = ~act
        if off.any():     # inactive positions: decoupled unit coordinates
            rr, cc = np.nonzero(off)
            h[rr, cc, :] = 0.0
            h[rr, :, cc] = 0.0
            h[rr, cc, cc] = 1.0
        b = self._cross_rows(idx) * act
        ok = np.ones(k, dtype=bool)
        low = np.empty_like(h)
        theta = np.empty((k, self.size))
        for a in range(k):     # LAPACK per problem: 20 % faster than numpy's batched call
            factor, info = lapack.dpotrf(h[a].T, lower=1, clean=1)    # h symmetric
            if info != 0:
                ok[a] = False
                factor = np.eye(self.size)
            low[a] = factor
            theta[a] = lapack.dpotrs(factor, b[a], lower=1)[0]
        th = theta.reshape(k, c, w)
        q_theta = np.einsum("kjx,kjxy,kjy->k", th, qb, th)
        e = self._c[idx] - theta @ self._r.T
        q = self._r2[idx] + np.sum(e * e, axis=1) + q_theta
        logdet_h = 2.0 * np.log(np.diagonal(low, axis1=1, axis2=2)).sum(axis=1)
        logdet_q = -np.sum(t["logdet"] + self.lengths[idx] * x[:, :, 0], axis=1)
        n = self.n_rows
        with np.errstate(divide="ignore", invalid="ignore"):
            value = n * np.log(q / n) + logdet_h - logdet_q
        ok &= (q > 0) & np.isfinite(value)
        value = np.where(ok, value, math.inf)
        return {"idx": idx, "x": x, "terms": t, "low": low, "theta": theta, "q": q,
                "value": value, "ok": ok, "inv_scale": inv_scale}

    # -- derivatives ---------------------------------------------------------------------
    def derivatives(self, f: dict[str, Any], hessian: bool = True
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None,
                               NDArray[np.float64]]:
        """Gradient (k, c, P) and Hessian (k, c P, c P) in the slots, and ``H⁻¹``.

        Needs ``f`` from :meth:`factor` with ``order >= 1`` (2 for the Hessian).
        Unused slots have zero gradient and zero rows and columns.
        """
        idx, t = f["idx"], f["terms"]
        k, c, w, slots = idx.size, self.c, self.w, self.slots
        n = self.n_rows
        q = f["q"]
        hinv = np.stack([_sym_inverse(f["low"][a]) for a in range(k)])
        lam = f["inv_scale"][:, :, None, None]
        qs = np.zeros((k, c, slots, w, w))
        qs[:, :, 0] = -t["prec"] * lam                       # ∂Q/∂ log λ_j
        qs[:, :, 1:] = t["d_prec"] * lam[:, :, None]         # ∂Q/∂ η_j
        dlogdet_q = np.zeros((k, c, slots))
        dlogdet_q[:, :, 0] = -self.lengths[idx]
        dlogdet_q[:, :, 1:] = -t["d_logdet"]
        hb = hinv.reshape(k, c, w, c, w).transpose(0, 1, 3, 2, 4)      # H⁻¹[j, l]
        blocks = np.arange(c)
        own = hb[:, blocks, blocks]                                      # (k, c, w, w)
        th = f["theta"].reshape(k, c, w)
        v = qs @ th[:, :, None, :, None]                                 # (k, c, P, w, 1)
        u = (th[:, :, None, None, :] @ v)[..., 0, 0]                     # (k, c, P)
        trace = np.einsum("kjxy,kjayx->kja", own, qs)
        scale = (n / q)[:, None, None]
        valid = self.valid[idx]
        grad = np.where(valid, scale * u + trace - dlogdet_q, 0.0)
        if not hessian:
            return grad, None, hinv
        # A[k, j, l, s, x, y] = (Q_js H⁻¹_jl)[x, y]: per block pair a (P w x w) @ (w x w)
        # product (a GEMM even for tridiagonal Q: the three-band form made this method
        # take 2.9 ms instead of 2.0 for five rows of 100 coefficients)
        rows = hinv.reshape(k, c, w, self.size)                          # H⁻¹[blk j, :]
        pairs = hinv.reshape(k, c, w, c, w).transpose(0, 1, 3, 2, 4)     # H⁻¹_jl
        a = (qs.reshape(k, c, 1, slots * w, w) @ pairs).reshape(k, c, c, slots, w, w)
        # tr(Q_a H⁻¹_jl Q_b H⁻¹_lj) = Σ_xy A[j, l, s, x, y] A[l, j, r, y, x]: per block
        # pair a (P x w²) @ (w² x P) product
        right = np.ascontiguousarray(a.transpose(0, 2, 1, 3, 5, 4)).reshape(
            k, c, c, slots, w * w)                                       # A[l, j, r, y, x]
        hess = -(a.reshape(k, c, c, slots, w * w) @ right.swapaxes(-1, -2)).transpose(
            0, 1, 3, 2, 4)                                               # [k, j, s, l, r]
        vt = v[..., 0]                                                   # (k, c, P, w)
        vrows = (vt @ rows).reshape(k, c, slots, c, w)                   # v_aᵀ H⁻¹[blk j, :]
        cross = np.einsum("kjslx,klrx->kjslr", vrows, vt)                # v_aᵀ H⁻¹ v_b
        hess -= 2.0 * (n / q)[:, None, None, None, None] * cross
        hess -= (n / q**2)[:, None, None, None, None] * (
            u[:, :, :, None, None] * u[:, None, None, :, :])
        # second derivatives within a block: Q_00 = Q/λ, Q_0s = -∂_s Q/λ, Q_ss' = ∂²_ss' Q/λ,
        # i.e. minus the first-derivative terms u and trace for the scale rows
        lam3 = f["inv_scale"][:, :, None, None]
        dd_u = np.einsum("kjx,kjabxy,kjy->kjab", th, t["dd_prec"], th) * lam3
        dd_t = np.einsum("kjyx,kjabxy->kjab", own, t["dd_prec"]) * lam3
        within = np.zeros((k, c, slots, slots))
        within[:, :, 0, :] = -(scale * u + trace)
        within[:, :, :, 0] = within[:, :, 0, :]
        within[:, :, 0, 0] = -(scale[..., 0] * u[:, :, 0] + trace[:, :, 0])
        within[:, :, 1:, 1:] = scale[..., None] * dd_u + dd_t + t["dd_logdet"]
        hess[:, blocks, :, blocks, :] += within.transpose(1, 0, 2, 3)
        flat = hess.reshape(k, c * slots, c * slots)
        mask = valid.reshape(k, c * slots)
        flat = flat * (mask[:, :, None] & mask[:, None, :])
        return grad, 0.5 * (flat + flat.swapaxes(1, 2)), hinv

    # -- posteriors -------------------------------------------------------------------------
    def fits(self, f: dict[str, Any], names: Sequence[str], *, n_free: Sequence[int],
             penalty: NDArray[np.float64], free: NDArray[np.float64],
             hessian: NDArray[np.float64] | None, converged: NDArray[np.bool_],
             hinv: NDArray[np.float64] | None = None) -> list[RowFit]:
        """The posterior of every problem of ``f`` as a :class:`RowFit`."""
        idx = f["idx"]
        hinv = np.stack([_sym_inverse(f["low"][a]) for a in range(idx.size)]) \
            if hinv is None else hinv
        out = []
        flat_cols = self.columns.ravel()
        c, w = self.c, self.w
        for a, i in enumerate(idx):
            act = np.flatnonzero(self.active[i])
            qb = f["terms"]["prec"][a] * f["inv_scale"][a][:, None, None]
            hb = hinv[a].reshape(c, w, c, w)
            shrunk = float(sum(np.sum(hb[j, :, j, :] * qb[j]) for j in range(c)))
            low = f["low"][a][np.ix_(act, act)]
            x = f["x"][a]
            coords = np.zeros((c, self.slots - 1))
            for j in range(c):
                coords[j, : self.p[i, j]] = x[j, 1:1 + self.p[i, j]]
            out.append(RowFit(
                kernel=names[a], log_scale=x[:, 0].copy(), coordinates=coords,
                n_free=int(n_free[a]),
                objective=float(f["value"][a]) + self.n_rows * LOG_2PI_1,
                mean=f["theta"][a][act].copy(), active=flat_cols[act].copy(),
                sigma2=float(f["q"][a]) / self.n_rows,
                cholesky=np.ascontiguousarray(low.T),
                effective_parameters=act.size - shrunk,
                n_evaluations=int(self.n_evaluations[i]), converged=bool(converged[a]),
                penalty=float(penalty[a]), free=free[a].copy(),
                hessian=np.zeros((0, 0)) if hessian is None else hessian[a].copy(),
            ))
        return out

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Lower and upper bounds of every slot, (B, c, P) each (unused slots: 0)."""
        lo = np.zeros((self.batch, self.c, self.slots))
        hi = np.zeros((self.batch, self.c, self.slots))
        lo[:, :, 0], hi[:, :, 0] = LOG_SCALE_BOUNDS
        for i in range(self.batch):
            for j, kernel in enumerate(self.kernels[i]):
                for s, (a, b) in enumerate(kernel.bounds(max(int(self.lengths[i, j]), 1))):
                    lo[i, j, 1 + s], hi[i, j, 1 + s] = a, b
        return lo, hi


@dataclass
class _Prior:
    """The hyperprior ``Σ_j (log λ_j - μ)²/s²`` on free ``[slots, μ]``."""

    spread: float | None
    c: int
    slots: int

    def add(self, z: NDArray[np.float64], value: NDArray[np.float64],
            grad: NDArray[np.float64] | None = None, hess: NDArray[np.float64] | None = None
            ) -> NDArray[np.float64]:
        """The penalty (k,), and add its gradient and Hessian in place."""
        if self.spread is None:
            return np.zeros(z.shape[0])
        s2 = self.spread**2
        scales = z[:, : self.c * self.slots : self.slots]                # (k, c)
        dev = scales - z[:, -1:]
        pen = np.sum(dev**2, axis=1) / s2
        if grad is not None:
            grad[:, : self.c * self.slots : self.slots] += 2.0 * dev / s2
            grad[:, -1] -= 2.0 * dev.sum(axis=1) / s2
        if hess is not None:
            pos = np.arange(0, self.c * self.slots, self.slots)
            hess[:, pos, pos] += 2.0 / s2
            hess[:, -1, -1] += 2.0 * self.c / s2
            hess[:, pos, -1] -= 2.0 / s2
            hess[:, -1, pos] -= 2.0 / s2
        return pen


def _newton(g: NDArray[np.float64], h: NDArray[np.float64], fixed: NDArray[np.bool_]
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Newton step of the free coordinates (k, m) and the Newton decrement (k,).

    Solves ``|H_FF| Δ_F = -g_F`` in coordinates scaled by ``√|diag H|``, with |·| the
    eigenvalues' absolute values (a saddle's negative curvature becomes positive: the step
    still descends).  Fixed coordinates get no step.
    """
    m = g.shape[1]
    keep = ~fixed
    rhs = np.where(fixed, 0.0, g)
    hf = h * (keep[:, :, None] & keep[:, None, :])
    hf[:, np.arange(m), np.arange(m)] += fixed
    sc = np.sqrt(np.clip(np.abs(np.diagonal(hf, axis1=1, axis2=2)), 1e-8, None))
    hs = hf / (sc[:, :, None] * sc[:, None, :])
    w, v = np.linalg.eigh(hs)
    w = np.abs(w)
    w = np.maximum(w, 1e-8 * np.maximum(w.max(axis=1, keepdims=True), 1e-300))
    proj = np.einsum("kij,ki->kj", v, rhs / sc)
    decrement = 0.5 * np.sum(proj**2 / w, axis=1)
    step = -np.einsum("kij,kj->ki", v, proj / w) / sc
    return np.where(fixed, 0.0, step), decrement


_KEPT = ("x", "low", "theta", "q", "value", "inv_scale")
"""What :meth:`RowBatch.fits` reads of a factorization (with the kernels' precisions)."""


def optimize(batch: RowBatch, start: NDArray[np.float64], spread: float | None,
             names: Sequence[str], *, max_iterations: int = MAX_ITERATIONS) -> list[RowFit]:
    """Minimize ``-2 log ML + hyperprior`` of every problem of ``batch`` by Newton's method.

    Parameters
    ----------
    batch : RowBatch
    start : array, shape (B, c P + 1)
        Starting free coordinates ``[slots, μ]`` (μ ignored without a hyperprior).
    spread : float or None
        Standard deviation of the hyperprior on ``log λ`` (None: none).
    names : sequence of str
        Each problem's kernel design (reported in its :class:`RowFit`).

    Returns
    -------
    list of RowFit
        One per problem, at its optimum.
    """
    k, c, slots = batch.batch, batch.c, batch.slots
    prior = _Prior(spread, c, slots)
    lo3, hi3 = batch.bounds()
    lo = np.concatenate([lo3.reshape(k, -1), np.full((k, 1), LOG_SCALE_BOUNDS[0])], axis=1)
    hi = np.concatenate([hi3.reshape(k, -1), np.full((k, 1), LOG_SCALE_BOUNDS[1])], axis=1)
    usable = np.concatenate([batch.valid.reshape(k, -1),
                             np.full((k, 1), spread is not None)], axis=1)
    m = usable.shape[1]
    z = np.where(usable, np.clip(np.asarray(start, dtype=float), lo, hi), 0.0)

    def slots_of(zz: NDArray[np.float64]) -> NDArray[np.float64]:
        return zz[:, :-1].reshape(-1, c, slots)

    f = batch.factor(slots_of(z))
    if not f["ok"].all():
        raise FloatingPointError("a start lies outside the domain of the likelihood")
    total = f["value"] + prior.add(z, f["value"])
    radius = np.full(k, MAX_STEP)
    done = np.zeros(k, dtype=bool)
    converged = np.zeros(k, dtype=bool)
    grad = np.zeros((k, m))
    hess = np.zeros((k, m, m))

    # the posterior at each problem's current point, kept for the result (no refactoring)
    state = {key: np.array(f[key]) for key in _KEPT}
    state["prec"] = np.array(f["terms"]["prec"])
    state["hinv"] = np.zeros((k, batch.size, batch.size))

    def derive(sel: NDArray[np.intp], fs: dict[str, Any]) -> None:
        g3, h3, hinv = batch.derivatives(fs, hessian=True)
        assert h3 is not None
        g = np.zeros((sel.size, m))
        g[:, :-1] = g3.reshape(sel.size, -1)
        h = np.zeros((sel.size, m, m))
        h[:, :-1, :-1] = h3
        prior.add(z[sel], fs["value"], g, h)
        grad[sel], hess[sel] = g, h
        for key in _KEPT:
            state[key][sel] = fs[key]
        state["prec"][sel] = fs["terms"]["prec"]
        state["hinv"][sel] = hinv

    derive(np.arange(k), f)
    for _ in range(max_iterations):
        live = np.flatnonzero(~done)
        if not live.size:
            break
        g, h, zl = grad[live], hess[live], z[live]
        fixed = ~usable[live] | ((zl <= lo[live] + 1e-9) & (g > 0)) | (
            (zl >= hi[live] - 1e-9) & (g < 0))
        newton, decrement = _newton(g, h, fixed)
        finished = decrement < DECREMENT_TOL
        done[live[finished]] = True
        converged[live[finished]] = True
        pending = np.flatnonzero(~finished)
        for _ in range(MAX_TRIALS):
            if not pending.size:
                break
            sel = live[pending]
            step = newton[pending]
            biggest = np.abs(step).max(axis=1, keepdims=True)
            step = step * np.minimum(1.0, radius[sel][:, None] / np.maximum(biggest, 1e-300))
            trial = np.clip(z[sel] + step, lo[sel], hi[sel])
            dz = trial - z[sel]
            slope = np.einsum("ki,ki->k", grad[sel], dz)       # < 0: a descent direction
            predicted = -(slope + 0.5 * np.einsum("ki,kij,kj->k", dz, hess[sel], dz))
            ft = batch.factor(slots_of(trial), sel, order=2)   # mostly accepted
            new_total = ft["value"] + prior.add(trial, ft["value"])
            accept = ft["ok"] & (slope < 0) & (new_total <= total[sel] + ARMIJO * slope)
            flat = ~accept & (np.abs(slope) < DECREMENT_TOL) & (
                np.abs(new_total - total[sel]) < DECREMENT_TOL)
            if accept.any():
                acc = sel[accept]
                # the radius update by the gain ratio (actual over predicted decrease)
                gain = (total[acc] - new_total[accept]) / np.maximum(predicted[accept], 1e-300)
                size = np.abs(dz[accept]).max(axis=1)
                grow = (gain > GOOD_GAIN) & (size >= 0.99 * radius[acc])
                radius[acc] = np.where(grow, np.minimum(2.0 * radius[acc], MAX_STEP),
                                       np.where(gain < POOR_GAIN, 0.5 * size, radius[acc]))
                z[acc] = trial[accept]
                total[acc] = new_total[accept]
                sub = {key: (val[accept] if isinstance(val, np.ndarray) and val.shape[:1]
                             == (sel.size,) else val) for key, val in ft.items()}
                sub["idx"] = acc
                sub["terms"] = {key: val[accept] for key, val in ft["terms"].items()}
                derive(acc, sub)
            if flat.any():
                done[sel[flat]] = True
                converged[sel[flat]] = True
            rejected = ~accept & ~flat
            radius[sel[rejected]] = SHRINK * np.abs(dz[rejected]).max(axis=1)
            pending = pending[rejected]
        if pending.size:          # no acceptable step: stuck (reported as not converged)
            done[live[pending]] = True
    final = {"idx": np.arange(k), "terms": {"prec": state["prec"]},
             **{key: state[key] for key in _KEPT}}
    pen = prior.add(z, final["value"])
    n_free = usable.sum(axis=1)
    return batch.fits(final, names, n_free=n_free, penalty=pen, free=z, hessian=hess,
                      converged=converged, hinv=state["hinv"])


class RowProblem:
    """One row with arbitrary blocks (a :class:`RowBatch` of one), for direct use and tests.

    Parameters
    ----------
    gram : array, shape (M, M)
    cross : array, shape (M,)
    yy : float
    n_rows : int
    blocks : sequence of int arrays
        Per input channel, the columns of ``gram`` of its active lags, first lag first.
    """

    def __init__(self, gram: NDArray[np.float64], cross: NDArray[np.float64], yy: float,
                 n_rows: int, blocks: Sequence[NDArray[np.intp]]) -> None:
        self.blocks = [np.asarray(b, dtype=np.intp) for b in blocks]
        self.n_channels = len(self.blocks)
        self.lengths = [b.size for b in self.blocks]
        w = max(self.lengths)
        cols = np.full((self.n_channels, w), -1, dtype=np.intp)
        for j, b in enumerate(self.blocks):
            cols[j, w - b.size:] = b
        self.args = (gram, np.asarray(cross, dtype=float)[None], np.array([float(yy)]),
                     int(n_rows), cols, np.zeros((1, self.n_channels), dtype=np.intp))
        self.active = np.concatenate(self.blocks)

    def _batch(self, kernel: Kernel | Sequence[Kernel]) -> RowBatch:
        kernels = [kernel] * self.n_channels if isinstance(kernel, Kernel) else list(kernel)
        return RowBatch(*self.args, [kernels])

    @property
    def n_parameters(self) -> int:
        """Active coefficients n."""
        return int(self.active.size)

    def slots(self, kernel: Kernel | Sequence[Kernel], x: NDArray[np.float64]
              ) -> NDArray[np.float64]:
        """The slots (1, c, P) of full ``x = [log λ (c), η_1, …, η_c]``."""
        batch = self._batch(kernel)
        out = np.zeros((1, batch.c, batch.slots))
        out[0, :, 0] = x[: batch.c]
        pos = batch.c
        for j, kj in enumerate(batch.kernels[0]):
            out[0, j, 1:1 + kj.n_coordinates] = x[pos: pos + kj.n_coordinates]
            pos += kj.n_coordinates
        return out

    def _to_full(self, batch: RowBatch, arr: NDArray[np.float64]) -> NDArray[np.float64]:
        """Slots (c, P[, c, P]) in the order of the full x."""
        order = [j * batch.slots for j in range(batch.c)] + [
            j * batch.slots + 1 + s for j, kj in enumerate(batch.kernels[0])
            for s in range(kj.n_coordinates)]
        flat = arr.reshape(batch.c * batch.slots, -1)
        if flat.shape[1] == 1:
            return flat[order, 0]
        return flat[np.ix_(order, order)]

    def objective(self, kernel: Kernel | Sequence[Kernel], x: NDArray[np.float64]
                  ) -> tuple[float, NDArray[np.float64]]:
        """``-2 log p(y | λ, η) - N (1 + log 2π)`` and its gradient in the full ``x``."""
        batch = self._batch(kernel)
        f = batch.factor(self.slots(kernel, np.asarray(x, dtype=float)), order=1)
        if not f["ok"][0]:
            return math.inf, np.zeros_like(np.asarray(x, dtype=float))
        g, _, _ = batch.derivatives(f, hessian=False)
        return float(f["value"][0]), self._to_full(batch, g[0])

    def hessian(self, kernel: Kernel | Sequence[Kernel], x: NDArray[np.float64]
                ) -> NDArray[np.float64]:
        """The Hessian of ``-2 log p(y | λ, η)`` in the full ``x``."""
        batch = self._batch(kernel)
        f = batch.factor(self.slots(kernel, np.asarray(x, dtype=float)))
        _, h, _ = batch.derivatives(f)
        assert h is not None
        return self._to_full(batch, h[0])

    def value(self, kernel: Kernel | Sequence[Kernel], x: NDArray[np.float64]) -> float:
        """``-2 log p(y | λ, η)`` (with its constant) at the full ``x``."""
        f = self._batch(kernel).factor(self.slots(kernel, np.asarray(x, dtype=float)), order=0)
        return float(f["value"][0]) + self.args[3] * LOG_2PI_1

    def row_fit(self, kernel: Kernel | Sequence[Kernel], x: NDArray[np.float64]) -> RowFit:
        """The posterior at the full hyperparameters ``x``."""
        batch = self._batch(kernel)
        f = batch.factor(self.slots(kernel, np.asarray(x, dtype=float)), order=0)
        if not f["ok"][0]:
            raise FloatingPointError("the posterior precision is not positive definite")
        fit = batch.fits(f, ["row"], n_free=[len(x)], penalty=np.zeros(1),
                         free=np.zeros((1, 0)), hessian=None, converged=np.ones(1, bool))[0]
        return fit

    def optimize(self, kernel: Kernel | Sequence[Kernel], start: NDArray[np.float64],
                 spread: float | None) -> RowFit:
        """Maximize the (penalized) marginal likelihood from the full ``start`` (with μ the
        mean log scale)."""
        batch = self._batch(kernel)
        sl = self.slots(kernel, np.asarray(start, dtype=float)).reshape(1, -1)
        z0 = np.concatenate([sl, [[float(np.mean(start[: batch.c]))]]], axis=1)
        return optimize(batch, z0, spread, ["row"])[0]
