"""Acceptance tests of the drive, the collisions and the IR rangefinders (issue 2), noise off."""

from __future__ import annotations

import numpy as np
import pytest

from swarmjoco import geometry as g
from swarmjoco.physics import SwarmPhysics

R = 0.058  # m, robot radius (docs/model.md, Robots), written out so the tests do not read it back
DT = 0.1  # s, one control cycle
V_MAX = 0.065  # m/s, full wheel speed
# Out of the way of every test below: the far ends of the two legs.
PARK_LEFT = (-0.65, -0.65, 0.0)
PARK_RIGHT = (0.65, -0.65, 0.0)


@pytest.fixture(scope="module")
def phys() -> SwarmPhysics:
    return SwarmPhysics("L")


def _drive(p: SwarmPhysics, pose: np.ndarray, wheels: np.ndarray, cycles: int) -> np.ndarray:
    """Reset to `pose`, hold the (3, 2) wheel speeds for `cycles` cycles; return (cycles, 3, 3)."""
    p.reset(np.asarray(pose, dtype=float))
    out = np.empty((cycles, 3, 3))
    for t in range(cycles):
        p.step(np.asarray(wheels, dtype=float))
        out[t] = p.pose()
    return out


# ----------------------------------------------------------------------------------------------
# Drive
def test_straight_drive_moves_half_a_metre_along_the_heading(phys: SwarmPhysics) -> None:
    # Both wheels 0.05 m/s: v = 0.05 m/s, w = 0, so 10 s (100 cycles) cover 0.05 * 10 = 0.50 m
    # along the heading (30 deg here, so that x and y both move) and nothing sideways.
    heading = np.deg2rad(30.0)
    start = np.array([-0.25, -0.12, heading])
    path = _drive(phys, [start, PARK_LEFT, PARK_RIGHT], [[0.05, 0.05], [0, 0], [0, 0]], 100)
    moved = path[-1, 0, :2] - start[:2]
    along = moved @ np.array([np.cos(heading), np.sin(heading)])
    lateral = moved @ np.array([-np.sin(heading), np.cos(heading)])
    assert along == pytest.approx(0.50, rel=0.01)
    assert abs(lateral) < 1e-9
    assert path[-1, 0, 2] == pytest.approx(heading, abs=1e-12)
    assert phys.collisions == 0


@pytest.mark.parametrize("wheels, rate", [((-0.04, 0.04), 1.0), ((0.04, -0.04), -1.0)])
def test_turn_on_the_spot_at_one_radian_per_second(
    phys: SwarmPhysics, wheels: tuple[float, float], rate: float
) -> None:
    # w = (right - left) / L = (0.04 + 0.04) / 0.08 = 1.0 rad/s; v = 0, so the centre stays put.
    start = np.array([0.0, 0.0, 0.3])
    path = _drive(phys, [start, PARK_LEFT, PARK_RIGHT], [wheels, [0, 0], [0, 0]], 10)
    turned = (path[-1, 0, 2] - start[2]) / 1.0  # over 10 cycles = 1 s
    assert turned == pytest.approx(rate, rel=0.02)
    np.testing.assert_allclose(path[:, 0, :2], np.broadcast_to(start[:2], (10, 2)), atol=1e-12)


# ----------------------------------------------------------------------------------------------
# Collisions
# A robot heading straight at a wall: (start pose, axis of travel, sign, wall coordinate, where
# the other two robots stand). The solver acts on a contact only once the bodies interpenetrate
# (the 0.5 mm gaps only make MuJoCo report the contact early), so within one 0.1 s cycle a robot
# can advance at most V_MAX * DT = 6.5 mm past touching before it is pushed back.
WALLS = {
    "north": ((0.0, 0.0, np.pi / 2), 1, +1, 0.25, [PARK_LEFT, PARK_RIGHT]),
    "south": ((-0.65, -0.4, -np.pi / 2), 1, -1, -0.80, [(0.0, 0.1, 0.0), PARK_RIGHT]),
    "east": ((0.6, 0.0, 0.0), 0, +1, 0.90, [PARK_LEFT, PARK_RIGHT]),
    "west": ((-0.6, 0.0, np.pi), 0, -1, -0.90, [PARK_LEFT, PARK_RIGHT]),
    "block_top": ((0.0, 0.0, -np.pi / 2), 1, -1, -0.25, [PARK_LEFT, PARK_RIGHT]),
    "block_side": ((-0.65, -0.5, 0.0), 0, +1, -0.40, [(0.0, 0.1, 0.0), PARK_RIGHT]),
}
PENETRATION_BOUND = V_MAX * DT + 1e-9


@pytest.mark.parametrize("wall", sorted(WALLS))
def test_full_speed_push_into_a_wall_for_a_minute(phys: SwarmPhysics, wall: str) -> None:
    start, axis, sign, coord, others = WALLS[wall]
    path = _drive(phys, [start, *others], [[V_MAX, V_MAX], [0, 0], [0, 0]], 600)  # 60 s
    # How far the centre got towards the wall beyond the touching position coord - sign * R.
    penetration = sign * (path[:, 0, axis] - coord) + R
    assert penetration.max() <= PENETRATION_BOUND
    # At 0.065 m/s the 3.9 m of a minute's push reach the wall: it really was pushed against it.
    assert penetration.max() > 0.0
    # A sustained push stays inside the 1 mm reporting zone, so it remains one contact.
    assert abs(penetration[-1]) < 0.001
    assert (phys.robot_wall, phys.robot_robot, phys.collisions) == (1, 0, 1)


def test_two_robots_driven_into_each_other(phys: SwarmPhysics) -> None:
    # Head-on at 0.05 m/s each, 0.4 m apart: they touch after (0.4 - 2R) / 0.1 = 2.84 s and keep
    # pushing for the rest of the 10 s. One robot-robot onset; it counts for both robots: C = 2.
    pose = [(-0.2, 0.0, 0.0), (0.2, 0.0, np.pi), PARK_RIGHT]
    path = _drive(phys, pose, [[0.05, 0.05], [0.05, 0.05], [0, 0]], 100)
    gap = np.linalg.norm(path[:, 0, :2] - path[:, 1, :2], axis=-1)
    # Closing at 0.1 m/s, they overlap by at most one cycle's travel, 0.01 m.
    assert gap.min() >= 2 * R - 0.1 * DT - 1e-9
    assert gap.min() < 2 * R
    assert (phys.robot_robot, phys.robot_wall, phys.collisions) == (1, 0, 2)


def test_pushing_a_standing_robot_is_one_onset(phys: SwarmPhysics) -> None:
    # Robot 0 runs into the standing R_AL for 60 s: whatever happens after the first touch (it
    # shoves R_AL along), the lasting contact counts once.
    pose = [(-0.2, 0.0, 0.0), PARK_RIGHT, (0.2, 0.0, 0.0)]
    _drive(phys, pose, [[V_MAX, V_MAX], [0, 0], [0, 0]], 600)
    assert phys.robot_robot == 1


# ----------------------------------------------------------------------------------------------
# IR
def _ir_index(i: int) -> int:
    """Column of IR_i in the (2, 12) readings (order geometry.IR_USED)."""
    return g.IR_USED.index(i)


# wall -> (direction from robot to wall in deg, IR sensor used, function d -> centre xy)
IR_WALLS = {
    "north": (90.0, 0, lambda d: (0.0, 0.25 - R - d)),
    "east": (0.0, 14, lambda d: (0.9 - R - d, 0.0)),
    "west": (180.0, 5, lambda d: (-0.9 + R + d, 0.0)),
    "south": (-90.0, 9, lambda d: (-0.65, -0.8 + R + d)),
    "block_top": (-90.0, 2, lambda d: (0.3, -0.25 + R + d)),
}


@pytest.mark.parametrize("wall", sorted(IR_WALLS))
@pytest.mark.parametrize(
    "d, expected", [(0.02, 1 - 0.02 / 0.13), (0.065, 0.5), (0.12, 1 - 0.12 / 0.13), (0.14, 0.0)]
)
def test_ir_facing_a_wall(phys: SwarmPhysics, wall: str, d: float, expected: float) -> None:
    # IR_i points at 12 + 24 i deg from the heading; turning the robot to (wall direction - that
    # angle) puts the sensor's axis on the wall normal, with the sensor on the perimeter R from
    # the centre: the centre stands R + d from the wall. Expected 1 - d/0.13: 0.8462, 0.5,
    # 0.0769; 0 at 0.14 m (beyond the 0.13 m range).
    direction, sensor, centre = IR_WALLS[wall]
    heading = np.deg2rad(direction - (12.0 + 24.0 * sensor))
    far = [PARK_RIGHT, (0.65, -0.45, 0.0)] if wall != "east" else [PARK_LEFT, (-0.65, -0.45, 0)]
    phys.reset(np.array([(*centre(d), heading), *far]))
    reading = phys.ir_readings()[0, _ir_index(sensor)]
    assert reading == pytest.approx(expected, abs=0.02)
    if expected > 0:
        assert phys.ir_distances()[0, _ir_index(sensor)] == pytest.approx(d, abs=1e-6)


@pytest.mark.parametrize("other", [1, 2])
@pytest.mark.parametrize("centre_distance", [0.15, 0.2, 0.25])
def test_ir_sees_a_robot_in_front(phys: SwarmPhysics, other: int, centre_distance: float) -> None:
    # Robot 0 at the origin turned by -12 deg, so IR_0 points along +x; the other robot's centre
    # sits on that axis. The ray starts R out and meets the other body R before its centre:
    # d = D - 2R = 0.034, 0.084, 0.134 m -> 1 - d/0.13 = 0.7385, 0.3538, 0 (D > rho = 0.246).
    heading = np.deg2rad(-12.0)
    pose = np.array([(0.0, 0.0, heading), PARK_LEFT, PARK_RIGHT])
    pose[other] = (centre_distance, 0.0, 0.0)
    phys.reset(pose)
    d = centre_distance - 2 * R
    expected = max(0.0, 1.0 - d / 0.13)
    assert phys.ir_readings()[0, _ir_index(0)] == pytest.approx(expected, abs=0.02)
    if other == 1:
        # ... and symmetrically the R_IR in front, turned to 180 - 12 deg, sees robot 0.
        pose[1, 2] = np.deg2rad(180.0 - 12.0)
        phys.reset(pose)
        assert phys.ir_readings()[1, _ir_index(0)] == pytest.approx(expected, abs=0.02)


def test_front_ir_keeps_seeing_a_wall_the_body_sank_into(phys: SwarmPhysics) -> None:
    # Driven head-on into the east wall at full speed, the robot sinks up to one cycle's travel
    # (6.5 mm) on impact. The front sensors IR_0 (12 deg) and IR_14 (348 deg) then face the wall
    # at d <= R (1 - cos 12 deg) ~ 1.3 mm (+ the sinking): they must read at least
    # 1 - 0.0013/0.13 = 0.99 once the body is within 1 mm of the wall, never drop out to 0.
    phys.reset(np.array([(0.75, 0.0, 0.0), PARK_LEFT, (-0.65, -0.45, 0.0)]))
    front = [_ir_index(0), _ir_index(14)]
    seen = 0
    for _ in range(80):
        phys.step(np.array([[0.065, 0.065], [0.0, 0.0], [0.0, 0.0]]))
        x = phys.pose()[0, 0]
        if x > 0.9 - R - 0.001:
            seen += 1
            assert np.all(phys.ir_readings()[0, front] >= 0.99)
    assert seen > 40
