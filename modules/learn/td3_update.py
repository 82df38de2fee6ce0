"""One TD3 update per call, on TorchRL's ``TD3Loss`` and ``SoftUpdate``.

At batch 256 on a CPU, TD3Loss's per-call work (tensordict plumbing, parameter swapping,
vmap) costs about as much as the arithmetic, so the update does only the calls TD3 needs:
the critic loss on every call and the actor loss (plus the target update) only on delayed
calls, where ``loss(batch)`` would compute both every time. ``bench/td3_updates.py``
measures it against a bare-PyTorch TD3 on the same networks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn
from torchrl.data import TensorSpec
from torchrl.objectives import SoftUpdate, TD3Loss

from agrl.modules.learn.actor_critic import single_action_spec

LOSS_FUNCTIONS = ("l2", "smooth_l1", "l1")


def _pass_through(*entries: torch.Tensor) -> tuple[torch.Tensor, ...]:
    return entries


class TD3Update:
    """TD3 (Fujimoto et al., 2018) gradient steps on replay batches.

    Each call takes one critic step on the twin critics (one Adam over both, stacked by
    TD3Loss); every ``policy_delay``-th call also takes one actor step, on the updated
    critics, followed by a soft update of all target networks. The critic loss is
    :class:`~torchrl.objectives.TD3Loss`'s ``value_loss``; the actor loss has the value of its
    ``actor_loss`` but evaluates only the critic that TD3 uses (:meth:`actor_loss`).

    A critic may read entries the actor does not (e.g. :class:`~agrl.modules.GeodesicFeatures`,
    known only in training): TD3Loss builds the next state's critic input from the actor's
    inputs alone, so the loss gets the actor followed by a pass-through of those entries.

    The actor's parameters are trained in place (a collector holding the actor, or the
    exploration policy built on it, sees every update). The critics' parameters are
    TD3Loss's: ``update.loss.qvalue_network_params`` (two stacked copies of ``critic``,
    resampled by TorchRL so the twins differ).

    Args:
        actor: deterministic actor writing ``"action"`` (e.g. from
            :func:`~agrl.modules.make_td3_actor_critic`).
        critic: Q network writing ``"state_action_value"``.
        action_spec: bounded action spec, for clipping the smoothed target actions; a
            batched env spec (``env.action_spec``) is reduced to one sub-env's.
        gamma: discount.
        tau: soft-update rate of the target networks.
        policy_noise: std of the target-policy smoothing noise.
        noise_clip: clip of that noise.
        policy_delay: critic steps per actor step.
        actor_lr: Adam learning rate of the actor.
        critic_lr: Adam learning rate of the critics.
        loss_function: critic regression loss, ``"l2"`` (the original TD3), ``"smooth_l1"``
            or ``"l1"``. Under ``"l1"`` every transition pulls the critic with the same
            strength whatever its error, so the large errors of far goals under an
            unbounded reward (the paper's -MSE) do not drown the small Q differences near
            a goal.
        deactivate_vmap: evaluate the twin critics one after the other instead of with
            ``torch.vmap`` (measured faster on CPU at these sizes: vmap's batched linear
            layers cost more than two plain ones).
        greedy_weight: weight of a second actor loss term (0: TD3's alone), the squared
            distance from the actor's action to the best, by the first critic, of
            ``greedy_candidates`` uniform actions and the actor's own, on the first
            ``greedy_states`` states of the batch (policy improvement by sampling, as in
            Simmons-Edler et al., 2019). The deterministic policy gradient only climbs the
            critic locally: where the critic is flat around the actor's action (a robot
            pushing against an obstacle moves nowhere whatever it turns), it never leaves.
        greedy_candidates: uniform actions drawn per state for that term.
        greedy_states: states of each batch it is computed on.
        visited_greedy_weight: weight of the same term on the states passed to a call as
            ``visited`` (0: none), e.g. those the noise-free actor visits from where
            evaluation starts. Replayed states are spread over everything the exploring
            robots did; the places where the deterministic actor stops are rare among them,
            while a stopped robot fills its own episode with them.
        actor_average: decay of an exponential moving average of the actor's weights,
            updated after every actor step (0: none). The average (:attr:`averaged_actor`)
            is a policy of its own that the updates never act through: where the actor
            swings between good and poor policies as it follows a changing critic, the
            average of its recent weights swings less (weight averaging, Nikishin et al.,
            2018).
        actor_lr_end: the actor's learning rate after ``actor_lr_steps`` actor steps,
            reached linearly from ``actor_lr`` (torch's ``LinearLR``) and held
            after (None: constant). Adam's steps are about ``lr`` in size whatever the
            gradient, so a smaller rate late keeps an actor that follows a changing critic
            from drifting as far between two evaluations.
        actor_lr_steps: actor steps over which the rate goes to ``actor_lr_end``.

    Raises:
        ValueError: ``policy_delay < 1``, an unknown ``loss_function``, ``actor_average``
            outside [0, 1), ``actor_lr_end`` not in (0, ``actor_lr``] or ``actor_lr_steps``
            < 1 with it, or an unbounded action spec.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from agrl.modules import make_td3_actor_critic
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> actor, critic = make_td3_actor_critic(4, 2, spec)
        >>> update = TD3Update(actor, critic, spec)
        >>> n = 32
        >>> step = {"observation": torch.randn(n, 4), "goal": torch.randn(n, 2)}
        >>> batch = TensorDict(
        ...     {**step, "action": torch.rand(n, 2) * 2 - 1,
        ...      "next": {**step, "reward": torch.randn(n, 1),
        ...               "done": torch.zeros(n, 1, dtype=torch.bool),
        ...               "terminated": torch.zeros(n, 1, dtype=torch.bool)}},
        ...     batch_size=[n],
        ... )
        >>> sorted(update(batch).keys()), sorted(update(batch).keys())
        (['loss_qvalue', 'q_value'], ['loss_actor', 'loss_qvalue', 'q_value'])
    """

    def __init__(
        self,
        actor: TensorDictModule,
        critic: TensorDictModule,
        action_spec: TensorSpec,
        *,
        gamma: float = 0.99,
        tau: float = 0.005,
        policy_noise: float = 0.2,
        noise_clip: float = 0.5,
        policy_delay: int = 2,
        actor_lr: float = 1e-3,
        critic_lr: float = 1e-3,
        loss_function: str = "l2",
        deactivate_vmap: bool = True,
        greedy_weight: float = 0.0,
        greedy_candidates: int = 32,
        greedy_states: int = 256,
        visited_greedy_weight: float = 0.0,
        actor_average: float = 0.0,
        actor_lr_end: float | None = None,
        actor_lr_steps: int = 1,
    ) -> None:
        if isinstance(policy_delay, bool) or not isinstance(policy_delay, int) or policy_delay < 1:
            raise ValueError(f"policy_delay must be an int >= 1, got {policy_delay!r}")
        if loss_function not in LOSS_FUNCTIONS:
            raise ValueError(
                f"loss_function must be one of {LOSS_FUNCTIONS}, got {loss_function!r}"
            )
        if not 0.0 <= actor_average < 1.0:
            raise ValueError(f"actor_average must be in [0, 1), got {actor_average!r}")
        self.actor = actor
        self._average = (
            AveragedModel(actor, multi_avg_fn=get_ema_multi_avg_fn(actor_average)).requires_grad_(
                False
            )
            if actor_average
            else None
        )
        critic_only = [
            key for key in critic.in_keys if key not in actor.in_keys and key not in actor.out_keys
        ]
        if critic_only:
            actor = TensorDictSequential(
                actor, TensorDictModule(_pass_through, in_keys=critic_only, out_keys=critic_only)
            )
        self.loss = TD3Loss(
            actor,
            critic,
            action_spec=single_action_spec(action_spec),
            policy_noise=policy_noise,
            noise_clip=noise_clip,
            loss_function=loss_function,
            deactivate_vmap=deactivate_vmap,
        )
        self.loss.make_value_estimator(gamma=gamma)
        self.target_update = SoftUpdate(self.loss, tau=tau)
        # Fused Adam: one kernel over all tensors instead of a Python loop of small ops.
        self.critic_optimizer = torch.optim.Adam(
            self.loss.qvalue_network_params.values(True, True), lr=critic_lr, fused=True
        )
        self.actor_optimizer = torch.optim.Adam(
            self.loss.actor_network_params.values(True, True), lr=actor_lr, fused=True
        )
        self._actor_lr_schedule = None
        if actor_lr_end is not None:
            if not 0.0 < actor_lr_end <= actor_lr or actor_lr_steps < 1:
                raise ValueError(
                    f"actor_lr_end must be in (0, actor_lr={actor_lr!r}] and actor_lr_steps "
                    f">= 1, got {actor_lr_end!r}, {actor_lr_steps!r}"
                )
            self._actor_lr_schedule = torch.optim.lr_scheduler.LinearLR(
                self.actor_optimizer,
                start_factor=1.0,
                end_factor=actor_lr_end / actor_lr,
                total_iters=actor_lr_steps,
            )
        # Detached views of the first critic's parameters: they share storage with the
        # trained ones, so they follow every optimiser step without being rebuilt per call.
        self._first_critic_params = self.loss.qvalue_network_params[0].detach()
        self.policy_delay = policy_delay
        self.num_updates = 0
        if (
            not greedy_weight >= 0
            or not visited_greedy_weight >= 0
            or greedy_candidates < 1
            or greedy_states < 1
        ):
            raise ValueError(
                f"greedy_weight, visited_greedy_weight must be >= 0 and greedy_candidates, "
                f"greedy_states >= 1, got {greedy_weight!r}, {visited_greedy_weight!r}, "
                f"{greedy_candidates!r}, {greedy_states!r}"
            )
        self.greedy_weight = float(greedy_weight)
        self.greedy_candidates = int(greedy_candidates)
        self.greedy_states = int(greedy_states)
        self.visited_greedy_weight = float(visited_greedy_weight)

    def __call__(
        self, batch: TensorDictBase, visited: Callable[[], TensorDictBase] | None = None
    ) -> TensorDict:
        """One critic step, plus an actor step and target update every ``policy_delay`` calls.

        Args:
            batch: transitions with the actor's and critic's inputs, ``"action"``, and
                ``("next", ...)`` entries: the actor's inputs, ``"reward"``, ``"done"``,
                ``"terminated"`` (TD3 bootstraps through truncations).
            visited: returns states with the actor's and critic's inputs for the greedy
                term of ``visited_greedy_weight``; called on actor steps only (None: none).

        Returns:
            Detached scalars: ``"loss_qvalue"``, ``"q_value"`` (mean predicted Q), and
            ``"loss_actor"`` on actor steps.
        """
        loss_qvalue, q_value = self.critic_step(batch)
        metrics = {"loss_qvalue": loss_qvalue, "q_value": q_value}
        self.num_updates += 1
        if self.num_updates % self.policy_delay == 0:
            loss_actor = self.actor_step(batch, None if visited is None else visited())
            if self._actor_lr_schedule is not None:
                self._actor_lr_schedule.step()
            self.target_update.step()
            if self._average is not None:
                self._average.update_parameters(self.actor)
            metrics["loss_actor"] = loss_actor
        return TensorDict(metrics)

    @property
    def averaged_actor(self) -> TensorDictModule:
        """The moving average of the actor's weights (the actor itself when
        ``actor_average`` is 0), an actor of the same modules and keys."""
        return self.actor if self._average is None else self._average.module

    def critic_step(self, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """One Adam step of the twin critics on ``TD3Loss.value_loss`` (no actor step).

        Returns:
            The detached critic loss and mean predicted Q value.
        """
        loss_qvalue, info = self.loss.value_loss(batch)
        loss_qvalue.backward()
        self.critic_optimizer.step()
        self.critic_optimizer.zero_grad(set_to_none=True)
        return loss_qvalue.detach(), info["pred_value"].mean()

    def actor_step(
        self, batch: TensorDictBase, visited: TensorDictBase | None = None
    ) -> torch.Tensor:
        """One Adam step of the actor on :meth:`actor_loss` alone: no critic step, no target
        update, no rate schedule or weight average (on critics that no longer change).

        Returns:
            The detached actor loss.
        """
        loss = self.actor_loss(batch, visited)
        loss.backward()
        self.actor_optimizer.step()
        self.actor_optimizer.zero_grad(set_to_none=True)
        return loss.detach()

    def actor_loss(
        self, batch: TensorDictBase, visited: TensorDictBase | None = None
    ) -> torch.Tensor:
        """TD3's actor loss ``-mean Q1(s, pi(s))``, through the first critic only (with the
        greedy terms on ``batch`` and on ``visited``, when their weights are set).

        The value of ``TD3Loss.actor_loss``, which also evaluates the second critic (and, with
        ``deactivate_vmap``, backpropagates zeros through it) although only the first counts.
        The actor runs on its own parameters, which are TD3Loss's ``actor_network_params``
        themselves, so they need no swapping in.
        """
        loss = self.loss
        in_keys = loss.actor_network.in_keys
        actor_output = loss.actor_network(batch.select(*in_keys, strict=False))
        with self._first_critic_params.to_module(loss.qvalue_network):
            q_value = loss.qvalue_network(actor_output).get(loss.tensor_keys.state_action_value)
            total = -q_value.mean()
            if self.greedy_weight:
                total = total + self.greedy_weight * self._greedy_gap(actor_output)
            if visited is not None and self.visited_greedy_weight:
                visited_output = loss.actor_network(visited.select(*in_keys, strict=False))
                total = total + self.visited_greedy_weight * self._greedy_gap(visited_output)
            return total

    def _greedy_gap(self, actor_output: TensorDictBase) -> torch.Tensor:
        """Mean squared distance from the actor's actions to the critic's best candidates
        (called with the first critic's parameters in place)."""
        loss = self.loss
        states = actor_output[: self.greedy_states]
        action = states.get(loss.tensor_keys.action)
        n, k = len(action), self.greedy_candidates
        with torch.no_grad():
            low, high = loss.min_action, loss.max_action
            uniform = low + (high - low) * torch.rand(n, k, action.shape[-1], device=action.device)
            candidates = torch.cat((action.detach()[:, None], uniform), 1)
            inputs = [key for key in loss.qvalue_network.in_keys if key != loss.tensor_keys.action]
            scored = states.select(*inputs).unsqueeze(1).expand(n, k + 1).reshape(-1)
            scored.set(loss.tensor_keys.action, candidates.reshape(n * (k + 1), -1))
            values = loss.qvalue_network(scored).get(loss.tensor_keys.state_action_value)
            best = candidates[torch.arange(n), values.view(n, k + 1).argmax(1)]
        return (action - best).pow(2).sum(-1).mean()

    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimiser moments and the update count, for resuming a run."""
        state = {
            "loss": self.loss.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "num_updates": self.num_updates,
        }
        if self._average is not None:
            state["averaged_actor"] = self._average.state_dict()
        if self._actor_lr_schedule is not None:
            state["actor_lr_schedule"] = self._actor_lr_schedule.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores what :meth:`state_dict` saved."""
        self.loss.load_state_dict(state["loss"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        self.num_updates = int(state["num_updates"])
        if self._average is not None:
            self._average.load_state_dict(state["averaged_actor"])
        if self._actor_lr_schedule is not None:
            self._actor_lr_schedule.load_state_dict(state["actor_lr_schedule"])
