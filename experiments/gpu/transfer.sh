#!/usr/bin/env bash
# A one-GPU session for issue 4:
#   1. 1000 expert episodes of each source task in $ENVS from the shipped experts (in parallel);
#   2. the headline run `experiments.run --env slope_hopper` at its defaults, alone on the card (its wall time;
#      HEADLINE=0 skips it);
#   3. Fig. 5's comparison: $ENVS x $ALGOS, one run at a time (alone on the card, so each gets the whole
#      card and the same --time-budget $BUDGET), $SEEDS vmapped seeds each;
#   4. everything in one archive, $OUT/transfer.tgz (the device tool returns a limited number of files).
# History: run 2026-12-12 on one H100 with all nine transfer runs at once (HEADLINE=110 BUDGET=190):
# nine processes compiled for ~2 minutes and time-sliced the card, so each saw 0.5-3M env steps
# (docs/results/transfer_gpu.md). Hence one at a time now.
# Usage (repo root, deps installed): OUT=out [BUDGET=60 SEEDS=1 HEADLINE=150] bash experiments/gpu/transfer.sh
set -u
OUT=${OUT:-out}; BUDGET=${BUDGET:-60}; HEADLINE=${HEADLINE:-150}; SEEDS=${SEEDS:-1}
ENVS=${ENVS:-slope_hopper:hopper slope_walker2d:walker2d crippled_ant:ant}; ALGOS=${ALGOS:-cairl_softplus gail airl}
mkdir -p "$OUT/logs" "$OUT/runs" /tmp/demos
for pair in $ENVS; do
  src=${pair##*:}
  XLA_PYTHON_CLIENT_MEM_FRACTION=0.2 python3 -m experiments.demos --env "$src" --n 1000 --out "/tmp/demos/$src.npz" \
      > "$OUT/logs/demos_$src.log" 2>&1 &
done
wait
if [ "$HEADLINE" != 0 ]; then
  python3 -m experiments.run --env slope_hopper --demos-file /tmp/demos/hopper.npz \
      --time-budget "$HEADLINE" --out "$OUT/runs" --name headline-slope_hopper > "$OUT/logs/headline.log" 2>&1
fi
for pair in $ENVS; do
  env=${pair%%:*}; src=${pair##*:}
  for algo in $ALGOS; do
    python3 -m experiments.run --env "$env" --algo "$algo" --seeds "$SEEDS" --demos-file "/tmp/demos/$src.npz" \
        --time-budget "$BUDGET" --iterations 100000 --checkpoint-every 100000 --eval-episodes 20 --out "$OUT/runs" \
        --name "$env-$algo" > "$OUT/logs/$env-$algo.log" 2>&1
  done
done
rm -rf "$OUT"/runs/*/checkpoints "$OUT"/runs/.*.partial/checkpoints
for f in "$OUT"/logs/*.log; do echo "== $f"; tr '\r' '\n' < "$f" | grep -v "warp" | grep -v "^$" | tail -2; done
tar czf "$OUT/transfer.tgz" -C "$OUT" runs logs && rm -rf "$OUT/runs" "$OUT/logs"
