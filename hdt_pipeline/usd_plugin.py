"""Registers the codeless USD schema ``HdtMaterialAPI`` (``schemas/usd/``).

USD finds plugins through ``PXR_PLUGINPATH_NAME``, read when ``pxr`` first
loads its plugin registry. Importing :mod:`hdt_pipeline` imports this module,
which prepends the folder holding ``plugInfo.json`` to that variable (without
importing ``pxr``). When ``pxr`` was imported before ``hdt_pipeline``, the
folder is registered with ``Plug.Registry`` directly instead; that works as
long as USD's schema registry was not built yet.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ENV_VAR = "PXR_PLUGINPATH_NAME"


def plugin_dir() -> Path:
    """The folder holding ``plugInfo.json``: packaged copy in a wheel, else ``schemas/usd``."""
    here = Path(__file__).resolve().parent
    packaged = here / "_schemas" / "usd"
    return packaged if packaged.is_dir() else here.parent / "schemas" / "usd"


def register() -> None:
    """Make ``HdtMaterialAPI`` known to USD (idempotent)."""
    folder = str(plugin_dir())
    current = os.environ.get(ENV_VAR, "")
    if folder not in current.split(os.pathsep):
        os.environ[ENV_VAR] = folder + (os.pathsep + current if current else "")
    if "pxr" in sys.modules:
        from pxr import Plug

        Plug.Registry().RegisterPlugins(folder)


register()
