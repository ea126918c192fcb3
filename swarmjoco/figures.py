"""The one figure style: a colour per robot (every plot and the video), scene colours, DPI, PNG.

Every PNG the package writes goes through `png_bytes`/`save_png` (one DPI); font sizes are
matplotlib's relative ones ("small", "medium") on its default base; both trajectory plots (Fig. 7
and `replay`'s) are `draw_trajectories`.

robot0 and robot1 (both R_IR) are blue and bluish green, robot2 (R_AL) is black: three colours
that stay apart in print, on screen and for the common colour-vision deficiencies (Okabe & Ito's
palette), and none of them is the orange of a heading bar, the yellow of the light or the blue
to magenta of a loudspeaker in the video. Larger teams (up to 7 robots, the most a start circle
in the corridor holds) go on with Okabe & Ito's reddish purple, sky blue and vermillion and a
mid grey, and with their own line styles, so that two robots differ in colour or style or both.
"""

from __future__ import annotations

import io
import textwrap
from pathlib import Path

from swarmjoco import geometry

# robot0, robot1 (R_IR), robot2 (R_AL): the paper's team; robot3..robot6 for larger teams
ROBOT_COLORS = ("#0072B2", "#009E73", "#1A1A1A", "#CC79A7", "#56B4E9", "#D55E00", "#8C8C8C")
ROBOT_LINESTYLES = ("-", "--", "-", "-.", ":", "--", "-.")  # the two R_IR also differ in style
WALL_COLOR = (0.42, 0.30, 0.22)  # the walls' material in models/arena.xml
LIGHT_COLOR = "gold"
DPI = 120


def robot_color(i: int) -> str:
    """The colour of robot i (0..6) in every figure and in the video."""
    return ROBOT_COLORS[i % len(ROBOT_COLORS)]


def robot_rgba(i: int) -> tuple[float, float, float, float]:
    """robot_color(i) as an RGBA tuple in [0, 1] (MuJoCo geoms, PIL text)."""
    h = robot_color(i).lstrip("#")
    return (*(int(h[k : k + 2], 16) / 255.0 for k in (0, 2, 4)), 1.0)


def robot_label(i: int, kinds=geometry.ROBOT_KINDS) -> str:
    """'robot0 (R_IR)', 'robot1 (R_IR)', 'robot2 (R_AL)' (`kinds`: the team's types)."""
    return f"robot{i} (R_{kinds[i]})"


def robot_style(i: int, kinds=geometry.ROBOT_KINDS) -> dict:
    """Keyword arguments of a line of robot i of a team of `kinds`: colour, style, label."""
    return {
        "color": robot_color(i),
        "ls": ROBOT_LINESTYLES[i % len(ROBOT_LINESTYLES)],
        "label": robot_label(i, kinds),
    }


LEGEND_CHARS = 95  # characters per line of a legend entry below a 7-8 inch wide figure


def legend_entry(text: str) -> str:
    """A legend entry below a figure, wrapped to its width (long run settings otherwise run off
    the page); count its lines to size the figure."""
    return "\n".join(textwrap.wrap(text, LEGEND_CHARS))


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


def world_note(described: dict | None) -> str:
    """What a figure's title says of a team and hardware other than the paper's, "" for the
    paper's: `described` is `team.Layout.describe()` (as a report's "team" entry holds it), e.g.
    "team IR,IR,IR,AL, mics +90/-90 deg, light sensors +60/-60 deg, IR range 0.2 m"."""
    d = described or {}
    parts = []
    if d.get("team", ",".join(geometry.ROBOT_KINDS)) != ",".join(geometry.ROBOT_KINDS):
        parts.append(f"team {d['team']}")
    for key, what in (("mic_angles_deg", "mics"), ("light_angles_deg", "light sensors")):
        if key in d:
            a, b = d[key]
            parts.append(f"{what} {a:+g}/{b:+g} deg")
    if "ir_range" in d:
        parts.append(f"IR range {d['ir_range']:g} m")
    return ", ".join(parts)


# ----------------------------------------------------------------------------------------------
# The scene's colours, shared by the video (swarmjoco.rendering) and the Foxglove scene
# (swarmjoco.recording_messages)
KIND_RGBA = {"IR": (0.35, 0.35, 0.40, 1.0), "AL": (0.95, 0.95, 0.92, 1.0)}  # as in the scene
HEADING_RGBA = (1.0, 0.45, 0.0, 1.0)
LIGHT_RGBA = (1.0, 0.85, 0.1, 1.0)


def eta_rgba(eta):
    """Colour of a loudspeaker emitting eta in [0, 1]: dark blue (silent) to bright magenta."""
    import numpy as np

    e = np.clip(np.asarray(eta, dtype=float), 0.0, 1.0)[..., None]
    lo, hi = np.array([0.10, 0.12, 0.30, 1.0]), np.array([1.0, 0.10, 0.85, 1.0])
    return (1.0 - e) * lo + e * hi


def speaker_radius(eta):
    """Drawn radius (m) of a loudspeaker emitting eta: 0.010 m when silent, 0.036 m at eta = 1."""
    import numpy as np

    return 0.010 + 0.026 * np.clip(np.asarray(eta, dtype=float), 0.0, 1.0)


# ----------------------------------------------------------------------------------------------
# Figures and the one trajectory plot
def arena_outline():
    """The closed inverted-U boundary of the free space (docs/model.md, Arena): (9, 2), closed."""
    import numpy as np

    cx, cy, lx, ly = (
        geometry.CORRIDOR_X,
        geometry.CORRIDOR_Y,
        geometry.LEG_INNER_X,
        geometry.LEG_END_Y,
    )
    return np.array(
        [
            (-cx, cy),
            (cx, cy),
            (cx, ly),
            (lx, ly),
            (lx, -cy),
            (-lx, -cy),
            (-lx, ly),
            (-cx, ly),
            (-cx, cy),
        ]  # fmt: skip
    )


def draw_trajectories(
    ax, pose, light_xy, title: str = "", note: str = "", kinds=geometry.ROBOT_KINDS
) -> None:
    """Paths (pose (T, N, 3)) over the walls and the light, start (circle) and end (square)
    marked, each robot in its colour (Fig. 7; `swarmjoco replay`'s trajectory.png); `kinds`:
    the team's types."""
    from matplotlib.patches import Circle

    from swarmjoco.task import LIGHT_REACHED

    wall = arena_outline()
    ax.plot(wall[:, 0], wall[:, 1], color=WALL_COLOR, lw=3.0, solid_capstyle="projecting")
    if light_xy is not None:
        lx, ly = (float(v) for v in light_xy)
        ax.add_patch(Circle((lx, ly), LIGHT_REACHED, color=LIGHT_COLOR, alpha=0.35, lw=0))
        ax.plot([lx], [ly], marker="*", ms=14, color=LIGHT_COLOR, mec="black", ls="none",
                label=f"light (zone of {LIGHT_REACHED:.2f} m)")  # fmt: skip
    for r in range(pose.shape[1]):
        st = robot_style(r, kinds)
        ax.plot(pose[:, r, 0], pose[:, r, 1], lw=1.1, **st)
        c = st["color"]
        ax.plot(*pose[0, r, :2], "o", ms=6, mfc="white", mec=c, mew=1.5)
        ax.plot(*pose[-1, r, :2], "s", ms=6, mfc=c, mec=c)
    ax.plot([], [], "o", ms=6, mfc="white", mec="black", ls="none", label="start (t = 0)")
    ax.plot([], [], "s", ms=6, color="black", ls="none", label="end of the trial")
    ax.set_aspect("equal")
    ax.set_xlim(-geometry.CORRIDOR_X - 0.05, geometry.CORRIDOR_X + 0.05)
    ax.set_ylim(geometry.LEG_END_Y - 0.05, geometry.CORRIDOR_Y + 0.05)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if title:
        ax.set_title(title, fontsize="medium")
    if note:  # in the solid block between the legs, where no path can go
        ax.text(0.0, -0.5, note, ha="center", va="center", fontsize="small", color="white",
                bbox={"facecolor": "tab:red", "edgecolor": "none"})  # fmt: skip
