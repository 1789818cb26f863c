#!/usr/bin/env bash
# A one-GPU session for issue 4:
#   1. 1000 expert episodes each of hopper, walker2d and ant from the shipped experts;
#   2. the headline run `experiments.run --env slope_hopper` at its defaults, alone on the card (its wall time),
#      stopped by --time-budget $HEADLINE if it has not finished by then;
#   3. Fig. 5's comparison: slope_hopper, slope_walker2d, crippled_ant x {cairl_softplus, gail, airl},
#      all nine at once on the card, each stopped by the same --time-budget $BUDGET (so their wall times
#      and speeds mean nothing; the iterations and env steps each reached are in its eval.json).
# Run 2026-12-12 on one H100 with HEADLINE=110 BUDGET=190: docs/results/transfer_gpu.md. Nine processes
# on one card compile for ~2 minutes and time-slice the card; a fair comparison runs them one at a time.
# Usage (repo root, deps installed): OUT=out HEADLINE=120 BUDGET=200 bash experiments/gpu/transfer.sh
set -u
OUT=${OUT:-out}; BUDGET=${BUDGET:-200}; HEADLINE=${HEADLINE:-120}
mkdir -p "$OUT/logs" "$OUT/runs" /tmp/demos
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.1
for src in hopper walker2d ant; do
  python3 -m experiments.demos --env "$src" --n 1000 --out "/tmp/demos/$src.npz" > "$OUT/logs/demos_$src.log" 2>&1 &
done
wait
XLA_PYTHON_CLIENT_MEM_FRACTION=0.75 python3 -m experiments.run --env slope_hopper --demos-file /tmp/demos/hopper.npz \
    --time-budget "$HEADLINE" --out "$OUT/runs" --name headline-slope_hopper > "$OUT/logs/headline.log" 2>&1
for pair in slope_hopper:hopper slope_walker2d:walker2d crippled_ant:ant; do
  env=${pair%%:*}; src=${pair##*:}
  for algo in cairl_softplus gail airl; do
    python3 -m experiments.run --env "$env" --algo "$algo" --demos-file "/tmp/demos/$src.npz" --time-budget "$BUDGET" \
        --iterations 5000 --checkpoint-every 100000 --eval-episodes 20 --out "$OUT/runs" --name "$env-$algo" \
        > "$OUT/logs/$env-$algo.log" 2>&1 &
  done
done
wait
rm -rf "$OUT"/runs/*/checkpoints "$OUT"/runs/.*.partial/checkpoints
for f in "$OUT"/logs/*.log; do echo "== $f"; tr '\r' '\n' < "$f" | grep -v "warp" | grep -v "^$" | tail -2; done
# One archive: the device tool returns only a limited number of files from $OUT (2026-12-12: the
# run directories of the first session of this script were lost that way).
tar czf "$OUT/transfer.tgz" -C "$OUT" runs logs && rm -rf "$OUT/runs" "$OUT/logs"
