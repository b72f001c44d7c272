"""Scripted multiloop linear pilots whose describing functions are known exactly.

Model
-----
For pilot output ``i`` (``δw`` deg, ``δp`` cm) and aircraft output ``j`` (φ, ψ, β deg)
the pilot is a discrete-time system at the env's sample interval ``dt``::

    u_i(n)  = Σ_j K_ij · LL_ij(z) θ_j(n - d)  +  ρ_i(n)  [+ feedforward_i(n)]
    π_i(n)  = NM_i(z) u_i(n)

- ``LL_ij(z)``: the zero-order-hold equivalent of the lead-lag
  ``(1 + T_L,ij s)/(1 + T_I,i s)``: a lead per loop and one lag ``T_I,i > 0`` per pilot
  output (the limb's equalization), so ``LL(1) = 1`` and ``K_ij`` is the static gain (deg/deg
  or cm/deg);
- ``z^{-d}``: an effective delay of ``d`` whole samples;
- ``NM_i(z)``: the neuromuscular low-pass ``ω_nm² / (s² + 2 ζ_nm ω_nm s + ω_nm²)`` as its
  pole-matched, zero-free discrete equivalent
  ``NM(z) = (1 + a_1 + a_2) z^{-1} / (1 + a_1 z^{-1} + a_2 z^{-2})`` with the continuous
  poles mapped by ``z = e^{s dt}`` and unit static gain.  It is strictly proper, so it adds
  one more sample of delay and ``Y_π(0) = 0`` holds (the paper's assumption 6).  The
  zero-order-hold equivalent would add a sampling zero at ``z ≈ -0.91`` (at 11 rad/s and
  0.052 s), a property of holding the input over a sample rather than of a human limb,
  which a low-order AR model of the remnant cannot invert;
- ``ρ_i(n)``: the remnant, white Gaussian noise through the same first-order lag as the
  output's loops, ``ρ(n+1) = α_i ρ(n) + √(1-α_i²) σ_ρ,i w(n)``, ``α_i = e^{-dt/T_I,i}``
  (stationary std ``σ_ρ,i``): noise injected into the pilot's own equalization, as in
  Levison's observation-noise picture, then through the neuromuscular filter.  The
  pilot's remnant is ``U_r = NM · ρ`` in the paper's Eq. (3a).

Because the loops of one output share their lag with the remnant and the neuromuscular
filter has no zeros, each pilot row is exactly a finite autoregression with exogenous
inputs, ``(1 - α_i B) D_nm(B) π_i(n) = g B^{d+1} Σ_j K_ij N_ij(B) θ_j(n) + g b_i w_i(n-1)``
(``D_nm`` the neuromuscular denominator, ``N_ij`` first-order lead numerators): the pilot
lies in the class of the paper's Eqs. (6a) and (11), and an AR fit of order ≥ d + 2
estimates Y_π without truncation bias, whatever the aircraft and turbulence.  Pilots
outside that class (a lag per loop, a remnant with its own filter) can be built with
:meth:`MultiloopPilotParams.replace` to study the method's bias.

Default parameters
------------------
An IFR pilot flying on φ, ψ and β alone (β the aerodynamic sideslip the vane shows, the
env's default), with the paper's findings (Figs. 7-8: lead on δw/φ and δw/ψ, a static
gain of minus sign on the error-referred δw/β, almost no pedal under IFR) and typical
human-operator values: effective delay 5 samples (0.26 s), neuromuscular 11 rad/s,
ζ 0.25.  In configuration II (exact closed-loop analysis at the middle of the data
window, :mod:`pilotid.agents.closed_loop`): the bank loop crosses 0 dB at 0.54 rad/s
(91 deg phase margin) and again at 1.48 rad/s (68 deg) with the other loops closed, the
lightly damped Dutch roll's resonance lying between; the heading loop crosses over at
0.18 rad/s (53 deg) with the bank and sideslip loops closed
(:func:`~pilotid.agents.closed_loop.loop_crossovers`); rms φ 1.66 deg, ψ 1.48 deg, β 1.16
deg, wheel 22.2 deg, pedal 0.27 cm; the remnant carries 50 % of the wheel's and 75 % of
the pedal's power (the paper: only about half of the wheel power linearly explained,
more than 70 % of the pedal power the pilot's own noise).  It flies configurations II,
IV and V without loss of control, the wheel's rms at most 26.6 deg (IV): three standard
deviations inside the 80 deg stops.

The heading loop is as tight as the wheel allows.  Heading is steered through bank
(``ψ̇ ≈ (g/V0) φ``), so its crossover is about ``(K_ψ/K_φ) g/V0``.  The earlier default
(``K = (-6, -3, 4)``, leads 0.6 s and 1.2 s) crossed over at 0.07 rad/s and drifted 21 m
rms off the centreline over the data window (37 m at the ceiling; 20 approaches); this
one holds 16 m (26 m) with the same wheel activity (22 deg rms, at a stop in 0.04 % of
the samples).  Tighter loops cost wheel: 0.21 rad/s (``K = (-5, -8, 2)``, leads 0.9 s
and 0.4 s) needs 24.8 deg rms in II and 28.8 deg in IV, beyond the three-sigma margin;
0.39 rad/s (``K = (-6, -16, 2)``, leads 0.4 s) is stable but needs 2.3 deg of bank rms
and 37 deg of wheel rms, at a stop 3.6 % of the time: with a bank loop no faster than
this, a heading loop near 0.4 rad/s runs the wheel into its stops.

The describing-function matrix (the ground truth) is therefore, with ``z = e^{jω dt}``::

    Y_π,ij(e^{jω dt}) = NM_i(z) · z^{-d} · K_ij · LL_ij(z)

computed in :meth:`MultiloopPilot.describing_function` from the three factors, while
:meth:`MultiloopPilot.predict` runs the filters sample by sample (two independent
implementations, compared by the tests).  Sign convention: ``π = Y_π Θ + U_r``
(Eq. 3a); the paper's error-referred functions are ``-Y_π``.

The VFR pilot (:class:`GustFeedforwardPilot`) adds a feedforward on the felt motion cues
(roll and yaw acceleration, lateral specific force).  Those cues carry the gust one sample
before it shows in φ, ψ, β; through the neuromuscular filter's one-sample delay the
feedforward puts the gust's newest innovation into the pilot's output at the same sample
as into the aircraft outputs, which is what makes the paper's structure check fail.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pilotid.agents.base import as_batch, check_observations, check_step, pilot_state
from pilotid.core import vocabulary as vocab
from pilotid.core.checks import whole_number
from pilotid.core.errors import SettingError, TaskMismatchError
from pilotid.envs.aircraft import ControlGearing, lateral_model
from pilotid.envs.configurations import approach_configuration
from pilotid.envs.dynamics import CueModel

if TYPE_CHECKING:
    from pilotid.envs.task import ApproachTask

__all__ = [
    "AIRCRAFT_OUTPUTS",
    "IFR_OBSERVATIONS",
    "MOTION_CUES",
    "PILOT_OUTPUTS",
    "GustFeedforwardPilot",
    "MultiloopPilot",
    "MultiloopPilotParams",
    "PilotARXRows",
]

PILOT_OUTPUTS = vocab.PILOT_CHANNELS
"""Pilot output channels: wheel (deg) and pedal (cm)."""
AIRCRAFT_OUTPUTS = vocab.AIRCRAFT_CHANNELS
"""Aircraft output channels the pilot closes loops on (deg)."""
IFR_OBSERVATIONS = vocab.IFR_OBSERVATIONS
"""The landing-approach env's IFR observation names."""
MOTION_CUES = vocab.CUE_NAMES
"""Felt motion cues appended to the observation under VFR."""
_FEEDBACK_OBS = vocab.FEEDBACK_OBSERVATIONS
_DEFAULT_INTERNAL_MODEL = "I"

Matrix23 = tuple[tuple[float, float, float], tuple[float, float, float]]


def _m23(value: ArrayLike, name: str) -> Matrix23:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2, 3):
        raise SettingError(f"{name} must be a 2x3 matrix (delta_w, delta_p) x (phi, psi, beta), "
                           f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SettingError(f"{name} must be finite, got {arr.tolist()}")
    return tuple(tuple(float(v) for v in row) for row in arr)  # type: ignore[return-value]


@dataclass(frozen=True)
class MultiloopPilotParams:
    """Parameters of :class:`MultiloopPilot` (see the module docstring for the model).

    Matrices are 2x3, rows ``(δw, δp)``, columns ``(φ, ψ, β)``.

    Parameters
    ----------
    gain
        Static loop gains ``K_ij``: deg of wheel per deg (row 0), cm of pedal per deg
        (row 1).  Negative on φ and ψ: a right bank or heading is met with left wheel.
    lead_s
        Lead time constants ``T_L,ij`` of each loop, s (≥ 0).
    lag_s
        Lag time constant ``T_I,i`` of each output's loops and remnant,
        ``(wheel, pedal)``, s (> 0).
    delay_samples
        Effective delay ``d`` in whole samples (before the neuromuscular filter).
    neuromuscular_rad_s, neuromuscular_damping
        Neuromuscular natural frequency ω_nm (rad/s) and damping ratio ζ_nm.
    remnant_std
        Stationary std ``σ_ρ`` of the remnant at the neuromuscular input,
        ``(wheel deg, pedal cm)``.  The default gives remnant shares of 0.50 (wheel) and
        0.75 (pedal) in configuration II; see
        :func:`pilotid.agents.closed_loop.calibrate_remnant` for other shares.
    dt_s
        Sample interval, s (the env's step).
    """

    gain: Matrix23 = ((-4.0, -5.5, 2.0), (0.0, 0.0, 0.15))
    lead_s: Matrix23 = ((0.9, 0.3, 0.0), (0.0, 0.0, 0.0))
    lag_s: tuple[float, float] = (0.1, 0.5)
    delay_samples: int = 4
    neuromuscular_rad_s: float = 11.0
    neuromuscular_damping: float = 0.25
    remnant_std: tuple[float, float] = (12.3, 0.2086)
    dt_s: float = 0.052

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _m23(self.gain, "gain"))
        object.__setattr__(self, "lead_s", _m23(self.lead_s, "lead_s"))
        lag = tuple(float(v) for v in np.atleast_1d(np.asarray(self.lag_s, dtype=float)))
        if len(lag) != 2 or not all(v > 0 and math.isfinite(v) for v in lag):
            raise SettingError(
                f"lag_s must be two time constants > 0 (wheel, pedal) in s, got {self.lag_s!r}"
            )
        object.__setattr__(self, "lag_s", lag)
        if np.any(np.asarray(self.lead_s) < 0):
            raise SettingError(f"lead_s must be >= 0, got {list(self.lead_s)}")
        object.__setattr__(self, "delay_samples",
                           whole_number("delay_samples", self.delay_samples, minimum=0))
        if not (self.dt_s > 0 and math.isfinite(self.dt_s)):
            raise SettingError(f"dt_s must be a positive number of seconds, got {self.dt_s!r}")
        if not (self.neuromuscular_rad_s > 0 and self.neuromuscular_damping > 0):
            raise SettingError("neuromuscular_rad_s and neuromuscular_damping must be > 0")
        rem = tuple(float(v) for v in self.remnant_std)
        if len(rem) != 2 or min(rem) < 0 or not all(map(math.isfinite, rem)):
            raise SettingError(f"remnant_std must be two finite values >= 0, got {rem}")
        object.__setattr__(self, "remnant_std", rem)

    def replace(self, **changes: object) -> MultiloopPilotParams:
        """A copy with some parameters changed (validated again)."""
        return replace(self, **changes)

    @property
    def effective_delay_s(self) -> float:
        """Pure delay ``d·dt`` plus the neuromuscular filter's one held sample, s."""
        return (self.delay_samples + 1) * self.dt_s


@dataclass(frozen=True)
class PilotARXRows:
    """The pilot's two output rows as exact finite autoregressions with exogenous inputs.

    ``π_i(n) = Σ_k own[i, k-1] π_i(n-k) + Σ_j Σ_k inputs[i, j, k-1] θ_j(n-k) + ε_i(n)``
    (``k`` from 1), ``ε_i`` white with standard deviation ``innovation_std[i]``,
    independent of every regressor: the row of a VAR fitted to the pilot's records as the
    data define it, in the VAR's sign convention (module docstring: ``(1 - α_i B)
    D_nm(B) π_i(n) = g B^{d+1} Σ_j K_ij N_ij(B) θ_j(n) + g b_i w_i(n-2)``).

    Attributes
    ----------
    own : array, shape (2, 3)
        Coefficients of the row's own lags 1-3 (the other pilot output's are zero).
    inputs : array, shape (2, 3, d + 2)
        Coefficients of ``(φ, ψ, β)`` at lags ``1 .. d + 2``; zero before lag ``d + 1``
        (deg/deg for the wheel, cm/deg for the pedal).
    innovation_std : array, shape (2,)
        ``g b_i``: the wheel's in deg, the pedal's in cm.
    dt_s : float
        Sample interval, s.
    """

    own: NDArray[np.float64]
    inputs: NDArray[np.float64]
    innovation_std: NDArray[np.float64]
    dt_s: float

    def describing_function(self, omega_rad_s: ArrayLike) -> NDArray[np.complex128]:
        """``Y_π`` of the rows, ``B_ij(z) / A_i(z)`` at ``z = e^{jω dt}``, shape
        ``(n_freqs, 2, 3)``."""
        omega = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        z = np.exp(-1j * omega * self.dt_s)
        lags_own = z[:, None] ** np.arange(1, self.own.shape[1] + 1)[None]
        lags_in = z[:, None] ** np.arange(1, self.inputs.shape[2] + 1)[None]
        den = 1.0 - lags_own @ self.own.T                                  # (n, 2)
        num = np.einsum("nk,ijk->nij", lags_in, self.inputs)               # (n, 2, 3)
        return num / den[:, :, None]

    def support(self) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Where the coefficients are nonzero: masks shaped like :attr:`own` and
        :attr:`inputs`."""
        return self.own != 0.0, self.inputs != 0.0

    @property
    def n_lags(self) -> int:
        """The rows' longest lag, samples."""
        return max(self.own.shape[1], self.inputs.shape[2])

    def design(self, row: int, pilot: NDArray[np.float64], aircraft: NDArray[np.float64]
               ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The regression of row ``row`` on its nonzero lags only, for one record.

        Parameters
        ----------
        row : int
            0 (wheel) or 1 (pedal).
        pilot, aircraft : arrays, shapes (n, 2) and (n, 3)
            The record's ``(δw, δp)`` and ``(φ, ψ, β)`` in the rows' units.

        Returns
        -------
        regressors : array, shape (n - n_lags, p)
            The row's own lags 1-3, then each input's nonzero lags (inputs in order).
        target : array, shape (n - n_lags,)
            ``π_row(n)``.
        coefficients : array, shape (p,)
            The true coefficients of those regressors.
        """
        own, inputs = self.support()
        lag, n = self.n_lags, pilot.shape[0]
        cols = [pilot[lag - k:n - k, row] for k in np.flatnonzero(own[row]) + 1]
        truth = list(self.own[row][own[row]])
        for j in range(inputs.shape[1]):
            for k in np.flatnonzero(inputs[row, j]) + 1:
                cols.append(aircraft[lag - k:n - k, j])
                truth.append(self.inputs[row, j, k - 1])
        return np.column_stack(cols), pilot[lag:, row], np.asarray(truth)

    def least_squares(self, records: Sequence[Any]) -> PilotARXRows:
        """These rows re-estimated from ``records`` by least squares on their nonzero lags
        alone: an estimator told the rows' structure (the conditional maximum-likelihood
        estimate once the support is known), the floor a VAR's pilot rows are measured
        against.

        Parameters
        ----------
        records : sequence of Record
            With pilot channels ``(δw, δp)`` and aircraft channels ``(φ, ψ, β)``; pooled,
            each record's mean removed (as the AR methods do).

        Returns
        -------
        PilotARXRows
            The estimates (zero off the support) and the residuals' standard deviations.

        Raises
        ------
        SettingError
            No records, records without two pilot and three aircraft channels, at another
            sample interval, or too short for the rows' lags.
        """
        if not records:
            raise SettingError("least_squares needs at least one record")
        for r in records:
            if (len(r.pilot), len(r.aircraft)) != self.inputs.shape[:2]:
                raise SettingError(
                    f"{r.label} has pilot channels {list(r.pilot)} and aircraft "
                    f"channels {list(r.aircraft)}; these rows need {self.inputs.shape[0]} and "
                    f"{self.inputs.shape[1]} (δw, δp and φ, ψ, β)")
            if not math.isclose(float(r.dt), self.dt_s, rel_tol=1e-6):
                raise SettingError(f"{r.label} is sampled at {r.dt:g} s; these rows are at "
                                   f"{self.dt_s:g} s")
            if r.n_samples <= 2 * self.n_lags:
                raise SettingError(f"{r.label} has {r.n_samples} samples; these "
                                   f"rows need more than {2 * self.n_lags}")
        own, inputs = np.zeros_like(self.own), np.zeros_like(self.inputs)
        own_mask, in_mask = self.support()
        sigma = np.zeros(own.shape[0])
        for i in range(own.shape[0]):
            parts = []
            for r in records:
                p = r.select(list(r.pilot)).data
                a = r.select(list(r.aircraft)).data
                parts.append(self.design(i, p - p.mean(axis=0), a - a.mean(axis=0)))
            x = np.concatenate([q[0] for q in parts])
            y = np.concatenate([q[1] for q in parts])
            coef = np.linalg.lstsq(x, y, rcond=None)[0]
            resid = y - x @ coef
            sigma[i] = math.sqrt(float(resid @ resid) / max(y.size - coef.size, 1))
            n_own = int(own_mask[i].sum())
            own[i, own_mask[i]] = coef[:n_own]
            inputs[i][in_mask[i]] = coef[n_own:]     # input by input, lag by lag: design()
        return PilotARXRows(own=own, inputs=inputs, innovation_std=sigma, dt_s=self.dt_s)


@dataclass(frozen=True)
class _Filters:
    """Discrete coefficients derived once from the parameters."""

    ll_a: NDArray[np.float64]        # (2, 3) lead-lag pole e^{-dt/T_I}
    ll_c: NDArray[np.float64]        # (2, 3) state-to-output weight (1 - T_L/T_I)
    ll_d: NDArray[np.float64]        # (2, 3) feedthrough T_L/T_I
    gain: NDArray[np.float64]        # (2, 3)
    nm_phi: NDArray[np.float64]      # (2, 2)
    nm_gamma: NDArray[np.float64]    # (2,)
    nm_c: NDArray[np.float64]        # (2,)
    rem_a: NDArray[np.float64]       # (2,) the row's lag pole
    rem_b: NDArray[np.float64]       # (2,) sqrt(1 - a^2) * sigma


def _filters(p: MultiloopPilotParams) -> _Filters:
    lag = np.asarray(p.lag_s)[:, None]  # (2, 1): one lag per output row
    lead = np.asarray(p.lead_s)
    w, z = p.neuromuscular_rad_s, p.neuromuscular_damping
    # Continuous poles -zw ± jw sqrt(1-z²) mapped by e^{s dt} (complex or real pair).
    poles = np.roots([1.0, 2.0 * z * w, w * w]).astype(complex)
    zp = np.exp(poles * p.dt_s)
    a1, a2 = float(-(zp[0] + zp[1]).real), float((zp[0] * zp[1]).real)
    # State [π(n), π(n-1)]: π(n+1) = -a1 π(n) - a2 π(n-1) + (1 + a1 + a2) u(n).
    nm_phi = np.array([[-a1, -a2], [1.0, 0.0]])
    nm_gamma = np.array([[1.0 + a1 + a2], [0.0]])
    rem_a = np.exp(-p.dt_s / lag[:, 0])
    return _Filters(
        ll_a=np.broadcast_to(np.exp(-p.dt_s / lag), lead.shape).copy(),
        ll_c=1.0 - lead / lag,
        ll_d=lead / lag,
        gain=np.asarray(p.gain),
        nm_phi=nm_phi,
        nm_gamma=nm_gamma[:, 0],
        nm_c=np.array([1.0, 0.0]),
        rem_a=rem_a,
        rem_b=np.sqrt(1.0 - rem_a**2) * np.asarray(p.remnant_std),
    )


@dataclass
class MultiloopPilot:
    """Scripted multiloop linear pilot with SB3's ``predict`` contract.

    Parameters
    ----------
    params
        Pilot parameters (default: an IFR pilot that flies configurations II, IV and V).
    observation_names
        Names of the env's observation vector; φ, ψ, β are looked up by name
        (``phi_deg``, ``psi_deg``, ``beta_deg``).  With a heading command
        (``psi_command_deg``, an approach flown with ``forcing="heading"``) the heading
        loop closes on the error ``ψ - ψ_c``: the pilot's describing function (with
        respect to ψ) is the same, and the command reaches the wheel and pedal through
        ``-Y_π,ψ``.
    seed
        Seed of the remnant generator (``None``: fresh entropy).

    Notes
    -----
    The pilot state (filters and delay line) is carried in the ``state`` returned by
    :meth:`predict`, one row per env, as SB3 does for recurrent policies; rows whose
    ``episode_start`` is true start from rest.  ``deterministic=True`` switches the
    remnant off (the pilot's linear part only).
    """

    params: MultiloopPilotParams = field(default_factory=MultiloopPilotParams)
    observation_names: Sequence[str] = IFR_OBSERVATIONS
    seed: int | None = None

    def __post_init__(self) -> None:
        self.observation_names = tuple(self.observation_names)
        missing = [n for n in _FEEDBACK_OBS if n not in self.observation_names]
        if missing:
            raise SettingError(
                f"observation names lack {', '.join(missing)}; got "
                f"{', '.join(self.observation_names)}"
            )
        self._theta_idx = np.array([self.observation_names.index(n) for n in _FEEDBACK_OBS])
        command = vocab.HEADING_COMMAND.env_name
        self._command_idx = (self.observation_names.index(command)
                             if command in self.observation_names else None)
        self._f = _filters(self.params)
        self._rng = np.random.default_rng(self.seed)
        d = self.params.delay_samples
        # State layout per env: lead-lag (6) | delay line (2*d) | remnant (2) | NM (4).
        self._slices = {
            "ll": slice(0, 6),
            "delay": slice(6, 6 + 2 * d),
            "rem": slice(6 + 2 * d, 8 + 2 * d),
            "nm": slice(8 + 2 * d, 12 + 2 * d),
        }
        self.state_size = 12 + 2 * d

    # ------------------------------------------------------------------ interface
    @property
    def dt_s(self) -> float:
        """The pilot's step, s (``params.dt_s``)."""
        return self.params.dt_s

    @classmethod
    def for_task(cls, task: ApproachTask, **kwargs: Any) -> MultiloopPilot:
        """The pilot for ``task``: its observations and its step (``params`` get the
        task's ``dt_s``); ``kwargs`` are further fields (``params``, ``seed``)."""
        params = kwargs.pop("params", MultiloopPilotParams()).replace(dt_s=task.dt_s)
        return cls(params=params, observation_names=task.observation_names, **kwargs)

    def check_task(self, task: ApproachTask) -> None:
        """Refuse a task this pilot was not built for (:func:`.base.check_pilot_task`).

        Raises
        ------
        TaskMismatchError
            If the task's step differs from ``params.dt_s`` (the filters and the
            describing function are discrete at that step) or its observations differ.
        """
        check_step(self.params.dt_s, task, what=f"the pilot ({type(self).__name__})",
                   fix=f"build it with {type(self).__name__}.for_task(task) or "
                   f"MultiloopPilotParams(dt_s={task.dt_s:g})")
        check_observations(self.observation_names, task,
                           what=f"the pilot ({type(self).__name__})")

    def reset(self, seed: int | None = None) -> None:
        """Reseed the remnant generator."""
        self._rng = np.random.default_rng(seed)

    def initial_state(self, n_envs: int = 1) -> NDArray[np.float64]:
        """Filters at rest and the remnant drawn from its stationary distribution."""
        s = np.zeros((n_envs, self.state_size))
        s[:, self._slices["rem"]] = self._rng.standard_normal((n_envs, 2)) * np.asarray(
            self.params.remnant_std
        )
        return s

    def predict(
        self,
        observation: NDArray[np.floating],
        state: NDArray[np.float64] | None = None,
        episode_start: NDArray[np.bool_] | None = None,
        deterministic: bool = False,
    ) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
        """Wheel (deg) and pedal (cm) for observation(s) ``(n_obs,)`` or ``(n_envs, n_obs)``.

        Returns
        -------
        actions, state
            ``(2,)`` or ``(n_envs, 2)`` float32, and the new pilot state
            ``(n_envs, state_size)``.
        """
        obs, single = as_batch(observation, len(self.observation_names))
        state = pilot_state(state, obs.shape[0], self.state_size, episode_start,
                            self.initial_state)
        if deterministic:
            state[:, self._slices["rem"]] = 0.0
        action = self._step(obs, state, deterministic)
        action32 = action.astype(np.float32)
        return (action32[0] if single else action32), state

    # ------------------------------------------------------------------ dynamics
    def _feedforward(
        self, obs: NDArray[np.float64], state: NDArray[np.float64]
    ) -> NDArray[np.float64] | None:
        """Extra neuromuscular input (none for the IFR pilot); ``state`` is pre-update."""
        return None

    def _step(
        self, obs: NDArray[np.float64], state: NDArray[np.float64], deterministic: bool
    ) -> NDArray[np.float64]:
        f, sl, d = self._f, self._slices, self.params.delay_samples
        n = obs.shape[0]
        theta = obs[:, self._theta_idx]                               # (n, 3)
        if self._command_idx is not None:  # a heading command: fly the error
            theta[:, 1] -= obs[:, self._command_idx]
        nm = state[:, sl["nm"]].reshape(n, 2, 2)
        action = nm @ f.nm_c                                          # (n, 2)

        ll = state[:, sl["ll"]].reshape(n, 2, 3)
        loops = f.ll_c * ll + f.ll_d * theta[:, None, :]              # LL(z) theta
        e = np.einsum("ij,nij->ni", f.gain, loops)                    # (n, 2)
        state[:, sl["ll"]] = (f.ll_a * ll + (1.0 - f.ll_a) * theta[:, None, :]).reshape(n, 6)

        if d:
            line = state[:, sl["delay"]].reshape(n, d, 2)             # e(n-1) .. e(n-d)
            u = line[:, -1, :].copy()
            line[:, 1:, :] = line[:, :-1, :].copy()
            line[:, 0, :] = e
            state[:, sl["delay"]] = line.reshape(n, 2 * d)
        else:
            u = e

        rem = state[:, sl["rem"]]
        u = u + rem
        if not deterministic:
            state[:, sl["rem"]] = f.rem_a * rem + f.rem_b * self._rng.standard_normal((n, 2))
        ff = self._feedforward(obs, state)
        if ff is not None:
            u = u + ff

        state[:, sl["nm"]] = (
            np.einsum("ij,nkj->nki", f.nm_phi, nm) + u[:, :, None] * f.nm_gamma
        ).reshape(n, 4)
        return action

    # ------------------------------------------------------------------ ground truth
    def state_space(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The pilot as ``ξ(n+1) = F ξ(n) + G θ(n) + E w(n)``, ``π(n) = H ξ(n)``.

        ``θ`` is ``(φ, ψ, β)`` in deg, ``w`` the remnant's unit white noise (2), ``ξ`` the
        state of :meth:`predict` in the same layout.  Used for exact closed-loop
        covariances (the feedforward of :class:`GustFeedforwardPilot` is not included).

        Returns
        -------
        F, G, E, H
            ``(m, m)``, ``(m, 3)``, ``(m, 2)``, ``(2, m)`` with ``m = state_size``.
        """
        f, sl, d = self._f, self._slices, self.params.delay_samples
        m = self.state_size
        big_f = np.zeros((m, m))
        big_g = np.zeros((m, 3))
        big_e = np.zeros((m, 2))
        big_h = np.zeros((2, m))
        ll0, rem0, nm0, dl0 = sl["ll"].start, sl["rem"].start, sl["nm"].start, sl["delay"].start
        # e_i = sum_j K_ij (c_ij s_ij + d_ij theta_j): as rows over (state, theta).
        e_state = np.zeros((2, m))
        e_theta = np.zeros((2, 3))
        for i in range(2):
            for j in range(3):
                k = ll0 + 3 * i + j
                big_f[k, k] = f.ll_a[i, j]
                big_g[k, j] = 1.0 - f.ll_a[i, j]
                e_state[i, k] = f.gain[i, j] * f.ll_c[i, j]
                e_theta[i, j] = f.gain[i, j] * f.ll_d[i, j]
        # u = e(n - d) + rho(n): from the delay line's oldest slot, or e itself.
        u_state = np.zeros((2, m))
        u_theta = np.zeros((2, 3))
        if d:
            for i in range(2):
                big_f[dl0 + i] = e_state[i]
                big_g[dl0 + i] = e_theta[i]
                for lag in range(1, d):
                    big_f[dl0 + 2 * lag + i, dl0 + 2 * (lag - 1) + i] = 1.0
                u_state[i, dl0 + 2 * (d - 1) + i] = 1.0
        else:
            u_state, u_theta = e_state.copy(), e_theta.copy()
        for i in range(2):
            u_state[i, rem0 + i] += 1.0
            big_f[rem0 + i, rem0 + i] = f.rem_a[i]
            big_e[rem0 + i, i] = f.rem_b[i]
            rows = slice(nm0 + 2 * i, nm0 + 2 * i + 2)
            big_f[rows, rows] = f.nm_phi
            big_f[rows] += np.outer(f.nm_gamma, u_state[i])
            big_g[rows] += np.outer(f.nm_gamma, u_theta[i])
            big_h[i, rows] = f.nm_c
        return big_f, big_g, big_e, big_h

    def describing_function(self, omega_rad_s: ArrayLike) -> NDArray[np.complex128]:
        """Exact describing-function matrix ``Y_π(e^{jω dt})``, shape ``(n_freqs, 2, 3)``.

        Rows ``(δw deg, δp cm)``, columns ``(φ, ψ, β deg)``; sign as in Eq. (3a).
        """
        omega = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        p, f = self.params, self._f
        z = np.exp(1j * omega * p.dt_s)[:, None, None]
        ll = f.ll_d + f.ll_c * (1.0 - f.ll_a) / (z - f.ll_a)
        delay = z ** (-p.delay_samples)
        return self.neuromuscular_response(omega)[:, :, None] * delay * f.gain * ll

    def arx_rows(self) -> PilotARXRows:
        """The pilot's rows as the exact finite ARX a VAR of its records estimates.

        From :meth:`predict`'s recursions (``ρ(n+1) = α ρ(n) + b w(n)``, the lead-lag's
        ``ℓ(n+1) = α ℓ(n) + (1 - α) θ(n)`` read out as ``c ℓ + (T_L/T_I) θ`` with ``c = 1 -
        T_L/T_I``, the neuromuscular ``π(n+1) = -a_1 π(n) - a_2 π(n-1) + g u(n)``): the
        own lags are those of ``(1 - α B)(1 + a_1 B + a_2 B²)``, each input's lags ``d + 1``
        and ``d + 2`` carry ``g K (T_L/T_I)`` and ``g K (c (1 - α) - α T_L/T_I)``, and the
        innovation is ``g b w(n - 2)``.  For :class:`GustFeedforwardPilot` these are the
        rows of the feedback path (its feedforward adds terms in the felt gusts).
        """
        f, d = self._f, self.params.delay_samples
        a1, a2 = -f.nm_phi[0, 0], -f.nm_phi[0, 1]
        g = 1.0 + a1 + a2
        alpha = f.rem_a                                                   # (2,)
        own = np.stack([-np.array([a1 - al, a2 - al * a1, -al * a2]) for al in alpha])
        inputs = np.zeros((2, 3, d + 2))
        inputs[:, :, d] = g * f.gain * f.ll_d
        inputs[:, :, d + 1] = g * f.gain * (f.ll_c * (1.0 - f.ll_a) - f.ll_a * f.ll_d)
        return PilotARXRows(own=own, inputs=inputs, innovation_std=g * f.rem_b,
                            dt_s=self.params.dt_s)

    def parameters(self) -> dict[tuple[str, str], dict[str, Any]]:
        """The true parameters of every loop in the names of the pilot-model fits.

        Keys ``(pilot output, aircraft output)``; each value ``{"model": "lead-lag",
        "form": "zoh-matched", "K", "T_L_s", "T_I_s", "tau_s", "zeta_nm",
        "omega_nm_rad_s"}``.  The discrete structure maps to the continuous names of
        :mod:`pilotid.identification.pilot_models` exactly in its ``zoh-matched`` form,
        ``Y(z) = K·LL(z)·z^{-τ/dt}·g/(1 + a_1 z^{-1} + a_2 z^{-2})``: ``K = gain[i][j]``
        (the static gain, ``LL(1) = 1``); ``T_L_s = lead_s[i][j]`` and ``T_I_s =
        lag_s[i]`` (shared by the limb's loops) are the time constants whose
        zero-order-hold equivalent ``LL`` is; ``zeta_nm``, ``omega_nm_rad_s`` the
        continuous poles of the pole-matched limb; ``tau_s = (delay_samples + 1)·dt``, the
        whole-sample delay plus the limb's held sample (:attr:`MultiloopPilotParams.
        effective_delay_s`).  Loops the pilot does not close have ``K = 0``; a pedal
        with its one lag-only loop (``T_L = 0``) has the alias ``T_L = T_I (1 -
        e^{-dt/T_I})``, ``τ + dt`` in that form (the hold's own sample).  In the
        continuous family the same names would not reproduce this pilot: the
        zero-order-hold lead-lag's aliasing raises its effective lead (``LL(e^{jω dt}) ≈
        (1 + jω T_L') / (1 + jω T_I')`` with ``T_I' = dt/(1 - e^{-dt/T_I})`` and ``T_L' =
        (T_L/T_I) T_I'``: 1.15 s instead of 0.9 s on δw/φ at 0.052 s).  For the VFR pilot
        these are the parameters of the feedback path only.
        """
        p = self.params
        out: dict[tuple[str, str], dict[str, Any]] = {}
        for i, o in enumerate(PILOT_OUTPUTS):
            for j, a in enumerate(AIRCRAFT_OUTPUTS):
                out[(o, a)] = {
                    "model": "lead-lag", "form": "zoh-matched", "K": p.gain[i][j],
                    "T_L_s": p.lead_s[i][j], "T_I_s": p.lag_s[i], "tau_s": p.effective_delay_s,
                    "zeta_nm": p.neuromuscular_damping,
                    "omega_nm_rad_s": p.neuromuscular_rad_s,
                }
        return out

    def neuromuscular_response(self, omega_rad_s: ArrayLike) -> NDArray[np.complex128]:
        """``NM(e^{jω dt})`` of each output, shape ``(n_freqs, 2)`` (both limbs alike)."""
        omega = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        f = self._f
        z = np.exp(1j * omega * self.params.dt_s)
        res = z[:, None, None] * np.eye(2) - f.nm_phi
        rhs = np.broadcast_to(f.nm_gamma[:, None], (omega.size, 2, 1))
        nm = np.linalg.solve(res, rhs)[:, :, 0] @ f.nm_c
        return np.repeat(nm[:, None], 2, axis=1)

    def remnant_spectrum(self, omega_rad_s: ArrayLike) -> NDArray[np.float64]:
        """Two-sided PSD of the remnant ``U_r = NM·ρ`` at the pilot output, ``(n_freqs, 2)``.

        Units: deg²·s/rad (wheel) and cm²·s/rad (pedal), normalized so that
        ``(1/2π) ∫_{-π/dt}^{π/dt} S(ω) dω`` is the remnant variance at the output.
        """
        omega = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        p, f = self.params, self._f
        z = np.exp(1j * omega * p.dt_s)
        rho = np.abs(1.0 / (z[:, None] - f.rem_a)) ** 2  # rho(n+1) = a rho(n) + b w(n)
        out = np.abs(self.neuromuscular_response(omega)) ** 2 * rho * f.rem_b**2
        return out * p.dt_s


@dataclass
class GustFeedforwardPilot(MultiloopPilot):
    """The VFR pilot: the multiloop pilot plus a feedforward on the felt gusts.

    Out of the window and through the seat the VFR pilot feels the aircraft's motion
    (the env's motion cues: roll and yaw acceleration, lateral specific force).  With an
    internal model of how the aircraft responds to its own state and controls, the part
    of the felt motion he did not expect is the gust's::

        felt_gust(n) = cue(n) - M_x x_obs(n) - M_a π(n-1)

    with ``x_obs = (φ, ψ, β, y, p, r)`` from the observation and ``M_x``, ``M_a`` the env's own
    cue model for the configuration flown.  For configuration I, with no yaw damper,
    ``felt_gust`` is exactly the gust's part of the cues as seen through the observation:
    ``B_g g(n)``, plus, since the vane shows the aerodynamic ``β_a = β - v_g/V0``, the cue
    model's β column times ``(180/π) v_g/V0`` (a function of the gust alone either way);
    with a yaw damper the unobserved washout state leaves a small residual.  The
    feedforward ``K_ff · felt_gust(n)`` enters the neuromuscular input next to the
    feedback.

    Parameters
    ----------
    feedforward_gain
        2x3 gains from the felt gust's ``(roll accel deg/s², yaw accel deg/s², lateral
        specific force m/s²)`` to the neuromuscular input of ``(δw deg, δp cm)``.  The
        default opposes roll and yaw upsets: a right-roll gust is met with left wheel,
        a nose-right yaw gust with left pedal (both negative).
    cue_model
        The internal model: the cues the aircraft flown produces from its state and
        controls (:class:`~pilotid.envs.dynamics.CueModel`); default configuration I's
        aircraft.  :meth:`for_task` takes the task's, and flying another aircraft is
        refused (:meth:`check_task`).

    Notes
    -----
    The felt gust reaches the pilot's output, through the one held sample of the
    neuromuscular filter, at the same sample at which the gust shows in φ, ψ, β: the
    pilot's innovation and the aircraft's innovations share the gust, which is the
    correlation the paper found under VFR (Eq. 7 violated).  :meth:`describing_function`
    remains the feedback path; the model of Fig. 1 does not describe this pilot.
    """

    observation_names: Sequence[str] = IFR_OBSERVATIONS + MOTION_CUES
    feedforward_gain: Matrix23 = ((-1.0, 0.0, 0.0), (0.0, -1.5, 0.0))
    cue_model: CueModel | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        self.feedforward_gain = _m23(self.feedforward_gain, "feedforward_gain")
        missing = [n for n in MOTION_CUES if n not in self.observation_names]
        if missing:
            raise SettingError(
                "the gust-feedforward pilot needs the VFR motion cues "
                f"{', '.join(MOTION_CUES)}; observation lacks {', '.join(missing)}"
            )
        if self.cue_model is None:
            config = approach_configuration(_DEFAULT_INTERNAL_MODEL)
            self.cue_model = CueModel.of(lateral_model(yaw_damper=config.yaw_damper))
        cue = self.cue_model
        observed = [i for i, name in enumerate(cue.state_names) if name in self.observation_names]
        self._cue_state = cue.state_matrix[observed]
        self._cue_action = cue.action_matrix
        self._cue_idx = np.array([self.observation_names.index(n) for n in MOTION_CUES])
        self._state_idx = np.array(
            [self.observation_names.index(cue.state_names[i]) for i in observed]
        )
        self._ff = np.asarray(self.feedforward_gain)
        gear = ControlGearing()
        self._stops = (gear.action_low, gear.action_high)

    @classmethod
    def for_task(cls, task: ApproachTask, **kwargs: Any) -> GustFeedforwardPilot:
        """The pilot for ``task``: its observations, its step and its aircraft as the
        internal model.  ``kwargs`` are further fields (``params`` gets the task's step)."""
        params = kwargs.pop("params", MultiloopPilotParams()).replace(dt_s=task.dt_s)
        return cls(params=params, observation_names=task.observation_names,
                   cue_model=task.dynamics.cue_model, **kwargs)

    def check_task(self, task: ApproachTask) -> None:
        """The feedback pilot's checks, and the internal model against the task's aircraft.

        Raises
        ------
        TaskMismatchError
            If the step, the observations, the cue model or the stops differ.
        """
        super().check_task(task)
        if self.cue_model != task.dynamics.cue_model:
            raise TaskMismatchError(
                f"the gust-feedforward pilot's internal model describes another aircraft "
                f"than configuration {task.configuration.name}'s (yaw damper G_I = "
                f"{task.configuration.yaw_damper.gain:g}); build it with "
                "GustFeedforwardPilot.for_task(task)"
            )
        if not (np.array_equal(self._stops[0], task.action_low)
                and np.array_equal(self._stops[1], task.action_high)):
            raise TaskMismatchError(
                "the gust-feedforward pilot's internal model assumes other wheel and pedal "
                "stops than the task's; build it with GustFeedforwardPilot.for_task(task)"
            )

    def felt_gust(
        self, obs: NDArray[np.float64], previous_action: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The pilot's estimate of the gust part of the motion cues, ``(n_envs, 3)``.

        ``previous_action`` is the pilot's last output; the aircraft received it limited
        by the wheel and pedal stops, and so does the internal model.
        """
        held = np.clip(previous_action, *self._stops)
        expected = obs[:, self._state_idx] @ self._cue_state + held @ self._cue_action
        return obs[:, self._cue_idx] - expected

    def _feedforward(
        self, obs: NDArray[np.float64], state: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        nm = state[:, self._slices["nm"]].reshape(-1, 2, 2)
        return self.felt_gust(obs, nm[:, :, 1]) @ self._ff.T
