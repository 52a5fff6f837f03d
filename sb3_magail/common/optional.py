"""Optional dependencies: import them with an error that names the extra to install."""

from __future__ import annotations

import importlib
from types import ModuleType


def require(module: str, extra: str, purpose: str) -> ModuleType:
    """Import ``module`` or raise an ImportError telling which ``sb3-magail[extra]`` provides it.

    :param module: dotted module name
    :param extra: the package extra that installs it
    :param purpose: what needs it, for the message
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(
            f"{purpose} need(s) the optional dependency {module!r}, which is not installed: "
            f"pip install 'sb3-magail[{extra}]' (original error: {exc})"
        ) from exc
