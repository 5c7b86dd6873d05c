"""The lndf studio: a viser web app for teleoperation-free demo authoring. Imports lndf, never
the reverse (the ``lndf studio`` command imports it lazily)."""

# lndf.sim first: it picks MuJoCo's headless GL platform (MUJOCO_GL=egl) before mujoco is first
# imported (mjviser imports it); otherwise no offscreen context, and Export writes no video.
import lndf.sim  # noqa: F401, I001

from studio.app import Studio, StudioConfig, serve

__all__ = ["Studio", "StudioConfig", "serve"]
