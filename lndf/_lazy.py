"""Lazy public names for package ``__init__`` files (PEP 562).

A package lists which submodule defines each public name; the submodule is imported on first
access. So ``import lndf.evaluation._config`` (what the CLI parses) does not load torch, MuJoCo
and trimesh through the package's ``__init__``, and ``lndf --help`` stays fast.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping


def lazy_exports(package: str, names_by_module: Mapping[str, tuple[str, ...]]
                 ) -> tuple[Callable[[str], object], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` for ``package``: ``names_by_module`` maps a submodule
    (relative to the package, e.g. ``"checkpoint"``) to the public names it defines."""
    module_of = {name: module for module, names in names_by_module.items() for name in names}
    if len(module_of) != sum(map(len, names_by_module.values())):
        raise ValueError(f"{package}: a public name is listed under two submodules")

    def __getattr__(name: str) -> object:
        if name not in module_of:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{module_of[name]}"), name)

    def __dir__() -> list[str]:
        return sorted(module_of)

    return __getattr__, __dir__, sorted(module_of)
