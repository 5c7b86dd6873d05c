"""The lndf side table of a dataset (``lndf/episodes.parquet`` + ``lndf/format.json``): what a
LeRobot dataset does not hold about an episode (its object, poses, observed cloud, checks)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lndf.dataset import _layout as layout
from lndf.dataset._errors import SideTableError

__all__ = ["repo_id_of", "side_rows_for", "side_table", "write_side_table"]


def repo_id_of(folder: Path) -> str:
    """The repo id a dataset folder records (``local/<folder name>`` if it records none)."""
    fmt = folder / layout.FORMAT_FILE
    if fmt.is_file():
        return json.loads(fmt.read_text()).get("repo_id", f"local/{folder.name}")
    return f"local/{folder.name}"


def side_table(folder: Path) -> tuple[list[dict], dict]:
    """The side table's rows and ``format.json`` of a dataset folder, or a clear error naming the fix."""
    if not (folder / layout.SIDE_TABLE).is_file() or not (folder / layout.FORMAT_FILE).is_file():
        old = folder.with_name(folder.name + "_old")
        hint = (f" ({old} looks like the original: run 'lndf dataset attach {folder} --source {old}')"
                if (old / layout.SIDE_TABLE).is_file() else
                f"; if a lerobot tool rebuilt it from another dataset, run 'lndf dataset attach {folder} --source SRC'")
        raise SideTableError(f"{folder} has the lndf frame features but no side table ({layout.SIDE_TABLE}); "
                             f"lerobot's edit tools do not copy it{hint}")
    meta = json.loads((folder / layout.FORMAT_FILE).read_text())
    if meta.get("format") != layout.FORMAT:
        raise SideTableError(f"{folder / layout.FORMAT_FILE}: unknown format {meta.get('format')!r} "
                             f"(this lndf reads {layout.FORMAT})")
    return side_rows_for(folder), meta


def write_side_table(root: Path, rows: list[dict], meta: dict) -> None:
    """Write ``lndf/episodes.parquet`` and ``lndf/format.json`` (each to a temp name, then renamed)."""
    side = root / layout.SIDE_DIR
    side.mkdir(parents=True, exist_ok=True)
    f64 = pa.list_(pa.float64())
    schema = pa.schema([
        ("episode_index", pa.int64()), ("episode_uid", pa.int64()), ("task", pa.string()), ("object_id", pa.string()),
        ("object_class", pa.string()), ("object_mesh", pa.string()), ("scale", pa.float64()),
        ("pose_kind", pa.string()), ("T_world_obj_start", f64), ("T_world_tcp_grasp", f64),
        ("T_world_obj_place", f64), ("T_world_fixture", f64), ("success", pa.bool_()), ("grasp_success", pa.bool_()),
        ("place_success", pa.bool_()), ("num_frames", pa.int64()), ("cloud_world", f64), ("record_json", pa.string()),
    ])
    rows = sorted(rows, key=lambda r: r["episode_index"])
    clouds = [np.asarray(r["cloud_world"], dtype=np.float64).reshape(-1) for r in rows]
    offsets = np.concatenate([[0], np.cumsum([len(c) for c in clouds])]).astype(np.int32)
    cloud_column = pa.ListArray.from_arrays(pa.array(offsets), pa.array(np.concatenate(clouds) if clouds else []))
    others = pa.schema([f for f in schema if f.name != "cloud_world"])
    table = pa.Table.from_pylist([{k: v for k, v in r.items() if k != "cloud_world"} for r in rows], schema=others)
    table = table.append_column("cloud_world", cloud_column.cast(f64)).select(schema.names)
    tmp = root / (layout.SIDE_TABLE + ".tmp")
    pq.write_table(table, tmp, compression="zstd")
    os.replace(tmp, root / layout.SIDE_TABLE)
    tmp = root / (layout.FORMAT_FILE + ".tmp")
    tmp.write_text(json.dumps(meta, indent=1))
    os.replace(tmp, root / layout.FORMAT_FILE)


def side_rows_for(root: Path) -> list[dict]:
    """The side table's rows as dicts; ``cloud_world`` as a flat float64 array (fast for big clouds)."""
    table = pq.read_table(root / layout.SIDE_TABLE)
    clouds = table.column("cloud_world").combine_chunks()
    values = clouds.values.to_numpy(zero_copy_only=False)
    offsets = clouds.offsets.to_numpy()
    rows = table.drop_columns(["cloud_world"]).to_pylist()
    for i, row in enumerate(rows):
        row["cloud_world"] = values[offsets[i]:offsets[i + 1]]
    return rows
