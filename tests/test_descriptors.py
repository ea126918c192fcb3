"""Behaviour descriptors (docs/model.md, Behaviour descriptors): first leg, cohesion, R_AL's lead,
turn contingency, checked on scripted paths whose values follow by hand, and on an engine trial
against an independent reckoning from its recorded trajectory."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from swarmjoco import engine as en
from swarmjoco import task as tk
from swarmjoco.controllers import ctrnn
from swarmjoco.evolution import generation as ev
from swarmjoco.scripted import descriptors_from_path
from swarmjoco.trials import Trial

GENOTYPE = Path(__file__).parent / "data" / "long_seed1_gen89.json"
LIGHT_L = (-0.65, -0.60)


def _triangle(centre, side):
    """Three centres on an equilateral triangle of `side` m about `centre` (robot 2 at the top)."""
    r = side / np.sqrt(3.0)  # circumradius
    ang = np.deg2rad([210.0, 330.0, 90.0])
    return np.asarray(centre) + r * np.stack([np.cos(ang), np.sin(ang)], axis=-1)


def test_leg_of_by_hand():
    c = np.array(
        [
            [-0.65, -0.30],  # left leg
            [0.65, -0.30],  # right leg
            [-0.65, -0.20],  # corridor above the left leg (y >= -0.25)
            [-0.40, -0.30],  # on the block's edge: x = -0.40 is not < -0.40
            [0.0, -0.30],  # below the corridor, between the legs (inside the block)
            [0.41, -0.26],
        ]
    )
    expected = [tk.LEFT_LEG, tk.RIGHT_LEG, tk.NO_LEG, tk.NO_LEG, tk.NO_LEG, tk.RIGHT_LEG]
    assert tk.leg_of(c).tolist() == expected


def test_scripted_path_first_leg_and_cohesion():
    # t = 0..10; a 0.15 m triangle (median distance 0.15 < rho = 0.246: S_t = 0) for t <= 6,
    # then a 0.40 m one (S_t = 0.40 - 0.246 > 0); the centroid walks west, enters the left leg
    # at t = 4, then jumps into the right leg at t = 8: the first leg stays "left"
    centres = [
        (0, 0),
        (-0.2, 0),
        (-0.4, 0),
        (-0.6, 0),
        (-0.65, -0.30),
        (-0.65, -0.40),
        (-0.65, -0.45),
        (-0.65, -0.50),
        (0.65, -0.30),
        (0.65, -0.40),
        (0.65, -0.45),
    ]
    path = np.stack([_triangle(c, 0.15 if t <= 6 else 0.40) for t, c in enumerate(centres)])
    d = descriptors_from_path(path, LIGHT_L)
    assert d["first_leg"] == tk.LEFT_LEG
    assert d["cohesive_share"] == pytest.approx(6 / 10)  # t = 1..6 of 10 cycles
    # the same path started in the right leg: entered first there
    d = descriptors_from_path(path[::-1], LIGHT_L)
    assert d["first_leg"] == tk.RIGHT_LEG
    # reversed, t' = 10 - t: the 0.15 m triangle at t' = 4..10, 7 of the cycles 1..10
    assert d["cohesive_share"] == pytest.approx(7 / 10)
    # never below y = -0.25: no leg
    flat = np.stack([_triangle((x, -0.2), 0.15) for x in np.linspace(0, -0.8, 5)])
    assert descriptors_from_path(flat, LIGHT_L)["first_leg"] == tk.NO_LEG


def test_scripted_al_lead_towards_the_light():
    light = (-1.0, 0.0)  # due west of every centroid below
    behind = np.array([[0.0, 0.1], [0.0, -0.1], [0.3, 0.0]])  # R_AL 0.3 m east of the R_IRs
    path = np.stack([behind] * 5)
    assert descriptors_from_path(path, light)["al_ahead"] == pytest.approx(-0.3)
    ahead = behind * [[1, 1], [1, 1], [-1, 1]]  # R_AL 0.3 m west: ahead
    assert descriptors_from_path(np.stack([ahead] * 5), light)["al_ahead"] == pytest.approx(0.3)
    # R_AL level with the R_IRs across the direction to the light: no lead
    side = np.array([[0.0, 0.1], [0.0, -0.1], [0.0, 0.3]])
    light_south = (0.0, -5.0)
    d = descriptors_from_path(np.stack([side] * 3), light_south)
    assert d["al_ahead"] == pytest.approx(-0.3)  # R_AL 0.3 m north, the light south: behind


def test_turn_contingency_by_hand():
    L, R, N = tk.LEFT_LEG, tk.RIGHT_LEG, tk.NO_LEG
    legs = np.array(
        [
            [L, L, L, R, R, R],  # towards the light in both: 1 - 0
            [R, R, R, R, R, R],  # one turn (right): 0 - 0
            [L, L, L, L, L, L],  # one turn (left): 1 - 1
            [L, N, R, R, L, N],  # 1/3 - 1/3
            [N, N, N, L, L, L],  # away from the light in both: 0 - 1
            [L, L, N, N, N, N],  # 2/3 - 0
        ]
    )
    envs = np.array(["L"] * 3 + ["R"] * 3)
    c = tk.turn_contingency(legs, envs)
    np.testing.assert_allclose(c, [1.0, 0.0, 0.0, 0.0, -1.0, 2 / 3])
    shares = ev.leg_shares(legs)
    np.testing.assert_allclose(shares[3], [1 / 3, 1 / 3, 1 / 3, 1 / 3])


def test_engine_descriptors_match_its_recorded_trajectory():
    genes, _ = ctrnn.load_genotype(GENOTYPE)
    config = replace(tk.EVOLUTION, cycles=300)
    trials = [Trial(0, "L", 11), Trial(0, "R", 12)]
    rec: dict[int, list] = {0: [], 1: []}

    def observer(t, info):
        for row, trial in enumerate(info["trials"]):
            rec[int(trial)].append(info["pose_after"][row, :, :2].copy())

    res = en.Engine().run(genes, trials, config, observer=observer)
    for i, trial in enumerate(trials):
        xy = np.array(rec[i])  # (T, 3, 2) after cycles 1..T
        T = len(xy)
        assert T == res.cycles[i]
        c = xy.mean(axis=1)
        # the first cycle whose centroid is in a leg, reckoned here with plain comparisons
        first = tk.NO_LEG
        for x, y in c:
            if y < -0.25 and x < -0.40:
                first = tk.LEFT_LEG
                break
            if y < -0.25 and x > 0.40:
                first = tk.RIGHT_LEG
                break
        assert res.first_leg[i] == first
        d01 = np.hypot(*(xy[:, 0] - xy[:, 1]).T)
        d02 = np.hypot(*(xy[:, 0] - xy[:, 2]).T)
        d12 = np.hypot(*(xy[:, 1] - xy[:, 2]).T)
        middle = np.sort(np.stack([d01, d02, d12], axis=1), axis=1)[:, 1]
        assert res.cohesive_share[i] == pytest.approx(np.mean(middle <= 0.246))
        light = np.array(LIGHT_L if trial.env == "L" else (0.65, -0.60))
        to = (light - c) / np.linalg.norm(light - c, axis=1, keepdims=True)
        rel = xy[:, 2] - xy[:, :2].mean(axis=1)
        assert res.al_ahead[i] == pytest.approx(np.mean(np.sum(rel * to, axis=1)))
        assert 0.0 < res.cohesive_share[i] <= 1.0


def test_evaluator_returns_the_descriptors_of_its_trials():
    from swarmjoco.api import Evaluator

    genes, _ = ctrnn.load_genotype(GENOTYPE)
    population = np.stack([genes, np.full(84, 0.5)])
    with Evaluator(seed=2, config={"cycles": 60}) as evaluator:
        scores = evaluator.evaluate(population)
    alone = en.Engine().run(
        population, en.genotype_trials(2, scores.seeds), replace(tk.EVOLUTION, cycles=60)
    )
    np.testing.assert_array_equal(scores.cohesive_share.ravel(), alone.cohesive_share)
    np.testing.assert_array_equal(scores.al_ahead.ravel(), alone.al_ahead)
    d = scores.descriptors
    assert set(d) >= {"turn_contingency", "eta_emitted", "cohesive_share", "al_ahead"}
    # 60 cycles (6 s) take no centroid from the start circle into a leg: c = 0, shares 0
    assert np.all(scores.first_leg == tk.NO_LEG) and np.all(d["turn_contingency"] == 0.0)
    # genes all 0.5: every weight and the bias of N14 are 0, so eta = sigma(0) = 0.5 throughout
    assert d["eta_emitted"][1] == pytest.approx(0.5)
    np.testing.assert_allclose(d["cohesive_share"], scores.cohesive_share.mean(axis=1))
    trial = scores.record(0)["trials"][0]
    assert trial["first_leg"] == "none" and 0.0 <= trial["cohesive_share"] <= 1.0
