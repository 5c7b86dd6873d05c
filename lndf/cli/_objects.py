"""``lndf objects ...`` commands."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal, Union

import tyro

from lndf.objects import Units, UpAxis
from lndf.tasks import Category


def _table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [fmt.format(*header), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*map(str, r)) for r in rows]
    return "\n".join(lines)


@dataclass
class Generate:
    """Generate procedural objects (meshes + manifest.json) into a folder."""

    category: Category
    """Object class to generate."""
    out: Path
    """Output folder (created; must be empty unless --overwrite)."""
    count: int = 10
    """Number of objects."""
    seed: int = 0
    """First seed within the split; objects use seeds split_base + seed + i."""
    split: Literal["train", "test"] = "train"
    """Train and test use disjoint seed ranges, so they never overlap."""
    format: Literal["ply", "obj", "stl", "glb"] = "ply"
    """Mesh file format."""
    workers: int = 1
    """Worker processes."""
    overwrite: bool = False
    """Replace an existing non-empty output folder."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.objects import generate_set

        t0 = time.perf_counter()
        objects = generate_set(self.category, self.count, self.seed, self.split, self.out,
                               mesh_format=self.format, overwrite=self.overwrite, workers=self.workers)
        dt = time.perf_counter() - t0
        print(f"wrote {len(objects)} {self.category} meshes ({self.split} split) to {self.out} in {dt:.1f} s")
        return 0


@dataclass
class AddHandle:
    """Attach a handle to a mesh (a bowl, a bottle, anything with an outer wall).

    The input is first brought into the canonical frame (metres, Z-up, base at z = 0) and
    closed if it is open (holes filled, parts merged; the Hausdorff distance to the file's
    surface is printed); the output is written in that frame. Only a file that is not an object
    (no faces, a point set, a flat sheet) is refused."""

    input: tyro.conf.Positional[Path]
    """Mesh to modify (obj/stl/ply/glb/off)."""
    output: tyro.conf.Positional[Path]
    """Where to write the result (obj/stl/ply/glb)."""
    height_frac: float = 0.5
    """Height of the handle's centre as a fraction of the object's height."""
    azimuth_deg: float = 0.0
    """Direction of the handle about the vertical axis (0 = +x)."""
    span_m: float | None = None
    """Vertical distance between the handle's ends (default: scales with the object)."""
    reach_m: float | None = None
    """How far the loop stands out from the wall (default: leaves a 2 cm finger hole)."""
    tube_radius_m: float | None = None
    """Radius of the handle's cross-section (default: scales with the object)."""
    shape: Literal["round", "D", "angled"] = "round"
    """Loop shape."""
    tilt: float = 0.35
    """Lean of an angled handle (0-0.8)."""
    units: Units = "auto"
    """Units of the input file."""
    up: UpAxis = "auto"
    """Up axis of the input file ("auto": the axis it is round about; the output says why)."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.objects import HandleSpec, attach_handle
        from lndf.objects import ImportOptions, check_writable_path, import_mesh, require_watertight, save_mesh

        check_writable_path(self.output)
        mesh, report = import_mesh(self.input, ImportOptions(units=self.units, up=self.up))
        require_watertight(mesh, str(self.input))  # import closes anything that is an object
        spec = HandleSpec(self.height_frac, self.azimuth_deg, self.span_m, self.reach_m, self.tube_radius_m, self.shape, self.tilt)
        result, handle = attach_handle(mesh, spec)
        save_mesh(result, self.output)
        s = handle.spec
        print(f"{self.input} ({report.units_used}, {report.up_used}-up) -> {self.output}")
        print(f"import: {report.summary()}")
        print(f"handle: {s.shape}, span {s.span_m * 100:.1f} cm, reach {s.reach_m * 100:.1f} cm, tube radius "
              f"{s.tube_radius_m * 1000:.1f} mm; finger hole {handle.clearance_m * 100:.1f} x {handle.opening_m * 100:.1f} cm")
        print(f"result: watertight, {result.body_count} component, Euler number {mesh.euler_number} -> {result.euler_number}, "
              f"volume {mesh.volume * 1e6:.1f} -> {result.volume * 1e6:.1f} cm^3")
        return 0


@dataclass
class Info:
    """Describe a mesh file: units guess, extents, components, watertightness."""

    file: tyro.conf.Positional[Path]
    """Mesh file (obj/stl/ply/glb/off)."""
    json: bool = False
    """Print one JSON object instead of a table."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.objects import ImportOptions, import_mesh, read_mesh_file

        raw, parts = read_mesh_file(self.file)
        raw_stats = {"extents_file_units": [round(float(e), 6) for e in raw.extents], "faces": int(len(raw.faces)),
                     "vertices": int(len(raw.vertices)), "components": int(raw.body_count),
                     "watertight": bool(raw.is_watertight)}
        _, report = import_mesh(self.file, ImportOptions())
        if self.json:
            print(json.dumps({"raw": raw_stats, "imported": report.to_json()}))
            return 0
        e = raw_stats["extents_file_units"]
        print(f"raw         {raw_stats['faces']} faces, {raw_stats['vertices']} vertices, {parts} part(s), "
              f"{raw_stats['components']} component(s), watertight: {'yes' if raw_stats['watertight'] else 'no'}")
        print(f"raw extents {e[0]:g} x {e[1]:g} x {e[2]:g} (file units)")
        print("after import (metres, Z-up, repaired):")
        for line in report.lines():
            print("  " + line)
        return 0


@dataclass
class Decompose:
    """Convex decomposition for collision (coacd, cached), written as one STL per hull."""

    input: tyro.conf.Positional[Path]
    """A mesh file, or an object-set folder (decomposes every object)."""
    out_dir: tyro.conf.Positional[Path]
    """Output folder; each mesh gets OUT_DIR/<name>/hull_NNN.stl and hulls.json."""
    method: Literal["auto", "coacd", "analytic"] = "auto"
    """analytic: exact and fast for our procedural objects; coacd: any mesh; auto picks."""
    threshold: float = 0.05
    """coacd concavity threshold (lower: more, tighter hulls)."""
    workers: int = 2
    """coacd worker processes."""

    def run(self) -> int:

        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.errors import ParameterError
        from lndf.objects import CoacdParams, ImportOptions, decompose_many, import_mesh, revolved_convex_parts
        from lndf.objects import ObjectSet

        params = CoacdParams(threshold=self.threshold)
        params.validate()
        if self.input.is_dir():
            objects = ObjectSet.load(self.input)
            names = [e.object_id for e in objects]
            if self.method in ("auto", "analytic") and all(e.seed is not None for e in objects):
                results = [revolved_convex_parts(objects.procedural(e)) for e in objects]
                method = "analytic"
            elif self.method == "analytic":
                raise ParameterError(f"{self.input}: --method analytic needs procedural objects")
            else:
                results = decompose_many([objects.mesh(e) for e in objects], params, self.workers)
                method = "coacd"
        else:
            if self.method == "analytic":
                raise ParameterError(f"{self.input}: --method analytic works on object-set folders of procedural objects")
            mesh, _ = import_mesh(self.input, ImportOptions(recentre=False))
            names, results, method = [self.input.stem], decompose_many([mesh], params, 1), "coacd"
        self.out_dir.mkdir(parents=True, exist_ok=True)
        rows = []
        for name, hulls in zip(names, results):
            _write_hulls(self.out_dir / name, hulls, method)
            rows.append([name, len(hulls), f"{sum(h.volume for h in hulls) * 1e6:.1f}"])
        print(_table(["object", "hulls", "hull volume cm^3"], rows))
        print(f"method: {method}; wrote {self.out_dir}")
        return 0


def _write_hulls(folder: Path, hulls, method: str) -> None:
    """Write hulls into ``folder`` atomically (temp folder, then rename)."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.tmp-"))
    try:
        for i, hull in enumerate(hulls):
            hull.export(tmp / f"hull_{i:03d}.stl")
        (tmp / "hulls.json").write_text(json.dumps({"method": method, "count": len(hulls),
                                                    "files": [f"hull_{i:03d}.stl" for i in range(len(hulls))]}))
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


@dataclass
class Demo:
    """Object-library tour: a few objects of every class, a handle attached to a bowl's mesh,
    and a summary table."""

    out: Path = Path("lndf-demo-objects")
    """Output folder (replaced if it exists)."""
    count: int = 3
    """Objects per class."""
    seed: int = 0
    """First seed (test split)."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        import numpy as np

        from lndf.objects import HandleSpec, attach_handle, generate_set, save_mesh
        from lndf.tasks import CATEGORIES

        rows = []
        for category in CATEGORIES:
            t0 = time.perf_counter()
            objects = generate_set(category, self.count, self.seed, "test", self.out / category, overwrite=True, progress=False)
            ms = (time.perf_counter() - t0) * 1000 / len(objects)
            meta = [e.metadata for e in objects]
            ext = np.mean([m["extents_m"] for m in meta], axis=0) * 100
            holes = [m["landmarks"]["handle"]["clearance_m"] * 100 for m in meta if "handle" in m["landmarks"]]
            rows.append([category, len(objects), f"{ext[0]:.1f} x {ext[1]:.1f} x {ext[2]:.1f}",
                         f"{np.mean([m['volume_m3'] for m in meta]) * 1e6:.0f}",
                         f"{min(holes):.1f}" if holes else "-", f"{ms:.0f}"])
        bowls = generate_set("bowl", 1, self.seed + 500, "test", self.out / "bowl_source", overwrite=True, progress=False)
        bowl = bowls.mesh(bowls.entries[0])
        with_handle, handle = attach_handle(bowl, HandleSpec(shape="D", height_frac=0.55))
        path = save_mesh(with_handle, self.out / "bowl_with_attached_handle.ply")
        print(_table(["class", "objects", "mean extents (cm)", "volume (cm^3)", "min finger hole (cm)", "ms/object"], rows))
        print(f"\nattach_handle on {bowls.entries[0].object_id}'s mesh: watertight={with_handle.is_watertight}, "
              f"components={with_handle.body_count}, Euler {bowl.euler_number} -> {with_handle.euler_number}, "
              f"finger hole {handle.clearance_m * 100:.1f} x {handle.opening_m * 100:.1f} cm -> {path}")
        print(f"meshes and manifests in {self.out}/")
        return 0


ObjectsCommand = Union[
    Annotated[Generate, tyro.conf.subcommand("generate")],
    Annotated[AddHandle, tyro.conf.subcommand("add-handle")],
    Annotated[Info, tyro.conf.subcommand("info")],
    Annotated[Decompose, tyro.conf.subcommand("decompose")],
    Annotated[Demo, tyro.conf.subcommand("demo")],
]
