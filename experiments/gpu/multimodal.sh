#!/usr/bin/env bash
# The issue on multi-modality's leads at Table 2's scale, one device call per PART (each < 600 s):
# 10 seeds x 500 iterations per method, Table 2's CAIRL and AIRL rows, with per-seed goal shares.
#   PART=ppo2       Table 2 (CAIRL+linear, CAIRL+softplus, AIRL) under PPO2's shape (1 x 2048, per-minibatch
#                   advantages, clipped value loss)
#   PART=ppo2_step  the same with CAIRL's h_bar(s') re-evaluated at every gradient step (App. D.2)
#   PART=default    Table 2's rows at our defaults, 10 seeds (the per-seed reading of the paper's counts)
# Usage on the device (after `source experiments/gpu/device_setup.sh`):
#   PART=ppo2 OUT_DIR=/tmp/o bash experiments/gpu/multimodal.sh; tar czf $OUT/o.tgz -C /tmp o
set -uo pipefail
O=${OUT_DIR:-/tmp/o}
mkdir -p "$O"
ROWS="CAIRL+linear,CAIRL+softplus,AIRL"
PPO2="--num-envs 1 --unroll-length 2048 --advantage-norm minibatch --value-clip"
case "${PART:?set PART}" in
  ppo2) timeout 560 python3 -m experiments.table2 --seeds 10 --iterations 500 --methods "$ROWS" $PPO2 \
            --tag ppo2_gpu --out "$O" 2>&1 | tr '\r' '\n' | grep -v "it  " ;;
  ppo2_step) timeout 560 python3 -m experiments.table2 --seeds 10 --iterations 500 --methods "$ROWS" $PPO2 \
            --target-potential step --tag ppo2_step_gpu --out "$O" 2>&1 | tr '\r' '\n' | grep -v "it  " ;;
  default) timeout 560 python3 -m experiments.table2 --seeds 10 --iterations 500 --methods "$ROWS" \
            --tag seeds10_gpu --out "$O" 2>&1 | tr '\r' '\n' | grep -v "it  " ;;
  *) echo "unknown PART=$PART"; exit 2 ;;
esac
ls -la "$O"
