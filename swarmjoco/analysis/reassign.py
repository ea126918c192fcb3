"""Role change during a trial (paper sec. 9): from cycle k the robots' sensors are reassigned.

"An online reassignment of the association between an agent's sensors and the network's input
neurons": from cycle k each robot feeds its network the inputs of its new type (an R_IR becomes
R_AL or back; docs/model.md, Teams and hardware). The test runs the postevaluation starts twice
on the same seeds: with the change at cycle k, and with it after the trial's end (the control:
the same sensors and noise draws, so a trial's inputs are identical up to cycle k - 1).
"""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np

from swarmjoco.errors import Param, ParameterError
from swarmjoco.figures import png_bytes, world_note
from swarmjoco.io import atomic_write_bytes, write_json
from swarmjoco.parallel import TrialJob, progress_bar, run_trial_jobs
from swarmjoco.postevaluation import check_rules, outcome_summary, postevaluation_trials
from swarmjoco.runspec import RunSpec
from swarmjoco.task import POSTEVALUATION, TaskConfig
from swarmjoco.team import parse_team

REASSIGN_CYCLE = 1000
REASSIGN_REPEATS = 2


def swapped_team(kinds: tuple[str, ...]) -> tuple[str, ...]:
    """The default change: the first R_IR and the first R_AL swap types."""
    kinds = list(kinds)
    if "IR" in kinds and "AL" in kinds:
        i, a = kinds.index("IR"), kinds.index("AL")
        kinds[i], kinds[a] = "AL", "IR"
    return tuple(kinds)


def reassignment_test(
    genes: np.ndarray,
    after=None,
    cycle: int = REASSIGN_CYCLE,
    config: TaskConfig = POSTEVALUATION,
    spec: RunSpec = RunSpec(repeats=REASSIGN_REPEATS),
) -> dict:
    """Success and failure causes with the role change at `cycle` and without it; JSON-ready.

    Args:
      after: the types from `cycle` on ("AL,IR,IR", ...); default: the first R_IR and the first
        R_AL swap.
      config: the trials' rules (the postevaluation's) and the team and hardware before the
        change (default the paper's); the change is set on it.
      spec: the trials (P1..P12 x repeats in each of its envs, from its seed) and their workers.
    """
    check_rules(config)
    before, cycles = config.team, config.cycles
    after = swapped_team(before) if after is None else parse_team(after)
    if after == before:
        raise ValueError(f"the team after the change ({','.join(after)}) equals the one before")
    if not 1 <= cycle <= cycles:
        raise ParameterError(
            f"the change cycle must be in 1..{cycles} (", Param("config.cycles"), f"), not {cycle}"
        )
    configs = {
        "reassigned": replace(config, reassign_cycle=cycle, reassign_team=after),
        "control": replace(config, reassign_cycle=cycles + 1, reassign_team=after),
    }
    envs, repeats, seed = spec.envs, spec.repeats, spec.seed
    n_starts = configs["control"].layout.n_starts
    per_env = {e: tuple(postevaluation_trials(1, [e], repeats, seed, n_starts)[0]) for e in envs}
    rows = []
    total = 2 * sum(len(t) for t in per_env.values())
    with progress_bar(total, "reassignment", spec.progress) as bar:
        for name, changed in configs.items():
            results = run_trial_jobs(
                np.atleast_2d(genes),
                [TrialJob(per_env[e]) for e in envs],
                changed,
                spec.workers,
                spec.scheduler,
                progress=bar.update,
            )
            for e, r in zip(envs, results, strict=True):
                s = outcome_summary(r)
                rows.append(
                    {
                        "env": e,
                        "condition": name,
                        "trials": s["trials"],
                        "success_pct": 100.0 * s["success_rate"],
                        "ci95_pct": [100.0 * v for v in s["ci95"]],
                        "failure_pct": s["failure_pct"],
                    }
                )
    return {
        "kind": "swarmjoco reassignment test",
        "settings": {
            "team_before": ",".join(before),
            "team_after": ",".join(after),
            "cycle": cycle,
            "envs": list(envs),
            "repeats": repeats,
            "starts": n_starts,
            "cycles": cycles,
            "seed": seed,
            "control": "the same trials with the change after their end (same sensors, noise)",
            "config": configs["reassigned"].to_dict(),
        },
        "conditions": rows,
    }


CONDITION_FACE = {"control": "white", "reassigned": "0.35"}
CONDITION_LABEL = {"control": "control: no change", "reassigned": "types changed at cycle K"}


def reassignment_figure(report: dict):
    """Success with and without the role change, per environment, with 95% intervals; every bar
    carries its value (a 0% bar has no height)."""
    from matplotlib.figure import Figure

    s = report["settings"]
    envs = s["envs"]
    fig = Figure(figsize=(2.2 * len(envs) + 4.4, 4.0))
    ax = fig.add_subplot()
    width = 0.38
    for k, cond in enumerate(("control", "reassigned")):
        rows = {r["env"]: r for r in report["conditions"] if r["condition"] == cond}
        x = np.arange(len(envs)) + (k - 0.5) * width
        rate = np.array([rows[e]["success_pct"] for e in envs])
        ci = np.array([rows[e]["ci95_pct"] for e in envs])
        ax.bar(x, rate, width, color=CONDITION_FACE[cond], edgecolor="black", lw=1.0,
               label=CONDITION_LABEL[cond].replace("K", str(s["cycle"])))  # fmt: skip
        ax.plot(x, rate, ls="none", marker="_", ms=width * 40, mew=1.5, color="black")
        ax.errorbar(x, rate, yerr=np.stack([rate - ci[:, 0], ci[:, 1] - rate]), fmt="none",
                    ecolor="black", elinewidth=1.0, capsize=3)  # fmt: skip
        for xi, r, hi in zip(x, rate, ci[:, 1], strict=True):
            ax.text(xi, hi + 1.5, f"{r:.0f}", ha="center", va="bottom", fontsize="x-small")
    ax.set_xticks(np.arange(len(envs)), [f"Env. {e}" for e in envs])
    ax.set_ylabel("successful trials (%)")
    ax.set_ylim(-2, 112)
    ax.axhline(0, color="black", lw=0.6)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small",
              title="95% intervals:\nClopper-Pearson", title_fontsize="x-small")  # fmt: skip
    world = world_note(_hardware(s))  # the teams are in the first line
    ax.set_title(
        f"Role change: {s['team_before']} -> {s['team_after']} from cycle {s['cycle']}\n"
        f"{s['starts'] * s['repeats']} trials per bar ({s['starts']} starts x {s['repeats']}), "
        f"{s['cycles']} cycles" + (f"\n{world}" if world else ""),
        fontsize="small",
    )
    fig.tight_layout()
    return fig


def _hardware(settings: dict) -> dict:
    """The hardware entries of `team.Layout.describe()` from a report's task config."""
    c = TaskConfig(**{**settings["config"], "reassign_cycle": None, "reassign_team": None})
    d = c.layout.describe()
    d.pop("team", None)
    return d


def reassignment_files() -> dict[str, str]:
    return {"json": "reassign.json", "figure": "reassign.png"}


def write_reassignment(out: str | os.PathLike, report: dict) -> dict[str, str]:
    files = {k: os.path.join(out, name) for k, name in reassignment_files().items()}
    png = png_bytes(reassignment_figure(report))  # drawn before anything is written
    write_json(files["json"], report)
    atomic_write_bytes(files["figure"], png)
    return files
