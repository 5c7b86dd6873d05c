"""LeRobot v3.0 datasets of lndf demos: export, load, inspect, publish.

    out = export_demos(demos, "runs/my_demos", repo_id="me/mug_rack_demos", cameras="all")
    demos = load_demos(out)                 # the same Demo records back, bit for bit
    push_dataset(out, "me/mug_rack_demos")  # to the Hugging Face Hub

Every call into lerobot / huggingface_hub lives in ``lndf.dataset._lerobot``; what goes where
on disk is described in ``lndf.dataset._layout``.
"""

from lndf._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "_edit": ("delete_episodes",),
    "_errors": ("DatasetError", "DatasetVersionError", "FeatureMismatchError", "HubError", "NotADatasetError",
        "SideTableError",),
    "_export": ("append_demos", "episode_uid", "export_demos", "write_shipped",),
    "_shipped": ("SHIPPED_DIR", "ShipConfig", "shipped_demo_dir", "shipped_repo_id",),
    "_hub": ("download_dataset", "push_dataset",),
    "_load": ("attach_side_table", "dataset_info", "load_demos", "object_mesh_path",),
})
