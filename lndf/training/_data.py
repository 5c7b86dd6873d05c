"""Training data: partial clouds of posed, scaled objects plus exactly labelled occupancy queries,
precomputed into ``.npz`` shards; and the sampler that turns shards into augmented batches.

One sample is one object (train split of mug, bowl, bottle) at one random pose and scale:

- **cloud**: what the four reference cameras see (``lndf.sim._cameras.object_cloud_standalone``
  at 320x240, the default ``cloud_fn``), or any function with the same role (tests pass a cheap
  one). Stored centred on its own mean, in a world-aligned frame.
- **queries**: ``queries_per_class`` occupied and as many free points, drawn from a pool that is
  mostly near the surface (surface samples plus Gaussian offsets at two scales) and partly
  uniform in the padded bounding box, labelled exactly by ``ProceduralObject.contains``.

At batch time (:class:`ShardSampler`) each sample gets a fresh uniform rotation R1 (cloud and
queries together) and, for the contrastive loss, an independent second rotation R2 of the
centred copy. Batches depend only on (seed, step), so a resumed run sees exactly the
batches the uninterrupted run would have seen.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch
import trimesh
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from lndf.errors import GeometryError, LndfError, ParameterError
from lndf.geometry import invert_T, make_T, random_rotation, transform_points
from lndf.objects._families import ProceduralObject, make_object
from lndf.sim._cameras import object_cloud_standalone, reference_cameras
from lndf.tasks import TRAIN_CATEGORIES
from lndf.training._configs import TRAIN_SEED_RANGE, VAL_SEED_RANGE, DataConfig, SensorNoise

__all__ = [
    "CloudFn",
    "DataError",
    "camera_cloud",
    "surface_cloud",
    "make_sample",
    "generate_shards",
    "shard_dir",
    "load_shards",
    "ShardSet",
    "Batch",
    "ShardSampler",
    "random_rotations",
]

CloudFn = Callable[[trimesh.Trimesh, np.ndarray, int], np.ndarray]
"""``cloud_fn(mesh_obj, T_world_obj, seed) -> cloud_world (N, 3)``."""

_FOCUS_WORLD = np.array([0.0, 0.0, 0.1375])
_MIN_CLOUD_POINTS = 200


class DataError(LndfError):
    """Training data that is missing, inconsistent or cannot be generated."""


def camera_cloud(mesh: trimesh.Trimesh, T_world_obj: np.ndarray, seed: int) -> np.ndarray:
    """The object as the four reference cameras (320x240) see it, aimed at the object's centre."""
    centre_world = transform_points(T_world_obj, mesh.bounds.mean(axis=0)[None])[0]
    cameras = reference_cameras(centre_world, 320, 240)
    return object_cloud_standalone(mesh, T_world_obj, cameras, seed=seed)


def surface_cloud(mesh: trimesh.Trimesh, T_world_obj: np.ndarray, seed: int) -> np.ndarray:
    """Uniform samples of the whole surface (no occlusion): a fast, complete-cloud stand-in."""
    points, _ = trimesh.sample.sample_surface(mesh, 3000, seed=seed)
    return transform_points(T_world_obj, points)


def _cloud_fn(source: str) -> CloudFn:
    return camera_cloud if source == "cameras" else surface_cloud


def _sample_pose(rng: np.random.Generator, cfg: DataConfig, centre_obj: np.ndarray) -> np.ndarray:
    if rng.random() < cfg.upright_fraction:
        tilt_axis = np.array([*rng.normal(size=2), 0.0])
        tilt = Rotation.from_rotvec(tilt_axis / np.linalg.norm(tilt_axis) * np.radians(rng.uniform(0, cfg.max_tilt_deg)))
        R = (tilt * Rotation.from_euler("z", rng.uniform(-np.pi, np.pi))).as_matrix()
    else:
        R = random_rotation(rng)
    centre_world = _FOCUS_WORLD + rng.uniform(-cfg.position_jitter_m, cfg.position_jitter_m, 3)
    return make_T(R, centre_world - R @ centre_obj)


def _pick(rng: np.random.Generator, pool: np.ndarray, n: int) -> np.ndarray:
    return pool[rng.choice(len(pool), n, replace=len(pool) < n)]


def make_sample(category: str, seed: int, rng: np.random.Generator, cfg: DataConfig,
                cloud_fn: CloudFn) -> dict[str, np.ndarray]:
    """One training sample of object ``(category, seed)``; ``rng`` draws pose, scale and queries."""
    return _make_sample(make_object(category, seed), rng, cfg, cloud_fn)


def _buildable(category: str, seed: int, step: int, hi: int) -> ProceduralObject:
    """The object of ``seed``, or, if that one cannot be built, of the first buildable seed
    ``seed + k * step`` below ``hi`` (deterministic, so shards stay reproducible)."""
    for candidate in range(seed, hi, step):
        try:
            return make_object(category, candidate)
        except GeometryError:
            continue
    raise DataError(f"no buildable {category} object among seeds {seed}, {seed + step}, ... below {hi}")


def _make_sample(obj: ProceduralObject, rng: np.random.Generator, cfg: DataConfig,
                 cloud_fn: CloudFn) -> dict[str, np.ndarray]:
    category, seed = obj.category, obj.seed
    scale = float(rng.uniform(*cfg.scale_range))
    mesh = obj.mesh.copy()
    mesh.apply_scale(scale)
    lo, hi = mesh.bounds
    T_world_obj, cloud_world = _posed_cloud(obj, mesh, rng, cfg, cloud_fn)
    cloud_world = _pick(rng, cloud_world, cfg.cloud_points)
    centre_world = cloud_world.mean(axis=0)

    n_candidates = 8 * cfg.queries_per_class
    n_near = int(round(cfg.near_surface_fraction * n_candidates))
    surface, _ = trimesh.sample.sample_surface(mesh, n_near, seed=int(rng.integers(2**31)))
    sigmas = np.where(rng.random(n_near) < 0.5, *cfg.surface_sigmas_m)[:, None] * scale
    near = surface + rng.normal(size=surface.shape) * sigmas
    pad = cfg.box_padding * (hi - lo)
    uniform = rng.uniform(lo - pad, hi + pad, (n_candidates - n_near, 3))
    candidates = np.concatenate([near, uniform])
    inside = obj.contains(candidates / scale)
    if inside.sum() == 0 or (~inside).sum() == 0:
        raise DataError(f"{obj.object_id}: no occupied or no free query candidates")
    queries_obj = np.concatenate([_pick(rng, candidates[inside], cfg.queries_per_class),
                                  _pick(rng, candidates[~inside], cfg.queries_per_class)])
    queries_world = transform_points(T_world_obj, queries_obj)
    extra = {}
    if cfg.second_view:
        T_world_obj2, cloud2_world = _posed_cloud(obj, mesh, rng, cfg, cloud_fn)
        cloud2 = transform_points(T_world_obj @ invert_T(T_world_obj2), _pick(rng, cloud2_world, cfg.cloud_points))
        extra["cloud2"] = (cloud2 - centre_world).astype(np.float32)
    return {
        "cloud": (cloud_world - centre_world).astype(np.float32),
        "queries": (queries_world - centre_world).astype(np.float32),
        "category": np.int8(TRAIN_CATEGORIES.index(category)),
        "seed": np.int32(seed),
        "scale": np.float32(scale),
        "T_world_obj": T_world_obj,
        "centre_world": centre_world,
        **extra,
    }


def _posed_cloud(obj: ProceduralObject, mesh: trimesh.Trimesh, rng: np.random.Generator, cfg: DataConfig,
                 cloud_fn: CloudFn) -> tuple[np.ndarray, np.ndarray]:
    """A random pose of the (scaled) mesh and the cloud the cameras see of it there."""
    lo, hi = mesh.bounds
    for _ in range(10):
        T_world_obj = _sample_pose(rng, cfg, (lo + hi) / 2)
        cloud_world = np.asarray(cloud_fn(mesh, T_world_obj, int(rng.integers(2**31))), dtype=np.float64)
        if len(cloud_world) >= _MIN_CLOUD_POINTS:
            return T_world_obj, cloud_world
    raise DataError(f"{obj.object_id}: the cloud function returned fewer than {_MIN_CLOUD_POINTS} "
                    "points in 10 poses; check that the cameras see the object")


def _sample_spec(cfg: DataConfig, index: int) -> tuple[str, int]:
    category = TRAIN_CATEGORIES[index % len(TRAIN_CATEGORIES)]
    obj_index = (index // len(TRAIN_CATEGORIES)) // cfg.views_per_object
    base = TRAIN_SEED_RANGE[0] if cfg.split == "train" else VAL_SEED_RANGE[0]
    return category, base + cfg.first_seed + obj_index


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".npz")
    os.close(fd)
    try:
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def shard_dir(root: str | os.PathLike, cfg: DataConfig) -> Path:
    return Path(root) / f"{cfg.split}-{cfg.cloud_source}-{cfg.fingerprint()}"


def generate_shards(cfg: DataConfig, root: str | os.PathLike, *, cloud_fn: CloudFn | None = None,
                    progress: bool = True) -> Path:
    """Write the samples of ``cfg`` as shards under ``root/<split>-<source>-<hash>/``; shards
    already on disk are kept (resumable). Returns the shard folder."""
    cfg = cfg.validate()
    cloud_fn = cloud_fn or _cloud_fn(cfg.cloud_source)
    out = shard_dir(root, cfg)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(asdict(cfg), indent=2))
    n_shards = -(-cfg.num_samples // cfg.shard_size)
    todo = [s for s in range(n_shards) if not (out / f"shard_{s:05d}.npz").exists()]

    bar = tqdm(total=cfg.num_samples, desc=f"data {out.name}", unit="sample", disable=not progress,
               initial=(n_shards - len(todo)) * cfg.shard_size if todo else cfg.num_samples)
    for s in todo:
        indices = range(s * cfg.shard_size, min((s + 1) * cfg.shard_size, cfg.num_samples))
        samples = []
        for i in indices:
            category, seed = _sample_spec(cfg, i)
            rng = np.random.default_rng([cfg.seed, i])
            hi = (TRAIN_SEED_RANGE if cfg.split == "train" else VAL_SEED_RANGE)[1]
            obj = _buildable(category, seed, cfg.objects_per_category, hi)
            samples.append(_make_sample(obj, rng, cfg, cloud_fn))
            bar.update(1)
        arrays = {k: np.stack([smp[k] for smp in samples]) for k in samples[0]}
        _write_npz(out / f"shard_{s:05d}.npz", arrays)
    bar.close()
    return out


@dataclass
class ShardSet:
    """All samples of a shard folder in memory. ``queries`` (S, 2Q, 3): the first Q occupied;
    ``cloud2`` the second views, where the data has them."""

    cloud: np.ndarray
    queries: np.ndarray
    category: np.ndarray
    seed: np.ndarray
    scale: np.ndarray
    cloud2: np.ndarray | None = None
    axis: np.ndarray | None = None
    """(S, 3) the object's axis of revolution in the stored frame, where the shards record the pose."""

    def __len__(self) -> int:
        return len(self.cloud)

    @property
    def queries_per_class(self) -> int:
        return self.queries.shape[1] // 2


def load_shards(folder: str | os.PathLike) -> ShardSet:
    folder = Path(folder)
    files = sorted(folder.glob("shard_*.npz"))
    if not files:
        raise DataError(f"no shards in {folder}; generate them with generate_shards (lndf train does)")
    parts = [np.load(f) for f in files]
    keys = ["cloud", "queries", "category", "seed", "scale"]
    if all("cloud2" in p for p in parts):
        keys.append("cloud2")
    arrays = {k: np.concatenate([p[k] for p in parts]) for k in keys}
    if all("T_world_obj" in p for p in parts):
        arrays["axis"] = np.concatenate([p["T_world_obj"][:, :3, 2] for p in parts])
    return ShardSet(**arrays)


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` uniform rotations (n, 3, 3) from normalised 4-D Gaussians (as the reference)."""
    q = rng.normal(size=(n, 4))
    return Rotation.from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)).as_matrix()


@dataclass
class Batch:
    """One augmented batch. Occupied queries come first (``labels`` 1), then free ones.

    ``cloud``/``queries`` are the R1-rotated centred copy; ``cloud_rot``/``queries_rot`` the same
    points under the extra rotation ``R2`` (B, 3, 3): ``queries_rot[b] = queries[b] @ R2[b].T``.
    With ``cross_view`` sampling, ``cloud_rot`` is the object's second view under R1 then R2
    (same frame as ``queries_rot``), not the first cloud rotated."""

    cloud: torch.Tensor
    queries: torch.Tensor
    labels: torch.Tensor
    cloud_rot: torch.Tensor
    queries_rot: torch.Tensor
    R2: torch.Tensor

    def to(self, device: torch.device | str) -> "Batch":
        return Batch(*(getattr(self, f).to(device) for f in ("cloud", "queries", "labels", "cloud_rot",
                                                              "queries_rot", "R2")))


class ShardSampler:
    """Draws augmented batches from a :class:`ShardSet`; batch ``step`` is a pure function of
    (``seed``, ``step``)."""

    def __init__(self, shards: ShardSet, *, batch_size: int, cloud_points: int, queries_per_class: int,
                 seed: int, cross_view: bool = False, sensor_noise: SensorNoise = SensorNoise(),
                 stretch: float = 1.0) -> None:
        if queries_per_class > shards.queries_per_class:
            raise ParameterError(f"queries_per_class {queries_per_class} exceeds the "
                                 f"{shards.queries_per_class} stored per sample")
        if cloud_points > shards.cloud.shape[1]:
            raise ParameterError(f"cloud_points {cloud_points} exceeds the {shards.cloud.shape[1]} stored")
        self.shards = shards
        self.batch_size = batch_size
        self.cloud_points = cloud_points
        self.queries_per_class = queries_per_class
        self.seed = seed
        if cross_view and shards.cloud2 is None:
            raise ParameterError("cross-view batches need shards with second views "
                                 "(DataConfig.second_view=True); regenerate the data")
        self.cross_view = cross_view
        self.sensor_noise = sensor_noise.validate()
        if stretch < 1.0:
            raise ParameterError(f"stretch must be >= 1 (1 = off), got {stretch}")
        if stretch > 1.0 and shards.axis is None:
            raise ParameterError("stretched batches need shards that record each object's pose "
                                 "(T_world_obj); regenerate the data")
        self.stretch = stretch

    def batch(self, step: int) -> Batch:
        rng = np.random.default_rng([self.seed, step])
        B, S, Q = self.batch_size, len(self.shards), self.shards.queries_per_class
        idx = rng.choice(S, B, replace=S < B)
        c_idx = np.argsort(rng.random((B, self.shards.cloud.shape[1])), axis=1)[:, : self.cloud_points]
        q_occ = np.argsort(rng.random((B, Q)), axis=1)[:, : self.queries_per_class]
        q_free = Q + np.argsort(rng.random((B, Q)), axis=1)[:, : self.queries_per_class]
        q_idx = np.concatenate([q_occ, q_free], axis=1)
        cloud = self.shards.cloud[idx[:, None], c_idx].astype(np.float64)
        queries = self.shards.queries[idx[:, None], q_idx].astype(np.float64)
        # The sensor sees the stretched object, so the noise comes after the stretch.
        stretch = self._stretch_maps(idx, step)
        if stretch is not None:
            cloud = np.einsum("bij,bnj->bni", stretch, cloud)
            queries = np.einsum("bij,bnj->bni", stretch, queries)
        # Corruption draws from a stream of its own, so the rest of the batch does not change with it.
        noise_rng = np.random.default_rng([self.seed, step, 1])
        if self.sensor_noise.active:
            cloud = self.sensor_noise.apply(cloud, noise_rng)
        R1 = random_rotations(rng, B)
        R2 = random_rotations(rng, B)
        cloud = np.einsum("bij,bnj->bni", R1, cloud)
        queries = np.einsum("bij,bnj->bni", R1, queries)
        # Re-centre after the subset so the copy is centred exactly as the network centres it.
        centre = cloud.mean(axis=1, keepdims=True)
        cloud, queries = cloud - centre, queries - centre
        labels = np.concatenate([np.ones((B, self.queries_per_class)), np.zeros((B, self.queries_per_class))], axis=1)
        other = cloud
        if self.cross_view:  # drawn last, so the other batch contents do not change with the flag
            c2_idx = np.argsort(rng.random((B, self.shards.cloud2.shape[1])), axis=1)[:, : self.cloud_points]
            other = self.shards.cloud2[idx[:, None], c2_idx].astype(np.float64)
            if stretch is not None:
                other = np.einsum("bij,bnj->bni", stretch, other)
            if self.sensor_noise.active:
                other = self.sensor_noise.apply(other, noise_rng)
            other = np.einsum("bij,bnj->bni", R1, other) - centre
        f32 = lambda a: torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32))  # noqa: E731
        return Batch(f32(cloud), f32(queries), f32(labels), f32(np.einsum("bij,bnj->bni", R2, other)),
                     f32(np.einsum("bij,bnj->bni", R2, queries)), f32(R2))

    def _stretch_maps(self, idx: np.ndarray, step: int) -> np.ndarray | None:
        """(B, 3, 3) linear maps that stretch each sample's object along its axis and across it by
        independent log-uniform factors in [1/stretch, stretch]; None when off. Occupancy labels
        hold under any invertible linear map of cloud and queries together. Drawn from a stream of
        their own, so the rest of the batch is the same with and without them."""
        if self.stretch == 1.0:
            return None
        log_s = np.log(self.stretch)
        rng = np.random.default_rng([self.seed, step, 2])
        along, across = np.exp(rng.uniform(-log_s, log_s, (2, len(idx))))
        axis = self.shards.axis[idx]  # a rotation's column: unit already
        outer = np.einsum("bi,bj->bij", axis, axis)
        return across[:, None, None] * np.eye(3) + (along - across)[:, None, None] * outer
