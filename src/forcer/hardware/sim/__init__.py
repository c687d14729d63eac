"""The MuJoCo plant behind the arm interface: MJCF generated from the model's parameter set,
friction, the F/T site feeding the JR3 model, encoders, and the test scenes.

Offscreen rendering needs an OpenGL backend chosen before MuJoCo is first imported; Forcer
selects OSMesa (Debian's libosmesa6, installed by scripts/install-system-packages) unless
MUJOCO_GL is already set.
"""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
