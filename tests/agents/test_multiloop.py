"""The scripted multiloop pilot: its simulated response against its exact describing function."""

from __future__ import annotations

import numpy as np
import pytest

from pilotid.agents.multiloop import (
    IFR_OBSERVATIONS,
    GustFeedforwardPilot,
    MultiloopPilot,
    MultiloopPilotParams,
)

DT = 0.052


def _drive(pilot: MultiloopPilot, theta: np.ndarray) -> np.ndarray:
    """Run the pilot (deterministic) on aircraft outputs theta (n, 3) deg; actions (n, 2)."""
    obs = np.zeros((theta.shape[0], len(pilot.observation_names)))
    obs[:, :3] = theta
    state = None
    out = np.empty((theta.shape[0], 2))
    for n in range(theta.shape[0]):
        a, state = pilot.predict(obs[n], state=state, deterministic=True)
        out[n] = a
    return out


@pytest.mark.parametrize("omega", [0.3, 1.0, 2.5, 7.0])
@pytest.mark.parametrize("j", [0, 1, 2])
def test_sinusoid_response_matches_describing_function(omega: float, j: int) -> None:
    pilot = MultiloopPilot()
    n = np.arange(4000)
    theta = np.zeros((n.size, 3))
    theta[:, j] = np.sin(omega * n * DT)
    act = _drive(pilot, theta)
    # Steady state (transients of the 1.5 s lag have decayed by e^-60 after 90 s).
    tail = slice(2000, None)
    basis = np.column_stack([np.sin(omega * n * DT), np.cos(omega * n * DT)])[tail]
    coef, *_ = np.linalg.lstsq(basis, act[tail], rcond=None)
    measured = coef[0] + 1j * coef[1]  # response = Re{Y e^{j w n dt}} / sin input
    want = pilot.describing_function([omega])[0, :, j]
    # Actions are float32: relative precision ~1e-7 of the largest action.
    scale = np.abs(act[tail]).max() + 1e-12
    np.testing.assert_allclose(measured, want, atol=2e-6 * max(scale, 1e-3))


def test_effective_delay_gives_zero_direct_response() -> None:
    p = MultiloopPilotParams(delay_samples=5)
    pilot = MultiloopPilot(p)
    theta = np.zeros((20, 3))
    theta[0] = [1.0, 1.0, 1.0]
    act = _drive(pilot, theta)
    # d pure samples plus the held neuromuscular sample: nothing before n = d + 1.
    np.testing.assert_array_equal(act[: p.delay_samples + 1], 0.0)
    # The wheel's phi loop has a lead (direct feedthrough), so it answers at d + 1; the
    # pedal's pure lag (ZOH equivalent (1-a)/(z-a)) adds one more sample.
    assert act[p.delay_samples + 1, 0] != 0.0 and act[p.delay_samples + 1, 1] == 0.0
    assert act[p.delay_samples + 2, 1] != 0.0


def test_static_gain_is_the_loop_gain() -> None:
    pilot = MultiloopPilot()
    y0 = pilot.describing_function([0.0])[0]
    np.testing.assert_allclose(y0.real, np.asarray(pilot.params.gain), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(y0.imag, 0.0, atol=1e-12)


def test_batched_prediction_equals_row_by_row() -> None:
    rng = np.random.default_rng(3)
    obs = rng.normal(size=(50, 4, len(IFR_OBSERVATIONS)))
    batch = MultiloopPilot(seed=11)
    s = None
    a_batch = []
    for n in range(50):
        a, s = batch.predict(obs[n], state=s, deterministic=True)
        a_batch.append(a)
    for k in range(4):
        single = MultiloopPilot(seed=11)
        s1 = None
        for n in range(50):
            a1, s1 = single.predict(obs[n, k], state=s1, deterministic=True)
            np.testing.assert_array_equal(a1, a_batch[n][k])


def test_episode_start_resets_rows() -> None:
    pilot = MultiloopPilot(seed=0)
    obs = np.ones((2, len(IFR_OBSERVATIONS)))
    _, s = pilot.predict(obs, deterministic=True)
    for _ in range(10):
        _, s = pilot.predict(obs, state=s, deterministic=True)
    _, s2 = pilot.predict(obs, state=s, episode_start=np.array([True, False]), deterministic=True)
    fresh = MultiloopPilot(seed=0)
    _, f = fresh.predict(obs[:1], deterministic=True)
    np.testing.assert_array_equal(s2[0], f[0])
    assert not np.array_equal(s2[1], f[0])


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_remnant_variance_matches_its_spectrum(seed: int) -> None:
    pilot = MultiloopPilot(seed=seed)
    n_env, n_steps = 64, 3000
    obs = np.zeros((n_env, len(IFR_OBSERVATIONS)))
    s = None
    acts = np.empty((n_steps, n_env, 2))
    for n in range(n_steps):
        a, s = pilot.predict(obs, state=s)
        acts[n] = a
    x = acts[500:].reshape(-1, 2)
    var = x.var(axis=0)
    omega = np.linspace(-np.pi / DT, np.pi / DT, 20001)
    want = np.trapezoid(pilot.remnant_spectrum(omega), omega, axis=0) / (2 * np.pi)
    # 64 independent runs of 2500 samples with a correlation time of ~0.5 s (10 samples):
    # about 16000 effective samples, so the variance has a relative std of ~1.1 %.
    np.testing.assert_allclose(var, want, rtol=0.05)


def test_feedforward_pilot_requires_motion_cues() -> None:
    with pytest.raises(ValueError, match="needs the VFR motion cues"):
        GustFeedforwardPilot(observation_names=IFR_OBSERVATIONS)


def test_felt_gust_is_the_gust_term_of_the_cues_without_yaw_damper() -> None:
    # Configuration I has no yaw damper, so the internal model is exact: the felt gust is
    # the gust's own contribution B_g g(n) to the cues, for any pilot activity, plus the
    # cue model's response to the gust part of the vane's sideslip (β_a = β - v_g/V0).
    from pilotid.envs.vector import LandingApproachVectorEnv

    env = LandingApproachVectorEnv(3, "I")
    pilot = GustFeedforwardPilot.for_task(env.task, seed=0)
    cue = env.task.dynamics.cue_model
    v0 = env.task.dynamics.model.aircraft.airspeed_m_s
    beta_row = cue.state_matrix[list(cue.state_names).index("beta_deg")]
    gust_rows = cue.gust_matrix.copy()
    gust_rows[0] += np.degrees(1.0 / v0) * beta_row  # per m/s of v_g
    obs, info = env.reset(seed=[1, 2, 3])
    state = None
    for _ in range(200):
        nm = (state if state is not None else pilot.initial_state(3))[:, pilot._slices["nm"]]
        previous = nm.reshape(-1, 2, 2)[:, :, 1]
        felt = pilot.felt_gust(obs.astype(float), previous)
        g = np.column_stack([info["v_gust_m_s"], info["p_gust_rad_s"], info["r_gust_rad_s"]])
        # Observations are float32: agreement to their precision (cues of a few deg/s^2).
        np.testing.assert_allclose(felt, g @ gust_rows, atol=2e-4)
        action, state = pilot.predict(obs, state=state)
        obs, _, _, _, info = env.step(action)


def test_feedforward_enters_after_one_held_sample() -> None:
    pilot = GustFeedforwardPilot()
    names = pilot.observation_names
    obs = np.zeros(len(names))
    obs[names.index("roll_accel_deg_s2")] = 10.0  # a felt right-roll gust, deg/s^2
    s = None
    outs = []
    for _ in range(3):
        a, s = pilot.predict(obs, state=s, deterministic=True)
        outs.append(a)
    # Through the neuromuscular filter: nothing now, opposing wheel one sample later.
    assert outs[0][0] == 0.0 and outs[1][0] < 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"gain": np.zeros((3, 2))}, r"gain must be a 2x3 matrix"),
        ({"lag_s": (0.0, 1.0)}, r"lag_s must be two time constants > 0"),
        ({"delay_samples": 2.5}, r"delay_samples must be a whole number"),
        ({"dt_s": -1.0}, r"dt_s must be a positive"),
        ({"remnant_std": (1.0, -1.0)}, r"remnant_std must be two finite values"),
    ],
)
def test_bad_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        MultiloopPilotParams(**kwargs)


def test_bad_observations() -> None:
    pilot = MultiloopPilot()
    with pytest.raises(ValueError, match=r"expected observations of shape \(6,\)"):
        pilot.predict(np.zeros(5))
    with pytest.raises(ValueError, match="NaN or inf"):
        pilot.predict(np.full(6, np.nan))
    with pytest.raises(ValueError, match="observation names lack psi_deg"):
        MultiloopPilot(observation_names=("phi_deg", "beta_deg"))


@pytest.mark.parametrize("delay", [0, 1, 4])
def test_state_space_reproduces_predict_and_describing_function(delay: int) -> None:
    pilot = MultiloopPilot(MultiloopPilotParams(delay_samples=delay), seed=2)
    f, g, e, h = pilot.state_space()
    rng = np.random.default_rng(0)
    theta = rng.normal(size=(60, 3))
    obs = np.zeros((60, len(IFR_OBSERVATIONS)))
    obs[:, :3] = theta
    xi = np.zeros(pilot.state_size)
    s = np.zeros((1, pilot.state_size))
    for n in range(60):
        a, s = pilot.predict(obs[n], state=s, deterministic=True)
        np.testing.assert_allclose(a, h @ xi, rtol=1e-6, atol=1e-5)  # float32 actions
        xi = f @ xi + g @ theta[n]
        np.testing.assert_allclose(s[0], xi, rtol=1e-12, atol=1e-12)
    omega = np.logspace(-1, 1.5, 30)
    z = np.exp(1j * omega * DT)
    ss_frf = np.stack([h @ np.linalg.solve(zk * np.eye(f.shape[0]) - f, g) for zk in z])
    np.testing.assert_allclose(ss_frf, pilot.describing_function(omega), rtol=1e-9, atol=1e-12)
    # The remnant input drives only the remnant filters.
    assert np.count_nonzero(e) == 2


def _arx_residual(rows, act: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """ε(n) = π(n) - Σ own π(n-k) - Σ inputs θ(n-k) for n past the rows' longest lag."""
    lag = max(rows.own.shape[1], rows.inputs.shape[2])
    n = act.shape[0]
    eps = act[lag:].astype(float).copy()
    for k in range(1, rows.own.shape[1] + 1):
        eps -= act[lag - k:n - k] * rows.own[:, k - 1]
    for k in range(1, rows.inputs.shape[2] + 1):
        eps -= theta[lag - k:n - k] @ rows.inputs[:, :, k - 1].T
    return eps


@pytest.mark.parametrize("delay", [0, 1, 4])
def test_arx_rows_give_the_describing_function(delay: int) -> None:
    pilot = MultiloopPilot(MultiloopPilotParams(delay_samples=delay))
    rows = pilot.arx_rows()
    omega = np.logspace(-1.5, 1.7, 50)
    np.testing.assert_allclose(rows.describing_function(omega),
                               pilot.describing_function(omega), rtol=1e-10, atol=1e-12)
    own, inputs = rows.support()
    assert own.all() and not inputs[:, :, :delay].any()
    # the wheel's leads answer at d + 1, the lag-only loops (beta, the pedal) at d + 2
    assert inputs[0, :2, delay].all() and not inputs[0, 2, delay] and inputs[0, 2, delay + 1]


def test_arx_rows_reproduce_the_pilot_and_its_innovation() -> None:
    """Driven by random aircraft outputs, the pilot's actions follow the rows exactly
    (deterministic) and leave a white innovation of the stated variance (with remnant)."""
    rng = np.random.default_rng(4)
    theta = rng.normal(size=(20000, 3))
    pilot = MultiloopPilot(seed=3)
    rows = pilot.arx_rows()
    eps = _arx_residual(rows, _drive(pilot, theta[:400]), theta[:400])
    scale = np.abs(_drive(pilot, theta[:400])).max(axis=0)
    assert np.all(np.abs(eps).max(axis=0) < 1e-5 * scale)        # float32 actions

    obs = np.zeros((theta.shape[0], len(pilot.observation_names)))
    obs[:, :3] = theta
    act = np.empty((theta.shape[0], 2))
    state = None
    for n in range(theta.shape[0]):
        act[n], state = pilot.predict(obs[n], state=state, deterministic=False)
    eps = _arx_residual(rows, act, theta)
    n = eps.shape[0]
    # sample std within 4 standard errors (1/sqrt(2n) relative) of the stated one
    np.testing.assert_allclose(eps.std(axis=0), rows.innovation_std, rtol=4 / np.sqrt(2 * n))
    # white, and uncorrelated with the rows' regressors (|r| within 4/sqrt(n))
    for i in range(2):
        e = eps[:, i] / eps[:, i].std()
        assert abs(np.mean(e[1:] * e[:-1])) < 4 / np.sqrt(n)
        for j in range(3):
            x = theta[6 - 1:-1, j]                # θ_j(n-1) aligned with eps (lag 6)
            assert abs(np.corrcoef(e, x[:n])[0, 1]) < 4 / np.sqrt(n)


def test_arx_rows_least_squares_refuses_records_it_cannot_fit() -> None:
    from pilotid.core.errors import SettingError
    from pilotid.identification import Record

    rows = MultiloopPilot().arx_rows()
    data = np.random.default_rng(0).normal(size=(100, 4))
    wheel_only = Record(data=data, channels=("delta_w", "phi", "psi", "beta"), dt=DT,
                        pilot=("delta_w",), aircraft=("phi", "psi", "beta"))
    with pytest.raises(SettingError, match="pilot channels"):
        rows.least_squares([wheel_only])
    with pytest.raises(SettingError, match="at least one record"):
        rows.least_squares([])
    short = Record(data=np.random.default_rng(1).normal(size=(10, 5)),
                   channels=("delta_w", "delta_p", "phi", "psi", "beta"), dt=DT,
                   pilot=("delta_w", "delta_p"), aircraft=("phi", "psi", "beta"))
    with pytest.raises(SettingError, match="samples"):
        rows.least_squares([short])
    other_step = Record(data=np.random.default_rng(2).normal(size=(100, 5)),
                        channels=("delta_w", "delta_p", "phi", "psi", "beta"), dt=0.1,
                        pilot=("delta_w", "delta_p"), aircraft=("phi", "psi", "beta"))
    with pytest.raises(SettingError, match=r"sampled at 0\.1 s"):
        rows.least_squares([other_step])
