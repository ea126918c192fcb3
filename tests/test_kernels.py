"""The compiled per-cycle kernels against the numpy reference functions they replace.

swarmjoco.kernels does, for the paper's team, the operations of swarmjoco.sensors, controller and
task in one pass per trial. On random states that include robots pressed together, IR rays that
start inside an obstacle (d = 0) or meet nothing, saturated microphones and every noise mode, each
kernel must give the reference's numbers to within TOL (on the machine the project runs on they
are the same bits; a CPU whose BLAS sums the CTRNN's products in another order may differ in the
last bits). The engine must give the same trials on both paths, behaviour descriptors included.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from swarmjoco import engine as en
from swarmjoco import geometry as g
from swarmjoco import kernels as kn
from swarmjoco import sensors as sn
from swarmjoco import task as tk
from swarmjoco.analysis.disruption import Disruption
from swarmjoco.benchmarks import engine as benchmark
from swarmjoco.controllers import ctrnn
from swarmjoco.team import PAPER
from swarmjoco.trials import Results, Trial

TOL = dict(rtol=1e-12, atol=1e-14)
SL = PAPER.noise_slices
IR_ADR = np.arange(6, 30).reshape(2, 12)  # where the rays sit in the synthetic sensordata
CONTACT_ADR = np.arange(6)
GENOTYPE = Path(__file__).parent / "data" / "long_seed1_gen89.json"
PAPER_RULES = kn.rules(tk.Task(tk.EVOLUTION))


def batch_rows(values: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """A mujoco.batch-like binding (nsim, k): a strided view with trial b's values in row ids[b]
    and NaN in the rows of no trial."""
    rows = np.full((ids.max() + 2, 2, values.shape[1]), np.nan)[:, 0]
    rows[ids] = values
    return rows


def trial_ids(n: int) -> np.ndarray:
    """Batch rows of n active trials: out of order and with gaps, as after some trials ended."""
    return np.random.default_rng(n).permutation(2 * n)[:n]


def random_state(rng: np.random.Generator, n: int) -> dict:
    """Poses, rays, contacts and speaker levels of n trials, with the edge cases in them."""
    pose = np.empty((n, 3, 3))
    pose[:, :, :2] = rng.uniform(-0.3, 0.3, (n, 3, 2))
    pressed = rng.random(n) < 0.4  # robots 0 and 1 closer than 2R: one inside the other's body
    pose[pressed, 1, :2] = pose[pressed, 0, :2] + rng.uniform(-0.06, 0.06, (pressed.sum(), 2))
    pose[:, :, 2] = rng.uniform(-10.0, 10.0, (n, 3))
    sd = np.zeros((n, 50))
    sd[:, CONTACT_ADR] = rng.random((n, 6)) < 0.3
    rays = rng.uniform(-0.02, 0.2, (n, 24))
    rays[rng.random((n, 24)) < 0.2] = -1.0  # nothing hit
    rays[rng.random((n, 24)) < 0.2] = 0.0  # the surface is behind the perimeter: d = 0
    sd[:, IR_ADR.ravel()] = rays
    eta = rng.uniform(0.0, 1.0, (n, 3))
    eta[rng.random((n, 3)) < 0.3] = 1.0
    return {
        "pose": pose,
        "sd": sd,
        "eta": eta,
        "light_xy": rng.uniform(-1.0, 1.0, (n, 2)),
        # the engine's draws in [0, 1) (Generator.random); U(-0.1, 0.1) is -0.1 + 0.2 x
        "draws": rng.random((n, 4, PAPER.noise_per_cycle)),
        "genes": rng.uniform(size=(n, ctrnn.N_GENES)),
        "y": rng.normal(scale=3.0, size=(n, 3, ctrnn.N_NEURONS)),
    }


def reference_cycle(st: dict, k: int, noise_on: bool, mode: str) -> dict:
    """Steps (1)-(3) of a cycle with the numpy functions, as the engine's numpy path does them."""
    n = len(st["pose"])
    u = -0.1 + 0.2 * st["draws"][:, k]
    net = ctrnn.decode(st["genes"])
    ir = sn.ir_readings(st["sd"][:, IR_ADR])
    mics, al_points, al_axes = sn.sensor_points(st["pose"])
    light = sn.light_readings_at(al_points, al_axes, st["light_xy"])
    s_self, s_nonself = sn.sound_components(st["pose"], st["eta"], mics=mics)
    sound = sn.sound_readings(s_self, s_nonself)
    if noise_on:
        ir = np.clip(sn.apply_noise(ir, u[:, SL["ir"]].reshape(n, 2, 12), mode), 0.0, 1.0)
        light = np.clip(sn.apply_noise(light, u[:, SL["light"]], mode), 0.0, 1.0)
        sound = np.clip(sn.apply_noise(sound, u[:, SL["sound"]].reshape(n, 3, 2), mode), 0, 1)
    inputs = sn.network_inputs(ir, light, sound)
    y = ctrnn.ctrnn_step(st["y"], inputs, net)
    wheels, eta = ctrnn.motor_outputs(y, net)
    if noise_on:
        wheels = wheels * (1.0 + u[:, SL["wheel"]].reshape(n, 3, 2))
    vel = sn.wheel_velocity(wheels, st["pose"][..., 2])
    if noise_on:
        vel = vel * (1.0 + u[:, SL["displacement"]].reshape(n, 3, 3))
    edge = {
        "saturated": sn.sound_readings(s_self, s_nonself) == 1.0,
        "ir_at_zero": sn.ir_readings(st["sd"][:, IR_ADR]) == 1.0,
        "ir_nothing": sn.ir_readings(st["sd"][:, IR_ADR]) == 0.0,
    }
    return {"inputs": inputs, "y": y, "eta": eta, "qvel": vel.reshape(n, 9), **edge}


def kernel_cycle(st: dict, k: int, noise_on: bool, mode: str) -> dict:
    n = len(st["pose"])
    net = ctrnn.decode(st["genes"])
    y = st["y"].copy()
    e = np.exp(-(y + net.bias[:, None, :]))
    inputs = np.empty((n, 3, 6))
    neg = np.empty((n, 3, 14))
    # with the noise off, a (1, 1, D) array that must not be read
    draws = st["draws"] if noise_on else np.full((1, 1, PAPER.noise_per_cycle), np.nan)
    ids = trial_ids(n)
    sd = np.ascontiguousarray(batch_rows(st["sd"], ids))  # the batch's sensordata is contiguous
    kn.sense_and_update(
        st["pose"], sd, ids, IR_ADR, st["light_xy"], st["eta"], draws, k,
        kn.NOISE_MODES[mode] if noise_on else kn.NOISE_OFF, SL["ir"].start, SL["light"].start,
        SL["sound"].start, g.IR_RANGE, y, e, net.w_sensory_inter, net.w_inter_inter,
        net.w_inter_output, net.tau, net.bias, net.gain, inputs, neg, kn.CONSTANTS,
    )  # fmt: skip
    np.exp(neg, out=neg)
    # the batch's qvel and ctrl, written at rows ids
    qvel = batch_rows(np.full((n, 9), np.nan), ids)
    ctrl = batch_rows(np.full((n, 3), np.nan), ids)
    eta = np.empty((n, 3))
    eta_sum = np.full((n, 3), 0.25)
    kn.act(
        neg, st["pose"], draws, k, noise_on, SL["wheel"].start, SL["displacement"].start,
        ids, np.array([2, 0, 1]), qvel, ctrl, eta, eta_sum, kn.CONSTANTS,
    )  # fmt: skip
    return {
        "inputs": inputs,
        "y": y,
        "eta": eta,
        "qvel": qvel[ids],
        "ctrl": ctrl[ids][:, [2, 0, 1]],
        "eta_sum": eta_sum,
    }


@pytest.mark.parametrize("n", [1, 5, 200])
@pytest.mark.parametrize(
    "noise_on, mode", [(True, "multiplicative"), (True, "additive"), (False, "multiplicative")]
)
def test_sensing_network_and_drive_match_the_reference(n, noise_on, mode):
    st = random_state(np.random.default_rng(n), n)
    ref = reference_cycle(st, 2, noise_on, mode)
    got = kernel_cycle(st, 2, noise_on, mode)
    for key in ("inputs", "y", "eta", "qvel"):
        np.testing.assert_allclose(got[key], ref[key], **TOL, err_msg=key)
    np.testing.assert_allclose(got["ctrl"], ref["eta"], **TOL)
    np.testing.assert_allclose(got["eta_sum"], 0.25 + ref["eta"], **TOL)
    if n == 200:  # the edge cases are in the sample
        assert ref["saturated"].any() and ref["ir_at_zero"].any() and ref["ir_nothing"].any()


def test_ir_at_zero_distance_and_a_saturated_microphone_by_hand():
    # R_IR 0's first three rays start inside an obstacle (d = 0): each reads 1, N1 = 1; its
    # next three meet nothing (N2 = 0); the next three see a surface 0.065 m away: 1 - 0.5 each.
    st = random_state(np.random.default_rng(0), 1)
    st["sd"][0, IR_ADR[0]] = [0.0, 0.005, g.IR_SITE_INSET, -1, -1, -1] + [0.075] * 6
    st["eta"][0] = [1.0, 0.0, 0.0]  # robot 0 hears itself at 1: saturated whatever it hears
    got = kernel_cycle(st, 0, False, "multiplicative")
    assert got["inputs"][0, 0, :2].tolist() == [1.0, 0.0]
    assert got["inputs"][0, 0, 2] == pytest.approx(0.5, abs=1e-12)
    assert got["inputs"][0, 0, 4:].tolist() == [1.0, 1.0]


def reference_bookkeeping(st: dict, cfg: tk.TaskConfig, t: int) -> dict:
    tracker = tk.FitnessTracker(st["c0"].copy(), form=cfg.dispersal)
    tracker.best, tracker.gain_sum = st["best"].copy(), st["gain_sum"].copy()
    contact = st["sd"][:, CONTACT_ADR] > 0
    wall_on, robot_on = tk.collision_onsets(contact, st["prev"], 3)
    collisions = st["C"] + wall_on + 2 * robot_on
    xy = st["pose"][:, :, :2]
    centroid = tracker.update(xy)
    dist_light = tk.norm2(centroid - st["light_xy"])
    # the behaviour descriptors' terms, as the engine's numpy path (BatchRun.describe) adds them
    first_leg = st["first_leg"].copy()
    np.copyto(first_leg, tk.leg_of(centroid), where=first_leg == tk.NO_LEG)
    lead = tk.al_ahead(xy, centroid, st["light_xy"], dist_light, (0, 1), (2,))
    return {
        "first_leg": first_leg,
        "cohesive": st["cohesive"] + (tracker.dispersal == 0.0),
        "ahead_sum": st["ahead_sum"] + lead,
        "contact": contact,
        "C": collisions,
        "n_wall": st["n_wall"] + wall_on,
        "n_robot": st["n_robot"] + robot_on,
        "centroid": centroid,
        "dist_light": dist_light,
        "best": tracker.best,
        "gain_sum": tracker.gain_sum,
        "dispersal": tracker.dispersal,
        "end": tk.end_causes(cfg, t, collisions, dist_light, robot_on),
    }


def kernel_bookkeeping(st: dict, cfg: tk.TaskConfig, t: int) -> dict:
    n = len(st["pose"])
    rules = kn.rules(tk.Task(cfg))  # the task's end-rule and fitness numbers, as the engine's
    keys = ("prev", "best", "C", "n_wall", "n_robot", "gain_sum", "first_leg", "cohesive",
            "ahead_sum")  # fmt: skip
    out = {k: st[k].copy() for k in keys}
    centroid, f = np.empty((n, 2)), [np.empty(n) for _ in range(4)]
    end = np.empty(n, dtype=np.int64)
    ids = trial_ids(n)
    qpos = batch_rows(st["pose"].reshape(n, 9), ids)
    sd = np.ascontiguousarray(batch_rows(st["sd"], ids))
    pose = np.empty((n, 3, 3))
    spread = kn.bookkeeping(
        qpos, sd, ids, CONTACT_ADR, out["prev"], st["c0"], out["best"], st["light_xy"],
        out["C"], out["n_wall"], out["n_robot"], t, int(cfg.mode == "postevaluation"),
        cfg.early_end, t >= cfg.cycles, centroid, *f, end, pose, out["first_leg"],
        out["cohesive"], out["ahead_sum"], kn.CONSTANTS, rules, kn.END_CODES, kn.LEG_CODES,
    )  # fmt: skip
    assert np.array_equal(pose, st["pose"])
    dist_light, gain, dispersal, s_rho = f
    assert spread == np.count_nonzero(dispersal > 0)
    form = kn.DISPERSAL_FORMS[cfg.dispersal]
    kn.add_gains(out["gain_sum"], gain, np.tanh(s_rho), form, spread, rules)
    out.update(centroid=centroid, dist_light=dist_light, dispersal=dispersal, end=end)
    out["contact"] = out.pop("prev")
    return out


CONFIGS = {
    "evolution": tk.TaskConfig(cycles=100),
    "linear": tk.TaskConfig(cycles=100, dispersal="linear"),
    "no-early-end": tk.TaskConfig(cycles=100, early_end=False),
    "postevaluation": tk.postevaluation_config(cycles=100),
    "post-2-allowed": tk.postevaluation_config(cycles=100, collisions_allowed=2),
    "c_max-2": tk.TaskConfig(cycles=100, max_collisions=2),
    "c_max-7": tk.TaskConfig(cycles=100, max_collisions=7),
}


def bookkeeping_state(t: int, n: int = 300) -> dict:
    """The state of n trials before step (5) of cycle t: groups cohesive and dispersed, a
    quarter at the light, C from 0 to 5 so far, contacts that begin and that last."""
    rng = np.random.default_rng(t)
    st = random_state(rng, n)
    st["pose"][:, :, :2] *= rng.uniform(0.2, 5.0, (n, 1, 1))  # cohesive and dispersed groups
    st["light_xy"][: n // 4] = st["pose"][: n // 4, :, :2].mean(axis=1) + 0.05  # at the light
    st.update(
        prev=rng.random((n, 6)) < 0.5,
        c0=rng.uniform(-0.1, 0.1, (n, 2)),
        best=rng.uniform(0.0, 0.5, n),
        gain_sum=rng.uniform(0.0, 10.0, n),
        C=rng.integers(0, 6, n).astype(float),
        **descriptors_so_far(rng, n),
    )
    st["n_wall"], st["n_robot"] = st["C"].copy(), np.zeros(n)
    return st


@pytest.mark.parametrize("name", list(CONFIGS))
@pytest.mark.parametrize("t", [50, 100])
def test_onsets_fitness_terms_and_end_rules_match_the_reference(name, t):
    cfg = CONFIGS[name]
    st = bookkeeping_state(t)
    ref = reference_bookkeeping(st, cfg, t)
    got = kernel_bookkeeping(st, cfg, t)
    for key in ("contact", "C", "n_wall", "n_robot", "end", "first_leg", "cohesive"):
        np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
    for key in ("centroid", "dist_light", "best", "gain_sum", "dispersal", "ahead_sum"):
        np.testing.assert_allclose(got[key], ref[key], **TOL, err_msg=key)
    assert (ref["dispersal"] > 0).any() and (ref["dispersal"] == 0).any()
    if cfg.early_end:  # trials that go on and trials that end, for more than one cause
        assert len(set(ref["end"].tolist())) >= 3


def test_the_comparisons_meet_every_end_cause_and_c_max_decides():
    # the states above, before the last cycle (t = 100) and before one in the middle (t = 50),
    # end trials for each of the eight causes of task.END_NAMES under the configs compared
    seen = set()
    for t in (50, 100):
        st = bookkeeping_state(t)
        for cfg in CONFIGS.values():
            seen |= set(reference_bookkeeping(st, cfg, t)["end"].tolist())
    assert seen == set(tk.END_NAMES) | {-1}
    # c_max is the config's: the same trials end for collisions when C > 2, C > 4 or C > 7
    st = bookkeeping_state(50)
    C = reference_bookkeeping(st, CONFIGS["evolution"], 50)["C"]
    for name, c_max in (("c_max-2", 2), ("evolution", 4), ("c_max-7", 7)):
        end = kernel_bookkeeping(st, CONFIGS[name], 50)["end"]
        np.testing.assert_array_equal(end == tk.COLLISIONS, C > c_max, err_msg=name)
        assert (C == c_max).any() and (C > c_max).any()


def test_the_kernels_take_the_tasks_end_rule_and_fitness_numbers():
    # light reached at 0.10 m, lost at 1.50 m, c_max, collisions allowed, 100 cm per m
    assert PAPER_RULES.tolist() == [0.10, 1.50, 4.0, 0.0, 100.0]
    relaxed = tk.postevaluation_config(cycles=100, collisions_allowed=3, max_collisions=2)
    assert kn.rules(tk.Task(relaxed)).tolist() == [0.10, 1.50, 2.0, 3.0, 100.0]


def test_end_rules_by_hand():
    # three trials after cycle 10 of 100: C = 5 (too many), at 0.05 m from the light, and
    # 1.6 m from it; evolution ends them as collisions, light and lost
    n = 3
    pose = np.zeros((n, 3, 3))
    pose[:, :, 0] = [-0.2, 0.2, 0.0]  # centroid (0, 0), robots 0.2 m apart: S_t = 0
    light = np.array([[0.5, 0.0], [0.05, 0.0], [0.0, 1.6]])
    end = np.empty(n, dtype=np.int64)
    gain, gain_sum = np.empty(n), np.zeros(n)
    ids = np.arange(n)
    spread = kn.bookkeeping(
        batch_rows(pose.reshape(n, 9), ids), np.zeros((n + 1, 6)), ids, CONTACT_ADR,
        np.zeros((n, 6), dtype=bool), np.full((n, 2), -0.3), np.full(n, 0.1), light,
        np.array([5.0, 0.0, 0.0]), np.zeros(n), np.zeros(n), 10, kn.EVOLUTION, True, False,
        np.empty((n, 2)), np.empty(n), gain, np.empty(n), np.empty(n), end, np.empty((n, 3, 3)),
        np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n), kn.CONSTANTS, PAPER_RULES,
        kn.END_CODES, kn.LEG_CODES,
    )  # fmt: skip
    assert end.tolist() == [tk.COLLISIONS, tk.LIGHT, tk.LOST]
    # d_t = |(0, 0) - (-0.3, -0.3)| = 0.3 sqrt 2 beyond D = 0.1: 100 (0.3 sqrt 2 - 0.1) cm each
    kn.add_gains(gain_sum, gain, np.zeros(n), kn.INVERSE, spread, PAPER_RULES)
    np.testing.assert_allclose(gain_sum, 100.0 * (0.3 * np.sqrt(2.0) - 0.1), rtol=1e-14)


def kernel_ends(cfg: tk.TaskConfig, t: int, c_before, onsets, dist_light) -> list[int]:
    """The kernel's end causes after cycle t of groups whose centroid is dist_light (m) from the
    light, with C = c_before before the cycle and a contact beginning at the collision pairs
    `onsets` (one per trial; None: no contact)."""
    n = len(c_before)
    pose = np.zeros((n, 3, 3))
    pose[:, :, 0] = [-0.2, 0.2, 0.0]  # centroid (0, 0), robots 0.2 m apart
    sd = np.zeros((n + 1, 6))
    for b, pair in enumerate(onsets):
        if pair is not None:
            sd[b, pair] = 1.0
    light = np.stack([np.asarray(dist_light, dtype=float), np.zeros(n)], axis=-1)
    end = np.empty(n, dtype=np.int64)
    ids = np.arange(n)
    post = int(cfg.mode == "postevaluation")
    kn.bookkeeping(
        batch_rows(pose.reshape(n, 9), ids), sd, ids, CONTACT_ADR, np.zeros((n, 6), dtype=bool),
        np.zeros((n, 2)), np.zeros(n), light, np.asarray(c_before, dtype=float), np.zeros(n),
        np.zeros(n), t, post, cfg.early_end, t >= cfg.cycles, np.empty((n, 2)), np.empty(n),
        np.empty(n), np.empty(n), np.empty(n), end, np.empty((n, 3, 3)),
        np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n), kn.CONSTANTS,
        kn.rules(tk.Task(cfg)), kn.END_CODES, kn.LEG_CODES,
    )  # fmt: skip
    return end.tolist()


def test_a_smaller_c_max_and_the_postevaluation_causes_by_hand():
    # c_max = 2: C = 2 goes on, C = 2 + 1 wall onset = 3 ends the trial; the paper's c_max = 4
    # lets C = 3 go on
    c_max_2 = tk.TaskConfig(cycles=100, max_collisions=2)
    assert kernel_ends(c_max_2, 10, [2, 2], [None, 0], [0.5, 0.5]) == [-1, tk.COLLISIONS]
    assert kernel_ends(tk.EVOLUTION, 10, [2, 2], [None, 0], [0.5, 0.5]) == [-1, -1]
    # postevaluation allowing 1 collision, after its last cycle: C = 1 at 0.05 m from the light
    # succeeds; C = 0 + 2 (a robot-robot onset, pair 3) fails robot_robot, C = 1 + 1 (a wall
    # onset, pair 0) robot_wall, both at the light; C = 0 at 0.5 m times out; one cycle earlier
    # the last goes on
    post = tk.postevaluation_config(cycles=100, collisions_allowed=1)
    args = ([1, 0, 1, 0], [None, 3, 0, None], [0.05, 0.05, 0.05, 0.5])
    assert kernel_ends(post, 100, *args) == [tk.SUCCESS, tk.ROBOT_ROBOT, tk.ROBOT_WALL, tk.TIMEOUT]
    assert kernel_ends(post, 99, *args)[3] == -1


# ----------------------------------------------------------------------------------------------
# Behaviour descriptors (docs/model.md, Behaviour descriptors) in `bookkeeping`
def descriptors_so_far(rng: np.random.Generator, n: int) -> dict:
    """The descriptors' running terms before the cycle: a third of the trials already entered
    a leg (that first leg must stay), cycles with S_t = 0 and R_AL's summed lead so far."""
    first = np.where(rng.random(n) < 0.33, rng.choice([tk.LEFT_LEG, tk.RIGHT_LEG], n), tk.NO_LEG)
    return {
        "first_leg": first.astype(np.int64),
        "cohesive": rng.integers(0, 50, n).astype(float),
        "ahead_sum": rng.uniform(-5.0, 5.0, n),
    }


def ulps(v: float, k: int) -> float:
    """v moved k floats up (k > 0) or down (k < 0)."""
    for _ in range(abs(k)):
        v = float(np.nextafter(v, np.inf if k > 0 else -np.inf))
    return v


# the legs' boundaries: (axis, its value, the other coordinate, the leg past it, -1 if the leg
# is below the value, +1 above)
EDGES = [
    (0, -g.LEG_INNER_X, -0.5, tk.LEFT_LEG, -1),  # x < -0.40
    (0, g.LEG_INNER_X, -0.5, tk.RIGHT_LEG, 1),  # x > 0.40
    (1, -g.CORRIDOR_Y, -0.6, tk.LEFT_LEG, -1),  # y < -0.25
    (1, -g.CORRIDOR_Y, 0.6, tk.RIGHT_LEG, -1),
]


def descriptor_state(rng: np.random.Generator) -> tuple[dict, np.ndarray, np.ndarray]:
    """Groups whose centroids are in either leg, in the corridor, over the inner block, on the
    legs' boundaries and one float past them; cohesive and dispersed; R_AL ahead and behind.

    Returns the state (rows shuffled), the rows of the boundary groups and their EDGES index.
    """
    regions = [  # (x range, y range) of random centroids, 2 cm inside the region
        ((-0.88, -0.42), (-0.78, -0.27)),  # left leg
        ((0.42, 0.88), (-0.78, -0.27)),  # right leg
        ((-0.88, 0.88), (-0.23, 0.23)),  # corridor
        ((-0.38, 0.38), (-0.78, -0.27)),  # over the inner block
    ]
    xy = []
    for (x0, x1), (y0, y1) in regions:
        for _ in range(30):
            scale = rng.choice([0.04, 0.3])  # S_t = 0 (closer than rho) or > 0
            off = rng.uniform(-scale, scale, (3, 2))
            off -= off.mean(axis=0)
            xy.append([rng.uniform(x0, x1), rng.uniform(y0, y1)] + off)
    edge_rows, edge_of = [], []
    for e, (axis, v, other, _, _) in enumerate(EDGES):
        for k in range(-3, 4):  # all three robots k floats from the boundary
            for scale in (0.04, 0.3):
                p = np.empty((3, 2))
                p[:, axis] = ulps(v, k)
                free = rng.uniform(-scale, scale, 3)
                p[:, 1 - axis] = other + free - free.mean()
                edge_rows.append(len(xy))
                edge_of.append(e)
                xy.append(p)
    n = len(xy)
    pose = np.zeros((n, 3, 3))
    pose[:, :, :2] = xy
    pose[:, :, 2] = rng.uniform(-np.pi, np.pi, (n, 3))
    # the light in any direction from the centroid (R_AL ahead or behind); one group on it
    ang = rng.uniform(-np.pi, np.pi, n)
    light = pose[:, :, :2].mean(axis=1) + rng.uniform(0.05, 1.5, (n, 1)) * np.stack(
        [np.cos(ang), np.sin(ang)], axis=-1
    )
    light[0] = pose[0, :, :2].mean(axis=0)  # distance 0: the lead's 1e-12 floor
    order = rng.permutation(n)
    st = {
        "pose": pose[order],
        "light_xy": light[order],
        "sd": np.zeros((n, 50)),
        "prev": np.zeros((n, 6), dtype=bool),
        "c0": rng.uniform(-0.1, 0.1, (n, 2)),
        "best": rng.uniform(0.0, 0.5, n),
        "gain_sum": np.zeros(n),
        "C": np.zeros(n),
        "n_wall": np.zeros(n),
        "n_robot": np.zeros(n),
        **descriptors_so_far(rng, n),
    }
    where = np.argsort(order)  # the shuffled row of each original row
    return st, where[edge_rows], np.array(edge_of)


@pytest.mark.parametrize("seed", [0, 1])
def test_descriptors_match_leg_of_al_ahead_and_the_cohesive_count(seed):
    st, edge_rows, edge_of = descriptor_state(np.random.default_rng(seed))
    ref = reference_bookkeeping(st, CONFIGS["evolution"], 50)
    got = kernel_bookkeeping(st, CONFIGS["evolution"], 50)
    np.testing.assert_array_equal(got["first_leg"], ref["first_leg"])
    np.testing.assert_array_equal(got["cohesive"], ref["cohesive"])
    np.testing.assert_allclose(got["ahead_sum"], ref["ahead_sum"], **TOL)
    # the sample has what it claims: every leg code newly set, and kept where already set
    legs = tk.leg_of(ref["centroid"])
    fresh = st["first_leg"] == tk.NO_LEG
    assert {tk.NO_LEG, tk.LEFT_LEG, tk.RIGHT_LEG} <= set(legs[fresh].tolist())
    assert (legs[~fresh] != st["first_leg"][~fresh]).any()
    np.testing.assert_array_equal(got["first_leg"][~fresh], st["first_leg"][~fresh])
    # centroids a few floats either side of each boundary (x = +-0.40 itself is the mean of no
    # three floats; y = -0.25 is): the leg only strictly past it, no leg on it
    c, leg, kept = ref["centroid"][edge_rows], got["first_leg"][edge_rows], fresh[edge_rows]
    for e, (axis, v, _, past, side) in enumerate(EDGES):
        rows = (edge_of == e) & kept
        at = c[rows, axis]
        beyond = side * at > side * v
        assert np.abs(at - v).max() < 1e-15 and beyond.any() and not beyond.all()
        np.testing.assert_array_equal(leg[rows], np.where(beyond, past, tk.NO_LEG))
    on = (c[:, 1] == -g.CORRIDOR_Y) & kept
    assert on.any() and (leg[on] == tk.NO_LEG).all()
    # cohesive and dispersed groups; R_AL ahead of and behind the R_IR; a group on the light
    lead = got["ahead_sum"] - st["ahead_sum"]
    assert (ref["dispersal"] == 0).any() and (ref["dispersal"] > 0).any()
    assert (lead > 0).any() and (lead < 0).any()
    assert ref["dist_light"].min() == 0.0 and np.isfinite(lead).all()


def test_descriptors_by_hand():
    # R_IR at (0, +-0.1): R_AL 0.3 m ahead of them towards a light at (1, 0) (centroid (0.1, 0),
    # lead 0.3 * 0.9 / 0.9), 0.3 m behind (lead -0.3), 0.15 m ahead with every side under rho
    # (0.2, 0.18, 0.18 m: S_t = 0, lead 0.15); a fourth group in the left leg, centroid
    # (-0.55, -0.5), R_AL beside the R_IR, light straight below it (lead 0)
    n = 4
    pose = np.zeros((n, 3, 3))
    pose[:3, :2, :2] = [[0.0, 0.1], [0.0, -0.1]]
    pose[:3, 2, 0] = [0.3, -0.3, 0.15]
    pose[3, :, :2] = [[-0.6, -0.4], [-0.6, -0.6], [-0.45, -0.5]]
    light = np.array([[1.0, 0.0]] * 3 + [[-0.55, -0.9]])
    first_leg, cohesive, ahead_sum = np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n)
    ids = np.arange(n)
    kn.bookkeeping(
        batch_rows(pose.reshape(n, 9), ids), np.zeros((n + 1, 6)), ids, CONTACT_ADR,
        np.zeros((n, 6), dtype=bool), np.zeros((n, 2)), np.zeros(n), light, np.zeros(n),
        np.zeros(n), np.zeros(n), 1, kn.EVOLUTION, True, False, np.empty((n, 2)),
        np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n, dtype=np.int64),
        np.empty((n, 3, 3)), first_leg, cohesive, ahead_sum, kn.CONSTANTS, PAPER_RULES,
        kn.END_CODES, kn.LEG_CODES,
    )  # fmt: skip
    assert first_leg.tolist() == [tk.NO_LEG, tk.NO_LEG, tk.NO_LEG, tk.LEFT_LEG]
    # group 4: sides 0.2, 0.18, 0.18 m as well
    assert cohesive.tolist() == [0.0, 0.0, 1.0, 1.0]
    np.testing.assert_allclose(ahead_sum, [0.3, -0.3, 0.15, 0.0], rtol=1e-12, atol=1e-15)


# ----------------------------------------------------------------------------------------------
# The engine on both paths
def _results_close(a: Results, b: Results) -> None:
    """Counts, codes, P and K equal; fitness and the other real numbers within rtol 1e-9."""
    exact = {"end", "cycles", "collisions", "robot_wall", "robot_robot", "P", "K"}
    for k in Results.__dataclass_fields__:
        x, y = np.asarray(getattr(a, k)), np.asarray(getattr(b, k))
        if k in exact or x.dtype.kind in "iub":
            np.testing.assert_array_equal(x, y, err_msg=k)
        else:
            np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12, equal_nan=True, err_msg=k)


@pytest.fixture()
def counted_kernel(monkeypatch):
    calls = []
    inner = kn.sense_and_update

    def counting(*args):
        calls.append(len(args[0]))
        return inner(*args)

    monkeypatch.setattr(kn, "sense_and_update", counting)
    return calls


@pytest.mark.parametrize(
    "cfg",
    [
        tk.TaskConfig(cycles=300),
        tk.TaskConfig(cycles=150, noise_mode="additive", dispersal="linear"),
        tk.postevaluation_config(cycles=300, collisions_allowed=1),
        tk.TaskConfig(cycles=200, noise=False, early_end=False),
        tk.TaskConfig(cycles=300, max_collisions=1),
    ],
    ids=["evolution", "additive-linear", "postevaluation", "noise-off", "c_max-1"],
)
def test_the_engine_gives_the_same_trials_on_both_paths(cfg, counted_kernel):
    genes = np.random.default_rng(5).uniform(size=(6, ctrnn.N_GENES))
    trials = en.genotype_trials(6, [21, 22, 23, 24])
    trials += [Trial(g_, "LR"[g_ % 2], 40 + g_, start=g_) for g_ in range(6)]
    numpy_path = en.Engine(kernels=False).run(genes, trials, cfg)
    assert not counted_kernel
    kernel_path = en.Engine(kernels=True).run(genes, trials, cfg)
    assert counted_kernel and counted_kernel[0] == len(trials)
    _results_close(kernel_path, numpy_path)


def test_the_engines_descriptors_are_the_same_on_both_paths(counted_kernel):
    # a long-evolved genotype's groups over 600 cycles: some stay cohesive throughout and some
    # not, R_AL ahead in some and behind in others (a leg is entered only later in a trial: the
    # kernel's leg rule is checked above)
    genes = np.array(json.loads(GENOTYPE.read_text())["genes"])[None]
    trials = [Trial(0, env, seed) for env, seed in (("L", 31), ("L", 35), ("R", 36), ("R", 39))]
    trials.append(Trial(0, "R", 37))
    cfg = tk.TaskConfig(cycles=600)
    numpy_path = en.Engine(kernels=False).run(genes, trials, cfg)
    assert not counted_kernel
    kernel_path = en.Engine(kernels=True).run(genes, trials, cfg)
    assert counted_kernel
    np.testing.assert_array_equal(kernel_path.first_leg, numpy_path.first_leg)
    for k in ("cohesive_share", "al_ahead"):
        np.testing.assert_allclose(getattr(kernel_path, k), getattr(numpy_path, k), rtol=1e-9)
    share, ahead = numpy_path.cohesive_share, numpy_path.al_ahead
    assert ((share > 0) & (share < 1)).any() and (share == 1).any()
    assert (ahead > 0).any() and (ahead < 0).any()


def test_kernel_trials_do_not_depend_on_the_batch(counted_kernel):
    genes = np.random.default_rng(8).uniform(size=(4, ctrnn.N_GENES))
    target = Trial(2, "R", 777)
    others = [Trial(i % 4, "LR"[i % 2], 1000 + i) for i in range(30)]
    engine = en.Engine(kernels=True)
    cfg = tk.TaskConfig(cycles=250)
    alone = engine.run(genes, [target], cfg)
    together = engine.run(genes, others[:11] + [target] + others[11:], cfg)
    for k in Results.__dataclass_fields__:
        assert (
            np.asarray(getattr(alone, k)[0]).tobytes()
            == np.asarray(getattr(together, k)[11]).tobytes()
        ), k


def test_other_teams_disruptions_and_observers_take_the_numpy_path(counted_kernel):
    genes = np.random.default_rng(2).uniform(size=(1, ctrnn.N_GENES))
    trials = [Trial(0, "L", 3)]
    engine = en.Engine(kernels=True)
    engine.run(genes, trials, tk.TaskConfig(cycles=20, team=("IR", "IR", "IR", "AL")))
    disruption = Disruption("A", alpha_deg=36.0, from_cycle=1)
    engine.run(genes, trials, tk.TaskConfig(cycles=20), perturbation=disruption)
    engine.run(genes, trials, tk.TaskConfig(cycles=20), observer=lambda t, info: None)
    assert not counted_kernel


@pytest.mark.slow
def test_bench_reports_the_kernels_compile_time_apart_and_runs_the_numpy_path():
    tiny = dict(genotypes=1, trials_per_genotype=2, cycles=5, workers=1, naive_trials=1,
                naive_cycles=2, repeats=1)  # fmt: skip
    out = benchmark.run(**tiny, kernels=False)
    assert out["workload"]["engine"] == "numpy"
    assert out["kernels"]["compile_seconds_empty_cache"] > 0
    assert len(out["kernels"]["first_call_seconds_per_worker"]) == 1


def test_a_perturbation_that_changes_nothing_keeps_the_kernel_path(counted_kernel):
    # a zero disruption starts no hooks: the paper's path, on the kernels, with the same bytes
    genes = np.random.default_rng(2).uniform(size=(1, ctrnn.N_GENES))
    trials = [Trial(0, "L", 3), Trial(0, "R", 4)]
    cfg = tk.TaskConfig(cycles=150)
    engine = en.Engine(kernels=True)
    plain = engine.run(genes, trials, cfg)
    calls = len(counted_kernel)
    zero = engine.run(genes, trials, cfg, perturbation=Disruption("B", alpha_deg=0.0))
    assert len(counted_kernel) == 2 * calls > 0
    for k in Results.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(zero, k), getattr(plain, k))
