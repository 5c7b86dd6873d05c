"""Descriptor health metrics on held-out objects (test split, or the validation seeds of the train
split for model selection), computed before any simulation.

- ``occupancy_iou``: IoU of predicted (logit > 0) and exact occupancy on points uniform in each
  object's padded bounding box.
- ``se3_cosine``: mean cosine of f(x | P) and f(T x | T P) for random rigid T, over points near
  the surface (1.0 = exactly SE(3)-consistent).
- ``corr_err_mm_same``: points of object A, matched by nearest descriptor among points of the same
  object in a new random pose seen by the cameras again (a new partial cloud); error = distance
  between the match and the true point, in the object frame.
- ``corr_err_mm_same_axial``: the same matches, the error taken in (distance from the object's
  axis, height): bowls and bottles are surfaces of revolution, and so is a mug but for its
  handle, so a point on a wall has a whole circle of true matches that the point error counts as
  wrong. The gap between the two says how much of ``corr_err_mm_same`` is that symmetry.
- ``corr_err_mm_instance`` / ``corr_err_mm_cross``: landmark points of A (rim circle, handle
  centre line, neck ring) matched among surface and near-surface points of another instance of
  the class / of another class (mug rim -> bowl-with-handle rim, bowl rim -> mug rim, bottle
  neck -> bottle-with-handle neck, mug handle -> bowl/bottle-with-handle handle); error = distance
  from the match to B's landmark of the same kind (the landmarks are curves, so a rotationally
  symmetric rim has no single "right" point).
"""

from __future__ import annotations

import numpy as np
import torch
import trimesh
from torch import nn
from tqdm import tqdm

from lndf.geometry import make_T, random_rotation, transform_points
from lndf.objects._families import ProceduralObject, make_object
from lndf.training._configs import TEST_SEED_START, VAL_SEED_RANGE, HealthConfig
from lndf.training._data import CloudFn, camera_cloud, surface_cloud

__all__ = ["HealthConfig", "landmark_points", "evaluate_model", "format_metrics"]

INSTANCE_PAIRS = (("mug", "mug", ("rim", "handle")), ("bowl", "bowl", ("rim",)), ("bottle", "bottle", ("neck",)))
CROSS_PAIRS = (("mug", "bowl_handle", ("rim", "handle")), ("bowl", "mug", ("rim",)),
               ("bottle", "bottle_handle", ("neck",)), ("mug", "bottle_handle", ("handle",)))


def landmark_points(obj: ProceduralObject, kind: str, n: int = 64) -> np.ndarray:
    """(n, 3) object-frame points on landmark ``kind``: "rim" circle, "neck" ring (outer surface
    at mid-neck) or the exposed "handle" centre line (resampled by arc length)."""
    lm = obj.landmarks
    if kind in ("rim", "neck"):
        centre, radius = np.array(lm[kind]["centre"]), lm[kind]["radius"]
        theta = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return centre + radius * np.stack([np.cos(theta), np.sin(theta), np.zeros(n)], axis=1)
    line = np.asarray(lm["handle"]["centre_line"], dtype=np.float64)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])
    s = np.linspace(0, arc[-1], n)
    return np.stack([np.interp(s, arc, line[:, i]) for i in range(3)], axis=1)


class _Observed:
    """One object in one pose: its cloud, encoded, and a descriptor function in object frame."""

    def __init__(self, model: nn.Module, obj: ProceduralObject, rng: np.random.Generator, cfg: HealthConfig,
                 cloud_fn: CloudFn, device: torch.device) -> None:
        self.obj, self.model, self.device = obj, model, device
        self.T_world_obj = make_T(random_rotation(rng), rng.uniform(-0.05, 0.05, 3) + [0, 0, 0.15])
        cloud = np.asarray(cloud_fn(obj.mesh, self.T_world_obj, int(rng.integers(2**31))))
        cloud = cloud[rng.choice(len(cloud), cfg.cloud_points, replace=len(cloud) < cfg.cloud_points)]
        self.cloud_world = cloud
        self.latent = model.encode(self._t(cloud))

    def _t(self, a: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(a, dtype=torch.float32, device=self.device)[None]

    def field(self, points_obj: np.ndarray):
        out = self.model.query(self.latent, self._t(transform_points(self.T_world_obj, points_obj)))
        return out.occupancy_logits[0], out.descriptors[0]


def _surface(obj: ProceduralObject, n: int, rng: np.random.Generator, sigma_m: float = 0.0) -> np.ndarray:
    pts, _ = trimesh.sample.sample_surface(obj.mesh, n, seed=int(rng.integers(2**31)))
    return pts + rng.normal(size=pts.shape) * sigma_m if sigma_m > 0 else pts


def _match(desc_a: torch.Tensor, desc_b: torch.Tensor) -> np.ndarray:
    return (desc_a @ desc_b.T).argmax(dim=1).cpu().numpy()


def _axial(points_obj: np.ndarray) -> np.ndarray:
    """(distance from the object's z axis, height): the coordinates a rotation about the axis keeps."""
    return np.stack([np.linalg.norm(points_obj[:, :2], axis=1), points_obj[:, 2]], axis=1)


def _dist_to_set(points: np.ndarray, reference: np.ndarray) -> np.ndarray:
    return np.linalg.norm(points[:, None] - reference[None], axis=-1).min(axis=1)


@torch.no_grad()
def evaluate_model(model: nn.Module, cfg: HealthConfig = HealthConfig(), *, cloud_fn: CloudFn | None = None,
                   device: str | torch.device = "cpu", progress: bool = False) -> dict[str, float]:
    """All health metrics of ``model`` (see the module docstring); a flat dict of floats."""
    cfg = cfg.validate()
    device = torch.device(device)
    model = model.to(device).eval()
    cloud_fn = cloud_fn or (camera_cloud if cfg.cloud_source == "cameras" else surface_cloud)
    rng = np.random.default_rng(cfg.seed)
    start = TEST_SEED_START if cfg.split == "test" else VAL_SEED_RANGE[0]
    seeds = [start + cfg.first_seed + i for i in range(cfg.objects_per_category)]
    ious, cosines, same, same_axial = [], [], [], []
    per_cat: dict[str, list[float]] = {}

    jobs = [(c, s) for c in ("mug", "bowl", "bottle") for s in seeds]
    for category, seed in tqdm(jobs, desc="eval objects", disable=not progress):
        obj = make_object(category, seed)
        view = _Observed(model, obj, rng, cfg, cloud_fn, device)
        lo, hi = obj.mesh.bounds
        pad = 0.1 * (hi - lo)
        pts = rng.uniform(lo - pad, hi + pad, (cfg.iou_points, 3))
        pred = (view.field(pts)[0] > 0).cpu().numpy()
        gt = obj.contains(pts)
        iou = float((pred & gt).sum() / max((pred | gt).sum(), 1))
        ious.append(iou)
        per_cat.setdefault(f"iou_{category}", []).append(iou)

        near = _surface(obj, cfg.se3_points, rng, sigma_m=0.005)
        x_world = transform_points(view.T_world_obj, near)
        _, d0 = view.field(near)
        for _ in range(cfg.se3_transforms):
            T = make_T(random_rotation(rng), rng.uniform(-0.1, 0.1, 3))
            latent = model.encode(view._t(transform_points(T, view.cloud_world)))
            d1 = model.query(latent, view._t(transform_points(T, x_world))).descriptors[0]
            cosines.append(float((d0 * d1).sum(-1).mean()))

        other = _Observed(model, obj, rng, cfg, cloud_fn, device)
        queries = _surface(obj, cfg.corr_points, rng)
        candidates = np.concatenate([queries, _surface(obj, cfg.candidate_points, rng)])
        matched = candidates[_match(view.field(queries)[1], other.field(candidates)[1])]
        same.append(float(np.linalg.norm(matched - queries, axis=1).mean() * 1000))
        same_axial.append(float(np.linalg.norm(_axial(matched) - _axial(queries), axis=1).mean() * 1000))

    def landmark_error(pairs) -> float:
        errs = []
        for cat_a, cat_b, kinds in pairs:
            for i, seed in enumerate(seeds):
                a = make_object(cat_a, seed)
                b = make_object(cat_b, seeds[(i + 1) % len(seeds)] if cat_a == cat_b else seed)
                va, vb = _Observed(model, a, rng, cfg, cloud_fn, device), _Observed(model, b, rng, cfg, cloud_fn, device)
                for kind in kinds:
                    qa = landmark_points(a, kind, 32)
                    ref_b = landmark_points(b, kind, 256)
                    cand = np.concatenate([_surface(b, cfg.candidate_points, rng),
                                           _surface(b, cfg.candidate_points // 2, rng, sigma_m=0.005), ref_b])
                    m = _match(va.field(qa)[1], vb.field(cand)[1])
                    errs.append(float(_dist_to_set(cand[m], ref_b).mean() * 1000))
        return float(np.mean(errs))

    metrics = {
        "occupancy_iou": float(np.mean(ious)),
        "se3_cosine": float(np.mean(cosines)),
        "corr_err_mm_same": float(np.mean(same)),
        "corr_err_mm_same_axial": float(np.mean(same_axial)),
        "corr_err_mm_instance": landmark_error(INSTANCE_PAIRS),
        "corr_err_mm_cross": landmark_error(CROSS_PAIRS),
    }
    metrics.update({k: float(np.mean(v)) for k, v in per_cat.items()})
    return metrics


def format_metrics(metrics: dict[str, float]) -> str:
    """A readable two-column table."""
    width = max(len(k) for k in metrics)
    return "\n".join(f"{k:<{width}}  {v:10.4f}" for k, v in metrics.items())
