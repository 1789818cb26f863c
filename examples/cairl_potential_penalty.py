"""CAIRL with one more regulariser: a gradient penalty on its potential h_psi(s), keeping the
shaping term smooth. The rest of CAIRL is the library's, unchanged.

    python examples/cairl_potential_penalty.py --iterations 50
    python -m experiments.run --env multigoal --algo examples.cairl_potential_penalty:CAIRL_POTENTIAL_PENALTY
"""
from cairl_jax.estimators import add_regularisers, gradient_penalty
from cairl_jax.methods import Method, cairl_from_parts, cairl_parts, kl_to_uniform


def cairl_potential_penalty(config, hp, coef=1e-2):
    # CAIRL's parts with every CAIRL setting of the run (--shaping-coef, --activation-coef, the target potential)
    state, reward = cairl_parts(config, hp, softplus=False)
    reward = add_regularisers(reward, gradient_penalty(lambda b: b.obs, reward.networks["potential"], coef))
    return cairl_from_parts(config, hp, state, reward)


CAIRL_POTENTIAL_PENALTY = Method(cairl_potential_penalty, kl_to_uniform, "CAIRL + a gradient penalty on h_psi")

if __name__ == "__main__":
    import train_on_multigoal  # beside this file

    train_on_multigoal.cli(CAIRL_POTENTIAL_PENALTY, __doc__)
