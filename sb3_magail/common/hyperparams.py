"""The values of a ``zoo_configs/<algo>.yml`` entry, read as rl-baselines3-zoo writes them.

The files follow rl-zoo3's hyperparameter format, so that ``python -m sb3_magail.zoo`` (rl-zoo3 itself),
``MAGAIL("MlpPolicy", "<task>")``, ``sb3-magail train`` and the reproduction grid read the same entries:

- ``n_envs`` (number of games), ``n_timesteps`` (joint environment steps), ``policy``, ``env_kwargs``;
- schedules as strings: ``learning_rate: lin_0.1`` decays linearly from 0.1 to 0 over ``learn()``; a plain
  number stays a number (MACK's own ``lr_decay`` then decides, as for a keyword passed in Python);
- ``policy_kwargs`` as the zoo writes it, a Python expression in a string:
  ``policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[256, 256]))"`` (a YAML mapping is accepted too);
- sb3-magail's own keys: ``backend`` (``pettingzoo`` or ``batched``) and the algorithm's keywords
  (``discriminator``, ``demonstrations``, ``augment``, ``kfac_kwargs``, ...), passed on as they are.

:func:`parse_hyperparams` is the one function that turns an entry's values into Python objects. Strings are
not ``eval``-ed: only ``dict(...)``, lists, tuples, numbers, strings, booleans, ``None`` and torch activation
classes (``nn.ReLU``, ``th.nn.Tanh``) are accepted.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping
from typing import Any

from stable_baselines3.common.utils import LinearSchedule

from sb3_magail.errors import ConfigError

#: keys whose string values are schedules (``lin_<initial value>``)
SCHEDULE_KEYS = ("learning_rate",)
#: keys whose string values are Python expressions (as rl-zoo3 writes ``policy_kwargs``)
EXPRESSION_KEYS = ("policy_kwargs",)


def parse_schedule(key: str, value: Any) -> Any:
    """``"lin_0.1"`` -> a linear schedule from 0.1 to 0; numbers and callables are returned unchanged."""
    if not isinstance(value, str):
        return value
    kind, _, initial = value.partition("_")
    try:
        start = float(initial)
    except ValueError:
        start = None
    if kind != "lin" or start is None:
        raise ConfigError(f"{key}: {value!r} is not a schedule; write a number or 'lin_<initial value>' (e.g. lin_0.1)")
    return LinearSchedule(start, 0.0, 1.0)


def _torch_class(node: ast.Attribute, text: str) -> Any:
    from torch import nn

    path = []
    while isinstance(node, ast.Attribute):
        path.append(node.attr)
        node = node.value  # type: ignore[assignment]
    if isinstance(node, ast.Name):
        path.append(node.id)
    path.reverse()
    if path[:-1] in (["nn"], ["th", "nn"], ["torch", "nn"]) and isinstance(getattr(nn, path[-1], None), type):
        return getattr(nn, path[-1])
    raise ConfigError(f"{text!r}: {'.'.join(path)} is not a torch.nn class (write e.g. nn.ReLU)")


def _literal(node: ast.AST, text: str) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, (ast.List, ast.Tuple)):
        items = [_literal(n, text) for n in node.elts]
        return items if isinstance(node, ast.List) else tuple(items)
    if isinstance(node, ast.Dict):
        return {_literal(k, text): _literal(v, text) for k, v in zip(node.keys, node.values)}  # type: ignore[arg-type]
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        return -_literal(node.operand, text)
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        return {kw.arg: _literal(kw.value, text) for kw in node.keywords}
    if isinstance(node, ast.Attribute):
        return _torch_class(node, text)
    raise ConfigError(
        f"{text!r}: only dict(...), lists, numbers, strings and nn.<Activation> are allowed, not {ast.unparse(node)!r}"
    )


def parse_expression(key: str, value: Any) -> Any:
    """A ``policy_kwargs`` string as rl-zoo3 writes it (``"dict(net_arch=[64, 64])"``) -> a dict."""
    if not isinstance(value, str):
        return value
    try:
        tree = ast.parse(value, mode="eval")
    except SyntaxError as exc:
        raise ConfigError(f"{key}: {value!r} is not a Python expression ({exc.msg})") from None
    parsed = _literal(tree.body, value)
    if not isinstance(parsed, dict):
        raise ConfigError(f"{key}: {value!r} must be a dict(...), got {type(parsed).__name__}")
    return parsed


def parse_hyperparams(entry: Mapping[str, Any]) -> dict[str, Any]:
    """The Python values of one task's entry (a fresh dict; the entry is not modified).

    :param entry: the task's mapping as ``yaml.safe_load`` returns it
    :raises ConfigError: (a ``ValueError``) a schedule or ``policy_kwargs`` string that cannot be read, saying
        what is expected
    """
    if not isinstance(entry, Mapping):
        raise ConfigError(f"a task's hyperparameters must be a mapping of keys to values, got {type(entry).__name__}")
    hp = dict(entry)
    for key in SCHEDULE_KEYS:
        if key in hp:
            hp[key] = parse_schedule(key, hp[key])
    for key in EXPRESSION_KEYS:
        if key in hp:
            hp[key] = parse_expression(key, hp[key])
    for key in ("n_envs", "n_timesteps"):
        if key in hp:
            value = hp[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 1 or value != int(value):
                raise ConfigError(f"{key} must be a positive whole number, got {value!r}")
            hp[key] = int(value)
    return hp
