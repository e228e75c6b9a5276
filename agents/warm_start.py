"""A deviation from the paper: PPO started from a hand gait instead of from
scratch (`agents.train --warm_start`).

With the paper's settings PPO does not find the grabs' thumb-index cycle
(BUILD_NOTES "What PPO learns, measured"). A warm start hands it one:

1. `demonstrations`: an open-loop gait (`agents.gaits`, found by
   `agents.gait_search`) is played on the training task at full
   randomization; every stacked observation the policy would see is stored
   with the gait's normalised action.
2. `clone`: the actor's mean (the paper's 1024-512-128 MLP) is fitted to
   those actions by mean squared error (behaviour cloning), and its log-std
   is set to `log_std`.
3. `freeze_actor`: for the first `critic_steps` environment steps PPO's
   updates train only the critic, on the cloned actor's rollouts, so that
   the first policy updates see advantages of a trained critic.

PPO itself is unchanged (SB3's, `agents.ppo`); what it is started from is
the deviation, and with it the learning rate that keeps the cloned cycle
(`--ppo_learning_rate`).
"""

import numpy as np
import torch

from . import gaits
from . import vec_envs

# Behaviour cloning's optimiser: Adam at this learning rate on minibatches
# of this many samples (an offline regression; PPO's own Adam is separate).
CLONE_LEARNING_RATE = 1e-3
CLONE_BATCH_SIZE = 256
# The demonstrations' curriculum level: full randomization (every range
# and noise at its paper maximum), so that the clone has seen the states
# the curriculum will reach.
DEMONSTRATION_INITIAL_SUCCESSES = 1000
# The demonstration environment's seed is the run's seed plus this (the
# training envs take seed + i, the evaluation env seed + 10,000).
DEMONSTRATION_SEED_OFFSET = 20_000


def demonstrations(env, gait, episodes, seed):
  """`episodes` episodes of `gait` on the Gymnasium environment `env`: the
  stacked observations, the normalised actions and how many succeeded."""
  gaits.check_plays_on(env.unwrapped.dm_env.task)
  observations, actions, successes = [], [], 0
  control_timestep = env.unwrapped.dm_env.control_timestep()
  for episode in range(episodes):
    observation, _ = env.reset(seed=seed if episode == 0 else None)
    step, done, info = 0, False, {}
    while not done:
      action = gaits.normalized_gait_action(gait, step, control_timestep)
      observations.append(observation)
      actions.append(action)
      observation, _, terminated, truncated, info = env.step(
          action.astype(np.float32))
      done = terminated or truncated
      step += 1
    successes += bool(info.get('is_success'))
  return (np.asarray(observations, np.float32),
          np.asarray(actions, np.float32), successes)


def actor_mean(policy, observations):
  """The actor's Gaussian mean (before clipping) for a batch."""
  features = policy.extract_features(observations, policy.pi_features_extractor)
  return policy.action_net(policy.mlp_extractor.forward_actor(features))


def _actor_parameters(policy):
  """The actor's mean network: its hidden layers and its action layer."""
  return (list(policy.mlp_extractor.policy_net.parameters())
          + list(policy.action_net.parameters()))


def clone(policy, observations, actions, epochs, log_std, seed):
  """Fits the actor's mean to `actions` by mean squared error; sets its
  log-std. The minibatch order comes from `seed` (torch's global RNG, which
  PPO draws its actions from, is not touched). Returns the final epoch's
  mean squared error."""
  optimizer = torch.optim.Adam(_actor_parameters(policy),
                               lr=CLONE_LEARNING_RATE)
  random_state = np.random.default_rng(seed)
  inputs, targets = torch.as_tensor(observations), torch.as_tensor(actions)
  for _ in range(epochs):
    loss_sum = count = 0.0
    for batch in np.array_split(random_state.permutation(len(inputs)),
                                max(1, len(inputs) // CLONE_BATCH_SIZE)):
      loss = torch.mean(
          (actor_mean(policy, inputs[batch]) - targets[batch]) ** 2)
      optimizer.zero_grad()
      loss.backward()
      optimizer.step()
      loss_sum += loss.item() * len(batch)
      count += len(batch)
  with torch.no_grad():
    policy.log_std.fill_(log_std)
  return loss_sum / count


def freeze_actor(policy, frozen):
  """Stops (or restarts) the gradients of the actor's mean and log-std, so
  that PPO's update trains only the critic while `frozen`."""
  for parameter in _actor_parameters(policy) + [policy.log_std]:
    parameter.requires_grad_(not frozen)


def warm_start(model, config, gait, log=print):
  """Clones `gait` into `model`'s actor (steps 1 and 2 of the module doc),
  on demonstrations from a fresh environment of the training task of
  `config` (a `configs.TrainConfig`) at full randomization, seeded from its
  seed, with its warm-start settings."""
  env = vec_envs.make_env(
      config.task,
      dict(config.task_kwargs,
           initial_successes=DEMONSTRATION_INITIAL_SUCCESSES),
      config.max_episode_steps)
  seed = config.seed + DEMONSTRATION_SEED_OFFSET
  try:
    observations, actions, successes = demonstrations(
        env, gait, config.warm_start_episodes, seed)
  finally:
    env.close()
  error = clone(model.policy, observations, actions, config.warm_start_epochs,
                config.warm_start_log_std, seed)
  log(f'Warm start: {config.warm_start_episodes} gait episodes ({successes} '
      f'successes, {len(actions)} steps) cloned in '
      f'{config.warm_start_epochs} epochs, mean squared error {error:.2e}; '
      f'log-std {config.warm_start_log_std}; critic alone for '
      f'{config.warm_start_critic_steps} steps.')
  return dict(steps=len(actions), successes=successes,
              mean_squared_error=error)
