#!/usr/bin/env bash
# How to lay Table 4's cells on one GPU (issue 41, "make every call count"): hopper's GAIL cell at the
# task's default shape (64 envs x 32 steps, 10 x 8 PPO steps, three discriminator rollouts), ITERS
# iterations (default 200), three ways in one call:
#   sequential  two 5-seed cells, one process after the other
#   concurrent  four 5-seed cells as separate processes at once (CUDA MPS where it runs, each with 0.9/4
#               of the GPU memory: two JAX processes at the default preallocation fail)
#   lanes       one 20-seed cell: the four cells' seeds as lanes of one vmapped program
# Each phase compiles into its own empty JAX cache, so that every phase pays its compilation as a call
# without a carried cache does (the sequential phase's second cell finds the first's programs there, as
# cells run one after another would). Throughput: env steps trained over the phase's wall seconds (start-up,
# demos and compilation included) and over its runs' training seconds (eval.json). Writes
# $OUT/throughput.json and $OUT/throughput.md.
# Usage on the device: source experiments/gpu/device_setup.sh && (nvidia-cuda-mps-control -d || true);
#   bash experiments/gpu/throughput.sh
set -uo pipefail
O=/tmp/throughput
rm -rf "$O"; mkdir -p "$O" "${OUT:-/tmp}"
CELL="--env hopper --algo gail --demos 4 --iterations ${ITERS:-200} --eval-episodes 2 --no-plots --out $O/runs"
cell() {  # cell NAME SEEDS MEM_FRACTION CACHE: one experiments.run, logged to $O/NAME.log
  XLA_PYTHON_CLIENT_MEM_FRACTION=$3 JAX_COMPILATION_CACHE_DIR=$4 timeout 500 python3 -m experiments.run $CELL \
      --seeds "$2" --seed 100 --name "$1" > "$O/$1.log" 2>&1
}
start=$(date +%s.%N)
cell seq_a 5 0.9 "$O/cache_seq"; cell seq_b 5 0.9 "$O/cache_seq"
mid1=$(date +%s.%N)
for c in a b c d; do cell "con_$c" 5 0.225 "$O/cache_con_$c" & done
wait
mid2=$(date +%s.%N)
cell lanes 20 0.9 "$O/cache_lanes"
end=$(date +%s.%N)
python3 - "$O" "$start" "$mid1" "$mid2" "$end" "${OUT:-/tmp}" <<'EOF'
import json, os, sys
o, t0, t1, t2, t3, out = sys.argv[1], *map(float, sys.argv[2:6]), sys.argv[6]
phases = {"sequential": (["seq_a", "seq_b"], t1 - t0), "concurrent": ([f"con_{c}" for c in "abcd"], t2 - t1),
          "lanes": (["lanes"], t3 - t2)}
rows = {}
for phase, (names, wall) in phases.items():
    evals = [json.load(open(os.path.join(o, "runs", n, "eval.json"))) for n in names]
    steps = sum(e["env_steps"] for e in evals)
    train = [e["train_seconds"] for e in evals]
    rows[phase] = {"cells": names, "seeds": [len(e["per_seed"]) for e in evals], "env_steps": steps, "wall_s": wall,
                   "steps_per_wall_s": steps / wall,
                   "train_seconds": train, "device": evals[0]["device"], "date": evals[0]["date"]}
json.dump(rows, open(os.path.join(out, "throughput.json"), "w"), indent=1)
lines = ["| layout | cells x seeds | env steps | wall s (compile included) | env steps / wall s | training s per cell |",
         "|---|---|---|---|---|---|"]
for phase, r in rows.items():
    lines.append(f"| {phase} | {len(r['cells'])} x {r['seeds'][0]} "
                 f"| {r['env_steps']:,} | {r['wall_s']:.1f} | {r['steps_per_wall_s']:,.0f} | "
                 f"{', '.join(f'{t:.1f}' for t in r['train_seconds'])} |")
open(os.path.join(out, "throughput.md"), "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
EOF
for f in "$O"/*.log; do echo "== $f"; tr '\r' '\n' < "$f" | grep -v "^$" | tail -2; done
