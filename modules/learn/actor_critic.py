"""Goal-conditioned TD3 networks: deterministic actor, Q critic and exploration policy."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import Bounded, Composite, TensorSpec
from torchrl.modules import MLP, AdditiveGaussianModule, TanhModule, ValueOperator

from agrl.modules.learn.metric_residual_critic import MetricResidualCritic

CRITICS = ("mlp", "mrn")  # make_td3_actor_critic(critic=...)


def make_td3_actor_critic(
    observation_dim: int,
    goal_dim: int,
    action_spec: TensorSpec,
    actor_hidden: Sequence[int] = (64, 64),
    critic_hidden: Sequence[int] = (256, 256),
    *,
    critic: str = "mlp",
    critic_embedding: int = 16,
    critic_layer_norm: bool = False,
    critic_features_dim: int = 0,
    critic_features_key: NestedKey = "geodesic_features",
    activation: type[nn.Module] = nn.ReLU,
    observation_key: NestedKey = "observation",
    goal_key: NestedKey = "goal",
    action_key: NestedKey = "action",
    device: torch.device | str | None = None,
) -> tuple[TensorDictModule, ValueOperator]:
    """Builds the goal-conditioned actor and Q critic for :class:`~torchrl.objectives.TD3Loss`.

    - actor: ``[observation, goal] -> action``, an MLP squashed by tanh into the action
      bounds;
    - critic: ``[observation, goal, (features,) action] -> "state_action_value"``
      ``[..., 1]``, an MLP
      (``critic="mlp"``, with ``critic_layer_norm`` a LayerNorm after each hidden layer,
      which keeps the values in range at high update-to-data ratios) or the Metric Residual
      Network (``"mrn"``, :class:`~agrl.modules.MetricResidualCritic`); TD3Loss makes the
      twin copies itself.

    The MLPs concatenate their inputs themselves. For the usual ``[-1, 1]`` action box the
    tanh is the MLP's last layer, so the actor is a single module (the cheapest for
    TD3Loss's per-call parameter swapping); other boxes go through TorchRL's
    :class:`~torchrl.modules.TanhModule`.

    Args:
        observation_dim: size of ``"observation"``.
        goal_dim: size of ``"goal"``: the goal model's ``code_dim`` (the latent size, the
            number of VQ codes, or the raw goal size).
        action_spec: a :class:`~torchrl.data.Bounded` action spec (or a Composite holding
            one under ``action_key``); its last dimension is the action size. A batched env
            spec (``env.action_spec``, ``[num_envs, action_dim]``) is fine: the bounds of
            its first sub-env are used.
        actor_hidden: hidden widths of the actor.
        critic_hidden: hidden widths of the critic (of each encoder of the MRN).
        critic: ``"mlp"`` or ``"mrn"``.
        critic_embedding: the MRN's embedding size.
        critic_layer_norm: LayerNorm after each hidden layer of the MLP critic.
        critic_features_dim: the size of ``critic_features_key``, inputs of the MLP critic
            alone (0: none), e.g. :class:`~agrl.modules.GeodesicFeatures` known only in
            training.
        critic_features_key: their key.
        activation: hidden-layer activation class of both networks.
        observation_key: key of the observation.
        goal_key: key of the goal code.
        action_key: key of the action.
        device: device of the parameters.

    Returns:
        ``(actor, critic)``.

    Raises:
        ValueError: an action spec that is not bounded, an unknown ``critic``, or
            ``critic_layer_norm`` or ``critic_features_dim`` with the MRN.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> actor, critic = make_td3_actor_critic(4, 2, Bounded(-1.0, 1.0, shape=(2,)))
        >>> td = TensorDict(observation=torch.randn(8, 4), goal=torch.randn(8, 2), batch_size=[8])
        >>> critic(actor(td))["state_action_value"].shape
        torch.Size([8, 1])
    """
    action_spec = single_action_spec(action_spec, action_key)
    action_dim = action_spec.shape[-1]
    actor_mlp = MLP(
        in_features=observation_dim + goal_dim,
        out_features=action_dim,
        num_cells=list(actor_hidden),
        activation_class=activation,
        device=device,
    )
    if _is_unit_box(action_spec):
        actor_mlp.append(nn.Tanh())
        actor = TensorDictModule(actor_mlp, [observation_key, goal_key], [action_key])
    else:
        pre_tanh_key = "action_pre_tanh"
        actor = TensorDictSequential(
            TensorDictModule(actor_mlp, [observation_key, goal_key], [pre_tanh_key]),
            TanhModule([pre_tanh_key], [action_key], spec=_on(action_spec, device)),
        )
    if critic not in CRITICS:
        raise ValueError(f"critic={critic!r}: expected one of {CRITICS}")
    if critic == "mrn":
        if critic_layer_norm or critic_features_dim:
            raise ValueError(
                "critic_layer_norm and critic_features_dim apply to the MLP critic, "
                "not to critic='mrn'"
            )
        network = MetricResidualCritic(
            observation_dim,
            goal_dim,
            action_dim,
            tuple(critic_hidden),
            critic_embedding,
            activation=activation,
            device=device,
        )
    else:
        norms = [{"normalized_shape": width} for width in critic_hidden]
        network = MLP(
            in_features=observation_dim + goal_dim + critic_features_dim + action_dim,
            out_features=1,
            num_cells=list(critic_hidden),
            activation_class=activation,
            norm_class=nn.LayerNorm if critic_layer_norm else None,
            norm_kwargs=norms if critic_layer_norm else None,
            device=device,
        )
    features = [critic_features_key] if critic_features_dim else []
    critic_module = ValueOperator(
        network, in_keys=[observation_key, goal_key, *features, action_key]
    )
    return actor, critic_module


def make_exploration_policy(
    actor: TensorDictModule,
    action_spec: TensorSpec,
    sigma: float = 0.2,
    *,
    sigma_end: float | None = None,
    annealing_num_steps: int = 1,
    action_key: NestedKey = "action",
) -> TensorDictSequential:
    """The actor followed by additive Gaussian noise, projected back into the action box.

    The noise std goes linearly from ``sigma`` to ``sigma_end`` over ``annealing_num_steps``
    calls of ``policy[-1].step(n)`` (TorchRL anneals only when ``step`` is called, e.g.
    with the number of frames of each collected batch). The noise is drawn only under
    exploration type ``RANDOM`` (TorchRL's default); ``set_exploration_type(DETERMINISTIC)``
    evaluates the bare actor.

    Args:
        actor: the actor from :func:`make_td3_actor_critic` (shared, not copied).
        action_spec: the action spec (bounds of the projection); batched env specs are
            reduced to one sub-env's as in :func:`make_td3_actor_critic`.
        sigma: initial noise std (action units).
        sigma_end: final noise std; ``None`` keeps ``sigma`` (no annealing).
        annealing_num_steps: ``step`` units to go from ``sigma`` to ``sigma_end``.
        action_key: key of the action.

    Returns:
        ``TensorDictSequential(actor, AdditiveGaussianModule)``.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> actor, _ = make_td3_actor_critic(4, 2, spec)
        >>> policy = make_exploration_policy(
        ...     actor, spec, 0.3, sigma_end=0.1, annealing_num_steps=100
        ... )
        >>> td = TensorDict(observation=torch.randn(8, 4), goal=torch.randn(8, 2), batch_size=[8])
        >>> policy(td)["action"].abs().max() <= 1
        tensor(True)
        >>> policy[-1].step(50); round(float(policy[-1].sigma), 3)
        0.2
    """
    action_spec = single_action_spec(action_spec, action_key)
    noise = AdditiveGaussianModule(
        spec=action_spec,
        sigma_init=float(sigma),
        sigma_end=float(sigma if sigma_end is None else sigma_end),
        annealing_num_steps=annealing_num_steps,
        action_key=action_key,
        device=action_spec.device,
    )
    return TensorDictSequential(actor, noise)


def single_action_spec(action_spec: TensorSpec, action_key: NestedKey = "action") -> Bounded:
    """The bounded spec of one action; a batched env spec loses its leading (env) dims.

    Raises:
        ValueError: the spec is not :class:`~torchrl.data.Bounded`.
    """
    if isinstance(action_spec, Composite):
        action_spec = action_spec[action_key]
    if not isinstance(action_spec, Bounded):
        raise ValueError(
            "action_spec must be Bounded (a tanh actor needs bounds), "
            f"got {type(action_spec).__name__}"
        )
    return action_spec[(0,) * (action_spec.ndim - 1)]


def _on(spec: TensorSpec, device: torch.device | str | None) -> TensorSpec:
    return spec if device is None else spec.to(device)


def _is_unit_box(spec: Bounded) -> bool:
    return bool((spec.space.low == -1).all() and (spec.space.high == 1).all())
