"""What a saved zip holds, checked before SB3's ``load`` reads it: which algorithm saved it and for which game.

SB3's ``load`` rebuilds the object from the zip's ``data`` entry and then fails deep inside
``set_parameters`` (``KeyError: 'param_groups'``) when a MACK zip is given to ``MAGAIL.load`` or the reverse,
and with an observation-shape message when ``env`` is another game. :func:`check_checkpoint` reads only the
zip's ``data`` entry (a small JSON file) and raises an error that names the file's algorithm and game and
what was expected instead.

Starting one algorithm from the other's policy is a real workflow (MAGAIL's generator from a MACK expert,
MACK fine-tuning a MAGAIL policy on the true reward); :data:`TRANSFER_HINT` is the recipe, with SB3's own
``set_parameters``.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from typing import Any

from stable_baselines3.common.save_util import json_to_data

from sb3_magail.envs import get_agent_layout
from sb3_magail.envs.layout import AgentLayout

#: how to start one algorithm from the other's policy (same game, same ``policy_kwargs``)
TRANSFER_HINT = (
    "To start {wanted} from this file's policy, build a {wanted} model on the same game with the same "
    "policy_kwargs and copy the policy's weights: "
    'model.set_parameters({{"policy": {saved}.load(path).policy.state_dict()}}, exact_match=False)'
)


def _read_data(path: Any) -> tuple[dict[str, Any], list[str]] | None:
    """The zip's JSON ``data`` entry and its file names, or ``None`` when ``path`` is not a readable zip."""
    if isinstance(path, (str, os.PathLike)):
        path = os.fspath(path)
        if not os.path.exists(path) and os.path.exists(path + ".zip"):
            path = path + ".zip"  # SB3's load adds the suffix too
        if not os.path.isfile(path):
            return None
        source: Any = path
    elif isinstance(path, io.IOBase) and path.seekable():
        position = path.tell()
        source = io.BytesIO(path.read())
        path.seek(position)
    else:
        return None
    try:
        with zipfile.ZipFile(source) as archive:
            names = archive.namelist()
            if "data" not in names:
                return {}, names
            return json.loads(archive.read("data").decode()), names
    except (zipfile.BadZipFile, ValueError):
        return None


def saved_kind(data: dict[str, Any]) -> str:
    """``"MAGAIL"`` or ``"MACK"``: which algorithm wrote a zip's ``data`` entry (MAGAIL's holds a discriminator)."""
    return "MAGAIL" if "discriminator_kind" in data else "MACK"


def _saved_layout(data: dict[str, Any]) -> AgentLayout | None:
    if "agent_layout" not in data:
        return None
    try:
        layout = json_to_data(json.dumps({"agent_layout": data["agent_layout"]}))["agent_layout"]
    except Exception:  # an unreadable pickle: let SB3's load report it
        return None
    return layout if isinstance(layout, AgentLayout) else None


def check_checkpoint(cls: type, path: Any, env: Any = None) -> None:
    """Raise a clear error when ``cls.load(path, env=env)`` cannot work: the zip was saved by another algorithm
    (MACK vs MAGAIL, or not by sb3-magail), or ``env`` is another game than the saved model's.

    What ``cls`` expects is its class attribute ``checkpoint_kind`` (``"MACK"`` or ``"MAGAIL"``), so this module
    needs no import of the algorithms.

    Paths that are not readable zips are left to SB3's ``load`` (which reports a missing file itself).
    """
    read = _read_data(path)
    if read is None:
        return
    data, names = read
    wanted = cls.__name__
    if "agent_layout" not in data:
        raise ValueError(
            f"{path!r} is not a sb3-magail checkpoint (it has no agent layout; files {names}); {wanted}.load expects "
            f"a zip written by {wanted}.save. A single-agent SB3 model loads with its own class (PPO.load, ...)"
        )
    saved = saved_kind(data)
    if getattr(cls, "checkpoint_kind", "MACK") != saved:
        what = (
            "a MAGAIL checkpoint (policy and discriminator)"
            if saved == "MAGAIL"
            else "a MACK checkpoint (no discriminator)"
        )
        raise ValueError(
            f"{path!r} is {what}, but {wanted}.load expects a {wanted} checkpoint; load it with {saved}.load. "
            + TRANSFER_HINT.format(wanted=wanted, saved=saved)
        )
    layout = _saved_layout(data)
    if env is not None and layout is not None:
        given = get_agent_layout(env)
        if not given.same_game(layout):
            raise ValueError(
                f"{path!r} holds a model of {layout.game_name}, but env is {given.game_name}: agents or "
                f"spaces differ. Pass a VecEnv of the model's own game, e.g. make_vec_env({layout.task_id or '...'!r})"
            )


__all__ = ["TRANSFER_HINT", "check_checkpoint", "saved_kind"]
