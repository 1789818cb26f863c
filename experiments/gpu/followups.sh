#!/usr/bin/env bash
# The GPU runs still owed after the tenth session (2026-12-16), each part alone on the card under its
# own time limit (seconds; 0 skips it). Every part writes under $OUT; the device tool returns only a
# few files, so tar $OUT afterwards.
#   P7: change 7 (PPO minibatches in multiples of 128 rows), against docs/results/bench_train_seeds8_h100_1216.md
#       and bench_train_trace_h100_1216.md: hopper, 1 and 8 seeds at 2048 envs, and 1 seed at 32768.
#   PA: crippled_ant, CAIRL, 2 seeds x gradient penalty eta in {1e-4 (the default), 1e-1, 1}, 900 iterations at 512 envs
#       per lane (docs/method_notes.md, "The potential drift on crippled_ant").
#   PW: slope_walker2d AIRL at 900 iterations, the cell missing from the 900-iteration Fig. 5 row.
#   PH: AIRL on humanoid at 2048 envs (cut off while compiling on 2026-12-16).
# Usage (repo root, deps installed): OUT=out [P7=150] [PA=540] [PW=240] [PH=120] bash experiments/gpu/followups.sh
# A device call lasts at most 600 s, so split it: PA=0 in one call (P7 + PW + PH, ~510 s), then only PA
# (P7=0 PW=0 PH=0) in the next. PA's wall time is a guess: 6 lanes x 512 envs x 900 iterations.
set -u
OUT=${OUT:-out}; mkdir -p "$OUT"
P7=${P7:-150}; PA=${PA:-540}; PW=${PW:-240}; PH=${PH:-120}
if [ "$P7" != 0 ]; then
  timeout "$P7" python3 -m experiments.bench train --envs hopper --num-envs 2048 --algos cairl --seeds 1,8 \
      --iterations 3 --repeats 2 --out "$OUT/bench_change7_seeds" > "$OUT/bench_change7_seeds.log" 2>&1
  timeout "$P7" python3 -m experiments.bench train --envs hopper --num-envs 32768 --algos cairl \
      --iterations 3 --repeats 2 --out "$OUT/bench_change7_32768" > "$OUT/bench_change7_32768.log" 2>&1
fi
[ "$PA" != 0 ] && timeout "$PA" python3 -m experiments.sweep --env crippled_ant --algo cairl_softplus --seeds 2 \
    --iterations 900 --grid gp_coef=1e-4,1e-1,1 --eval-episodes 20 --json "$OUT/sweep_crippled_ant_gp.json" \
    > "$OUT/sweep_crippled_ant_gp.log" 2>&1
[ "$PW" != 0 ] && timeout "$PW" python3 -m experiments.run --env slope_walker2d --algo airl --iterations 900 \
    --out "$OUT/f5" --name slope_walker2d_airl_900 > "$OUT/f5_airl_900.log" 2>&1
[ "$PH" != 0 ] && timeout "$PH" python3 -m experiments.bench train --envs humanoid --num-envs 2048 --algos airl \
    --iterations 3 --repeats 2 --out "$OUT/bench_humanoid_airl" > "$OUT/bench_humanoid_airl.log" 2>&1
rm -rf "$OUT"/f5/*/checkpoints
for f in "$OUT"/*.log; do echo "== $f"; tr '\r' '\n' < "$f" | grep -v -i warp | grep -v "^$" | tail -8; done
