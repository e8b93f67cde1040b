"""The per-trial odometry noise model and the speed scale error of the wheel odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robots.odometry import OdometryError, OdometryNoise, OdometryNoiseModel, WheelOdometry


@pytest.mark.parametrize("model", [
    OdometryNoiseModel(),
    OdometryNoiseModel(omega_bias_min=0.01, omega_bias_max=0.02, omega_bias_sign=-1,
                       v_scale_max=0.2, v_std=0.03, omega_std=0.07),
], ids=["default", "changed"])
def test_draws_cover_the_stated_distributions(model: OdometryNoiseModel) -> None:
    """Per the class docstring, against the model's own fields: |omega_bias| uniform in
    [omega_bias_min, omega_bias_max] with the stated sign (either, equally likely, for 0),
    v_scale uniform in ±v_scale_max, the white noise passed on as it is."""
    from scipy.stats import kstest

    rng = np.random.default_rng(0)
    draws = [model.draw(rng) for _ in range(400)]
    bias = np.array([d.omega_bias for d in draws])
    scale = np.array([d.v_scale for d in draws])
    lo, hi = model.omega_bias_min, model.omega_bias_max
    assert np.all((np.abs(bias) >= lo) & (np.abs(bias) <= hi))
    assert kstest(np.abs(bias), "uniform", args=(lo, hi - lo)).pvalue > 1e-3
    if model.omega_bias_sign == 0:
        assert 0.4 < np.mean(bias > 0) < 0.6
    else:
        assert np.all(np.sign(bias) == model.omega_bias_sign)
    m = model.v_scale_max
    assert np.all(np.abs(scale) <= m)
    assert kstest(scale, "uniform", args=(-m, 2 * m)).pvalue > 1e-3
    assert all(d.v_std == model.v_std and d.omega_std == model.omega_std for d in draws)


def test_the_same_generator_state_gives_the_same_draw() -> None:
    a = OdometryNoiseModel().draw(np.random.default_rng([7, 1]), seed=7)
    b = OdometryNoiseModel().draw(np.random.default_rng([7, 1]), seed=7)
    assert a == b


def test_none_is_perfect_odometry() -> None:
    noise = OdometryNoiseModel.none().draw(np.random.default_rng(3))
    assert not noise.enabled


def test_speed_scale_error_over_reports_the_distance() -> None:
    # 1 m/s straight for 2 s from wheel increments: r = 0.05 m, 20 rad/s on both wheels.
    odo = WheelOdometry(0.05, 0.3, noise=OdometryNoise(v_scale=0.04))
    for _ in range(480):
        reading = odo.update(20.0 / 240, 20.0 / 240, 1.0 / 240)
    assert reading.x == pytest.approx(2.0 * 1.04, rel=1e-9)
    assert reading.v == pytest.approx(1.04, rel=1e-9)


@pytest.mark.parametrize("text, field", [
    ("omega_bias_min=0.05,omega_bias_max=0.01", "must not exceed"),
    ("bias=0.1", "KEY one of"),
    ("v_std=fast", "not a number"),
    ("omega_bias_sign=2", "omega_bias_sign must be -1, 0 or 1"),
    ("v_scale_max=1.5", "v_scale_max must be < 1"),
])
def test_bad_specs_raise_the_projects_error_naming_the_field(text: str, field: str) -> None:
    with pytest.raises(OdometryError, match=field):
        OdometryNoiseModel.parse(text)


def test_parse_fixed_bias() -> None:
    model = OdometryNoiseModel.parse("omega_bias_min=0.03,omega_bias_max=0.03,omega_bias_sign=-1")
    noise = model.draw(np.random.default_rng(1))
    assert noise.omega_bias == pytest.approx(-0.03)
    assert OdometryNoiseModel.parse("none") == OdometryNoiseModel.none()
    assert OdometryNoiseModel.parse("default") == OdometryNoiseModel()


def test_scale_below_minus_one_is_rejected() -> None:
    with pytest.raises(OdometryError, match="v_scale must be > -1"):
        OdometryNoise(v_scale=-1.0)
    assert math.isfinite(OdometryNoise(v_scale=-0.5).v_scale)


def test_a_yaw_rate_bias_alone_turns_the_odometry() -> None:
    """A gyro-free rover with only a yaw-rate bias of 0.1 rad/s, driven straight at 1 m/s for
    2 s (r = 0.05 m, 20 rad/s on both wheels): its odometry turns by 0.2 rad along an arc of
    radius 10 m (closed form: x = 10 sin 0.2, y = 10 (1 - cos 0.2)), speed unchanged."""
    noise = OdometryNoise(omega_bias=0.1)
    assert noise.enabled
    odo = WheelOdometry(0.05, 0.3, noise=noise)
    for _ in range(480):
        reading = odo.update(20.0 / 240, 20.0 / 240, 1.0 / 240)
    assert reading.omega == pytest.approx(0.1, abs=1e-12)
    assert reading.v == pytest.approx(1.0, abs=1e-12)
    assert reading.theta == pytest.approx(0.2, abs=1e-9)
    assert (reading.x, reading.y) == pytest.approx((10 * math.sin(0.2), 10 * (1 - math.cos(0.2))),
                                                   abs=1e-9)
    # a model of a bias only is noise too, and draws it
    model = OdometryNoiseModel.parse("omega_bias_min=0.1,omega_bias_max=0.1,omega_bias_sign=-1,"
                                     "v_scale_max=0,v_std=0,omega_std=0")
    assert model.enabled
    drawn = model.draw(np.random.default_rng(0))
    assert drawn.enabled and drawn.omega_bias == pytest.approx(-0.1, abs=1e-15)
