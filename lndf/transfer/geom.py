"""The Geom baseline (spec §5): register the test cloud to each demo's cloud with FPFH features,
RANSAC and point-to-plane ICP (Open3D's registration pipeline), keep the best-fitting demo, and
carry its grasp or placement over. All Open3D calls live in this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from lndf.errors import ParameterError
from lndf.geometry import invert_T

__all__ = ["GeomConfig", "GeomResult", "register", "geom_transfer"]


@dataclass(frozen=True)
class GeomConfig:
    """Registration settings (the reference's values, spec §5)."""

    voxel_m: float = 0.005
    normal_radius_m: float = 0.010
    normal_max_nn: int = 30
    fpfh_radius_m: float = 0.025
    fpfh_max_nn: int = 100
    ransac_distance_m: float = 0.0075
    ransac_max_iterations: int = 1_000_000
    ransac_confidence: float = 0.99999
    icp_threshold_m: float = 0.00025
    """Point-to-plane ICP correspondence distance (the reference's 0.05 x voxel: very strict)."""
    seed: int = 0


@dataclass
class GeomResult:
    """``T_target_source`` maps the test cloud onto the best demo's cloud."""

    T_target_source: np.ndarray
    fitness: float
    inlier_rmse_m: float
    demo_index: int
    fitnesses: np.ndarray


def _o3d():
    import open3d as o3d

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    return o3d


def _prepare(cloud: np.ndarray, cfg: GeomConfig):
    o3d = _o3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(cloud, dtype=np.float64)))
    search = o3d.geometry.KDTreeSearchParamHybrid(radius=cfg.normal_radius_m, max_nn=cfg.normal_max_nn)
    pcd.estimate_normals(search)
    down = pcd.voxel_down_sample(cfg.voxel_m)
    down.estimate_normals(search)
    fpfh = o3d.pipelines.registration.compute_fpfh_feature(
        down, o3d.geometry.KDTreeSearchParamHybrid(radius=cfg.fpfh_radius_m, max_nn=cfg.fpfh_max_nn))
    return pcd, down, fpfh


def register(source: np.ndarray, target: np.ndarray, config: GeomConfig | None = None):
    """FPFH + RANSAC + point-to-plane ICP; returns (T_target_source, fitness, inlier_rmse)."""
    cfg = config or GeomConfig()
    o3d = _o3d()
    reg = o3d.pipelines.registration
    o3d.utility.random.seed(cfg.seed)
    src_full, src_down, src_fpfh = _prepare(source, cfg)
    _, tgt_down, tgt_fpfh = _prepare(target, cfg)
    ransac = reg.registration_ransac_based_on_feature_matching(
        src_down, tgt_down, src_fpfh, tgt_fpfh, True, cfg.ransac_distance_m,
        reg.TransformationEstimationPointToPoint(False), 3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(cfg.ransac_distance_m)],
        reg.RANSACConvergenceCriteria(cfg.ransac_max_iterations, cfg.ransac_confidence))
    icp = reg.registration_icp(src_full, tgt_down, cfg.icp_threshold_m, ransac.transformation,
                               reg.TransformationEstimationPointToPlane())
    result = icp if icp.fitness > 0 else ransac
    return np.asarray(result.transformation, dtype=np.float64), float(result.fitness), float(result.inlier_rmse)


def geom_transfer(cloud_world: np.ndarray, demo_clouds_query: Sequence[np.ndarray],
                  config: GeomConfig | None = None) -> tuple[np.ndarray, GeomResult]:
    """Register ``cloud_world`` to each demo cloud expressed in the query frame (the TCP frame for
    grasps, the fixture frame for placements); return ``T_world_query`` of the best fit (the
    pose of the query frame in the world, as the descriptor optimiser returns it)."""
    if len(demo_clouds_query) == 0:
        raise ParameterError("Geom transfer needs at least one demo cloud")
    cloud_world = np.asarray(cloud_world, dtype=np.float64)
    if cloud_world.ndim != 2 or cloud_world.shape[1] != 3 or len(cloud_world) < 20:
        raise ParameterError(f"cloud_world must be (N, 3) with N >= 20, got {cloud_world.shape}")
    fits = [register(cloud_world, demo, config) for demo in demo_clouds_query]
    fitness = np.array([f[1] for f in fits])
    best = int(np.argmax(fitness))
    T_query_world, fit, rmse = fits[best]
    return invert_T(T_query_world), GeomResult(T_query_world, fit, rmse, best, fitness)
