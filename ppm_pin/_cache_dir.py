"""Where ppm_pin keeps files it derives (one home for the cache location; internal).

``platformdirs.user_cache_dir("ppm_pin")`` by default; ``PPM_PIN_CACHE_DIR`` overrides it and
``PPM_PIN_CACHE=off`` (or ``0``, ``no``, ``false``) switches every disk cache off. Used by the
symbolic cache (:mod:`ppm_pin.paper.symbolic.cache`: sympy derivations). Nothing compiled is kept
here: the compiled parts are built when the package is installed.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir", "CACHE_DIR_ENV", "CACHE_SWITCH_ENV"]

CACHE_DIR_ENV = "PPM_PIN_CACHE_DIR"
"""Environment variable naming the cache directory (default: the user cache directory)."""
CACHE_SWITCH_ENV = "PPM_PIN_CACHE"
"""Environment variable; ``off`` (or ``0``, ``no``, ``false``) disables the disk cache."""


def cache_dir() -> Path | None:
    """The cache directory in use, or None when the disk cache is switched off."""
    if os.environ.get(CACHE_SWITCH_ENV, "").strip().lower() in ("off", "0", "no", "false"):
        return None
    override = os.environ.get(CACHE_DIR_ENV)
    if override:
        return Path(override)
    import platformdirs

    return Path(platformdirs.user_cache_dir("ppm_pin"))
