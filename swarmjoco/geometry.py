"""Fixed geometry of the arena and the robots (docs/model.md, Arena and Robots), in SI units.

The MJCF files in models/ are built from the same numbers; tests/test_models.py checks that the
compiled model agrees with this module, so the pure sensor functions and MuJoCo never drift apart.
"""

from __future__ import annotations

import numpy as np

# Robots (sec. 5)
ROBOT_RADIUS = 0.058  # m
WHEEL_SEPARATION = 0.08  # m (assumed: docs/model.md, Drive)
MAX_WHEEL_SPEED = 0.065  # m/s; the paper's "[-6.5, 6.5]" read as cm/s
SENSOR_HEIGHT = 0.058  # m: IR rays run horizontally at the height of the collision sphere's centre
CONTROL_DT = 0.1  # s: one control cycle (sec. 4: 400 s = 4,000 cycles)

# IR (R_IR only): 15 positions, IR_i at 12 deg + 24 deg * i counter-clockwise from the heading.
IR_ANGLES = np.deg2rad(12.0 + 24.0 * np.arange(15))
IR_UNUSED = (3, 7, 11)
IR_USED = tuple(i for i in range(15) if i not in IR_UNUSED)  # 12 sensors with rangefinders
IR_RANGE = 0.13  # m: reading 1 - d / IR_RANGE below it, 0 beyond
# The rangefinder sites sit this far inside the perimeter on each sensor's axis: a robot can sink
# up to one cycle's travel (6.5 mm) into a wall on impact, and a ray starting behind a wall's
# surface would miss it. The reading subtracts the inset (d = ray length - inset).
IR_SITE_INSET = 0.01  # m
RHO = 2 * ROBOT_RADIUS + IR_RANGE  # 0.246 m: dispersal threshold of the fitness (sec. 4)

# Ambient light (R_AL only): AL1 left, AL2 right.
AL_ANGLES = np.deg2rad([67.5, -67.5])
LIGHT_RANGE = 1.5  # m: reading (1 - d / LIGHT_RANGE) * max(0, cos phi), clipped to [0, 1]

# Sound (every robot): S1 left, S2 right; the loudspeaker is at the centre.
MIC_ANGLES = np.deg2rad([45.0, -45.0])
SHADOW_MIN = 0.1  # psi at delta_sh = 2R (sec. 5: linear from 1 at 0 to 0.1 at 2R)

# Arena (sec. 3, Fig. 1): free space of the closed inverted-U.
CORRIDOR_X = 0.90  # top corridor x in [-0.9, 0.9]
CORRIDOR_Y = 0.25  # top corridor y in [-0.25, 0.25]
LEG_INNER_X = 0.40  # legs x in [0.4, 0.9] and [-0.9, -0.4]
LEG_END_Y = -0.80  # the legs are closed at y = -0.8
ENVS = ("L", "R")  # Env. L: the light in the left leg; Env. R: in the right one
LIGHT_POSITIONS = {"L": (-0.65, -0.60), "R": (0.65, -0.60)}
START_RADIUS = 0.12  # m: start circle around the origin
MIN_START_GAP = 0.03  # m between bodies at the start

# Which robot is which in the composed scene: two R_IR and one R_AL.
ROBOT_NAMES = ("robot0", "robot1", "robot2")
ROBOT_KINDS = ("IR", "IR", "AL")
IR_ROBOTS = (0, 1)
AL_ROBOT = 2
N_ROBOTS = 3
