"""What makes records unusable for the AR method, checked with messages that say how to fix it.

- non-finite samples (NaN, inf),
- too few samples for the requested order,
- a constant channel (zero variance),
- linearly dependent channels (singular lag-0 covariance),
- a singular innovation covariance: a channel that is an exact linear function of the
  past (a pilot output with no remnant, an aircraft output with no disturbance).  The
  method needs one independent noise source per channel (the paper's assumption 4:
  ``H_r`` and ``H_g`` nonsingular).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from pilotid.identification.errors import (
    ConstantChannelError,
    InsufficientDataError,
    NonFiniteDataError,
    SingularCovarianceError,
)
from pilotid.identification.records import Record

__all__ = [
    "SINGULAR_TOLERANCE",
    "check_constant",
    "check_finite",
    "check_innovations",
    "check_lag0",
    "check_lengths",
]

SINGULAR_TOLERANCE = 1e-10
"""A one-step prediction-error variance below this fraction of the channel's variance
(or an innovation correlation matrix with an eigenvalue below it) counts as singular.
Exactly predictable channels reach ~1e-25 in double precision; a nearly integrating
channel such as heading at dt = 0.052 s stays above ~1e-6."""


def check_finite(
    blocks: Sequence[NDArray[np.float64]], names: Sequence[str], labels: Sequence[str]
) -> None:
    """Raise :class:`NonFiniteDataError` naming the first NaN/inf sample.

    ``blocks[r]`` holds the columns ``names`` of the record labelled ``labels[r]``.
    """
    for values, label in zip(blocks, labels, strict=True):
        if np.isfinite(values).all():
            continue
        bad = ~np.isfinite(values)
        if bad.any():
            row, col = (int(i[0]) for i in np.nonzero(bad))
            kind = "NaN" if np.isnan(values[row, col]) else "an infinite value"
            raise NonFiniteDataError(
                f"channel {names[col]!r} of {label} has {kind} at row {row} "
                f"({int(bad.sum())} non-finite samples in all); remove or interpolate "
                "non-finite samples before identification"
            )


def check_lengths(
    records: Sequence[Record], *, order: int, d: int, n_effective: int, method: str
) -> None:
    """Raise :class:`InsufficientDataError` if the records cannot support ``order``.

    Every record needs more than ``order`` samples, and the samples the fit uses
    (``n_effective``: all samples for Yule-Walker, regression rows for least squares)
    must exceed ``(order + 1) d`` so that the covariance of every order is estimable.
    """
    for record in records:
        if record.n_samples <= order:
            raise InsufficientDataError(
                f"{record.label} has {record.n_samples} samples, too few for AR order "
                f"{order} (needs more than {order}); lower max_order (--max-order) or "
                "supply a longer record"
            )
    need = (order + 1) * d
    if n_effective <= need:
        total = sum(r.n_samples for r in records)
        used = (f"got {n_effective} in {len(records)} record(s)" if n_effective == total else
                f"got {n_effective} of the {total} in {len(records)} record(s) (a regression "
                f"uses each record's samples after its first {order})")
        raise InsufficientDataError(
            f"AR order {order} with {d} channels needs more than {need} samples for "
            f"{method}, {used}; lower max_order (--max-order) or supply longer or more "
            "records"
        )


def check_constant(
    blocks: Sequence[NDArray[np.float64]], names: Sequence[str], labels: Sequence[str]
) -> None:
    """Raise :class:`ConstantChannelError` for a channel constant in every record."""
    spans = np.array([np.ptp(values, axis=0) for values in blocks])
    constant = np.flatnonzero(np.all(spans == 0, axis=0))
    if constant.size:
        column = int(constant[0])
        name, value = names[column], blocks[0][0, column]
        raise ConstantChannelError(
            f"channel {name!r} is constant (every sample is {value:g}) in "
            f"{', '.join(labels)}; it carries no information and makes "
            "the covariance singular; drop it from the pilot/aircraft channels"
        )


def _dependent(corr: NDArray[np.float64], names: Sequence[str]) -> tuple[float, list[str]]:
    w, v = np.linalg.eigh(corr)
    vec = np.abs(v[:, 0])
    involved = [names[i] for i in np.flatnonzero(vec > 0.1 * vec.max())]
    return float(w[0]), involved


def check_lag0(c0: NDArray[np.float64], names: Sequence[str]) -> None:
    """Raise :class:`SingularCovarianceError` if channels are linearly dependent at lag 0."""
    s = np.sqrt(np.diag(c0))
    lowest, involved = _dependent(c0 / np.outer(s, s), names)
    if lowest < SINGULAR_TOLERANCE:
        raise SingularCovarianceError(
            f"channels {', '.join(map(repr, involved))} are linearly dependent (their "
            "lag-0 correlation matrix is singular); drop the redundant channel"
        )


def check_innovations(
    sigmas: NDArray[np.float64],
    variances: NDArray[np.float64],
    names: Sequence[str],
    pilot: Sequence[str],
    *,
    orders: Sequence[int] | None = None,
) -> None:
    """Raise :class:`SingularCovarianceError` if an innovation covariance is singular.

    Parameters
    ----------
    sigmas : array, shape (n, d, d)
        Innovation covariances (one per order checked).
    variances : array, shape (d,)
        Variance of each channel (lag-0 covariance diagonal).
    names, pilot : sequence of str
        Channel names of the model and which of them are pilot outputs.
    orders : sequence of int, optional
        The AR order of each ``sigmas`` entry (default ``0..n-1``), for the message.
    """
    orders = list(range(len(sigmas))) if orders is None else list(orders)
    diagonals = np.diagonal(sigmas, axis1=-2, axis2=-1)
    relative = diagonals / variances
    scale = np.sqrt(np.clip(diagonals, np.finfo(float).tiny, None))
    lowest = np.linalg.eigvalsh(sigmas / (scale[:, :, None] * scale[:, None, :]))[:, 0]
    bad = np.flatnonzero(
        np.any(relative < SINGULAR_TOLERANCE, axis=1) | (lowest < SINGULAR_TOLERANCE)
    )
    if not bad.size:
        return
    k = int(bad[0])
    order, sigma = orders[k], sigmas[k]
    low = np.flatnonzero(relative[k] < SINGULAR_TOLERANCE)
    if low.size:
        name = names[int(low[0])]
        if name in pilot:
            why = (
                "a pilot channel with no remnant cannot be identified; add remnant or "
                "drop the channel"
            )
        else:
            why = (
                "an aircraft channel with no noise source of its own (no disturbance "
                "reaches it) cannot be identified; add disturbance or drop the channel"
            )
        raise SingularCovarianceError(
            f"innovation covariance is singular at order {order}: channel {name!r} is "
            f"an exact linear function of the past (one-step prediction error "
            f"{relative[k, low[0]]:.1e} of its variance) — {why}"
        )
    s = np.sqrt(np.diag(sigma))
    _, involved = _dependent(sigma / np.outer(s, s), names)
    raise SingularCovarianceError(
        f"innovation covariance is singular at order {order}: the prediction errors of "
        f"{', '.join(map(repr, involved))} are exactly linearly dependent (one is a fixed "
        "combination of the others); drop one of them"
    )
