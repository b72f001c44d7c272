"""The AR identifier: settings in the constructor, records in :meth:`ARIdentifier.fit`.

The fitted vector is ``X(n) = [π(n); Θ(n)]`` (pilot outputs first, then aircraft
outputs, as in the paper), modelled as ``X(n) = Σ_{k=1..K} A(k) X(n-k) + W(n)``
(Eq. 11) with TIMSAC's conventions: each record demeaned by its own mean, order chosen
by AIC or MFPE over 0..max_order (FPEC).

Methods
-------
``"least-squares"`` (the default)
    One Householder QR of the lagged regression gives every order (MULBAR); the
    selected order is then refitted on every row it allows (statsmodels' ``VAR.fit``).
``"yule-walker"``
    Biased (1/N) autocovariances (MULCOR) and Whittle's recursion (MULMAR/FPEC): the
    paper's and TIMSAC's method, always stable, and the fastest.
``"regularized"``
    Every row a kernel-regularized ARX regression on ``lag_window`` lags of every
    channel, its prior tuned by empirical Bayes (TC/DC/DI/SS kernels, a scale per input
    channel, kernel and delay by ABIC; :mod:`~pilotid.identification.regularized`), with
    posterior bands.  No order is selected: the lag window is the order, and AIC/MFPE of
    least squares are reported alongside.

Which method is the default is decided by validation against ground truth
(``benchmarks/identification_accuracy.py``), which favours least squares: the 1/N
autocovariances pull poles near the unit circle toward the origin, and the closed loop
of a transport on approach has several (a lightly damped Dutch roll, a nearly
integrating heading).  On the synthetic loop of
:mod:`~pilotid.identification.examples` at the paper's N = 1200, Yule-Walker inflates
the innovation variances of φ and β seven- and twenty-five-fold and the resulting
cross-correlations make the structure check fail (|ε| = 0.23 where the truth is 0);
least squares recovers them within sampling error.  On a Dutch-roll AR(2) with poles at
radius 0.993, Yule-Walker gives ``a1 = 1.75, a2 = -0.75`` for ``1.982, -0.987``
(mean of 20 records), least squares ``1.981, -0.985``.  AIC is the default order rule
(MFPE selects the same order in the cases examined); both criteria are always computed
(``results.criteria``) and ``results.refit(method=...)`` fits the other method to the
same data.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pilotid.identification.autocov import autocovariance, demean
from pilotid.identification.checks import (
    check_constant,
    check_finite,
    check_innovations,
    check_lag0,
    check_lengths,
)
from pilotid.identification.criteria import CRITERIA, criterion_values
from pilotid.identification.errors import (
    IdentificationWarning,
    SettingError,
    SingularCovarianceError,
)
from pilotid.identification.frequency import OmegaSpec
from pilotid.identification.inputs import RecordLike, as_records
from pilotid.identification.least_squares import (
    fit_least_squares,
    lagged_design,
    qr_r,
    residual_covariances,
)
from pilotid.identification.process import ARProcess
from pilotid.identification.records import Record, as_names
from pilotid.identification.regularized import (
    DEFAULT_KERNEL,
    DEFAULT_LAG_WINDOW,
    DEFAULT_SCALE_SPREAD,
    DELAY_CHOICES,
    KERNEL_CHOICES,
    fit_regularized,
)
from pilotid.identification.results import ARResults, record_fields
from pilotid.identification.threads import blas_threads
from pilotid.identification.yule_walker import whittle

__all__ = ["DEFAULT_LAG_SPAN_S", "DEFAULT_MAX_ORDER", "HUMAN_DELAY_S", "METHODS", "ARIdentifier",
           "Settings", "default_max_order", "short_delay_search_note"]

METHODS: tuple[str, ...] = ("least-squares", "yule-walker", "regularized")
"""Fitting methods."""

DEFAULT_MAX_ORDER = 20
"""Largest order searched when neither ``max_order`` nor ``order`` is given (20 lags of
0.052 s span 1 s, several pilot delays and a Dutch-roll period); at a shorter step the
default spans :data:`DEFAULT_LAG_SPAN_S` (:func:`default_max_order`)."""
DEFAULT_LAG_SPAN_S = 1.0
"""Time the default search's lags span, s: a human operator's effective delay (0.2-0.3 s)
and its equalization fit in it at any sampling rate (100 lags at 100 Hz)."""


HUMAN_DELAY_S = 0.3
"""Longest effective delay of a human operator the regularized pilot rows are expected to
cover (0.2-0.3 s, as for :data:`DEFAULT_LAG_SPAN_S`): at a step shorter than
``HUMAN_DELAY_S / MAX_DELAY`` (0.03 s) their delay search ends before it, and the fit warns
(:func:`short_delay_search_note`)."""


def short_delay_search_note(dt: float, lag_window: int) -> str | None:
    """The warning of a regularized fit whose pilot rows' delay search ends before
    :data:`HUMAN_DELAY_S` at this step, or None."""
    from pilotid.identification.tuning import MAX_DELAY, PILOT_WINDOW

    delays = min(MAX_DELAY, PILOT_WINDOW, int(lag_window))
    lags = min(PILOT_WINDOW, int(lag_window))
    if delays * float(dt) >= HUMAN_DELAY_S:
        return None
    return (
        f"at dt = {dt:g} s the regularized pilot rows search delays up to {delays} samples "
        f"({delays * dt:.2f} s) and take {lags} lags ({lags * dt:.2f} s), less than a human "
        f"operator's effective delay of 0.2-0.3 s: their describing functions approximate "
        f"the delay within that window; least squares' default search spans "
        f"{DEFAULT_LAG_SPAN_S:g} s at any step, or resample the record to a step of about "
        f"0.05 s for the regularized method"
    )


def default_max_order(dt: float | None) -> int:
    """The default ``max_order``: ``max(20, ceil(1 s / dt))`` (20 when ``dt`` is unknown)."""
    if dt is None:
        return DEFAULT_MAX_ORDER
    return max(DEFAULT_MAX_ORDER, math.ceil(DEFAULT_LAG_SPAN_S / float(dt) - 1e-9))


@dataclass(frozen=True)
class Settings:
    """Validated settings of an :class:`ARIdentifier` (see its parameters)."""

    method: str
    criterion: str
    max_order: int
    order: int | None
    omega_rad_s: OmegaSpec | None
    bands: float | None
    n_bootstrap: int
    seed: int | None
    structure_threshold: float
    kernel: str = DEFAULT_KERNEL
    lag_window: int = DEFAULT_LAG_WINDOW
    delay: int | str = "auto"
    scale_spread: float | None = DEFAULT_SCALE_SPREAD


def _choice(name: str, value: object, allowed: Sequence[str]) -> str:
    text = str(value).strip().lower().replace("_", "-")
    aliases = {"yw": "yule-walker", "ls": "least-squares", "yulewalker": "yule-walker"}
    text = aliases.get(text, text)
    if text not in allowed:
        raise SettingError(f"{name} must be one of {', '.join(map(repr, allowed))}; got {value!r}")
    return text


def _regularized_settings(identifier: Any) -> dict[str, Any]:
    """``kernel``, ``lag_window``, ``delay`` and ``scale_spread`` checked and normalized."""
    kernel = _choice("kernel", identifier.kernel, KERNEL_CHOICES)
    window = identifier.lag_window
    lag_window = DEFAULT_LAG_WINDOW if window is None else _integer("lag_window", window,
                                                                    minimum=1)
    delay = identifier.delay
    if isinstance(delay, str):
        delay = delay.strip().lower()
        if delay not in DELAY_CHOICES:
            raise SettingError(
                f"delay must be 'auto', 'none' or a whole number of samples; got {delay!r}"
            )
    else:
        delay = _integer("delay", delay, minimum=1)
        if delay > lag_window:
            raise SettingError(f"delay={delay} must not exceed lag_window={lag_window}")
    spread = identifier.scale_spread
    if spread is not None:
        if (
            isinstance(spread, bool)
            or not isinstance(spread, (int, float))
            or not (math.isfinite(float(spread)) and float(spread) > 0)
        ):
            raise SettingError(f"scale_spread must be a positive number or None; got {spread!r}")
        spread = float(spread)
    return {"kernel": kernel, "lag_window": lag_window, "delay": delay, "scale_spread": spread}


def _integer(name: str, value: object, *, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise SettingError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


class ARIdentifier:
    """Identify pilot and aircraft dynamics with a multivariate AR model.

    Parameters (keyword-only; stored as given and validated in :meth:`fit`)
    ----------
    method : {"least-squares", "yule-walker"}
        Fitting method (see the module docstring; default ``"least-squares"``).
    criterion : {"aic", "mfpe"}
        Order-selection rule (both are always computed and reported).
    max_order : int, optional
        Largest order searched (default :data:`DEFAULT_MAX_ORDER`, or ``order``).
    order : int, optional
        Use this order instead of selecting one (criteria still reported up to
        ``max_order``).
    omega_rad_s : SPEC or array, optional
        Default frequency grid of the results, rad/s (``"log:0.1:60:256"``, a file, or
        values; default: 256 log-spaced points over the three decades below Nyquist).
    bands : float, optional
        Confidence level (e.g. 0.9) of the bands included in ``to_dict()``; ``None``
        for no bands.  Bands are always available from ``results.bands()``.
    n_bootstrap : int
        Parametric-bootstrap replicates for the bands.
    seed : int, optional
        Seed of the bootstrap (``None``: fresh entropy).
    structure_threshold : float
        Largest |ε_ij| between a pilot and an aircraft innovation for which the
        compensatory structure of Fig. 1 is accepted (default 0.2; the paper's Table 4
        accepts 0.16).
    kernel : {"tc-dc", "tc", "dc", "di", "ss", "auto"}
        ``method="regularized"``: the kernel design of every row (default ``"tc-dc"``: TC
        on the other channels' lags, DC on the row's own lags), or ``"auto"`` (per row,
        lowest ABIC).
    lag_window : int, optional
        ``method="regularized"``: lags of every row (default
        :data:`~pilotid.identification.regularized.DEFAULT_LAG_WINDOW`).
    delay : "auto", "none" or int
        ``method="regularized"``: first lag, samples, of the other role's inputs in each
        row (``"auto"``: chosen by ABIC among 1..10).
    scale_spread : float or None
        ``method="regularized"``: standard deviation of the hyperprior on the log scales
        of a row's inputs (``None``: pure type-II maximum likelihood).

    Examples
    --------
    >>> results = ARIdentifier(criterion="mfpe", max_order=12).fit(record)  # doctest: +SKIP
    >>> results.pilot_frf([0.5, 1.0, 2.0])  # doctest: +SKIP
    """

    def __init__(
        self,
        *,
        method: str = "least-squares",
        criterion: str = "aic",
        max_order: int | None = None,
        order: int | None = None,
        omega_rad_s: OmegaSpec | None = None,
        bands: float | None = None,
        n_bootstrap: int = 200,
        seed: int | None = None,
        structure_threshold: float = 0.2,
        kernel: str = DEFAULT_KERNEL,
        lag_window: int | None = None,
        delay: int | str = "auto",
        scale_spread: float | None = DEFAULT_SCALE_SPREAD,
    ) -> None:
        self.method = method
        self.criterion = criterion
        self.max_order = max_order
        self.order = order
        self.omega_rad_s = omega_rad_s
        self.bands = bands
        self.n_bootstrap = n_bootstrap
        self.seed = seed
        self.structure_threshold = structure_threshold
        self.kernel = kernel
        self.lag_window = lag_window
        self.delay = delay
        self.scale_spread = scale_spread

    _PARAMS = (
        "method",
        "criterion",
        "max_order",
        "order",
        "omega_rad_s",
        "bands",
        "n_bootstrap",
        "seed",
        "structure_threshold",
        "kernel",
        "lag_window",
        "delay",
        "scale_spread",
    )

    def get_params(self) -> dict[str, Any]:
        """The constructor parameters as a dict."""
        return {name: getattr(self, name) for name in self._PARAMS}

    def set_params(self, **params: Any) -> ARIdentifier:
        """Set constructor parameters (unknown names raise :class:`SettingError`)."""
        for name, value in params.items():
            if name not in self._PARAMS:
                raise SettingError(
                    f"unknown setting {name!r}; settings are {', '.join(self._PARAMS)}"
                )
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"ARIdentifier({params})"

    def validated_settings(self, dt: float | None = None) -> Settings:
        """Check every parameter and return them normalized.

        ``dt`` (s), when known, sets the default ``max_order``: the lags of
        :data:`DEFAULT_LAG_SPAN_S`, at least :data:`DEFAULT_MAX_ORDER`.

        Raises
        ------
        SettingError
            Naming the parameter, the allowed values and the value given.
        """
        method = _choice("method", self.method, METHODS)
        criterion = _choice("criterion", self.criterion, CRITERIA)
        order = None if self.order is None else _integer("order", self.order, minimum=0)
        regularized = _regularized_settings(self)
        if method == "regularized" and order is not None:
            raise SettingError(
                f"order={order} does not apply to method='regularized', which selects no "
                f"order: its lag window is lag_window={regularized['lag_window']}; leave "
                "order unset"
            )
        if self.max_order is None:
            max_order = default_max_order(dt) if order is None else order
            if method == "regularized":
                max_order = min(max_order, regularized["lag_window"])
        else:
            max_order = _integer("max_order", self.max_order, minimum=0)
        if order is not None and order > max_order:
            raise SettingError(f"order={order} must not exceed max_order={max_order}")
        if method == "regularized" and max_order > regularized["lag_window"]:
            raise SettingError(
                f"max_order={max_order} (the least-squares criteria reported beside the "
                f"regularized fit) must not exceed lag_window={regularized['lag_window']}"
            )
        bands = self.bands
        if bands is not None:
            if (
                isinstance(bands, bool)
                or not isinstance(bands, (int, float))
                or not (0 < float(bands) < 1)
            ):
                raise SettingError(
                    f"bands must be a confidence level between 0 and 1 (e.g. 0.9) or None; "
                    f"got {bands!r}"
                )
            bands = float(bands)
        n_bootstrap = _integer("n_bootstrap", self.n_bootstrap, minimum=10)
        seed = None if self.seed is None else _integer("seed", self.seed, minimum=0)
        threshold = self.structure_threshold
        if (
            isinstance(threshold, bool)
            or not isinstance(threshold, (int, float))
            or not (0 < float(threshold) <= 1)
        ):
            raise SettingError(f"structure_threshold must be a number in (0, 1]; got {threshold!r}")
        return Settings(
            method=method,
            criterion=criterion,
            max_order=max_order,
            order=order,
            omega_rad_s=self.omega_rad_s,
            bands=bands,
            n_bootstrap=n_bootstrap,
            seed=seed,
            structure_threshold=float(threshold),
            **regularized,
        )

    def fit(
        self,
        data: RecordLike | Sequence[RecordLike],
        *,
        dt: float | None = None,
        pilot: Sequence[str] | str | None = None,
        aircraft: Sequence[str] | str | None = None,
        channels: Sequence[str] | str | None = None,
        forcing: Sequence[str] | str | None = None,
    ) -> ARResults:
        """Fit the AR model to one or several records of the same configuration.

        Parameters
        ----------
        data
            A :class:`~pilotid.identification.records.Record`, a DataFrame, an
            ``(n_samples, n_channels)`` array (with ``channels``), a file path, or a
            list of them (pooled: one model, no lagged pair across a record boundary).
        dt : float, optional
            Sampling interval, s (required for arrays; overrides the records').
        pilot, aircraft : sequence of str, optional
            Pilot and aircraft channel names (override the records' roles).
        channels : sequence of str, optional
            Column names of array inputs.
        forcing : sequence of str, optional
            Forcing channels that enter the model as known inputs (an ARX model,
            :mod:`~pilotid.identification.arx`); default the records' ``forcing`` role
            (what ``pilotid simulate --forcing`` and ``simulate-tracking`` write); ``()``
            or ``"none"``: none.

        Returns
        -------
        ARResults

        Raises
        ------
        SettingError, RecordError, SingularCovarianceError
            For invalid settings or unusable records, with a message naming the fix.
        """
        self.validated_settings()  # bad settings are refused before the records are read
        records = as_records(data, dt=dt, pilot=pilot, aircraft=aircraft, channels=channels)
        if forcing is not None:
            names = () if forcing == "none" else as_names(forcing, "forcing channel")
            clash = sorted(set(names) & {*records[0].pilot, *records[0].aircraft})
            if clash:
                raise SettingError(
                    f"forcing channel(s) {', '.join(clash)} are pilot or aircraft channels of "
                    "the model; a forcing is a known input, not a modelled output"
                )
            records = [dataclasses.replace(
                r, forcing=names, instrument=tuple(n for n in r.instrument if n not in names))
                for r in records]
        settings = self.validated_settings(dt=records[0].dt)
        # One BLAS thread for a small QR (faster, see threads.py); the default for large ones.
        order = settings.lag_window if settings.method == "regularized" else settings.max_order
        width = (order + 1) * (len(records[0].pilot) + len(records[0].aircraft)
                               + len(records[0].forcing))
        with blas_threads(sum(r.n_samples for r in records) * width**2):
            return fit_records(records, settings)


def _roles(record: Record) -> tuple[tuple[str, ...], tuple[str, ...]]:
    if not record.pilot:
        raise SettingError(
            f"no pilot channels for {record.label}: pass pilot=[...] (--pilot on the command "
            "line, e.g. delta_w,delta_p) or list them in the record's sidecar"
        )
    if not record.aircraft:
        raise SettingError(
            f"no aircraft channels for {record.label}: pass aircraft=[...] (--aircraft on "
            "the command line, e.g. phi,psi,beta) or list them in the record's sidecar"
        )
    return record.pilot, record.aircraft


def _forcing_of(records: Sequence[Record]) -> tuple[str, ...]:
    """The forcing channels every record shares (its ``forcing`` role)."""
    forcing = records[0].forcing
    for r in records[1:]:
        if r.forcing != forcing:
            raise SettingError(
                f"the records to pool have different forcing channels ({records[0].label}: "
                f"{', '.join(forcing) or 'none'}; {r.label}: {', '.join(r.forcing) or 'none'}); "
                "pass forcing=[...] (--forcing) to say which enter the model"
            )
    return forcing


def fit_records(records: Sequence[Record], settings: Settings) -> ARResults:
    """Fit coerced records with validated settings (the body of :meth:`ARIdentifier.fit`).

    Records with forcing channels, or with an aircraft channel that has no innovation of
    its own, go to the ARX branch (:mod:`~pilotid.identification.exogenous_fit`).
    """
    from pilotid.identification.exogenous_fit import deterministic_channels, fit_exogenous

    pilot, aircraft = _roles(records[0])
    forcing = _forcing_of(records)
    names = (*pilot, *aircraft)
    d = len(names)
    blocks = [r.columns(names) for r in records]
    labels = [r.label for r in records]
    check_finite(blocks, names, labels)
    inputs = None
    if forcing:
        u_blocks = [r.columns(forcing) for r in records]
        check_finite(u_blocks, forcing, labels)
        _check_forcing_varies(u_blocks, forcing, labels)
    max_order = settings.max_order
    n_total = sum(r.n_samples for r in records)
    window = settings.lag_window if settings.method == "regularized" else max_order
    rows = n_total - len(records) * window
    n_effective = n_total if settings.method == "yule-walker" else rows
    check_lengths(records, order=window, d=d + len(forcing), n_effective=n_effective,
                  method=settings.method)
    check_constant(blocks, names, labels)
    segments, means = demean(blocks)
    if forcing:
        inputs, _ = demean(u_blocks)
    lag0 = sum(s.T @ s for s in segments) / n_total
    variances = np.diag(lag0)
    check_lag0(lag0, names)
    if settings.method == "regularized":
        return _fit_regularized(records, settings, segments, means, variances, inputs)
    exo = {"pilot": pilot, "aircraft": aircraft, "forcing": forcing, "variances": variances}
    if forcing:
        return fit_exogenous(records, settings, segments, means, inputs, **exo)

    yule_walker = None
    if settings.method == "yule-walker":
        cov, _ = autocovariance(segments, max_order)
        try:
            yule_walker = whittle(cov, max_order)
        except SingularCovarianceError:
            # Perhaps an aircraft channel without innovation: the exact fit tells.
            ls = residual_covariances(
                qr_r(lagged_design(segments, max_order), overwrite=True), d, rows)
            found = deterministic_channels(ls, variances, names, aircraft)
            if not found:
                raise
            return fit_exogenous(records, settings, segments, means, None,
                                 deterministic=found, **exo)
        sigmas = yule_walker.sigmas
    else:
        sigmas = residual_covariances(
            qr_r(lagged_design(segments, max_order), overwrite=True), d, rows
        )
    found = deterministic_channels(sigmas, variances, names, aircraft)
    if found:
        return fit_exogenous(records, settings, segments, means, None, deterministic=found,
                             **exo)
    check_innovations(sigmas, variances, names, pilot)
    criteria = criterion_values(sigmas, n_effective)
    if settings.order is None:
        order = int(np.argmin(criteria[settings.criterion]))
    else:
        order = settings.order

    # The exact (unpadded) regression at the chosen order: the final model for least
    # squares, and for Yule-Walker the test that no channel is exactly predictable
    # (the 1/N autocovariances hide that behind end effects of order K/N).
    exact = fit_least_squares(segments, order)
    if exact.n_rows > (order + 2) * d:  # enough rows for the exact test to mean something
        found = deterministic_channels(exact.sigma[None], variances, names, aircraft)
        if found:
            return fit_exogenous(records, settings, segments, means, None, deterministic=found,
                                 **exo)
        check_innovations(exact.sigma[None], variances, names, pilot, orders=[order])
    if yule_walker is not None:
        coefficients, sigma = yule_walker.coefficients(order), yule_walker.sigmas[order]
    else:
        coefficients, sigma = exact.coefficients, exact.sigma

    process = ARProcess.from_coefficients(
        coefficients, sigma, records[0].dt, channels=names, pilot=pilot, aircraft=aircraft
    )
    notes = _warnings(settings, order, process)
    for note in notes:
        warnings.warn(note, IdentificationWarning, stacklevel=3)
    return ARResults(
        process=process,
        method=settings.method,
        criterion=settings.criterion,
        order=order,
        max_order=max_order,
        criteria=criteria,
        n_effective=n_effective,
        means=means,
        **record_fields(records, names, settings),
        warnings=tuple(notes),
    )


def _check_forcing_varies(blocks: Sequence[np.ndarray], forcing: Sequence[str],
                          labels: Sequence[str]) -> None:
    spans = np.array([np.ptp(b, axis=0) for b in blocks])
    constant = np.flatnonzero(np.all(spans == 0, axis=0))
    if constant.size:
        raise SettingError(
            f"forcing channel {forcing[int(constant[0])]!r} is constant in {', '.join(labels)}; "
            "a constant input carries no information: leave it out of forcing (--forcing)"
        )


GRAM_SCREEN = 1e-8
"""A channel whose least-squares one-step variance from the lagged Gram matrix is at least
this fraction of its variance at every order has an innovation of its own; below it the
QR fit decides (:data:`~pilotid.identification.checks.SINGULAR_TOLERANCE` is 1e-10).  The
Gram route's rounding error is of order ``n² ε ≈ 5e-12`` in that ratio for a
155-column regression of standardized channels, so the screen cannot pass a channel the
QR would call deterministic."""


def _screened_sigmas(segments: Sequence[np.ndarray], max_order: int, variances: np.ndarray,
                     candidates: Sequence[int]) -> np.ndarray | None:
    """Least-squares innovation covariances of orders 0..max_order from the lagged Gram
    matrix, or None when a candidate channel's ratio falls below :data:`GRAM_SCREEN`
    (then the Householder QR of the design is needed: its residuals keep their accuracy
    where the normal equations' do not)."""
    from pilotid.identification.gram import lagged_gram, least_squares_sigmas

    scales = np.sqrt(variances)
    blocks, n_rows = lagged_gram([s / scales for s in segments], max_order)
    sigmas = least_squares_sigmas(blocks, max_order, n_rows)
    ratio = np.diagonal(sigmas, axis1=-2, axis2=-1)[:, list(candidates)]
    if not np.all(np.isfinite(ratio)) or ratio.min(initial=np.inf) < GRAM_SCREEN:
        return None
    return sigmas * np.outer(scales, scales)


def _fit_regularized(
    records: Sequence[Record], settings: Settings, segments: Sequence[np.ndarray],
    means: np.ndarray, variances: np.ndarray, inputs: Sequence[np.ndarray] | None = None,
) -> ARResults:
    """The regularized branch of :func:`fit_records` (checked, demeaned segments).

    With forcing inputs every row is a regularized ARX regression on them too (lags
    0..L-1, :func:`~pilotid.identification.regularized.fit_regularized`'s ``exogenous``);
    with an aircraft channel that has no innovation of its own only the pilot rows are
    fitted (``rows``), without the inputs, as the least-squares pilot-rows fit.
    """
    from pilotid.identification.arx import model_criteria
    from pilotid.identification.exogenous_fit import deterministic_channels, pilot_rows_note

    pilot, aircraft = _roles(records[0])
    forcing = _forcing_of(records) if inputs is not None else ()
    names = (*pilot, *aircraft)
    ls_rows = sum(s.shape[0] for s in segments) - len(segments) * settings.max_order
    ls = _screened_sigmas(segments, settings.max_order, variances, [names.index(a)
                                                                    for a in aircraft])
    if ls is None:     # some aircraft channel may have no innovation: the exact QR decides
        ls = residual_covariances(
            qr_r(lagged_design(segments, settings.max_order), overwrite=True), len(names),
            ls_rows)
    found = deterministic_channels(ls, variances, names, aircraft)
    n_pilot = len(pilot)
    fit = fit_regularized(
        segments, settings.lag_window, n_pilot=n_pilot, kernel=settings.kernel,
        delay=settings.delay, scale_spread=settings.scale_spread,
        max_order=settings.max_order,
        exogenous=None if found else inputs,
        rows=tuple(range(n_pilot)) if found else None,
    )
    fitted = list(fit.fitted)
    # The criteria reported alongside: the pilot block of the QR fit for a pilot-rows fit
    # (a smooth, fast-sampled record defeats the Gram matrix's normal equations there).
    sigmas = ls[:, fitted][:, :, fitted] if found else fit.least_squares_sigmas
    check_innovations(sigmas, variances[fitted], [names[i] for i in fitted], pilot)
    sigma = np.nan_to_num(fit.sigma, nan=0.0)
    check_innovations(sigma[np.ix_(fitted, fitted)][None], variances[fitted],
                      [names[i] for i in fitted], pilot, orders=[settings.lag_window])
    criteria = (model_criteria(sigmas, ls_rows, len(names), 0, n_pilot, pilot_only=True)
                if found else criterion_values(sigmas, fit.n_rows))
    use_inputs = bool(forcing) and not found
    process = ARProcess.from_coefficients(
        np.nan_to_num(fit.coefficients, nan=0.0), sigma, records[0].dt, channels=names,
        pilot=pilot, aircraft=aircraft,
        exogenous=np.nan_to_num(fit.exogenous, nan=0.0) if use_inputs else None,
        forcing=forcing if use_inputs else None,
        fitted_rows=pilot if found else None,
    )
    notes = []
    if found:
        notes.append(pilot_rows_note(found, forcing))
    short = (short_delay_search_note(records[0].dt, settings.lag_window)
             if settings.delay == "auto" and n_pilot and records[0].dt else None)
    if short:
        notes.append(short)
    if not process.is_stable and not found:
        notes.append(
            f"the regularized model is unstable (largest pole modulus "
            f"{process.spectral_radius:.4f}); its spectra and describing functions are "
            "evaluated from the formulas regardless, but they do not describe a stationary "
            "process; a longer record or method='yule-walker' (always stable) may help"
        )
    unconverged = [names[i] for i, r in zip(fitted, fit.rows, strict=True) if not r.converged]
    if unconverged:
        notes.append(
            "the hyperparameter optimizer stopped before converging for row(s) "
            f"{', '.join(unconverged)}; the prior of those rows may not maximize the evidence"
        )
    for note in notes:
        warnings.warn(note, IdentificationWarning, stacklevel=4)
    return ARResults(
        process=process,
        method=settings.method,
        criterion=settings.criterion,
        order=settings.lag_window,
        max_order=settings.max_order,
        criteria=criteria,
        n_effective=fit.n_rows,
        means=means,
        **record_fields(records, names, settings),
        warnings=tuple(notes),
        regularization=fit,
    )


def _warnings(settings: Settings, order: int, process: ARProcess) -> list[str]:
    notes = []
    if settings.order is None and order == settings.max_order and order > 0:
        notes.append(
            f"the {settings.criterion.upper()} minimum is at the search limit "
            f"max_order={order}; a higher order may fit better: raise max_order"
        )
    if settings.method == "least-squares" and not process.is_stable:
        notes.append(
            f"the least-squares model is unstable (largest pole modulus "
            f"{process.spectral_radius:.4f}); its spectra and describing functions are not "
            "meaningful and bands cannot be bootstrapped; try method='yule-walker'"
        )
    return notes
