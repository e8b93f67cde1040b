"""TrialConfig limits at their boundaries, and the rover-fit rule's edge (trials.sim.fit).

The documented limits are inclusive: motion blur over at most the frame period, a principal
point error of at most a quarter of the image, a passing distance of at least the rover's
width. Each is checked exactly at the limit and just past it.
"""

from __future__ import annotations

import pytest

from trials.sim.config import TrialConfig
from trials.sim.fit import RoverFit
from trials.sim.vehicle import TrialConfigError, VehicleConfig


def test_blur_over_exactly_the_frame_period_is_accepted() -> None:
    assert TrialConfig(camera_hz=20.0, blur_exposure_s=0.05).blur_exposure_s == 0.05  # 1/20 s
    with pytest.raises(TrialConfigError, match="blur_exposure_s"):
        TrialConfig(camera_hz=20.0, blur_exposure_s=0.0501)


@pytest.mark.parametrize(("field", "limit"), [("principal_x_error_px", 80.0),    # 320 / 4
                                              ("principal_y_error_px", 60.0)])   # 240 / 4
def test_a_principal_point_error_of_a_quarter_of_the_image_is_accepted(field, limit) -> None:
    for v in (limit, -limit):
        assert getattr(TrialConfig(width=320, height=240, **{field: v}), field) == v
    for v in (limit + 0.5, -limit - 0.5):
        with pytest.raises(TrialConfigError, match="quarter of the image"):
            TrialConfig(width=320, height=240, **{field: v})


def test_a_rover_fits_a_gap_exactly_its_width() -> None:
    assert RoverFit(width=0.4, shortest=0.4, where="gap", scale=1.0).fits
    assert not RoverFit(width=0.4, shortest=0.39, where="gap", scale=1.0).fits
    # the gap scales with the world: 0.2 m at scale 0.5 is 0.4 m at scale 1
    assert RoverFit(width=0.4, shortest=0.2, where="gap", scale=0.5).min_scale \
        == pytest.approx(1.0)
    assert RoverFit(width=0.4, shortest=0.0, where="gap", scale=1.0).min_scale == float("inf")


def test_a_vehicle_cannot_follow_itself() -> None:
    """``follows`` must name *another* vehicle: one naming itself is refused like an unknown
    name, also when it is not the subject."""
    with pytest.raises(TrialConfigError, match="follows 'a', which is not another vehicle"):
        TrialConfig(vehicles=(VehicleConfig("a", "truth", follows="a"),))
    with pytest.raises(TrialConfigError, match="follows 'b', which is not another vehicle"):
        TrialConfig(vehicles=(VehicleConfig("a", "truth"),
                              VehicleConfig("b", "truth", follows="b")))
    assert TrialConfig(vehicles=(VehicleConfig("a", "truth", follows="b"),
                                 VehicleConfig("b", "truth"))).vehicles[0].follows == "b"


def test_the_camera_may_run_at_the_physics_rate_but_not_above_it() -> None:
    assert TrialConfig(physics_hz=120.0, camera_hz=120.0).camera_hz == 120.0
    with pytest.raises(TrialConfigError, match="must not exceed physics_hz"):
        TrialConfig(physics_hz=120.0, camera_hz=121.0)


def test_the_largest_seed_is_a_signed_64_bit_number() -> None:
    assert TrialConfig(seed=2**63 - 1).seed == 2**63 - 1
    with pytest.raises(TrialConfigError, match="seed"):
        TrialConfig(seed=2**63)
    with pytest.raises(TrialConfigError, match="seed"):
        TrialConfig(seed=-1)



def test_the_settings_written_for_a_trial_rebuild_its_vehicles() -> None:
    """A trial's metadata (``trial_settings``) holds every field of its vehicles, so that the
    list read back builds the same vehicles: an entry time, a start distance and a leader
    each survive (a vision population's rovers differ only in their entry times)."""
    import json

    from trials.population.vision import vision_population_config
    from trials.sim.config import trial_settings

    config = vision_population_config(3, seed=4, rate=0.5)
    config = TrialConfig(vehicles=(*config.vehicles,
                                   VehicleConfig("late", "truth", "tau-balancing",
                                                 follows="r2", behind_m=0.75, enter_s=2.5)))
    written = json.loads(json.dumps(trial_settings(config, None)))["vehicles"]
    assert tuple(VehicleConfig(**entry) for entry in written) == config.vehicles
    assert len({entry["enter_s"] for entry in written}) == 4
