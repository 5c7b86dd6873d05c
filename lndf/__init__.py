"""lndf: MuJoCo + PyTorch toolkit for Local Neural Descriptor Field transfer.

Importing the package first pins the CPU code paths of numpy, torch, oneMKL and OpenBLAS
(``lndf._cpu``; ``LNDF_PIN_CPU=0`` turns it off) and, unless ``MUJOCO_GL`` is set, picks
MuJoCo's headless OpenGL platform (``egl``), which MuJoCo reads when it is first imported. So
it must run before numpy, torch or mujoco load, and stay free of heavy imports itself.
"""

import os
import sys

from lndf import _cpu

_cpu.pin()
if "mujoco" not in sys.modules:
    os.environ.setdefault("MUJOCO_GL", "egl")
