"""GAIL and FAIRL paid their learned reward alone: is the entropy bonus what keeps them from learning?

`gail` pays alpha (r - log pi) a step (`methods.entropy_bonus`), the entropy at the weight of the reward.
GAIL's r = -log(1 - D) is 0.2-0.5 a step on halfcheetah (docs/results/learner.md, "GAIL and FAIRL"), where
the policy's -log pi is about 3.8 for its six action dimensions, and its entropy never falls (3.8 at
iteration 900, where CAIRL's is -5 by iteration 150). This GAIL pays alpha r alone (alpha is then a reward
scale, as for AIRL and the oracle), the paper's baselines' usual PPO objective without an entropy term;
FAIRL_NO_ENTROPY does the same for FAIRL (r = exp(d)(-d), clipped). What these runs found made the shipped
`gail` and `fairl` so (no entropy bonus, and a gradient penalty of 1 by default); these keep the penalty at the
command line's, as the runs were made (`--gp-coef 1` given).

    python -m experiments.run --env halfcheetah --demos 4 --algo docs.probes.gail_no_entropy:GAIL_NO_ENTROPY
"""
from cairl_jax.methods import METHODS, Method, no_regulariser


GAIL_NO_ENTROPY = Method(METHODS["gail"].estimator, no_regulariser, "GAIL, reward -log(1-D), no entropy bonus",
                         METHODS["gail"].reward_file)
FAIRL_NO_ENTROPY = Method(METHODS["fairl"].estimator, no_regulariser, "FAIRL, reward exp(d)(-d), clipped, no entropy bonus",
                          METHODS["fairl"].reward_file)
