"""The robots' paths in a successful trial over the arena (paper sec. 8.2, Fig. 7)."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from swarmjoco.analysis.trials import ATTEMPTS, find_trial, traced, trial_info
from swarmjoco.figures import draw_trajectories, png_bytes, world_note
from swarmjoco.geometry import CONTROL_DT, LIGHT_POSITIONS
from swarmjoco.io import atomic_write_bytes, atomic_write_text, write_json
from swarmjoco.task import POSTEVALUATION, TaskConfig, al_ahead
from swarmjoco.trace import TrialTrace


# ----------------------------------------------------------------------------------------------
# Trajectories (sec. 8.2, Fig. 7)
def trajectory_analysis(
    genes: np.ndarray,
    env: str,
    seed: int = 0,
    attempts: int = ATTEMPTS,
    config: TaskConfig = POSTEVALUATION,
    require_success: bool = True,
    workers: int = 1,
) -> tuple[dict, TrialTrace]:
    """Fig. 7 on one (successful) trial: the JSON summary and the trace.

    `config`: the trial's rules (the postevaluation's) and the team and hardware (default the
    paper's)."""
    found = find_trial(genes, env, config, seed, attempts, require_success, workers)
    rec = traced(genes, found, config)
    robots = [
        {
            "name": name,
            "kind": rec.kinds[r],
            "x": rec.pose[:, r, 0].tolist(),
            "y": rec.pose[:, r, 1].tolist(),
            "heading": rec.pose[:, r, 2].tolist(),
        }
        for r, name in enumerate(rec.layout.names)
    ]
    summary = {
        "kind": "swarmjoco trajectory",
        "env": env,
        **({} if rec.layout.is_paper else {"team": rec.layout.describe()}),
        "light": list(LIGHT_POSITIONS[env]),
        "trial": trial_info(found),
        "dt_s": CONTROL_DT,
        "pose": "at the start of each cycle t = 1..T (time (t - 1) dt), m and rad",
        "cycle": rec.cycle.tolist(),
        "robots": robots,
    }
    formation = formation_summary(rec, env)
    if formation is not None:
        summary["formation"] = formation
    return summary, rec


def formation_summary(rec: TrialTrace, env: str) -> dict | None:
    """Where R_AL is in the group (sec. 8.2: "the two robots R_IR place themselves between the
    target and the robot R_AL"): R_AL's lead over the R_IRs towards the light in each cycle
    (task.al_ahead: the R_AL centre minus the mean R_IR centre, on the straight line from the
    centroid to the light), its mean and the share of cycles in which it is behind them. None
    for a team without both kinds."""
    ir = tuple(i for i, k in enumerate(rec.kinds) if k == "IR")
    al = tuple(i for i, k in enumerate(rec.kinds) if k == "AL")
    if not ir or not al:
        return None
    xy = rec.pose[:, :, :2]
    centroid = xy.mean(axis=1)
    light = np.broadcast_to(np.asarray(LIGHT_POSITIONS[env]), centroid.shape)
    lead = al_ahead(xy, centroid, light, np.linalg.norm(light - centroid, axis=1), ir, al)
    return {
        "al_lead_mean_m": float(lead.mean()),
        "al_behind_share": float((lead < 0).mean()),
        "definition": "R_AL's lead (m) = (R_AL centre - mean R_IR centre) . (light - centroid) "
        "/ |light - centroid| at the start of each cycle; behind: lead < 0",
    }


def trajectory_csv(rec: TrialTrace) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["cycle", "time_s", "robot", "kind", "x", "y", "heading"])
    for i in range(len(rec.cycle)):
        for r, name in enumerate(rec.layout.names):
            x, y, h = rec.pose[i, r]
            w.writerow([int(rec.cycle[i]), f"{rec.time[i]:.1f}", name, rec.kinds[r],
                        f"{x:.6f}", f"{y:.6f}", f"{h:.6f}"])  # fmt: skip
    return buf.getvalue()


def trajectory_figure(rec: TrialTrace, env: str, title: str = "", note: str = ""):
    """Fig. 7: paths over the walls and the light, start (circle) and end (square) marked."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 4.4))
    world = world_note(rec.layout.describe())
    title = title or f"Trajectories, Env. {env}"
    draw_trajectories(
        fig.add_subplot(), rec.pose, LIGHT_POSITIONS[env],
        f"{title}\n{world}" if world else title, note, rec.kinds,
    )  # fmt: skip
    fig.tight_layout()
    return fig


def trajectory_files(env: str) -> dict[str, str]:
    """The files `write_trajectory` writes for Env. `env`."""
    return {
        "json": f"trajectory_{env}.json",
        "csv": f"trajectory_{env}.csv",
        "figure": f"trajectory_{env}.png",
    }


def write_trajectory(out: str | os.PathLike, summary: dict, rec: TrialTrace) -> dict[str, str]:
    out = Path(out)
    env = summary["env"]
    t = summary["trial"]
    title = (
        f"Env. {env}, {t['start']} repetition {t['repeat']}: {t['end']} after {t['cycles']} cycles"
    )
    ok = rec.result["success"]  # task.success, the one rule
    note = "" if ok else "FAILED trial: not a success (--allow-failure)"
    files = {k: out / name for k, name in trajectory_files(env).items()}
    png = png_bytes(trajectory_figure(rec, env, title, note))
    atomic_write_text(files["csv"], trajectory_csv(rec))
    atomic_write_bytes(files["figure"], png)
    write_json(files["json"], {**summary, "files": {k: v.name for k, v in files.items()}})
    return {k: str(v) for k, v in files.items()}
