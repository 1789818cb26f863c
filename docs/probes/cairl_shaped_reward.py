"""CAIRL whose policy is paid the shaped reward f = r_theta(s, a) + gamma h_bar(s') - h_psi(s), not r_theta.

On hopper r_theta follows the potential's free level, r ~ (1 - gamma) h a step, with h drifting between 1e3
and 3e4 (docs/results/learner.md): the policy's reward is mostly a survival bonus whose size moves from
one iteration to the next, and its value network has to follow that level summed over the horizon: h itself. The
return of f is that of r_theta less h_psi(s_0) (h_bar = 0 at a fall, h(s') at a time limit, the rest
telescopes), so the policy's objective is the same, while a step's reward loses the level: f is the
discriminator's own log-ratio. Everything else is CAIRL+softplus's.

    python -m experiments.run --env hopper --demos 4 --seeds 3 --algo docs.probes.cairl_shaped_reward:CAIRL_SHAPED
"""
from cairl_jax import losses
from cairl_jax.methods import Method, cairl_from_parts, cairl_parts, kl_to_uniform


def shaped(reward_part, gamma):
    """The reward discriminator `reward_part` with its reward replaced by f(s, a, s') [B]."""
    r, h = reward_part.networks["reward"], reward_part.networks["potential"]

    def f(params, batch):
        h_next = losses.target_potential(h(params, batch.next_obs), batch.terminated)
        return r(params, batch.obs, batch.action) + gamma * h_next - h(params, batch.obs)

    return reward_part._replace(reward=f)


def cairl_shaped(config, hp):
    state, reward = cairl_parts(config, hp, softplus=True)
    return cairl_from_parts(config, hp, state, shaped(reward, config.gamma))


CAIRL_SHAPED = Method(cairl_shaped, kl_to_uniform, "CAIRL+softplus, the policy paid f = r + gamma h(s') - h(s)")
