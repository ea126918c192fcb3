"""Where a group's postevaluation trials fail (not the paper's: a diagnostic of the search).

The postevaluation (sec. 8.1) counts failures by cause: robot-robot, robot-wall, timeout. This
analysis says where the collisions happen and who hits what. It runs the postevaluation's trials
(P1..P12 x `repeats` per environment, the same seeds as `swarmjoco postevaluate`), re-runs each
trial that ends at a collision with the engine's observer, and reads the poses at the start of
its last cycle (the collision begins during that cycle, within one step of 6.5 mm):

- robot-wall: the robot nearest a wall (its clearance, the distance from its centre to the
  nearest wall less R, is then about 0), that wall (`SURFACES`) and the region it is in: the
  corridor, the light's leg or the other leg (`region`);
- robot-robot: the nearest pair (centres about 2R apart), their types and their midpoint's region.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from swarmjoco import geometry
from swarmjoco.figures import arena_outline, png_bytes
from swarmjoco.io import atomic_write_bytes, atomic_write_text, write_json
from swarmjoco.postevaluation import Genotype, postevaluate
from swarmjoco.runspec import RunSpec
from swarmjoco.task import POSTEVALUATION, TaskConfig
from swarmjoco.trace import trace_trial
from swarmjoco.trials import Trial

FAILURES_REPEATS = 4  # the champion validation's size: P1..P12 x 4 per environment
# the walls, one per edge of figures.arena_outline() in its order (the free space's boundary)
SURFACES = (
    "corridor top",  # y = +0.25
    "outer",  # x = +0.90
    "leg end",  # y = -0.80, right leg
    "leg inner",  # x = +0.40, right leg
    "block top",  # y = -0.25 between the legs
    "leg inner",  # x = -0.40, left leg
    "leg end",  # y = -0.80, left leg
    "outer",  # x = -0.90
)
REGIONS = ("corridor", "light's leg", "other leg")
COLLISION_ENDS = ("robot_robot", "robot_wall")


def wall_distance(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance (m) from each point (..., 2) to the nearest wall, and that wall's index in
    SURFACES (the edges of figures.arena_outline())."""
    xy = np.asarray(xy, dtype=float)
    wall = arena_outline()
    a, b = wall[:-1], wall[1:]  # (8, 2) each
    ab = b - a
    p = xy[..., None, :]  # (..., 1, 2)
    s = np.clip(((p - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    d = np.linalg.norm(p - (a + s[..., None] * ab), axis=-1)  # (..., 8)
    return d.min(axis=-1), d.argmin(axis=-1)


def region(xy: np.ndarray, env: str) -> np.ndarray:
    """REGIONS index of each point (..., 2): in a leg below the corridor (y < -0.25 m), the
    light's (x < 0 in Env. L, x > 0 in Env. R) or the other; else the corridor."""
    xy = np.asarray(xy, dtype=float)
    in_leg = xy[..., 1] < -geometry.CORRIDOR_Y
    light_side = np.sign(geometry.LIGHT_POSITIONS[env][0])
    return np.where(in_leg, np.where(np.sign(xy[..., 0]) == light_side, 1, 2), 0)


def locate(pose: np.ndarray, end: str, env: str, kinds: tuple[str, ...]) -> dict:
    """Who hit what, and where, from the poses (N, 3) at the start of the last cycle."""
    xy = np.asarray(pose, dtype=float)[:, :2]
    if end == "robot_wall":
        dist, wall = wall_distance(xy)
        r = int(np.argmin(dist))
        return {"robots": [r], "kinds": kinds[r], "x": float(xy[r, 0]), "y": float(xy[r, 1]),
                "surface": SURFACES[int(wall[r])], "region": REGIONS[int(region(xy[r], env))],
                "gap_m": float(dist[r] - geometry.ROBOT_RADIUS)}  # fmt: skip
    if end == "robot_robot":
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.diag(np.full(len(xy), np.inf))
        i, j = (int(v) for v in np.unravel_index(np.argmin(d), d.shape))
        i, j = min(i, j), max(i, j)
        mid = (xy[i] + xy[j]) / 2.0
        return {"robots": [i, j], "kinds": "-".join(sorted((kinds[i], kinds[j]))),
                "x": float(mid[0]), "y": float(mid[1]), "surface": "robot",
                "region": REGIONS[int(region(mid, env))],
                "gap_m": float(d[i, j] - 2.0 * geometry.ROBOT_RADIUS)}  # fmt: skip
    raise ValueError(f"end must be robot_robot or robot_wall, not {end!r}")


def failure_map(
    genes: np.ndarray,
    config: TaskConfig = POSTEVALUATION,
    spec: RunSpec = RunSpec(repeats=FAILURES_REPEATS),
) -> dict:
    """The postevaluation's trials (P1..P12 x `spec.repeats` per environment of `spec.envs`,
    seed `spec.seed`) under `config` (the postevaluation's rules, the team, hardware and
    controller), and for each that ends at a collision who hit what and where (`locate`). The
    postevaluation runs on `spec`'s workers (local processes or a Dask scheduler); the few
    traced trials in this process."""
    genes = np.asarray(genes, dtype=float)
    _, rows = postevaluate([Genotype(genes, "genotype", "")], config, spec)
    envs, repeats, cycles, seed = spec.envs, spec.repeats, config.cycles, spec.seed
    kinds = config.layout.kinds
    failures = []
    for row in rows:
        if row["end"] not in COLLISION_ENDS:
            continue
        start = int(row["start"].removeprefix("P")) - 1
        rec = trace_trial(genes, Trial(0, row["env"], row["seed"], start), config)
        same = rec.result["end"] == row["end"] and int(rec.result["cycles"]) == row["cycles"]
        where = locate(rec.pose[-1], row["end"], row["env"], kinds) if same else {}
        failures.append({**{k: row[k] for k in ("env", "start", "repeat", "seed", "end",
                                                  "cycles")}, "traced": same, **where})  # fmt: skip
    counts: dict = {}
    for env in envs:
        env_rows = [r for r in rows if r["env"] == env]
        by = {}
        for f in (f for f in failures if f["env"] == env and f["traced"]):
            key = f"{f['end']}: {f['kinds']} at {f['surface']}, {f['region']}"
            by[key] = by.get(key, 0) + 1
        counts[env] = {
            "trials": len(env_rows),
            "ends": {
                e: sum(r["end"] == e for r in env_rows)
                for e in ("success", "robot_robot", "robot_wall", "timeout")
            },  # fmt: skip
            "collisions_by_place": dict(sorted(by.items(), key=lambda kv: -kv[1])),
        }
    return {
        "kind": "swarmjoco failures",
        "settings": {
            "envs": list(envs),
            "repeats": repeats,
            "cycles": cycles,
            "seed": seed,
            "config": config.to_dict(),
        },  # fmt: skip
        "envs": counts,
        "failures": failures,
    }


def failure_files() -> dict[str, str]:
    return {"json": "failures.json", "csv": "failures.csv", "figure": "failures.png"}


def failures_csv(report: dict) -> str:
    buf = io.StringIO()
    cols = ["env", "start", "repeat", "seed", "end", "cycles", "traced", "kinds", "surface",
            "region", "x", "y", "gap_m"]  # fmt: skip
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for f in report["failures"]:
        w.writerow([f"{f[c]:.4f}" if isinstance(f.get(c), float) else f.get(c, "") for c in cols])
    return buf.getvalue()


def failures_figure(report: dict):
    """One panel per environment: where each collision happened over the arena."""
    from matplotlib.figure import Figure

    from swarmjoco.figures import LIGHT_COLOR, WALL_COLOR

    envs = report["settings"]["envs"]
    fig = Figure(figsize=(6.2 * len(envs), 4.2))
    axes = fig.subplots(1, len(envs), squeeze=False)
    styles = {"IR": ("o", "tab:red"), "AL": ("^", "tab:orange")}
    for ax, env in zip(axes[0], envs, strict=True):
        wall = arena_outline()
        ax.plot(wall[:, 0], wall[:, 1], color=WALL_COLOR, lw=3.0)
        lx, ly = geometry.LIGHT_POSITIONS[env]
        ax.plot([lx], [ly], marker="*", ms=14, color=LIGHT_COLOR, mec="black", ls="none")
        fs = [f for f in report["failures"] if f["env"] == env and f["traced"]]
        for kind, (marker, colour) in styles.items():
            pts = [(f["x"], f["y"]) for f in fs if f["end"] == "robot_wall" and f["kinds"] == kind]
            if pts:
                ax.plot(*np.array(pts).T, marker, color=colour, ms=6, alpha=0.8, ls="none",
                        label=f"R_{kind} hits a wall ({len(pts)})")  # fmt: skip
        pts = [(f["x"], f["y"]) for f in fs if f["end"] == "robot_robot"]
        if pts:
            ax.plot(*np.array(pts).T, "x", color="tab:purple", ms=7, mew=2, ls="none",
                    label=f"robots collide ({len(pts)}, midpoint)")  # fmt: skip
        e = report["envs"][env]["ends"]
        n = report["envs"][env]["trials"]
        ax.set_title(f"Env. {env}: {e['success']} of {n} succeed; robot-wall {e['robot_wall']}, "
                     f"robot-robot {e['robot_robot']}, timeout {e['timeout']}",
                     fontsize="medium")  # fmt: skip
        ax.set_aspect("equal")
        ax.set_xlim(-geometry.CORRIDOR_X - 0.05, geometry.CORRIDOR_X + 0.05)
        ax.set_ylim(geometry.LEG_END_Y - 0.05, geometry.CORRIDOR_Y + 0.05)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize="x-small", loc="lower center")
    fig.suptitle("Where the postevaluation's trials end at a collision", fontsize="medium")
    fig.tight_layout()
    return fig


def write_failures(out: str | os.PathLike, report: dict) -> dict[str, str]:
    out = Path(out)
    files = {k: out / name for k, name in failure_files().items()}
    png = png_bytes(failures_figure(report))
    atomic_write_text(files["csv"], failures_csv(report))
    atomic_write_bytes(files["figure"], png)
    write_json(files["json"], {**report, "files": {k: v.name for k, v in files.items()}})
    return {k: str(v) for k, v in files.items()}
