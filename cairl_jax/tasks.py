"""Every task's training setting: Table 3's alpha and our budgets, the update's shape, where its demos
come from, its default method, and how its runs are scored. The commands' per-task defaults are these.

    tasks.env_defaults("hopper")["num_envs"]     # 64
    tasks.default_hparams("hopper")              # HParams with Table 3's alpha 0.01
"""
from __future__ import annotations

from cairl_jax.config import HParams

# Table 3 (alpha) and our budgets. "demos": expert episodes; "source": the task the expert acted in
# (the transfer tasks learn in the target env from the source env's demos, App. C.2).
# "algo": the default method. MuJoCo tasks use the paper's softplus r_theta (App. D.2): with a linear
# r_theta the early, negative learned reward makes ending an episode attractive (the policy learnt
# to fall: the method notes); goal tasks use the linear one (Table 2).
# "demo_action_bound": expert actions are clipped to +-bound before training (demos.bound_actions): the
# MuJoCo experts act at the tanh bounds, where the learner's log pi(a_E|s) swamps Eq. 7 (the method notes).
# "activation_coef": HParams.activation_coef, the L2 on r_theta's pre-softplus output that keeps the softplus
# unit alive on MuJoCo tasks (without it, half the slope_hopper seeds lost their reward: the method notes).
# The update's shape (UPDATE_SHAPE): ppo_epochs x ppo_minibatches PPO gradient steps per rollout of
# num_envs x unroll_length steps; disc_steps discriminator steps of disc_minibatch rows of each side.
# The discriminators draw from disc_rollouts rollouts (Config.disc_rollouts).
UPDATE_SHAPE = ("ppo_epochs", "ppo_minibatches", "disc_steps", "disc_minibatch", "disc_rollouts")


_SHAPE = dict(ppo_epochs=3, ppo_minibatches=5, disc_steps=15, disc_minibatch=512, disc_rollouts=1)


_GOAL = dict(_SHAPE, policy="gmm", num_envs=64, unroll_length=32, demos=500, algo="cairl", demo_action_bound=1.0,
             activation_coef=0.0)


_LOCO = dict(_SHAPE, policy="gaussian", num_envs=512, unroll_length=32, iterations=300, demos=100, algo="cairl_softplus",
             demo_action_bound=0.97, activation_coef=1e-4)


# Table 3's rollout of 2048 samples with 10 PPO epochs of 8 minibatches and the three discriminator
# rollouts: 15 PPO steps per 16,384 samples (_LOCO's) starved PPO (the hopper oracle at 0.14 of the
# expert); at this shape CAIRL reached 0.94 of the hopper expert and the halfcheetah oracle 1.2 of its
# expert (the learner's results page, with every shape tried).
_TABLE3 = dict(_LOCO, num_envs=64, unroll_length=32, ppo_epochs=10, ppo_minibatches=8, disc_rollouts=3,
               iterations=1500)


ENV_DEFAULTS = {
    "multigoal": dict(_GOAL, alpha=1.0, iterations=150, source="multigoal"),
    "multigoal_asym": dict(_GOAL, alpha=1.0, iterations=500, source="multigoal_asym"),
    "hopper": dict(_TABLE3, alpha=1e-2, source="hopper"),
    "walker2d": dict(_TABLE3, alpha=1e-3, source="walker2d"),
    "halfcheetah": dict(_TABLE3, alpha=1e-2, source="halfcheetah", iterations=900),
    "ant": dict(_LOCO, alpha=1e-2, source="ant"),
    "humanoid": dict(_LOCO, alpha=1e-3, source="humanoid"),
    "slope_hopper": dict(_TABLE3, alpha=1e-2, source="hopper", demos=1000),
    # 900 iterations (14.7M steps): at 300, CAIRL's return was still 272.5 on one H100; at 900, 3516.2
    # (the results index, Fig. 5, slope_walker2d).
    "slope_walker2d": dict(_LOCO, alpha=1e-3, source="walker2d", demos=1000, iterations=900),
    "crippled_ant": dict(_LOCO, alpha=1e-2, source="ant", demos=1000),
    # App. C.1: 2000 episodes, a 4-mode GMM policy, alpha 1e-2 (Table 3). The paper merges 8 uni-modal
    # experts; by default ours come from one, "expert": the shipped ant expert steered to the east goal,
    # its episodes turned onto the other three by Ant's symmetry (`turned_ant_demos`). Goal experts'
    # merged demos (the demos command's --expert) go in with a demos file.
    "multigoal_ant": dict(_LOCO, alpha=1e-2, source="multigoal_ant", expert="ant", demos=2000, policy="gmm"),
}


GOAL_TASKS = ("multigoal", "multigoal_asym")


def env_defaults(env: str) -> dict:
    if env not in ENV_DEFAULTS:
        raise ValueError(f"unknown env {env!r}; valid: {', '.join(ENV_DEFAULTS)}")
    return ENV_DEFAULTS[env]


def default_hparams(env: str, **overrides) -> HParams:
    """The task's float hyperparameters: Table 3's alpha and our activation_coef, the rest HParams' defaults."""
    d = env_defaults(env)
    return HParams(**{"alpha": d["alpha"], "activation_coef": d["activation_coef"], **overrides})


def eval_actions(env_name: str) -> str:
    """How a task's runs are scored: the final policy's deterministic mean action on the MuJoCo tasks
    (the paper's scoring, and how the experts' reference returns are measured), sampled actions on the
    goal tasks, whose figures read which goals the stochastic policy reaches."""
    return "sample" if env_name in GOAL_TASKS + ("multigoal_ant",) else "mean"
