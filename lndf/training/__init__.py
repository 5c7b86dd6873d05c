"""Training data (partial clouds + exact occupancy), losses, the trainer and descriptor health
metrics for the L-NDF and NDF networks. The CLI is ``lndf train`` and ``lndf model eval``."""

from lndf._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "_data": ("Batch", "CloudFn", "DataError", "ShardSampler", "ShardSet",
        "camera_cloud", "generate_shards", "load_shards", "make_sample", "random_rotations", "shard_dir",
        "surface_cloud",),
    "_configs": ("CONFIG_NAMES", "DataConfig", "HealthConfig", "SensorNoise", "TrainConfig", "config_from_dict",
        "cross_view_overrides", "get_config",),
    "_losses": ("CONTRAST_MODES", "contrastive_loss", "distance_targets", "occupancy_bce", "sample_contrast_indices",),
    "_metrics": ("evaluate_model", "format_metrics", "landmark_points",),
    "_trainer": ("RunError", "TrainSummary", "resolve_device", "train", "training_step", "validate",),
})
