#!/usr/bin/env bash
# Fig. 5 runs at the defaults of `experiments.run`, one at a time (each alone on the card), as in the
# headline run: `experiments.run --env ENV --algo ALGO` (slope_hopper and crippled_ant: 300 iterations,
# slope_walker2d: 900, each of 512 envs x 32 steps), 1 seed, 20 evaluation episodes; the source task's 1000
# demos are made from the shipped expert on first use.
# Usage (repo root, deps installed):
#   OUT=out RUNS="slope_walker2d:gail slope_walker2d:airl crippled_ant:cairl_softplus" bash experiments/gpu/fig5.sh
# Writes $OUT/f5/<env>_<algo><TAG>/ (config, eval, metrics.csv, learning curves; checkpoints removed) and
# $OUT/logs/<env>_<algo><TAG>.log with each run's wall time. EXTRA adds flags to every run and TAG a suffix
# to its name, e.g. five seeds: EXTRA="--seeds 5" TAG=_5seeds. LIMIT (seconds) stops each run after
# that long (SIGTERM: it stops after the current chunk and keeps runs/.<name>.partial with its metrics).
# A CPU smoke run:
#   OUT=/tmp/f5 RUNS=slope_walker2d:gail EXTRA="--iterations 2 --num-envs 8 --unroll-length 8 --demos 4 --eval-episodes 2" bash experiments/gpu/fig5.sh
set -u
OUT=${OUT:-out}; RUNS=${RUNS:-slope_walker2d:gail slope_walker2d:airl crippled_ant:cairl_softplus}
EXTRA=${EXTRA:-}; TAG=${TAG:-}; LIMIT=${LIMIT:-0}
mkdir -p "$OUT/f5" "$OUT/logs"
for pair in $RUNS; do
  env=${pair%%:*}; algo=${pair##*:}; name="${env}_$algo$TAG"
  start=$SECONDS
  # shellcheck disable=SC2086  # EXTRA is a list of flags
  timeout -s TERM -k 60 "$LIMIT" python3 -m experiments.run --env "$env" --algo "$algo" --out "$OUT/f5" \
      --name "$name" $EXTRA > "$OUT/logs/$name.log" 2>&1
  rc=$?
  echo "wall_s $((SECONDS - start)) rc $rc" >> "$OUT/logs/$name.log"
  # The device returns a few MB only: drop checkpoints, also those of a run that was stopped.
  rm -rf "$OUT/f5/$name/checkpoints" "$OUT/f5/.$name.partial/checkpoints"
  echo "== $name"; tr '\r' '\n' < "$OUT/logs/$name.log" | grep -v -i "warp" | grep -v "^$" | tail -3
done
