"""Starts, fitness and end rules against hand-derived numbers (docs/model.md, Task)."""

import math

import numpy as np
import pytest

from swarmjoco import geometry as g
from swarmjoco import task as tk
from swarmjoco.scripted import fitness_from_path

LIGHT = np.array(g.LIGHT_POSITIONS["L"])


def triangle(centre, side=0.15):
    """Three centres on an equilateral triangle: every pair 0.15 m apart (< rho: S = 0)."""
    r = side / math.sqrt(3)
    ang = np.deg2rad([90, 210, 330])
    return np.asarray(centre) + r * np.stack([np.cos(ang), np.sin(ang)], axis=-1)


def path_along(direction, steps, length, start=(0.0, 0.0)):
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    centres = [np.asarray(start) + u * length * k / steps for k in range(steps + 1)]
    return np.stack([triangle(c) for c in centres])


def test_straight_advance_towards_the_light():
    # 0.5 m towards the light in 50 steps, cohesive: gain 50 cm, K = 3, P = 1 -> 150
    parts = fitness_from_path(path_along(LIGHT, 50, 0.5), LIGHT)
    assert math.isclose(parts["gain_sum"], 50.0, rel_tol=1e-9)
    assert parts["K"] == 3.0 and parts["P"] == 1.0
    assert math.isclose(parts["fitness"], 150.0, rel_tol=1e-9)
    assert math.isclose(parts["fitness"], parts["K"] * parts["P"] * parts["gain_sum"])


def test_back_and_forth_earns_only_its_gains():
    # away from the light: out 0.2 m, back to the start, out 0.3 m: only 0.2 + 0.1 m count.
    away = -LIGHT
    out = path_along(away, 20, 0.2)
    back = out[::-1][1:]
    again = path_along(away, 30, 0.3)[1:]
    parts = fitness_from_path(np.concatenate([out, back, again]), LIGHT)
    assert math.isclose(parts["gain_sum"], 30.0, rel_tol=1e-9)
    assert parts["K"] == 1.0
    assert math.isclose(parts["fitness"], 30.0, rel_tol=1e-9)


@pytest.mark.parametrize("form", ["inverse", "linear"])
def test_dispersed_group_is_discounted(form):
    # robots on a line 0.3 m apart: sides 0.3, 0.3, 0.6; the MST's longer edge 0.3;
    # S = 0.3 - 0.246 = 0.054 m; advance 0.1 m towards the light in one step.
    line = np.array([[0.0, 0.0], [0.3, 0.0], [0.6, 0.0]])
    u = LIGHT / np.linalg.norm(LIGHT)
    path = np.stack([line, line + 0.1 * u])
    s = 0.3 - 0.246
    factor = 1 / (1 + math.tanh(s / 0.246)) if form == "inverse" else 1 - math.tanh(s / 0.246)
    parts = fitness_from_path(path, LIGHT, config=tk.TaskConfig(dispersal=form))
    assert math.isclose(float(tk.dispersal(line)), s, rel_tol=1e-12)
    assert math.isclose(parts["gain_sum"], 10.0 * factor, rel_tol=1e-9)
    assert math.isclose(parts["fitness"], 3 * 10.0 * factor, rel_tol=1e-9)


def test_two_collisions_halve_the_score_and_k_depends_on_the_light():
    toward = fitness_from_path(path_along(LIGHT, 10, 0.2), LIGHT, collisions=2)
    away = fitness_from_path(path_along(-LIGHT, 10, 0.2), LIGHT, collisions=2)
    assert toward["P"] == 0.5 and toward["K"] == 3.0
    assert math.isclose(toward["fitness"], 3 * 0.5 * 20.0, rel_tol=1e-9)
    assert away["K"] == 1.0 and math.isclose(away["fitness"], 0.5 * 20.0, rel_tol=1e-9)
    assert float(tk.collision_penalty(4)) == 0.0 and float(tk.collision_penalty(5)) == 0.0
    assert float(tk.collision_penalty(1)) == 0.75


def test_a_paths_fitness_takes_the_configs_c_max():
    # 0.2 m towards the light in 10 cohesive steps: gain 20 cm, K = 3. With C = 1, c_max = 2
    # gives P = 1 - 1/2 = 0.5 and f = 3 * 0.5 * 20 = 30 cm, as the engine scores a trial of that
    # config (Task.fitness); the paper's c_max = 4 gives P = 0.75, f = 45; c_max = 1, P = f = 0
    path = path_along(LIGHT, 10, 0.2)
    for c_max, p, f in ((2, 0.5, 30.0), (4, 0.75, 45.0), (1, 0.0, 0.0)):
        config = tk.TaskConfig(max_collisions=c_max)
        parts = fitness_from_path(path, LIGHT, collisions=1, config=config)
        assert (parts["P"], parts["K"], parts["collisions"]) == (p, 3.0, 1)
        assert math.isclose(parts["gain_sum"], 20.0, rel_tol=1e-9)
        assert math.isclose(parts["fitness"], f, rel_tol=1e-9, abs_tol=1e-12)


def test_collision_onsets_count_a_lasting_contact_once():
    #            robot-wall pairs | robot-robot pairs
    frames = [
        [0, 0, 0, 0, 0, 0],
        [1, 0, 0, 0, 0, 0],  # robot0 touches a wall: +1
        [1, 0, 0, 1, 0, 0],  # still touching; robots 0-1 touch: +2
        [1, 0, 0, 1, 0, 0],  # nothing new
        [0, 0, 0, 0, 0, 0],
        [1, 1, 0, 0, 0, 0],  # two new wall contacts: +2
    ]
    c = 0
    prev = np.zeros(6, bool)
    for f in frames:
        wall, robot = tk.collision_onsets(np.array(f, bool), prev)
        c += int(wall) + 2 * int(robot)
        prev = np.array(f, bool)
    assert c == 5


def test_end_rules_trigger_at_their_thresholds():
    cfg = tk.TaskConfig(cycles=100)
    zero = np.zeros(6)
    dist = np.array([0.0999, 0.1001, 1.4999, 1.5001, 0.5, 0.5])
    coll = np.array([0, 0, 0, 0, 4, 5])
    end = tk.end_causes(cfg, 10, coll, dist, zero)
    assert list(end) == [tk.LIGHT, -1, -1, tk.LOST, -1, tk.COLLISIONS]
    end = tk.end_causes(cfg, 100, coll, dist, zero)
    assert list(end) == [tk.LIGHT, tk.TIME, tk.TIME, tk.LOST, tk.TIME, tk.COLLISIONS]
    post = tk.TaskConfig(mode="postevaluation", cycles=100)
    end = tk.end_causes(
        post, 10, np.array([0, 1, 2, 0]), np.array([0.05, 0.05, 1, 1]), np.array([0, 0, 1, 0])
    )
    assert list(end) == [tk.SUCCESS, tk.ROBOT_WALL, tk.ROBOT_ROBOT, -1]
    relaxed = tk.TaskConfig(mode="postevaluation", cycles=100, collisions_allowed=4)
    end = tk.end_causes(relaxed, 100, np.array([4, 5, 0]), np.array([0.05, 0.5, 0.5]), zero[:3])
    assert list(end) == [tk.SUCCESS, tk.ROBOT_WALL, tk.TIMEOUT]
    fixed = tk.TaskConfig(cycles=100, early_end=False)
    assert list(tk.end_causes(fixed, 50, coll, dist, zero)) == [-1] * 6


def test_random_starts_follow_the_rules():
    rng = np.random.default_rng(0)
    for _ in range(200):
        pose = tk.random_start(rng)
        xy = pose[:, :2]
        assert np.allclose(np.linalg.norm(xy, axis=1), 0.12)
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)[np.triu_indices(3, 1)]
        assert d.min() >= 2 * 0.058 + 0.03 - 1e-12
        to_c = xy.mean(axis=0) - xy
        off = (pose[:, 2] - np.arctan2(to_c[:, 1], to_c[:, 0]) + np.pi) % (2 * np.pi) - np.pi
        assert np.all(np.abs(off) <= np.pi / 6 + 1e-12)


def test_postevaluation_starts_geometry():
    rng = np.random.default_rng(1)
    al_angles = []
    for k in range(12):
        pose = tk.postevaluation_start(k, rng)
        xy = pose[:, :2]
        assert np.allclose(np.linalg.norm(xy, axis=1), 0.12)
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)[np.triu_indices(3, 1)]
        assert np.allclose(d, 0.12 * math.sqrt(3))  # equilateral, inscribed in the circle
        al_angles.append(round(math.degrees(math.atan2(xy[2, 1], xy[2, 0])) % 360) % 360)
    assert sorted(al_angles) == list(range(0, 360, 30))
    assert tk.parse_start("P1") == 0 and tk.parse_start("p12") == 11
    assert tk.parse_start("random") is None
    with pytest.raises(ValueError, match="P1..P12"):
        tk.parse_start("P0")


def test_task_config_rejects_bad_values():
    with pytest.raises(ValueError, match="mode"):
        tk.TaskConfig(mode="race")
    with pytest.raises(ValueError, match="cycles"):
        tk.TaskConfig(cycles=0)
    with pytest.raises(ValueError, match="dispersal"):
        tk.TaskConfig(dispersal="tanh")


# ----------------------------------------------------------------------------------------------
# The Task object: fitness assembly, success rule, the map of end causes and the outcome summary
def test_the_task_assembles_fitness_as_k_times_p_times_the_gain_sum():
    light = np.array(g.LIGHT_POSITIONS["L"])  # (-0.65, -0.60)
    c0 = np.zeros((3, 2))
    # nearer the light at the end (K = 3) with C = 2 (P = 1 - 2/4 = 0.5) and a gain sum of
    # 10 cm: 3 * 0.5 * 10 = 15 cm; farther (K = 1), C = 1 (P = 0.75), 8 cm: 6 cm; C = 5: P = 0
    final = np.array([[-0.3, -0.3], [0.3, 0.1], [-0.3, -0.3]])
    f, k, p = tk.Task(tk.EVOLUTION).fitness(
        c0, final, np.tile(light, (3, 1)), np.array([2.0, 1.0, 5.0]), np.array([10.0, 8.0, 7.0])
    )
    assert k.tolist() == [3.0, 1.0, 3.0]
    assert p.tolist() == [0.5, 0.75, 0.0]
    assert f.tolist() == [15.0, 6.0, 0.0]


def test_the_task_starts_random_or_from_p1_to_p12():
    task = tk.Task(tk.postevaluation_config())
    rng = np.random.default_rng(3)
    random = task.start(None, rng)
    assert np.allclose(np.hypot(random[:, 0], random[:, 1]), 0.12)  # on the 0.12 m circle
    # P1: the triangle's vertex points north (90 deg) and R_AL (robot 2) sits on it
    p1 = task.start(0, rng)
    assert np.allclose(p1[2, :2], [0.0, 0.12])
    assert np.allclose(np.hypot(p1[:, 0], p1[:, 1]), 0.12)


def test_one_success_rule_for_both_modes():
    end = np.array([tk.SUCCESS, tk.ROBOT_WALL, tk.LIGHT, tk.LIGHT, tk.TIME, tk.TIMEOUT])
    collisions = np.array([0, 1, 0, 2, 0, 0])
    # a postevaluation success; an evolution trial at the light with no collision, not with two
    assert tk.success(end, collisions).tolist() == [True, False, True, False, False, False]
    assert tk.Task.success(end, collisions).tolist() == tk.success(end, collisions).tolist()


def test_the_map_of_end_causes_counts_a_hand_made_set_of_trials():
    wall, robot = tk.ROBOT_WALL, tk.ROBOT_ROBOT
    end = np.array([tk.SUCCESS, wall, wall, tk.TIMEOUT, tk.SUCCESS, robot])
    collisions = np.array([0, 1, 1, 0, 0, 2])
    assert tk.outcomes(end, collisions) == {
        "trials": 6,
        "successes": 2,
        "failures": {"robot_robot": 1, "robot_wall": 2, "timeout": 1},
    }
    evolution = np.array([tk.TIME, tk.LIGHT, tk.TIME, tk.LOST])
    assert tk.end_counts(evolution, tk.EVOLUTION_ENDS) == {
        "light": 1, "lost": 1, "collisions": 0, "time": 2,
    }  # fmt: skip
    by_env = tk.outcomes_by_env(end, collisions, np.array(["L", "R", "L", "R", "R", "L"]))
    assert by_env["L"] == {
        "trials": 3, "successes": 1, "failures": {"robot_robot": 1, "robot_wall": 1, "timeout": 0},
    }  # fmt: skip
    assert by_env["R"]["successes"] == 1 and by_env["R"]["failures"]["timeout"] == 1


def test_task_config_fields_fall_in_three_groups_with_the_papers_defaults():
    # every field is in exactly one of the groups, and says what it is
    names = [f.name for f in tk.task_fields()]
    grouped = [f.name for g_ in tk.TASK_GROUPS for f in tk.task_fields(g_)]
    assert sorted(grouped) == sorted(names) and len(set(grouped)) == len(names) == 16
    assert all(f.metadata["help"] for f in tk.task_fields())
    config = tk.TaskConfig()
    assert config.group("noise") == {"noise": True, "noise_mode": "multiplicative"}
    assert config.group("rules") == {"mode": "evolution", "cycles": 4000, "dispersal": "inverse",
                                     "early_end": True, "collisions_allowed": 0,
                                     "max_collisions": 4}  # fmt: skip
    assert config.group("world")["team"] == ("IR", "IR", "AL")
    assert config.group("world")["ir_range"] == pytest.approx(0.13)
    # the world's fields stay out of the fingerprint's dict at their defaults
    assert set(config.to_dict()) == {"mode", "cycles", "noise", "noise_mode", "dispersal",
                                     "early_end", "collisions_allowed"}  # fmt: skip
    assert tk.TaskConfig(ir_range=0.2).to_dict()["ir_range"] == 0.2
    # the four fields with a flag on the commands are the team and hardware
    flags = {f.name: f.metadata["flag"] for f in tk.task_fields() if f.metadata["flag"]}
    assert flags == {"team": "--team", "mic_angles": "--mics",
                     "light_angles": "--light-angles", "ir_range": "--ir-range"}  # fmt: skip
    with pytest.raises(ValueError, match="group must be one of world, rules, noise"):
        tk.task_fields("physics")


def test_the_model_doc_lists_every_task_config_field_in_its_group():
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "model.md").read_text()
    table = text[text.index("### Task configuration") : text.index("### Behaviour descriptors")]
    rows = [r.split("|") for r in table.splitlines() if r.startswith("| ") and "`" in r]
    listed = {name.strip(" `"): row[1].strip() for row in rows for name in row[2].split(",")}
    assert listed == {f.name: f.metadata["group"] for f in tk.task_fields()}


def test_a_smaller_c_max_ends_trials_sooner_and_costs_more_per_collision():
    # c_max = 2: P = 1 - C/2 (C = 1: 0.5, C = 2: 0); a trial ends once C > 2
    assert tk.collision_penalty(np.array([0, 1, 2, 3]), 2).tolist() == [1.0, 0.5, 0.0, 0.0]
    config = tk.TaskConfig(max_collisions=2)
    light = np.array(g.LIGHT_POSITIONS["L"])
    c0, final = np.zeros((2, 2)), np.full((2, 2), -0.3)  # nearer the light: K = 3
    f, _, p = tk.Task(config).fitness(
        c0, final, np.tile(light, (2, 1)), np.array([1.0, 0.0]), np.array([10.0, 10.0])
    )
    assert p.tolist() == [0.5, 1.0] and f.tolist() == [15.0, 30.0]
    far = np.full(3, 1.0)  # far from the light, not lost
    end = tk.end_causes(config, 5, np.array([2, 3, 5]), far, np.zeros(3))
    assert end.tolist() == [-1, tk.COLLISIONS, tk.COLLISIONS]
    end = tk.end_causes(tk.EVOLUTION, 5, np.array([2, 3, 5]), far, np.zeros(3))
    assert end.tolist() == [-1, -1, tk.COLLISIONS]  # the paper's c_max = 4
    # a run made before the field existed keeps its fingerprint's dict; another c_max is in it
    assert "max_collisions" not in tk.EVOLUTION.to_dict()
    assert config.to_dict()["max_collisions"] == 2
    with pytest.raises(ValueError, match="max_collisions must be an integer >= 1, not 0"):
        tk.TaskConfig(max_collisions=0)


def test_the_task_gives_the_numbers_of_its_end_rules_and_fitness():
    # sec. 4 and 8.1: reached within 0.10 m, lost beyond 1.50 m, c_max, 100 cm per m; the
    # postevaluation's collisions allowed; what the compiled kernels take (kernels.rules)
    paper = {"light_reached": 0.10, "light_lost": 1.50, "cm_per_m": 100.0,
             "max_collisions": 4.0, "collisions_allowed": 0.0}  # fmt: skip
    assert tk.Task(tk.EVOLUTION).rule_numbers() == paper
    relaxed = tk.Task(tk.postevaluation_config(collisions_allowed=2, max_collisions=3))
    assert relaxed.rule_numbers() == {**paper, "max_collisions": 3.0, "collisions_allowed": 2.0}
    assert tk.postevaluation_config().cycles == tk.POSTEVALUATION_CYCLES == 10_000  # 1,000 s
