"""Evolution's figures: a run's fitness and validated success, several runs' best (Fig. 4)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarmjoco.figures import save_png as _save

ENV_COLOURS = {"L": "#1f4e9c", "R": "#d9822b"}  # Env. L blue, Env. R orange, in every figure
ENV_MARKERS = {"L": "o", "R": "s"}
ENV_LINES = {"L": "-", "R": "--"}  # equal values stay visible as one dashed over one solid line


def plot_fitness(
    path: Path,
    label: str,
    best: list,
    mean: list,
    points: list[dict] | None = None,
    cpu_hours: float = 0.0,
) -> None:
    """Best and mean fitness per generation; below, validated success against CPU-hours.

    `points` are the run's validations (run.validation_points): each shows the success, in Env. L
    and Env. R, of the best candidate validated then (markers) and of the champion so far (a step
    line drawn on to `cpu_hours`, what the run has spent).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 6.2), layout="constrained")
    ax, av = fig.subplots(2, 1, height_ratios=[3, 2])
    x = np.arange(len(best))
    dot = "." if len(best) <= 50 else None  # short runs: show the points
    ax.plot(x, best, color="black", lw=1.1, marker=dot, label="best of generation")
    ax.plot(x, mean, color="grey", lw=1.0, ls="--", marker=dot, label="population mean")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (cm, mean of the trials)")
    ax.set_title(f"{label}: best group per generation and population mean", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")

    points = points or []
    right = max([cpu_hours] + [p["cpu_seconds"] / 3600.0 for p in points])
    av.set_xlim(0.0, max(right, 1e-6) * 1.03)
    av.set_xlabel("evaluation CPU-hours (cumulative)")
    av.set_ylabel("validated success (%)")
    av.set_ylim(-3, 103)
    av.grid(alpha=0.3)
    if points:
        h = np.array([p["cpu_seconds"] for p in points]) / 3600.0
        for env, colour in ENV_COLOURS.items():
            cand = [100.0 * p["best"]["success"][env] for p in points]
            champ = [100.0 * p["champion"]["success"][env] for p in points]
            h_line, champ = np.append(h, max(right, h[-1])), champ + champ[-1:]
            av.plot(
                h,
                cand,
                ls="none",
                marker=ENV_MARKERS[env],
                ms=4,
                color=colour,
                alpha=0.6,
                label=f"Env. {env}: best candidate of the validation",
            )
            av.step(
                h_line,
                champ,
                where="post",
                color=colour,
                lw=1.5,
                ls=ENV_LINES[env],
                label=f"Env. {env}: champion so far",
            )
        n = points[-1]["best"]["trials"] // 2
        av.set_title(f"validation: P1-P12 x {n // 12} per environment, strict rule", fontsize=9)
        av.legend(fontsize=7, loc="upper left", ncols=2)
    else:
        av.text(
            0.5,
            0.5,
            "no validation yet",
            transform=av.transAxes,
            ha="center",
            va="center",
            color="grey",
        )
    _save(fig, path)


def plot_runs(path: Path, curves: dict) -> None:
    """The best fitness per generation of several runs, like the paper's Fig. 4."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.subplots()
    for i, (label, best) in enumerate(curves.items()):
        ax.plot(np.arange(len(best)), best, color=f"C{i % 10}", lw=1.0, label=label)
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (cm, mean of the trials)")
    ax.set_title("best group per generation")
    ax.grid(alpha=0.3)
    if curves:
        ax.legend(fontsize=7, ncols=2 if len(curves) > 5 else 1)
    _save(fig, path)
