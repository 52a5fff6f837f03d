"""MACK's progress bar: SB3's, counted in joint environment steps."""

from __future__ import annotations

from stable_baselines3.common.callbacks import ProgressBarCallback

from sb3_magail.envs import get_agent_layout


class JointStepProgressBar(ProgressBarCallback):
    """SB3's progress bar, advanced by joint environment steps (games), not by VecEnv slots.

    Its total is what ``learn`` runs: whole rollouts of ``n_steps * n_games`` joint steps, so a budget that is not
    a multiple of the rollout ends on the next multiple (1,000 more steps in 80-step rollouts run 1,040), and the
    bar ends full at that count instead of running past its total.
    """

    def _on_training_start(self) -> None:
        from stable_baselines3.common import callbacks as sb3_callbacks

        remaining = self.locals["total_timesteps"] - self.model.num_timesteps
        rollout = self.model.n_steps * get_agent_layout(self.training_env).n_games
        self.pbar = sb3_callbacks.tqdm(total=max(-(-remaining // rollout), 0) * rollout)

    def _on_step(self) -> bool:
        self.pbar.update(get_agent_layout(self.training_env).n_games)
        return True


__all__ = ["JointStepProgressBar"]
