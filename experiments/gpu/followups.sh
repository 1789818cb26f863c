#!/usr/bin/env bash
# The GPU runs still owed after the twelfth session (2026-12-16), as device calls of < 600 s
# (PART=1 to 4), each run alone on the card through experiments/gpu/fig5.sh. Every part writes
# under $OUT (f5/, logs/); the device tool returns only a few MB, so tar $OUT afterwards.
#   PART=1: slope_walker2d CAIRL with 5 seeds at the default 900 iterations. On one H200 the 5 vmapped
#           seeds reached iteration 660 in 162 s after 25 s of demo generation, so a 200 s limit stopped
#           them before evaluation (docs/results/README.md, twelfth session): this part gives it 540 s.
#   PART=2: slope_walker2d GAIL and AIRL with 5 seeds (GAIL's 900 iterations took 188 s there).
#   PART=3: crippled_ant CAIRL with 5 seeds at 2048 envs x 900 iterations (59M env steps per seed), the
#           budget at which one seed reached 53.9 against GAIL's -20.2 and AIRL's -1.5 (oracle 819.3).
#   PART=4: a Table 4 slice at the default budget, one task per call (T4_ENV, default hopper): CAIRL
#           and GAIL, 4 and 100 demos, 5 seeds (four runs of ~2 min; five vmapped slope_hopper seeds
#           took 90 s of training). Table 4 in full (5 tasks x 4 methods) takes about ten such calls.
# Usage (repo root, deps installed): OUT=out PART=1 bash experiments/gpu/followups.sh
set -u
OUT=${OUT:-out}; PART=${PART:-1}
here=$(dirname "$0")
case "$PART" in
  1) OUT=$OUT RUNS="slope_walker2d:cairl_softplus" TAG=_5seeds LIMIT=540 EXTRA="--seeds 5" bash "$here/fig5.sh" ;;
  2) OUT=$OUT RUNS="slope_walker2d:gail slope_walker2d:airl" TAG=_5seeds LIMIT=270 EXTRA="--seeds 5" \
       bash "$here/fig5.sh" ;;
  3) OUT=$OUT RUNS="crippled_ant:cairl_softplus" TAG=_2048x900_5seeds LIMIT=540 \
       EXTRA="--num-envs 2048 --iterations 900 --seeds 5" bash "$here/fig5.sh" ;;
  4) e=${T4_ENV:-hopper}; mkdir -p "$OUT/logs"
     timeout 570 python3 -m experiments.table4 --envs "$e" --algos cairl_softplus,gail --demos 4,100 --seeds 5 \
         --runs "$OUT/t4runs" --out "$OUT/table4" --tag "_gpu_$e" > "$OUT/logs/table4_$e.log" 2>&1
     rm -rf "$OUT"/t4runs/*/checkpoints "$OUT"/t4runs/.*.partial/checkpoints
     tr '\r' '\n' < "$OUT/logs/table4_$e.log" | grep -v -i warp | grep -v "^$" | tail -6 ;;
  *) echo "PART must be 1, 2, 3 or 4, got $PART" >&2; exit 2 ;;
esac
