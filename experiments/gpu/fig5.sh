#!/usr/bin/env bash
# Fig. 5 runs at the defaults of `experiments.run`, one at a time (each alone on the card), as in the
# headline run: `experiments.run --env ENV --algo ALGO`, 300 iterations x 512 envs x 32 steps, 1 seed,
# 20 evaluation episodes; the source task's 1000 demos are made from the shipped expert on first use.
# Usage (repo root, deps installed):
#   OUT=out RUNS="slope_walker2d:gail slope_walker2d:airl crippled_ant:cairl_softplus" bash experiments/gpu/fig5.sh
# Writes $OUT/f5/<env>_<algo>/ (config, eval, metrics.csv, learning curves; checkpoints removed) and
# $OUT/logs/<env>_<algo>.log with each run's wall time. EXTRA adds flags to every run, e.g. a CPU smoke run:
#   OUT=/tmp/f5 RUNS=slope_walker2d:gail EXTRA="--iterations 2 --num-envs 8 --unroll-length 8 --demos 4 --eval-episodes 2" bash experiments/gpu/fig5.sh
set -u
OUT=${OUT:-out}; RUNS=${RUNS:-slope_walker2d:gail slope_walker2d:airl crippled_ant:cairl_softplus}; EXTRA=${EXTRA:-}
mkdir -p "$OUT/f5" "$OUT/logs"
for pair in $RUNS; do
  env=${pair%%:*}; algo=${pair##*:}
  start=$SECONDS
  # shellcheck disable=SC2086  # EXTRA is a list of flags
  python3 -m experiments.run --env "$env" --algo "$algo" --out "$OUT/f5" --name "${env}_$algo" $EXTRA \
      > "$OUT/logs/${env}_$algo.log" 2>&1
  rc=$?
  echo "wall_s $((SECONDS - start)) rc $rc" >> "$OUT/logs/${env}_$algo.log"
  rm -rf "$OUT/f5/${env}_$algo/checkpoints"
  echo "== ${env}_$algo"; tr '\r' '\n' < "$OUT/logs/${env}_$algo.log" | grep -v -i "warp" | grep -v "^$" | tail -3
done
