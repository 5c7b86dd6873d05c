"""Health metrics: landmarks lie on the objects, and the evaluation reports every key."""

from __future__ import annotations

import numpy as np
import torch

from lndf.geometry import make_T, transform_points
from lndf.model import LNDFConfig, LNDFNet
from lndf.objects._families import make_object
from lndf.training._configs import HealthConfig
from lndf.training._metrics import _axial, evaluate_model, landmark_points


def test_landmarks_lie_on_their_features():
    mug = make_object("mug", 1_000_000)
    rim = landmark_points(mug, "rim", 16)
    assert np.allclose(rim[:, 2], mug.landmarks["height_m"])
    assert np.allclose(np.linalg.norm(rim[:, :2], axis=1), mug.landmarks["rim"]["radius"])
    handle = landmark_points(mug, "handle", 20)
    assert mug.contains(handle).all()  # the centre line runs inside the handle tube
    neck = landmark_points(make_object("bottle", 1_000_000), "neck", 8)
    assert np.allclose(neck[:, 2], neck[0, 2])


def test_evaluate_reports_all_metrics():
    torch.manual_seed(0)
    net = LNDFNet(LNDFConfig(c_dim=8, hidden_dim=16, grid_resolution=8, unet_f_maps=8, unet_levels=2))
    cfg = HealthConfig(objects_per_category=1, cloud_source="surface", cloud_points=300, iou_points=2000,
                     se3_points=200, se3_transforms=1, corr_points=50, candidate_points=400)
    m = evaluate_model(net, cfg)
    for key in ("occupancy_iou", "se3_cosine", "corr_err_mm_same", "corr_err_mm_same_axial",
                "corr_err_mm_instance", "corr_err_mm_cross"):
        assert np.isfinite(m[key])
    assert 0 <= m["occupancy_iou"] <= 1 and -1 <= m["se3_cosine"] <= 1
    # |r_a - r_b| <= |xy_a - xy_b| for every match, so the axial error never exceeds the point error.
    assert m["corr_err_mm_same_axial"] <= m["corr_err_mm_same"] + 1e-9


def test_axial_coordinates_forget_a_turn_about_the_axis_only():
    pts = np.random.default_rng(0).normal(size=(50, 3)) * 0.05
    turned = transform_points(make_T(np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]), [0, 0, 0]), pts)
    assert np.allclose(_axial(turned), _axial(pts))
    lifted = pts + [0.0, 0.0, 0.01]
    assert np.allclose(_axial(lifted)[:, 1] - _axial(pts)[:, 1], 0.01)
