"""Lab registry: every module in this package that defines ``LAB`` is a lab.

Adding a lab means adding one module here (and its text under ``texts/``); nothing else changes.
"""

from __future__ import annotations

import importlib
import pkgutil
from functools import lru_cache

from labs.base import Lab, LabError

_NOT_LABS = {"base"}


@lru_cache(maxsize=1)
def registry() -> dict[str, Lab]:
    found: dict[str, Lab] = {}
    for info in pkgutil.iter_modules(__path__):
        if info.name in _NOT_LABS or info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        lab = getattr(module, "LAB", None)
        if isinstance(lab, Lab):
            found[lab.id] = lab
    return dict(sorted(found.items()))


def get_lab(lab_id: str) -> Lab:
    labs = registry()
    if lab_id not in labs:
        raise LabError(f"unknown lab {lab_id!r}; valid: {', '.join(labs) or '(none)'}")
    return labs[lab_id]


__all__ = ["Lab", "LabError", "get_lab", "registry"]
