"""Object sets: a folder of meshes plus ``manifest.json``.

Train and test objects come from disjoint seed ranges, so a test object can never be a
training object: train seeds are [0, 1e6), test seeds [1e6, 2e6). ``--seed S --count N``
takes seeds ``base + S ... base + S + N - 1``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Literal

import trimesh
from tqdm import tqdm

from lndf.errors import LndfError, ParameterError
from lndf.objects._families import ProceduralObject, make_object
from lndf.objects._io import save_mesh
from lndf.tasks import CATEGORIES

Split = Literal["train", "test"]
SPLIT_SIZE = 1_000_000
SPLIT_BASE = {"train": 0, "test": SPLIT_SIZE}
MANIFEST = "manifest.json"
FORMAT = "lndf-object-set"
FORMAT_VERSION = 1


class ObjectSetError(LndfError):
    """A folder that is not a usable object set."""


def split_of_seed(seed: int) -> Split:
    for split, base in SPLIT_BASE.items():
        if base <= seed < base + SPLIT_SIZE:
            return split  # type: ignore[return-value]
    raise ParameterError(f"seed {seed} lies in no split (train [0, 1e6), test [1e6, 2e6))")


def split_seeds(split: Split, seed: int, count: int) -> list[int]:
    """The object seeds that ``--split split --seed seed --count count`` generates."""
    if split not in SPLIT_BASE:
        raise ParameterError(f"split must be train or test, got {split!r}")
    if count < 1:
        raise ParameterError(f"count must be at least 1, got {count}")
    if seed < 0 or seed + count > SPLIT_SIZE:
        raise ParameterError(f"seed + count must stay within 0..{SPLIT_SIZE} (got seed {seed}, count {count})")
    base = SPLIT_BASE[split] + seed
    return list(range(base, base + count))


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@dataclass(frozen=True)
class ObjectEntry:
    object_id: str
    category: str
    seed: int | None
    """None for a mesh that did not come from our generator."""
    split: str
    file: str
    """Mesh file, relative to the set's folder."""
    metadata: dict[str, Any]


class ObjectSet:
    """A loaded object set (read-only view of ``manifest.json`` and its meshes)."""

    def __init__(self, root: Path, manifest: dict[str, Any]):
        self.root = Path(root)
        self.manifest = manifest
        self.entries = [
            ObjectEntry(o["id"], o["category"], o.get("seed"), o["split"], o["file"], o.get("metadata", {}))
            for o in manifest["objects"]
        ]

    @classmethod
    def load(cls, root: str | os.PathLike) -> "ObjectSet":
        root = Path(root)
        path = root / MANIFEST
        if not path.is_file():
            raise ObjectSetError(f"{root}: not an object set (no {MANIFEST}); make one with `lndf objects generate`")
        try:
            manifest = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ObjectSetError(f"{path}: not valid JSON ({exc})") from None
        if manifest.get("format") != FORMAT or manifest.get("version") != FORMAT_VERSION:
            raise ObjectSetError(f"{path}: not a version-{FORMAT_VERSION} {FORMAT} manifest")
        for o in manifest["objects"]:
            if o.get("seed") is not None and split_of_seed(o["seed"]) != o["split"]:
                raise ObjectSetError(f"{path}: object {o['id']} has seed {o['seed']} outside its {o['split']} split")
            if not (root / o["file"]).is_file():
                raise ObjectSetError(f"{root}: mesh file {o['file']} listed in the manifest is missing")
        return cls(root, manifest)

    def __len__(self) -> int:
        return len(self.entries)

    def __iter__(self) -> Iterator[ObjectEntry]:
        return iter(self.entries)

    def mesh(self, entry: ObjectEntry) -> trimesh.Trimesh:
        return trimesh.load(str(self.root / entry.file), process=False, force="mesh")

    def procedural(self, entry: ObjectEntry) -> ProceduralObject:
        """Rebuild a generated object exactly (with ``contains`` and landmarks) from its seed."""
        if entry.seed is None:
            raise ObjectSetError(f"{entry.object_id} is an imported mesh, not a procedural object")
        return make_object(entry.category, entry.seed)


def _build_one(args: tuple[str, int, str, str]) -> dict[str, Any]:
    category, seed, out_dir, fmt = args
    obj = make_object(category, seed)
    rel = f"meshes/{obj.object_id}.{fmt}"
    path = save_mesh(obj.mesh, Path(out_dir) / rel)
    return {"id": obj.object_id, "category": category, "seed": seed, "split": split_of_seed(seed),
            "file": rel, "sha256": _sha256(path), "metadata": obj.metadata()}


def generate_set(category: str, count: int, seed: int, split: Split, out: str | os.PathLike, *,
                 mesh_format: str = "ply", overwrite: bool = False, workers: int = 1,
                 progress: bool = True) -> ObjectSet:
    """Generate ``count`` objects of ``category`` into ``out`` (built in a temporary folder
    beside it and renamed into place, so ``out`` is never left half-written)."""
    if category not in CATEGORIES:
        raise ParameterError(f"unknown category {category!r}; choose one of {', '.join(CATEGORIES)}")
    if mesh_format not in ("ply", "obj", "stl", "glb"):
        raise ParameterError(f"mesh format must be ply, obj, stl or glb, got {mesh_format!r}")
    seeds = split_seeds(split, seed, count)
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise ObjectSetError(f"{out}: folder exists and is not empty; choose another --out or pass --overwrite")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-"))
    try:
        jobs = [(category, s, str(tmp), mesh_format) for s in seeds]
        if workers > 1:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                records = list(tqdm(pool.map(_build_one, jobs, chunksize=4), total=len(jobs), desc=category, disable=not progress))
        else:
            records = [_build_one(j) for j in tqdm(jobs, desc=category, disable=not progress)]
        manifest = {"format": FORMAT, "version": FORMAT_VERSION, "category": category, "split": split,
                    "seed": seed, "count": count, "seed_range": [seeds[0], seeds[-1] + 1], "objects": records}
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1))
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return ObjectSet.load(out)
