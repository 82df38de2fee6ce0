"""Stage 3, learn: one goal-conditioned TD3 policy on goals from the goal model's prior.

The recipe, top to bottom (every hyper-parameter is in ``agrl/conf/learn/td3.yaml``, described in
``docs/configuration.md``);
:func:`run_learn` (``loop.py``) is this sequence of the factories of ``factories.py``:

1. :func:`make_train_env`: the env of ``cfg.env`` with :class:`~agrl.modules.GoalTransform`
   (a goal code per episode from the sampler of ``learn.goals``; the reward of ``reward``),
   ``learn.num_envs`` robots at once;
2. :func:`make_agent`: a goal-conditioned actor and twin critics, Gaussian exploration noise
   on the actor, TorchRL's ``TD3Loss`` with its optimisers;
3. :func:`make_buffer` and :func:`make_collector`: TorchRL's ``Collector`` gathers one
   episode per robot per batch (uniform random actions for the first ``warmup_frames``) into
   a ``TensorDictReplayBuffer`` (TorchRL's HER buffer with ``learn.her``), the first
   robots acting without noise from the start pose with ``learn.noiseless``
   (:class:`~agrl.modules.NoiselessRobots`);
4. after each batch, ``updates_per_step`` x frames TD3 updates on sampled transitions
   (n-step ones with ``learn.n_step``), their rewards kept current by
   :class:`~agrl.modules.SampledRewards` and, with ``learn.geodesic``, rewritten from the
   distance through explored space (with ``learn.critic_geodesic`` that distance and its
   direction are also inputs of the critic: :func:`make_geodesic`); with
   ``learn.greedy.noiseless`` the actor's greedy term also acts on the latest
   transitions of the robots without noise (:func:`make_visited_states`);
5. :class:`LearnEvaluation` (``outputs.py``): every ``eval_every`` env steps the
   deterministic policy is evaluated on held-out targets (:class:`~agrl.evaluate.Evaluator`;
   with ``env.waypoints`` also following waypoints planned through the exploration
   archive); with ``learn.selection``, :class:`ActorSelection` (``selection.py``) keeps the
   actor that did best on validation targets of their own, and that actor is the one
   evaluated, reported and saved at the end;
6. every ``checkpoint_every`` env steps the whole training state is checkpointed atomically
   (:class:`Checkpointer`, ``checkpoint.py``), so ``resume=true`` continues a killed run to
   the same numbers;
7. with ``learn.selection.final_actor_steps``, :func:`final_actor_steps` takes more actor
   steps on the final critics, validated for that selection too.

Writes ``metrics.csv``, ``eval.json``, ``learning_curve.png``, ``trajectories.png``
(and ``trajectories_waypoints.png``), ``checkpoints/`` and the final actor's parameters
(``actor.pt``, a ``state_dict`` of the actor of :func:`~agrl.modules.make_td3_actor_critic`;
the selected one with ``learn.selection``).
"""

from agrl.learn.checkpoint import CHECKPOINT_DIR, MANIFEST, Checkpointer, Progress
from agrl.learn.factories import (
    START_CHOICES,
    Agent,
    actor_steps,
    load_archive,
    make_actor_critic,
    make_agent,
    make_buffer,
    make_collector,
    make_geodesic,
    make_sampled_rewards,
    make_train_env,
    make_visited_states,
    start_states,
    td_discount,
)
from agrl.learn.loop import run_learn
from agrl.learn.outputs import (
    ACTOR_FILE,
    CURVE_FIGURE,
    EVAL_JSON,
    METRICS_CSV,
    TRAJECTORY_FIGURE,
    WAYPOINT_FIGURE,
    LearnEvaluation,
)
from agrl.learn.selection import ActorSelection, final_actor_steps

__all__ = [
    "ACTOR_FILE",
    "CHECKPOINT_DIR",
    "CURVE_FIGURE",
    "EVAL_JSON",
    "MANIFEST",
    "METRICS_CSV",
    "START_CHOICES",
    "TRAJECTORY_FIGURE",
    "WAYPOINT_FIGURE",
    "ActorSelection",
    "Agent",
    "Checkpointer",
    "LearnEvaluation",
    "Progress",
    "actor_steps",
    "final_actor_steps",
    "load_archive",
    "make_actor_critic",
    "make_agent",
    "make_buffer",
    "make_collector",
    "make_geodesic",
    "make_sampled_rewards",
    "make_train_env",
    "make_visited_states",
    "run_learn",
    "start_states",
    "td_discount",
]
