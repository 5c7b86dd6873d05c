"""Descriptor-field networks: L-NDF (local, ConvONet-style), the NDF vector-neuron baseline and
E-L-NDF (local, metric and SE(3)-invariant by construction).

All share one interface::

    model = load_model()                      # the shipped default L-NDF checkpoint
    latent = model.encode(cloud)              # cloud: (B, N, 3) tensor, metres
    out = model.query(latent, points)         # points: (B, ..., 3), same frame as the cloud
    out.descriptors                           # (B, ..., D), unit length; out.occupancy_logits (B, ...)
"""

from lndf.model.checkpoint import (
    CHECKPOINT_FORMAT_VERSION,
    MODEL_KINDS,
    CheckpointError,
    build_model,
    default_checkpoint_path,
    load_model,
    read_checkpoint,
    save_checkpoint,
)
from lndf.model.elndf_net import ELNDFConfig, ELNDFNet
from lndf.model.field import FieldOutput, Latent
from lndf.model.lndf_net import LNDFConfig, LNDFNet
from lndf.model.ndf_net import NDFConfig, NDFNet

__all__ = [
    "CHECKPOINT_FORMAT_VERSION",
    "MODEL_KINDS",
    "CheckpointError",
    "ELNDFConfig",
    "ELNDFNet",
    "FieldOutput",
    "Latent",
    "LNDFConfig",
    "LNDFNet",
    "NDFConfig",
    "NDFNet",
    "build_model",
    "default_checkpoint_path",
    "load_model",
    "read_checkpoint",
    "save_checkpoint",
]
