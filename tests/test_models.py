"""Acceptance tests of the MJCF files and the composed scenes: compile, step, names, geometry."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from swarmjoco import geometry as g
from swarmjoco import scene as sc
from swarmjoco import sensors as sn
from swarmjoco import task
from swarmjoco.physics import SwarmPhysics

MODELS = sc.models_dir()
FILES = ("robot.xml", "arena.xml", "scene.xml")
R = 0.058  # m (docs/model.md, Robots)
CYCLES = 1000
# Element kinds MuJoCo can name, and the sections whose children are named elements.
NAMED_TAGS = {
    "body",
    "geom",
    "site",
    "joint",
    "freejoint",
    "camera",
    "light",
    "material",
    "texture",
    "mesh",
    "hfield",
    "skin",
    "frame",
    "model",
}
NAMED_SECTIONS = {"actuator", "sensor", "tendon", "equality", "contact", "keyframe"}
NAMED_OBJECTS = (
    mujoco.mjtObj.mjOBJ_BODY,
    mujoco.mjtObj.mjOBJ_GEOM,
    mujoco.mjtObj.mjOBJ_SITE,
    mujoco.mjtObj.mjOBJ_JOINT,
    mujoco.mjtObj.mjOBJ_ACTUATOR,
    mujoco.mjtObj.mjOBJ_SENSOR,
    mujoco.mjtObj.mjOBJ_CAMERA,
    mujoco.mjtObj.mjOBJ_LIGHT,
    mujoco.mjtObj.mjOBJ_MATERIAL,
    mujoco.mjtObj.mjOBJ_TEXTURE,
)
COUNTS = {
    mujoco.mjtObj.mjOBJ_BODY: "nbody",
    mujoco.mjtObj.mjOBJ_GEOM: "ngeom",
    mujoco.mjtObj.mjOBJ_SITE: "nsite",
    mujoco.mjtObj.mjOBJ_JOINT: "njnt",
    mujoco.mjtObj.mjOBJ_ACTUATOR: "nu",
    mujoco.mjtObj.mjOBJ_SENSOR: "nsensor",
    mujoco.mjtObj.mjOBJ_CAMERA: "ncam",
    mujoco.mjtObj.mjOBJ_LIGHT: "nlight",
    mujoco.mjtObj.mjOBJ_MATERIAL: "nmat",
    mujoco.mjtObj.mjOBJ_TEXTURE: "ntex",
}
ROBOT_NAME = re.compile(r"^robot[0-2]/[^/]+$")


def _load(name: str) -> mujoco.MjModel:
    # mujoco cannot compile user sensors while a Python sensor callback is installed, and
    # other tests leave swarmjoco's installed.
    with sn.sensor_callback_suspended():
        return mujoco.MjModel.from_xml_path(str(MODELS / name))


def _warnings(data: mujoco.MjData) -> dict[str, int]:
    """Every MuJoCo warning that fired, by name."""
    return {
        mujoco.mjtWarning(i).name: int(w.number)
        for i, w in enumerate(data.warning)
        if w.number != 0
    }


def _names(model: mujoco.MjModel) -> list[str]:
    out = []
    for obj in NAMED_OBJECTS:
        for i in range(getattr(model, COUNTS[obj])):
            out.append(mujoco.mj_id2name(model, obj, i) or "")
    return out


# ----------------------------------------------------------------------------------------------
# Names
@pytest.mark.parametrize("name", FILES)
def test_every_element_in_the_file_is_named(name: str) -> None:
    root = ET.parse(MODELS / name).getroot()
    # Elements inside <default> are templates, not elements of the model.
    templates = {id(el) for d in root.iter("default") for el in d.iter()}
    unnamed, slashed = [], []
    for parent in root.iter():
        if id(parent) in templates:
            continue
        for el in parent:
            named = el.tag in NAMED_TAGS or parent.tag in NAMED_SECTIONS
            if not named or el.tag == "attach":
                continue
            label = el.get("name", "")
            if not label:
                unnamed.append(ET.tostring(el, encoding="unicode").strip()[:80])
            elif "/" in label:
                slashed.append(label)
    assert not unnamed, f"{name}: unnamed elements {unnamed}"
    assert not slashed, f"{name}: names with '/' {slashed}"


@pytest.mark.parametrize("name", ["robot.xml", "arena.xml"])
def test_compiled_file_names(name: str) -> None:
    names = _names(_load(name))
    assert all(n for n in names), names
    assert not [n for n in names if "/" in n]


def _check_composed_names(model: mujoco.MjModel, attachment_bodies: bool) -> None:
    names = _names(model)
    assert all(n for n in names), names
    bad = [n for n in names if "/" in n and not ROBOT_NAME.match(n)]
    if attachment_bodies:
        # dm_control's attach() wraps each robot in a body named after the prefix alone.
        bad = [n for n in bad if n not in ("robot0/", "robot1/", "robot2/")]
    assert not bad, bad
    for k in range(3):
        for joint in ("x", "y", "yaw"):
            assert model.joint(f"robot{k}/{joint}").id >= 0
        assert model.actuator(f"robot{k}/speaker").id >= 0
        assert model.geom(f"robot{k}/shell").id >= 0


def test_compiled_scene_xml_names() -> None:
    _check_composed_names(_load("scene.xml"), attachment_bodies=False)


@pytest.mark.parametrize("render", [False, True])
@pytest.mark.parametrize("env", ["L", "R"])
def test_composed_scene_names(env: str, render: bool) -> None:
    model = sc.cached_scene(env, render).model
    _check_composed_names(model, attachment_bodies=True)
    # R_AL has no IR and R_IR no light sensor (sec. 5); every robot hears.
    sensors = {model.sensor(i).name for i in range(model.nsensor)}
    for k, kind in enumerate(g.ROBOT_KINDS):
        assert ({f"robot{k}/ir_{i}" for i in g.IR_USED} <= sensors) == (kind == "IR")
        assert (f"robot{k}/light" in sensors) == (kind == "AL")
        assert {f"robot{k}/{s}" for s in ("sound", "sound_self", "sound_nonself")} <= sensors
    assert {f"contact_{a}_{b}" for a, b in sc.COLLISION_PAIRS} <= sensors


def test_make_scene_compiles_with_the_sensor_callback_installed() -> None:
    # SwarmPhysics installs the callback; a scene built afterwards (here Env. R, uncached) must
    # still compile.
    sn.install_sensor_callback()
    assert sc.make_scene("R").model.nq == 9


# ----------------------------------------------------------------------------------------------
# Stepping without warnings
@pytest.mark.parametrize("name", ["robot.xml", "arena.xml"])
def test_bare_file_steps_without_warnings(name: str) -> None:
    model = _load(name)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    sn.install_sensor_callback()  # as in any swarmjoco process; it must leave these models alone
    for _ in range(CYCLES):
        data.qvel[:] = rng.uniform(-0.1, 0.1, size=model.nv)
        mujoco.mj_step(model, data)
    assert _warnings(data) == {}
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.sensordata))
    assert data.time == pytest.approx(CYCLES * model.opt.timestep)


def _random_wheels(rng: np.random.Generator, t: int, wheels: np.ndarray) -> np.ndarray:
    # Hold each random command for 2 s so that the robots travel far enough to meet the walls
    # and each other (a fresh draw every cycle would only jitter on the spot).
    if t % 20 == 0:
        return rng.uniform(-g.MAX_WHEEL_SPEED, g.MAX_WHEEL_SPEED, size=(3, 2))
    return wheels


def test_scene_xml_steps_without_warnings() -> None:
    # Drives through qpos/qvel as swarmjoco does. (scene.xml's attach frames are rotated, so
    # its joint frames are not the world's: enough to stress contacts, not a drive check.)
    model = _load("scene.xml")
    data = mujoco.MjData(model)
    qvel = np.array(
        [[model.joint(f"robot{k}/{j}").dofadr[0] for j in ("x", "y", "yaw")] for k in range(3)]
    )
    yaw = np.array([model.joint(f"robot{k}/yaw").qposadr[0] for k in range(3)])
    speakers = [model.actuator(f"robot{k}/speaker").id for k in range(3)]
    rng = np.random.default_rng(2)
    sn.install_sensor_callback()
    wheels = np.zeros((3, 2))
    for t in range(CYCLES):
        wheels = _random_wheels(rng, t, wheels)
        data.qvel[qvel] = sn.wheel_velocity(wheels, data.qpos[yaw])
        data.ctrl[speakers] = rng.uniform(0.0, 1.0, size=3)
        mujoco.mj_step(model, data)
    assert _warnings(data) == {}
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.sensordata))


def _beyond_walls(xy: np.ndarray) -> np.ndarray:
    """How far (m) each centre is past the line where its body touches a wall (<= 0: free).

    Free space for a centre: |x| <= 0.9 - R, -0.8 + R <= y <= 0.25 - R, and outside the block
    x in [-0.4, 0.4], y < -0.25 grown by R (taken as a square-cornered box: conservative).
    """
    x, y = xy[..., 0], xy[..., 1]
    outer = np.maximum.reduce([np.abs(x) - (0.9 - R), y - (0.25 - R), (-0.8 + R) - y])
    block = np.minimum((0.4 + R) - np.abs(x), (-0.25 + R) - y)
    return np.maximum(outer, block)


@pytest.mark.parametrize("render", [False, True])
@pytest.mark.parametrize("env", ["L", "R"])
def test_composed_scene_runs_1000_cycles_without_warnings(env: str, render: bool) -> None:
    phys = SwarmPhysics(env, render=render)
    rng = np.random.default_rng(3)
    phys.reset(task.random_start(rng))
    wheels = np.zeros((3, 2))
    beyond = -1.0
    for t in range(CYCLES):
        wheels = _random_wheels(rng, t, wheels)
        phys.step(wheels, rng.uniform(0.0, 1.0, size=3))
        beyond = max(beyond, float(_beyond_walls(phys.pose()[:, :2]).max()))
    assert _warnings(phys.data) == {}
    assert np.all(np.isfinite(phys.data.qpos)) and np.all(np.isfinite(phys.data.sensordata))
    # The run did meet walls and robots, and no robot got further into a wall than one cycle's
    # travel at full speed (0.065 m/s * 0.1 s; see tests/test_physics.py).
    assert phys.robot_wall > 0 and phys.robot_robot > 0
    assert beyond <= g.MAX_WHEEL_SPEED * 0.1 + 1e-9


# ----------------------------------------------------------------------------------------------
# Env. L and Env. R
# Arrays derived from the lamp's position: its inertial frame and the cameras' and lights'
# reference points for tracking modes.
LAMP_DERIVED = {"body_pos", "body_ipos", "cam_poscom0", "light_poscom0"}


@pytest.mark.parametrize("render", [False, True])
def test_env_l_and_r_differ_only_in_the_lamp(render: bool) -> None:
    ml = sc.cached_scene("L", render).model
    mr = sc.cached_scene("R", render).model
    lamp = ml.body("lamp").id
    assert mr.body("lamp").id == lamp
    np.testing.assert_array_equal(ml.body_pos[lamp], [-0.65, -0.60, 0.0])
    np.testing.assert_array_equal(mr.body_pos[lamp], [0.65, -0.60, 0.0])
    assert _names(ml) == _names(mr)
    for attr in dir(ml):
        if attr.startswith("_"):
            continue
        a, b = getattr(ml, attr), getattr(mr, attr)
        if isinstance(a, int | float) and not isinstance(a, bool):
            assert a == b, attr  # nq, nv, nu, nsensordata, ...
        elif isinstance(a, np.ndarray):
            assert a.shape == b.shape, attr
            if attr == "body_pos" or attr == "body_ipos":
                keep = np.arange(ml.nbody) != lamp
                np.testing.assert_array_equal(a[keep], b[keep], err_msg=attr)
            elif attr not in LAMP_DERIVED:
                np.testing.assert_array_equal(a, b, err_msg=attr)


# ----------------------------------------------------------------------------------------------
# Sensor sites against geometry.py
def test_geometry_angles_are_the_papers() -> None:
    # Paper sec. 5 and docs/model.md, Sensors, written out by hand.
    np.testing.assert_allclose(np.rad2deg(g.IR_ANGLES), [12 + 24 * i for i in range(15)])
    np.testing.assert_allclose(np.rad2deg(g.AL_ANGLES), [67.5, -67.5])
    np.testing.assert_allclose(np.rad2deg(g.MIC_ANGLES), [45.0, -45.0])
    assert g.IR_USED == (0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14)
    assert g.ROBOT_RADIUS == R and g.SENSOR_HEIGHT == 0.058


def _expected_sites(kind: str | None) -> dict[str, float]:
    """Perimeter sites a robot of `kind` ('IR', 'AL', or None: the bare robot.xml) carries."""
    sites = {f"mic_{s + 1}": a for s, a in enumerate(g.MIC_ANGLES)}
    if kind in ("AL", None):
        sites |= {f"al_{s + 1}": a for s, a in enumerate(g.AL_ANGLES)}
    if kind in ("IR", None):
        sites |= {f"ir_{i}": g.IR_ANGLES[i] for i in range(15)}
    return sites


def _check_sites(
    model: mujoco.MjModel,
    pose: np.ndarray,
    prefixes: list[str],
    kinds: list[str | None],
    required: bool,
) -> int:
    """Compare every perimeter site's world position and axis with geometry.py; return count."""
    checked = 0
    data = mujoco.MjData(model)
    with sn.sensor_callback_suspended():
        for k, prefix in enumerate(prefixes):
            data.qpos[[model.joint(f"{prefix}{j}").qposadr[0] for j in ("x", "y", "yaw")]] = pose[k]
        mujoco.mj_kinematics(model, data)
    for k, (prefix, kind) in enumerate(zip(prefixes, kinds, strict=True)):
        x, y, heading = pose[k]
        for site, angle in _expected_sites(kind).items():
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, prefix + site)
            if sid < 0:
                assert not required, f"{prefix}{site} missing"
                continue
            a = heading + angle
            # IR rangefinder sites sit IR_SITE_INSET (0.01 m) inside the perimeter on the
            # sensor's axis; light and sound sites are on the perimeter.
            r = R - g.IR_SITE_INSET if site.startswith("ir_") else R
            np.testing.assert_allclose(
                data.site_xpos[sid],
                [x + r * np.cos(a), y + r * np.sin(a), 0.058],
                atol=1e-8,
                err_msg=prefix + site,
            )
            # The site's z axis is its outward axis: the rangefinder's ray direction.
            zaxis = data.site_xmat[sid].reshape(3, 3)[:, 2]
            np.testing.assert_allclose(
                zaxis, [np.cos(a), np.sin(a), 0.0], atol=1e-9, err_msg=prefix + site
            )
            checked += 1
    return checked


def test_robot_xml_sites_match_geometry() -> None:
    n = _check_sites(_load("robot.xml"), np.array([[0.0, 0.0, 0.0]]), [""], [None], True)
    assert n == 15 + 2 + 2


@pytest.mark.parametrize("render", [False, True])
def test_composed_scene_sites_match_geometry(render: bool) -> None:
    model = sc.cached_scene("L", render).model
    pose = np.array([[0.1, 0.05, 0.7], [-0.2, -0.03, -2.0], [0.3, 0.1, 3.0]])
    prefixes = [f"robot{k}/" for k in range(3)]
    n = _check_sites(model, pose, prefixes, list(g.ROBOT_KINDS), required=render)
    if render:  # all 15 IR sites on each R_IR, both AL sites on R_AL, two mics everywhere
        assert n == 2 * 15 + 2 + 3 * 2
    else:  # the simulation keeps at least the 12 rangefinder sites of each R_IR
        assert n >= 2 * 12
        for k in g.IR_ROBOTS:
            for i in g.IR_USED:
                sid = model.sensor(f"robot{k}/ir_{i}").objid[0]
                assert model.site(sid).name == f"robot{k}/ir_{i}"
