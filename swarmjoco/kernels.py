"""The engine's per-cycle work for the paper's team, as compiled kernels (docs/performance.md).

The vectorised numpy functions of `swarmjoco.sensors`, `controller` and `task` are the model's
reference; these kernels do the same operations, element by element and in the same order, in one
pass per trial instead of one numpy pass per operation, for the paper's team (R_IR, R_AL and
sensors as in docs/model.md, Robots). What numpy computes with code of its own stays in numpy,
between the kernels: the exponentials of the sigmoids and the tanh of the dispersal factor (its
SIMD exp and tanh differ from libm's in the last bit). The weighted sums of the CTRNN are the
fused multiply-adds in source order that OpenBLAS's small matrix products do on this machine's
CPU; on another the two may differ in the last bits (tests/test_kernels.py checks them against
each other to a tight tolerance).

One control cycle (docs/model.md, Drive) is, for the active trials of a batch:

  `sense_and_update`  readings, noise, network inputs, the CTRNN step; writes -(y + beta)
  numpy exp           the sigmoids' exponentials
  `act`               wheel speeds and eta, wheel noise, joint velocities, displacement noise
  MuJoCo              step and sensor pass
  `bookkeeping`       collision onsets, centroid, distance gained, S_t / rho, end causes,
                      the behaviour descriptors' terms (first leg, S_t = 0, R_AL's lead)
  numpy tanh          the dispersal factor's tanh (only when some S_t > 0)
  `add_gains`         the fitness terms of the cycle

Every kernel is compiled once per machine and cached on disk (`cache=True`), so that worker
processes load it instead of compiling it again; `warm_up` compiles or loads all of them.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit
from numba.core import types
from numba.extending import intrinsic

from swarmjoco import geometry
from swarmjoco.controllers import ctrnn
from swarmjoco.sensors import NOISE_AMPLITUDE
from swarmjoco.task import (
    COLLISIONS,
    LEFT_LEG,
    LIGHT,
    LOST,
    NO_LEG,
    RIGHT_LEG,
    ROBOT_ROBOT,
    ROBOT_WALL,
    SUCCESS,
    TIME,
    TIMEOUT,
    Task,
)

NOISE_OFF, NOISE_MULTIPLICATIVE, NOISE_ADDITIVE = 0, 1, 2
NOISE_MODES = {"multiplicative": NOISE_MULTIPLICATIVE, "additive": NOISE_ADDITIVE}
EVOLUTION, POSTEVALUATION = 0, 1
INVERSE, LINEAR = 0, 1
DISPERSAL_FORMS = {"inverse": INVERSE, "linear": LINEAR}

# The kernels are written for the paper's team and network layout; they fail loudly if either
# changes rather than index the wrong robot or neuron.
_TEAM = (geometry.N_ROBOTS, tuple(geometry.IR_ROBOTS), geometry.AL_ROBOT, len(geometry.IR_USED))
if _TEAM != (3, (0, 1), 2, 12) or (
    ctrnn.N_NEURONS,
    ctrnn.SENSORY,
    ctrnn.INTER,
    ctrnn.OUTPUT,
) != (14, slice(0, 6), slice(6, 11), slice(11, 14)):
    raise ImportError("swarmjoco.kernels is written for the paper's team and 14-neuron CTRNN")

# The model's numbers reach the kernels as arguments, never as compiled-in globals: numba's disk
# cache would not notice a change in another module. Each is the Python float the reference
# functions compute with (the same roundings). The sensors' and drive's numbers are CONSTANTS;
# the task's (its end rules' and its fitness's) come from the task a run has (`rules`).
_CONSTANTS = (
    ("R", geometry.ROBOT_RADIUS),
    ("R2", geometry.ROBOT_RADIUS**2),
    ("shadow_slope", (1.0 - geometry.SHADOW_MIN) / 2.0),  # psi = 1 - 0.45 delta_sh / R
    ("inset", geometry.IR_SITE_INSET),
    ("light_range", geometry.LIGHT_RANGE),
    ("wheel_max", geometry.MAX_WHEEL_SPEED),
    ("wheel_span", 2.0 * geometry.MAX_WHEEL_SPEED),
    ("wheel_separation", geometry.WHEEL_SEPARATION),
    ("dt", geometry.CONTROL_DT),
    ("sinc_eps", float(np.finfo(float).eps)),  # np.sinc's stand-in for pi x = 0
    ("rho", geometry.RHO),
    ("mic_s1", float(geometry.MIC_ANGLES[0])),
    ("mic_s2", float(geometry.MIC_ANGLES[1])),
    ("al_1", float(geometry.AL_ANGLES[0])),
    ("al_2", float(geometry.AL_ANGLES[1])),
    ("noise_span", NOISE_AMPLITUDE - -NOISE_AMPLITUDE),  # high - low of U(low, high)
    ("noise_low", -NOISE_AMPLITUDE),
    ("corridor_y", geometry.CORRIDOR_Y),  # task.leg_of: a leg is below y = -0.25 m ...
    ("leg_inner_x", geometry.LEG_INNER_X),  # ... and beyond |x| = 0.40 m
)
(_R, _R2, _SHADOW, _INSET, _LRANGE, _WMAX, _WSPAN, _WSEP, _DT, _EPS, _RHO, _MIC1, _MIC2, _AL1,
 _AL2, _NSPAN, _NLOW, _CY, _LX) = range(len(_CONSTANTS))  # fmt: skip
CONSTANTS = np.array([v for _, v in _CONSTANTS])

# The numbers of a task's end rules and fitness (Task.rule_numbers), in the order kernels read them
_RULES = ("light_reached", "light_lost", "max_collisions", "collisions_allowed", "cm_per_m")
_REACHED, _LOST, _CMAX, _ALLOWED, _CM = range(len(_RULES))


def rules(task: Task) -> np.ndarray:
    """The end-rule and fitness numbers of a task (Task.rule_numbers) as the array
    `bookkeeping` and `add_gains` read."""
    numbers = task.rule_numbers()
    return np.array([numbers[name] for name in _RULES])


_PI = math.pi
# end causes, in task.END_NAMES codes
END_CODES = np.array(
    [LIGHT, LOST, COLLISIONS, TIME, SUCCESS, ROBOT_ROBOT, ROBOT_WALL,
     TIMEOUT], dtype=np.int64,
)  # fmt: skip
_E_LIGHT, _E_LOST, _E_COLL, _E_TIME, _E_SUCCESS, _E_RR, _E_RW, _E_TIMEOUT = range(8)
# leg codes, in task.LEG_NAMES codes
LEG_CODES = np.array([NO_LEG, LEFT_LEG, RIGHT_LEG], dtype=np.int64)
_L_NONE, _L_LEFT, _L_RIGHT = range(3)


@intrinsic
def _fma(typingctx, a, b, c):
    """a * b + c rounded once (LLVM's fma): how OpenBLAS accumulates a small matrix product."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@njit(cache=True, inline="always")
def _maximum(a, b):
    """np.maximum of two floats: NaN if either is NaN, else the larger (a when equal)."""
    return a if (a >= b or a != a) else b


@njit(cache=True, inline="always")
def _minimum(a, b):
    """np.minimum of two floats: NaN if either is NaN, else the smaller (a when equal)."""
    return a if (a <= b or a != a) else b


@njit(cache=True, inline="always")
def _clip01(x):
    """np.clip(x, 0, 1)."""
    return _minimum(_maximum(x, 0.0), 1.0)


@njit(cache=True, inline="always")
def _u(noise, b, k, j, constants):
    """Draw j of trial b's cycle row k as U(-0.1, 0.1): low + (high - low) x of a draw x in
    [0, 1), which is Generator.uniform's formula (the engine draws with Generator.random)."""
    return noise[b, k, j] * constants[_NSPAN] + constants[_NLOW]


@njit(cache=True, inline="always")
def _noisy(x, noise, b, k, j, mode, constants):
    """sensors.apply_noise with draw j, then the clip to [0, 1] the engine applies to every
    reading; x itself when the noise is off (no draw is read)."""
    if mode == NOISE_MULTIPLICATIVE:
        return _clip01(x * (1.0 + _u(noise, b, k, j, constants)))
    if mode == NOISE_ADDITIVE:
        return _clip01(x + _u(noise, b, k, j, constants))
    return x


@njit(cache=True, inline="always")
def _ir_inputs(sd, row, ir_adr, r, ir_range, noise, b, k, o_ir, noise_mode, constants, ir, inputs):
    """R_IR r's 12 readings (sensors.ir_readings) from the rays in sensordata row `row`, with
    noise and the clip, into `ir`; their groups N1..N4 (sensors.ir_inputs) into inputs[b, r]."""
    for s in range(12):
        ray = sd[row, ir_adr[r, s]]
        dist = _maximum(ray - constants[_INSET], 0.0)
        x = 1.0 - dist / ir_range if (ray >= 0.0 and dist < ir_range) else 0.0
        ir[s] = _noisy(x, noise, b, k, o_ir + 12 * r + s, noise_mode, constants)
    for q in range(4):
        inputs[b, r, q] = ((ir[3 * q] + ir[3 * q + 1]) + ir[3 * q + 2]) / 3.0


@njit(cache=True, inline="always")
def _microphones(pose, b, constants, mic):
    """Where every robot's S1 and S2 are (sensors.sensor_points): mic (3, 2, 2)."""
    for r in range(3):
        for s in range(2):
            phi = pose[b, r, 2] + (constants[_MIC1] if s == 0 else constants[_MIC2])
            mic[r, s, 0] = pose[b, r, 0] + constants[_R] * math.cos(phi)
            mic[r, s, 1] = pose[b, r, 1] + constants[_R] * math.sin(phi)


@njit(cache=True, inline="always")
def _light_inputs(pose, b, light_xy, noise, k, o_light, noise_mode, constants, inputs):
    """R_AL's AL1, AL2 (sensors.light_readings_at) with noise and the clip, into its inputs:
    N1 = N2 = AL1, N3 = N4 = AL2."""
    for s in range(2):
        phi = pose[b, 2, 2] + (constants[_AL1] if s == 0 else constants[_AL2])
        ax = math.cos(phi)
        ay = math.sin(phi)
        px = pose[b, 2, 0] + constants[_R] * ax
        py = pose[b, 2, 1] + constants[_R] * ay
        tx = light_xy[b, 0] - px
        ty = light_xy[b, 1] - py
        dist = math.sqrt(tx * tx + ty * ty)
        cos_phi = (ax * tx + ay * ty) / _maximum(dist, 1e-12)
        x = _clip01((1.0 - dist / constants[_LRANGE]) * _maximum(cos_phi, 0.0))
        x = _noisy(x, noise, b, k, o_light + s, noise_mode, constants)
        inputs[b, 2, 2 * s] = x
        inputs[b, 2, 2 * s + 1] = x


@njit(cache=True, inline="always")
def _sound_inputs(pose, b, mic, eta_prev, noise, k, o_sound, noise_mode, constants, delta, inputs):
    """Every robot's S1, S2 (Eq. 1-2: sensors.sound_components and sound_readings) from the eta
    of cycle t-1, with noise and the clip, into its inputs N5 = S2, N6 = S1; `delta` (3, 3):
    scratch for the centre distances."""
    for i in range(3):
        for j in range(3):
            rx = pose[b, j, 0] - pose[b, i, 0]
            ry = pose[b, j, 1] - pose[b, i, 1]
            delta[i, j] = math.sqrt(rx * rx + ry * ry)
    for i in range(3):
        for s in range(2):
            nonself = 0.0
            first = True
            for j in range(3):
                if j == i:
                    continue
                mx = pose[b, j, 0] - mic[i, s, 0]
                my = pose[b, j, 1] - mic[i, s, 1]
                delta_sen = math.sqrt(mx * mx + my * my)
                a = (delta[i, j] * delta[i, j] - constants[_R2]) / (delta_sen * delta_sen)
                delta_sh = 0.0 if a >= 1.0 else delta_sen * (1.0 - a)
                psi = 1.0 - constants[_SHADOW] * delta_sh / constants[_R]
                q = constants[_R] / delta_sen
                heard = (q * q * psi) * eta_prev[b, j]
                if first:
                    nonself = heard
                    first = False
                else:
                    nonself = nonself + heard
            x = _clip01(eta_prev[b, i] + nonself)
            # N5 = S2 (s = 1), N6 = S1 (s = 0)
            inputs[b, i, 5 - s] = _noisy(x, noise, b, k, o_sound + 2 * i + s, noise_mode, constants)


@njit(cache=True, inline="always")
def _ctrnn_step(b, inputs, y, e, w_si, w_ii, w_io, tau, bias, gain, dt, rate, drive, step, neg):
    """One forward-Euler step of trial b's three CTRNNs (controller.ctrnn_step): y[b] updated,
    neg[b] = -(y + beta) of the updated potentials; rate, drive, step: scratch."""
    gb = gain[b]
    for m in range(14):
        step[m] = dt / tau[b, m]
    for i in range(3):
        for m in range(11):  # the outputs' rates feed nothing
            rate[m] = 1.0 / (1.0 + e[b, i, m])
        for m in range(6):
            drive[m] = gb * inputs[b, i, m]
        for c in range(5):
            acc = 0.0
            for m in range(6):
                acc = _fma(rate[m], w_si[b, m, c], acc)
            acc2 = 0.0
            for m in range(5):
                acc2 = _fma(rate[6 + m], w_ii[b, m, c], acc2)
            drive[6 + c] = acc + acc2
        for c in range(3):
            acc = 0.0
            for m in range(5):
                acc = _fma(rate[6 + m], w_io[b, m, c], acc)
            drive[11 + c] = acc
        for m in range(14):
            ym = y[b, i, m]
            ym = ym + step[m] * (drive[m] - ym)
            y[b, i, m] = ym
            neg[b, i, m] = -(ym + bias[b, m])


@njit(cache=True)
def sense_and_update(
    pose,
    sd,
    ids,
    ir_adr,
    light_xy,
    eta_prev,
    noise,
    k,
    noise_mode,
    o_ir,
    o_light,
    o_sound,
    ir_range,
    y,
    e,
    w_si,
    w_ii,
    w_io,
    tau,
    bias,
    gain,
    inputs,
    neg,
    constants,
):
    """Steps (1)-(2) of a cycle for every trial: readings at `pose`, noise, inputs, CTRNN step.

    Args:
      pose: (n, 3, 3) poses at the start of the cycle; sd: the batch's sensordata (nsim, S)
        at that state, trial b's in row ids[b]; ir_adr: (2, 12) sensordata addresses of the
        R_IR rangefinders (Scene.ir_adr).
      light_xy: (n, 2); eta_prev: (n, 3) the eta of cycle t-1.
      noise: (n, K, D) the trials' draws in [0, 1) (Generator.random), row k this cycle's,
        used as U(-0.1, 0.1); noise_mode NOISE_* (NOISE_OFF: noise is never read);
        o_ir, o_light, o_sound: where those readings' draws start in a row (Layout.noise_slices).
      ir_range: m.
      y: (n, 3, 14) potentials, replaced by the updated ones; e: (n, 3, 14) exp(-(y + beta))
        of the potentials at the start of the cycle (the firing rates are 1 / (1 + e)).
      w_si, w_ii, w_io, tau, bias, gain: the trials' networks (controller.Network).
      inputs: (n, 3, 6) out: the sensory inputs. neg: (n, 3, 14) out: -(y + beta) of the
        updated potentials, whose exp is the next `e`.
      constants: CONSTANTS.
    """
    n = pose.shape[0]
    dt = constants[_DT]
    ir = np.empty(12)
    mic = np.empty((3, 2, 2))
    rate = np.empty(11)
    drive = np.empty(14)
    step = np.empty(14)
    delta = np.empty((3, 3))
    for b in range(n):
        for r in range(2):
            _ir_inputs(sd, ids[b], ir_adr, r, ir_range, noise, b, k, o_ir, noise_mode, constants,
                       ir, inputs)  # fmt: skip
        _microphones(pose, b, constants, mic)
        _light_inputs(pose, b, light_xy, noise, k, o_light, noise_mode, constants, inputs)
        _sound_inputs(
            pose, b, mic, eta_prev, noise, k, o_sound, noise_mode, constants, delta, inputs
        )
        _ctrnn_step(b, inputs, y, e, w_si, w_ii, w_io, tau, bias, gain, dt, rate, drive, step, neg)


@njit(cache=True)
def act(
    e, pose, noise, k, noise_on, o_wheel, o_disp, ids, speaker, qvel, ctrl, eta, eta_sum, constants
):
    """Step (3) of a cycle: wheel speeds and eta of the updated networks, into MuJoCo's inputs.

    Args:
      e: (n, 3, 14) exp(-(y + beta)) of the updated potentials (beta = 0 for N12, N13).
      pose: (n, 3, 3) poses at the start of the cycle (their headings turn the drive).
      noise, k, noise_on: the draws in [0, 1) and this cycle's row (read only if noise_on);
        o_wheel, o_disp: where the wheel and displacement draws start in a row.
      ids: (n,) batch simulations of the trials; speaker: (3,) ctrl index of each loudspeaker.
      qvel, ctrl: the batch's joint velocities (nsim, 9) and controls, written at rows `ids`
        (the robots' joints are the whole qvel, robot by robot).
      eta: (n, 3) out: this cycle's emitted intensities; eta_sum: (n, 3) += eta.
      constants: CONSTANTS.
    """
    n = e.shape[0]
    for b in range(n):
        row = ids[b]
        for i in range(3):
            # controller.motor_outputs
            left = -constants[_WMAX] + constants[_WSPAN] * (1.0 / (1.0 + e[b, i, 11]))
            right = -constants[_WMAX] + constants[_WSPAN] * (1.0 / (1.0 + e[b, i, 12]))
            et = 1.0 / (1.0 + e[b, i, 13])
            eta[b, i] = et
            eta_sum[b, i] = eta_sum[b, i] + et
            ctrl[row, speaker[i]] = et
            if noise_on:
                left = left * (1.0 + _u(noise, b, k, o_wheel + 2 * i, constants))
                right = right * (1.0 + _u(noise, b, k, o_wheel + 2 * i + 1, constants))
            # sensors.wheel_velocity (np.sinc(x) = sin(pi x) / (pi x), pi x = eps at x = 0)
            v = 0.5 * (left + right)
            w = (right - left) / constants[_WSEP]
            half = 0.5 * w * constants[_DT]
            x = _PI * (half / _PI)
            if x == 0.0:
                x = constants[_EPS]
            chord = v * (math.sin(x) / x)
            direction = pose[b, i, 2] + half
            vx = chord * math.cos(direction)
            vy = chord * math.sin(direction)
            if noise_on:
                vx = vx * (1.0 + _u(noise, b, k, o_disp + 3 * i, constants))
                vy = vy * (1.0 + _u(noise, b, k, o_disp + 3 * i + 1, constants))
                w = w * (1.0 + _u(noise, b, k, o_disp + 3 * i + 2, constants))
            qvel[row, 3 * i] = vx
            qvel[row, 3 * i + 1] = vy
            qvel[row, 3 * i + 2] = w


@njit(cache=True, inline="always")
def _onsets(sd, row, contact_adr, contact_prev, b):
    """Trial b's collision onsets (task.collision_onsets) from the contact sensors in
    sensordata row `row`, contact_prev[b] replaced by this cycle's contacts: (robot-wall,
    robot-robot)."""
    wall_on = 0
    robot_on = 0
    for p in range(6):
        now = sd[row, contact_adr[p]] > 0
        if now and not contact_prev[b, p]:
            if p < 3:
                wall_on += 1
            else:
                robot_on += 1
        contact_prev[b, p] = now
    return wall_on, robot_on


@njit(cache=True, inline="always")
def _dispersal(pose, b, constants):
    """S_t of trial b's group (task.dispersal): the median of its pairwise distances (0, 1),
    (0, 2), (1, 2) beyond rho."""
    ax = pose[b, 0, 0] - pose[b, 1, 0]
    ay = pose[b, 0, 1] - pose[b, 1, 1]
    d01 = math.sqrt(ax * ax + ay * ay)
    ax = pose[b, 0, 0] - pose[b, 2, 0]
    ay = pose[b, 0, 1] - pose[b, 2, 1]
    d02 = math.sqrt(ax * ax + ay * ay)
    ax = pose[b, 1, 0] - pose[b, 2, 0]
    ay = pose[b, 1, 1] - pose[b, 2, 1]
    d12 = math.sqrt(ax * ax + ay * ay)
    med = _maximum(_minimum(d01, d02), _minimum(_maximum(d01, d02), d12))
    return _maximum(0.0, med - constants[_RHO])


@njit(cache=True, inline="always")
def _describe(pose, b, cx, cy, s, dl, light_xy, constants, legs, first_leg, cohesive, ahead_sum):
    """This cycle's share of trial b's behaviour descriptors: task.leg_of (the legs exclude
    each other), the count of S_t = 0, task.al_ahead with its einsum's products summed in
    order (plain multiply and add, as numpy does there)."""
    if first_leg[b] == legs[_L_NONE] and cy < -constants[_CY]:
        if cx < -constants[_LX]:
            first_leg[b] = legs[_L_LEFT]
        elif cx > constants[_LX]:
            first_leg[b] = legs[_L_RIGHT]
    if s == 0.0:
        cohesive[b] = cohesive[b] + 1.0
    rx = pose[b, 2, 0] - 0.5 * (pose[b, 0, 0] + pose[b, 1, 0])
    ry = pose[b, 2, 1] - 0.5 * (pose[b, 0, 1] + pose[b, 1, 1])
    lead = rx * (light_xy[b, 0] - cx) + ry * (light_xy[b, 1] - cy)
    ahead_sum[b] = ahead_sum[b] + lead / _maximum(dl, 1e-12)


@njit(cache=True, inline="always")
def _end_cause(c, robot_on, dl, mode, early_end, last, rules, codes):
    """task.end_causes of one trial after the cycle: C = c, robot-robot onsets of the cycle,
    the centroid dl from the light; the end code, or -1 if the trial goes on."""
    code = -1
    if mode == POSTEVALUATION:
        if early_end:
            if c > rules[_ALLOWED]:
                code = codes[_E_RR] if robot_on > 0 else codes[_E_RW]
            elif dl < rules[_REACHED]:
                code = codes[_E_SUCCESS]
        if last and code < 0:
            code = codes[_E_TIMEOUT]
    else:
        if early_end:
            if c > rules[_CMAX]:
                code = codes[_E_COLL]
            elif dl < rules[_REACHED]:
                code = codes[_E_LIGHT]
            elif dl > rules[_LOST]:
                code = codes[_E_LOST]
        if last and code < 0:
            code = codes[_E_TIME]
    return code


@njit(cache=True)
def bookkeeping(
    qpos,
    sd,
    ids,
    contact_adr,
    contact_prev,
    c0,
    best,
    light_xy,
    collisions,
    n_wall,
    n_robot,
    t,
    mode,
    early_end,
    last,
    centroid,
    dist_light,
    gain,
    dispersal,
    s_rho,
    end,
    pose,
    first_leg,
    cohesive,
    ahead_sum,
    constants,
    rules,
    codes,
    legs,
):
    """Step (5) of a cycle: collision onsets, the tracker's terms, the end rules, and this
    cycle's share of the behaviour descriptors (docs/model.md, Behaviour descriptors).

    task.collision_onsets, FitnessTracker.update (all but the dispersal factor, whose tanh is
    numpy's), task.end_causes, and the engine's numpy-path descriptors (task.leg_of, the count
    of S_t = 0, task.al_ahead), for the paper's three robots (R_IR 0 and 1, R_AL 2).

    Args:
      qpos, sd: the batch's joint positions (nsim, 9) and sensordata after the physics step,
        trial b's in row ids[b] (the robots' joints are the whole qpos, robot by robot);
        contact_adr: (6,) addresses of the collision pairs' contact sensors.
      contact_prev: (n, 6) contacts of the previous cycle, replaced by this cycle's.
      c0: (n, 2) initial centroids; best: (n,) D_{t-1}, replaced by D_t.
      light_xy: (n, 2); collisions, n_wall, n_robot: (n,) C and the onsets so far, updated.
      t: the cycle; mode: EVOLUTION or POSTEVALUATION; early_end; last: t is the last cycle.
      centroid (n, 2), dist_light (n,), gain (n,) max(0, d_t - D_{t-1}), dispersal (n,) S_t,
        s_rho (n,) S_t / rho, end (n,) end cause or -1, pose (n, 3, 3) the poses: out.
      first_leg (n,) the leg entered first (legs codes; set while it is still no leg),
        cohesive (n,) cycles with S_t = 0, ahead_sum (n,) the sum of R_AL's lead (m): updated.
      constants: CONSTANTS; rules: the task's end-rule numbers (`rules`); codes: END_CODES; legs:
        LEG_CODES.

    Returns:
      how many trials have S_t > 0 (their dispersal factor needs tanh).
    """
    n = ids.shape[0]
    spread = 0
    for b in range(n):
        row = ids[b]
        for r in range(3):
            for c in range(3):
                pose[b, r, c] = qpos[row, 3 * r + c]
        wall_on, robot_on = _onsets(sd, row, contact_adr, contact_prev, b)
        n_wall[b] = n_wall[b] + wall_on
        n_robot[b] = n_robot[b] + robot_on
        c = collisions[b] + (wall_on + 2 * robot_on)
        collisions[b] = c
        # FitnessTracker.update: the centroid, the distance gained, S_t
        cx = ((pose[b, 0, 0] + pose[b, 1, 0]) + pose[b, 2, 0]) / 3.0
        cy = ((pose[b, 0, 1] + pose[b, 1, 1]) + pose[b, 2, 1]) / 3.0
        centroid[b, 0] = cx
        centroid[b, 1] = cy
        dx = cx - c0[b, 0]
        dy = cy - c0[b, 1]
        d = math.sqrt(dx * dx + dy * dy)
        gain[b] = _maximum(0.0, d - best[b])
        s = _dispersal(pose, b, constants)
        dispersal[b] = s
        s_rho[b] = s / constants[_RHO]
        if s > 0.0:
            spread += 1
        best[b] = _maximum(best[b], d)
        lx = cx - light_xy[b, 0]
        ly = cy - light_xy[b, 1]
        dl = math.sqrt(lx * lx + ly * ly)
        dist_light[b] = dl
        _describe(pose, b, cx, cy, s, dl, light_xy, constants, legs, first_leg, cohesive, ahead_sum)
        end[b] = _end_cause(c, robot_on, dl, mode, early_end, last, rules, codes)
    return spread


@njit(cache=True)
def add_gains(gain_sum, gain, tanh_s, form, spread, rules):
    """gain_sum += cm gain * dispersal_factor (FitnessTracker.update; task.dispersal_factor from
    tanh(S_t / rho)), cm the task's centimetres per metre (`rules`).

    `spread` false: every S_t is 0, tanh(0) = 0 and the factor is 1 in both forms (tanh_s unread).
    """
    for b in range(gain_sum.shape[0]):
        x = tanh_s[b] if spread else 0.0
        factor = 1.0 / (1.0 + x) if form == INVERSE else 1.0 - x
        gain_sum[b] = gain_sum[b] + rules[_CM] * gain[b] * factor


def warm_up() -> float:
    """Compile (or load from the on-disk cache) every kernel for the array layouts the engine
    passes (the batch's bindings are strided views, or contiguous in a batch of one) on a tiny
    batch; the seconds taken."""
    t0 = time.perf_counter()
    task_rules = rules(Task())
    for n, rows in ((2, 2), (1, 1)):
        pose = np.zeros((n, 3, 3))
        pose[:, :, 0] = [0.1, -0.1, 0.0]
        sd = np.zeros((n, 50))
        ids = np.arange(n)
        f = np.zeros(n)
        eta = np.zeros((n, 3))
        noise = np.zeros((n, 2, 47))
        y = np.zeros((n, 3, 14))
        e = np.ones((n, 3, 14))
        net = ctrnn.decode(np.full((n, ctrnn.N_GENES), 0.5))
        sense_and_update(
            pose, sd, ids, np.arange(24).reshape(2, 12), np.full((n, 2), 0.5), eta, noise, 0,
            NOISE_MULTIPLICATIVE, 0, 24, 26, geometry.IR_RANGE, y, e, net.w_sensory_inter,
            net.w_inter_inter, net.w_inter_output, net.tau, net.bias, net.gain,
            np.empty((n, 3, 6)), np.empty((n, 3, 14)), CONSTANTS,
        )  # fmt: skip
        # mujoco.batch's bindings: (nsim, k) views with the simulations' own strides
        qpos, qvel, ctrl = (np.zeros((n, rows, k))[:, 0] for k in (9, 9, 3))
        act(e, pose, noise, 0, True, 32, 38, ids, np.arange(3), qvel, ctrl, eta, eta, CONSTANTS)
        spread = bookkeeping(
            qpos, sd, ids, np.arange(24, 30), np.zeros((n, 6), dtype=bool), np.zeros((n, 2)), f,
            np.full((n, 2), 0.5), f, f, f, 1, EVOLUTION, True, False, np.empty((n, 2)), f, f, f,
            f, np.empty(n, dtype=np.int64), pose, np.zeros(n, dtype=np.int64), f, f, CONSTANTS,
            task_rules, END_CODES, LEG_CODES,
        )  # fmt: skip
        add_gains(f, f, f, INVERSE, spread > 0, task_rules)
    return time.perf_counter() - t0
