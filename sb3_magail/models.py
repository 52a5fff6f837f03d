"""Loading a saved model whose class the caller does not know: the one place that reads which algorithm saved a zip
(MACK or MAGAIL, SB3's format; or one of the baselines, BC or GAIL, :mod:`sb3_magail.baselines`' format).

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
    """A model saved by ``MACK.save``, ``MAGAIL.save`` or a baseline's ``save``, loaded with the class that saved it.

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
        names = archive.namelist()
        if "data" not in names and "data.json" in names:
            return _load_baseline(path, json.loads(archive.read("data.json")), device, **kwargs)
        if "data" not in names:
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


def _load_baseline(path: str, data: dict[str, Any], device: str, **kwargs: Any):
    from sb3_magail import baselines

    classes = {"BC": baselines.BC, "GAIL": baselines.GAIL}
    if data.get("class") not in classes:
        raise UsageError(f"{path!r} holds a {data.get('class')!r} checkpoint; expected MACK, MAGAIL, BC or GAIL")
    return classes[data["class"]].load(path, device=device, **kwargs)


__all__ = ["load_model"]
