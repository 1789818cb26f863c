"""CAIRL and AIRL whose reward sees only the paper's state of the multi-goal Ant, [torso xy, joint angles],
while the policy sees the whole state (`--env-param observation=full`, whose first 10 columns those are).

App. C.1 gives the multi-goal Ant's state as its position and joint values. With only those, no policy of
ours walked, BC included (docs/results/multimodal/multigoal_ant.md); the reading tried here is that the
paper's reward (and discriminators) had that state, its policy more. On the device:

    python -m experiments.run --env multigoal_ant --env-param observation=full \
        --algo docs.probes.ant_paper_state_reward:CAIRL_SOFTPLUS --seeds 3 --num-envs 2048 --iterations 1500

(or `ALGOS=docs.probes.ant_paper_state_reward:AIRL ... PART=train bash experiments/gpu/multigoal_ant.sh`).
"""
from __future__ import annotations

from cairl_jax.estimators import with_observation_columns
from cairl_jax.methods import METHODS, Method

PAPER_COLUMNS = 10  # multigoal_ant's paper observation: torso xy and 8 joint angles, first in the full one


def on_paper_state(name: str) -> Method:
    """METHODS[name] with every discriminator shown the first PAPER_COLUMNS observation columns."""
    method = METHODS[name]
    return method._replace(estimator=lambda c, hp: with_observation_columns(method.estimator(c, hp), PAPER_COLUMNS),
                           description=f"{method.description}; reward on [torso xy, joint angles] only (a probe)")


CAIRL_SOFTPLUS = on_paper_state("cairl_softplus")
AIRL = on_paper_state("airl")
