"""rgb_array frames of an environment's state, drawn by the project's renderer (rendering.py).

A frame is what a video's frame of the same moment shows (`rendering.TrialRenderer`: the arena
from above, the robots in their colours with their headings and tags, each loudspeaker coloured
by the eta it sounds, the light's goal zone), with the cycle, the collisions so far and the eta
of each robot in its text band.
"""

from __future__ import annotations

import numpy as np

from swarmjoco import rendering
from swarmjoco.figures import robot_rgba
from swarmjoco.geometry import CONTROL_DT
from swarmjoco.team import Layout

RENDER_FPS = 10  # one frame per control cycle of 0.1 s is real time


def frame_text(
    env: str, cycle: int, collisions: int, kinds: tuple[str, ...], eta: np.ndarray, width: int
) -> list[rendering.Line]:
    """The text band of the state at the start of cycle `cycle` (after `cycle - 1` cycles)."""
    time = (cycle - 1) * CONTROL_DT
    side = "left" if env == "L" else "right"
    head = f"t = {time:6.1f} s   cycle {cycle}   C = {collisions}   Env. {env} (light {side})"
    lines: list[rendering.Line] = [head]
    for first in range(0, len(kinds), rendering.ETA_PER_LINE):
        line: list = [("eta:  " if first == 0 else "      ", None)]
        for i in range(first, min(first + rendering.ETA_PER_LINE, len(kinds))):
            rgb = tuple(round(255 * c) for c in robot_rgba(i)[:3])
            line.append((f"robot{i} R_{kinds[i]} {eta[i]:.2f}  ", rgb))
        lines.append(line)
    if width >= 480:
        lines.append("heading orange bar; speaker disc blue (eta 0) to magenta (eta 1)")
    return lines


class Frames:
    """Draws an environment's frames; one offscreen renderer per light position, made on first
    use (Env. L and R differ in the lamp).

    Raises:
      rendering.RenderingUnavailable: no OpenGL context can be made in this process (MUJOCO_GL
        is chosen when MuJoCo is first imported: set it, e.g. to osmesa, before that).
    """

    def __init__(self, layout: Layout, size: tuple[int, int] = (640, 480)):
        width, height = size
        self.layout = layout
        self.options = rendering.VideoOptions(width=width, height=height)
        self._renderers: dict[str, rendering.TrialRenderer] = {}

    def frame(
        self, env: str, pose: np.ndarray, eta: np.ndarray, cycle: int, collisions: int
    ) -> np.ndarray:
        """(height, width, 3) uint8: the robots at `pose` (N, 3) sounding `eta` (N,) at the
        start of cycle `cycle`, with C = `collisions`."""
        renderer = self._renderers.get(env)
        if renderer is None:
            try:
                renderer = rendering.TrialRenderer(env, self.options, self.layout)
            except rendering.GLContextError as exc:
                raise rendering.RenderingUnavailable(
                    rendering.unavailable_message({rendering.current_backend(): str(exc)})
                ) from None
            self._renderers[env] = renderer
        kinds = self.layout.kinds_at(cycle)
        text = frame_text(env, cycle, collisions, kinds, eta, self.options.width)
        return renderer.frame(pose, eta, text)

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
