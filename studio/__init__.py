"""The lndf studio: a viser web app for teleoperation-free demo authoring. Imports lndf, never
the reverse (the ``lndf studio`` command imports it lazily)."""

from studio.app import Studio, StudioConfig, serve

__all__ = ["Studio", "StudioConfig", "serve"]
