"""Shared figure style: one colour per robot (every plot and the video), resolution, PNG output.

robot0 and robot1 (both R_IR) are blue and bluish green, robot2 (R_AL) is black: three colours
that stay apart in print, on screen and for the common colour-vision deficiencies (Okabe & Ito's
palette), and none of them is the orange of a heading bar, the yellow of the light or the blue
to magenta of a loudspeaker in the video.
"""

from __future__ import annotations

import io
from pathlib import Path

from swarmjoco import geometry as g

ROBOT_COLORS = ("#0072B2", "#009E73", "#1A1A1A")  # robot0, robot1 (R_IR), robot2 (R_AL)
ROBOT_LINESTYLES = ("-", "--", "-")  # the two R_IR also differ in line style
WALL_COLOR = (0.42, 0.30, 0.22)  # the walls' material in models/arena.xml
LIGHT_COLOR = "gold"
DPI = 120


def robot_color(i: int) -> str:
    """The colour of robot i (0, 1, 2) in every figure and in the video."""
    return ROBOT_COLORS[i % len(ROBOT_COLORS)]


def robot_rgba(i: int) -> tuple[float, float, float, float]:
    """robot_color(i) as an RGBA tuple in [0, 1] (MuJoCo geoms, PIL text)."""
    h = robot_color(i).lstrip("#")
    return (*(int(h[k : k + 2], 16) / 255.0 for k in (0, 2, 4)), 1.0)


def robot_label(i: int) -> str:
    """'robot0 (R_IR)', 'robot1 (R_IR)', 'robot2 (R_AL)'."""
    return f"{g.ROBOT_NAMES[i]} (R_{g.ROBOT_KINDS[i]})"


def robot_style(i: int) -> dict:
    """Keyword arguments of a line of robot i: colour, line style, legend label."""
    return {
        "color": robot_color(i),
        "ls": ROBOT_LINESTYLES[i % len(ROBOT_LINESTYLES)],
        "label": robot_label(i),
    }


def png_bytes(fig) -> bytes:
    """The figure as PNG data (rendered before any file is touched)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def save_png(fig, path: str | Path) -> Path:
    """Write the figure to `path` atomically (a temporary file, then a rename)."""
    from swarmjoco.io import atomic_write_bytes

    path = Path(path)
    atomic_write_bytes(path, png_bytes(fig))
    return path


def trial_note(trial: dict | None) -> str:
    """A figure line saying which trial it shows and how it ended, loudly if not a success."""
    if not trial:
        return ""
    text = (
        f"{trial.get('start', '?')} repetition {trial.get('repeat', '?')}: {trial['end']} after "
        f"{trial['cycles']} cycles"
    )
    if trial.get("end") != "success":
        text += "  (FAILED trial: not a success, shown because of --allow-failure)"
    return text
