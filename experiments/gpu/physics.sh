#!/usr/bin/env bash
# The expert-demonstration / standard-physics issue's GPU runs, one device call per PART, each under
# the 600 s limit (every step has its own `timeout`, so a slow one cannot cost the call's archive).
#   PART=bench    raw MJX stepping, fast vs standard physics (hopper, ant at 2048/8192/32768), then
#                 bench train for hopper fast vs standard at 2048 (CAIRL)
#   PART=bench_short  the same at 2048 and 32768 envs only, for a call of ~450 s
#   PART=bench2   humanoid's raw stepping fast vs standard, ant's bench train fast vs standard at 2048
#   PART=experts  every shipped expert in our env under the standard preset (mean and sampled actions,
#                 64 episodes each, GPU) and in Gymnasium v4 (20 episodes each, CPU processes alongside)
#   PART=ant      retrain the ant expert under the standard preset (experiments.expert, time-limited)
# Usage on the device (after `source experiments/gpu/device_setup.sh`):
#   PART=bench OUT_DIR=/tmp/o bash experiments/gpu/physics.sh; tar czf $OUT/o.tgz -C /tmp o
set -uo pipefail
O=${OUT_DIR:-/tmp/o}
mkdir -p "$O"
case "${PART:?set PART}" in
  bench)
    timeout 330 python3 -m experiments.bench envs --envs hopper,hopper@standard,ant,ant@standard \
        --num-envs 2048,8192,32768 --steps 100 --repeats 3 --json "$O/bench_envs_physics.json" 2>&1 | tee "$O/bench_envs.log"
    timeout 220 python3 -m experiments.bench train --envs hopper,hopper@standard --num-envs 2048 --algos cairl \
        --iterations 3 --repeats 2 --out "$O/bench_train_physics_hopper" 2>&1 | tee "$O/bench_train.log"
    ;;
  bench_short)  # what fits a call of ~450 s: 2048 and 32768 envs, hopper's train step at 2048
    timeout 280 python3 -m experiments.bench envs --envs hopper,hopper@standard,ant,ant@standard \
        --num-envs 2048,32768 --steps 100 --repeats 3 --json "$O/bench_envs_physics.json" 2>&1 | tee "$O/bench_envs.log"
    timeout 150 python3 -m experiments.bench train --envs hopper,hopper@standard --num-envs 2048 --algos cairl \
        --iterations 3 --repeats 2 --out "$O/bench_train_physics_hopper" 2>&1 | tee "$O/bench_train.log"
    ;;
  bench2)
    timeout 300 python3 -m experiments.bench envs --envs humanoid,humanoid@standard --num-envs 2048,8192,32768 \
        --steps 100 --repeats 3 --json "$O/bench_envs_physics_humanoid.json" 2>&1 | tee "$O/bench_envs2.log"
    timeout 250 python3 -m experiments.bench train --envs ant,ant@standard --num-envs 2048 --algos cairl \
        --iterations 3 --repeats 2 --out "$O/bench_train_physics_ant" 2>&1 | tee "$O/bench_train2.log"
    ;;
  experts)
    # Gymnasium (MuJoCo C) on the host's CPUs, one process per expert, while the GPU runs our env under
    # the standard preset (the fast preset's figures are cheap on a CPU; mean and sampled actions share
    # one compilation per expert).
    pids=()
    for e in ant humanoid hopper walker2d halfcheetah; do
      JAX_PLATFORMS=cpu timeout 560 python3 -m experiments.evaluate experts/$e.npz --physics none --gymnasium \
          --episodes 20 --out "$O/eval_gym_$e.json" > "$O/eval_gym_$e.log" 2>&1 &
      pids+=($!)
    done
    for e in ant humanoid hopper walker2d halfcheetah; do
      timeout 150 python3 -m experiments.evaluate experts/$e.npz --physics standard --episodes 64 \
          --out "$O/eval_std_$e.json" 2>&1 | tail -5
    done
    wait "${pids[@]}"
    tail -n 4 "$O"/eval_gym_*.log
    ;;
  ant)
    timeout 560 python3 -m experiments.expert --env ant --physics standard --time-budget 470 --eval-episodes 64 \
        --runs /tmp/runs --out "$O/ant_standard.npz" 2>&1 | tr '\r' '\n' | grep -v "^$" | tail -40
    cp /tmp/runs/expert-ant-*/eval.json "$O/ant_standard_eval.json" 2>/dev/null
    ;;
  *) echo "unknown PART=$PART"; exit 2 ;;
esac
ls -la "$O"
