#!/usr/bin/env bash
# The GPU runs still owed after the eleventh session (2026-12-16), as device calls of < 600 s
# (PART=1 to 5), each run alone on the card through experiments/gpu/fig5.sh. Every part writes
# under $OUT (f5/, logs/); the device tool returns only a few MB, so tar $OUT afterwards.
#   PART=1: crippled_ant at 4x the envs (2048 per seed, 900 iterations = 59M env steps), CAIRL, GAIL
#           and AIRL, 1 seed each (~130 s each: a 4-lane, 512-env, 900-iteration sweep took 128 s).
#           Why: at 4.9M-14.7M steps no method learnt crippled_ant, while the ant expert took 72M
#           steps of PPO on the true reward and, unadapted, still moves 16.3 in crippled_ant
#           (docs/results/README.md, eleventh session; zeroshot_cpu.md).
#   PART=2: slope_walker2d, CAIRL and GAIL with 5 seeds at the default 900 iterations (one seed: 156 s
#           and 151 s; five vmapped seeds of slope_hopper took 1.09x one seed's time).
#   PART=3: slope_walker2d AIRL with 5 seeds, and crippled_ant with 5 seeds for whichever method
#           PART=1 shows learning (set RUNS3, e.g. RUNS3=crippled_ant:cairl_softplus); then the
#           humanoid cell missing from issue 6's grid (CAIRL at 8192 envs).
#   PART=4: a Table 4 slice at the default budget, one task per call (T4_ENV, default hopper): CAIRL
#           and GAIL, 4 and 100 demos, 5 seeds (four runs of ~2 min; five vmapped slope_hopper seeds
#           took 90 s of training). Table 4 in full (5 tasks x 4 methods) takes about ten such calls.
#   PART=5: the oracle of PART=1 (PPO on crippled_ant's own reward, at the imitation runs' PPO settings
#           and PART=1's 2048 envs x 900 iterations), and every shipped expert's return on the GPU
#           (256 episodes through experiments.demos, the file left in /tmp).
# Usage (repo root, deps installed): OUT=out PART=1 bash experiments/gpu/followups.sh
set -u
OUT=${OUT:-out}; PART=${PART:-1}
here=$(dirname "$0")
case "$PART" in
  1) OUT=$OUT RUNS="crippled_ant:cairl_softplus crippled_ant:gail crippled_ant:airl" TAG=_2048x900 LIMIT=180 \
       EXTRA="--num-envs 2048 --iterations 900" bash "$here/fig5.sh" ;;
  2) OUT=$OUT RUNS="slope_walker2d:cairl_softplus slope_walker2d:gail" TAG=_5seeds LIMIT=270 \
       EXTRA="--seeds 5" bash "$here/fig5.sh" ;;
  3) OUT=$OUT RUNS="slope_walker2d:airl ${RUNS3:-}" TAG=_5seeds LIMIT=230 EXTRA="--seeds 5" bash "$here/fig5.sh"
     timeout 150 python3 -m experiments.bench train --envs humanoid --num-envs 8192 --algos cairl --iterations 3 \
         --repeats 2 --out "$OUT/bench_humanoid_8192" > "$OUT/logs/bench_humanoid_8192.log" 2>&1 ;;
  5) mkdir -p "$OUT/logs"
     timeout 240 python3 -m experiments.expert --env crippled_ant --num-envs 2048 --iterations 900 --ppo-epochs 3 \
         --ppo-minibatches 5 --lr 1e-4 --eval-episodes 20 --no-plots --out /tmp/oracle_crippled_ant.npz \
         --runs "$OUT/oracle" > "$OUT/logs/oracle_crippled_ant.log" 2>&1
     rm -rf "$OUT"/oracle/*/checkpoints
     for e in hopper walker2d halfcheetah ant humanoid; do
       timeout 60 python3 -m experiments.demos --env $e --n 256 --out /tmp/expert_eval_$e.npz --overwrite 2>&1 \
           | tail -1 | tee -a "$OUT/logs/expert_returns.log"
     done ;;
  4) e=${T4_ENV:-hopper}; mkdir -p "$OUT/logs"
     timeout 570 python3 -m experiments.table4 --envs "$e" --algos cairl_softplus,gail --demos 4,100 --seeds 5 \
         --runs "$OUT/t4runs" --out "$OUT/table4" --tag "_gpu_$e" > "$OUT/logs/table4_$e.log" 2>&1
     rm -rf "$OUT"/t4runs/*/checkpoints "$OUT"/t4runs/.*.partial/checkpoints
     tr '\r' '\n' < "$OUT/logs/table4_$e.log" | grep -v -i warp | grep -v "^$" | tail -6 ;;
  *) echo "PART must be 1, 2, 3, 4 or 5, got $PART" >&2; exit 2 ;;
esac
