"""lndf: MuJoCo + PyTorch toolkit for Local Neural Descriptor Field transfer.

Importing the package first pins the CPU code paths of numpy, torch, oneMKL and OpenBLAS
(``lndf._cpu``; ``LNDF_PIN_CPU=0`` turns it off), so it must stay free of heavy imports.
"""

from lndf import _cpu

_cpu.pin()
