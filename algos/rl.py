"""The RL algorithms both stages use, built from one set of options (SB3 / sb3-contrib).

TRPO and PPO are on-policy (``batch_steps`` per update); SAC is off-policy: by default one
gradient step of batch 256 per step of the vectorised environment (``n_envs`` environment steps)
after ``min(learning_starts, steps // 10)`` random steps; ``gradient_steps`` -1 makes it one per
environment step.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from sb3_contrib import TRPO
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import Logger

from algos.config import PpoOptions, RLConfig, SacOptions

ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}


def quiet(model: BaseAlgorithm) -> BaseAlgorithm:
    """Give ``model`` a logger that writes nowhere, and return it.

    Without one, every ``learn()`` of an SB3 model with verbose 0 creates an empty ``SB3-<date>``
    folder in the temporary directory (``configure(None, [""])``): thousands of them per sweep.
    """
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def deterministic_act(policy: Any) -> Callable[[np.ndarray], np.ndarray]:
    """``policy.predict(obs, deterministic=True)[0]``, bit for bit, for the action(s) of one
    observation (obs_dim,) or a batch (n, obs_dim), without ``predict``'s per-call overhead (its
    conversions, mode switch and distribution object: nearly half of an evaluation step's time
    on Swimmer, benchmarks/eval_throughput.py). Where that is exact, the actor's own layers run
    directly and their output is mapped to an action as ``predict`` maps it:
    - an SB3 actor-critic policy (PPO's, TRPO's, the experts') with a diagonal Gaussian and no
      squashing: the features, the actor's MLP, the mean action, clipped to the action bounds;
    - SAC's policy without gSDE: the features, the actor's MLP, tanh of the mean (the squashed
      Gaussian's mode), rescaled from [-1, 1] to the action bounds.
    Both need Box observation and action spaces. Any other policy keeps ``predict``."""
    from gymnasium import spaces
    from stable_baselines3.common.distributions import DiagGaussianDistribution, SquashedDiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy

    boxes = isinstance(policy.action_space, spaces.Box) and isinstance(policy.observation_space, spaces.Box)
    actor_critic = (
        boxes
        and isinstance(policy, ActorCriticPolicy)
        and isinstance(policy.action_dist, DiagGaussianDistribution)
        and not policy.squash_output
    )
    sac = (
        boxes
        and isinstance(policy, SACPolicy)
        and not policy.actor.use_sde
        and isinstance(policy.actor.action_dist, SquashedDiagGaussianDistribution)
        and policy.squash_output
    )
    if not (actor_critic or sac):
        return lambda obs: policy.predict(obs, deterministic=True)[0]
    policy.set_training_mode(False)
    obs_shape, act_shape = policy.observation_space.shape, policy.action_space.shape
    low, high = policy.action_space.low, policy.action_space.high

    def mean_action(x: torch.Tensor) -> torch.Tensor:
        if sac:
            actor = policy.actor
            return torch.tanh(actor.mu(actor.latent_pi(actor.extract_features(x, actor.features_extractor))))
        features = policy.extract_features(x, policy.pi_features_extractor)
        return policy.action_net(policy.mlp_extractor.forward_actor(features))

    def act(obs: np.ndarray) -> np.ndarray:
        single = np.ndim(obs) == len(obs_shape)
        with torch.no_grad():
            mean = mean_action(torch.as_tensor(np.asarray(obs)).reshape((-1, *obs_shape)))
        actions = mean.cpu().numpy().reshape((-1, *act_shape))
        actions = policy.unscale_action(actions) if sac else np.clip(actions, low, high)
        return actions[0] if single else actions

    return act


def make_algorithm(
    name: str,
    env: Any,
    config: RLConfig,
    seed: int,
    ppo: PpoOptions | None = None,
    sac: SacOptions | None = None,
    activation: str = "tanh",
    replay_buffer_class: type | None = None,
) -> BaseAlgorithm:
    """TRPO (max-KL 0.01, damping 0.1: the paper's), PPO or SAC; MLP policy and value networks of
    ``config.hidden`` with ``activation``. ``replay_buffer_class``: SAC's buffer (SB3's by default)."""
    return quiet(
        _make_algorithm(
            name, env, config, seed, ppo or PpoOptions(), sac or SacOptions(), activation, replay_buffer_class
        )
    )


def _make_algorithm(
    name: str,
    env: Any,
    config: RLConfig,
    seed: int,
    ppo: PpoOptions,
    sac: SacOptions,
    activation: str,
    replay_buffer_class: type | None,
) -> BaseAlgorithm:
    n_envs = env.num_envs
    act = ACTIVATIONS[activation]
    if name == "sac":
        return SAC(
            "MlpPolicy",
            env,
            learning_rate=config.learning_rate,
            buffer_size=max(1000, min(config.steps, sac.buffer_size)),
            learning_starts=min(sac.learning_starts, config.steps // 10),
            batch_size=sac.batch_size,
            tau=sac.tau,
            train_freq=sac.train_freq,
            gradient_steps=sac.gradient_steps,
            gamma=config.rl_gamma,
            replay_buffer_class=replay_buffer_class,
            policy_kwargs={"net_arch": list(config.hidden), "activation_fn": act},
            seed=seed,
            device="cpu",
            verbose=0,
        )
    n_steps = max(2, min(config.batch_steps, config.steps) // n_envs)
    policy_kwargs = {
        "net_arch": list(config.hidden),
        "activation_fn": act,
        "log_std_init": config.log_std_init,
    }
    common = dict(
        policy="MlpPolicy",
        env=env,
        n_steps=n_steps,
        gamma=config.rl_gamma,
        gae_lambda=config.gae_lambda,
        learning_rate=config.learning_rate,
        policy_kwargs=policy_kwargs,
        seed=seed,
        device="cpu",
        verbose=0,
    )
    batch = n_steps * n_envs
    if name == "trpo":
        return TRPO(**common, target_kl=0.01, cg_damping=0.1, batch_size=min(batch, 512))
    if name == "ppo":
        return PPO(
            **common,
            batch_size=min(batch, ppo.minibatch),
            n_epochs=ppo.epochs,
            clip_range=ppo.clip_range,
            ent_coef=ppo.ent_coef,
        )
    raise ValueError(f"unknown RL algorithm {name!r} (known: trpo, ppo, sac)")
