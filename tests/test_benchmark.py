"""The benchmark: interleaved legs, medians and spreads from the recorded legs, equal work per
leg, and a replay that is the engine's own physics. Tiny settings, no timed assertions."""

import json
import subprocess
import sys

import numpy as np
import pytest

from swarmjoco.benchmarks import engine as benchmark


def _bench(*args: str) -> dict:
    cmd = [sys.executable, "-m", "swarmjoco", "bench", *args]
    return json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)


@pytest.mark.slow
def test_bench_command_prints_its_figures():
    out = _bench(
        *"--genotypes 2 --trials 2 --cycles 20 --naive-trials 1 --naive-cycles 10 --workers 2"
        " --repeats 2".split()
    )
    assert out["workload"]["group_cycles"] == 2 * 2 * 20
    assert out["workload"]["repeats"] == 2
    for key in ("pipeline", "mujoco_only", "replay", "naive"):
        assert out[f"{key}_group_cycles_per_s"] > 0
    a, b, c = (out[f"{k}_group_cycles_per_s"] for k in ("pipeline", "mujoco_only", "naive"))
    rp = out["replay_group_cycles_per_s"]
    assert abs(out["ratio_pipeline_to_mujoco_only"] - a / b) < 1e-9
    assert abs(out["ratio_pipeline_to_replay"] - a / rp) < 1e-9
    assert abs(out["ratio_pipeline_to_naive"] - a / c) < 1e-9
    # the replay, stepped on 2 threads from the joined recordings of 2 workers, ends where the
    # pipeline's trials did: it is the same physics
    assert out["replay_ends_where_the_pipeline_did"] is True
    assert out["generation_seconds"] > 0 and out["peak_rss_mb_total"] > 0
    # the headline rates are the medians of the listed legs
    legs = out["legs"]
    assert [x["leg"] for x in legs] == ["pipeline", "mujoco_only", "replay"] * 2
    assert a == np.median([x["group_cycles_per_s"] for x in legs if x["leg"] == "pipeline"])
    assert b == np.median([x["group_cycles_per_s"] for x in legs if x["leg"] == "mujoco_only"])
    # both workers got a part of the trials
    assert all(x["worker_pids"] == 2 for x in legs if x["leg"] == "pipeline")


def test_bench_command_rejects_zero_repeats():
    cmd = [sys.executable, "-m", "swarmjoco", "bench", "--repeats", "0"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode != 0 and "--repeats" in proc.stderr


@pytest.mark.slow
def test_legs_alternate_and_simulate_the_same_trial_cycles():
    out = benchmark.run(
        genotypes=2,
        trials_per_genotype=2,
        cycles=7,
        workers=1,
        naive_trials=1,
        naive_cycles=3,
        repeats=3,
    )
    legs = out["legs"]
    assert [(x["leg"], x["round"]) for x in legs] == [
        (leg, r) for r in range(3) for leg in ("pipeline", "mujoco_only", "replay")
    ]
    # every leg, whichever kind, steps all 4 trials through all 7 cycles
    assert {x["group_cycles"] for x in legs} == {2 * 2 * 7}
    for x in legs:
        assert x["group_cycles_per_s"] == pytest.approx(x["group_cycles"] / x["seconds"])
    assert out["summary"]["pipeline"]["legs"] == out["summary"]["mujoco_only"]["legs"] == 3
    assert out["summary"]["replay"]["legs"] == 3


def test_summary_is_computed_from_the_recorded_legs():
    rates = {"pipeline": [3.0, 1.0, 2.0, 5.0], "mujoco_only": [4.0, 8.0, 6.0, 10.0]}
    legs = [
        {"leg": leg, "round": r, "group_cycles_per_s": rates[leg][r]}
        for r in range(4)
        for leg in ("pipeline", "mujoco_only")
    ]
    s = benchmark.summarize(legs)
    p, m = s["pipeline"], s["mujoco_only"]
    assert (p["legs"], p["median_group_cycles_per_s"]) == (4, 2.5)
    assert (p["min_group_cycles_per_s"], p["max_group_cycles_per_s"]) == (1.0, 5.0)
    assert p["spread"] == pytest.approx(4.0 / 2.5)
    assert m["median_group_cycles_per_s"] == 7.0 and m["spread"] == pytest.approx(6.0 / 7.0)
    assert s["ratio_pipeline_to_mujoco_only"] == pytest.approx(2.5 / 7.0)
    assert s["ratio_per_round"] == pytest.approx([3 / 4, 1 / 8, 2 / 6, 5 / 10])
    assert (s["ratio_per_round_min"], s["ratio_per_round_max"]) == (1 / 8, 3 / 4)


def test_summary_ratios_to_the_replay_leg_too():
    rates = {
        "pipeline": [6.0, 4.0, 5.0],
        "mujoco_only": [8.0, 8.0, 9.0],
        "replay": [6.0, 5.0, 10.0],
    }
    legs = [
        {"leg": leg, "round": r, "group_cycles_per_s": rates[leg][r]}
        for r in range(3)
        for leg in ("pipeline", "mujoco_only", "replay")
    ]
    s = benchmark.summarize(legs)
    assert s["replay"]["median_group_cycles_per_s"] == 6.0
    assert s["replay"]["spread"] == pytest.approx(5.0 / 6.0)
    assert s["ratio_pipeline_to_replay"] == pytest.approx(5.0 / 6.0)
    assert s["ratio_per_round_replay"] == pytest.approx([1.0, 0.8, 0.5])
    assert (s["ratio_per_round_replay_min"], s["ratio_per_round_replay_max"]) == (0.5, 1.0)
    # the MuJoCo-only ratios are unchanged by the third kind of leg
    assert s["ratio_pipeline_to_mujoco_only"] == pytest.approx(5.0 / 8.0)
    assert s["ratio_per_round"] == pytest.approx([6 / 8, 4 / 8, 5 / 9])


def test_replay_is_the_engines_own_physics():
    out = benchmark.physics_share(n_trials=6, cycles=15, repeats=2)
    assert out["replay_ends_where_the_engine_did"]
    assert [x["leg"] for x in out["legs"]] == ["pipeline", "replay", "mujoco_only"] * 2
    for x in out["legs"]:
        if x["leg"] == "pipeline":
            parts = x["mujoco_us_per_trial_cycle"] + x["python_us_per_trial_cycle"]
            assert parts == pytest.approx(x["us_per_trial_cycle"])
            assert 0 < x["mujoco_us_per_trial_cycle"] < x["us_per_trial_cycle"]


def test_cycle_cost_parts_add_up():
    cost = benchmark.cycle_cost(cycles=20, batch=8)
    assert cost["single_cycle_total_us"] > cost["single_step_c_us"] > 0
    total = cost["batch_step_us_per_trial"] + cost["batch_sensor_pass_us_per_trial"]
    assert abs(cost["batch_cycle_us_per_trial"] - total) < 1e-9


def test_postevaluation_benchmark_reports_an_extrapolation():
    from swarmjoco.benchmarks.postevaluation import benchmark as postevaluation_benchmark

    b = postevaluation_benchmark(trials_per_env=6, cycles=10)
    assert b["trials"] == 12 and b["us_per_trial_cycle"] > 0
    # 2 environments x 1,200 trials x 10,000 cycles at the measured cost per trial-cycle
    expected = b["us_per_trial_cycle"] * 1e-6 * 2 * 1200 * 10_000
    assert b["extrapolated_full_s"] == pytest.approx(expected)
