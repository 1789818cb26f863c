"""Static configuration (shapes, counts, choices) and traceable float hyperparameters.

`Config` is hashable and fixes the compiled program; `HParams` holds floats that may be traced,
so one program can be `vmap`ped over seeds *and* over, e.g., alpha or learning rates.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax.numpy as jnp


ADVANTAGE_NORMS = ("batch", "minibatch", "none")
TARGET_POTENTIALS = ("update", "step")
OBS_NORMS = ("policy", "pooled")
OBS_NORM_STATS = ("ema", "cumulative")
LR_DECAYS = ("none", "policy", "all")
REWARD_NORMS = ("none", "return")
POLICY_STDS = ("state", "param")
# Adam's (b1, b2) for the policy and value networks: Table 3's Adam(0, 0.99) ("table3"), or Adam's own
# defaults ("standard": OpenAI baselines' PPO2, brax's PPO), whose momentum averages minibatch gradients.
PPO_ADAM_BETAS = {"table3": (0.0, 0.99), "standard": (0.9, 0.999)}


class HParams(NamedTuple):
    """Float hyperparameters (Table 3); each may be a traced scalar (or a [S] batch under vmap)."""

    alpha: float = 1.0  # temperature: the policy reward is alpha * r, minus alpha * log(pi/u)
    policy_lr: float = 1e-4
    disc_lr: float = 4e-4
    gp_coef: float = 1e-4  # eta
    shaping_coef: float = 1e-4  # lambda
    # CAIRL: coef * E[x^2] on r_theta's pre-softplus output x, so the softplus unit cannot die at its
    # floor (not in the paper; the command line uses 1e-4 on MuJoCo tasks, where half the
    # slope_hopper seeds lost their reward without it).
    activation_coef: float = 0.0
    # The task's parameter as data (envs_mjx `with_task_param`, read with Config.vary_task_param):
    # slope_*'s theta in degrees, crippled_ant's k; None (NaN as an array): the value in
    # config.env_params. Lanes of one program may differ in it. (None also keeps HParams(...) written
    # as a vmap axes spec without this field valid.)
    task_param: float | None = None

    def as_arrays(self) -> "HParams":
        return HParams(*(jnp.asarray(jnp.nan if v is None else v, jnp.float32) for v in self))


@dataclasses.dataclass(frozen=True)
class Config:
    env: str = "multigoal"
    # (name, value) pairs for envs_mjx.make(env, ...), e.g. (("physics", "standard"),); () = the task's defaults.
    env_params: tuple = ()
    algo: str = "cairl"
    num_envs: int = 64
    unroll_length: int = 32  # num_envs * unroll_length transitions per rollout (paper: 2048)
    num_iterations: int = 200
    ppo_epochs: int = 3
    ppo_minibatches: int = 5  # ppo_epochs * ppo_minibatches gradient steps per iteration (paper: 15)
    disc_steps: int = 15  # gradient steps per discriminator per iteration
    disc_minibatch: int = 512  # rows from each of the policy and expert batches per step
    # Rollouts the discriminators draw policy rows from: this iteration's and the disc_rollouts - 1
    # before it (Table 3's "discriminator rollouts" read as a replay; 1 = this rollout only, the
    # default).
    disc_rollouts: int = 1
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_eps: float = 0.2
    value_coef: float = 0.5
    value_gp_coef: float = 1e-4  # App. D.2: the gradient penalty is applied to the value network too
    max_grad_norm: float = 0.5
    # Advantage standardisation (Eq. 19's A_alpha = (A - mean A - alpha) / std A): over the whole
    # rollout ("batch"), over each PPO minibatch ("minibatch", as OpenAI baselines' PPO2 does), or
    # not at all ("none", A - alpha).
    advantage_norm: str = "batch"
    # PPO2's clipped value loss: max((V - t)^2, (V_old + clip(V - V_old, -eps, eps) - t)^2), eps = clip_eps.
    value_clip: bool = False
    # CAIRL's target potential h_bar(s') = stop_grad(h_psi(s')): evaluated once per discriminator update
    # with the parameters from before it ("update"), or at every gradient step with the current ones
    # ("step", App. D.2's reading).
    target_potential: str = "update"
    # OpenAI baselines' PPO2 (the paper's PPO) does not tell time-limit cuts from terminals: with this
    # on, a cut ends as a true terminal for every learner, value 0 in GAE and h_bar = 0 for CAIRL,
    # policy and expert rows alike. Off (default): a cut bootstraps from V(s') and h(s').
    timeouts_as_terminals: bool = False
    # The rollouts take the env's task parameter (slope_*'s theta, crippled_ant's k) from each lane's
    # HParams.task_param, so lanes of one program train in differently tilted / crippled envs
    # (a sweep over theta or k); False: every lane in the env of env_params.
    vary_task_param: bool = False
    policy: str = "gmm"  # "gmm" (tanh Gaussian mixture) or "gaussian" (tanh diagonal Gaussian)
    num_modes: int = 4
    # The policy's std: a network of the state ("state", App. D.2's separate std network) or one learned
    # vector for all states ("param", OpenAI baselines' PPO2 policies).
    policy_std: str = "state"
    hidden: tuple = (256, 256)
    obs_norm_decay: float = 0.99
    # What the one observation normaliser (every network's inputs) averages: the policy's rollouts
    # ("policy", default), or those and the expert rows in equal parts ("pooled": the discriminators'
    # training distribution; App. D.2 does not say which). With "policy", expert states of a goal the
    # policy has left lie many stds out and are clipped at 10.
    obs_norm: str = "policy"
    # How it weighs the rollouts over time: an EMA of decay obs_norm_decay an iteration ("ema": about the
    # last 100 rollouts, so the inputs of every network move when the policy's gait changes) or every
    # rollout so far alike ("cumulative": OpenAI baselines' VecNormalize, brax's running statistics).
    obs_norm_stats: str = "ema"
    # Iterations of behavioural cloning on the demos that `Trainer.init` runs before the adversarial loop
    # (0: none, the paper's way). Not in the paper: from a BC start CAIRL's policy kept all four goals of
    # `multigoal`, where from a random start every seed commits to one.
    bc_warm_start: int = 0
    # Learning rates over the run: constant ("none"), or scaled by 1 - i / num_iterations at iteration i,
    # the policy's alone ("policy": OpenAI baselines' PPO2 on MuJoCo, the paper's PPO) or the
    # discriminators' too ("all", so the reward also settles by the end).
    lr_decay: str = "none"
    # The policy's reward as it is ("none"), or divided by the EMA std of the discounted return
    # ("return", OpenAI baselines' VecNormalize on MuJoCo): the value targets stay near unit size
    # while a learned reward's level drifts.
    reward_norm: str = "none"
    # PPO's update stops early (the rest of its minibatch steps skipped) once a minibatch's approximate
    # KL(pi_old || pi) passes 1.5 x this (Spinning Up's PPO, SB3's target_kl); 0: every step is taken.
    ppo_target_kl: float = 0.0
    # The policy and value networks' Adam (PPO_ADAM_BETAS); the discriminators keep Table 3's.
    ppo_adam: str = "table3"

    @property
    def ppo_adam_betas(self) -> tuple:
        return PPO_ADAM_BETAS[self.ppo_adam]

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.unroll_length

    @classmethod
    def from_dict(cls, d: dict) -> "Config":
        """A Config from its `dataclasses.asdict` form read back from JSON (lists back to tuples;
        keys that are no field are ignored)."""
        fields = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in d.items() if k in fields}
        values["hidden"] = tuple(values.get("hidden", cls.hidden))
        values["env_params"] = tuple(tuple(p) for p in values.get("env_params", ()))
        return cls(**values)

    def validate(self) -> None:
        """Raise ValueError naming the field for values that cannot run."""
        positive = ["num_envs", "unroll_length", "num_iterations", "ppo_epochs", "ppo_minibatches",
                    "disc_steps", "disc_minibatch", "num_modes", "disc_rollouts"]
        for name in positive:
            if getattr(self, name) < 1:
                raise ValueError(f"config field {name!r} must be >= 1, got {getattr(self, name)}")
        if self.bc_warm_start < 0:
            raise ValueError(f"config field 'bc_warm_start' must be >= 0, got {self.bc_warm_start}")
        if self.batch_size < self.ppo_minibatches:
            raise ValueError(f"num_envs*unroll_length ({self.batch_size}) must be >= ppo_minibatches ({self.ppo_minibatches})")
        for name in ["gamma", "gae_lambda"]:
            if not 0.0 <= getattr(self, name) < 1.0 + (name == "gae_lambda"):
                raise ValueError(f"config field {name!r} must be in [0, 1), got {getattr(self, name)}")
        if not self.value_gp_coef >= 0.0:
            raise ValueError(f"config field 'value_gp_coef' must be >= 0, got {self.value_gp_coef}")
        if not self.ppo_target_kl >= 0.0:
            raise ValueError(f"config field 'ppo_target_kl' must be >= 0 (0: off), got {self.ppo_target_kl}")
        if not 0.0 < self.clip_eps < 1.0:
            raise ValueError(f"config field 'clip_eps' must be in (0, 1), got {self.clip_eps}")
        for name, valid in (("advantage_norm", ADVANTAGE_NORMS), ("target_potential", TARGET_POTENTIALS),
                            ("obs_norm", OBS_NORMS), ("obs_norm_stats", OBS_NORM_STATS), ("lr_decay", LR_DECAYS),
                            ("reward_norm", REWARD_NORMS), ("policy_std", POLICY_STDS),
                            ("ppo_adam", tuple(PPO_ADAM_BETAS))):
            if getattr(self, name) not in valid:
                raise ValueError(f"config field {name!r} must be one of {', '.join(valid)}; got {getattr(self, name)!r}")
        if self.policy not in ("gmm", "gaussian"):
            raise ValueError(f"config field 'policy' must be one of gmm, gaussian; got {self.policy!r}")
