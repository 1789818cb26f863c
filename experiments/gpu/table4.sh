#!/usr/bin/env bash
# Table 4 on one GPU, resumed across device calls at the cell level (the issue on Table 4 at scale).
# Each call runs the cells of one task and demos count that fit its time, with the oracle row (PPO on
# the true reward at the same budget); a cell already in the carried table4_gpu.json, whose run
# directory came back too, is skipped. Cells cut by the call's limit run again next time.
#   ENV=hopper DEMOS=4 [ALGOS=gail,airl,fairl,cairl_softplus,oracle] [SEEDS=5] [ITERS=...] bash experiments/gpu/table4.sh
# Usage on the device (after `source experiments/gpu/device_setup.sh`), carrying `gpu_runs` (the run
# directories of earlier calls, without checkpoints: a few MB) when it exists here:
#   ENV=hopper DEMOS=4 OUT_DIR=/tmp/o bash experiments/gpu/table4.sh; tar czf $OUT/o.tgz -C /tmp o
# Back here: unpack o/gpu_runs into ./gpu_runs and o/table4_gpu.* into docs/results/table4/.
# The plan, in order (none run yet, 2026-12-17: no device could be started this session):
#   hopper 4, hopper 100, halfcheetah 4, walker2d 4, then ant and humanoid under --physics standard once
#   physics.sh PART=bench_short has measured its cost (the issue on expert demonstrations).
set -uo pipefail
O=${OUT_DIR:-/tmp/o}
mkdir -p "$O" gpu_runs docs/results/table4
cp docs/results/table4/table4_gpu.json "$O/" 2>/dev/null  # what is done: the cells to skip
timeout "${LIMIT:-540}" python3 -m experiments.table4 --envs "${ENV:?set ENV}" --demos "${DEMOS:-4}" \
    --algos "${ALGOS:-gail,airl,fairl,cairl_softplus,oracle}" --seeds "${SEEDS:-5}" ${ITERS:+--iterations $ITERS} \
    ${PHYSICS:+--physics $PHYSICS} --runs gpu_runs --out "$O" --tag _gpu 2>&1 | tr '\r' '\n' | grep -v "^$" | tail -40
find gpu_runs -name checkpoints -type d -prune -exec rm -rf {} +
rm -rf gpu_runs/.*.partial
cp -r gpu_runs "$O/"
ls -la "$O"
