#!/usr/bin/env bash
# The re-optimisation table (the issue on using what was learned): imitation runs of CAIRL, AIRL
# and GAIL, then PPO from scratch on each run's frozen learned reward, against the run's policies
# and PPO on the true reward at the same budget. One device call per PART, each under 600 s.
#   PART=hopper        hopper (fast physics), 2 seeds per method
#   PART=slope_hopper  slope_hopper (hopper's demos), 2 seeds per method
# Usage on the device (after `source experiments/gpu/device_setup.sh`):
#   PART=hopper OUT_DIR=/tmp/o bash experiments/gpu/reoptimize.sh; tar czf $OUT/o.tgz -C /tmp o
# The runs' directories (without checkpoints) and reoptimize-<env>/ come back under $OUT_DIR/runs.
set -uo pipefail
O=${OUT_DIR:-/tmp/o}
ENV=${PART:?set PART}
ITERS=${ITERS:-100}      # 100 x 2048 envs x 16 steps = 3.3M env steps per seed
ALGOS=${ALGOS:-"cairl_softplus airl gail"}
mkdir -p "$O/runs"
for algo in $ALGOS; do
  timeout 120 python3 -m experiments.run --env "$ENV" --algo "$algo" --seeds 2 --iterations "$ITERS" \
      --num-envs 2048 --unroll-length 16 --demos 4 --eval-episodes 32 --chunk 25 --no-plots \
      --out "$O/runs" --name "$ENV-$algo" --overwrite 2>&1 | tr '\r' '\n' | grep -v "^$" | tail -3
  rm -rf "$O/runs/$ENV-$algo/checkpoints" "$O/runs/.$ENV-$algo.partial"
done
for algo in $ALGOS; do
  [ -d "$O/runs/$ENV-$algo" ] || continue
  oracle=--no-oracle; [ "$algo" = "${ALGOS%% *}" ] && oracle=  # the true-reward row once
  timeout 120 python3 -m experiments.reoptimize "$O/runs/$ENV-$algo" --evals 5 $oracle --overwrite 2>&1 \
      | tr '\r' '\n' | grep -v "^$" | tail -8
done
ls -la "$O/runs"
