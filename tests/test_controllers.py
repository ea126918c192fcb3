"""Controllers as a protocol (docs/model.md, Controllers): the CTRNN through it keeps the paper's
numbers, the heuristic's rules do what they say on hand-made inputs, and the commands refuse a
controller combined with what it cannot take."""

from __future__ import annotations

import json
from pathlib import Path

import golden
import numpy as np
import pytest

from swarmjoco import api
from swarmjoco import controllers as cs
from swarmjoco import engine as en
from swarmjoco import geometry as g
from swarmjoco import task as tk
from swarmjoco.cli import main
from swarmjoco.controllers import ctrnn, heuristic
from swarmjoco.controllers.ctrnn import load_genotype
from swarmjoco.trials import Trial

DATA = Path(__file__).parent / "data"
GENOTYPE = DATA / "long_seed1_gen89.json"
PAPER = ("IR", "IR", "AL")
H = heuristic.Heuristic()
P = dict(zip(heuristic.HEURISTIC_PARAMS, heuristic.HEURISTIC_DEFAULTS, strict=True))


def _inputs(ir0=(0, 0, 0, 0), ir1=(0, 0, 0, 0), light=(0, 0), mics=((0, 0), (0, 0), (1, 1))):
    """(1, 3, 6) network inputs of the paper's team from readings: IR groups of robots 0 and 1,
    AL1, AL2 of robot 2, and (S1, S2) of every robot (N5 = S2, N6 = S1)."""
    x = np.zeros((1, 3, 6))
    x[0, 0, :4], x[0, 1, :4] = ir0, ir1
    x[0, 2, 0:2], x[0, 2, 2:4] = light[0], light[1]
    for r, (s1, s2) in enumerate(mics):
        x[0, r, 4], x[0, r, 5] = s2, s1
    return x


def _step(x, state=None, params=None):
    params = H.decode(heuristic.HEURISTIC_DEFAULTS if params is None else params)
    state = H.initial_state(1, 3) if state is None else state
    return H.step(state, x, params, PAPER)


# ----------------------------------------------------------------------------------------------
# The CTRNN through the protocol
def test_ctrnn_protocol_first_step_by_hand():
    # genes 0.5: weights and the inter/N14 biases 0, gain 7, sensory bias -3. From y = 0 one
    # step gives sensory y = g I (tau = dt), outputs y = sum of w (= 0) x rates: wheels
    # -0.065 + 0.13 sigma(0) = 0 and eta = sigma(0 + 0) = 0.5
    c = ctrnn.CTRNN()
    net = c.decode(np.full((1, 84), 0.5)).take(np.array([0]))
    inputs = np.array([[[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]] * 3])
    y, wheels, eta = c.step(c.initial_state(1, 3), inputs, net, PAPER)
    assert y.shape == (1, 3, 14)
    np.testing.assert_allclose(y[0, :, :6], 7.0 * inputs[0], rtol=1e-15)
    np.testing.assert_array_equal(wheels, np.zeros((1, 3, 2)))
    np.testing.assert_array_equal(eta, np.full((1, 3), 0.5))


def test_ctrnn_numpy_path_gives_the_numbers_recorded_before_the_protocol():
    # recorded with the engine before controllers existed (SWARMJOCO_KERNELS=0 swarmjoco
    # evaluate tests/data/long_seed1_gen89.json --trials 4 --seed 7 --cycles 1500, trial 0) on
    # one machine: equal to the goldens' tolerance on any other (an AMD EPYC gives
    # 16.08755930556665), the cycle count exactly
    genes, _ = load_genotype(GENOTYPE)
    config = tk.preset("evolution", cycles=1500)
    res = en.Engine(kernels=False).run(genes[None], [Trial(0, "L", 2083679832)], config)
    assert res.fitness[0] == golden.approx(16.0875593055666)
    assert res.final_distance[0] == golden.approx(0.8331142675775253)
    assert int(res.cycles[0]) == 1500


def test_a_wrong_parameter_count_is_one_clear_error():
    config = tk.TaskConfig(cycles=5, controller="heuristic")
    with pytest.raises(ValueError, match="heuristic controller takes 9 parameters .* got 84"):
        en.Engine().run(np.full((1, 84), 0.5), [Trial(0, "L", 1)], config)
    with pytest.raises(ValueError, match="controller must be one of ctrnn, heuristic, not 'rand'"):
        tk.TaskConfig(controller="rand")


def test_the_default_controller_keeps_the_config_dict():
    assert "controller" not in tk.EVOLUTION.to_dict()
    assert tk.TaskConfig(controller="heuristic").to_dict()["controller"] == "heuristic"


def test_one_registry_names_the_controllers_a_trial_can_run():
    # the names TaskConfig.controller takes are the registry's, each its controller's own name;
    # the external stand-in (commands from outside) is not one of them
    assert cs.NAMES == ("ctrnn", "heuristic")
    assert [cs.get(name).name for name in cs.NAMES] == ["ctrnn", "heuristic"]
    assert cs.get("ctrnn").n_params == 84 and cs.get("heuristic").n_params == 9
    with pytest.raises(ValueError, match="controller must be one of ctrnn, heuristic, not 'neat'"):
        cs.get("neat")
    assert cs.EXTERNAL.name == "external" and cs.EXTERNAL.n_params == 0
    assert "external" not in cs.NAMES


def test_the_heuristic_defaults_come_as_a_fresh_copy_each_time():
    # docs/model.md's table of the nine parameters, in order
    first = heuristic.default_params()
    assert first.tolist() == [0.04, 0.25, 10.0, 30.0, 0.06, 0.22, 1.2, 3.0, 0.85]
    first[0] = 1.0  # a caller's change stays its own
    assert heuristic.default_params()[0] == 0.04
    rows = api.heuristic_params()  # the API's population of one, (1, 9)
    assert rows.shape == (1, 9) and rows[0].tolist() == heuristic.default_params().tolist()


# ----------------------------------------------------------------------------------------------
# The heuristic's rules on hand-made inputs
def test_wheel_speeds_from_speed_and_turn():
    # v -+ omega L / 2 with L = 0.08 m, then clipped to 0.065 m/s
    np.testing.assert_allclose(heuristic.wheel_speeds(np.array(0.03), np.array(0.5)), [0.01, 0.05])
    np.testing.assert_allclose(heuristic.wheel_speeds(np.array(0.05), np.array(1.0)), [0.01, 0.065])


def test_roles_emit_r_al_and_silence_the_r_ir():
    _, _, eta = _step(_inputs())
    np.testing.assert_array_equal(eta, [[0.0, 0.0, 1.0]])


def test_a_quiet_sound_ahead_is_followed_straight_at_top_speed():
    # S1 = S2 = 0.01: no turn; loudness 0.02 << follow_loudness: approach clipped to 1
    _, wheels, _ = _step(_inputs(mics=((0.01, 0.01), (0.01, 0.01), (1, 1))))
    np.testing.assert_allclose(wheels[0, 0], [P["ir_speed"]] * 2)
    np.testing.assert_allclose(wheels[0, 1], [P["ir_speed"]] * 2)


def test_louder_left_microphone_turns_left():
    _, wheels, _ = _step(_inputs(mics=((0.03, 0.01), (0.01, 0.03), (1, 1))))
    left, right = wheels[0, 0], wheels[0, 1]
    assert left[1] > left[0]  # robot 0: S1 (left) louder -> right wheel faster -> turns left
    assert right[0] > right[1]  # robot 1: S2 louder -> turns right


def test_a_loud_sound_ahead_makes_the_r_ir_back_off():
    # S1 = S2 = 0.2: loudness 0.4 > follow_loudness 0.22 -> approach clipped to -1: straight
    # back at ir_speed
    _, wheels, _ = _step(_inputs(mics=((0.2, 0.2), (0.2, 0.2), (1, 1))))
    np.testing.assert_allclose(wheels[0, 0], [-P["ir_speed"]] * 2)


def test_an_ir_obstacle_ahead_turns_the_r_ir_away():
    quiet = ((0.01, 0.01), (0.01, 0.01), (1, 1))
    _, wheels, _ = _step(_inputs(ir0=(0.5, 0, 0, 0), ir1=(0, 0, 0, 0.5), mics=quiet))
    assert wheels[0, 0, 0] > wheels[0, 0, 1]  # front-left obstacle -> turns right
    assert wheels[0, 1, 1] > wheels[0, 1, 0]  # front-right obstacle -> turns left
    # reading 0.5 ahead (d = 0.065 m): speed at most ir_speed (1 - 3 x 0.5) < 0, backing off
    assert wheels[0, 0].mean() < 0.0 and wheels[0, 1].mean() < 0.0


def test_a_sound_that_fell_quieter_turns_the_r_ir_on_the_spot():
    # memory 0.1, now 0.05 < quieter (0.85) x 0.1: the source is behind
    state = H.initial_state(1, 3)
    state[0, 0, 3] = 0.1
    _, wheels, _ = _step(_inputs(mics=((0.026, 0.024), (0.01, 0.01), (1, 1))), state)
    assert wheels[0, 0, 0] == -wheels[0, 0, 1] and wheels[0, 0, 1] > 0  # spins left, v = 0


def test_r_al_keeps_the_light_on_the_side_it_first_saw_it_on():
    # only AL1 (left) sees the light: side +1, turn left at al_turn, at al_speed slowed by the
    # reading (1 - 0.7 x 0.5), but not before al_wait cycles have passed
    state, wheels, _ = _step(_inputs(light=(0.5, 0.0)))
    assert state[0, 2, 0] == 1.0
    half = 0.5 * g.WHEEL_SEPARATION * P["al_turn"]
    np.testing.assert_allclose(wheels[0, 2], [-half, half])  # waiting: turning on the spot
    state[0, 2, 2] = P["al_wait"]
    state, wheels, _ = _step(_inputs(light=(0.5, 0.0)), state)
    v = P["al_speed"] * (1 - 0.7 * 0.5)
    np.testing.assert_allclose(wheels[0, 2], [v - half, v + half])


def test_r_al_turns_away_for_al_burst_cycles_once_the_far_sensor_sees_the_light():
    state = H.initial_state(1, 3)
    state[0, 2, 0] = 1.0  # keeps the light on its left
    state[0, 2, 2] = P["al_wait"]  # done waiting
    turns = []
    x = _inputs(light=(0.5, 0.1))  # AL2 (the far one) sees it now
    for _ in range(int(P["al_burst"]) + 2):
        state, wheels, _ = _step(x, state)
        turns.append(np.sign(wheels[0, 2, 1] - wheels[0, 2, 0]))
        x = _inputs(light=(0.5, 0.0))
    # al_burst cycles to the right (away), then back to the left (towards the light)
    assert turns == [-1.0] * int(P["al_burst"]) + [1.0, 1.0]


def test_wheel_speeds_and_eta_stay_within_limits_on_any_readings():
    rng = np.random.default_rng(3)
    state = H.initial_state(50, 3)
    params = H.decode(heuristic.HEURISTIC_DEFAULTS).take(np.zeros(50, dtype=int))
    for _ in range(20):
        x = rng.uniform(0, 1, size=(50, 3, 6)) * rng.integers(0, 2, size=(50, 3, 6))
        state, wheels, eta = H.step(state, x, params, PAPER)
        assert np.all(np.abs(wheels) <= g.MAX_WHEEL_SPEED) and np.all(np.isfinite(wheels))
        assert np.all((eta >= 0) & (eta <= 1))


def test_the_engine_runs_the_heuristic_with_its_roles_on_the_numpy_path():
    config = tk.TaskConfig(cycles=40, noise=False, controller="heuristic")
    trials = [Trial(0, "L", 5), Trial(0, "R", 6)]
    a = en.Engine(kernels=True).run(heuristic.HEURISTIC_DEFAULTS[None], trials, config)
    b = en.Engine(kernels=False).run(heuristic.HEURISTIC_DEFAULTS[None], trials, config)
    # R_AL (robot 2) always emits, the R_IR never
    np.testing.assert_array_equal(a.eta_emitted_mean[:, :2], 0.0)
    np.testing.assert_array_equal(a.eta_emitted_mean[:, 2], 1.0)
    np.testing.assert_array_equal(a.fitness, b.fitness)  # no compiled path for it


# ----------------------------------------------------------------------------------------------
# Commands
def _one_line(capsys, prog: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"swarmjoco {prog}: error: "), err
    return err


@pytest.mark.parametrize(
    "argv, said",
    [
        (["evaluate", "--controller", "heuristic", str(GENOTYPE)], "drop"),
        (["evaluate"], "give a GENOTYPE.json file, or --controller heuristic"),
        (["evaluate", "--controller", "neat", str(GENOTYPE)], "--controller must be"),
        (
            ["evaluate", "--controller", "heuristic", "--seeds-from", str(GENOTYPE)],
            "--seeds-from",
        ),
        (["postevaluate", "--out", "OUT", "--controller", "heuristic", str(GENOTYPE)], "drop"),
        (["postevaluate", "--out", "OUT"], "give a GENOTYPE.json file"),
        (
            ["postevaluate", "--out", "OUT", "--controller", "heuristic", "--label", "a"]
            + ["--label", "b"],
            "give --label once",
        ),
        (["record", "--env", "L", "--out", "OUT.mcap", "--controller", "heuristic"]
         + [str(GENOTYPE)], "drop"),
        (["render", "--env", "L", "--out", "OUT.mp4"], "give a GENOTYPE.json file"),
        (["analyze", "trajectory", "--env", "L", "--out", "OUT", "--controller", "x"],
         "--controller must be"),
    ],
)  # fmt: skip
def test_bad_controller_combinations_are_one_line_and_write_nothing(
    tmp_path, capsys, monkeypatch, argv, said
):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert said in _one_line(capsys, " ".join(a for a in argv[:2] if not a.startswith("-")))
    assert list(tmp_path.iterdir()) == []


def test_evolve_refuses_the_heuristic_before_writing_anything(tmp_path, capsys):
    config = tmp_path / "evolve.toml"
    config.write_text('[task]\ncontroller = "heuristic"\n')
    out = tmp_path / "evolve"
    assert main(["evolve", "--config", str(config), "--out", str(out), "--quiet"]) == 2
    assert "task.controller must be 'ctrnn' to evolve" in _one_line(capsys, "evolve")
    assert not out.exists()


def test_evaluate_runs_the_heuristic(capsys):
    assert main(["evaluate", "--controller", "heuristic", "--trials", "2", "--cycles", "30"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["controller"] == "heuristic" and out["config"]["controller"] == "heuristic"
    assert len(out["trials"]) == 2


# ----------------------------------------------------------------------------------------------
# The API
def test_the_evaluator_scores_the_heuristic_and_refuses_genes_for_it():
    from swarmjoco.api import Evaluator, heuristic_params

    ev = Evaluator(seed=2, trials=2, config={"controller": "heuristic", "cycles": 30})
    scores = ev.evaluate(heuristic_params())
    assert scores.fitness.shape == (1,) and scores.trial_fitness.shape == (1, 2)
    np.testing.assert_array_equal(scores.eta_emitted_mean[0, :, 2], 1.0)  # R_AL emits
    with pytest.raises(ValueError, match="the heuristic has 9 parameters"):
        ev.evaluate(np.full((1, 84), 0.5))
    with pytest.raises(ValueError, match="a genotype has 84 genes, not 9"):
        Evaluator(trials=2).evaluate(heuristic_params())
