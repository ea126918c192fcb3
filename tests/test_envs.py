"""The task as standard environments (swarmjoco.envs): PettingZoo's and Gymnasium's own checks, and
one path with `swarmjoco evaluate` (the campaign's best group and the heuristic through the
environments end every trial as evaluate does, on the same seeds).

Rendering tests skip where no OpenGL backend (egl, osmesa) can make a context in this process.
"""

from __future__ import annotations

import json
import math
import runpy
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from golden import approx
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from test_docs import python_blocks  # one reader of a page's ```python blocks

from swarmjoco import engine as en
from swarmjoco import envs
from swarmjoco import rendering as rd
from swarmjoco import task as tk
from swarmjoco.benchmarks import envs as envs_benchmark
from swarmjoco.controllers.heuristic import HEURISTIC_DEFAULTS
from swarmjoco.errors import ParameterError
from swarmjoco.evaluation import evaluate_genotype
from swarmjoco.trace import trace_trial
from swarmjoco.trials import Trial

ROOT = Path(__file__).resolve().parents[1]
CHAMPION = ROOT / "results/campaign/mirror-cmaes-cycles4000-cmax1-from-gen238/run-00/champion.json"
CYCLES = 300


@pytest.fixture(scope="module")
def champion() -> np.ndarray:
    return np.array(json.loads(CHAMPION.read_text())["genes"])


def quiet(check, *args, **kwargs):
    """Run a PettingZoo or Gymnasium check without its advice (agent names like "player_0",
    actions normalised to [-1, 1], all-zero observations of robots that see and hear nothing
    yet): the robots keep the project's names and the model's units."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check(*args, **kwargs)


# ----------------------------------------------------------------------------------------------
# The standard checks
def test_parallel_env_passes_pettingzoo_parallel_api_test():
    # 60 cycles, 80 checked: episodes end (random actions collide, or truncate at the limit)
    quiet(parallel_api_test, envs.parallel_env(cycles=60), num_cycles=80)
    quiet(parallel_api_test, envs.parallel_env(cycles=20, team="IR,IR,IR,AL"), num_cycles=30)


def test_parallel_env_passes_pettingzoo_parallel_seed_test():
    quiet(parallel_seed_test, lambda: envs.parallel_env(cycles=40))


def test_aec_env_passes_pettingzoo_api_test():
    quiet(api_test, envs.env(cycles=40), num_cycles=50)


def test_central_env_passes_gymnasium_check_env_with_dict_and_flat_actions():
    quiet(check_env, envs.gym_env(cycles=30), skip_render_check=True)
    flat = envs.gym_env(cycles=30, flat_actions=True)
    assert flat.action_space.shape == (9,)
    quiet(check_env, flat, skip_render_check=True)


# ----------------------------------------------------------------------------------------------
# Spaces, observations, options
def test_spaces_by_robot_type_in_the_models_units():
    env = envs.parallel_env(team="IR,AL,IR,AL")
    assert env.possible_agents == ["robot0", "robot1", "robot2", "robot3"]
    assert [env.observation_space(a).shape for a in env.possible_agents] == [(6,), (4,)] * 2
    assert env.observation_space("robot1") is env.observation_space("robot1")
    box = env.action_space("robot0")
    assert np.array_equal(box.low, [-0.065, -0.065, 0.0])
    assert np.array_equal(box.high, [0.065, 0.065, 1.0])
    # a role change: the robots whose type changes observe the six network inputs throughout
    swap = envs.parallel_env(reassign_cycle=50, reassign_team="AL,IR,IR")
    assert [swap.observation_space(a).shape for a in swap.possible_agents] == [(6,), (6,), (6,)]
    with pytest.raises(KeyError, match="robot0, robot1, robot2"):
        env.observation_space("robot7")


def test_observations_are_what_the_controller_protocol_hands_each_robot(champion):
    # the engine's observer records the network inputs of every cycle (noise on)
    cfg = tk.TaskConfig(cycles=40)
    trace = trace_trial(champion, Trial(0, "R", 77), cfg)
    env = envs.parallel_env(cycles=40)
    policy = envs.ControllerPolicy("ctrnn", champion)
    obs, _ = env.reset(seed=77, options={"env": "R"})
    for k in range(40):
        inputs = trace.inputs[k]
        assert np.array_equal(obs["robot0"], inputs[0]) and np.array_equal(obs["robot1"], inputs[1])
        # R_AL: AL1, AL2, S2, S1 (its N1 = N2 = AL1, N3 = N4 = AL2)
        assert np.array_equal(obs["robot2"], inputs[2, [0, 2, 4, 5]])
        assert np.array_equal(obs["robot2"][:2], trace.light[k])
        assert np.array_equal(obs["robot2"][[3, 2]], trace.sound[k, 2])  # S1, S2
        obs, *_ = env.step(policy(obs))


def test_reset_options_seeds_and_warnings():
    env = envs.parallel_env(cycles=5, noise=False)
    _, infos = env.reset(seed=3, options={"env": "R", "start": "P5"})
    assert infos["robot0"] == infos["robot2"]
    info = infos["robot0"]
    assert (info["env"], info["seed"], info["start"], info["cycle"], info["end"]) == (
        "R", 3, "P5", 0, None,
    )  # fmt: skip
    state = env.state().reshape(3, 4)  # x, y, heading, eta heard of each robot
    assert env.state() in env.state_space and np.all(state[:, 3] == 0.0)
    # P5: the triangle pointing east, R_AL (robot2) on its second vertex (task.start_angles)
    angles = np.rad2deg(np.arctan2(state[:, 1], state[:, 0])) % 360.0
    assert np.allclose(angles, tk.start_angles(4))
    # the same seed gives the same episodes, the next ones drawn from it; other seeds differ
    a = [env.reset(seed=11)[1]["robot0"]] + [env.reset()[1]["robot0"] for _ in range(3)]
    b = [env.reset(seed=11)[1]["robot0"]] + [env.reset()[1]["robot0"] for _ in range(3)]
    assert a == b and a[0]["seed"] == 11 and len({x["seed"] for x in a}) == 4
    assert {x["env"] for x in a} <= {"L", "R"}
    assert env.reset(seed=12)[1]["robot0"]["seed"] == 12
    with pytest.warns(UserWarning, match="reset options envv are not used"):
        env.reset(seed=1, options={"envv": "L"})
    for bad in ({"env": "M"}, {"start": "P13"}, {"start": 2}):
        with pytest.raises(ParameterError):
            env.reset(seed=1, options=bad)
    with pytest.raises(ParameterError, match="seed must be an integer >= 0"):
        env.reset(seed=-1)


def test_task_fields_are_keyword_arguments():
    env = envs.parallel_env(mode="postevaluation", team="IR,AL", mic_angles=(90, -90))
    assert env.config == tk.postevaluation_config(team="IR,AL", mic_angles=(90, -90))
    assert env.config.cycles == 10_000 and env.possible_agents == ["robot0", "robot1"]
    base = tk.TaskConfig(cycles=77, ir_range=0.2)
    assert envs.parallel_env(config=base, noise=False).config == tk.TaskConfig(
        cycles=77, ir_range=0.2, noise=False
    )
    with pytest.raises(ParameterError, match="cycels is not a task field"):
        envs.parallel_env(cycels=10)
    with pytest.raises(ParameterError, match="ControllerPolicy"):
        envs.parallel_env(controller="heuristic")
    with pytest.raises(ValueError, match="cycles must be a positive integer"):
        envs.parallel_env(cycles=0)


def test_actions_are_clipped_to_their_space_and_must_be_finite():
    env = envs.parallel_env(cycles=30)
    big = {a: np.array([1.0, -1.0, 7.0]) for a in env.possible_agents}
    edge = {a: np.array([0.065, -0.065, 1.0]) for a in env.possible_agents}
    env.reset(seed=2)
    out_big = [env.step(big) for _ in range(10)]
    env.reset(seed=2)
    out_edge = [env.step(edge) for _ in range(10)]
    for x, y in zip(out_big, out_edge, strict=True):
        assert all(np.array_equal(x[0][a], y[0][a]) for a in env.possible_agents)
        assert x[1] == y[1] and x[4] == y[4]
    env.reset(seed=2)
    with pytest.raises(ValueError, match="finite"):
        env.step({a: np.array([np.nan, 0.0, 0.0]) for a in env.possible_agents})
    with pytest.raises(ValueError, match="no action for robot2"):
        env.step({"robot0": edge["robot0"], "robot1": edge["robot1"]})


def test_an_episode_ends_for_every_agent_with_its_cause_and_the_rewards_sum_to_the_fitness():
    # the heuristic under the postevaluation's rule: trial 3 of seed 1 ends at a collision
    env = envs.parallel_env(mode="postevaluation", cycles=CYCLES)
    policy = envs.ControllerPolicy("heuristic")
    obs, _ = env.reset(seed=1320224556, options={"env": "L"})
    rewards = []
    while env.agents:
        obs, reward, terminated, truncated, infos = env.step(policy(obs))
        assert len(set(reward.values())) == 1  # shared by the team
        rewards.append(reward["robot0"])
    assert set(terminated.values()) == {True} and set(truncated.values()) == {False}
    info = infos["robot1"]
    assert info["end"] == "robot_robot" and info["cycle"] == len(rewards) < CYCLES
    assert info["fitness"] == info["K"] * info["P"] * info["gain_sum"]
    assert math.fsum(rewards) == approx(info["fitness"])
    assert min(rewards) < 0.0  # the collision's penalty is paid when it happens
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({})


# ----------------------------------------------------------------------------------------------
# One path: the environments give the trials of `swarmjoco evaluate`
def _same_trials(summary: dict, outcomes: list[dict]) -> None:
    assert len(summary["trials"]) == len(outcomes)
    for rec, got in zip(summary["trials"], outcomes, strict=True):
        assert (got["env"], got["seed"]) == (rec["env"], rec["seed"])
        assert got["cycle"] == rec["cycles"] and got["end"] == rec["end"]
        assert got["fitness"] == approx(rec["fitness"])
        assert got["return"] == approx(rec["fitness"])
        assert got["collisions"] == rec["parts"]["collisions"]


def test_the_best_group_through_parallel_env_is_evaluate_on_the_same_seeds(champion):
    cfg = tk.TaskConfig(cycles=CYCLES)
    summary = evaluate_genotype(champion, n_trials=3, seed=5, config=cfg)  # 1 in L, 2 in R
    env = envs.parallel_env(config=cfg)
    policy = envs.ControllerPolicy("ctrnn", champion, env.layout)  # one clone per robot
    outcomes = []
    for rec in summary["trials"]:
        obs, infos = env.reset(seed=rec["seed"], options={"env": rec["env"]})
        policy.reset()
        total = []
        while env.agents:  # step by step: the policy sees only the observations
            obs, rewards, _, _, infos = env.step(policy(obs))
            total.append(rewards["robot0"])
        outcomes.append({**infos["robot0"], "return": math.fsum(total)})
    _same_trials(summary, outcomes)


def test_the_heuristic_through_parallel_env_is_evaluate_on_the_same_seeds():
    # the call behind `swarmjoco evaluate --controller heuristic --seed 1 --cycles 300`, under
    # the postevaluation's rule (a collision ends the trial: early ends, and timeouts)
    cfg = tk.postevaluation_config(cycles=CYCLES)
    params = HEURISTIC_DEFAULTS
    heuristic = replace(cfg, controller="heuristic")
    summary = evaluate_genotype(params, n_trials=4, seed=1, config=heuristic)
    assert {t["end"] for t in summary["trials"]} >= {"robot_wall", "timeout"}
    env = envs.parallel_env(config=cfg)
    policy = envs.ControllerPolicy("heuristic", params, env.layout)
    outcomes = [
        envs.rollout(env, policy, seed=rec["seed"], options={"env": rec["env"]})
        for rec in summary["trials"]
    ]
    _same_trials(summary, outcomes)


def test_batch_env_is_evaluate_on_the_same_seeds(champion):
    cfg = tk.TaskConfig(cycles=CYCLES, mode="postevaluation")
    summary = evaluate_genotype(champion, n_trials=6, seed=2, config=cfg)
    env = envs.batch_env(6, config=cfg)
    policy = envs.ControllerPolicy("ctrnn", champion, env.layout)
    obs, info = env.reset(seed=2)  # the trials of `swarmjoco evaluate --seed 2 --trials 6`
    assert obs["robot0"].shape == (6, 6) and obs["robot2"].shape == (6, 4)
    returns = np.zeros(6)
    while env.running.any():
        obs, rewards, terminated, truncated, info = env.step(policy(obs))
        assert rewards.shape == terminated.shape == (6, 3)
        returns += rewards[:, 0]
    outcomes = [
        {
            "env": t.env, "seed": t.seed, "cycle": int(info["cycle"][i]),
            "end": tk.END_NAMES[int(info["end"][i])], "fitness": float(info["fitness"][i]),
            "return": float(returns[i]), "collisions": int(info["collisions"][i]),
        }
        for i, t in enumerate(env.trials)
    ]  # fmt: skip
    _same_trials(summary, outcomes)
    assert np.array_equal(terminated[:, 0] | truncated[:, 0], np.ones(6, dtype=bool))


@pytest.mark.slow
def test_the_best_group_reaches_the_light_through_batch_env_as_on_the_engine(champion):
    # 2,700 cycles: five of the six trials end at the light. The reference is the engine's
    # numpy path, whose operations the environments run (the kernels may round differently on
    # another CPU, and over thousands of cycles the dynamics amplify that).
    cfg = tk.TaskConfig(cycles=2700)
    env = envs.batch_env(6, config=cfg)
    policy = envs.ControllerPolicy("ctrnn", champion, env.layout)
    obs, _ = env.reset(seed=1)
    while env.running.any():
        obs, _, _, _, info = env.step(policy(obs))
    ref = en.Engine(kernels=False).run(champion[None], env.trials, cfg)
    assert np.array_equal(info["cycle"], ref.cycles) and np.array_equal(info["end"], ref.end)
    assert list(info["end"]).count(tk.LIGHT) == 5
    for got, want in zip(info["fitness"], ref.fitness, strict=True):
        assert got == approx(want)


def test_batch_env_actions_as_a_dict_and_its_ended_episodes_wait():
    env = envs.batch_env(3, cycles=200)
    obs, _ = env.reset(seed=4, options={"env": "L", "start": "P2"})
    assert [t.env for t in env.trials] == ["L"] * 3 and {t.start for t in env.trials} == {1}
    full = {a: np.tile([0.065, 0.065, 0.0], (3, 1)) for a in env.possible_agents}
    ended_at = None
    while env.running.any():
        before = {a: o.copy() for a, o in obs.items()}
        was_running = env.running
        obs, rewards, *_ = env.step(full)  # full speed ahead: the robots hit the wall
        if ended_at is None and not env.running.all():
            ended_at = int(np.flatnonzero(~env.running)[0])
        idle = ~was_running
        assert np.all(rewards[idle] == 0.0)
        assert all(np.array_equal(obs[a][idle], before[a][idle]) for a in obs)
    assert ended_at is not None
    with pytest.raises(ValueError, match=r"\(3, 3, 3\)"):
        env.reset(seed=4)
        env.step(np.zeros((2, 3, 3)))


# ----------------------------------------------------------------------------------------------
# The documentation's examples and the script
ENVS_MD = python_blocks(ROOT / "docs" / "envs.md")


def test_envs_md_has_its_three_examples():
    assert len(ENVS_MD) == 3  # a random policy, the heuristic, the evolved group


@pytest.mark.parametrize("line, code", ENVS_MD, ids=[f"envs.md:{n}" for n, _ in ENVS_MD])
def test_every_example_of_envs_md_runs_as_written(line, code, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)  # the evolved group's file is named from the checkout's root
    exec(compile(code, f"envs.md:{line}", "exec"), {"__name__": "__main__"})  # noqa: S102
    assert capsys.readouterr().out.strip()


def test_the_heuristic_script_prints_the_trials_of_evaluate(monkeypatch, capsys):
    argv = ["pettingzoo_heuristic.py", "--trials", "2", "--cycles", "40", "--seed", "3"]
    monkeypatch.setattr("sys.argv", argv)
    runpy.run_path(str(ROOT / "scripts" / "pettingzoo_heuristic.py"), run_name="__main__")
    lines = capsys.readouterr().out.splitlines()
    cfg = tk.TaskConfig(cycles=40, controller="heuristic")
    summary = evaluate_genotype(HEURISTIC_DEFAULTS, n_trials=2, seed=3, config=cfg)
    assert len(lines) == 2
    for line, rec in zip(lines, summary["trials"], strict=True):
        assert line.startswith(f"Env. {rec['env']} seed {rec['seed']}: {rec['end']} after 40")
        assert f"fitness {rec['fitness']:.2f}" in line


# ----------------------------------------------------------------------------------------------
# Rendering and the benchmark
@pytest.fixture(scope="module")
def backend():
    found = rd.gl_backend()
    if found is None:
        pytest.skip("no OpenGL backend for offscreen rendering (egl, osmesa) on this machine")
    if found != rd.current_backend():
        pytest.skip(f"this process's MuJoCo cannot render; {found} works only in a child")
    return found


def test_rgb_array_frames_show_the_scene_and_change_as_it_moves(backend):
    env = envs.parallel_env(render_mode="rgb_array", render_size=(160, 120), cycles=50)
    policy = envs.ControllerPolicy("heuristic")
    obs, _ = env.reset(seed=3, options={"env": "L"})
    first = env.render()
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8
    assert first[30:].astype(float).std() > 10.0, "the frame is blank"
    for _ in range(40):
        obs, *_ = env.step(policy(obs))
    later = env.render()
    assert np.abs(later.astype(float) - first).mean() > 0.5, "the scene does not move"
    central = envs.gym_env(render_mode="rgb_array", render_size=(160, 120), cycles=5)
    central.reset(seed=1)
    assert central.render().shape == (120, 160, 3)
    env.close()
    central.close()
    assert envs.parallel_env().render() is None  # no render_mode, no frames


def test_envs_benchmark_reports_rates():
    out = envs_benchmark.benchmark(batch_sizes=(2, 4), cycles=10, repeats=1)
    assert out["parallel_env_steps_per_s"] > 0 and set(out["batch_env_steps_per_s"]) == {"2", "4"}
    assert [x["env_steps"] for x in out["legs"]] == [10, 20, 40, 40, 40]
