"""Model selection (not in the paper): the actor that reaches most validation targets of the
agent's own is the one evaluated, reported and saved, and more actor steps on the final
critics give it more actors to choose from."""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.record.loggers import Logger

from agrl.evaluate import EvalResult, Evaluator
from agrl.learn.factories import Agent
from agrl.loggers import log_metrics
from agrl.modules import GoalModel
from agrl.progress import progress_bar

SELECT_PREFIX = "select/"


class ActorSelection:
    """Keeps the actor that reaches most validation targets (model selection; not in the
    paper).

    Every ``learn.selection.every`` env steps, and at the end, the actor is evaluated as the
    held-out targets are (the target's code alone, from the fixed start), on
    ``learn.eval_targets`` other valid targets drawn with ``learn.selection.seed``; the actor with
    the highest success there, ties broken by the lower median final distance, is kept. The
    held-out targets never choose: they only measure the chosen actor.

    Args:
        cfg: the run config (``learn.selection``, and what :class:`~agrl.evaluate.Evaluator`
            reads); the schema refuses a ``learn.selection.seed`` that is ``learn.eval_seed``.
        goal_model: the goal model the policy is conditioned through.
        logger: streams the ``select/...`` metrics.
    """

    def __init__(self, cfg: DictConfig, goal_model: GoalModel, logger: Logger | None) -> None:
        selection = cfg.learn.selection
        validation = copy.deepcopy(cfg)
        validation.learn.eval_seed = selection.seed
        # Building an env draws from torch's global stream: forked, so that the training
        # draws the same numbers with validation as without.
        with torch.random.fork_rng(devices=[]):
            self.evaluator = Evaluator(validation, goal_model, waypoints=False)
        self.every = int(selection.every)
        self.logger = logger
        self.state: dict[str, Any] = {
            "next": self.every,
            "score": None,
            "env_steps": 0,
            "actor": None,
            "history": [],  # [env steps, validation success] of every validation
        }

    def __call__(self, actor: TensorDictModule, frames: int, last: bool) -> EvalResult | None:
        """Validates ``actor`` when ``every`` steps have passed or at the ``last``
        batch; keeps its parameters if it is the best so far."""
        if frames < self.state["next"] and not last:
            return None
        while self.state["next"] <= frames:
            self.state["next"] += self.every
        return self.validate(actor, frames)

    def validate(
        self, actor: TensorDictModule, frames: int, final_actor_steps: int = 0
    ) -> EvalResult:
        """Validates ``actor`` (trained for ``frames`` env steps, then ``final_actor_steps``
        on the final critics) and keeps its parameters if it is the best so far."""
        result, _ = self.evaluator(actor, frames)
        score = [result.success, -result.final_distance_median]
        if self.state["score"] is None or score > self.state["score"]:
            actor_state = {k: v.detach().clone() for k, v in actor.state_dict().items()}
            self.state.update(
                score=score,
                env_steps=frames,
                final_actor_steps=final_actor_steps,
                actor=actor_state,
            )
        self.state["history"].append([frames, result.success])
        log_metrics(self.logger, result.as_metrics(SELECT_PREFIX), step=frames)
        return result

    def summary(self) -> dict[str, float]:
        """When the kept actor was trained, and its validation success and median."""
        success, negative_median = self.state["score"]
        return {
            "env_steps": self.state["env_steps"],
            "final_actor_steps": self.state.get("final_actor_steps", 0),
            "validation_success": success,
            "validation_final_distance_median": -negative_median,
        }


def final_actor_steps(
    cfg: DictConfig,
    agent: Agent,
    sample: Callable[[], TensorDictBase],
    selection: ActorSelection,
    frames: int,
    visited: Callable[[], TensorDictBase] | None = None,
) -> None:
    """``learn.selection.final_actor_steps.steps`` more actor steps on the final critics, which
    no longer change, the actor validated every ``validate_every`` of them (``selection``
    keeps it when it does best; not in the paper).

    An actor's success can move far within a few hundred actor steps even on a critic that
    stays the same (``bench/frozen_critic.py`` shows it), while its success on validation
    targets and on held-out ones move together: validating more of the actors this walk goes
    through lets the selection find a better one. ``sample`` returns a replay batch prepared
    as the training's are; ``visited``, the noise-free robots' states for the greedy term
    of ``learn.greedy.noiseless`` (those of the last batches).
    """
    final = cfg.learn.selection.final_actor_steps
    update = agent.update
    bar = progress_bar(total=final.steps, desc="final actor steps", unit="step")
    for step in range(1, final.steps + 1):
        update.actor_step(sample(), None if visited is None else visited())
        if step % final.validate_every == 0 or step == final.steps:
            result = selection.validate(agent.evaluated_actor, frames, final_actor_steps=step)
            bar.set_postfix(validation_success=f"{result.success:.2f}")
        bar.update(1)
    bar.close()
