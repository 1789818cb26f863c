#!/usr/bin/env bash
# A one-GPU session for the transfer experiment and a quick training benchmark:
#   1. `experiments.bench train` alone on the card (hopper, ant; 2048 envs; CAIRL) -- timings;
#   2. 1000 expert episodes each of hopper and ant from the shipped experts;
#   3. the transfer runs of Fig. 5 -- slope_hopper and crippled_ant x {cairl_softplus, gail, airl} --
#      all six at once on the card, each stopped by the same --time-budget (so their timings mean nothing).
# Not yet completed on a GPU (2026-12-12: no device time was left); its results would go to $OUT.
# Usage (repo root, deps installed): OUT=out BUDGET=240 bash experiments/gpu/transfer.sh
set -u
OUT=${OUT:-out}; BUDGET=${BUDGET:-240}
mkdir -p "$OUT/logs" "$OUT/runs" /tmp/demos
timeout ${BENCH_TIMEOUT:-170} python3 -m experiments.bench train --envs ${BENCH_ENVS:-hopper,ant} --num-envs 2048 --algos cairl --iterations 3 --repeats 2 \
    --out "$OUT/bench_train_quick" > "$OUT/logs/bench.log" 2>&1
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.12
python3 -m experiments.demos --env hopper --n 1000 --out /tmp/demos/hopper.npz > "$OUT/logs/demos_hopper.log" 2>&1 &
python3 -m experiments.demos --env ant --n 1000 --out /tmp/demos/ant.npz > "$OUT/logs/demos_ant.log" 2>&1 &
wait
for pair in slope_hopper:hopper crippled_ant:ant; do
  env=${pair%%:*}; src=${pair##*:}
  for algo in cairl_softplus gail airl; do
    python3 -m experiments.run --env "$env" --algo "$algo" --demos-file "/tmp/demos/$src.npz" --time-budget "$BUDGET" \
        --iterations 2000 --checkpoint-every 100000 --out "$OUT/runs" --name "$env-$algo" \
        > "$OUT/logs/$env-$algo.log" 2>&1 &
  done
done
wait
rm -rf "$OUT"/runs/*/checkpoints "$OUT"/runs/.*.partial/checkpoints
for f in "$OUT"/logs/*.log; do echo "== $f"; tr '\r' '\n' < "$f" | grep -v "^$" | tail -2; done
