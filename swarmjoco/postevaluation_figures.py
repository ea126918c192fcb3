"""Table 1 and Fig. 6 of a postevaluation (paper sec. 8.1), drawn from its report alone.

`table1_markdown` is the paper's Table 1 (with `by_start_markdown` below it, not the paper's:
success by start position) and `success_figure` its Fig. 6 (success rate per group with 95%
intervals), both of the report `swarmjoco.postevaluation.postevaluate` returns (or `combine`, or
a postevaluation.json read back); `postevaluation.write_postevaluation` writes them as table1.md
and success.png.
"""

from __future__ import annotations

import textwrap

import numpy as np

from swarmjoco.task import TaskConfig


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{x:.1f}"


def _count(n: int, noun: str) -> str:
    """'1 repetition', '2 repetitions'."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def table1_markdown(report: dict) -> str:
    """The paper's Table 1 for these genotypes, as Markdown.

    Columns: 1 group; 2-3 success % in Env. L, R; 4-5 failures by collision (% of the trials);
    6-7 mean final centroid-to-light distance (cm); 8-9 its standard deviation (cm). The paper's
    text names columns 4-5 (Env. R is "sensibly better"), 6-7 (mean distances) and 8-9 (their
    standard deviations); that 2-3 are the success rates shown in Fig. 6 is our reading.
    """

    def cell(entry: dict | None, what: str) -> str:
        if entry is None:
            return "–"
        if what == "success":
            return _pct(100.0 * entry["success_rate"])
        if what == "collision":
            return _pct(entry["collision_failure_pct"])
        return _pct(100.0 * entry["final_distance"][what])

    head = (
        "| Group | Success Env. L (%) | Success Env. R (%) | Collision failures Env. L (%) "
        "| Collision failures Env. R (%) | Mean distance Env. L (cm) | Mean distance Env. R (cm) "
        "| Std distance Env. L (cm) | Std distance Env. R (cm) |"
    )
    lines = [head, "|" + "---|" * 9]
    for g in report["genotypes"]:
        el, er = g["envs"].get("L"), g["envs"].get("R")
        cells = [f"n. {g['index'] + 1} ({g['label']})"]
        for what in ("success", "collision", "mean", "std"):
            cells += [cell(el, what), cell(er, what)]
        lines.append("| " + " | ".join(cells) + " |")
    s = report["settings"]
    note = (
        f"\n{_count(s['starts'], 'start')} x {_count(s['repeats'], 'repetition')} per "
        f"environment, {s['cycles']} cycles, "
        f"a trial fails once more than {s['collisions_allowed']} collisions are counted "
        "(a robot-robot contact counts 2); seed "
        f"{s['seed']}. Collision failures are robot-robot plus robot-wall, in % of all trials; "
        "distances are centroid to light at the end of each trial (all trials). The paper's text "
        "names columns 4-5, 6-7 and 8-9; that 2-3 are the success rates of Fig. 6 is our "
        "reading.\n"
    )
    return (
        "# Table 1: postevaluation\n\n" + "\n".join(lines) + "\n" + note + by_start_markdown(report)
    )


def _start_key(name: str) -> tuple[int, str]:
    """P1 < P2 < ... < P10 (not P1 < P10 < P2)."""
    digits = name.lstrip("P")
    return (int(digits), name) if digits.isdigit() else (10**9, name)


def by_start_markdown(report: dict) -> str:
    """Not the paper's: each group's success % from each start position in each environment,
    which shows the starts its failures come from (the starts P1-P12: docs/model.md, sec. 9)."""
    starts = sorted(
        {
            p
            for g in report["genotypes"]
            for e in g["envs"].values()
            for p in e.get("per_start", {})
        },
        key=_start_key,
    )
    if not starts:
        return ""
    lines = [
        "| Group | Env. | " + " | ".join(starts) + " |",
        "|" + "---|" * (len(starts) + 2),
    ]
    for g in report["genotypes"]:
        for env, entry in g["envs"].items():
            per = entry.get("per_start", {})
            cells = [
                _pct(100.0 * per[p]["success_rate"]) if p in per and per[p]["trials"] else "–"
                for p in starts
            ]
            lines.append(f"| n. {g['index'] + 1} | {env} | " + " | ".join(cells) + " |")
    repeats = report["settings"]["repeats"]
    return (
        "\n## Success by start (%), not the paper's\n\n"
        + "\n".join(lines)
        + f"\n\n{_count(repeats, 'trial')} per start and environment.\n"
    )


LABEL_CHARS = 14  # a group's label is wrapped to lines of this many characters at most
ENV_FACE = {"L": "0.25", "R": "white"}  # Fig. 6: dark Env. L, white Env. R, black outlines


def success_figure(report: dict):
    """Fig. 6: success rate per genotype, dark Env. L, white Env. R, with 95% intervals.

    Every bar carries its value above it, so a 0% bar (no height) still reads as one; error
    bars are black, as their legend entry.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    gens = report["genotypes"]
    envs = report["settings"]["envs"]
    # a label wider than its group's place is wrapped (at spaces and hyphens), so that
    # neighbouring labels never run into each other
    names = [textwrap.fill(g["label"], LABEL_CHARS) for g in gens]
    fig = Figure(figsize=(max(4.0, 1.1 * len(gens) + 1.8) + 3.0, 4.0))
    ax = fig.add_subplot()
    width = 0.38
    x = np.arange(len(gens))
    for k, e in enumerate(envs):
        off = (k - (len(envs) - 1) / 2) * width
        rate = np.array([100.0 * g["envs"][e]["success_rate"] for g in gens])
        ci = np.array([g["envs"][e]["ci95"] for g in gens]) * 100.0
        err = np.stack([rate - ci[:, 0], ci[:, 1] - rate])
        ax.bar(
            x + off, rate, width, color=ENV_FACE[e], edgecolor="black", lw=1.0, label=f"Env. {e}"
        )
        # a 0% bar has no height: its outline on the zero line and its value keep it visible
        ax.plot(x + off, rate, ls="none", marker="_", ms=width * 40, mew=1.5, color="black")
        ax.errorbar(x + off, rate, yerr=err, fmt="none", ecolor="black", elinewidth=1.0, capsize=3)
        for xi, r, hi in zip(x + off, rate, ci[:, 1], strict=True):
            ax.text(xi, hi + 1.5, f"{r:.0f}", ha="center", va="bottom", fontsize="x-small")
    ticks = [f"n. {g['index'] + 1}\n{name}" for g, name in zip(gens, names, strict=True)]
    ax.set_xticks(x, ticks, fontsize="small")
    ax.set_xlabel("group (genotype)")
    ax.set_ylabel("successful trials (%)")
    ax.set_ylim(-2, 112)
    ax.axhline(0, color="black", lw=0.6)
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], color="black", marker="_", ms=8, lw=1.0))
    labels.append("95% interval (Clopper-Pearson)")
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    s = report["settings"]
    world = ""
    if isinstance(s.get("config"), dict):
        from swarmjoco.figures import world_note

        world = world_note(TaskConfig(**s["config"]).layout.describe())
    ax.set_title(
        f"Postevaluation: {s['repeats'] * s['starts']} trials per environment\n"
        f"({s['starts']} starts x {s['repeats']}), {s['cycles']} cycles"
        + (f"\n{world}" if world else ""),
        fontsize="small",
    )
    fig.tight_layout()
    return fig
