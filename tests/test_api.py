"""The scripting API (swarmjoco.api.Evaluator) and the two example scripts, on tiny settings."""

from __future__ import annotations

import math
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarmjoco import engine as en
from swarmjoco import task as tk
from swarmjoco.api import Evaluator
from swarmjoco.trials import Trial

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def population(n=4) -> np.ndarray:
    return np.random.default_rng(2).uniform(size=(n, 84))


def test_import_swarmjoco_stays_light():
    code = (
        "import sys, swarmjoco; print('swarmjoco.engine' in sys.modules, 'mujoco' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_fitness_is_the_mean_of_the_parts_on_evolutions_trials():
    ev = Evaluator(seed=3, trials=4, config={"cycles": 60})
    scores = ev.evaluate(population(), generation=5)
    assert scores.seeds == ev.generation_seeds(5) and scores.envs == ["L", "L", "R", "R"]
    np.testing.assert_array_equal(scores.trial_fitness, scores.K * scores.P * scores.gain_sum)
    assert all(
        scores.fitness[i] == math.fsum(scores.trial_fitness[i]) / 4
        for i in range(len(scores.fitness))
    )
    # one trial alone on the engine gives the same numbers: nothing depends on the batch
    genes = population()[2]
    alone = en.Engine().run(genes[None], [Trial(0, "R", scores.seeds[3])], tk.preset(cycles=60))
    assert alone.fitness[0] == scores.trial_fitness[2, 3]
    assert scores.record(2)["trials"][3]["end"] == tk.END_NAMES[int(alone.end[0])]


def test_same_numbers_as_evolution():
    from swarmjoco.evolution import generation, run

    ev = Evaluator(seed=7, config={"cycles": 50}, chunk_size=5)
    ref = generation.evaluate(population(), run.trial_seeds(7, 1, 12), tk.preset(cycles=50))
    np.testing.assert_array_equal(ev.evaluate(population(), generation=1).fitness, ref.fitness)


def test_bad_genes_are_refused():
    with pytest.raises(ValueError, match="84 genes"):
        Evaluator().evaluate(np.zeros((2, 10)))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        Evaluator().evaluate(np.full((1, 84), 1.5))


def test_postevaluation_runs_in_the_evaluators_world():
    """A team of four has the 16 starts P1..P16 (4N): one repetition in Env. L is 16 trials,
    seeded from the run seed 3, of at most the 5 cycles asked for; the report's config is the
    evaluator's team and hardware under the postevaluation's rules."""
    from swarmjoco import postevaluation as pe

    ev = Evaluator(config={"team": "IR,IR,IR,AL", "ir_range": 0.2, "cycles": 60, "noise": False})
    report, rows = ev.postevaluate(
        [("g", population(1)[0])], repeats=1, envs=("L",), cycles=5, seed=3, collisions_allowed=1
    )
    s = report["settings"]
    asked = {"starts": 16, "repeats": 1, "cycles": 5, "collisions_allowed": 1, "seed": 3}
    assert {k: s[k] for k in asked} == asked
    assert s["noise"] is True  # the postevaluation's noise unless asked otherwise
    config = tk.TaskConfig(**s["config"])
    assert config.mode == "postevaluation" and config.ir_range == 0.2
    assert config.team == ("IR", "IR", "IR", "AL")
    seeds = {pe.trial_seed(3, 0, "L", start, 0) for start in range(16)}
    assert len(rows) == 16 and {r["seed"] for r in rows} == seeds
    assert all(r["cycles"] <= 5 for r in rows) and report["genotypes"][0]["label"] == "g"


def _script(name: str, argv: list[str]):
    main = runpy.run_path(str(SCRIPTS / name))["main"]
    return main(argv)


def test_deap_script_runs(capsys):
    logbook, hall = _script(
        "deap_ga.py",
        "--population 6 --generations 2 --cycles 50 --validation-cycles 30".split(),
    )
    assert len(logbook) == 2 and len(hall) == 3
    assert hall[0].fitness.values[0] == max(r["max"] for r in logbook)
    assert "validation of the best" in capsys.readouterr().out


def test_cma_script_runs(capsys):
    es, (fitness, genes, record) = _script(
        "cma_es.py", "--population 6 --generations 2 --cycles 50".split()
    )
    assert es.countiter == 2 and genes.shape == (84,)
    assert fitness == pytest.approx(np.mean([t["fitness"] for t in record["trials"]]), abs=1e-9)
