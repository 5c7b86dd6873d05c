"""The package's layers are real: a module imports only from its own package and the layers
below it, every import sits at the top of its module unless a comment says why it waits, the
public names of each package resolve, and the CLI's entry point stays light."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

LAYERS: list[tuple[str, ...]] = [
    ("lndf.errors",),
    ("lndf", "lndf._cpu", "lndf._lazy", "lndf.geometry", "lndf.tasks"),  # "lndf": the root __init__ alone
    ("lndf.objects",),
    ("lndf.sim",),
    ("lndf.model",),
    ("lndf.demos",),
    ("lndf.dataset",),
    ("lndf.training",),
    ("lndf.transfer",),
    ("lndf.evaluation",),
    ("lndf.cli", "studio"),  # the composition roots
]
"""Bottom to top. Data flows one way: objects -> sim -> demos and training data -> model ->
transfer -> evaluation and datasets; the CLI and the studio assemble them."""

COMPOSITION_ROOTS = ("lndf.cli", "studio")
ROOT_MAY_USE = {"lndf.cli": ("studio",)}
"""The one composition root that uses another: ``lndf studio`` runs the studio (never the reverse)."""

LAZY_MARKERS = ("# lazy:", "# optional")
"""A function-level import is allowed where its function says why it waits, in a comment above it."""

HEAVY = ("torch", "mujoco", "trimesh", "viser", "lerobot", "open3d", "coacd", "scipy", "matplotlib")
"""What ``lndf --help`` must not load."""


def _unit(module: str) -> str:
    """The layer unit a module belongs to: its top package (``lndf.sim``), or itself."""
    for layer in LAYERS:
        for unit in layer:
            if module == unit or unit != "lndf" and module.startswith(unit + "."):
                return unit
    raise AssertionError(f"{module} is in no layer: add it to LAYERS")


def _level(unit: str) -> int:
    return next(i for i, layer in enumerate(LAYERS) if unit in layer)


def _modules() -> dict[str, Path]:
    found = {}
    for top in ("lndf", "studio"):
        for path in sorted((ROOT / top).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


MODULES = _modules()


def _imports(tree: ast.Module, module: str, is_package: bool) -> list[tuple[ast.stmt, str]]:
    """(node, imported module) for every import of an lndf or studio module."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.append((node, target))
            if target in ("lndf", "studio") or target in MODULES and MODULES[target].name == "__init__.py":
                out += [(node, f"{target}.{a.name}") for a in node.names if f"{target}.{a.name}" in MODULES]
    return [(n, t) for n, t in out if t.split(".")[0] in ("lndf", "studio")]


def _function_level(tree: ast.Module) -> list[tuple[ast.stmt, ast.FunctionDef]]:
    out = []
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out += [(n, fn) for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))]
    return out


@pytest.mark.parametrize("module", sorted(MODULES))
def test_a_module_imports_only_from_its_package_and_the_layers_below(module):
    path = MODULES[module]
    unit = _unit(module)
    upward = []
    for node, target in _imports(ast.parse(path.read_text()), module, path.name == "__init__.py"):
        other = _unit(target)
        if other == unit or other in ROOT_MAY_USE.get(unit, ()):
            continue
        if other in COMPOSITION_ROOTS or _level(other) > _level(unit):
            upward.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {target} ({other} is not below {unit})")
    assert not upward, "\n".join(upward)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_are_at_the_top_unless_a_comment_says_why(module):
    path = MODULES[module]
    lines = path.read_text().splitlines()
    unexplained = []
    for node, fn in _function_level(ast.parse("\n".join(lines))):
        above = lines[fn.lineno:node.lineno - 1]
        if not any(marker in line for line in above for marker in LAZY_MARKERS):
            unexplained.append(f"{path.relative_to(ROOT)}:{node.lineno}: {lines[node.lineno - 1].strip()}")
    assert not unexplained, "function-level imports without a '# lazy:' or '# optional' reason:\n" + "\n".join(unexplained)


def test_the_layer_check_catches_an_upward_and_an_unexplained_import():
    upward = ast.parse("from lndf.evaluation._runner import evaluate\n")
    assert [t for _, t in _imports(upward, "lndf.sim._scene", False)] == ["lndf.evaluation._runner"]
    assert _level(_unit("lndf.evaluation._runner")) > _level(_unit("lndf.sim._scene"))
    hidden = ast.parse("def f():\n    import torch\n    from lndf import tasks\n")
    assert len(_function_level(hidden)) == 2
    assert _unit("lndf.cli._evaluation") in COMPOSITION_ROOTS


PACKAGES = sorted(name for name, path in MODULES.items() if path.name == "__init__.py")


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_name_of_a_package_resolves(package):
    mod = importlib.import_module(package)
    missing = [name for name in getattr(mod, "__all__", ()) if not hasattr(mod, name)]
    assert not missing, f"{package}.__all__ names what it does not have: {missing}"
    with pytest.raises(AttributeError, match="no attribute"):
        getattr(mod, "no_such_name")


def test_the_cli_entry_point_loads_no_heavy_library():
    code = ("import sys, lndf.cli; heavy = sorted({m.split('.')[0] for m in sys.modules} & set(sys.argv[1:])); "
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code, *HEAVY], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "", f"import lndf.cli loads {out.stdout.strip()}: `lndf --help` would pay for them"


def test_a_package_keeps_its_modules_private():
    """A package's public surface is its ``__init__`` list; its modules are named ``_*`` (as viser's)."""
    public = [name for name in MODULES if name.startswith("lndf.") and name.count(".") == 2
              and not name.rsplit(".", 1)[1].startswith("_") and MODULES[name].name != "__main__.py"]
    assert not public, f"modules not named _*: {public}; rename them and list their public names in __init__"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _unit(m) in COMPOSITION_ROOTS))
def test_the_composition_roots_use_only_the_packages_public_names(module):
    path = MODULES[module]
    private = [f"{path.relative_to(ROOT)}:{node.lineno} imports {target}"
               for node, target in _imports(ast.parse(path.read_text()), module, path.name == "__init__.py")
               if target.startswith("lndf.") and _unit(target) != _unit(module)
               and any(part.startswith("_") for part in target.split(".")[2:3])]
    assert not private, "import the package instead (add the name to its __init__ list):\n" + "\n".join(private)
