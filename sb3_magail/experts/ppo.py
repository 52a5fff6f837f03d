"""Parameter-shared SB3 PPO experts that were trained behind ``VecNormalize`` (the multiwalker expert).

A checkpoint is two files with one stem: ``<stem>.zip`` (``PPO.save``) and ``<stem>.npz`` (the observation
statistics ``obs_mean``, ``obs_var``, ``clip_obs``, ``epsilon`` of the training ``VecNormalize``, plus the
training command). :class:`NormalizedPPOExpert` normalizes raw observations with those frozen statistics, so the
expert plays on the plain multi-agent VecEnv like every other policy ``evaluate`` accepts.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from sb3_magail.envs import get_task

CHECKPOINT_DIR = Path(__file__).resolve().parent / "checkpoints"
_STATS_KEYS = ("obs_mean", "obs_var", "clip_obs", "epsilon")


def _find_vec_normalize(venv: Any) -> Any:
    from stable_baselines3.common.vec_env import VecNormalize

    env = venv
    while env is not None:
        if isinstance(env, VecNormalize):
            return env
        env = getattr(env, "venv", None)
    raise TypeError(f"{type(venv).__name__} is not wrapped in VecNormalize; save the model with PPO.save instead")


def save_ppo_expert(model: Any, venv: Any, stem: str | Path, command: str = "") -> Path:
    """Save ``model`` (``<stem>.zip``) and the observation statistics of ``venv``'s ``VecNormalize``
    (``<stem>.npz``); returns the stem."""
    stem = Path(stem)
    norm = _find_vec_normalize(venv)
    model.save(stem.with_suffix(".zip"))
    np.savez(
        stem.with_suffix(".npz"),
        obs_mean=np.asarray(norm.obs_rms.mean, dtype=np.float64),
        obs_var=np.asarray(norm.obs_rms.var, dtype=np.float64),
        clip_obs=np.float64(norm.clip_obs),
        epsilon=np.float64(norm.epsilon),
        command=np.str_(command),
    )
    return stem


class NormalizedPPOExpert:
    """A PPO policy over frozen ``VecNormalize`` observation statistics, with an SB3-style ``predict``.

    :param model: the PPO model
    :param obs_mean: mean of the training observations
    :param obs_var: their variance
    :param clip_obs: normalized observations are clipped to ``[-clip_obs, clip_obs]``
    :param epsilon: added to the variance
    :param name: short name recorded in demonstration metadata
    """

    def __init__(
        self,
        model: Any,
        obs_mean: np.ndarray,
        obs_var: np.ndarray,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
        name: str = "ppo-expert",
    ):
        self.model = model
        self.obs_mean = np.asarray(obs_mean, dtype=np.float32)
        self.obs_std = np.sqrt(np.asarray(obs_var, dtype=np.float64) + epsilon).astype(np.float32)
        self.clip_obs = float(clip_obs)
        self.name = name
        shape = model.observation_space.shape
        if self.obs_mean.shape != shape or self.obs_std.shape != shape:
            raise ValueError(
                f"observation statistics of shape {self.obs_mean.shape} do not match the model's observation "
                f"space {shape}"
            )

    @property
    def policy(self) -> Any:
        return self.model.policy

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(
            (np.asarray(obs, dtype=np.float32) - self.obs_mean) / self.obs_std, -self.clip_obs, self.clip_obs
        )

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = False
    ):
        return self.model.predict(self.normalize(observation), state, episode_start, deterministic)

    @classmethod
    def load(cls, stem: str | Path, name: str = "ppo-expert", device: str = "cpu") -> NormalizedPPOExpert:
        """Load ``<stem>.zip`` and ``<stem>.npz``; ``FileNotFoundError`` names a missing file."""
        from stable_baselines3 import PPO

        stem = Path(stem)
        if stem.suffix in (".zip", ".npz"):
            stem = stem.with_suffix("")
        for path in (stem.with_suffix(".zip"), stem.with_suffix(".npz")):
            if not path.exists():
                raise FileNotFoundError(f"PPO expert checkpoint file {path} is missing (a checkpoint is .zip + .npz)")
        with np.load(stem.with_suffix(".npz"), allow_pickle=False) as stats:
            missing = [k for k in _STATS_KEYS if k not in stats]
            if missing:
                raise ValueError(f"{stem.with_suffix('.npz')} lacks the observation statistics {missing}")
            values = {k: stats[k] for k in _STATS_KEYS}
        model = PPO.load(stem.with_suffix(".zip"), device=device)
        return cls(
            model,
            values["obs_mean"],
            values["obs_var"],
            float(values["clip_obs"]),
            float(values["epsilon"]),
            name=name,
        )


def ppo_checkpoint_stem(task: str) -> Path:
    """Stem of the shipped PPO expert checkpoint of a task (``checkpoints/<task>``; may not exist yet)."""
    return CHECKPOINT_DIR / get_task(task).task_id


def bundle_ppo_expert(stem: str | Path, task: str, overwrite: bool = False) -> Path:
    """Copy a PPO checkpoint (``<stem>.zip`` + ``.npz``) to the package's checkpoint folder for ``task``."""
    stem = Path(stem)
    target = ppo_checkpoint_stem(task)
    NormalizedPPOExpert.load(stem)  # validates both files
    for suffix in (".zip", ".npz"):
        dest = target.with_suffix(suffix)
        if dest.exists() and not overwrite:
            raise FileExistsError(f"{dest} exists; pass overwrite=True to replace the bundled expert")
    for suffix in (".zip", ".npz"):
        shutil.copyfile(stem.with_suffix(suffix), target.with_suffix(suffix))
    return target
