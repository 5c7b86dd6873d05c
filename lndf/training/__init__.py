"""Training data (partial clouds + exact occupancy), losses, the trainer and descriptor health
metrics for the L-NDF and NDF networks. The CLI is ``lndf train`` and ``lndf model eval``."""

# Submodules load on first use (PEP 562), so ``import lndf.training`` (and the ``lndf`` CLI,
# which imports the command definitions) does not pay for torch until a command runs.
_EXPORTS = {
    "Batch": "data",
    "CONFIG_NAMES": "configs",
    "CONTRAST_MODES": "losses",
    "CloudFn": "data",
    "DataConfig": "data",
    "DataError": "data",
    "EvalConfig": "metrics",
    "RunError": "trainer",
    "SensorNoise": "data",
    "ShardSampler": "data",
    "ShardSet": "data",
    "TrainConfig": "configs",
    "TrainSummary": "trainer",
    "camera_cloud": "data",
    "config_from_dict": "configs",
    "contrastive_loss": "losses",
    "distance_targets": "losses",
    "evaluate_model": "metrics",
    "format_metrics": "metrics",
    "generate_shards": "data",
    "get_config": "configs",
    "landmark_points": "metrics",
    "load_shards": "data",
    "make_sample": "data",
    "occupancy_bce": "losses",
    "random_rotations": "data",
    "resolve_device": "trainer",
    "sample_contrast_indices": "losses",
    "shard_dir": "data",
    "surface_cloud": "data",
    "train": "trainer",
    "training_step": "trainer",
    "validate": "trainer",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(f"lndf.training.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'lndf.training' has no attribute {name!r}")


__all__ = [
    "CONFIG_NAMES",
    "CONTRAST_MODES",
    "Batch",
    "CloudFn",
    "DataConfig",
    "DataError",
    "EvalConfig",
    "RunError",
    "ShardSampler",
    "ShardSet",
    "TrainConfig",
    "TrainSummary",
    "camera_cloud",
    "config_from_dict",
    "contrastive_loss",
    "distance_targets",
    "evaluate_model",
    "format_metrics",
    "generate_shards",
    "get_config",
    "landmark_points",
    "load_shards",
    "make_sample",
    "occupancy_bce",
    "random_rotations",
    "resolve_device",
    "sample_contrast_indices",
    "shard_dir",
    "surface_cloud",
    "train",
    "training_step",
    "validate",
]
