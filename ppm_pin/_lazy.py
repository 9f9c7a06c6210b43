"""A module imported on first use, for heavy dependencies only some code paths need.

``scipy.linalg`` alone costs 0.2-0.3 s of start-up (it imports most of numpy's
lazy submodules), which ``ppm-pin -h`` and the commands that never factor a
matrix should not pay.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["LazyModule"]


class LazyModule:
    """Stands for the module ``name`` and imports it at the first attribute read.

    Each attribute read once is kept on the instance, so later reads cost what a
    module attribute costs (hot loops call ``_lapack.dpotrf`` through it).
    """

    def __init__(self, name: str) -> None:
        self._lazy_name = name

    @property
    def module(self) -> ModuleType:
        """The module itself (imported now if it was not)."""
        return importlib.import_module(self._lazy_name)

    def __getattr__(self, attribute: str):
        value = getattr(self.module, attribute)
        setattr(self, attribute, value)
        return value

    def __repr__(self) -> str:
        return f"<lazily imported module {self._lazy_name!r}>"
