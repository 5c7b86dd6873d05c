"""Every example in examples/ runs, with small flags, in a fresh interpreter, and prints (and
writes) what its docstring promises. A new examples/NN_*.py without an entry in SMOKE fails."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
FILES = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))

# Per example: flags that make a small run (each gets --out <tmp>), lines its output must
# contain (regular expressions, searched in stdout) and files it must write under --out.
SMOKE: dict[str, dict] = {
    "01_objects_and_handles.py": {
        "flags": ["--per-category", "1", "--no-coacd"],
        "stdout": [r"mug-0000000 +\d+\.\d x +\d+\.\d x +\d+\.\d mm +\d+\.\d cm\^3 +yes +\d+",
                   r"bottle_handle-0000000 .* yes",
                   r"bowl-0000000\+handle .* yes +-",
                   r"finger hole: \d+\.\d mm from the wall"],
        "files": ["meshes/mug-0000000.obj", "meshes/bowl_handle-0000000.obj", "meshes/bowl-0000000+handle.obj"],
    },
    "02_oracle_demos_to_a_dataset.py": {
        "flags": ["--task", "bottle_shelf", "--count", "1"],
        "stdout": [r"1 verified demos", r"dataset: LeRobot v3\.0, 1 episodes, \d+ frames at \d+ fps",
                   r"successful episodes: 1", r"loaded back 1 demos; grasp positions agree to 0 mm"],
        "files": ["bottle_shelf_oracle/meta/info.json"],
    },
    "03_train_a_small_model.py": {
        "flags": ["--steps", "2", "--objects-per-category", "1", "--val-objects-per-category", "1",
                  "--cloud-source", "surface", "--batch-size", "2", "--val-batches", "1",
                  "--eval-objects-per-category", "1", "--threads", "1"],
        "stdout": [r"trained 2 steps in \d+ s", r"occupancy_iou +\d\.\d{4}", r"corr_err_mm_cross +\d+\.\d{4}",
                   r"trained model: \d+ of 64 points predicted inside \(64 are\)",
                   r"shipped model: 6[0-4] of 64 points predicted inside \(64 are\)"],
        "files": ["run/model.pt", "run/train.csv", "run/val.csv"],
    },
    "04_transfer_to_a_new_mesh.py": {
        "flags": [],
        "stdout": [r"observed \d{4,} points with the 4 reference cameras",
                   r"grasp: TCP at \[.*\] mm, .* -> (SUCCESS|failure) \(\w+\)",
                   r"place: object at \[.*\] mm, .* -> (SUCCESS|failure) \(\w+\)", r"overall: (SUCCESS|failure)"],
        "files": ["result.json", "object.obj"],
    },
    "05_a_table1_column.py": {
        "flags": ["--trials", "1", "--workers", "1"],
        "stdout": [r"1 trials \(1 run now\) in \d+ s", r"overall +\d+\.\d% +paper 99\.5%", r"grasp outcomes: \{"],
        "files": ["trials.jsonl", "summary.json", "table.md", "bars.png"],
    },
}

ALLOWED_SUBMODULE_IMPORTS: set[str] = set()
"""Submodules an example may import from (none: the examples show the public API only)."""


def test_every_example_has_a_smoke_test():
    assert FILES, f"no examples found in {EXAMPLES}"
    assert set(FILES) == set(SMOKE), (f"examples without a SMOKE entry: {sorted(set(FILES) - set(SMOKE))}; "
                                      f"entries without an example: {sorted(set(SMOKE) - set(FILES))}")
    numbers = [name[:2] for name in FILES]
    assert numbers == [f"{i:02d}" for i in range(1, len(FILES) + 1)], f"examples are not numbered 01..: {FILES}"


@pytest.mark.parametrize("name", FILES)
def test_example_uses_the_public_api_and_says_how_to_run_it(name):
    source = (EXAMPLES / name).read_text()
    tree = ast.parse(source)
    doc = ast.get_docstring(tree)
    assert doc and doc.splitlines()[0].strip(), f"{name}: no docstring with a title line"
    assert f".venv/bin/python examples/{name}" in doc, f"{name}: the docstring does not show how to run it"
    assert "tyro.cli(" in source, f"{name}: the config is not parsed with tyro.cli"
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            module = node.module or ""
            assert not module.startswith("tests") and node.level == 0, f"{name}: imports from {module or '.'}"
            if module.startswith("lndf."):
                public = module.count(".") == 1 or module in ALLOWED_SUBMODULE_IMPORTS
                assert public, f"{name}: imports from the submodule {module}; use the package's public names"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                assert not alias.name.startswith("tests"), f"{name}: imports {alias.name}"
                assert alias.name.count(".") <= 1 or not alias.name.startswith("lndf."), (
                    f"{name}: imports the submodule {alias.name}")


@pytest.mark.parametrize("name", FILES)
def test_example_runs(name, tmp_path):
    entry = SMOKE.get(name)
    assert entry is not None, f"{name} has no SMOKE entry in tests/test_examples.py"
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *entry["flags"], "--out", str(out)], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=300, check=False)
    tail = f"\n--- stdout ---\n{proc.stdout[-4000:]}\n--- stderr ---\n{proc.stderr[-4000:]}"
    assert proc.returncode == 0, f"{name} exited with {proc.returncode}{tail}"
    for pattern in entry["stdout"]:
        assert re.search(pattern, proc.stdout), f"{name}: no line matching {pattern!r}{tail}"
    for rel in entry["files"]:
        path = out / rel
        assert path.is_file() and path.stat().st_size > 0, f"{name} did not write {path}{tail}"
    assert "Traceback" not in proc.stderr, f"{name} printed a traceback{tail}"
