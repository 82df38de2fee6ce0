"""Goal-space models: the :class:`GoalModel` interface, the VAE, the VQ-VAE and the identity
model (raw targets); their losses, training, saving, registry and metrics; the goal
standardiser and the samplers of training goals."""

from agrl.modules.goals.base import GoalModel
from agrl.modules.goals.identity import IdentityGoalModel
from agrl.modules.goals.io import load_goal_model, save_goal_model
from agrl.modules.goals.loss import GoalModelLoss
from agrl.modules.goals.metrics import (
    GoalModelMetrics,
    GoalSpaceGeometry,
    goal_model_metrics,
    kl_to_prior,
    reconstruction_distances,
    reconstruction_error,
)
from agrl.modules.goals.registry import GOAL_MODEL_KINDS, build_goal_model
from agrl.modules.goals.samplers import (
    GOAL_SAMPLERS,
    GoalSampler,
    MixturePrior,
    PosteriorGoals,
    PriorGoals,
    make_goal_sampler,
)
from agrl.modules.goals.standardizer import Standardizer
from agrl.modules.goals.training import EpochMetrics, fit_goal_model
from agrl.modules.goals.vae import GaussianVAE, VAELoss
from agrl.modules.goals.vqvae import VQVAE, VQVAELoss

__all__ = [
    "EpochMetrics",
    "GOAL_MODEL_KINDS",
    "GOAL_SAMPLERS",
    "GaussianVAE",
    "GoalModel",
    "GoalModelLoss",
    "GoalModelMetrics",
    "GoalSampler",
    "GoalSpaceGeometry",
    "IdentityGoalModel",
    "MixturePrior",
    "PosteriorGoals",
    "PriorGoals",
    "Standardizer",
    "VAELoss",
    "VQVAE",
    "VQVAELoss",
    "build_goal_model",
    "fit_goal_model",
    "goal_model_metrics",
    "kl_to_prior",
    "load_goal_model",
    "make_goal_sampler",
    "reconstruction_distances",
    "reconstruction_error",
    "save_goal_model",
]
