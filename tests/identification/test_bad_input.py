"""Every way a record or a setting can be unusable gives a clear error (or warning)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pilotid.identification import (
    ARIdentifier,
    ARProcess,
    ChannelNotFoundError,
    ConstantChannelError,
    IdentificationWarning,
    InsufficientDataError,
    NonFiniteDataError,
    Record,
    SettingError,
    SingularCovarianceError,
    identify,
)
from pilotid.identification.examples import lateral_closed_loop

METHODS = ["least-squares", "yule-walker"]


def _replace(record: Record, column: str, values: np.ndarray) -> Record:
    data = np.array(record.data)
    data[:, record.index(column)] = values
    return dataclasses.replace(record, data=data, source="rec.csv")


@pytest.mark.parametrize(("bad", "word"), [(np.nan, "NaN"), (np.inf, "an infinite value")])
def test_non_finite_samples(lateral_record, bad, word):
    x = np.array(lateral_record.channel("phi"))
    x[[17, 30]] = bad
    with pytest.raises(
        NonFiniteDataError,
        match=rf"channel 'phi' of rec.csv has {word} at row 17 \(2 non-finite samples in all\); "
        "remove or interpolate",
    ):
        identify(_replace(lateral_record, "phi", x))


def test_too_few_samples_for_the_order(lateral_record):
    short = dataclasses.replace(lateral_record, data=lateral_record.data[:60], source="rec.csv")
    with pytest.raises(
        InsufficientDataError,
        match=r"AR order 20 with 5 channels needs more than 105 samples for least-squares, got "
        r"40 of the 60 in 1 record\(s\) \(a regression uses each record's samples after its "
        r"first 20\); lower max_order",
    ):
        identify(short)
    with pytest.raises(
        InsufficientDataError, match="needs more than 105 samples for yule-walker, got 60"
    ):
        identify(short, method="yule-walker")
    tiny = dataclasses.replace(lateral_record, data=lateral_record.data[:8], source="rec.csv")
    with pytest.raises(
        InsufficientDataError, match=r"rec.csv has 8 samples, too few for AR order 10"
    ):
        identify(tiny, max_order=10)
    assert identify(short, max_order=5).order <= 5


def test_constant_channel(lateral_record):
    with pytest.raises(
        ConstantChannelError, match=r"channel 'psi' is constant \(every sample is 2\.5\) in rec.csv"
    ):
        identify(_replace(lateral_record, "psi", np.full(lateral_record.n_samples, 2.5)))


def test_linearly_dependent_channels(lateral_record):
    with pytest.raises(
        SingularCovarianceError, match=r"channels 'phi', 'beta' are linearly dependent"
    ):
        identify(_replace(lateral_record, "beta", 2.0 * lateral_record.channel("phi")))


def _without_noise(channel: str) -> ARProcess:
    base = lateral_closed_loop()
    sigma = np.array(base.noise_covariance)
    i = base.channels.index(channel)
    sigma[i, i] = 0.0
    return dataclasses.replace(base, noise_covariance=sigma)


@pytest.mark.parametrize("method", METHODS)
def test_pilot_channel_without_remnant(method):
    record = _without_noise("delta_p").simulate(1200, seed=2)
    with pytest.raises(
        SingularCovarianceError,
        match=r"innovation covariance is singular at order \d+: channel 'delta_p' is an exact "
        r"linear function of the past .* a pilot channel with no remnant cannot be identified; "
        "add remnant or drop the channel",
    ):
        identify(record, method=method)


def test_aircraft_channel_without_disturbance_gets_the_pilot_rows_fit():
    # Refused once; now the pilot rows are fitted, with one warning line
    # (tests/identification/test_pilot_rows.py checks the estimate against the truth).
    record = _without_noise("psi").simulate(1200, seed=2)
    with pytest.warns(IdentificationWarning, match=r"aircraft channel 'psi' .* has no "
                      r"innovation of its own .* structure check needs a stochastic "
                      "disturbance and is not computed"):
        res = identify(record, max_order=8)
    assert res.pilot_rows_only and res.structure_check().applicable is None


def test_roles_are_required(lateral_record):
    with pytest.raises(
        SettingError, match=r"no pilot channels for .*: pass pilot=\[...\] \(--pilot"
    ):
        identify(lateral_record.with_roles(pilot=[]))
    with pytest.raises(SettingError, match="no aircraft channels"):
        identify(lateral_record.with_roles(aircraft=[]))
    with pytest.raises(ChannelNotFoundError, match="channel 'r' not found"):
        identify(lateral_record, aircraft=["phi", "r"])


@pytest.mark.parametrize(
    ("settings", "match"),
    [
        ({"method": "burg"},
         r"method must be one of 'least-squares', 'yule-walker', 'regularized'; got 'burg'"),
        ({"criterion": "bic"}, r"criterion must be one of 'aic', 'mfpe'; got 'bic'"),
        ({"max_order": -1}, r"max_order must be an integer >= 0; got -1"),
        ({"max_order": 2.5}, "max_order must be an integer"),
        ({"max_order": True}, "max_order must be an integer"),
        ({"order": 5, "max_order": 3}, r"order=5 must not exceed max_order=3"),
        ({"bands": 1.5}, r"bands must be a confidence level between 0 and 1"),
        ({"n_bootstrap": 5}, r"n_bootstrap must be an integer >= 10; got 5"),
        ({"seed": -1}, r"seed must be an integer >= 0"),
        ({"structure_threshold": 0}, r"structure_threshold must be a number in \(0, 1\]"),
        ({"omega_rad_s": "log:0.1:100:10"}, "above the Nyquist frequency"),
        ({"omega_rad_s": "log:0:10:10"}, "a log grid needs START > 0"),
    ],
)
def test_invalid_settings(lateral_record, settings, match):
    with pytest.raises(SettingError, match=match):
        identify(lateral_record, **settings)


def test_settings_are_validated_in_fit_not_in_the_constructor(lateral_record):
    est = ARIdentifier(method="nonsense")
    assert est.get_params()["method"] == "nonsense"
    with pytest.raises(SettingError, match="method must be one of"):
        est.fit(lateral_record)
    assert est.set_params(method="yw").fit(lateral_record).method == "yule-walker"
    with pytest.raises(SettingError, match="unknown setting 'methd'"):
        est.set_params(methd="ls")


def test_arrays_need_names_and_dt(lateral_record):
    x = np.array(lateral_record.data)
    with pytest.raises(SettingError, match=r"needs channels=\[...\] naming them"):
        identify(x, dt=0.052)
    with pytest.raises(SettingError, match=r"needs dt="):
        identify(x, pilot=["delta_w", "delta_p"], aircraft=["phi", "psi", "beta"])
    res = identify(x, dt=0.052, pilot=["delta_w", "delta_p"], aircraft=["phi", "psi", "beta"])
    assert res.channels == ("delta_w", "delta_p", "phi", "psi", "beta")


def test_pooled_records_must_agree(lateral_record):
    other = dataclasses.replace(lateral_record, dt=0.05, source="b.csv")
    with pytest.raises(SettingError, match="must share one sampling interval"):
        identify([lateral_record, other])
    swapped = lateral_record.with_roles(pilot=["delta_w"], aircraft=["phi", "psi", "beta"])
    with pytest.raises(SettingError, match="must have the same roles"):
        identify([lateral_record, swapped])


def test_order_at_the_search_limit_warns(lateral_record):
    with pytest.warns(IdentificationWarning, match="at the search limit max_order=2"):
        res = identify(lateral_record, max_order=2)
    assert res.warnings and "raise max_order" in res.warnings[0]
