"""Descriptor-energy pose optimisation: find where a query-point set must sit on a new
object so that the descriptors there match the demos'.

All ``M`` initialisations are optimised together in one tensor. Two ways to evaluate the field:

- ``field="network"``: the network at every step (what the reference does).
- ``field="cached"`` (default): the descriptor field of the observed cloud is a fixed function of
  position, so it is sampled once on a grid around the cloud and trilinearly interpolated during
  the optimisation (``lndf.transfer._grid_field``); the best few candidates are then refined on the
  true network. The grid pass is one batched forward (no gradients); each step afterwards reads
  8 grid corners per point as one weighted sum, with an analytic gradient, several times cheaper
  than a network step (``benchmarks/transfer.py`` measures both).

Either way the network's weights are frozen while it runs, so backward passes compute gradients
for the poses only.

Pose parameterisation: for initialisation j, ``X_j = Exp(w_j) R0_j (q - c_q) + p_j`` with ``q``
the query points in their frame, ``c_q`` their centroid (rotating about the set's own centre
conditions the problem better than rotating about the cloud mean), ``R0_j`` uniform random,
``w_j`` (axis-angle) starting at 0, and ``p_j`` starting at the cloud mean plus (for L-NDF) a
uniform offset inside the cloud's bounding box.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field, fields
from typing import Literal, Sequence

import numpy as np
import torch
from torch.nn import functional as F

from lndf.errors import ParameterError
from lndf.geometry import make_T, random_rotations
from lndf.transfer._grid_field import GridField

__all__ = ["PoseOptimizerConfig", "PoseResult", "target_descriptors", "optimise_query_pose", "query_pose_energies"]


@dataclass(frozen=True)
class PoseOptimizerConfig:
    """Settings of the pose optimiser. Defaults: L-NDF's with a coarse start
    (the 10 best of 2000 random poses instead of 20 random ones) and 200 instead of 500 steps,
    which measured better success in less time (docs/evaluation.md has the figures);
    ``reference()`` is the reference's loop."""

    n_init: int = 10
    """Initialisations optimised in parallel (the reference: 20 random ones for L-NDF)."""
    iterations: int = 200
    """Adam steps (an early stop ends sooner once every initialisation has converged)."""
    lr: float = 0.01
    """Adam learning rate on axis-angle (rad) and translation (m)."""
    energy: Literal["l1", "cos"] = "l1"
    """Descriptor mismatch: mean absolute difference, or negative cosine similarity."""
    random_translation: bool = True
    """Start translations uniformly in the cloud's bounding box (L-NDF) or at its mean (NDF)."""
    cloud_points: int = 1500
    """Observed-cloud points fed to the encoder."""
    demo_cloud_points: int = 2000
    """Demo-cloud points fed to the encoder for the target descriptors (``Transferer`` encodes
    each demo once with them)."""
    field: Literal["cached", "network"] = "cached"
    """Evaluate descriptors from a precomputed grid (fast) or the network at every step."""
    cache_resolution: int = 56
    """Grid vertices per side for the cached field."""
    cache_margin_m: float = 0.06
    """How far the cached grid extends beyond the cloud and the reach of the query set."""
    cache_band_m: float = 0.0
    """With the cached field: evaluate the network only at grid vertices within this distance of
    the cloud, the others copy the nearest such vertex (0: every vertex)."""
    cache_components: int = 0
    """With the cached field and the cosine energy: search (coarse start, main loop, ranking) on
    the descriptors projected onto this many principal directions of the cached field, the
    target with them (a cosine in that subspace; L1 is left as it is);
    the network refinement and the reported energies of refined candidates use all of them.
    The search's cost follows the descriptor width (0: no projection)."""
    refine_top_k: int = 3
    """With the cached field: candidates refined on the true network."""
    refine_iterations: int = 40
    """With the cached field: network steps for each refined candidate."""
    refine_keep: int = 0
    """With the cached field: refined candidates that continue past the refinement's first half
    (the lowest-energy ones then; the others keep the pose they had, and the refinement runs
    every step); 0: all ``refine_top_k``."""
    refine_points: int = 0
    """With the cached field: query points (a fixed random subset) the network refinement
    steps on; 0: all. The refined candidates' energies always use all."""
    tolerance: float = 1e-4
    """Early stop once no initialisation has lowered its best energy by more than this over 25
    steps (0: always run every iteration, as the reference)."""
    early_stop: Literal["all", "each"] = "all"
    """The main loop's early stop: "all" steps every initialisation until the last has converged;
    "each" stops each one once it has (its pose is then final and is no longer computed), so a
    step costs in proportion to the initialisations still running."""
    coarse_candidates: int = 2000
    """Random poses scored (no gradients) before the optimisation; the ``n_init`` best start it.
    0: ``n_init`` plain random starts, as the reference."""
    coarse_points: int = 200
    """Query points used to score the coarse candidates."""
    loop_points: int = 0
    """Query points (a fixed random subset) used in the main loop; 0: all. The ranking
    energies and the network refinement always use all."""
    point_weights: Literal["uniform", "consistency", "spread"] = "uniform"
    """How much each query point counts in the energy: all alike (the reference), or by how well
    the demos agree there: with v = 1 - |mean of the demos' unit descriptors|² (0 where every demo
    has the same descriptor), the weight exp(-v / median v), scaled to average 1. Points whose
    descriptors depend on each demo object's particulars count less than the geometry every demo
    shares. Or the opposite, "spread": the weight v / mean v, most where the demos differ (their
    query points near the object's surface), least where they agree (far from it)."""
    demo_target: Literal["mean", "nearest"] = "mean"
    """How the demos' descriptors make the target: their mean at each query point (the
    reference), or each demo's own, a pose's energy being that of the demo it matches best
    (``Transferer`` passes the optimiser the (K, Q, D) stack of its K demos either way)."""
    size_match: float = 0.0
    """Size-invariant matching across objects (a similarity, as in EquivAct's SIM(3)): ``Transferer``
    computes the observed object's field on a copy scaled about its centroid by (the demo clouds'
    median RMS radius / its own)^size_match and reads it at the correspondingly scaled points,
    while the query set keeps its metric size (0: off; 1: the object takes the demos' size).
    Measured and left off: docs/model.md."""
    collision_weight: float = 0.0
    """Energy added per metre of the mean depth of the observed cloud's points inside the known
    solids (the open gripper and the table for a grasp, the fixture for a placement;
    ``lndf.transfer._collision``), so that the search settles among poses a robot could
    execute (0: off, the descriptors alone, as the reference). A ``Transferer`` with clearance
    on sets it to ``ClearanceConfig.search_weight`` unless it is overridden."""
    seed: int = 0

    @classmethod
    def reference(cls, **overrides) -> "PoseOptimizerConfig":
        """The reference's loop: 500 steps from plain random starts, no early stop."""
        return cls(**{"n_init": 20, "iterations": 500, "coarse_candidates": 0, "tolerance": 0.0, **overrides})

    @classmethod
    def parse_overrides(cls, items: Sequence[str]) -> dict:
        """``FIELD=VALUE`` strings (the command line's ``--optimizer``) as a dict of typed
        settings, checked: the field must exist (``seed`` is the run's own ``--seed``) and the
        settings it makes must validate."""
        types = {f.name: type(f.default) for f in fields(cls) if f.name != "seed"}
        overrides: dict = {}
        for item in items:
            name, sep, text = str(item).partition("=")
            name = name.strip().replace("-", "_")
            if not sep or name not in types:
                raise ParameterError(f"--optimizer {item!r}: give FIELD=VALUE with FIELD one of "
                                     f"{', '.join(sorted(types))}")
            kind, text = types[name], text.strip()
            try:
                if kind is bool:
                    if text.lower() not in ("true", "false", "1", "0"):
                        raise ValueError
                    value = text.lower() in ("true", "1")
                else:
                    value = kind(text)
            except ValueError:
                raise ParameterError(f"--optimizer {item!r}: {name} takes a value of type {kind.__name__}") from None
            overrides[name] = value
        try:
            cls(**overrides).validate()
        except ParameterError as exc:
            raise ParameterError(f"--optimizer {' '.join(map(str, items))}: {exc}") from None
        return overrides

    def validate(self) -> "PoseOptimizerConfig":
        if self.n_init < 1 or self.iterations < 1:
            raise ParameterError("n_init and iterations must be >= 1")
        if self.energy not in ("l1", "cos"):
            raise ParameterError(f"energy must be 'l1' or 'cos', got {self.energy!r}")
        if self.point_weights not in ("uniform", "consistency", "spread"):
            raise ParameterError(f"point_weights must be 'uniform', 'consistency' or 'spread', got {self.point_weights!r}")
        if self.early_stop not in ("all", "each"):
            raise ParameterError(f"early_stop must be 'all' or 'each', got {self.early_stop!r}")
        if self.demo_target not in ("mean", "nearest"):
            raise ParameterError(f"demo_target must be 'mean' or 'nearest', got {self.demo_target!r}")
        if self.field not in ("cached", "network"):
            raise ParameterError(f"field must be 'cached' or 'network', got {self.field!r}")
        if self.cloud_points < 20 or self.demo_cloud_points < 20:
            raise ParameterError("cloud_points and demo_cloud_points must be >= 20")
        if self.coarse_candidates < 0 or self.coarse_points < 1 or self.loop_points < 0 or self.refine_points < 0:
            raise ParameterError("coarse_candidates, loop_points and refine_points must be >= 0 and coarse_points >= 1")
        if self.cache_band_m < 0:
            raise ParameterError(f"cache_band_m must be >= 0 metres, got {self.cache_band_m}")
        if self.refine_keep < 0:
            raise ParameterError(f"refine_keep must be >= 0, got {self.refine_keep}")
        if self.cache_components < 0:
            raise ParameterError(f"cache_components must be >= 0, got {self.cache_components}")
        if not self.collision_weight >= 0:
            raise ParameterError(f"collision_weight must be >= 0, got {self.collision_weight}")
        if not 0 <= self.size_match <= 2:
            raise ParameterError(f"size_match must be in [0, 2], got {self.size_match}")
        if not 8 <= self.cache_resolution <= 160:
            raise ParameterError(f"cache_resolution must be 8-160, got {self.cache_resolution}")
        return self


@dataclass
class PoseResult:
    """``T_world_query`` maps the query frame into the world for the best initialisation;
    ``candidates`` (M, 4, 4) and ``energies`` (M,) are all initialisations, best first."""

    T_world_query: np.ndarray
    energy: float
    candidates: np.ndarray
    energies: np.ndarray
    iterations: int
    seconds: float
    stage_seconds: dict[str, float] = field(default_factory=dict)
    """Where ``seconds`` went: ``encode`` (the observed cloud), ``field`` (sampling the cached
    grid; next to nothing with the network field), ``coarse`` (drawing and scoring the random
    starts), ``search`` (the main loop and its ranking) and ``refine`` (the network refinement of
    the best candidates; 0 without one)."""


def _device(model: torch.nn.Module) -> torch.device:
    return next(model.parameters()).device


def _subsample(cloud: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    idx = rng.choice(len(cloud), size=n, replace=len(cloud) < n)
    return cloud[idx]


def _check_cloud(cloud_world: np.ndarray, name: str) -> np.ndarray:
    cloud = np.asarray(cloud_world, dtype=np.float64)
    if cloud.ndim != 2 or cloud.shape[1] != 3 or len(cloud) < 20:
        raise ParameterError(f"{name} must be an (N, 3) point cloud with N >= 20, got shape {cloud.shape}")
    if not np.all(np.isfinite(cloud)):
        raise ParameterError(f"{name} contains NaN or infinite points")
    return cloud


@torch.no_grad()
def target_descriptors(model, clouds_world: Sequence[np.ndarray], query_points_world: Sequence[np.ndarray],
                       cloud_points: int = 2000, seed: int = 0, mean: bool = True) -> np.ndarray:
    """Mean over demos of the descriptors at each demo's posed query points (Q, D); with
    ``mean=False`` each demo's (K, Q, D)."""
    if len(clouds_world) == 0 or len(clouds_world) != len(query_points_world):
        raise ParameterError("need one query-point set per demo cloud, and at least one demo")
    rng = np.random.default_rng(seed)
    device = _device(model)
    out = []
    for cloud, queries in zip(clouds_world, query_points_world):
        cloud = _subsample(_check_cloud(cloud, "demo cloud"), cloud_points, rng)
        latent = model.encode(torch.as_tensor(cloud, dtype=torch.float32, device=device)[None])
        q = torch.as_tensor(np.asarray(queries), dtype=torch.float32, device=device)[None]
        out.append(model.query(latent, q).descriptors[0].cpu().numpy())
    return np.mean(out, axis=0) if mean else np.stack(out)


def _so3_exp(w: torch.Tensor) -> torch.Tensor:
    """Rodrigues: axis-angle (M, 3) -> rotation matrices (M, 3, 3), smooth at 0."""
    theta2 = (w * w).sum(-1, keepdim=True)
    theta = torch.sqrt(theta2 + 1e-12)
    small = theta2 < 1e-8
    a = torch.where(small, 1 - theta2 / 6, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24, (1 - torch.cos(theta)) / (theta2 + 1e-12))
    zero = torch.zeros_like(w[:, 0])
    K = torch.stack([zero, -w[:, 2], w[:, 1], w[:, 2], zero, -w[:, 0], -w[:, 1], w[:, 0], zero], -1).view(-1, 3, 3)
    eye = torch.eye(3, dtype=w.dtype, device=w.device).expand_as(K)
    return eye + a[..., None] * K + b[..., None] * (K @ K)


@contextlib.contextmanager
def _frozen(model: torch.nn.Module):
    """No weight gradients inside (restores each parameter's flag afterwards)."""
    flags = [p.requires_grad for p in model.parameters()]
    model.requires_grad_(False)
    try:
        yield
    finally:
        for p, flag in zip(model.parameters(), flags):
            p.requires_grad_(flag)


def _energies(desc: torch.Tensor, target: torch.Tensor, kind: str, weights: torch.Tensor | None = None) -> torch.Tensor:
    """Energy per pose of (..., Q, D) descriptors against the (Q, D) target, or against the best
    matching of a (K, Q, D) stack of targets; ``weights`` (Q,), mean 1, weight the query points
    (None: alike). Descriptors are unit vectors (both networks and the grid field normalise
    them), and for ``cos`` the caller passes unit target rows (``_optimise`` normalises them
    once), so the cosine is a dot product."""
    if target.dim() == 3:  # one target at a time: a (..., K, Q, D) difference would not fit in memory
        return torch.stack([_energies(desc, t, kind, weights) for t in target], -1).amin(-1)
    if weights is not None:
        per_point = (desc - target).abs().mean(-1) if kind == "l1" else -(desc * target).sum(-1)
        return (per_point * weights).mean(-1)
    if kind == "l1":
        return (desc - target).abs().mean(dim=(-1, -2))
    return -(desc * target).sum(-1).mean(-1)


def _posed(q: torch.Tensor, R: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """Query points (Q, 3) under each pose: (M, Q, 3)."""
    return q @ R.transpose(1, 2) + p[:, None, :]


def _pose_energy(field_fn, q_centred, R, p, target, kind, weights=None, collide=None) -> torch.Tensor:
    """Energy per pose (R, p): the descriptor mismatch, plus ``collide(R, p)`` when given."""
    energy = _energies(field_fn(_posed(q_centred, R, p)), target, kind, weights)
    return energy if collide is None else energy + collide(R, p)


def _run(field_fn, q_centred, R0, w, p, target, kind, iterations, lr, tolerance, patience=25, weights=None,
         collide=None, stop_each=False, keep_after=None):
    """Adam on (w, p). Stops early once no initialisation has lowered its best energy by more
    than ``tolerance`` over the last ``patience`` steps. With ``stop_each``, each initialisation
    stops on its own once it has converged so (it keeps its pose, and later steps compute only
    the others); without, all step until the last has. ``keep_after`` = (step, k): from that step
    on only the k lowest-energy initialisations still running continue."""
    if stop_each or keep_after is not None:
        return _run_each(field_fn, q_centred, R0, w, p, target, kind, iterations, lr,
                         tolerance if stop_each else 0.0, patience, weights, collide, keep_after)
    w = w.clone().requires_grad_(True)
    p = p.clone().requires_grad_(True)
    opt = torch.optim.Adam([w, p], lr=lr)
    best_history: list[torch.Tensor] = []
    best = None
    steps = 0
    for steps in range(1, iterations + 1):
        energy = _pose_energy(field_fn, q_centred, _so3_exp(w) @ R0, p, target, kind, weights, collide)
        opt.zero_grad(set_to_none=True)
        energy.sum().backward()
        opt.step()
        e = energy.detach()
        best = e if best is None else torch.minimum(best, e)
        best_history.append(best)
        if len(best_history) > patience:
            if (best_history[0] - best).max() < tolerance:
                break
            best_history.pop(0)
    R, energy = _pose_energies(field_fn, q_centred, R0, w.detach(), p.detach(), target, kind, weights, collide)
    return w.detach(), p.detach(), R, energy, steps


_BETAS, _EPS = (0.9, 0.999), 1e-8
"""torch.optim.Adam's defaults, which ``_run_each`` applies row by row."""


def _run_each(field_fn, q_centred, R0, w, p, target, kind, iterations, lr, tolerance, patience, weights, collide,
              keep_after=None):
    # Adam written out (torch's update, its defaults) so that only the rows still running are
    # computed and moved: a converged row's pose is final, and a step costs in proportion to the
    # rows left. Every row starts at step 1 and runs without a break until it stops, so one step
    # count serves all. The default loop keeps torch's own Adam: the same arithmetic in another
    # order moves float32 poses in the last bits, and the committed records reproduce bit for bit.
    w, p = w.clone(), p.clone()
    moments = [torch.zeros_like(x) for x in (w, p, w, p)]  # first of w, p; second of w, p
    best = torch.full((len(w),), float("inf"), dtype=w.dtype, device=w.device)
    history: list[torch.Tensor] = []
    live = torch.arange(len(w), device=w.device)
    steps = 0
    for steps in range(1, iterations + 1):
        w_live, p_live = w[live].requires_grad_(True), p[live].requires_grad_(True)
        energy = _pose_energy(field_fn, q_centred, _so3_exp(w_live) @ R0[live], p_live, target, kind, weights, collide)
        grads = torch.autograd.grad(energy.sum(), [w_live, p_live])
        scale1, scale2 = 1 - _BETAS[0] ** steps, math.sqrt(1 - _BETAS[1] ** steps)
        for x, g, m, v in zip((w, p), grads, moments[:2], moments[2:]):
            m[live] = _BETAS[0] * m[live] + (1 - _BETAS[0]) * g
            v[live] = _BETAS[1] * v[live] + (1 - _BETAS[1]) * g * g
            x[live] -= (lr / scale1) * m[live] / (v[live].sqrt() / scale2 + _EPS)
        best[live] = torch.minimum(best[live], energy.detach())
        if keep_after is not None and steps == keep_after[0]:
            live = live[torch.argsort(energy.detach())[: keep_after[1]]]
        if tolerance > 0:
            history.append(best.clone())
            if len(history) > patience:
                live = live[(history.pop(0) - best)[live] >= tolerance]
        if len(live) == 0:
            break
    R, energy = _pose_energies(field_fn, q_centred, R0, w, p, target, kind, weights, collide)
    return w, p, R, energy, steps


@torch.no_grad()
def _pose_energies(field_fn, q_centred, R0, w, p, target, kind, weights=None, collide=None):
    R = _so3_exp(w) @ R0
    return R, _pose_energy(field_fn, q_centred, R, p, target, kind, weights, collide)


_COARSE_COLLISION_POINTS = 100
"""Cloud points the collision energy reads for the coarse start's many candidates."""


@torch.no_grad()
def _coarse_starts(field_fn, q_centred, target, kind, rotations, positions, keep: int, n_points: int,
                   rng: np.random.Generator, batch: int = 500, weights=None, collide=None):
    """Score many random poses with a subset of the query points (no gradients) and keep the
    ``keep`` lowest-energy ones as the optimiser's starts."""
    pick = torch.as_tensor(rng.choice(len(q_centred), size=min(n_points, len(q_centred)), replace=False),
                           device=q_centred.device)
    q, t = q_centred[pick], target[..., pick, :]
    wt = _weights_at(weights, pick)
    energies = []
    for i in range(0, len(rotations), batch):
        R, p = rotations[i:i + batch], positions[i:i + batch]
        energies.append(_pose_energy(field_fn, q, R, p, t, kind, wt,
                                     None if collide is None else lambda R, p: collide(R, p, _COARSE_COLLISION_POINTS)))
    order = torch.argsort(torch.cat(energies))[:keep]
    return rotations[order], positions[order]


def optimise_query_pose(model, cloud_world: np.ndarray, query_points: np.ndarray, target: np.ndarray,
                        config: PoseOptimizerConfig | None = None, collision=None) -> PoseResult:
    """Pose of the query frame on ``cloud_world`` that best matches ``target`` descriptors.
    ``collision`` (a ``lndf.transfer._collision.CollisionEnergy``: penetration depth as a function
    of ``T_world_query``'s rotation and translation) adds ``config.collision_weight`` times it to
    every energy; None, or a weight of 0, leaves the descriptors alone."""
    with _frozen(model):
        return _optimise(model, cloud_world, query_points, target, (config or PoseOptimizerConfig()).validate(),
                         collision)


def _target_tensor(target, query_points: np.ndarray, cfg: PoseOptimizerConfig, f32: dict) -> torch.Tensor:
    """The demo descriptors as a tensor, (Q, D) or (K, Q, D), rows made unit for the cosine
    energy; a stack with ``demo_target="mean"`` is averaged first."""
    target_np = np.asarray(target)
    if target_np.ndim == 3 and cfg.demo_target == "mean":
        target_np = np.mean(target_np, axis=0)
    target_np = target_np.astype(np.float64)
    if target_np.ndim not in (2, 3) or target_np.shape[-2] != len(query_points):
        raise ParameterError(f"target must be (Q, D) or (K, Q, D) descriptors for Q = {len(query_points)} query points, "
                             f"got shape {target_np.shape}")
    target_t = torch.as_tensor(target_np, **f32)
    return F.normalize(target_t, dim=-1) if cfg.energy == "cos" else target_t


def _point_weights(target, cfg: PoseOptimizerConfig, f32: dict) -> torch.Tensor | None:
    """The query points' weights under ``cfg.point_weights`` (mean 1), None when uniform. The
    demos' unit descriptors agree where their mean is long: 1 - its squared length is their
    spread (half their mean squared distance to each other)."""
    if cfg.point_weights == "uniform":
        return None
    target_np = np.asarray(target, dtype=np.float64)
    mean = target_np.mean(axis=0) if target_np.ndim == 3 else target_np
    spread = np.clip(1.0 - (mean * mean).sum(-1), 0.0, None)
    if cfg.point_weights == "spread":
        weights = spread if spread.max() > 0 else np.ones_like(spread)
    else:
        weights = np.exp(-spread / max(float(np.median(spread)), 1e-12))
    return torch.as_tensor(weights / weights.mean(), **f32)


def _weights_at(weights: torch.Tensor | None, idx) -> torch.Tensor | None:
    """The weights of a subset of the query points, rescaled to mean 1."""
    if weights is None:
        return None
    part = weights[idx]
    return part / part.mean().clamp_min(1e-12)


@torch.no_grad()
def _encode(model, cloud: np.ndarray, cfg: PoseOptimizerConfig, rng: np.random.Generator, f32: dict):
    """The latent of ``cfg.cloud_points`` points of the cloud, drawn with ``rng`` (its first use
    in ``_optimise``, so a fresh rng of the same seed reproduces the optimiser's latent)."""
    return model.encode(torch.as_tensor(_subsample(cloud, cfg.cloud_points, rng), **f32)[None])


@torch.no_grad()
def query_pose_energies(model, cloud_world: np.ndarray, query_points: np.ndarray, target: np.ndarray,
                        T_world_query: np.ndarray, config: PoseOptimizerConfig | None = None) -> np.ndarray:
    """The true network's energy (the ``config``'s kind) of the query set placed at each pose
    ``T_world_query`` (K, 4, 4) on ``cloud_world``, the cloud encoded exactly as
    ``optimise_query_pose`` encodes it with the same config. Comparing the energy of a known
    good pose with that of the optimiser's answer tells a search failure (the good pose scores
    lower) from a descriptor failure (it does not)."""
    cfg = (config or PoseOptimizerConfig()).validate()
    cloud = _check_cloud(cloud_world, "cloud_world")
    poses = np.asarray(T_world_query, dtype=np.float64).reshape(-1, 4, 4)
    query_points = np.asarray(query_points, dtype=np.float64)
    f32 = dict(dtype=torch.float32, device=_device(model))
    target_t = _target_tensor(target, query_points, cfg, f32)
    weights = _point_weights(target, cfg, f32)
    latent = _encode(model, cloud, cfg, np.random.default_rng(cfg.seed), f32)
    X = torch.as_tensor(np.einsum("kij,qj->kqi", poses[:, :3, :3], query_points) + poses[:, None, :3, 3], **f32)
    desc = model.query(latent, X.reshape(1, -1, 3)).descriptors.view(*X.shape[:-1], -1)
    return _energies(desc, target_t, cfg.energy, weights).cpu().numpy().astype(np.float64)


def _subset(n: int, size: int, rng: np.random.Generator, device) -> torch.Tensor | slice:
    """``size`` of ``n`` query-point indices drawn with ``rng``, or all (a slice) when ``size`` is
    0 or at least ``n``."""
    if 0 < size < n:
        return torch.as_tensor(rng.choice(n, size=size, replace=False), device=device)
    return slice(None)


def _optimise(model, cloud_world, query_points, target, cfg: PoseOptimizerConfig, collision=None) -> PoseResult:
    t0 = time.perf_counter()
    cloud = _check_cloud(cloud_world, "cloud_world")
    query_points = np.asarray(query_points, dtype=np.float64)
    rng = np.random.default_rng(cfg.seed)
    device = _device(model)
    f32 = dict(dtype=torch.float32, device=device)
    target_t = _target_tensor(target, query_points, cfg, f32)
    weights = _point_weights(target, cfg, f32)

    marks = [("start", t0)]

    def mark(stage: str) -> None:
        marks.append((stage, time.perf_counter()))

    latent = _encode(model, cloud, cfg, rng, f32)
    mark("encode")
    centre = cloud.mean(axis=0)
    c_q = query_points.mean(axis=0)
    q_centred = torch.as_tensor(query_points - c_q, **f32)
    collide = None
    if collision is not None and cfg.collision_weight > 0:
        c_q_t = torch.as_tensor(c_q, **f32)

        def collide(R: torch.Tensor, p: torch.Tensor, points: int | None = None) -> torch.Tensor:
            # T_world_query = (R, p - R c_q)
            return cfg.collision_weight * collision(R, p - R @ c_q_t, points)

    def network_field(X: torch.Tensor) -> torch.Tensor:
        return model.query(latent, X.reshape(1, -1, 3)).descriptors.view(*X.shape[:-1], -1)

    if cfg.field == "network":
        field_fn = network_field
    else:
        reach = float(np.linalg.norm(query_points - c_q, axis=1).max())
        lo = cloud.min(axis=0) - reach - cfg.cache_margin_m
        hi = cloud.max(axis=0) + reach + cfg.cache_margin_m
        field_fn = GridField(model, latent, lo, hi, cfg.cache_resolution, band_m=cfg.cache_band_m or None,
                             cloud_world=cloud)
    search_fn, search_target = field_fn, target_t
    if cfg.field == "cached" and cfg.energy == "cos" and 0 < cfg.cache_components < target_t.shape[-1]:
        search_fn, basis = field_fn.projected(cfg.cache_components)
        search_target = F.normalize(target_t @ basis, dim=-1)
    mark("field")
    n_starts = max(cfg.n_init, cfg.coarse_candidates)
    R0 = torch.as_tensor(random_rotations(rng, n_starts), **f32)
    offsets = np.zeros((n_starts, 3))
    if cfg.random_translation:
        offsets = rng.uniform(cloud.min(axis=0) - centre, cloud.max(axis=0) - centre, size=(n_starts, 3))
    p0 = torch.as_tensor(centre + offsets, **f32)
    if n_starts > cfg.n_init:
        R0, p0 = _coarse_starts(search_fn, q_centred, search_target, cfg.energy, R0, p0, cfg.n_init,
                                cfg.coarse_points, rng, weights=weights, collide=collide)
    mark("coarse")
    w0 = torch.zeros((cfg.n_init, 3), **f32)
    loop = _subset(len(q_centred), cfg.loop_points, rng, device)
    w, p, R, energy, steps = _run(search_fn, q_centred[loop], R0, w0, p0, search_target[..., loop, :], cfg.energy,
                                  cfg.iterations, cfg.lr, cfg.tolerance, weights=_weights_at(weights, loop),
                                  collide=collide, stop_each=cfg.early_stop == "each")
    if isinstance(loop, torch.Tensor):
        R, energy = _pose_energies(search_fn, q_centred, R0, w, p, search_target, cfg.energy, weights, collide)
    mark("search")
    if cfg.field == "cached":
        k = min(cfg.refine_top_k, cfg.n_init)
        if k > 0 and cfg.refine_iterations > 0:
            top = torch.argsort(energy)[:k]
            refine = _subset(len(q_centred), cfg.refine_points, rng, device)
            w_r, p_r, R_r, e_r, _ = _run(network_field, q_centred[refine], R0[top], w[top], p[top],
                                         target_t[..., refine, :], cfg.energy, cfg.refine_iterations, cfg.lr * 0.5,
                                         cfg.tolerance, weights=_weights_at(weights, refine), collide=collide,
                                         keep_after=(cfg.refine_iterations // 2, cfg.refine_keep)
                                         if 0 < cfg.refine_keep < k else None)
            if isinstance(refine, torch.Tensor):
                R_r, e_r = _pose_energies(network_field, q_centred, R0[top], w_r, p_r, target_t, cfg.energy, weights,
                                          collide)
            # Unrefined candidates rank after the refined ones (their energy is only approximate).
            rest = torch.argsort(energy)[k:]
            R = torch.cat([R_r, R[rest]])
            p = torch.cat([p_r, p[rest]])
            if len(rest):  # none when every start was refined
                energy = torch.cat([e_r, energy[rest] + (e_r.max() - energy[rest].min()).clamp_min(0) + 1e-6])
            else:
                energy = e_r
            mark("refine")

    order = torch.argsort(energy).cpu().numpy()
    R_np = R.cpu().numpy().astype(np.float64)
    p_np = p.cpu().numpy().astype(np.float64)
    candidates = np.stack([make_T(R_np[i], p_np[i] - R_np[i] @ c_q) for i in order])
    for T in candidates:  # re-orthonormalise float32 rotations
        u, _, vt = np.linalg.svd(T[:3, :3])
        T[:3, :3] = u @ vt
    energies = energy.cpu().numpy().astype(np.float64)[order]
    stages = {stage: end - begin for (_, begin), (stage, end) in zip(marks, marks[1:])}
    stages.setdefault("refine", 0.0)  # no refinement: none of the time
    return PoseResult(candidates[0], float(energies[0]), candidates, energies, int(steps), time.perf_counter() - t0,
                      stages)
