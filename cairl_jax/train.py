"""The training loop as pure functions: one `train_step` does

    rollout (lax.scan over vmapped envs) -> estimator.update (e.g. D_phi, then D_theta,psi)
    -> reward relabel -> GAE -> PPO epochs over minibatches,

all inside one jit; `run` scans it over iterations, and the whole `train(key, hparams)` can be
`jax.vmap`ped over seeds and over float hyperparameters. The step chains three pure stages,
`Trainer.stages` (act -> update_reward -> update_policy), which benchmarks also time one by one.
"""
from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp

from cairl_jax import distributions as dist
from cairl_jax import losses, normalization, ppo, replay, rollout
from cairl_jax.config import Config, HParams
from cairl_jax.estimators.base import RewardEstimator, sample_rows
from cairl_jax.methods import Method
from cairl_jax.networks import MLP, Policy, tanh_gaussian_policy, tanh_gmm_policy
from cairl_jax.types import Transition, zero_transitions


class TrainState(NamedTuple):
    params: dict  # {"policy": ..., "value": ...}
    opt_state: Any
    estimator_state: Any
    obs_stats: normalization.RunningStats
    envs: rollout.EnvCarry
    key: jax.Array
    iteration: jax.Array
    replay: Transition  # [disc_rollouts - 1, T*B] raw rows of the previous rollouts, newest first
    task_param: jax.Array  # [] the lane's task parameter: HParams.task_param, else the env's built one (0: none)
    return_stats: normalization.ReturnStats  # the reward scale's state (Config.reward_norm "return"; else unused)


class Trainer(NamedTuple):
    """init(key, hparams, expert) -> TrainState (after config.bc_warm_start iterations of BC, if any)
    step(state, hparams, expert) -> (state, metrics)
    run(state, hparams, expert, num_iterations) -> (state, metrics with a leading [num_iterations])
    evaluate(state, key, num_episodes, actions="sample") -> dict of [E] arrays (`rollout.evaluate`:
        the policy's actions sampled, or its deterministic mean action with actions="mean")
    """

    init: Callable
    step: Callable
    run: Callable
    evaluate: Callable
    policy: Policy
    stages: "TrainStages"


class Acted(NamedTuple):
    """The acting stage's output: T = unroll_length steps of B envs."""

    envs: rollout.EnvCarry  # env states and episode statistics after the unroll, [B]
    traj: Transition  # [T, B], raw observations
    ends: rollout.EpisodeEnds  # [T, B]
    obs_stats: normalization.RunningStats  # updated with traj.obs
    policy_rows: Transition  # [T*B] rows of traj, normalised by obs_stats, log_prob = log pi_old(a|s)
    expert_rows: Transition  # the iteration's expert rows, normalised the same way, with log pi_old(a|s)
    disc_rows: Transition  # [disc_rollouts*T*B] policy rows for the discriminators: policy_rows, then the replay's
    replay: Transition  # the replay after this rollout: [disc_rollouts - 1, T*B] raw rows, newest first


class TrainStages(NamedTuple):
    """The pure stages that `step` chains (each separately jit-able, e.g. to time them apart):

    act(state, expert, k_roll, k_exp) -> Acted
    update_reward(state, hparams, acted, k_est) -> (estimator_state, learned reward [T*B], metrics)
    update_policy(state, hparams, acted, learned, k_upd) -> (params, opt_state, return_stats, metrics)
    """

    act: Callable
    update_reward: Callable
    update_policy: Callable


def make_policy(config: Config, action_size: int) -> Policy:
    if config.policy == "gmm":
        return tanh_gmm_policy(action_size, config.num_modes, config.hidden, config.policy_std)
    return tanh_gaussian_policy(action_size, config.hidden, config.policy_std)


def policy_optimizer(config: Config, lr):
    """The policy and value networks' optimiser (`ppo.optimizer`): Adam at `lr` with config.ppo_adam's betas,
    gradients clipped to config.max_grad_norm."""
    return ppo.optimizer(lr, config.max_grad_norm, config.ppo_adam_betas)


def _flatten(tree):
    return jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[2:]), tree)


def check_method(config: Config, env, method: Method, hp: HParams = HParams(), rows: int = 8,
                 run: bool = True) -> None:
    """Checks `method` against what the train step needs: by shapes alone (`jax.eval_shape`), its
    estimator factory returns a `RewardEstimator`, whose reward (and potential, where it has one) on
    a batch of `rows` transitions of `env` is float [rows] and whose update's metrics (its losses among them) are scalars; with `run`,
    one update on a batch of random transitions (a small program compiled and run: seconds) gives
    finite metrics. Raises ValueError naming the method (`config.algo`) and what was found."""
    if method.estimator is None:
        return
    name = config.algo
    est = method.estimator(config, hp)
    if not isinstance(est, RewardEstimator):
        raise ValueError(f"method {name!r}: its estimator factory returned a {type(est).__name__}, not a "
                         "cairl_jax.estimators.RewardEstimator")
    o, a = env.observation_size, env.action_size
    batch = zero_transitions(rows, o, a)
    key = jax.random.PRNGKey(0)
    try:
        state = jax.eval_shape(est.init, key, batch)
        outputs = {"reward": jax.eval_shape(est.reward, state, batch)}
        if est.potential is not None:
            outputs["potential"] = jax.eval_shape(est.potential, state, batch)
        _, metrics = jax.eval_shape(est.update, state, batch, batch, key)
    except Exception as e:  # a user's method: say where, with its own message
        raise ValueError(f"method {name!r}: its estimator fails on a batch of {rows} transitions "
                         f"({type(e).__name__}: {e})") from None
    for what, out in outputs.items():
        if not (hasattr(out, "shape") and out.shape == (rows,) and jnp.issubdtype(out.dtype, jnp.floating)):
            found = f"{out.dtype}{list(out.shape)}" if hasattr(out, "shape") else type(out).__name__
            raise ValueError(f"method {name!r}: its {what} for a batch of {rows} transitions is {found}; it must "
                             f"be float [{rows}], one value per transition")
    bad = {k: list(v.shape) for k, v in dict(metrics).items() if getattr(v, "shape", ()) != ()}
    if bad:
        raise ValueError(f"method {name!r}: its update's metrics must be scalars; found shapes {bad}")
    if not run:
        return
    k_obs, k_act, k_next, k_init, k_upd = jax.random.split(key, 5)
    data = batch._replace(obs=jax.random.normal(k_obs, (rows, o)), next_obs=jax.random.normal(k_next, (rows, o)),
                          action=jnp.tanh(jax.random.normal(k_act, (rows, a))), log_prob=-jnp.ones(rows))
    _, metrics = jax.jit(est.update)(jax.jit(est.init)(k_init, data), data, data, k_upd)
    nonfinite = {k: float(v) for k, v in jax.device_get(dict(metrics)).items() if not jnp.isfinite(v)}
    if nonfinite:
        raise ValueError(f"method {name!r}: one update on a batch of {rows} random transitions gives non-finite "
                         f"metrics {nonfinite}")


def make_trainer(config: Config, env, method: Method) -> Trainer:
    """Builds the pure training functions of `method` (a `cairl_jax.methods.Method`, e.g.
    `methods.METHODS["cairl"]` or `methods.resolve(config.algo)`) for `config` on `env`.

    A method with an estimator trains it and PPO on its reward, regularised per step by
    `method.regulariser`; one without (behavioural cloning) fits the policy to the demos instead.
    """
    config.validate()
    learns_reward = method.estimator is not None
    policy = make_policy(config, env.action_size)
    value_net = MLP(tuple(config.hidden), 1)
    n_rows = config.batch_size
    # Expert rows drawn per iteration. The discriminators draw disc_steps minibatches from them, so
    # more would only be normalised, scored by the policy and annotated for nothing (at 32768 envs
    # x 16 steps that was 524k rows of which 7.7k were used). BC trains on a full batch of them.
    n_expert_rows = min(n_rows, config.disc_steps * config.disc_minibatch) if learns_reward else n_rows

    def estimator(hp):
        return method.estimator(config, hp)

    warm_start = make_bc_warm_start(config, env, policy)

    def init(key, hp: HParams, expert: Transition) -> TrainState:
        k_pi, k_v, k_env, k_est, k_next = jax.random.split(key, 5)
        params = {"policy": policy.init(k_pi, env.observation_size),
                  "value": value_net.init(k_v, jnp.zeros((1, env.observation_size)))}
        opt_state = policy_optimizer(config, hp.policy_lr).init(params)
        sample = expert._replace(extras={})
        est_state = estimator(hp).init(k_est, jax.tree_util.tree_map(lambda x: x[:2], sample)) if learns_reward else None
        built = jnp.float32(0.0 if env.task_param_value is None else env.task_param_value)
        task_param = built if hp.task_param is None else jnp.where(jnp.isnan(hp.task_param), built, hp.task_param)
        state = TrainState(params, opt_state, est_state, normalization.init(env.observation_size),
                           rollout.init_envs(env, k_env, config.num_envs, _env_param(config, task_param)), k_next,
                           jnp.zeros((), jnp.int32), replay.init(sample, config.disc_rollouts, n_rows), task_param,
                           normalization.init_returns(config.num_envs))
        return warm_start(state, hp, expert) if config.bc_warm_start else state

    act = make_act(config, env, policy, n_expert_rows)
    if learns_reward:
        update_reward = make_reward_update(estimator)
        update_policy = make_ppo_update(config, policy, value_net, method.regulariser,
                                        dist.log_uniform_density(env.action_size))
    else:
        update_reward, update_policy = no_reward_update, make_bc_update(config, policy)
    stages = TrainStages(act, update_reward, update_policy)
    step = make_step(stages, learning_rates(config))

    def run(state, hp, expert, num_iterations: int):
        return jax.lax.scan(lambda s, _: step(s, hp, expert), state, None, length=num_iterations)

    def evaluate(state: TrainState, key, num_episodes: int, actions: str = "sample"):
        return rollout.evaluate(env, policy, state.params["policy"], state.obs_stats, key, num_episodes,
                                env.episode_length, actions, task_param=_env_param(config, state.task_param))

    return Trainer(init, step, run, evaluate, policy, stages)


def _env_param(config: Config, task_param):
    """The task parameter the rollouts pass to the env: the state's with config.vary_task_param,
    else None (the env as built: a program without per-env model arrays)."""
    return task_param if config.vary_task_param else None


def as_terminal(config: Config, rows: Transition) -> Transition:
    """With config.timeouts_as_terminals, a time-limit cut is a true terminal (PPO2's reading)."""
    if not config.timeouts_as_terminals:
        return rows
    return rows._replace(terminated=jnp.maximum(rows.terminated, rows.truncated), truncated=jnp.zeros_like(rows.truncated))


def _normalise(stats, batch: Transition) -> Transition:
    return batch._replace(obs=normalization.normalize(stats, batch.obs),
                          next_obs=normalization.normalize(stats, batch.next_obs))


def make_act(config: Config, env, policy: Policy, n_expert_rows: int) -> Callable:
    """Algorithm 1's acting stage: act(state, expert, k_roll, k_exp) -> Acted. Unrolls the policy
    [T = unroll_length, B = num_envs] steps, draws `n_expert_rows` expert rows, updates the observation
    normaliser (with the rollout, or with it and those rows: config.obs_norm) and, with
    disc_rollouts > 1, draws the replay's past policy rows."""

    def act(state: TrainState, expert: Transition, k_roll, k_exp) -> Acted:
        envs, traj, ends = rollout.unroll(env, policy, state.params["policy"], state.obs_stats, state.envs, k_roll,
                                          config.unroll_length, _env_param(config, state.task_param))
        traj = as_terminal(config, traj)
        expert_raw = as_terminal(config, sample_rows(k_exp, expert._replace(extras={}), n_expert_rows))
        decay = None if config.obs_norm_stats == "cumulative" else config.obs_norm_decay
        if config.obs_norm == "pooled":
            obs_stats = normalization.update_mixture(state.obs_stats, traj.obs, expert_raw.obs, decay)
        else:
            obs_stats = normalization.update(state.obs_stats, traj.obs, decay)

        def scored(raw_rows):  # log pi_old under the *new* normaliser, so PPO's first ratio is exactly 1
            rows = _normalise(obs_stats, raw_rows)
            return rows._replace(log_prob=policy.log_prob(state.params["policy"], rows.obs, rows.action))

        raw = _flatten(traj)
        pol = scored(raw)
        exp = scored(expert_raw)
        disc, new_replay = pol, state.replay
        if config.disc_rollouts > 1:
            past = scored(replay.past_rollouts(state.replay, raw, state.iteration))
            disc = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), pol, past)
            new_replay = replay.push(state.replay, raw)
        return Acted(envs, traj, ends, obs_stats, pol, exp, disc, new_replay)

    return act


def make_reward_update(estimator: Callable) -> Callable:
    """The reward stage: update_reward(state, hp, acted, k_est) -> (estimator state, reward [T*B],
    metrics); `estimator(hp)` is the method's estimator (both discriminators for CAIRL), trained on
    the expert and policy rows, then scoring the rollout's rows."""

    def update_reward(state: TrainState, hp: HParams, acted: Acted, k_est):
        est = estimator(hp)
        est_state, est_metrics = est.update(state.estimator_state, acted.expert_rows, acted.disc_rows, k_est)
        learned = est.reward(est_state, acted.policy_rows)
        return est_state, learned, {f"est/{k}": v for k, v in est_metrics.items()}

    return update_reward


def no_reward_update(state: TrainState, hp: HParams, acted: Acted, k_est):
    """The reward stage of a method without one (behavioural cloning): zeros, nothing trained."""
    return state.estimator_state, jnp.zeros(acted.policy_rows.reward.shape), {}


def make_ppo_update(config: Config, policy: Policy, value_net: MLP, regulariser: Callable, log_u) -> Callable:
    """The policy stage: PPO on the learned reward plus the method's per-step regulariser (Eq. 15-19),
    update_policy(state, hp, acted, learned [T*B], k_upd) -> (params, opt_state, return_stats, metrics).
    With config.reward_norm "return" the policy's reward (regulariser included) and the advantage's
    alpha shift are divided by the discounted return's std (`normalization.scale_by_return_std`); with
    config.ppo_target_kl the update stops early at 1.5 x that approximate KL (`ppo.minibatch_epochs`)."""
    value_clip_eps = config.clip_eps if config.value_clip else None
    per_minibatch = config.advantage_norm == "minibatch"
    # written as "not within" so that a NaN KL stops the update too
    stop_at_kl = None if config.ppo_target_kl == 0 else (lambda m: ~(m["approx_kl"] <= 1.5 * config.ppo_target_kl))

    def ppo_update(state: TrainState, hp: HParams, acted: Acted, learned, k_upd):
        params, opt = state.params, policy_optimizer(config, hp.policy_lr)
        pol, traj = acted.policy_rows, acted.traj
        rewards, alpha_shift = regulariser(learned, pol.log_prob, hp.alpha, log_u)
        shape = traj.reward.shape
        rewards, return_stats = rewards.reshape(shape), state.return_stats
        if config.reward_norm == "return":
            done = jnp.maximum(traj.terminated, traj.truncated)
            rewards, return_stats, inv_std = normalization.scale_by_return_std(
                return_stats, rewards, done, config.gamma, config.obs_norm_decay)
            alpha_shift = alpha_shift * inv_std
        values = value_net.apply(params["value"], pol.obs)[..., 0]
        next_values = value_net.apply(params["value"], pol.next_obs)[..., 0]
        adv, targets = losses.gae(rewards, values.reshape(shape), next_values.reshape(shape),
                                  traj.terminated, traj.truncated, config.gamma, config.gae_lambda)
        adv = adv.reshape(-1)
        if not per_minibatch:
            adv = losses.kl_advantages(adv, alpha_shift, config.advantage_norm == "batch")
        rows = ppo.PPOBatch(pol.obs, pol.action, pol.log_prob, adv, targets.reshape(-1), values)

        def loss(p, r):
            if per_minibatch:  # PPO2 standardises each minibatch's advantages
                r = r._replace(advantages=losses.kl_advantages(r.advantages, alpha_shift, True))
            return ppo.ppo_loss(p, policy, value_net.apply, r, config.clip_eps, config.value_coef,
                                config.value_gp_coef, value_clip_eps)

        params, opt_state, upd_metrics = ppo.minibatch_epochs(
            loss, opt, params, state.opt_state, rows, k_upd, config.ppo_epochs, config.ppo_minibatches, stop_at_kl)
        return params, opt_state, return_stats, {"learned_reward": jnp.mean(learned), "policy_reward": jnp.mean(rewards),
                                                 **{f"ppo/{k}": v for k, v in upd_metrics.items()}}

    return ppo_update


def make_bc_update(config: Config, policy: Policy) -> Callable:
    """Behavioural cloning's policy stage: max likelihood of the iteration's expert rows (the
    rollout is only measured); same signature as `make_ppo_update`'s."""

    def bc_update(state: TrainState, hp: HParams, acted: Acted, learned, k_upd):
        opt = policy_optimizer(config, hp.policy_lr)
        params, opt_state, upd_metrics = ppo.minibatch_epochs(
            lambda p, rows: ppo.bc_loss(p, policy, rows.obs, rows.action), opt, state.params, state.opt_state,
            acted.expert_rows, k_upd, config.ppo_epochs, config.ppo_minibatches)
        return params, opt_state, state.return_stats, {f"ppo/{k}": v for k, v in upd_metrics.items()}

    return bc_update


def make_bc_warm_start(config: Config, env, policy: Policy) -> Callable:
    """warm_start(state, hp, expert) -> state after `config.bc_warm_start` iterations of the BC
    method's own step (rollout, normaliser update, max likelihood of a full batch of expert rows),
    of which only the policy, the normaliser, the envs and the key are kept: the value network, the
    estimator, the replay and the iteration count stay as they were, and PPO's optimiser starts fresh."""
    bc_step = make_step(TrainStages(make_act(config, env, policy, config.batch_size), no_reward_update,
                                    make_bc_update(config, policy)))

    def warm_start(state: TrainState, hp: HParams, expert: Transition) -> TrainState:
        warm, _ = jax.lax.scan(lambda s, _: (bc_step(s, hp, expert)[0], None), state, None,
                               length=config.bc_warm_start)
        params = {**state.params, "policy": warm.params["policy"]}
        return state._replace(params=params, opt_state=policy_optimizer(config, hp.policy_lr).init(params),
                              obs_stats=warm.obs_stats, envs=warm.envs, key=warm.key)

    return warm_start


def learning_rates(config: Config) -> Callable:
    """hparams_at(hp, iteration) -> hp with the learning rates of `config.lr_decay` at that iteration:
    lr * max(0, 1 - iteration / num_iterations) for the policy ("policy") or for the policy and the
    discriminators ("all"); hp unchanged for "none"."""
    names = {"none": (), "policy": ("policy_lr",), "all": ("policy_lr", "disc_lr")}[config.lr_decay]

    def hparams_at(hp: HParams, iteration) -> HParams:
        scale = jnp.maximum(0.0, 1.0 - iteration / config.num_iterations)
        return hp._replace(**{name: getattr(hp, name) * scale for name in names})

    return hparams_at


def make_step(stages: TrainStages, hparams_at: Callable = lambda hp, iteration: hp) -> Callable:
    """Algorithm 1's iteration, step(state, hp, expert) -> (state, metrics): act -> update_reward ->
    update_policy, each under a named scope that labels its ops in HLO and profiler traces; the
    stages see `hparams_at(hp, state.iteration)` (the learning rates' schedule, `learning_rates`)."""

    def step(state: TrainState, hp: HParams, expert: Transition):
        hp = hparams_at(hp, state.iteration)
        key, k_roll, k_exp, k_est, k_upd = jax.random.split(state.key, 5)
        with jax.named_scope("act"):
            acted = stages.act(state, expert, k_roll, k_exp)
        with jax.named_scope("update_reward"):
            est_state, learned, metrics = stages.update_reward(state, hp, acted, k_est)
        with jax.named_scope("update_policy"):
            params, opt_state, return_stats, upd_metrics = stages.update_policy(state, hp, acted, learned, k_upd)
        metrics.update(upd_metrics)
        metrics.update(rollout.episode_metrics(acted.traj, acted.ends))
        metrics.update({"entropy": -jnp.mean(acted.policy_rows.log_prob),
                        "expert_log_prob": jnp.mean(acted.expert_rows.log_prob),
                        "policy_lr": jnp.asarray(hp.policy_lr, jnp.float32)})
        new_state = TrainState(params, opt_state, est_state, acted.obs_stats, acted.envs, key, state.iteration + 1,
                               acted.replay, state.task_param, return_stats)
        return new_state, metrics

    return step


def make_train(config: Config, env, expert: Transition, method: Method):
    """train(key, hparams=HParams()) -> (final TrainState, metrics [num_iterations]); jit/vmap-able."""
    trainer = make_trainer(config, env, method)

    def train(key, hparams: HParams = HParams()):
        state = trainer.init(key, hparams, expert)
        return trainer.run(state, hparams, expert, config.num_iterations)

    return train
