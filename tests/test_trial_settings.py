"""A trial's settings as its metadata writes them (``trials.sim.config.trial_settings``), and the
TrialConfig checks tests/test_trial_config_bounds.py leaves out.

The settings are read back by a replay (its controller, leader, supervisor and vision settings)
and hashed into a batch trial's id, so each is checked against what reads it: JSON as it is,
the dataclass each was written from, and the replay's own readers.
"""

from __future__ import annotations

import json
import math

import pytest

from controllers.supervisor import SupervisorConfig
from robots.camera import CameraIntrinsics, CameraMount
from robots.odometry import OdometryNoiseModel
from trials.recording.replay import controller_name_of, follows_of, supervisor_config_of
from trials.sim.config import MAX_PHYSICS_HZ, MAX_TIMEOUT_S, TrialConfig, trial_settings
from trials.sim.vehicle import TrialConfigError, VehicleConfig


def _read_back(config: TrialConfig, supervisor: SupervisorConfig | None) -> dict:
    """The settings as a recording or ``results.json`` holds them: strict JSON (no fallback
    for objects JSON cannot write) read back."""
    return json.loads(json.dumps(trial_settings(config, supervisor), allow_nan=False))


def test_factories_are_written_by_name_and_the_settings_are_plain_json() -> None:
    """A perceiver or controller given as a Python factory is written as ``module:qualname``
    (here the standard library's ``json:dumps`` and ``json:loads``), so the settings are JSON
    without a ``default=`` fallback, and a batch trial's id does not hold an object's address."""
    config = TrialConfig(perception=json.dumps, controller=json.loads)
    settings = _read_back(config, None)
    assert (settings["perception"], settings["controller"]) == ("json:dumps", "json:loads")
    listed = TrialConfig(vehicles=(VehicleConfig("a", json.dumps, json.loads),))
    (entry,) = _read_back(listed, None)["vehicles"]
    assert (entry["perception"], entry["controller"]) == ("json:dumps", "json:loads")


def test_the_settings_rebuild_the_dataclasses_they_were_written_from() -> None:
    """Each dataclass field (odometry noise, intrinsics, mount) and the supervisor's parameters
    are written field by field, so that the class rebuilt from the JSON equals the original."""
    intr = CameraIntrinsics(160, 120, 100.0, 90.0, 81.0, 59.0)
    mount = CameraMount("forward", (0.25, 0.0, 0.2), 4.0, 2.0, -1.5)
    noise = OdometryNoiseModel.none()
    supervisor = SupervisorConfig(following_gain=1.25, circling_radius=2.0)
    config = TrialConfig(width=160, height=120, camera_intrinsics=intr, camera_mount=mount,
                         odometry_noise=noise, seed=7, pixel_std=0.5)
    settings = _read_back(config, supervisor)
    assert CameraIntrinsics(**settings["camera_intrinsics"]) == intr
    m = settings["camera_mount"]
    assert CameraMount(**{**m, "offset_m": tuple(m["offset_m"])}) == mount
    assert OdometryNoiseModel(**settings["odometry_noise"]) == noise
    assert SupervisorConfig(**settings["supervisor"]) == supervisor
    assert (settings["seed"], settings["pixel_std"], settings["width"]) == (7, 0.5, 160)


def test_a_recording_replays_with_the_supervisor_settings_it_was_written_with() -> None:
    """The replay's reader of the settings (``supervisor_config_of``) gets the trial's
    supervisor back, not the defaults."""
    supervisor = SupervisorConfig(following_gain=0.75, safety_radius=0.3)
    meta = {"settings": _read_back(TrialConfig(), supervisor)}
    assert supervisor_config_of(meta) == supervisor
    assert _read_back(TrialConfig(), None)["supervisor"] is None


def test_a_trial_without_a_vehicle_list_replays_its_follower_and_leader() -> None:
    """Without ``vehicles`` the settings say so (``None``, not an empty list): the replay then
    takes the follower's controller from ``controller`` and its leader from ``leader``."""
    config = TrialConfig(controller="tau-balancing", leader=True, perception="truth")
    meta = {"settings": _read_back(config, None)}
    assert meta["settings"]["vehicles"] is None
    assert controller_name_of(meta, "follower") == "tau-balancing"
    assert follows_of(meta, "follower") == "leader"


def test_vision_settings_are_written_only_when_the_trial_sets_them() -> None:
    """Default vision settings (``vision=None``) are not written, so the id of a batch trial
    without them is what it was before the vision settings existed; set ones are."""
    from vision.estimator import EstimatorConfig

    assert "vision" not in trial_settings(TrialConfig(), None)
    written = _read_back(TrialConfig(vision=EstimatorConfig()), None)["vision"]
    assert written.keys() >= {"loom", "tracker"}


def test_the_follower_starts_behind_only_a_leader() -> None:
    """Without a vehicle list the follower starts at the entry pose, or ``leader_ahead``
    behind the leader (a truth vehicle at the entry pose) when the trial has one."""
    (alone,) = TrialConfig(leader_ahead=3.0).vehicle_configs()
    assert (alone.name, alone.behind_m, alone.follows) == ("follower", 0.0, None)
    follower, leader = TrialConfig(leader=True, leader_ahead=3.0).vehicle_configs()
    assert (follower.behind_m, follower.follows) == (3.0, "leader")
    assert (leader.name, leader.perception, leader.behind_m) == ("leader", "truth", 0.0)


def test_a_vehicle_list_is_kept_as_a_tuple() -> None:
    """A list of vehicles is stored as a tuple: the config equals the one given a tuple and
    can be hashed (a frozen dataclass: a set of configs, a cache key)."""
    vehicles = [VehicleConfig("a", "truth"), VehicleConfig("b", "truth", follows="a")]
    config = TrialConfig(vehicles=vehicles)
    assert config == TrialConfig(vehicles=tuple(vehicles))
    assert len({config, TrialConfig(vehicles=tuple(vehicles))}) == 1


def test_the_subject_perception_is_the_first_vehicles() -> None:
    """With a vehicle list the subject's perception is its first vehicle's, whatever the
    trial-wide ``perception`` says."""
    config = TrialConfig(perception="vision", vehicles=(VehicleConfig("a", "blind"),
                                                        VehicleConfig("b", "vision")))
    assert config.subject_perception == "blind"
    assert TrialConfig(perception="truth").subject_perception == "truth"


def test_the_field_of_view_is_open_at_180_degrees() -> None:
    """``hfov_deg`` is within (0, 180): a pinhole camera cannot see 180 degrees."""
    assert TrialConfig(hfov_deg=179.0).hfov_deg == 179.0
    for bad in (180.0, 0.0):
        with pytest.raises(TrialConfigError, match="hfov_deg"):
            TrialConfig(hfov_deg=bad)


def test_the_image_size_limits_are_inclusive() -> None:
    """Width and height take 16 to 4096 px, both ends included."""
    assert TrialConfig(width=4096, height=16).width == 4096
    assert TrialConfig(width=16, height=4096).height == 4096
    for field in ("width", "height"):
        with pytest.raises(TrialConfigError, match=f"{field} must be an integer"):
            TrialConfig(**{field: 4097})


def test_the_longest_trial_and_fastest_physics_are_accepted_and_no_more() -> None:
    """``timeout_s`` and ``physics_hz`` may be at their limits, not past them."""
    assert TrialConfig(timeout_s=MAX_TIMEOUT_S).timeout_s == MAX_TIMEOUT_S
    assert TrialConfig(physics_hz=MAX_PHYSICS_HZ).physics_hz == MAX_PHYSICS_HZ
    with pytest.raises(TrialConfigError, match="timeout_s"):
        TrialConfig(timeout_s=math.nextafter(MAX_TIMEOUT_S, math.inf))
    with pytest.raises(TrialConfigError, match="physics_hz"):
        TrialConfig(physics_hz=math.nextafter(MAX_PHYSICS_HZ, math.inf))


def test_settings_of_the_wrong_type_are_refused_by_name() -> None:
    """An odometry noise model, intrinsics or mount of the wrong type is a TrialConfigError
    naming the field (not an AttributeError later in the trial)."""
    with pytest.raises(TrialConfigError, match="odometry_noise must be an OdometryNoiseModel"):
        TrialConfig(odometry_noise="none")
    with pytest.raises(TrialConfigError, match="camera_intrinsics must be CameraIntrinsics"):
        TrialConfig(camera_intrinsics={"width": 320, "height": 240, "fx": 160.0})
    with pytest.raises(TrialConfigError, match="camera_mount must be a forward CameraMount"):
        TrialConfig(camera_mount=CameraMount.left())


def test_the_rovers_may_drive_at_their_top_speed() -> None:
    """``speed`` up to the rovers' top speed (1.5 m/s: 0.05 m wheels at 30 rad/s) is accepted,
    also when it is reached through the world's scale."""
    assert TrialConfig(speed=1.5).drive_speed == 1.5
    assert TrialConfig(speed=0.75, scale=2.0).drive_speed == 1.5
    with pytest.raises(TrialConfigError, match="top speed"):
        TrialConfig(speed=1.51)
