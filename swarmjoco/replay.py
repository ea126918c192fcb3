"""Replay plots: the trajectory and sensor traces of one trial as PNG files (`swarmjoco replay`).

Drawn from a `swarmjoco.trace.TrialTrace` alone: `replay` reads an MCAP recording back
(`swarmjoco.recording.read_mcap`) and plots its trace; `replay_plots` plots any trace, of the
paper's team or of any other (one panel per robot, per R_IR, per light-sensing robot).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from swarmjoco.figures import (
    draw_trajectories,
    robot_color,
    robot_label,
    robot_style,
    save_png,
    world_note,
)
from swarmjoco.trace import TrialTrace

REPLAY_FILES = ("trajectory.png", "sound.png", "ir.png", "light.png", "eta.png", "wheels.png")
IR_INPUT_NAMES = ("N1 front-left", "N2 rear-left", "N3 rear-right", "N4 front-right")


def _figure(nrows: int, ncols: int = 1, size=(9.0, 6.0)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True)
    return fig, axes


def _world(trace: TrialTrace, title: str) -> str:
    """`title`, with a second line naming a team or hardware other than the paper's."""
    world = world_note(trace.layout.describe())
    return f"{title}\n{world}" if world else title


def _title(trace: TrialTrace) -> str:
    r = trace.result
    if not r:
        return _world(trace, f"Env. {trace.env}: unfinished recording ({trace.n_cycles} cycles)")
    start = "random" if trace.start is None else f"P{trace.start + 1}"
    return _world(
        trace,
        f"Env. {trace.env}, start {start}, seed {trace.seed}: {r['end']}, {r['cycles']} cycles, "
        f"fitness {r['fitness']:.1f} cm, final distance {r['final_distance']:.3f} m",
    )


def plot_trajectory(trace: TrialTrace, path: Path) -> Path:
    """The robots' paths over the arena walls and the light (figures.draw_trajectories)."""
    fig, axes = _figure(1, 1, size=(9.0, 4.6))
    draw_trajectories(axes[0, 0], trace.pose, trace.light_xy, _title(trace), kinds=trace.kinds)
    return save_png(fig, path)


def _per_robot(trace: TrialTrace, path: Path, title: str, series: Callable, ylabel: str) -> Path:
    """One panel per robot; `series(i)` yields (label, values, style) for robot i."""
    t, n = trace.time, trace.n_robots
    fig, axes = _figure(n, 1, size=(9.0, 7.0 * n / 3))
    for i in range(n):
        ax = axes[i, 0]
        for name, values, style in series(i):
            ax.plot(t, values, label=name, lw=1.0, **style)
        ax.set_ylabel(ylabel)
        ax.set_title(robot_label(i, trace.kinds), fontsize=9, color=robot_color(i))
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    axes[-1, 0].set_xlabel("simulated time (s)")
    fig.suptitle(_world(trace, title))
    return save_png(fig, path)


def replay_plots(trace: TrialTrace, out_dir: str | Path) -> list[Path]:
    """Draw a trace's trajectory and sensor plots into `out_dir`; returns the PNG paths."""
    out_dir = Path(out_dir)
    t = trace.time
    paths = [plot_trajectory(trace, out_dir / "trajectory.png")]

    def sound_series(i):
        for s, mic in enumerate(("S1", "S2")):
            yield mic, trace.sound[:, i, s], {"color": f"C{s}"}
            yield f"{mic} self", trace.sound_self[:, i, s], {"color": f"C{s}", "ls": ":"}
            yield f"{mic} non-self", trace.sound_nonself[:, i, s], {"color": f"C{s}", "ls": "--"}

    paths.append(
        _per_robot(
            trace,
            out_dir / "sound.png",
            "sound per robot and microphone: reading (solid, noisy), noise-free self (dotted) "
            "and non-self (dashed)",
            sound_series,
            "sound (0-1)",
        )
    )

    kinds, layout = trace.kinds, trace.layout
    ir_robots = layout.ir or (None,)  # a team without R_IR: one empty panel that says so
    fig, axes = _figure(len(ir_robots), 1, size=(9.0, 5.5 * max(2, len(ir_robots)) / 2))
    for row, i in enumerate(ir_robots):
        ax = axes[row, 0]
        if i is None:
            ax.set_title("no R_IR in this team", fontsize=9)
            continue
        for n in range(4):
            ax.plot(t, trace.inputs[:, i, n], lw=1.0, label=IR_INPUT_NAMES[n])
        ax.set_title(robot_label(i, kinds), fontsize=9, color=robot_color(i))
        ax.set_ylabel("IR input (0-1)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    axes[-1, 0].set_xlabel("simulated time (s)")
    fig.suptitle(_world(trace, "IR inputs (means of the IR groups)"))
    paths.append(save_png(fig, out_dir / "ir.png"))

    al_robots = layout.al_sensing or (None,)
    fig, axes = _figure(len(al_robots), 1, size=(9.0, 3.5 * len(al_robots)))
    for row, i in enumerate(al_robots):
        ax = axes[row, 0]
        if i is None:
            ax.set_title("no R_AL in this team", fontsize=9)
            continue
        light = trace.light_of(i)
        ax.plot(t, light[:, 0], lw=1.0, label="AL1 (left)")
        ax.plot(t, light[:, 1], lw=1.0, label="AL2 (right)")
        ax.set_title(robot_label(i, kinds), fontsize=9, color=robot_color(i))
        ax.set_ylabel("light reading (0-1)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    axes[-1, 0].set_xlabel("simulated time (s)")
    fig.suptitle(_world(trace, "ambient light readings"))
    paths.append(save_png(fig, out_dir / "light.png"))

    fig, axes = _figure(1, 1, size=(9.0, 3.5))
    ax = axes[0, 0]
    for i in range(trace.n_robots):
        ax.plot(t, trace.eta_heard[:, i], lw=1.0, **robot_style(i, kinds))
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("eta heard (0-1)")
    ax.set_xlabel("simulated time (s)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    fig.suptitle(_world(trace, "sound intensity heard (eta_heard: emitted the cycle before)"))
    paths.append(save_png(fig, out_dir / "eta.png"))

    def wheel_series(i):
        yield "left", trace.wheels[:, i, 0], {}
        yield "right", trace.wheels[:, i, 1], {}

    paths.append(
        _per_robot(
            trace, out_dir / "wheels.png", "commanded wheel speeds", wheel_series, "speed (m/s)"
        )
    )
    return paths


def replay(path: str | Path, out_dir: str | Path) -> list[Path]:
    """Read the recording at `path` and draw its plots into `out_dir` (nothing written on error)."""
    from swarmjoco.recording import read_mcap

    return replay_plots(read_mcap(path).trace(), out_dir)
