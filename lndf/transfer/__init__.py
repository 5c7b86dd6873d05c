"""Transfer: a task's demos to a new object's observed cloud. A ``Transferer`` encodes the demos
once and predicts the grasp (and placement) on a new cloud with a descriptor field (L-NDF, NDF,
E-L-NDF: an SE(3) pose optimisation against the demos' query-point descriptors) or by
registration (Geom: RANSAC + ICP); collision clearance optionally moves a predicted pose out of
the observed cloud and the fixture.

    transferer = make_transferer("mug_rack", "lndf")   # the shipped demos and checkpoint
    grasp = transferer.grasp(cloud_world)              # grasp.T_world_query is T_world_tcp
    place = transferer.place(cloud_world)              # place.T_world_motion moves the object
"""

from lndf._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "_clearance": ("Clearance", "ClearanceConfig", "clear_grasp", "clear_place"),
    "_factory": ("WORKER_TORCH_THREADS", "load_task_demos", "make_transferer", "model_from_bytes"),
    "_geom": ("GeomConfig", "GeomResult", "PreparedCloud", "prepare", "register_to_demos"),
    "_grid_field": ("GridField", "scalar_trilinear", "trilinear"),
    "_optimizer": ("PoseOptimizerConfig", "PoseResult", "optimise_query_pose", "query_pose_energies",
                  "target_descriptors"),
    "_query_points": ("Cylinder", "GripperBox", "QuerySet", "TASK_QUERY_SHAPES", "grasp_query_set", "place_query_set"),
    "_transfer": ("Prediction", "TASK_ENERGY", "Transferer", "apply_clearance", "optimizer_config_for"),
})
