"""MuJoCo itself: imported here on first use, with its warnings kept in this process."""

from __future__ import annotations

#: MuJoCo's warnings of this process ("Nan, Inf or huge value in QACC …"): kept here instead of
#: MuJoCo's default, which prints them and appends them to MUJOCO_LOG.TXT in the current folder
WARNINGS: list[str] = []


def _keep_warning(message) -> None:
    WARNINGS.append(str(message).strip())


def require_mujoco():
    """The ``mujoco`` module, or a one-line error naming the extra to install."""
    from ..optional import require

    mujoco = require("mujoco", "simulation needs MuJoCo: pip install 'bioloidctl[sim]' (or pip install mujoco)")
    if hasattr(mujoco, "set_mju_user_warning") and mujoco.get_mju_user_warning() is not _keep_warning:
        mujoco.set_mju_user_warning(_keep_warning)  # no MUJOCO_LOG.TXT in the user's folder
    return mujoco


__all__ = ["WARNINGS", "require_mujoco"]
