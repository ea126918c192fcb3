"""The benchmark runs end to end on a tiny workload and reports consistent figures."""

import json
import subprocess
import sys

from swarmjoco import benchmark


def test_bench_command_prints_its_figures():
    cmd = [
        sys.executable,
        "-m",
        "swarmjoco",
        "bench",
        "--genotypes",
        "2",
        "--trials",
        "2",
        "--cycles",
        "20",
        "--naive-trials",
        "1",
        "--naive-cycles",
        "10",
        "--workers",
        "2",
    ]
    out = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)
    assert out["workload"]["group_cycles"] == 2 * 2 * 20
    for key in ("pipeline", "mujoco_only", "naive"):
        assert out[f"{key}_group_cycles_per_s"] > 0
    a, b, c = (out[f"{k}_group_cycles_per_s"] for k in ("pipeline", "mujoco_only", "naive"))
    assert abs(out["ratio_pipeline_to_mujoco_only"] - a / b) < 1e-9
    assert abs(out["ratio_pipeline_to_naive"] - a / c) < 1e-9
    assert out["generation_seconds"] > 0 and out["peak_rss_mb_total"] > 0


def test_cycle_cost_parts_add_up():
    cost = benchmark.cycle_cost(cycles=20, batch=8)
    assert cost["single_cycle_total_us"] > cost["single_step_c_us"] > 0
    total = cost["batch_step_us_per_trial"] + cost["batch_sensor_pass_us_per_trial"]
    assert abs(cost["batch_cycle_us_per_trial"] - total) < 1e-9
