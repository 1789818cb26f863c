#!/usr/bin/env bash
# One-GPU benchmark session (issues 3 and 6), each part alone on the card, each under its own
# time limit; every part writes its JSON after each row, so a part cut short keeps what it finished.
#   1. `bench train`: CAIRL on hopper, ant, humanoid x N in {2048, 8192, 32768}, with the acting stage timed alone;
#   2. `bench train`: GAIL and AIRL on the same grid, then 8 vmapped seeds of CAIRL on hopper at 2048 envs;
#   3. `bench envs`: raw stepping, ours and brax's, N in {256, 2048, 8192, 32768};
#   4. `bench brax-ppo`: brax's own PPO on brax's hopper, 2048 envs, 5M steps (limit TB, default 0: skipped);
#   5. a `jax.profiler` trace of one CAIRL train call, hopper at 32768 envs, packed into $OUT/trace.tgz
#      (limit TP, default 0: skipped; the device tool returns only a few files, hence the archive).
# Part 1's --stages also times each stage of the train step (act, reward update, policy update) alone.
# Run 2026-12-12 on one H100: each part reached only hopper (and brax's hopper) inside its limit
# (docs/results/bench_train_*_h100.md); for ant and humanoid run it with ENVS=ant or ENVS=humanoid.
# Usage (repo root, deps installed): OUT=out [ENVS=hopper,ant,humanoid] [RAW_ENVS=...] [T1=..] bash experiments/gpu/bench.sh
# A part whose time limit (T1, T2, TS, T3, TB) is 0 is skipped.
set -u
OUT=${OUT:-out}; mkdir -p "$OUT"
T1=${T1:-190}; T2=${T2:-140}; TS=${TS:-80}; T3=${T3:-140}; TB=${TB:-0}; TP=${TP:-0}; ENVS=${ENVS:-hopper,ant,humanoid}
RAW_ENVS=${RAW_ENVS:-hopper,brax:hopper,ant,brax:ant,slope_hopper,crippled_ant}
[ "$T1" != 0 ] && timeout "$T1" python3 -m experiments.bench train --envs "$ENVS" --num-envs 2048,8192,32768 --algos cairl \
    --iterations 3 --repeats 2 --stages --out "$OUT/bench_train_cairl" > "$OUT/bench_train_cairl.log" 2>&1
[ "$T2" != 0 ] && timeout "$T2" python3 -m experiments.bench train --envs "$ENVS" --num-envs 2048,32768 --algos gail,airl \
    --iterations 3 --repeats 2 --out "$OUT/bench_train_baselines" > "$OUT/bench_train_baselines.log" 2>&1
[ "$TS" != 0 ] && timeout "$TS" python3 -m experiments.bench train --envs hopper --num-envs 2048 --algos cairl --seeds 1,8 \
    --iterations 3 --repeats 2 --out "$OUT/bench_train_seeds" > "$OUT/bench_train_seeds.log" 2>&1
[ "$T3" != 0 ] && timeout "$T3" python3 -m experiments.bench envs --envs "$RAW_ENVS" \
    --num-envs 256,2048,8192,32768 --repeats 3 --json "$OUT/bench_envs.json" > "$OUT/bench_envs.log" 2>&1
[ "$TB" != 0 ] && timeout "$TB" python3 -m experiments.bench brax-ppo --env hopper --num-envs 2048 --timesteps 5000000 \
    --json "$OUT/bench_brax_ppo.json" > "$OUT/bench_brax_ppo.log" 2>&1
if [ "$TP" != 0 ]; then
  timeout "$TP" python3 -m experiments.bench train --envs hopper --num-envs 32768 --algos cairl --iterations 3 \
      --repeats 1 --trace /tmp/trace --out "$OUT/bench_trace" > "$OUT/bench_trace.log" 2>&1
  tar czf "$OUT/trace.tgz" -C /tmp trace
fi
for f in "$OUT"/*.log; do echo "== $f"; grep -v "warp" "$f" | grep -v "^$" | tail -40; done
