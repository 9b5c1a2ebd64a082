"""Optional extras (MuJoCo, Dask, viser, cascadio, matplotlib): imported when a command needs
them, with a one-line error naming what to install when one is missing.

An interrupt is not a missing package: native modules built with pybind11 (MuJoCo's) turn
whatever their initialisation raised — a Ctrl-C included — into ``ImportError("initialization
failed")``. :func:`require` and :func:`interrupted` look through that to the interrupt.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import BioloidError, MissingDependencyError


def interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` is, or was caused by, a :class:`KeyboardInterrupt` (its cause/context chain)."""
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return True
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return False


def require(
    module: str, message: str, *, where: str | None = None, error: type[BioloidError] = MissingDependencyError
) -> ModuleType:
    """``import module``, or ``error(message)`` when it is not installed; a Ctrl-C during the
    import stays a :class:`KeyboardInterrupt` (exit 130), whatever the module turned it into."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if interrupted(exc):
            raise KeyboardInterrupt from None
        raise error(message, where=where) from None


__all__ = ["interrupted", "require"]
