"""The lndf studio: a viser web app for teleoperation-free demo authoring. Imports lndf, never
the reverse; ``lndf studio`` (the CLI, the other composition root) parses ``StudioConfig``."""

import lndf  # noqa: F401, I001  first: pins CPU code paths and MuJoCo's headless GL before numpy or mujoco load

from lndf._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "app": ("Studio", "serve", "serve_forever"),
    "config": ("StudioConfig",),
})
