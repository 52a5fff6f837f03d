"""Loading a saved model whose class the caller does not know: the one place that reads which algorithm saved a zip.

>>> from sb3_magail.models import load_model
>>> model = load_model("runs/magail-coop-comm-seed0/model.zip")  # MAGAIL or MACK, read from the file  # doctest: +SKIP
"""

from __future__ import annotations

import json
import os
import zipfile
from typing import Any

from sb3_magail.common.checkpoints import saved_kind
from sb3_magail.errors import InputNotFoundError, UsageError


def load_model(path: str | os.PathLike, device: str = "cpu", **kwargs: Any):
    """A model saved by ``MACK.save`` or ``MAGAIL.save``, loaded with the class that saved it.

    :param path: the ``.zip``
    :param device: torch device
    :param kwargs: passed on to the class's ``load`` (``env=``, ``demonstrations=``, ...)
    :raises FileNotFoundError: no such file (:class:`~sb3_magail.errors.InputNotFoundError`)
    :raises ValueError: the file is not a sb3-magail model, saying what it is (:class:`~sb3_magail.errors.UsageError`)
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise InputNotFoundError(f"no model file {path!r}; expected a .zip written by MACK/MAGAIL .save()")
    if os.path.isdir(path):
        inside = os.path.join(path, "model.zip")
        raise InputNotFoundError(f"{path!r} is a folder; expected a saved .zip (e.g. {inside})")
    if not zipfile.is_zipfile(path):
        raise UsageError(f"{path!r} is not a saved model (a .zip written by MACK/MAGAIL .save())")
    with zipfile.ZipFile(path) as archive:
        if "data" not in archive.namelist():
            raise UsageError(f"{path!r} is a zip file but not a saved Stable-Baselines3 model (it has no 'data')")
        data = json.loads(archive.read("data"))
    policy_module = str(data.get("policy_class", {}).get("__module__", ""))
    if not policy_module.startswith("sb3_magail."):
        raise UsageError(
            f"{path!r} is a Stable-Baselines3 model with policy from {policy_module or 'an unknown module'}; "
            "expected a MACK or MAGAIL model (sb3_magail)"
        )
    from sb3_magail import MACK, MAGAIL

    cls = MAGAIL if saved_kind(data) == "MAGAIL" else MACK
    return cls.load(path, device=device, **kwargs)


__all__ = ["load_model"]
