"""A multivariate AR process with known (or fitted) coefficients: spectra, describing
functions, stationary covariances and simulation.

``X(n) = Σ_{k=1..K} A(k) X(n-k) + W(n)``, ``W ~ N(0, Σ)`` white (Eq. 11), sampled every
``dt`` seconds.  :class:`ARProcess` is both what the identifier returns (inside
:class:`~pilotid.identification.results.ARResults`) and what a test builds by hand from
known coefficients to simulate records and refit them.

With known forcing functions ``u`` (``forcing`` channels) the process has exogenous
terms, ``X(n) = Σ A(k) X(n-k) + Σ_{k≥0} B(k) u(n-k) + W(n)``
(:mod:`~pilotid.identification.arx`): its spectra and relative power contributions are
those of the innovation-driven part, and the closed-loop response to each forcing is
:meth:`ARProcess.forcing_frf` (every channel) and :meth:`ARProcess.pilot_forcing_frf`
(the pilot outputs).  A **pilot-rows** process
(``fitted_rows`` = the pilot channels: a record whose aircraft side has no innovation of
its own) knows its pilot rows only: the describing functions (Eq. 10), the remnant
spectrum and its relative contributions are defined; the spectra, coherences, ``G_c``,
stationarity and simulation, which need every row, raise :class:`SettingError`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_discrete_lyapunov

from pilotid.identification import spectral
from pilotid.identification.errors import NotStationaryError, SettingError
from pilotid.identification.frequency import OmegaSpec, check_omega
from pilotid.identification.records import Record, as_names

__all__ = ["ARProcess", "FrequencyResponse", "simulate_batch"]

_SYMMETRY_TOLERANCE = 1e-8


def _readonly(array: NDArray[Any]) -> NDArray[Any]:
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """The AR model evaluated once on a grid; every frequency-domain quantity derives from it.

    Attributes
    ----------
    omega_rad_s : array, shape (n_freqs,)
    poly : complex array, shape (n_freqs, d, d)
        ``A(e^{jω dt})`` (TIMSAC ``arpoly``).
    transfer : complex array, shape (n_freqs, d, d)
        ``H = A⁻¹`` (Eq. 13).
    """

    omega_rad_s: NDArray[np.float64]
    poly: NDArray[np.complex128]
    transfer: NDArray[np.complex128]


def _companion(coefficients: NDArray[np.float64]) -> NDArray[np.float64]:
    """Companion matrix (K d, K d) of AR coefficients (K, d, d)."""
    k, d = coefficients.shape[:2]
    if k == 0:
        return np.zeros((0, 0))
    comp = np.zeros((k * d, k * d))
    comp[:d, :] = np.concatenate(list(coefficients), axis=1)
    comp[d:, :-d] = np.eye((k - 1) * d)
    return comp


@dataclass(frozen=True, eq=False)
class ARProcess:
    """A d-channel AR(K) process ``X(n) = Σ A(k) X(n-k) + W(n)``, ``cov W = Σ``.

    Build one with :meth:`from_coefficients`; fitted ones come from
    :class:`~pilotid.identification.estimator.ARIdentifier`.

    Parameters
    ----------
    coefficients : array, shape (K, d, d)
        ``A(1) … A(K)``; ``A(k)[i, j]`` is the weight of ``x_j(n-k)`` in ``x_i(n)``.
    noise_covariance : array, shape (d, d)
        Innovation covariance Σ (symmetric, positive semi-definite).
    dt : float
        Sampling interval, s.
    channels : tuple of str
        Channel names (default ``x1 … xd``).
    pilot, aircraft : tuple of str
        Channel roles used by :meth:`pilot_frf` and :meth:`aircraft_frf`.
    exogenous : array, shape (L, d, m), optional
        ``B(0) … B(L-1)`` of the forcing channels (``B(k)[i, j]``: weight of
        ``u_j(n-k)`` in ``x_i(n)``); default none.
    forcing : tuple of str
        Names of the ``m`` forcing channels.
    fitted_rows : tuple of str, optional
        The channels whose rows were fitted, when not all (a pilot-rows fit: the pilot
        channels); the other rows' coefficients are zero and unused, and their
        innovation variances unknown (zero in ``noise_covariance``).
    """

    coefficients: NDArray[np.float64]
    noise_covariance: NDArray[np.float64]
    dt: float = 1.0
    channels: tuple[str, ...] = ()
    pilot: tuple[str, ...] = ()
    aircraft: tuple[str, ...] = ()
    exogenous: NDArray[np.float64] | None = None
    forcing: tuple[str, ...] = ()
    fitted_rows: tuple[str, ...] | None = None
    _cache: dict[bytes, FrequencyResponse] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        coefs = np.array(self.coefficients, dtype=float)
        if coefs.ndim == 2:
            coefs = coefs[None]
        sigma = np.array(self.noise_covariance, dtype=float)
        d = sigma.shape[0] if sigma.ndim == 2 else -1
        if sigma.ndim != 2 or sigma.shape != (d, d):
            raise SettingError(
                f"noise_covariance must be a square (d, d) matrix; got {sigma.shape}"
            )
        if coefs.ndim != 3 or coefs.shape[1:] != (d, d):
            raise SettingError(
                f"coefficients must have shape (K, {d}, {d}) to match noise_covariance; "
                f"got {coefs.shape}"
            )
        if not (np.all(np.isfinite(coefs)) and np.all(np.isfinite(sigma))):
            raise SettingError("coefficients and noise_covariance must be finite")
        scale = max(float(np.abs(sigma).max()), np.finfo(float).tiny)
        if np.abs(sigma - sigma.T).max() > _SYMMETRY_TOLERANCE * scale:
            raise SettingError("noise_covariance must be symmetric")
        sigma = 0.5 * (sigma + sigma.T)
        if np.linalg.eigvalsh(sigma).min() < -_SYMMETRY_TOLERANCE * scale:
            raise SettingError("noise_covariance must be positive semi-definite")
        dt = float(self.dt)
        if not (math.isfinite(dt) and dt > 0):
            raise SettingError(f"dt must be a positive number of seconds; got {self.dt!r}")
        channels = as_names(self.channels) or tuple(f"x{i + 1}" for i in range(d))
        if len(channels) != d:
            raise SettingError(f"expected {d} channel names, got {len(channels)}: {channels}")
        pilot, aircraft = as_names(self.pilot, "pilot"), as_names(self.aircraft, "aircraft")
        for name in (*pilot, *aircraft):
            if name not in channels:
                raise SettingError(
                    f"role channel {name!r} is not a channel; channels: {', '.join(channels)}"
                )
        if set(pilot) & set(aircraft):
            raise SettingError("a channel cannot be both a pilot and an aircraft output")
        forcing = as_names(self.forcing, "forcing")
        exo = np.zeros((0, d, len(forcing))) if self.exogenous is None else np.array(
            self.exogenous, dtype=float)
        if exo.ndim != 3 or exo.shape[1:] != (d, len(forcing)):
            raise SettingError(
                f"exogenous coefficients must have shape (L, {d}, {len(forcing)}) for "
                f"{len(forcing)} forcing channel(s); got {exo.shape}"
            )
        if not np.all(np.isfinite(exo)):
            raise SettingError("exogenous coefficients must be finite")
        if set(forcing) & set(channels):
            raise SettingError("a forcing channel cannot also be a channel of the model")
        rows = None if self.fitted_rows is None else as_names(self.fitted_rows, "fitted row")
        if rows is not None:
            unknown = [r for r in rows if r not in channels]
            if unknown or not rows:
                raise SettingError(f"fitted rows must be channels of the model; got {rows}")
            rows = None if set(rows) == set(channels) else rows
        object.__setattr__(self, "exogenous", _readonly(exo))
        object.__setattr__(self, "forcing", forcing)
        object.__setattr__(self, "fitted_rows", rows)
        object.__setattr__(self, "coefficients", _readonly(coefs))
        object.__setattr__(self, "noise_covariance", _readonly(sigma))
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "channels", channels)
        object.__setattr__(self, "pilot", pilot)
        object.__setattr__(self, "aircraft", aircraft)

    @classmethod
    def from_coefficients(
        cls,
        coefficients: ArrayLike,
        noise_covariance: ArrayLike,
        dt: float = 1.0,
        *,
        channels: Sequence[str] | str | None = None,
        pilot: Sequence[str] | str | None = None,
        aircraft: Sequence[str] | str | None = None,
        exogenous: ArrayLike | None = None,
        forcing: Sequence[str] | str | None = None,
        fitted_rows: Sequence[str] | str | None = None,
    ) -> ARProcess:
        """An AR process from known coefficients ``A(1..K)`` (K, d, d) and Σ (d, d).

        A single ``(d, d)`` matrix is an AR(1); an empty ``(0, d, d)`` stack is white noise.
        ``exogenous`` ``B(0..L-1)`` (L, d, m) and ``forcing`` (m names) add known inputs;
        ``fitted_rows`` marks a pilot-rows process (see the class).
        """
        return cls(
            coefficients=np.asarray(coefficients, dtype=float),
            noise_covariance=np.asarray(noise_covariance, dtype=float),
            dt=dt,
            channels=as_names(channels),
            pilot=as_names(pilot),
            aircraft=as_names(aircraft),
            exogenous=None if exogenous is None else np.asarray(exogenous, dtype=float),
            forcing=as_names(forcing),
            fitted_rows=None if fitted_rows is None else as_names(fitted_rows),
        )

    @property
    def pilot_rows_only(self) -> bool:
        """Whether only the pilot rows were fitted (see the class)."""
        return self.fitted_rows is not None

    def _full_model(self, what: str) -> None:
        if self.fitted_rows is not None:
            missing = [c for c in self.channels if c not in self.fitted_rows]
            raise SettingError(
                f"{what} needs every row of the model, but this is a pilot-rows fit (the "
                f"rows of {', '.join(missing)} are not fitted: no innovation of their own); "
                "the pilot's describing functions, the remnant spectrum and its relative "
                "contributions are available"
            )

    # -- structure -----------------------------------------------------------------
    @property
    def order(self) -> int:
        """K, the number of lags."""
        return int(self.coefficients.shape[0])

    @property
    def n_channels(self) -> int:
        """d."""
        return int(self.noise_covariance.shape[0])

    @property
    def noise_correlation(self) -> NDArray[np.float64]:
        """Normalized Σ: ``ε_ij = σ_ij / √(σ_ii σ_jj)`` (the paper's Table 4)."""
        s = np.sqrt(np.diag(self.noise_covariance))
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.noise_covariance / np.outer(s, s)

    def indices(self, names: Sequence[str]) -> list[int]:
        """Channel indices of ``names``."""
        return [self.channels.index(n) for n in names]

    def companion(self) -> NDArray[np.float64]:
        """Companion matrix (K d, K d) of the state ``[x(n); x(n-1); …; x(n-K+1)]``."""
        return _companion(self.coefficients)

    @property
    def spectral_radius(self) -> float:
        """Largest pole modulus; below one for a stationary process.

        For a pilot-rows process: of the pilot rows' own polynomial ``I - A_ππ(B)`` (the
        remnant filter ``U_r = A_ππ⁻¹ W_π``).
        """
        if self.fitted_rows is not None:
            idx = self.indices(self.pilot) if self.pilot else self.indices(self.fitted_rows)
            sub = ARProcess(self.coefficients[:, idx][:, :, idx],
                            self.noise_covariance[np.ix_(idx, idx)], self.dt)
            return sub.spectral_radius
        # trailing all-zero lags only add poles at zero (a regularized fit's rows end at
        # their windows): the companion of the lags in use has the same largest modulus
        used = np.flatnonzero(np.any(self.coefficients != 0.0, axis=(1, 2)))
        if not used.size:
            return 0.0
        comp = _companion(self.coefficients[: used[-1] + 1])
        return float(np.abs(np.linalg.eigvals(comp)).max())

    @property
    def is_stable(self) -> bool:
        """Whether every pole lies inside the unit circle."""
        return self.spectral_radius < 1.0

    def with_roles(
        self, pilot: Sequence[str] | str | None, aircraft: Sequence[str] | str | None
    ) -> ARProcess:
        """A copy with other channel roles."""
        return dataclasses.replace(self, pilot=as_names(pilot), aircraft=as_names(aircraft))

    # -- frequency domain ----------------------------------------------------------
    def frequency_response(self, omega_rad_s: OmegaSpec) -> FrequencyResponse:
        """``A`` and ``H = A⁻¹`` on a grid (computed once per grid and cached)."""
        omega = check_omega(omega_rad_s, self.dt)
        key = omega.tobytes()
        cached = self._cache.get(key)
        if cached is None:
            poly = spectral.ar_polynomial(self.coefficients, omega, self.dt)
            cached = FrequencyResponse(omega, poly, spectral.transfer_matrix(poly))
            if len(self._cache) > 8:
                self._cache.clear()
            self._cache[key] = cached
        return cached

    def spectra(self, omega_rad_s: OmegaSpec) -> NDArray[np.complex128]:
        """Spectral density matrix ``P(ω) = dt A⁻¹ Σ A⁻ᴴ`` (Eq. 15), (n_freqs, d, d).

        Two-sided density in (unit)²·s per rad/s with the ``1/2π`` convention:
        ``(1/2π) ∫_{-π/dt}^{π/dt} P dω`` is the lag-0 covariance.  The diagonal is real.
        With forcing inputs: the spectrum of the innovation-driven part (the forcing adds
        lines at its own frequencies, :meth:`forcing_frf`).
        """
        self._full_model("the spectral matrix")
        fr = self.frequency_response(omega_rad_s)
        return spectral.spectral_matrix(fr.transfer, self.noise_covariance, self.dt)

    def power_spectra(self, omega_rad_s: OmegaSpec) -> NDArray[np.float64]:
        """Auto-spectra ``P_ii(ω)``, shape (n_freqs, d) (MULRSP ``pdiag`` times dt)."""
        return np.real(np.diagonal(self.spectra(omega_rad_s), axis1=1, axis2=2)).copy()

    def coherence(self, omega_rad_s: OmegaSpec) -> NDArray[np.float64]:
        """Squared coherence ``|P_ij|²/(P_ii P_jj)`` (MULRSP ``scoh``), (n_freqs, d, d)."""
        return spectral.coherence(self.spectra(omega_rad_s))

    def relative_power_contribution(self, omega_rad_s: OmegaSpec) -> NDArray[np.float64]:
        """Relative power contribution ``r_ij(ω)`` (Eqs. 16-17, MULNOS), (n_freqs, d, d).

        For a pilot-rows process, of the pilot remnant ``U_r = A_ππ⁻¹ W_π`` among the
        pilot noise sources (pilot rows and columns; NaN elsewhere: not defined).
        """
        if self.fitted_rows is not None:
            pilot, _ = self._roles()
            fr = self.frequency_response(omega_rad_s)
            inv = np.linalg.inv(fr.poly[:, pilot][:, :, pilot])
            out = np.full(fr.poly.shape, np.nan)
            out[:, np.ix_(pilot, pilot)[0], np.ix_(pilot, pilot)[1]] = (
                spectral.relative_power_contribution(
                    inv, self.noise_covariance[np.ix_(pilot, pilot)]))
            return out
        fr = self.frequency_response(omega_rad_s)
        return spectral.relative_power_contribution(fr.transfer, self.noise_covariance)

    def _roles(self) -> tuple[list[int], list[int]]:
        if not self.pilot or not self.aircraft:
            raise SettingError(
                "describing functions need pilot and aircraft channel roles; build the "
                "process with pilot=[...] and aircraft=[...]"
            )
        return self.indices(self.pilot), self.indices(self.aircraft)

    def pilot_frf(self, omega_rad_s: OmegaSpec) -> NDArray[np.complex128]:
        """Pilot describing functions ``Y_π(e^{-jω dt})`` (Eq. 10), (n_freqs, n_pilot, n_aircraft).

        ``[f, i, j]``: response of pilot output i to aircraft output j (``π = Y_π Θ + U_r``).
        """
        pilot, aircraft = self._roles()
        fr = self.frequency_response(omega_rad_s)
        return spectral.pilot_frf(fr.poly, pilot, aircraft)

    def aircraft_frf(self, omega_rad_s: OmegaSpec) -> NDArray[np.complex128]:
        """Aircraft dynamics ``G_c(e^{-jω dt})`` (Eq. 3b), (n_freqs, n_aircraft, n_pilot)."""
        self._full_model("G_c (the aircraft rows)")
        pilot, aircraft = self._roles()
        fr = self.frequency_response(omega_rad_s)
        return spectral.aircraft_frf(fr.poly, pilot, aircraft)

    def remnant_spectra(self, omega_rad_s: OmegaSpec) -> NDArray[np.complex128]:
        """Spectral matrix of the pilot remnant ``U_r = A_ππ(B)⁻¹ W_π`` (Eq. 3a),
        ``dt A_ππ⁻¹ Σ_ππ A_ππ⁻ᴴ``, (n_freqs, n_pilot, n_pilot), unit²·s (two-sided)."""
        pilot, _ = self._roles()
        fr = self.frequency_response(omega_rad_s)
        inv = np.linalg.inv(fr.poly[:, pilot][:, :, pilot])
        return spectral.spectral_matrix(inv, self.noise_covariance[np.ix_(pilot, pilot)],
                                        self.dt)

    def exogenous_polynomial(self, omega_rad_s: OmegaSpec) -> NDArray[np.complex128]:
        """``B(e^{jω dt}) = Σ_k B(k) e^{-jωk dt}``, (n_freqs, d, m)."""
        omega = check_omega(omega_rad_s, self.dt)
        lags = np.arange(self.exogenous.shape[0])
        shift = np.exp(-1j * np.outer(omega * self.dt, lags))
        return np.einsum("fk,kij->fij", shift, self.exogenous)

    def forcing_frf(self, omega_rad_s: OmegaSpec) -> NDArray[np.complex128]:
        """Closed-loop response of every channel to each forcing, ``A⁻¹ B``, (n_freqs, d, m)
        (``[f, i, j]``: channel i per unit of forcing j)."""
        self._full_model("the closed-loop response to the forcing")
        fr = self.frequency_response(omega_rad_s)
        return fr.transfer @ self.exogenous_polynomial(omega_rad_s)

    def pilot_forcing_frf(self, omega_rad_s: OmegaSpec) -> NDArray[np.complex128]:
        """The pilot outputs' closed-loop response to each forcing, the pilot rows of
        :meth:`forcing_frf`, (n_freqs, n_pilot, m) (e.g. ``delta_w/psi_c``: the wheel's
        response to a heading command, ``u/ft``: the control's to a target).

        The pilot's *direct* response to a forcing, ``(I - A_ππ)⁻¹ B_π``, is zero for the
        compensatory pilot rows of least squares and Yule-Walker (the forcing enters the
        aircraft rows); the regularized method's pilot rows have their own ``B``.
        """
        pilot, _ = self._roles()
        return self.forcing_frf(omega_rad_s)[:, pilot]

    # -- time domain ---------------------------------------------------------------
    def state_covariance(self) -> NDArray[np.float64]:
        """Stationary covariance (K d, K d) of ``[x(n); …; x(n-K+1)]`` (discrete Lyapunov).

        Raises
        ------
        NotStationaryError
            If the process is not stable.
        """
        self._full_model("the stationary covariance")
        if not self.is_stable:
            raise NotStationaryError(
                f"the AR process is not stationary (largest pole modulus "
                f"{self.spectral_radius:.6f} >= 1); its stationary covariance does not exist"
            )
        k, d = self.order, self.n_channels
        if k == 0:
            return self.noise_covariance.copy()
        q = np.zeros((k * d, k * d))
        q[:d, :d] = self.noise_covariance
        gamma = solve_discrete_lyapunov(self.companion(), q)
        return 0.5 * (gamma + gamma.T)

    def autocovariance(self, max_lag: int) -> NDArray[np.float64]:
        """Theoretical ``C(l) = E[x(n+l) x(n)ᵀ]`` for l = 0..max_lag, (max_lag + 1, d, d)."""
        k, d = self.order, self.n_channels
        gamma = self.state_covariance()
        out = np.zeros((max_lag + 1, d, d))
        for lag in range(max_lag + 1):
            if lag < max(k, 1):
                out[lag] = gamma[:d, lag * d : (lag + 1) * d]
            else:
                out[lag] = sum(self.coefficients[j] @ out[lag - 1 - j] for j in range(k))
        return out

    def simulate(
        self,
        n_samples: int,
        *,
        seed: int | np.random.Generator | None = None,
        initial: str = "stationary",
    ) -> Record:
        """A Gaussian realisation as a :class:`~pilotid.identification.records.Record`.

        Parameters
        ----------
        n_samples : int
        seed : int or numpy.random.Generator, optional
            Seed of :func:`numpy.random.default_rng`; the same seed gives the same record.
        initial : {"stationary", "zero"}
            ``"stationary"`` draws the first K samples from the stationary distribution
            (so the record is stationary from its first row; needs a stable process);
            ``"zero"`` starts from zeros.
        """
        self._full_model("simulation")
        if self.forcing:
            raise SettingError("simulate() draws the innovation-driven process only; a "
                               "process with forcing inputs needs the forcing samples")
        rng = np.random.default_rng(seed)
        data = simulate_batch(self, int(n_samples), 1, rng, initial=initial)[0]
        return Record(
            data=data,
            channels=self.channels,
            dt=self.dt,
            pilot=self.pilot,
            aircraft=self.aircraft,
            metadata={
                "simulated_from": "ARProcess",
                "order": self.order,
                "seed": seed if isinstance(seed, int) else None,
            },
        )


def _sqrt_psd(matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    """A square root ``S`` with ``S Sᵀ = matrix`` for a (semi-)definite matrix."""
    w, v = np.linalg.eigh(matrix)
    return v * np.sqrt(np.clip(w, 0.0, None))


def simulate_batch(
    process: ARProcess,
    n_samples: int,
    n_batch: int,
    rng: np.random.Generator,
    *,
    initial: str | NDArray[np.float64] = "stationary",
) -> NDArray[np.float64]:
    """``n_batch`` independent realisations, shape (n_batch, n_samples, d).

    The recursion runs once over time with all realisations as a batch.  ``initial`` is
    ``"stationary"`` (x(0..K-1) from the stationary distribution), ``"zero"`` (a zero
    pre-sample) or an array ``(K, d)`` of given x(0..K-1), shared by every realisation
    (a simulation conditional on observed initial values; it needs no stationarity).
    """
    given = None
    if not isinstance(initial, str):
        given = np.asarray(initial, dtype=float)
        if given.shape != (process.order, process.n_channels):
            raise SettingError(
                f"initial values must have shape ({process.order}, {process.n_channels}); "
                f"got {given.shape}"
            )
        initial = "given"
    if initial not in ("stationary", "zero", "given"):
        raise SettingError(f"initial must be 'stationary', 'zero' or an array; got {initial!r}")
    if n_samples < 1:
        raise SettingError(f"n_samples must be a positive integer; got {n_samples}")
    k, d = process.order, process.n_channels
    noise = rng.standard_normal((n_batch, n_samples, d)) @ _sqrt_psd(process.noise_covariance).T
    if k == 0:
        return noise
    # Rows 0..k-1 hold the initial values: x(0..k-1) drawn from the stationary
    # distribution, or the zero pre-sample x(-k..-1) (then dropped).
    offset = k if initial == "zero" else 0
    out = np.zeros((n_batch, max(n_samples + offset, k), d))
    if given is not None:
        out[:, :k] = given
    elif initial == "stationary":
        state = rng.standard_normal((n_batch, k * d)) @ _sqrt_psd(process.state_covariance()).T
        out[:, :k] = state.reshape(n_batch, k, d)[:, ::-1]  # state = [x(k-1); ...; x(0)]
    stacked = np.concatenate(list(process.coefficients), axis=1).T  # (k d, d)
    for t in range(k, out.shape[1]):
        past = out[:, t - k : t][:, ::-1].reshape(n_batch, k * d)
        out[:, t] = past @ stacked + noise[:, t - offset]
    return out[:, offset : offset + n_samples]
