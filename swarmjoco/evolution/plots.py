"""Evolution's figures: a run's fitness and validated success, several runs' best (Fig. 4),
and cma-mae's elite archive as a heat map."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarmjoco.evolution.optimisers.cma_mae import mae_grid
from swarmjoco.figures import legend_entry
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
    """fig4.png: `runs_figure` written to `path`."""
    _save(runs_figure(curves), path)


def runs_figure(curves: dict):
    """The best fitness per generation of several runs, like the paper's Fig. 4.

    Every run is named in a legend below the plot (the figure grows with it, so the plot keeps
    its size whatever the number of runs); past ten runs the colours repeat with another line
    style.
    """
    from matplotlib.figure import Figure

    labels = [legend_entry(str(k)) for k in curves]
    lines = sum(label.count("\n") + 1 for label in labels)
    fig = Figure(figsize=(7.0, 4.0 + 0.2 * lines), layout="constrained")
    ax = fig.subplots()
    styles = ("-", "--", ":", "-.")
    for i, (label, best) in enumerate(zip(labels, curves.values(), strict=True)):
        ax.plot(np.arange(len(best)), best, color=f"C{i % 10}", ls=styles[(i // 10) % 4], lw=1.0,
                label=label)  # fmt: skip
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (cm, mean of the trials)")
    ax.set_title("best group per generation")
    ax.grid(alpha=0.3)
    if curves:
        fig.legend(loc="outside lower center", fontsize=7, ncols=1, frameon=False)
    return fig


MEASURE_LABELS = {
    "turn_contingency": "turn contingency c = P(left | Env. L) - P(left | Env. R)",
    "eta_emitted": "mean emitted eta (all robots)",
    "eta_IR": "mean emitted eta of the R_IR",
    "eta_AL": "mean emitted eta of R_AL",
    "cohesive_share": "share of cohesive cycles (S_t = 0)",
    "al_ahead": "R_AL's lead on the R_IR towards the light (m)",
}


def plot_archive(path: Path, label: str, params, st) -> None:
    """cma-mae's elite archive: each cell's elite's mean fitness (colour) and its number of
    evaluations (the figure in the cell), over the two archive descriptors."""
    from fractions import Fraction

    from matplotlib.figure import Figure
    from matplotlib.ticker import FixedLocator

    dims, ranges = mae_grid(params)
    a = st.optimiser.arrays
    n = np.asarray(a["elite_n"]).reshape(dims)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, np.asarray(a["elite_fsum"]).reshape(dims) / n, np.nan)
    fig = Figure(figsize=(7.5, 5.2), layout="constrained")
    ax = fig.subplots()
    (x0, x1), (y0, y1) = ranges
    im = ax.imshow(
        mean.T,
        origin="lower",
        extent=(x0, x1, y0, y1),
        aspect="auto",
        cmap="viridis",
        vmin=0.0,
        vmax=max(1.0, float(np.nanmax(mean))) if np.any(n > 0) else 1.0,
        interpolation="nearest",
    )
    ax.set_facecolor("#eeeeee")
    bx = np.linspace(x0, x1, dims[0] + 1)
    by = np.linspace(y0, y1, dims[1] + 1)
    small = dims[0] * dims[1] <= 400
    for i, j in zip(*np.nonzero(n), strict=True):
        if small:
            ax.text(
                0.5 * (bx[i] + bx[i + 1]),
                0.5 * (by[j] + by[j + 1]),
                str(int(n[i, j])),
                ha="center",
                va="center",
                fontsize=7,
                color="white" if mean[i, j] < 0.6 * np.nanmax(mean) else "black",
            )
    names = params.mae_measures
    for axis, name, edges, ticks in ((ax.xaxis, names[0], bx, ax.set_xticks),
                                     (ax.yaxis, names[1], by, ax.set_yticks)):  # fmt: skip
        axis.set_minor_locator(FixedLocator(edges))
        if name == "turn_contingency":  # the values c takes: j / h, h = trials / 2
            h = params.trials // 2
            ticks(
                np.arange(-h, h + 1) / h,
                [str(Fraction(j, h)) for j in range(-h, h + 1)],
                fontsize=7,
            )
    ax.grid(which="minor", color="white", lw=0.6)
    ax.tick_params(which="minor", length=0)
    ax.set_xlabel(MEASURE_LABELS.get(names[0], names[0]))
    ax.set_ylabel(MEASURE_LABELS.get(names[1], names[1]))
    filled = int(np.sum(n > 0))
    ax.set_title(
        f"{label}\nelite archive: {filled} of {n.size} cells; colour: mean fitness over the "
        "elite's evaluations, figure: their number",
        fontsize=9,
    )
    fig.colorbar(im, ax=ax, label="elite's mean fitness (cm)")
    _save(fig, path)
