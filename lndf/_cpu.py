"""Pin the numerical code paths that differ between x86-64 CPUs, before numpy, torch, oneMKL and
OpenBLAS load. ``import lndf`` does it first thing (so ``lndf ...`` and the test suite are
pinned), and worker processes inherit the environment.

Each of those libraries picks its kernels at run time for the CPU it finds (AVX-512 on one
machine, AVX2 on another); float sums then differ in the last bits, and the pose optimiser
amplifies that into other poses (docs/evaluation.md, "Same records on other CPUs"). Pinning sets
every library to its AVX2 kernels, which every x86-64 CPU since 2013-2015 runs:

- ``ATEN_CPU_CAPABILITY=avx2``: torch's own vectorised kernels;
- ``ONEDNN_MAX_CPU_ISA=AVX2``: torch's oneDNN convolutions;
- ``MKL_CBWR=AVX2``: oneMKL's reproducible AVX2 branch (torch's matrix products). oneMKL honours
  it on Intel CPUs only: elsewhere it runs its own branch, and ``LNDF_PIN_CPU=compatible`` asks
  for ``MKL_CBWR=COMPATIBLE``, the branch it documents as the same on Intel and other CPUs;
- ``NPY_DISABLE_CPU_FEATURES``: numpy's AVX-512 loops (its float64 exp, arccos, ... differ);
- ``OPENBLAS_CORETYPE=Haswell`` and ``OPENBLAS_NUM_THREADS=1``: numpy's and scipy's OpenBLAS.

A variable already set in the environment is kept. ``LNDF_PIN_CPU=0`` turns pinning off.
``code_path()`` reports what is in effect (read back from the libraries where they tell).
"""

from __future__ import annotations

import os
import platform
import sys
import warnings
from dataclasses import dataclass, field
from typing import Any

from lndf.errors import ParameterError

__all__ = ["PIN_ENV", "PinState", "check", "code_path", "describe", "pin", "state"]

PIN_ENV = "LNDF_PIN_CPU"
_MODES = {"": "avx2", "1": "avx2", "avx2": "avx2", "compatible": "compatible", "0": "off", "off": "off"}

_NUMPY_AVX512 = "AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL"
"""numpy's dispatched AVX-512 targets (naming one it does not dispatch only earns an ImportWarning)."""


def _pins(mode: str) -> dict[str, str]:
    return {
        "ATEN_CPU_CAPABILITY": "avx2",
        "ONEDNN_MAX_CPU_ISA": "AVX2",
        "MKL_CBWR": "COMPATIBLE" if mode == "compatible" else "AVX2",
        "NPY_DISABLE_CPU_FEATURES": _NUMPY_AVX512,
        "OPENBLAS_CORETYPE": "Haswell",
        "OPENBLAS_NUM_THREADS": "1",
    }


@dataclass
class PinState:
    mode: str = "off"
    """"avx2", "compatible" or "off" (asked off, not x86-64, or a CPU without AVX2)."""
    why_off: str | None = None
    set_here: dict[str, str] = field(default_factory=dict)
    """The variables this module set (those the user had set are not in it)."""
    loaded_before: tuple[str, ...] = ()
    """Libraries already imported when pinning ran (their code path is not pinned)."""
    error: str | None = None


_STATE: PinState | None = None


def _cpu_flags() -> set[str] | None:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        return None
    return None


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def pin() -> PinState:
    """Set the pinning variables (once per process; later calls return the first result)."""
    global _STATE
    if _STATE is not None:
        return _STATE
    raw = os.environ.get(PIN_ENV, "").strip().lower()
    st = PinState()
    if raw not in _MODES:
        st.error = f"{PIN_ENV}={os.environ[PIN_ENV]!r}: choose 1 (pin to AVX2, the default), compatible or 0 (off)"
        st.why_off = "invalid value"
    elif _MODES[raw] == "off":
        st.why_off = f"{PIN_ENV}=0"
    elif platform.machine().lower() not in ("x86_64", "amd64"):
        st.why_off = f"not x86-64 ({platform.machine()})"
    elif (flags := _cpu_flags()) is not None and not {"avx2", "fma"} <= flags:
        st.why_off = "this CPU has no AVX2/FMA"
    else:
        st.mode = _MODES[raw]
        st.loaded_before = tuple(m for m in ("numpy", "torch") if m in sys.modules)
        for name, value in _pins(st.mode).items():
            if name not in os.environ:
                os.environ[name] = value
                st.set_here[name] = value
        if st.loaded_before:
            warnings.warn(f"{' and '.join(st.loaded_before)} imported before lndf: its CPU code path may not be "
                          "pinned (import lndf first)", RuntimeWarning, stacklevel=3)
    _STATE = st
    return st


def state() -> PinState:
    return pin()


def check() -> None:
    """Raise the one-line ``ParameterError`` for a bad ``LNDF_PIN_CPU`` (the CLI calls this)."""
    if state().error:
        raise ParameterError(state().error)


_MKL_BRANCHES = {1: "off", 2: "AUTO", 3: "COMPATIBLE", 4: "SSE2", 6: "SSSE3", 7: "SSE4_1", 8: "SSE4_2", 9: "AVX",
                 10: "AVX2", 11: "AVX512_MIC", 12: "AVX512", 13: "AVX512_MIC_E1", 14: "AVX512_E1"}
"""oneMKL's ``MKL_CBWR_*`` branch numbers."""


def _mkl_branch() -> str:
    """The oneMKL branch torch's bundled oneMKL runs: its reproducibility branch, "AUTO" where it
    ignored ``MKL_CBWR`` (a non-Intel CPU), "off: <branch>" when unpinned."""
    # lazy: pinning must run before numpy and torch load
    import ctypes

    import torch

    lib_dir = os.path.join(os.path.dirname(torch.__file__), "lib")
    try:
        lib = ctypes.CDLL(os.path.join(lib_dir, "libtorch_cpu.so"))
        get, auto = lib.mkl_serv_cbwr_get, lib.mkl_serv_cbwr_get_auto_branch
    except (OSError, AttributeError):
        return "none" if not torch.backends.mkl.is_available() else "unknown"
    get.restype, get.argtypes, auto.restype = ctypes.c_int, [ctypes.c_int], ctypes.c_int
    name = lambda n: _MKL_BRANCHES.get(n, f"branch {n}")  # noqa: E731
    branch = name(get(1) & 0xFFFF)  # the high bits hold the STRICT flag
    return f"off: {name(auto())}" if branch == "off" else branch


def _numpy_top_feature() -> str:
    """The highest SIMD target numpy dispatches to in this process."""
    try:
        # lazy: pinning must run before numpy and torch load
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:
        try:
            from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
        except ImportError:
            return "unknown"
    enabled = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    return enabled[-1] if enabled else "baseline"


def _openblas_core() -> str:
    """The kernel family numpy's OpenBLAS chose (a wheel's bundled library), else "unknown"."""
    # lazy: pinning must run before numpy and torch load
    import ctypes
    import glob

    import numpy as np

    libs = glob.glob(os.path.join(os.path.dirname(os.path.dirname(np.__file__)), "numpy.libs", "*openblas*.so*"))
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename", "openblas_get_corename64_",
                     "openblas_get_corename"):
            fn = getattr(lib, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                return fn().decode()
    return "unknown"


def code_path(torch_threads: int) -> dict[str, Any]:
    """What decides the last bits of this process's floats: each library's kernel family,
    torch's thread count (``torch_threads``, what the run uses), and the CPU model where any
    library still picks by itself (None when none does). Imports numpy and torch."""
    # lazy: pinning must run before numpy and torch load
    import torch

    st = state()
    path: dict[str, Any] = {
        "pin": st.mode,
        "torch": torch.backends.cpu.get_cpu_capability(),
        "mkl": _mkl_branch(),
        "onednn": os.environ.get("ONEDNN_MAX_CPU_ISA", "auto").upper(),
        "numpy": _numpy_top_feature(),
        "openblas": _openblas_core(),
        "torch_threads": int(torch_threads),
    }
    fixed = (path["torch"] == "AVX2" and path["mkl"] in ("AVX2", "COMPATIBLE") and path["onednn"] == "AVX2"
             and path["numpy"] == "AVX2" and path["openblas"].lower() == "haswell")
    path["cpu"] = None if fixed else _cpu_model()
    return path


def describe(path: dict[str, Any] | None) -> str:
    """One line for a ``code_path()`` record."""
    if path is None:
        return "unknown (recorded before code paths were)"
    libs = ", ".join(f"{k} {path.get(k)}" for k in ("torch", "mkl", "onednn", "numpy", "openblas"))
    where = f" on {path['cpu']}" if path.get("cpu") else ""
    return f"pin {path.get('pin')}: {libs}, {path.get('torch_threads')} torch thread(s){where}"
