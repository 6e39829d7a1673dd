"""The callback of a training run (stable-baselines3's ``BaseCallback``): at the start
of every rollout it keeps the run's warm-ups, takes its checkpoints and evaluations,
and honours a stop request. Imported by :meth:`train.run.Run.train` only, so that
the rest of ``train`` imports without stable-baselines3."""

from __future__ import annotations

import inspect

from stable_baselines3.common.callbacks import BaseCallback

from train.actor import actor_state, set_actor_state, zero_output_layer
from train.config import algorithm_class

__all__ = ["Periodic"]


class Periodic(BaseCallback):
    """The run's schedule, applied at the start of every rollout (step ``n``):

    * ``residual_warmup`` (residual runs): for ``n < residual_warmup`` the actor's
      output is zeroed, so the agent acts as the reference while the critic learns
      the reference's values;
    * an ``init_model`` run (SAC, TD3) makes no gradient step in its first
      ``learning_starts`` steps, which it collects with the trained agent's own
      actions; for ``n < critic_warmup`` the trained actor (and entropy coefficient),
      copied when this callback is made, is put back, and no evaluation is taken
      (the evaluations start again with the first free step);
    * a stop request (:attr:`train.run.Run.stop_requested`) writes a checkpoint and
      ends training at the next step, which is not part of it and is collected again
      on ``--resume``;
    * an evaluation every ``eval_freq`` steps, counted from the last one (on a
      resume, the checkpoint's ``last_evaluation``: the schedule of an uninterrupted
      run), then a checkpoint every ``checkpoint_freq`` steps, counted from the step
      the run (re)started at (a checkpoint's; the evaluation of its step is before
      it, so a resume does not take it again).

    Checkpoints are taken at the start of a rollout: every collected step is then
    stored (and, for PPO, trained on), so count and buffer agree. At the end of
    training the actor is left as it acted (zeroed, or the trained agent's), so the
    saved model is the one evaluated.

    Args:
        run: the :class:`train.run.Run` (its checkpoints and evaluations).
        model: the run's model, at the step training starts from.
        evaluate: ``evaluate(model, n)`` evaluates at step ``n`` (a row of
            ``evaluations.json``).
        last_evaluation: the step of the run's last evaluation (default: the
            model's step).
    """

    def __init__(self, run, model, evaluate, last_evaluation: int | None = None) -> None:
        super().__init__()
        settings = run.settings()
        self.run, self.evaluate = run, evaluate
        self.residual_warmup = settings.residual_warmup if run.residual else 0
        self.critic_warmup = settings.critic_warmup
        self.eval_freq, self.checkpoint_freq = settings.eval_freq, settings.checkpoint_freq
        self.last_eval = self.last_ckpt = model.num_timesteps
        if last_evaluation is not None:
            self.last_eval = int(last_evaluation)
        self.stop_saved = False
        # An init_model run's gradient steps are held at 0 for its first learning_starts.
        self.hold, self.gradient_steps = 0, None
        if settings.init_model and run.algo in ("sac", "td3"):
            defaults = inspect.signature(algorithm_class(run.algo).__init__).parameters
            c = run.config
            self.hold = int(c.get("learning_starts", defaults["learning_starts"].default))
            self.gradient_steps = c.get("gradient_steps", defaults["gradient_steps"].default)
        # A checkpoint within the critic warm-up holds the trained actor: a resume keeps it.
        self.frozen = actor_state(model) if model.num_timesteps < self.critic_warmup else None

    def _held(self, n: int) -> bool:
        return self.frozen is not None and n < self.critic_warmup

    def _on_rollout_start(self) -> None:
        n = self.model.num_timesteps
        if n < self.residual_warmup:
            zero_output_layer(self.model)
        if self.hold:
            self.model.gradient_steps = 0 if n < self.hold else self.gradient_steps
        held = self._held(n)
        if held:
            set_actor_state(self.model, self.frozen)
        if self.run.stop_requested:
            self.run.save_checkpoint(self.model, self.last_eval)
            self.stop_saved = True
            return
        if n - self.last_eval >= self.eval_freq and not held:
            self.last_eval = n
            self.evaluate(self.model, n)
        if n - self.last_ckpt >= self.checkpoint_freq:
            self.run.save_checkpoint(self.model, self.last_eval)
            self.last_ckpt = n

    def _on_step(self) -> bool:
        return not self.stop_saved

    def _on_training_end(self) -> None:
        n = self.model.num_timesteps
        if n < self.residual_warmup:
            zero_output_layer(self.model)  # saved as it acted: the reference
        if self._held(n):
            set_actor_state(self.model, self.frozen)  # saved as it acted
