"""The simulation (trials.sim.simulation): its step is each rover's own documented step
(controls, physics, odometry), and closing is idempotent and leaves it closed."""

from __future__ import annotations

import pytest

from robots.odometry import Pose2D
from trials.sim.simulation import Simulation
from worlds.loader import load_world


def test_a_simulation_step_is_the_rovers_own_step() -> None:
    """One rover, the same commands: ``Simulation.step`` and ``Rover.step`` (apply controls,
    stepSimulation, sense) give the same odometry at every step."""
    world = load_world("open-field-pole")
    readings = []
    for use_sim in (True, False):
        with Simulation(world, 240.0) as sim:
            rover = sim.add_rover(Pose2D(0.0, 0.0, 0.0))
            rover.command(0.8, 0.4)
            out = []
            for _ in range(60):
                odo = sim.step()[0] if use_sim else rover.step()
                out.append((odo.x, odo.y, odo.theta, odo.v))
            readings.append(out)
    assert readings[0] == readings[1]
    assert readings[0][0][3] > 0  # it moved in its first step


def test_closing_twice_is_harmless_and_leaves_it_closed() -> None:
    sim = Simulation(load_world("open-field-pole"), 240.0).open()
    sim.close()
    sim.close()
    assert sim.client is None
    with pytest.raises(RuntimeError, match="not open"):
        sim.step()
