#!/usr/bin/env bash
# The issue on multi-modality's untried leads on multigoal_asym (Table 2's task), as CPU sweeps of
# 5 seeds x 300 iterations, one vmapped program per method; results in docs/results/multimodal/.
#   bash docs/probes/multigoal_leads.sh [NAME ...]   (default: all, in this order)
# ppo2:         the paper's PPO2 shape: 1 env x 2048 steps, per-minibatch advantages, clipped value loss
# ppo2_step:    ppo2 with the target potential h_bar(s') re-evaluated at every gradient step (App. D.2)
# default:      our defaults (64 x 32, batch advantages, plain value loss, target once per update)
# step:         our defaults with h_bar(s') re-evaluated at every gradient step (App. D.2)
# nowalls, limit100, radius2: the free level's accomplices, one at a time (softplus only)
# timeouts:     time-limit cuts as true terminals (value 0, h_bar = 0), as OpenAI baselines' PPO2 treats them
# timeouts10:   CAIRL (linear) with timeouts as terminals over 10 seeds (the paper's pooled reading needs them)
# ppo2_timeouts: CAIRL (linear), PPO2's shape and timeouts as terminals together
# ppo2_timeouts10: the same over 10 seeds (the pooled four-seed reading needs them)
# ppo2_timeouts_step: ppo2_timeouts with h_bar(s') re-evaluated at every gradient step (App. D.2): all three together
# ppo2_timeouts_pooled: ppo2_timeouts with the observation normaliser over the rollout and the expert rows (--obs-norm pooled)
# ppo2_timeouts_bc500: ppo2_timeouts after 500 iterations of behavioural cloning (not in the paper; BC start of
#               200 on multigoal and multigoal_asym: docs/results/multimodal/bc_warm_start/, docs/method_notes.md)
# state_bonus:  CAIRL (linear) with d_phi(s) added to PPO's reward (docs/probes/cairl_state_bonus.py; not in the paper)
# symmetric:    Fig. 2 (left): the symmetric `multigoal` task, timeouts as terminals, CAIRL linear and softplus
set -uo pipefail
cd "$(dirname "$0")/../.."
PY=${PY:-.venv/bin/python}
OUT=docs/results/multimodal
COMMON="--env multigoal_asym --seeds 5 --iterations 300 --eval-episodes 200"
run() {  # name, algos, flags...
  local name=$1 algos=$2; shift 2
  echo "== $name ($algos): $*"
  $PY -m experiments.sweep $COMMON --algo "$algos" "$@" --json "$OUT/asym_$name.json" 2>&1 | tr '\r' '\n' \
      | grep --line-buffered -v "it  "
}
names=${*:-default step nowalls limit100 radius2 timeouts ppo2 ppo2_step timeouts10 ppo2_timeouts symmetric}  # ppo2_timeouts10, ppo2_timeouts_step, ppo2_timeouts_pooled, ppo2_timeouts_bc500, state_bonus on request
for n in $names; do
  case $n in
    ppo2) run ppo2 cairl_softplus,cairl --num-envs 1 --unroll-length 2048 --advantage-norm minibatch --value-clip ;;
    ppo2_step) run ppo2_step cairl_softplus,cairl --num-envs 1 --unroll-length 2048 --advantage-norm minibatch \
                   --value-clip --target-potential step ;;
    default) run default cairl_softplus,cairl ;;
    step) run step cairl_softplus --target-potential step ;;
    nowalls) run nowalls cairl_softplus --env-param walls=false ;;
    limit100) run limit100 cairl_softplus --env-param episode_length=100 ;;
    radius2) run radius2 cairl_softplus --env-param goal_radius=2 ;;
    timeouts) run timeouts cairl_softplus,cairl --timeouts-as-terminals ;;
    timeouts10) run timeouts10 cairl --timeouts-as-terminals --seeds 10 ;;
    ppo2_timeouts) run ppo2_timeouts cairl --num-envs 1 --unroll-length 2048 --advantage-norm minibatch --value-clip \
                       --timeouts-as-terminals ;;
    ppo2_timeouts10) run ppo2_timeouts10 cairl --num-envs 1 --unroll-length 2048 --advantage-norm minibatch \
                         --value-clip --timeouts-as-terminals --seeds 10 ;;
    ppo2_timeouts_step) run ppo2_timeouts_step cairl --num-envs 1 --unroll-length 2048 --advantage-norm minibatch \
                            --value-clip --timeouts-as-terminals --target-potential step ;;
    ppo2_timeouts_pooled) run ppo2_timeouts_pooled cairl --num-envs 1 --unroll-length 2048 --advantage-norm minibatch \
                              --value-clip --timeouts-as-terminals --obs-norm pooled ;;
    ppo2_timeouts_bc500) run ppo2_timeouts_bc500 cairl --num-envs 1 --unroll-length 2048 --advantage-norm minibatch \
                              --value-clip --timeouts-as-terminals --bc-warm-start 500 ;;
    state_bonus) run state_bonus docs.probes.cairl_state_bonus:CAIRL_STATE_BONUS ;;
    symmetric) run symmetric cairl,cairl_softplus --timeouts-as-terminals --env multigoal ;;  # the later --env wins
    *) echo "unknown $n"; exit 2 ;;
  esac
done
