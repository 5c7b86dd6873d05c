"""Descriptor-field networks: L-NDF (local, ConvONet-style), the NDF vector-neuron baseline and
E-L-NDF (local, metric and SE(3)-invariant by construction).

All share one interface::

    model = load_model()                      # the shipped default network (E-L-NDF; kind= for the others)
    latent = model.encode(cloud)              # cloud: (B, N, 3) tensor, metres
    out = model.query(latent, points)         # points: (B, ..., 3), same frame as the cloud
    out.descriptors                           # (B, ..., D), unit length; out.occupancy_logits (B, ...)
"""

from lndf._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "_checkpoint": ("CHECKPOINT_FORMAT_VERSION", "MODEL_KINDS", "CheckpointError", "build_model", "default_checkpoint_path",
        "load_model", "read_checkpoint", "save_checkpoint",),
    "_configs": ("ELNDFConfig", "LNDFConfig", "NDFConfig",),
    "_elndf_net": ("ELNDFNet",),
    "_field": ("FieldOutput", "Latent",),
    "_lndf_net": ("LNDFNet",),
    "_ndf_net": ("NDFNet",),
})
