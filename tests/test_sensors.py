"""Acceptance tests of the sensor equations (paper sec. 5; docs/model.md, Sensors), by hand."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from swarmjoco import geometry as g
from swarmjoco import sensors as sn
from swarmjoco.physics import SwarmPhysics
from swarmjoco.scene import cached_scene

R = 0.058  # m, robot radius (docs/model.md, Robots)
LIGHT = {"L": (-0.65, -0.60), "R": (0.65, -0.60)}  # docs/model.md, Arena


@pytest.fixture(scope="module")
def phys_l() -> SwarmPhysics:
    return SwarmPhysics("L")


@pytest.fixture(scope="module")
def phys_r() -> SwarmPhysics:
    return SwarmPhysics("R")


# ----------------------------------------------------------------------------------------------
# Sound
def hand_gain(delta: float, theta_deg: float) -> float:
    """(R / delta_sen)^2 psi for a source delta from the receiver's centre, theta from the mic.

    theta is the angle at the receiver's centre between the microphone's outward axis and the
    direction to the source. Law of cosines: delta_sen^2 = delta^2 + R^2 - 2 delta R cos theta.
    Then A = (delta^2 - R^2) / delta_sen^2 >= 1 exactly when cos theta >= R / delta (the mic
    faces the source: psi = 1); otherwise delta_sen (1 - A) = (delta_sen^2 - delta^2 + R^2) /
    delta_sen = 2 R (R - delta cos theta) / delta_sen, and psi = 1 - 0.45 delta_sh / R.
    """
    c = math.cos(math.radians(theta_deg))
    delta_sen = math.sqrt(delta**2 + R**2 - 2 * delta * R * c)
    psi = 1.0 if c >= R / delta else 1.0 - 0.45 * 2 * R * (R - delta * c) / delta_sen / R
    return (R / delta_sen) ** 2 * psi


def _line_config() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robots on the x axis: 1 at -0.3 (heading 0), 0 at 0 (heading -45 deg), 2 at +0.3 (180)."""
    pose = np.array([[0.0, 0.0, -np.pi / 4], [-0.3, 0.0, 0.0], [0.3, 0.0, np.pi]])
    eta = np.array([0.3, 0.5, 0.7])
    # Robot 0: S1 points along +x (0 deg), S2 along -y (-90 deg). Robot 1, at 180 deg, is
    # straight behind S1 (theta 180: delta_sen = 0.3 + R, delta_sh = 2R, psi = 0.1) and at 90
    # deg from S2; robot 2, at 0 deg, faces S1 (theta 0: delta_sen = 0.3 - R) and is 90 deg from
    # S2. Robot 1 (mics at +-45) has both others dead ahead, 0.3 and 0.6 away: theta 45 for
    # both mics; so has robot 2, looking back along -x at robots 0 (0.3) and 1 (0.6).
    nonself = np.array(
        [
            [
                0.5 * (R / (0.3 + R)) ** 2 * 0.1 + 0.7 * (R / (0.3 - R)) ** 2,
                (0.5 + 0.7) * hand_gain(0.3, 90.0),
            ],
            [0.3 * hand_gain(0.3, 45.0) + 0.7 * hand_gain(0.6, 45.0)] * 2,
            [0.3 * hand_gain(0.3, 45.0) + 0.5 * hand_gain(0.6, 45.0)] * 2,
        ]
    )
    return pose, eta, nonself


def _triangle_config() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Equilateral start (P-like): robot i at 90 + 120 i deg on the 0.12 m circle, facing in."""
    r, s = 0.12, 0.12 * math.sqrt(3.0)  # circumradius, side
    ang = np.deg2rad(90.0 + 120.0 * np.arange(3))
    pose = np.column_stack([r * np.cos(ang), r * np.sin(ang), ang + np.pi])
    eta = np.array([0.2, 0.5, 0.8])
    # Facing the centroid, robot i sees robot i+2 at +30 deg (left) and robot i+1 at -30 deg
    # (the inscribed angle of the triangle is 60 deg). S1 at +45 deg: theta 15 deg to the left
    # one, 75 deg to the right one; S2 mirrors it. cos 75 = 0.259 < R/s = 0.279: the far mic
    # is partly shadowed (delta_sh = 2R (R - s cos 75) / delta_sen = 2.4 mm).
    near, far = hand_gain(s, 15.0), hand_gain(s, 75.0)
    nonself = np.array(
        [
            [
                eta[(i + 2) % 3] * near + eta[(i + 1) % 3] * far,
                eta[(i + 2) % 3] * far + eta[(i + 1) % 3] * near,
            ]
            for i in range(3)
        ]
    )
    return pose, eta, nonself


def _saturated_config() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robots 0 and 1 face each other 0.13 m apart, loud; robot 2, silent, 0.5 m behind 0."""
    pose = np.array([[0.0, 0.0, 0.0], [0.13, 0.0, np.pi], [-0.5, 0.0, 0.0]])
    eta = np.array([0.8, 1.0, 0.0])
    # Each of 0 and 1 has the other dead ahead: theta 45 for both mics, cos 45 > R/0.13, so
    # psi = 1 and the gain is R^2 / (0.13^2 + R^2 - 2 0.13 R cos 45) = 0.3504. Robot 0 hears
    # 0.8 + 0.3504 and robot 1 1.0 + 0.8 * 0.3504: both saturate at 1. Robot 2 hears robots 0
    # and 1 dead ahead at 0.5 and 0.63 m (theta 45).
    g13 = R**2 / (0.13**2 + R**2 - 2 * 0.13 * R * math.cos(math.pi / 4))
    nonself = np.array(
        [[g13, g13], [0.8 * g13] * 2, [0.8 * hand_gain(0.5, 45.0) + hand_gain(0.63, 45.0)] * 2]
    )
    return pose, eta, nonself


CONFIGS = {"line": _line_config, "triangle": _triangle_config, "saturated": _saturated_config}


def test_hand_gain_limits() -> None:
    # Fully shadowed: theta 180 gives delta_sh = 2R(R + delta)/(delta + R) = 2R, psi = 0.1.
    assert hand_gain(0.3, 180.0) == pytest.approx((R / 0.358) ** 2 * 0.1, abs=1e-15)
    # Facing: theta 0 gives delta_sen = delta - R and psi = 1.
    assert hand_gain(0.3, 0.0) == pytest.approx((R / 0.242) ** 2, abs=1e-15)


@pytest.mark.parametrize("config", sorted(CONFIGS))
def test_sound_matches_hand_values(config: str, phys_l: SwarmPhysics) -> None:
    pose, eta, nonself = CONFIGS[config]()
    self_part = np.repeat(eta[:, None], 2, axis=1)  # no attenuation of one's own sound
    reading = np.clip(self_part + nonself, 0.0, 1.0)
    # The pure functions ...
    s_fn, n_fn = sn.sound_components(pose, eta)
    np.testing.assert_allclose(s_fn, self_part, rtol=0, atol=1e-9)
    np.testing.assert_allclose(n_fn, nonself, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sn.sound_readings(s_fn, n_fn), reading, rtol=0, atol=1e-9)
    # ... and MuJoCo's user sensors, filled by the callback during mj_forward.
    phys_l.reset(pose)
    phys_l.data.ctrl[phys_l.scene.speaker_ctrl] = eta
    phys_l.forward()
    s_mj, n_mj = phys_l.sound_components()
    np.testing.assert_allclose(s_mj, self_part, rtol=0, atol=1e-9)
    np.testing.assert_allclose(n_mj, nonself, rtol=0, atol=1e-9)
    np.testing.assert_allclose(phys_l.sound(), reading, rtol=0, atol=1e-9)
    if config == "saturated":
        np.testing.assert_array_equal(phys_l.sound()[:2], 1.0)  # clipped
        assert np.all(self_part[:2] + nonself[:2] > 1.1)
        assert phys_l.sound()[2, 0] < 1.0
    else:
        assert np.all(reading < 1.0)


def test_fully_shadowed_mic_alone() -> None:
    # The line configuration with only robot 1 emitting: robot 0's S1 hears it through its
    # whole body, psi = 0.1 exactly: (0.058 / 0.358)^2 * 0.1 = 0.0026247.
    pose, _, _ = _line_config()
    _, nonself = sn.sound_components(pose, np.array([0.0, 1.0, 0.0]))
    assert nonself[0, 0] == pytest.approx((0.058 / 0.358) ** 2 * 0.1, abs=1e-12)


# ----------------------------------------------------------------------------------------------
# Light
def hand_light(dist: float, alpha_deg: float) -> float:
    """A light sensor's reading when the light is `dist` from the centre, `alpha` off its axis.

    The sensor sits R out along its axis: sensor-to-light d^2 = dist^2 + R^2 - 2 dist R cos a,
    and cos phi = (axis . (light - sensor)) / d = (dist cos a - R) / d.
    """
    c = math.cos(math.radians(alpha_deg))
    d = math.sqrt(dist**2 + R**2 - 2 * dist * R * c)
    return min(1.0, max(0.0, (1.0 - d / 1.5) * max(0.0, (dist * c - R) / d)))


# env -> list of (R_AL pose, expected AL1, expected AL2)
LIGHT_CASES = {
    "L": [
        # 0.5 m north of the light, AL1 (heading + 67.5) pointing due south at it:
        # d = 0.5 - R = 0.442, cos phi = 1 -> 1 - 0.442/1.5 = 0.70533. AL2 then points at
        # 135 deg, 135 deg off the light: facing away, 0.
        ((-0.65, -0.10, math.radians(-157.5)), 1 - 0.442 / 1.5, 0.0),
        # (0.85, 0.2) is 1.7 m from the light, so every sensor is > 1.5 m away: 0 even facing.
        ((0.85, 0.20, math.atan2(-0.8, -1.5) - math.radians(67.5)), 0.0, 0.0),
        # 0.1 m from the light, AL1 facing it: d = 0.042 -> 0.972.
        ((-0.65, -0.50, math.radians(-157.5)), 1 - 0.042 / 1.5, 0.0),
    ],
    "R": [
        # 0.4 m north of the light, heading south: both sensors 67.5 deg off the light.
        ((0.65, -0.20, -math.pi / 2), hand_light(0.4, 67.5), hand_light(0.4, 67.5)),
        # Heading east: AL2 (-67.5) is 22.5 deg off the light, AL1 157.5 deg (facing away).
        ((0.65, -0.20, 0.0), 0.0, hand_light(0.4, 22.5)),
    ],
}


def test_hand_light_numbers() -> None:
    # Written out: d^2 = 0.16 + R^2 - 0.8 R cos 67.5 = 0.145607, cos phi = (0.4 cos 67.5 - R)/d.
    d = math.sqrt(0.16 + R**2 - 0.8 * R * math.cos(math.radians(67.5)))
    assert d == pytest.approx(0.381585, abs=1e-6)
    # cos phi = (0.153073 - 0.058) / 0.381585 = 0.249154; (1 - 0.381585/1.5) * 0.249154
    assert hand_light(0.4, 67.5) == pytest.approx(0.745610 * 0.249154, abs=1e-6)
    assert hand_light(0.5, 0.0) == pytest.approx(1 - 0.442 / 1.5, abs=1e-15)


@pytest.mark.parametrize("env", ["L", "R"])
def test_light_matches_hand_values(env: str, phys_l: SwarmPhysics, phys_r: SwarmPhysics) -> None:
    phys = phys_l if env == "L" else phys_r
    far_ir = [(-0.3, 0.1, 0.0), (0.3, 0.1, 0.0)]
    for al_pose, al1, al2 in LIGHT_CASES[env]:
        np.testing.assert_allclose(
            sn.light_readings(np.array(al_pose), np.array(LIGHT[env])), [al1, al2], atol=1e-9
        )
        phys.reset(np.array([*far_ir, al_pose]))
        np.testing.assert_allclose(phys.light(), [al1, al2], rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------------------------
# IR conversion and the network inputs
def test_ir_reading_conversion() -> None:
    # 1 - d/0.13 below 0.13 m, 0 at and beyond it; MuJoCo's -1 (no hit) reads 0.
    dist = np.array([-1.0, 0.0, 0.0325, 0.065, 0.1235, 0.13, 0.2])
    np.testing.assert_allclose(sn.ir_reading(dist), [0, 1, 0.75, 0.5, 0.05, 0, 0], atol=1e-12)


def _ir12(values_of_i) -> np.ndarray:
    return np.array([values_of_i(i) for i in g.IR_USED], dtype=float)


def test_ir_groups() -> None:
    # IR_i reads i/20: N1 = (0+1+2)/60 = 0.05, N2 = (4+5+6)/60 = 0.25, N3 = 0.45, N4 = 0.65.
    ir = _ir12(lambda i: i / 20)
    np.testing.assert_allclose(sn.ir_inputs(ir), [0.05, 0.25, 0.45, 0.65], atol=1e-12)
    np.testing.assert_allclose(
        sn.ir_inputs(np.stack([ir, 1 - ir])),
        [[0.05, 0.25, 0.45, 0.65], [0.95, 0.75, 0.55, 0.35]],
        atol=1e-12,
    )


def test_network_inputs_wiring() -> None:
    ir = np.stack([_ir12(lambda i: i / 20), _ir12(lambda i: 1 - i / 20)])
    light = np.array([0.3, 0.7])  # AL1, AL2
    sound = np.array([[0.11, 0.12], [0.21, 0.22], [0.31, 0.32]])  # S1, S2 per robot
    expected = np.array(
        [
            [0.05, 0.25, 0.45, 0.65, 0.12, 0.11],  # R_IR: IR groups, N5 = S2, N6 = S1
            [0.95, 0.75, 0.55, 0.35, 0.22, 0.21],
            [0.3, 0.3, 0.7, 0.7, 0.32, 0.31],  # R_AL: N1 = N2 = AL1, N3 = N4 = AL2
        ]
    )
    np.testing.assert_allclose(sn.network_inputs(ir, light, sound), expected, atol=1e-12)
    batch = sn.network_inputs(np.stack([ir, ir]), np.stack([light, light]), np.stack([sound] * 2))
    np.testing.assert_allclose(batch, np.stack([expected, expected]), atol=1e-12)


# ----------------------------------------------------------------------------------------------
# The callback path and the vectorised functions agree exactly
def _random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    pose = np.empty((n, 3, 3))
    pose[..., 0] = rng.uniform(-0.85, 0.85, size=(n, 3))
    pose[..., 1] = rng.uniform(-0.75, 0.2, size=(n, 3))
    pose[..., 2] = rng.uniform(-np.pi, np.pi, size=(n, 3))
    return pose, rng.uniform(0.0, 1.0, size=(n, 3))


def test_callback_equals_vectorised_functions(phys_l: SwarmPhysics) -> None:
    rng = np.random.default_rng(7)
    poses, etas = _random_states(rng, 8)
    light_xy = np.array(LIGHT["L"])
    batch_self, batch_nonself = sn.sound_components(poses, etas)
    batch_light = sn.light_readings(poses[:, g.AL_ROBOT], light_xy)
    for k in range(len(poses)):
        phys_l.reset(poses[k])
        phys_l.data.ctrl[phys_l.scene.speaker_ctrl] = etas[k]
        phys_l.forward()
        one_self, one_nonself = sn.sound_components(poses[k], etas[k])
        s_mj, n_mj = phys_l.sound_components()
        for direct_self, direct_nonself in (
            (one_self, one_nonself),
            (batch_self[k], batch_nonself[k]),
        ):
            np.testing.assert_array_equal(s_mj, direct_self)
            np.testing.assert_array_equal(n_mj, direct_nonself)
            np.testing.assert_array_equal(
                phys_l.sound(), sn.sound_readings(direct_self, direct_nonself)
            )
        np.testing.assert_array_equal(phys_l.light(), sn.light_readings(poses[k, 2], light_xy))
        np.testing.assert_array_equal(phys_l.light(), batch_light[k])
        ir = phys_l.ir_readings()
        np.testing.assert_array_equal(ir, sn.ir_reading(phys_l.ir_distances()))
        np.testing.assert_array_equal(
            phys_l.inputs(), sn.network_inputs(ir, batch_light[k], phys_l.sound())
        )


def test_bare_mj_forward_fills_the_user_sensors() -> None:
    # Without SwarmPhysics: a fresh MjData of the scene, the callback installed, mj_forward,
    # readings looked up by sensor name; then one mj_step, which must fill them too.
    model = cached_scene("R").model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(8)
    poses, etas = _random_states(rng, 2)
    qpos = [[model.joint(f"robot{k}/{j}").qposadr[0] for j in ("x", "y", "yaw")] for k in range(3)]
    speakers = [model.actuator(f"robot{k}/speaker").id for k in range(3)]
    sn.install_sensor_callback()
    for k, step in ((0, False), (1, True)):
        data.qpos[np.array(qpos)] = poses[k]
        data.qvel[:] = 0.0
        data.ctrl[speakers] = etas[k]
        (mujoco.mj_step if step else mujoco.mj_forward)(model, data)
        self_part, nonself = sn.sound_components(poses[k], etas[k])
        for i in range(3):
            np.testing.assert_array_equal(data.sensor(f"robot{i}/sound_self").data, self_part[i])
            np.testing.assert_array_equal(data.sensor(f"robot{i}/sound_nonself").data, nonself[i])
            np.testing.assert_array_equal(
                data.sensor(f"robot{i}/sound").data, sn.sound_readings(self_part, nonself)[i]
            )
        np.testing.assert_array_equal(
            data.sensor("robot2/light").data, sn.light_readings(poses[k, 2], np.array(LIGHT["R"]))
        )


# ----------------------------------------------------------------------------------------------
# Noise
def _noise_free_readings(phys: SwarmPhysics) -> np.ndarray:
    """A mix of real readings: the triangle's sound, a light case and IR near a wall."""
    pose, eta, _ = _triangle_config()
    phys.reset(pose)
    phys.data.ctrl[phys.scene.speaker_ctrl] = eta
    phys.forward()
    sound = phys.sound().ravel()
    phys.reset(
        np.array(
            [
                (0.0, 0.25 - R - 0.05, np.deg2rad(78.0)),
                (-0.3, 0.1, 0.0),
                (-0.65, -0.10, math.radians(-157.5)),
            ]
        )
    )
    ir = phys.ir_readings().ravel()
    return np.concatenate([sound, phys.light(), ir])


def test_multiplicative_noise_bounds_and_mean(phys_l: SwarmPhysics) -> None:
    x = _noise_free_readings(phys_l)
    assert np.any(x == 0.0) and np.any(x > 0.0)
    rng = np.random.default_rng(11)
    n = 20_000
    u = rng.uniform(-sn.NOISE_AMPLITUDE, sn.NOISE_AMPLITUDE, size=(n, x.size))
    noisy = np.clip(sn.apply_noise(x, u), 0.0, 1.0)  # as the engine applies it
    # x (1 + u) with |u| <= 0.1 stays within 10% of x; 0 stays 0 (a blind sensor stays blind).
    assert np.all(np.abs(noisy - x) <= 0.1 * x + 1e-15)
    np.testing.assert_array_equal(noisy[:, x == 0.0], 0.0)
    # E[1 + u] = 1; the standard error of a mean of 20,000 draws of U(-0.1, 0.1) is
    # 0.1 / sqrt(3 * 20,000) = 4e-4, far inside 1%. Readings above 1/1.1 would be clipped at 1,
    # which biases their mean down; none of these is that high.
    seen = x > 0.0
    assert np.all(x[seen] < 1 / 1.1)
    ratio = (noisy[:, seen] / x[seen]).mean(axis=0)
    np.testing.assert_allclose(ratio, 1.0, atol=0.01)


def test_multiplicative_noise_on_a_saturated_reading() -> None:
    rng = np.random.default_rng(12)
    u = rng.uniform(-0.1, 0.1, size=10_000)
    noisy = np.clip(sn.apply_noise(np.ones(1), u), 0.0, 1.0)
    assert noisy.min() >= 0.9 and noisy.max() <= 1.0


def test_additive_noise_bounds_and_mean() -> None:
    x = np.array([0.0, 0.05, 0.3, 0.5, 0.85, 0.97, 1.0])
    rng = np.random.default_rng(13)
    u = rng.uniform(-0.1, 0.1, size=(20_000, x.size))
    noisy = np.clip(sn.apply_noise(x, u, mode="additive"), 0.0, 1.0)
    # x + u within 0.1 of x, then clipped to [0, 1].
    assert np.all(noisy >= np.maximum(x - 0.1, 0.0)) and np.all(noisy <= np.minimum(x + 0.1, 1.0))
    # Unclipped where 0.1 <= x <= 0.9: the mean shift is E[u] = 0 (standard error 4e-4).
    inner = (x >= 0.1) & (x <= 0.9)
    np.testing.assert_allclose(noisy[:, inner].mean(axis=0), x[inner], atol=0.002)
    with pytest.raises(ValueError, match="noise mode"):
        sn.apply_noise(x, u, mode="gaussian")


# ----------------------------------------------------------------------------------------------
# Drive
def hand_arc_end(x: float, y: float, th: float, left: float, right: float, dt: float = 0.1):
    """End of one dt on a differential drive (no slip) from (x, y, th).

    v = (l + r)/2 and w = (r - l)/0.08; integrating dx = v cos th, dy = v sin th, dth = w:
    x + v/w (sin(th + w dt) - sin th), y - v/w (cos(th + w dt) - cos th); a line if w = 0.
    """
    v, w = (left + right) / 2, (right - left) / 0.08
    if w == 0.0:
        return x + v * dt * math.cos(th), y + v * dt * math.sin(th), th
    return (
        x + v / w * (math.sin(th + w * dt) - math.sin(th)),
        y - v / w * (math.cos(th + w * dt) - math.cos(th)),
        th + w * dt,
    )


WHEELS = [(0.05, 0.05), (0.03, 0.05), (0.065, -0.065), (-0.02, 0.06), (-0.065, -0.04), (0.0, 0.0)]


@pytest.mark.parametrize("left, right", WHEELS)
def test_wheel_velocity_lands_on_the_arc(left: float, right: float) -> None:
    headings = np.array([0.0, 0.4, -2.5, 3.1])
    vel = sn.wheel_velocity(np.broadcast_to([left, right], (4, 2)), headings)
    for k, th in enumerate(headings):
        x1, y1, th1 = hand_arc_end(0.0, 0.0, float(th), left, right)
        np.testing.assert_allclose(vel[k] * 0.1, [x1, y1, th1 - th], rtol=0, atol=1e-15)


def test_physics_follows_the_arc(phys_l: SwarmPhysics) -> None:
    # 10 cycles at l = 0.03, r = 0.05 m/s: a circle of radius v/w = 0.04/0.25 = 0.16 m; each
    # MuJoCo step (Euler, qpos += dt qvel) lands on the next arc end point.
    start = (-0.2, -0.1, 0.3)
    phys_l.reset(np.array([start, (-0.65, -0.65, 0.0), (0.65, -0.65, 0.0)]))
    x, y, th = start
    for _ in range(10):
        phys_l.step(np.array([[0.03, 0.05], [0, 0], [0, 0]]))
        x, y, th = hand_arc_end(x, y, th, 0.03, 0.05)
        np.testing.assert_allclose(phys_l.pose()[0], [x, y, th], rtol=0, atol=1e-12)
    # After 1 s the heading advanced by w * 1 s = 0.25 rad and the centre is on the circle
    # about (x0 - 0.16 sin th0, y0 + 0.16 cos th0).
    cx, cy = -0.2 - 0.16 * math.sin(0.3), -0.1 + 0.16 * math.cos(0.3)
    assert th == pytest.approx(0.55, abs=1e-12)
    assert math.hypot(x - cx, y - cy) == pytest.approx(0.16, abs=1e-12)


def test_displacement_noise_scales_the_step(phys_l: SwarmPhysics) -> None:
    # Straight at 0.05 m/s with heading 0, one cycle moves 5 mm; u = +0.1 on vx makes it 5.5 mm
    # (the multiplicative displacement noise of docs/model.md, Noise), u = -0.1 on yaw rate is
    # moot (w = 0).
    phys_l.reset(np.array([(0.0, 0.0, 0.0), (-0.65, -0.65, 0.0), (0.65, -0.65, 0.0)]))
    noise = np.zeros((3, 3))
    noise[0] = (0.1, 0.05, -0.1)
    phys_l.step(np.array([[0.05, 0.05], [0, 0], [0, 0]]), displacement_noise=noise)
    np.testing.assert_allclose(phys_l.pose()[0], [0.0055, 0.0, 0.0], rtol=0, atol=1e-15)
