"""The batched engine (mujoco.batch) and the single-MjData path (SwarmPhysics) run the same trial.

Every physics test goes through `SwarmPhysics` (MuJoCo's user sensors filled by the sensor
callback inside mj_step/mj_forward) while the product runs on the engine (a batch of MjData,
sensors disabled in the step, light and sound computed from the poses). Here one loop written
against `SwarmPhysics` and the paper's cycle order (docs/model.md, Drive) runs the trials of an
engine batch one by one and must give, cycle by cycle, the same poses, readings, collisions and
fitness within 1e-9, over 600 cycles that include robot-wall and robot-robot contacts; and the
single-trial tools (trace.trace_trial, which view and record use) must give that loop's readings
and trajectory, noise off and on (the loop drawing the trial's noise stream as the engine does),
to the goldens' tolerance.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from golden import ATOL, RTOL

from swarmjoco import engine as en
from swarmjoco import geometry as g
from swarmjoco import sensors as sn
from swarmjoco import task as tk
from swarmjoco.controllers import ctrnn
from swarmjoco.physics import SwarmPhysics
from swarmjoco.scripted import fitness_from_path
from swarmjoco.team import PAPER
from swarmjoco.trace import trace_trial
from swarmjoco.trials import Trial, start_pose, trial_streams

CYCLES = 600
TOL = 1e-9
# noise off: the two paths then draw nothing but the start, from the same trial stream
CONFIG = tk.TaskConfig(cycles=CYCLES, noise=False, early_end=False)
TRIALS = [Trial(0, "L", 11), Trial(0, "R", 12), Trial(0, "L", 13, start=4)]
NOISE_BLOCK = 100  # cycles of noise the engine draws at once (the stream is the same for any)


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


def physics_run(trial: Trial, config: tk.TaskConfig = CONFIG):
    """The trial on one MjData: sensors from SwarmPhysics' readers, the cycle order by hand.

    With noise on, the draws of cycle t are row t - 1 of the trial's noise stream read as
    U(-0.1, 0.1) (docs/model.md, Noise and Randomness), laid out as PAPER.noise_slices: the IR,
    light and sound readings, then the wheel speeds and the displacement."""
    start_rng, noise_rng, _ = trial_streams(trial.seed)
    pose0 = start_pose(trial, start_rng)
    phys = SwarmPhysics(trial.env)
    phys.reset(pose0)
    net = ctrnn.decode(genes()[None])
    y = np.zeros((1, 3, ctrnn.N_NEURONS))
    sl, mode = PAPER.noise_slices, config.noise_mode
    rows, path = [], [pose0[:, :2]]
    for t in range(1, config.cycles + 1):
        if config.noise and (t - 1) % NOISE_BLOCK == 0:
            draws = noise_rng.random((NOISE_BLOCK, PAPER.noise_per_cycle)) * 0.2 + -0.1
        pose = phys.pose()
        ir, light, sound = phys.ir_readings(), phys.light(), phys.sound()
        s_self, s_nonself = phys.sound_components()
        if config.noise:
            u = draws[(t - 1) % NOISE_BLOCK]
            ir = np.clip(sn.apply_noise(ir, u[sl["ir"]].reshape(2, 12), mode), 0.0, 1.0)
            light = np.clip(sn.apply_noise(light, u[sl["light"]], mode), 0.0, 1.0)
            sound = np.clip(sn.apply_noise(sound, u[sl["sound"]].reshape(3, 2), mode), 0.0, 1.0)
        inputs = sn.network_inputs(ir[None], light[None], sound[None])
        y = ctrnn.ctrnn_step(y, inputs, net)
        wheels, eta = ctrnn.motor_outputs(y, net)
        heard, counted = phys.eta(), phys.collisions
        drive, shift = wheels[0], None
        if config.noise:
            drive = drive * (1.0 + u[sl["wheel"]].reshape(3, 2))
            shift = u[sl["displacement"]].reshape(3, 3)
        phys.step(drive, eta=eta[0], displacement_noise=shift)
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
                "neurons": y[0],
                "wheels": wheels[0],
                "eta": eta[0],
                "pose_after": phys.pose(),
                "collisions": phys.collisions,
                "collisions_before": counted,
            }
        )
        path.append(phys.pose()[:, :2])
    parts = fitness_from_path(
        np.array(path), g.LIGHT_POSITIONS[trial.env], collisions=phys.collisions, config=config
    )
    return rows, parts, phys


@pytest.fixture(scope="module")
def runs():
    return engine_run(), [physics_run(t) for t in TRIALS]


def test_same_poses_readings_and_collisions_every_cycle(runs):
    (engine_rows, _), physics = runs
    keys = ("pose", "eta_heard", "ir", "light", "sound", "sound_self", "sound_nonself",
            "inputs", "neurons", "wheels", "eta", "pose_after", "collisions")  # fmt: skip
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


# the trace's per-cycle arrays and the loop's row keys they hold
TRACED = {"pose": "pose", "eta_heard": "eta_heard", "eta_emitted": "eta", "ir": "ir",
          "light": "light", "sound": "sound", "sound_self": "sound_self",
          "sound_nonself": "sound_nonself", "inputs": "inputs", "neurons": "neurons",
          "wheels": "wheels", "collisions": "collisions_before"}  # fmt: skip


@pytest.mark.parametrize("noise", [False, True], ids=["noise-off", "noise-on"])
def test_a_traced_trial_is_the_sensor_callback_path(noise):
    # 250 cycles of one trial from P8 in Env. R: what view and record show (trace_trial, on the
    # engine) against the loop on SwarmPhysics, whose light and sound are MuJoCo's user sensors
    config = tk.TaskConfig(cycles=250, noise=noise, early_end=False)
    trial = Trial(0, "R", 21, start=7)
    trace = trace_trial(genes(), trial, config)
    rows, parts, phys = physics_run(trial, config)
    assert trace.n_cycles == len(rows) == 250
    for key, row_key in TRACED.items():
        want = np.stack([np.asarray(r[row_key], dtype=float) for r in rows])
        np.testing.assert_allclose(getattr(trace, key), want, rtol=RTOL, atol=ATOL, err_msg=key)
    np.testing.assert_allclose(trace.end_pose, phys.pose(), rtol=RTOL, atol=ATOL)
    assert trace.end_collisions == phys.collisions == trace.result["parts"]["collisions"]
    for key in ("fitness", "gain_sum"):
        got = trace.result[key] if key == "fitness" else trace.result["parts"][key]
        assert got == pytest.approx(parts[key], rel=RTOL, abs=ATOL), key
    # the readings change from cycle to cycle, and the noise changes them
    assert np.ptp(trace.sound[:, :, 0]) > 0 and np.ptp(trace.ir) > 0 and np.ptp(trace.light) > 0
    if noise:
        quiet = trace_trial(genes(), trial, replace(config, noise=False))
        assert not np.allclose(quiet.inputs, trace.inputs)
