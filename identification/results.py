"""Results of an AR identification: immutable, evaluated lazily, serializable.

:class:`ARResults` holds the fitted :class:`~pilotid.identification.process.ARProcess`,
the order-selection record and the data summary; frequency-domain quantities are
computed on demand on any grid of ω in rad/s (the default grid is ``omega_rad_s``).
:meth:`ARResults.to_dict` is exactly the JSON that ``pilotid identify`` writes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pilotid.core.jsonio import complex_to_json
from pilotid.identification.frequency import OmegaSpec, check_omega, resolve_omega
from pilotid.identification.process import ARProcess
from pilotid.identification.records import GroundTruth, Record, rms_about_mean

if TYPE_CHECKING:
    from pilotid.identification.estimator import Settings
    from pilotid.identification.uncertainty import Bands

__all__ = ["CONVENTIONS", "HYPER_DRAWS", "ARResults", "StructureCheck", "pair_key", "record_fields"]

CONVENTIONS: dict[str, str] = {
    "omega": "angular frequency, rad/s; responses evaluated at B = exp(-j omega dt)",
    "ar_coefficients": "X(n) = sum_k A(k) X(n-k) + W(n); ar_coefficients[k-1][i][j] = A(k)[i, j]",
    "pilot_frf": "'out/in' = response of pilot output to aircraft output, pi = Y_pi Theta + U_r "
    "(Eq. 3a); the error-referred functions of Eq. 4 are the negatives",
    "aircraft_frf": "'out/in' = response of aircraft output to pilot output, G_c (Eq. 3b)",
    "spectra": "two-sided power spectral density dt A^-1 Sigma A^-H (Eq. 15), unit^2 s; "
    "(1/2 pi) integral over |omega| <= pi/dt equals the variance",
    "relative_power_contribution": "[output][source]: share of the output's power due to the "
    "source's innovation, TIMSAC MULNOS normalization (Eqs. 16-17), sums to 1",
    "coherence": "squared coherence |P_ij|^2 / (P_ii P_jj)",
}


STRUCTURE_NOT_COMPUTED = (
    "the structure check needs a stochastic disturbance on every aircraft channel, and this "
    "record's aircraft side has no innovation of its own (a pilot-rows fit)"
)
"""Why :meth:`ARResults.structure_check` is not computed for a pilot-rows fit."""

HYPER_DRAWS = 16
"""Laplace draws of each candidate prior's hyperparameters behind the regularized bands."""


def record_fields(records: Any, names: Any, settings: Any) -> dict[str, Any]:
    """The :class:`ARResults` fields every method takes from the pooled records alone:
    ``n_samples``, ``record_lengths``, ``rms`` (about the mean, of ``names``), the result
    grid ``omega_rad_s`` (``settings.omega_rad_s`` at the records' dt), ``settings`` and
    ``records``."""
    return {
        "n_samples": sum(r.n_samples for r in records),
        "record_lengths": tuple(r.n_samples for r in records),
        "rms": rms_about_mean(records, names),
        "omega_rad_s": resolve_omega(settings.omega_rad_s, records[0].dt),
        "settings": settings,
        "records": tuple(records),
    }


def pair_key(output: str, source: str) -> str:
    """JSON key of a pair of channels, e.g. ``"delta_w/phi"``."""
    return f"{output}/{source}"


@dataclass(frozen=True)
class StructureCheck:
    """Whether the compensatory structure of Fig. 1 fits (Eq. 7, Table 4).

    The pilot remnant and the aircraft disturbance must be uncorrelated, so the
    pilot-by-aircraft block of the normalized innovation covariance ε must be small
    compared with 1.

    Attributes
    ----------
    max_abs_cross_correlation : float
        Largest ``|ε_ij|`` with i a pilot and j an aircraft channel.
    threshold : float
        Largest value accepted.
    applicable : bool
        ``max_abs_cross_correlation <= threshold``.
    pair : tuple of str
        The pilot and aircraft channel of the largest term.
    noise_floor : float
        ``2/√N``: the ≈95 % bound of a sample correlation between independent white
        series, below which a cross term is indistinguishable from zero.
    not_computed : str or None
        Why the check was not computed (a pilot-rows fit: the aircraft side has no
        innovation of its own, so there is no disturbance to correlate with the remnant);
        then ``applicable`` is None and the correlation NaN.
    """

    max_abs_cross_correlation: float
    threshold: float
    applicable: bool | None
    pair: tuple[str, str]
    noise_floor: float
    not_computed: str | None = None

    @property
    def computed(self) -> bool:
        """Whether the check was computed."""
        return self.not_computed is None

    def to_dict(self) -> dict[str, Any] | None:
        """JSON form (the ``structure_check`` of ``pilotid identify``; ``None`` when not
        computed)."""
        if self.not_computed is not None:
            return None
        return {
            "max_abs_cross_correlation": self.max_abs_cross_correlation,
            "threshold": self.threshold,
            "applicable": self.applicable,
            "pair": list(self.pair),
            "noise_floor": self.noise_floor,
        }

    def __str__(self) -> str:
        if self.not_computed is not None:
            return f"compensatory structure not computed: {self.not_computed}"
        verdict = "applicable" if self.applicable else "NOT applicable"
        relation = "<=" if self.applicable else ">"
        return (
            f"compensatory structure {verdict}: largest pilot-aircraft noise correlation "
            f"|eps({self.pair[0]}, {self.pair[1]})| = {self.max_abs_cross_correlation:.3f} "
            f"{relation} {self.threshold:g} (noise floor 2/sqrt(N) = {self.noise_floor:.3f})"
        )


@dataclass(frozen=True, eq=False)
class ARResults:
    """A fitted AR model with everything the paper derives from it.

    Build with :class:`~pilotid.identification.estimator.ARIdentifier` or
    :func:`~pilotid.identification.api.identify`.  Frequency methods take ω in rad/s
    (default: :attr:`omega_rad_s`) and return arrays in the layouts
    ``(n_freqs, n, n)`` / ``(n_freqs, n_out, n_in)``.

    Attributes
    ----------
    process : ARProcess
        The fitted model (channels: pilot outputs, then aircraft outputs).
    method, criterion : str
    order, max_order : int
    criteria : dict of str to array (max_order + 1,)
        AIC and MFPE of every order 0..max_order.
    n_samples : int
        Samples in all records.
    n_effective : int
        The N of the criteria (all samples for Yule-Walker, regression rows for least
        squares).
    record_lengths : tuple of int
    means : array, shape (n_records, d)
        The mean removed from each record.
    rms : dict of str to float
        Root mean square of each model channel about its mean, pooled over the records
        (:func:`~pilotid.identification.records.rms_about_mean`), in the channel's unit.
    omega_rad_s : array
        Default frequency grid, rad/s.
    settings : Settings
    records : tuple of Record
    warnings : tuple of str
    regularization : RegularizedFit or None
        For ``method="regularized"``: the tuned priors (kernels, delays, hyperparameters,
        evidence, effective numbers of parameters) and the coefficients' posterior
        (:mod:`~pilotid.identification.regularized`); ``None`` otherwise.
    arx : ARXFit or None
        For a fit with forcing inputs or of the pilot rows alone
        (:mod:`~pilotid.identification.arx`): the fitted rows and their regressors'
        inverse Gram matrix (what the bands draw from); ``None`` otherwise.
    """

    process: ARProcess
    method: str
    criterion: str
    order: int
    max_order: int
    criteria: Mapping[str, NDArray[np.float64]]
    n_samples: int
    n_effective: int
    record_lengths: tuple[int, ...]
    means: NDArray[np.float64]
    rms: Mapping[str, float]
    omega_rad_s: NDArray[np.float64]
    settings: Settings
    records: tuple[Record, ...] = ()
    warnings: tuple[str, ...] = ()
    regularization: Any = None
    arx: Any = None
    _bands: dict[tuple[Any, ...], Bands] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __repr__(self) -> str:
        if self.regularization is not None:
            return (
                f"ARResults({self.method}, lag window {self.order}, "
                f"{len(self.channels)} channels, {self.n_samples} samples in "
                f"{len(self.record_lengths)} record(s), dt={self.dt:g} s)"
            )
        return (
            f"ARResults({self.method}, order {self.order} by {self.criterion.upper()}, "
            f"{len(self.channels)} channels, {self.n_samples} samples in "
            f"{len(self.record_lengths)} record(s), dt={self.dt:g} s)"
        )

    # -- model ---------------------------------------------------------------------
    @property
    def channels(self) -> tuple[str, ...]:
        """Channels of the model: pilot outputs, then aircraft outputs."""
        return self.process.channels

    @property
    def pilot(self) -> tuple[str, ...]:
        """Pilot output channels π."""
        return self.process.pilot

    @property
    def aircraft(self) -> tuple[str, ...]:
        """Aircraft output channels Θ."""
        return self.process.aircraft

    @property
    def dt(self) -> float:
        """Sampling interval, s."""
        return self.process.dt

    @property
    def coefficients(self) -> NDArray[np.float64]:
        """``A(1..K)``, shape (order, d, d) (Eq. 11 sign)."""
        return self.process.coefficients

    @property
    def forcing(self) -> tuple[str, ...]:
        """The forcing channels that entered the model as known inputs."""
        return self.process.forcing

    @property
    def exogenous(self) -> NDArray[np.float64]:
        """``B(0..K)`` of the forcing inputs, shape (order + 1, d, m) (empty without)."""
        return self.process.exogenous

    @property
    def pilot_rows_only(self) -> bool:
        """Whether only the pilot rows were fitted (aircraft side without innovation)."""
        return self.process.pilot_rows_only

    @property
    def noise_covariance(self) -> NDArray[np.float64]:
        """Innovation covariance Σ_w, shape (d, d) (Eq. 12c)."""
        return self.process.noise_covariance

    @property
    def noise_correlation(self) -> NDArray[np.float64]:
        """Normalized Σ_w, ``ε_ij = σ_ij/√(σ_ii σ_jj)`` (Table 4)."""
        return self.process.noise_correlation

    @property
    def criterion_values(self) -> NDArray[np.float64]:
        """The selected criterion for orders 0..max_order."""
        return self.criteria[self.criterion]

    @property
    def orders(self) -> dict[str, int]:
        """The order each criterion would select, e.g. ``{"aic": 7, "mfpe": 7}``."""
        return {name: int(np.argmin(values)) for name, values in self.criteria.items()}

    @property
    def sources(self) -> tuple[str | None, ...]:
        """Where each record came from (file paths, or ``None``)."""
        return tuple(r.source for r in self.records)

    @property
    def truth(self) -> GroundTruth | None:
        """Ground truth of the first record, if it carries one."""
        return self.records[0].truth if self.records else None

    @property
    def units(self) -> dict[str, str]:
        """Unit of each model channel, from the first record."""
        units = self.records[0].units if self.records else {}
        return {c: units[c] for c in self.channels if c in units}

    @cached_property
    def mean(self) -> dict[str, float]:
        """Pooled mean of each model channel (removed before fitting)."""
        weights = np.asarray(self.record_lengths, dtype=float)[:, None]
        pooled = (weights * self.means).sum(axis=0) / weights.sum()
        return {c: float(v) for c, v in zip(self.channels, pooled, strict=True)}

    def rms_all(self) -> dict[str, float]:
        """rms about the mean of every channel the records share, model channels first.

        :attr:`rms` has the model channels only; this adds the others (the instrument and
        forcing channels, extra columns), each record about its own mean
        (:func:`~pilotid.identification.records.rms_about_mean`), in the channel's unit.
        A channel with a non-finite sample gives NaN.
        """
        if not self.records:
            return dict(self.rms)
        shared = [c for c in self.records[0].channels
                  if all(c in r.channels for r in self.records[1:])]
        names = [*self.channels, *(c for c in shared if c not in self.channels)]
        return rms_about_mean(self.records, names)

    def structure_check(self, threshold: float | None = None) -> StructureCheck:
        """The structure check of the paper (Eq. 7 via Table 4), see :class:`StructureCheck`.

        A pilot-rows fit reports it as not computed (``str()`` says so, JSON ``null``).
        """
        limit = self.settings.structure_threshold if threshold is None else float(threshold)
        if self.pilot_rows_only:
            return StructureCheck(
                max_abs_cross_correlation=math.nan, threshold=limit, applicable=None,
                pair=("", ""), noise_floor=2.0 / math.sqrt(self.n_effective),
                not_computed=STRUCTURE_NOT_COMPUTED,
            )
        eps = self.noise_correlation
        pilot, aircraft = self.process.indices(self.pilot), self.process.indices(self.aircraft)
        block = np.abs(eps[np.ix_(pilot, aircraft)])
        i, j = np.unravel_index(int(np.argmax(block)), block.shape)
        largest = float(block[i, j])
        return StructureCheck(
            max_abs_cross_correlation=largest,
            threshold=limit,
            applicable=bool(largest <= limit),
            pair=(self.pilot[i], self.aircraft[j]),
            noise_floor=2.0 / math.sqrt(self.n_effective),
        )

    # -- frequency domain ----------------------------------------------------------
    def _omega(self, omega_rad_s: OmegaSpec | None) -> OmegaSpec:
        return self.omega_rad_s if omega_rad_s is None else omega_rad_s

    def grid(self, omega_rad_s: OmegaSpec | None = None) -> NDArray[np.float64]:
        """The frequency grid in rad/s: ``omega_rad_s`` checked against Nyquist, or the default."""
        return check_omega(self._omega(omega_rad_s), self.dt)

    def spectra(self, omega_rad_s: OmegaSpec | None = None) -> NDArray[np.complex128]:
        """Spectral matrix ``P(ω) = dt A⁻¹ Σ A⁻ᴴ`` (Eq. 15), (n_freqs, d, d), unit²·s."""
        return self.process.spectra(self._omega(omega_rad_s))

    def power_spectra(self, omega_rad_s: OmegaSpec | None = None) -> NDArray[np.float64]:
        """Auto-spectra ``P_ii(ω)`` (Figs. 5-6), (n_freqs, d), unit²·s."""
        return self.process.power_spectra(self._omega(omega_rad_s))

    def coherence(self, omega_rad_s: OmegaSpec | None = None) -> NDArray[np.float64]:
        """Squared coherence ``|P_ij|²/(P_ii P_jj)``, (n_freqs, d, d)."""
        return self.process.coherence(self._omega(omega_rad_s))

    def relative_power_contribution(
        self, omega_rad_s: OmegaSpec | None = None
    ) -> NDArray[np.float64]:
        """Relative power contribution (Eqs. 16-17, MULNOS; Fig. 4), (n_freqs, d, d)."""
        return self.process.relative_power_contribution(self._omega(omega_rad_s))

    def pilot_frf(self, omega_rad_s: OmegaSpec | None = None) -> NDArray[np.complex128]:
        """Pilot describing functions Y_π (Eq. 10; Figs. 7-8), (n_freqs, n_pilot, n_aircraft)."""
        return self.process.pilot_frf(self._omega(omega_rad_s))

    def aircraft_frf(self, omega_rad_s: OmegaSpec | None = None) -> NDArray[np.complex128]:
        """Aircraft dynamics G_c (Eq. 3b), (n_freqs, n_aircraft, n_pilot)."""
        return self.process.aircraft_frf(self._omega(omega_rad_s))

    def remnant_spectra(self, omega_rad_s: OmegaSpec | None = None) -> NDArray[np.float64]:
        """Auto-spectra of the pilot remnant ``U_r = A_ππ⁻¹ W_π`` (Eq. 3a), (n_freqs, n_pilot),
        unit²·s (two-sided, as :meth:`spectra`)."""
        spec = self.process.remnant_spectra(self._omega(omega_rad_s))
        return np.real(np.diagonal(spec, axis1=1, axis2=2)).copy()

    def forcing_frf(self, omega_rad_s: OmegaSpec | None = None) -> NDArray[np.complex128]:
        """Closed-loop response of every channel to each forcing, (n_freqs, d, m)."""
        return self.process.forcing_frf(self._omega(omega_rad_s))

    def pilot_forcing_frf(self, omega_rad_s: OmegaSpec | None = None) -> NDArray[np.complex128]:
        """The pilot outputs' closed-loop response to each forcing, (n_freqs, n_pilot, m)."""
        return self.process.pilot_forcing_frf(self._omega(omega_rad_s))

    def bands(
        self,
        omega_rad_s: OmegaSpec | None = None,
        *,
        level: float | None = None,
        n_bootstrap: int | None = None,
        seed: int | None = None,
    ) -> Bands:
        """Pointwise confidence bands of the describing functions and spectra.

        Least squares and Yule-Walker: parametric bootstrap from the fitted process at
        the fitted order (:func:`~pilotid.identification.uncertainty.bootstrap_bands`).
        Regularized: ``n_bootstrap`` draws from the coefficients' posterior
        (:func:`~pilotid.identification.posterior.posterior_bands`).  Defaults come from
        the settings (level 0.9 when the settings have none).  Results with a seed are
        cached.
        """
        from pilotid.identification.uncertainty import bootstrap_bands

        omega = self.grid(omega_rad_s)
        level = float(level if level is not None else (self.settings.bands or 0.9))
        n_boot = int(n_bootstrap if n_bootstrap is not None else self.settings.n_bootstrap)
        seed = self.settings.seed if seed is None else seed
        key = (omega.tobytes(), level, n_boot, seed)
        if seed is not None and key in self._bands:
            return self._bands[key]
        if self.regularization is None and (self.forcing or self.pilot_rows_only):
            from pilotid.identification.arx_bands import asymptotic_bands

            bands = asymptotic_bands(self, omega, level=level, n_draws=n_boot, seed=seed)
            if seed is not None:
                self._bands[key] = bands
            return bands
        if self.regularization is not None:
            from pilotid.identification.posterior import posterior_bands

            hyper_rng, draw_rng = (np.random.default_rng(s) for s in
                                   np.random.SeedSequence(seed).spawn(2))
            posterior = self.regularization.posterior(n_hyper=HYPER_DRAWS, rng=hyper_rng)
            bands = posterior_bands(posterior, self.process, omega, level=level,
                                    n_draws=n_boot, seed=draw_rng)
            if isinstance(seed, int):
                bands = dataclasses.replace(bands, seed=seed)
            if seed is not None:
                self._bands[key] = bands
            return bands
        # Each record's first K demeaned samples, for a non-stationary fit's replicates.
        k = self.order
        initial = None
        if k > 0 and len(self.records) == len(self.record_lengths):
            initial = [
                r.select(list(self.channels)).data[:k] - m
                for r, m in zip(self.records, self.means, strict=True)
            ]
        bands = bootstrap_bands(
            self.process,
            record_lengths=self.record_lengths,
            method=self.method,
            omega_rad_s=omega,
            level=level,
            n_bootstrap=n_boot,
            seed=seed,
            initial_values=initial,
        )
        if seed is not None:
            self._bands[key] = bands
        return bands

    def refit(self, **changes: Any) -> ARResults:
        """Fit the same records again with some settings changed.

        For example ``refit(method="least-squares")`` or ``refit(order=5)`` (the latter
        keeps ``max_order`` unless the new order exceeds it).
        """
        from pilotid.identification.estimator import ARIdentifier

        params = {f.name: getattr(self.settings, f.name) for f in dataclasses.fields(self.settings)}
        if "order" in changes and changes["order"] is not None and "max_order" not in changes:
            params["max_order"] = max(params["max_order"], int(changes["order"]))
        params.update(changes)
        return ARIdentifier(**params).fit(list(self.records))

    # -- export --------------------------------------------------------------------
    def to_dict(self, omega_rad_s: OmegaSpec | None = None) -> dict[str, Any]:
        """Everything as JSON-serializable data: the JSON of ``pilotid identify``.

        Keys: ``pilotid_version, method, criterion, max_order, order, orders, dt,
        n_samples, n_effective, n_records, record_lengths, sources, channels, pilot,
        aircraft, units, criterion_values, criteria, model_rows, forcing,
        ar_coefficients, exogenous_coefficients, noise_covariance, noise_correlation,
        structure_check, mean, rms, omega, pilot_frf, aircraft_frf, pilot_forcing_frf,
        forcing_frf, remnant_spectra, spectra, cross_spectra, coherence,
        relative_power_contribution, bands, warnings, conventions, regularization``
        (the last ``null`` unless ``method="regularized"``: lag window, kernel setting,
        and per row its kernel, delay, hyperparameters, log marginal likelihood, ABIC and
        effective number of parameters).

        ``model_rows`` is ``"all"``, or ``"pilot"`` for a pilot-rows fit, whose
        ``structure_check``, ``aircraft_frf``, ``spectra``, ``cross_spectra``,
        ``coherence`` and ``forcing_frf`` are ``null`` (they need the aircraft rows), whose
        noise covariance and correlation are ``null`` outside the pilot block, and whose
        relative power contributions are those of the remnant among the pilot sources
        (``null`` elsewhere).  ``forcing_frf`` (every channel's closed-loop response to
        each forcing, ``"phi/psi_c"``) and ``pilot_forcing_frf`` (its pilot outputs',
        ``"delta_w/psi_c"``) are ``null`` without forcing inputs.
        """
        from pilotid import __version__

        omega = self.grid(omega_rad_s)
        names = self.channels
        full = not self.pilot_rows_only
        y_pilot = self.pilot_frf(omega)
        rpc = self.relative_power_contribution(omega)
        upper = [(i, j) for i in range(len(names)) for j in range(i + 1, len(names))]
        spectra_json = cross_json = coherence_json = aircraft_json = None
        if full:
            spectra = self.spectra(omega)
            power = np.real(np.diagonal(spectra, axis1=1, axis2=2))
            coh = self.coherence(omega)
            g_aircraft = self.aircraft_frf(omega)
            spectra_json = {c: power[:, i].tolist() for i, c in enumerate(names)}
            cross_json = {pair_key(names[i], names[j]): complex_to_json(spectra[:, i, j])
                          for i, j in upper}
            coherence_json = {pair_key(names[i], names[j]): coh[:, i, j].tolist()
                              for i, j in upper}
            aircraft_json = {
                pair_key(a, p): complex_to_json(g_aircraft[:, i, j])
                for i, a in enumerate(self.aircraft)
                for j, p in enumerate(self.pilot)
            }
        forcing_json = pilot_forcing_json = None
        if self.forcing and full:
            closed = self.forcing_frf(omega)
            forcing_json = {pair_key(c, f): complex_to_json(closed[:, i, j])
                            for i, c in enumerate(names) for j, f in enumerate(self.forcing)}
            pilot_forcing_json = {k: forcing_json[k] for k in (
                pair_key(p, f) for p in self.pilot for f in self.forcing)}
        remnant = self.remnant_spectra(omega)
        sigma = np.array(self.noise_covariance)
        eps = np.array(self.noise_correlation)
        if not full:  # the rows not fitted have no innovation estimate: null in JSON
            unknown = [i for i, c in enumerate(names) if c not in self.pilot]
            sigma[unknown, :] = sigma[:, unknown] = np.nan
            eps[unknown, :] = eps[:, unknown] = np.nan
        bands = None
        if self.settings.bands is not None:
            bands = self.bands(omega).to_dict(self.channels, self.pilot, self.aircraft)
        return {
            "pilotid_version": __version__,
            "method": self.method,
            "criterion": self.criterion,
            "max_order": self.max_order,
            "order": self.order,
            "orders": self.orders,
            "dt": self.dt,
            "n_samples": self.n_samples,
            "n_effective": self.n_effective,
            "n_records": len(self.record_lengths),
            "record_lengths": list(self.record_lengths),
            "sources": list(self.sources),
            "channels": list(names),
            "pilot": list(self.pilot),
            "aircraft": list(self.aircraft),
            "units": self.units,
            "criterion_values": self.criterion_values.tolist(),
            "criteria": {k: v.tolist() for k, v in self.criteria.items()},
            "model_rows": "all" if full else "pilot",
            "forcing": list(self.forcing),
            "ar_coefficients": self.coefficients.tolist(),
            "exogenous_coefficients": self.exogenous.tolist(),
            "noise_covariance": sigma.tolist(),
            "noise_correlation": eps.tolist(),
            "structure_check": self.structure_check().to_dict(),
            "mean": self.mean,
            "rms": dict(self.rms),
            "omega": omega.tolist(),
            "pilot_frf": {
                pair_key(p, a): complex_to_json(y_pilot[:, i, j])
                for i, p in enumerate(self.pilot)
                for j, a in enumerate(self.aircraft)
            },
            "aircraft_frf": aircraft_json,
            "pilot_forcing_frf": pilot_forcing_json,
            "forcing_frf": forcing_json,
            "remnant_spectra": {p: remnant[:, i].tolist() for i, p in enumerate(self.pilot)},
            "spectra": spectra_json,
            "cross_spectra": cross_json,
            "coherence": coherence_json,
            "relative_power_contribution": {
                out: {src: rpc[:, i, j].tolist() for j, src in enumerate(names)}
                for i, out in enumerate(names)
            },
            "bands": bands,
            "warnings": list(self.warnings),
            "conventions": dict(CONVENTIONS),
            "regularization": (
                None if self.regularization is None
                else self.regularization.to_dict(self.channels, self.forcing or None)
            ),
        }

    def summary(self, *, include_warnings: bool = True) -> str:
        """A readable report: order, structure verdict, rms values, noise correlation."""
        sources = ", ".join(s or "<data>" for s in self.sources)
        units = self.units
        model = (
            f"model: {self.method}, order {self.order} by {self.criterion.upper()} "
            f"(searched 0..{self.max_order}; AIC -> {self.orders['aic']}, "
            f"MFPE -> {self.orders['mfpe']})"
        )
        reg = self.regularization
        if reg is not None:
            lml = reg.log_marginal_likelihood
            model = (
                f"model: {self.method}, lag window {self.order}, kernel {reg.kernel_setting}"
                f"; effective parameters {reg.effective_parameters.sum():.1f} of "
                f"{len(self.channels) ** 2 * self.order}; log marginal likelihood "
                f"{lml.sum():.1f} (least squares would choose AIC -> {self.orders['aic']}, "
                f"MFPE -> {self.orders['mfpe']})\n"
                + "\n".join(
                    f"  row {c}: kernel {r.kernel}, delay {k}, effective parameters "
                    f"{r.effective_parameters:.1f}, log ML {v:.1f}"
                    for c, r, k, v in zip([self.channels[i] for i in getattr(
                        reg, "fitted", range(len(self.channels)))], reg.rows, reg.delays, lml,
                        strict=True)
                )
            )
        if self.forcing:
            last = self.exogenous.shape[0] - 1
            rows = "every row" if reg is not None else "the aircraft rows"
            model += f"\nforcing inputs: {', '.join(self.forcing)} (lags 0..{last}, {rows})"
        if self.pilot_rows_only:
            model += ("\npilot-rows fit: the rows of " + ", ".join(self.pilot)
                      + " only (the aircraft side has no innovation of its own)")
        lines = [
            f"records: {sources} ({self.n_samples} samples, dt = {self.dt:g} s)",
            model,
            f"structure: {self.structure_check()}",
            "rms: "
            + ", ".join(
                f"{c} {v:.4g}{' ' + units[c] if c in units else ''}" for c, v in self.rms.items()
            ),
            "normalized noise covariance (Table 4):",
        ]
        shown = self.pilot if self.pilot_rows_only else self.channels
        eps = self.noise_correlation[np.ix_(self.process.indices(shown),
                                            self.process.indices(shown))]
        width = max(8, *(len(c) + 1 for c in shown))
        lines.append(" " * width + "".join(f"{c:>{width}}" for c in shown))
        for c, row in zip(shown, eps, strict=True):
            lines.append(f"{c:<{width}}" + "".join(f"{v:>{width}.4f}" for v in row))
        if include_warnings:
            lines.extend(f"warning: {w}" for w in self.warnings)
        return "\n".join(lines)
