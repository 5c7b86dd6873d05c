"""The Geom baseline: register the test cloud to each demo's cloud with FPFH features,
RANSAC and point-to-plane ICP (Open3D's registration pipeline), keep the best-fitting demo, and
carry its grasp or placement over. All Open3D calls live in this module.

The reference registers twice per demo, once to the demo cloud in the gripper frame (grasp) and
once in the fixture frame (placement). The two targets differ by a rigid motion that FPFH and
RANSAC do not see, so we register once per demo, in the world frame of the demo, and compose the
demo's grasp and placement with that one registration: half the RANSAC time, the same estimator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import open3d as o3d

from lndf.errors import ParameterError

__all__ = ["GeomConfig", "GeomResult", "PreparedCloud", "prepare", "register_to_demos"]


@dataclass(frozen=True)
class GeomConfig:
    """Registration settings (the reference's values)."""

    voxel_m: float = 0.005
    normal_radius_m: float = 0.010
    normal_max_nn: int = 30
    fpfh_radius_m: float = 0.025
    fpfh_max_nn: int = 100
    ransac_distance_m: float = 0.0075
    ransac_max_iterations: int = 10_000_000
    ransac_confidence: float = 0.99999
    icp_threshold_m: float = 0.00025
    """Point-to-plane ICP correspondence distance (the reference's 0.05 x voxel: very strict, so
    ICP rarely moves the RANSAC pose, and its fitness, which picks the demo, is a small number)."""
    seed: int = 0
    threads: int = 1
    """Open3D threads for RANSAC. One makes a registration repeatable: with more, Open3D's
    RANSAC draws its samples across threads and its answer depends on their timing."""

    def __post_init__(self) -> None:
        if self.threads < 1:
            raise ParameterError(f"Geom threads must be >= 1, got {self.threads}")


@dataclass
class GeomResult:
    """``T_demo_test`` maps the test cloud onto the best demo's cloud (both in world frames)."""

    T_demo_test: np.ndarray
    fitness: float
    inlier_rmse_m: float
    demo_index: int
    fitnesses: np.ndarray
    """ICP fitness of each demo's registration."""
    transforms: np.ndarray
    """(D, 4, 4) each demo's ``T_demo_test``."""


@dataclass
class PreparedCloud:
    """A cloud with its normals, its voxel-downsampled copy and that copy's FPFH features."""

    full: Any
    down: Any
    fpfh: Any


def _o3d():
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    return o3d


def prepare(cloud: np.ndarray, config: GeomConfig | None = None) -> PreparedCloud:
    """Normals, 5 mm voxel downsampling and FPFH, as the reference prepares demo and test clouds."""
    cfg = config or GeomConfig()
    cloud = np.array(cloud, dtype=np.float64)  # a copy: Open3D refuses read-only buffers
    if cloud.ndim != 2 or cloud.shape[1] != 3 or len(cloud) < 20:
        raise ParameterError(f"a Geom cloud must be (N, 3) with N >= 20, got {cloud.shape}")
    o3d = _o3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud))
    search = o3d.geometry.KDTreeSearchParamHybrid(radius=cfg.normal_radius_m, max_nn=cfg.normal_max_nn)
    pcd.estimate_normals(search)
    down = pcd.voxel_down_sample(cfg.voxel_m)
    down.estimate_normals(search)
    fpfh = o3d.pipelines.registration.compute_fpfh_feature(
        down, o3d.geometry.KDTreeSearchParamHybrid(radius=cfg.fpfh_radius_m, max_nn=cfg.fpfh_max_nn))
    return PreparedCloud(pcd, down, fpfh)


def _register(source: PreparedCloud, target: PreparedCloud, cfg: GeomConfig) -> tuple[np.ndarray, float, float]:
    reg = _o3d().pipelines.registration
    ransac = reg.registration_ransac_based_on_feature_matching(
        source.down, target.down, source.fpfh, target.fpfh, True, cfg.ransac_distance_m,
        reg.TransformationEstimationPointToPoint(False), 3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(cfg.ransac_distance_m)],
        reg.RANSACConvergenceCriteria(cfg.ransac_max_iterations, cfg.ransac_confidence))
    # As the reference: the ICP result, also when ICP found no correspondence (it then keeps the
    # RANSAC pose with fitness 0); RANSAC's fitness (7.5 mm inliers) is on another scale.
    icp = reg.registration_icp(source.full, target.down, cfg.icp_threshold_m, ransac.transformation,
                               reg.TransformationEstimationPointToPlane())
    return np.asarray(icp.transformation, dtype=np.float64), float(icp.fitness), float(icp.inlier_rmse)


def register_to_demos(cloud: np.ndarray, demos: Sequence[PreparedCloud], config: GeomConfig | None = None) -> GeomResult:
    """Register ``cloud`` to each prepared demo cloud (one RANSAC + ICP each); the best fitness wins."""
    if len(demos) == 0:
        raise ParameterError("Geom transfer needs at least one demo cloud")
    cfg = config or GeomConfig()
    o3d = _o3d()
    o3d.utility.set_max_threads(cfg.threads)
    o3d.utility.random.seed(cfg.seed)
    source = prepare(cloud, cfg)
    fits = [_register(source, demo, cfg) for demo in demos]
    fitness = np.array([f[1] for f in fits])
    best = int(np.argmax(fitness))
    T, fit, rmse = fits[best]
    return GeomResult(T, fit, rmse, best, fitness, np.stack([f[0] for f in fits]))
