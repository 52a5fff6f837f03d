"""Optional dependencies: import them with an error that names the extra to install.

The extras (``setup.cfg``): ``sisl`` (multiwalker, Box2D), ``video`` (MP4 output, imageio-ffmpeg),
``baselines`` (BC and GAIL through imitation), ``zoo`` (rl-zoo3), ``ray`` (the Ray backend of
``sb3-magail reproduce``), ``notebooks``, ``docs`` and ``dev``. TensorBoard (``tensorboard_log=``), tqdm and
rich (``progress_bar=True``), matplotlib and imageio are in the core install.
"""

from __future__ import annotations

import importlib
from types import ModuleType

#: the ``extra`` of a dependency of the core install: the message then says to reinstall the package
CORE = "core"


def install_hint(extra: str | None) -> str:
    """The pip command that installs ``extra`` (``None`` or :data:`CORE`: the package itself)."""
    if extra in (None, CORE):
        return "pip install sb3-magail (it is a core dependency: the installation is incomplete, reinstall it)"
    return f"pip install 'sb3-magail[{extra}]'"


def require(module: str, extra: str | None, purpose: str) -> ModuleType:
    """Import ``module`` or raise an ImportError telling which ``sb3-magail[extra]`` provides it.

    :param module: dotted module name
    :param extra: the package extra that installs it (``"core"`` or ``None`` for a core dependency)
    :param purpose: what needs it, for the message
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        kind = "dependency" if extra in (None, CORE) else "optional dependency"
        raise ImportError(
            f"{purpose} need(s) the {kind} {module!r}, which is not installed: {install_hint(extra)} "
            f"(original error: {exc})"
        ) from exc
