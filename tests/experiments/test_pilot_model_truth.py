"""Pilot-model fits against the simulated pilots' exact parameters.

The scripted approach pilot and the tracking task's precision-model pilot carry their
parameters in every record's truth; the model families contain them exactly (the
approach pilot in the zoh-matched form with its lag shared per limb, the precision pilot
in the triangle form), so noise-free records are recovered to 1e-6, and the loop
properties agree with the closed-loop analysis of :mod:`pilotid.agents.closed_loop`.
"""

from __future__ import annotations

import numpy as np
import pytest

from pilotid.agents import MultiloopPilot
from pilotid.agents.closed_loop import loop_crossovers
from pilotid.agents.precision import PrecisionPilot
from pilotid.envs import ApproachTask
from pilotid.envs.tracking_task import TrackingOptions, TrackingTask
from pilotid.experiments import simulate
from pilotid.experiments.tracking import simulate_tracking
from pilotid.identification import pilot_models as pm
from pilotid.identification.fourier import fourier_frf
from pilotid.identification.pilot_api import fit_pilot_model
from pilotid.identification.pilot_estimates import FrequencyEstimate

WHEEL = "delta_w/phi,delta_w/psi,delta_w/beta"
CLOSED = WHEEL + ",delta_p/beta"          # every loop the pilot closes
SHARED = (*pm.LIMB_PARAMETERS, "T_I_s")


@pytest.fixture(scope="module")
def approach() -> tuple[MultiloopPilot, list]:
    task = ApproachTask("II")
    pilot = MultiloopPilot.for_task(task, seed=0)
    return pilot, simulate(pilot, task, seed=0, n_samples=1200, deterministic=True)


def test_approach_records_carry_the_pilots_parameters(approach) -> None:
    pilot, records = approach
    truth = records[0].truth
    assert set(truth.parameters) == {f"{o}/{a}" for o in ("delta_w", "delta_p")
                                     for a in ("phi", "psi", "beta")}
    p = pilot.params
    assert truth.parameters["delta_w/phi"]["K"] == p.gain[0][0]
    assert truth.parameters["delta_p/beta"]["T_I_s"] == p.lag_s[1]
    assert truth.parameters["delta_w/psi"]["tau_s"] == pytest.approx((p.delay_samples + 1)
                                                                    * p.dt_s)
    # the zoh-matched form of the stated parameters is the pilot's describing function
    w = truth.omega_rad_s[truth.omega_rad_s < 0.99 * np.pi / p.dt_s]
    for i, o in enumerate(("delta_w", "delta_p")):
        for j, a in enumerate(("phi", "psi", "beta")):
            q = truth.parameters[f"{o}/{a}"]
            assert q["model"] == "lead-lag" and q["form"] == "zoh-matched"
            got = pm.sampled_frf("lead-lag", q, w, p.dt_s, "zoh-matched")
            np.testing.assert_allclose(got, pilot.describing_function(w)[:, i, j],
                                       rtol=1e-10, atol=1e-12)


@pytest.fixture(scope="module")
def wheel_fit(approach):
    _, records = approach
    return fit_pilot_model(records, "lead-lag", route="time", form="zoh-matched",
                           loops=CLOSED, shared=SHARED, noise_order=0, transient_s=8.0,
                           n_starts=20)


def test_noise_free_approach_records_give_the_true_parameters(approach, wheel_fit) -> None:
    pilot, records = approach
    truth = records[0].truth.parameters
    for key in WHEEL.split(","):
        for name in pm.PARAMETER_NAMES["lead-lag"]:      # (T_L = 0 sits at its bound)
            assert wheel_fit.parameters[key][name] == pytest.approx(
                truth[key][name], rel=1e-6, abs=1e-6), (key, name)
    # The pedal's one loop is a pure lag (T_L = 0), which the zoh-matched family also
    # writes as T_L = T_I (1 - e^{-dt/T_I}) with one sample less delay (the zero-order
    # hold's own sample): the response is recovered exactly, the parametrization is either.
    w = np.geomspace(0.1, 20, 40)
    got = wheel_fit.frf(w)[:, 1, 2]
    np.testing.assert_allclose(got, pilot.describing_function(w)[:, 1, 2], rtol=1e-5)
    p = wheel_fit.parameters["delta_p/beta"]
    t = truth["delta_p/beta"]
    alias = t["T_I_s"] * (1 - np.exp(-pilot.params.dt_s / t["T_I_s"]))
    assert (p["T_L_s"] == pytest.approx(0, abs=1e-6)
            or (p["T_L_s"] == pytest.approx(alias, rel=1e-4)
                and p["tau_s"] == pytest.approx(t["tau_s"] + pilot.params.dt_s, rel=1e-5)))


def test_loop_properties_agree_with_the_closed_loop_analysis(approach, wheel_fit) -> None:
    """Every loop the pilot closes is fitted, so each return ratio has the others closed as
    in the pilot (loops not fitted would be open)."""
    pilot, _ = approach
    exact = loop_crossovers(pilot, "II")
    for key, loop in (("delta_w/phi", "phi"), ("delta_w/psi", "psi")):
        props = wheel_fit.loop_properties[key]
        assert props.source == "truth"
        np.testing.assert_allclose(props.crossovers_rad_s, exact[loop].crossovers_rad_s,
                                   rtol=0.02)
        np.testing.assert_allclose(props.phase_margins_deg, exact[loop].phase_margins_deg,
                                   atol=1.5)


@pytest.fixture(scope="module")
def clean_tracking():
    task = TrackingTask(TrackingOptions(lead_in_s=45.0))
    pilot = PrecisionPilot.for_task(task, "lead", remnant_share=None)
    return pilot, simulate_tracking(pilot, task, seed=0, deterministic=True)


def test_noise_free_tracking_record_gives_the_true_parameters_by_both_routes(
        clean_tracking) -> None:
    pilot, records = clean_tracking
    truth = pilot.parameters()
    fc = fourier_frf(records)
    sigma = np.full(fc.frf.shape, 0.1)
    est = FrequencyEstimate("fourier", fc.omega_rad_s, fc.pilot, fc.aircraft, fc.frf, sigma,
                            sigma.copy(), fc.dt)
    by_freq = fit_pilot_model(records, "lead", route="frequency", estimate=est, n_starts=20)
    by_time = fit_pilot_model(records, "lead", route="time", noise_order=0, transient_s=5.0,
                              n_starts=20)
    for fit in (by_freq, by_time):
        for name in pm.PARAMETER_NAMES["lead"]:
            assert fit.parameters["u/e"][name] == pytest.approx(truth[name], rel=1e-6), \
                (fit.route, name)
    assert by_time.loop_properties["u/e"].source == "truth"


@pytest.mark.slow
def test_tracking_lead_pilot_within_the_issue_targets() -> None:
    """Issue 13: a lead pilot on K/s, 8192 samples at 100 Hz, 50 % remnant: K within 10 %,
    τ within 0.02 s, ω_nm within 10 %, medians over 5 seeds (12 starts each: every start
    reaches the same minimum on these records; the benchmark runs 20 seeds with 24)."""
    task = TrackingTask(TrackingOptions())
    errs = []
    for seed in range(5):
        pilot = PrecisionPilot.for_task(task, "lead", seed=seed)
        (record,) = simulate_tracking(pilot, task, seed=seed)
        fit = fit_pilot_model(record, "lead", route="time", seed=seed, gc="none", n_starts=12)
        got, truth = fit.parameters["u/e"], pilot.parameters()
        errs.append([abs(got["K"] / truth["K"] - 1), abs(got["tau_s"] - truth["tau_s"]),
                     abs(got["omega_nm_rad_s"] / truth["omega_nm_rad_s"] - 1)])
    median = np.median(errs, axis=0)
    assert median[0] < 0.10 and median[1] < 0.02 and median[2] < 0.10, median


def test_approach_records_follow_the_pilots_exact_arx_rows() -> None:
    """The records' pilot rows are the pilot's finite ARX (``MultiloopPilot.arx_rows``):
    least squares on their nonzero lags alone (``PilotARXRows.least_squares``) recovers
    every coefficient within 4.5 of its standard errors and the innovation's standard
    deviation within 3 %."""
    task = ApproachTask("II")
    pilot = MultiloopPilot.for_task(task, seed=1)
    records = simulate(pilot, task, seed=1, n_samples=6000)
    rows = pilot.arx_rows()
    est = rows.least_squares(records)
    own, inputs = rows.support()
    assert not est.own[~own].any() and not est.inputs[~inputs].any()
    for i in range(2):
        parts = []
        for r in records:
            p, a = r.select(list(r.pilot)).data, r.select(list(r.aircraft)).data
            parts.append(rows.design(i, p - p.mean(axis=0), a - a.mean(axis=0)))
        x = np.concatenate([q[0] for q in parts])
        y = np.concatenate([q[1] for q in parts])
        resid = y - x @ np.linalg.lstsq(x, y, rcond=None)[0]
        se = np.sqrt(np.diag(np.linalg.inv(x.T @ x)) * (resid @ resid) / (y.size - x.shape[1]))
        fitted = np.concatenate([est.own[i][own[i]], est.inputs[i][inputs[i]]])
        truth = np.concatenate([rows.own[i][own[i]], rows.inputs[i][inputs[i]]])
        assert np.all(np.abs(fitted - truth) < 4.5 * se), (fitted - truth) / se
        assert abs(est.innovation_std[i] / rows.innovation_std[i] - 1.0) < 0.03
