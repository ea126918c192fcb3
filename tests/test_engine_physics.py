"""The batched engine (mujoco.batch) and the single-MjData path (SwarmPhysics) run the same trial.

Every physics test goes through `SwarmPhysics` (MuJoCo's user sensors filled by the sensor
callback inside mj_step/mj_forward) while the product runs on the engine (a batch of MjData,
sensors disabled in the step, light and sound computed from the poses). Here one loop written
against `SwarmPhysics` and the paper's cycle order (docs/model.md, Drive) runs the trials of an
engine batch one by one and must give, cycle by cycle, the same poses, readings, collisions and
fitness within 1e-9, over 600 cycles that include robot-wall and robot-robot contacts.
"""

from __future__ import annotations

import numpy as np
import pytest

from swarmjoco import engine as en
from swarmjoco import geometry as g
from swarmjoco import sensors as sn
from swarmjoco import task as tk
from swarmjoco.controllers import ctrnn
from swarmjoco.physics import SwarmPhysics

CYCLES = 600
TOL = 1e-9
# noise off: the two paths then draw nothing but the start, from the same trial stream
CONFIG = tk.TaskConfig(cycles=CYCLES, noise=False, early_end=False)
TRIALS = [en.Trial(0, "L", 11), en.Trial(0, "R", 12), en.Trial(0, "L", 13, start=4)]


def genes() -> np.ndarray:
    """A genotype whose robots drive into the walls and each other within 600 cycles."""
    return np.random.default_rng(9).uniform(size=ctrnn.N_GENES)


def engine_run():
    rows = {i: [] for i in range(len(TRIALS))}

    def observe(cycle, info):
        for row, i in enumerate(info["trials"]):
            rows[int(i)].append({k: np.array(v[row]) for k, v in info.items() if k != "trials"})

    res = en.Engine().run(genes()[None], TRIALS, CONFIG, observer=observe)
    return rows, res


def physics_run(trial: en.Trial):
    """The trial on one MjData: sensors from SwarmPhysics' readers, the cycle order by hand."""
    start_rng, _, _ = en.trial_streams(trial.seed)
    pose0 = en.start_pose(trial, start_rng)
    phys = SwarmPhysics(trial.env)
    phys.reset(pose0)
    net = ctrnn.decode(genes()[None])
    y = np.zeros((1, 3, ctrnn.N_NEURONS))
    rows, path = [], [pose0[:, :2]]
    for _ in range(CYCLES):
        pose = phys.pose()
        ir, light, sound = phys.ir_readings(), phys.light(), phys.sound()
        s_self, s_nonself = phys.sound_components()
        inputs = sn.network_inputs(ir[None], light[None], sound[None])
        y = ctrnn.ctrnn_step(y, inputs, net)
        wheels, eta = ctrnn.motor_outputs(y, net)
        heard = phys.eta()
        phys.step(wheels[0], eta=eta[0])
        rows.append(
            {
                "pose": pose,
                "eta_heard": heard,
                "ir": ir,
                "light": light,
                "sound": sound,
                "sound_self": s_self,
                "sound_nonself": s_nonself,
                "inputs": inputs[0],
                "wheels": wheels[0],
                "eta": eta[0],
                "pose_after": phys.pose(),
                "collisions": phys.collisions,
            }
        )
        path.append(phys.pose()[:, :2])
    parts = tk.fitness_from_path(
        np.array(path), g.LIGHT_POSITIONS[trial.env], collisions=phys.collisions
    )
    return rows, parts, phys


@pytest.fixture(scope="module")
def runs():
    return engine_run(), [physics_run(t) for t in TRIALS]


def test_same_poses_readings_and_collisions_every_cycle(runs):
    (engine_rows, _), physics = runs
    keys = ("pose", "eta_heard", "ir", "light", "sound", "sound_self", "sound_nonself",
            "inputs", "wheels", "eta", "pose_after", "collisions")  # fmt: skip
    for i, (rows, _, _) in enumerate(physics):
        assert len(engine_rows[i]) == len(rows) == CYCLES
        for t, (a, b) in enumerate(zip(engine_rows[i], rows, strict=True), start=1):
            for k in keys:
                np.testing.assert_allclose(
                    a[k], b[k], rtol=0, atol=TOL, err_msg=f"trial {i} cycle {t} {k}"
                )


def test_same_fitness_and_parts(runs):
    (_, res), physics = runs
    for i, (_, parts, phys) in enumerate(physics):
        assert res.fitness[i] == pytest.approx(parts["fitness"], abs=TOL)
        assert res.gain_sum[i] == pytest.approx(parts["gain_sum"], abs=TOL)
        assert (res.P[i], res.K[i]) == (parts["P"], parts["K"])
        assert res.collisions[i] == phys.collisions
        assert (res.robot_wall[i], res.robot_robot[i]) == (phys.robot_wall, phys.robot_robot)


def test_the_trials_include_contacts(runs):
    (_, res), physics = runs
    assert res.robot_wall.sum() > 0, "the comparison should cover robot-wall contacts"
    assert res.robot_robot.sum() > 0, "the comparison should cover robot-robot contacts"
    assert all(r[-1]["pose"][:, :2].std() > 0 for r, _, _ in physics)
