#!/usr/bin/env bash
# The multi-goal Ant (Fig. 3 / Fig. 7, App. C.1; the issue on multi-modality), one device call per PART.
# PART=train alone needs no expert of ours: without gpu_runs/multigoal_ant/multigoal_ant-n2000.npz it trains
# from the default demos, the shipped ant expert steered east and turned onto the four goals.
#   PART=experts_a  the uni-modal experts of goals 0..3 (E, W, N, S), seed 0: four `experiments.expert
#                   --env multigoal_ant --goal G` runs side by side on the one GPU (each a quarter of it,
#                   --time-budget BUDGET, default 400 s), written to gpu_runs/multigoal_ant/
#   PART=experts_b  the same for seed 1 (the paper's 8 experts: 2 per goal)
#   PART=demos      2000 episodes merged evenly from every expert in gpu_runs/multigoal_ant/ (mean actions,
#                   refused unless each goal ends >= 10% of them) -> gpu_runs/multigoal_ant/multigoal_ant-n2000.npz
#   PART=train      CAIRL (softplus) and AIRL (ALGOS, default "cairl_softplus airl"), SEEDS seeds (default 3) x
#                   NUM_ENVS envs (2048) each, ITERS iterations (1500: the Ant learns to walk from scratch) cut
#                   by --time-budget BUDGET (default 220), from the merged goal experts' demos where PART=demos made them, else the default demos;
#                   EXTRA adds flags to every run (e.g. EXTRA="--bc-warm-start 200", or
#                   EXTRA="--env-param observation=full": policy and reward see the whole state), TAG a suffix to its name
#   PART=bc         behavioural cloning alone, SEEDS seeds, up to 5000 iterations cut by BUDGET (default 220), EXTRA and
#                   TAG as for train: the reference that tells whether the demos can be cloned into walking at all
# Usage on the device (after `source experiments/gpu/device_setup.sh`), carrying `gpu_runs` when it exists:
#   PART=experts_a OUT_DIR=/tmp/o bash experiments/gpu/multigoal_ant.sh
# Back here: `tar xzf o/gpu_runs_multigoal_ant.tgz` in the repo root (the next call carries gpu_runs; PART=train
# then uses its demo file, as `python -m experiments.run --env multigoal_ant --demos-file FILE` does).
set -uo pipefail
O=${OUT_DIR:-/tmp/o}
D=gpu_runs/multigoal_ant
mkdir -p "$O" "$D"
experts() {  # seed: four experts at once, each with a fifth of the GPU's memory
  local pids=()
  for g in 0 1 2 3; do
    XLA_PYTHON_CLIENT_MEM_FRACTION=0.2 timeout 560 python3 -m experiments.expert --env multigoal_ant --goal $g \
        --seed "$1" --time-budget "${BUDGET:-400}" --eval-episodes 64 --runs /tmp/runs --no-plots --overwrite \
        --out "$D/multigoal_ant-goal$g-seed$1.npz" > "$O/expert_goal$g-seed$1.log" 2>&1 &
    pids+=($!)
  done
  wait "${pids[@]}"
  for g in 0 1 2 3; do tr '\r' '\n' < "$O/expert_goal$g-seed$1.log" | grep -v "^$" | tail -3; done
}
case "${PART:?set PART}" in
  experts_a) experts 0 ;;
  experts_b) experts 1 ;;
  demos)
    args=()
    for f in "$D"/multigoal_ant-goal*-seed*.npz; do args+=(--expert "$f"); done
    e=$(( ${#args[@]} / 2 ))  # experts found (two words each)
    n=$(( 2000 / e * e ))     # split evenly over them
    timeout 560 python3 -m experiments.demos --env multigoal_ant --n "$n" "${args[@]}" --overwrite \
        --out "$D/multigoal_ant-n2000.npz" 2>&1 | tail -20
    ;;
  train)
    demos=()
    [ -f "$D/multigoal_ant-n2000.npz" ] && demos=(--demos-file "$D/multigoal_ant-n2000.npz")
    for algo in ${ALGOS:-cairl_softplus airl}; do
      timeout "${RUN_TIMEOUT:-275}" python3 -m experiments.run --env multigoal_ant --algo $algo --seeds "${SEEDS:-3}" "${demos[@]}" \
          --num-envs "${NUM_ENVS:-2048}" --iterations "${ITERS:-1500}" --eval-episodes 100 \
          --time-budget "${BUDGET:-220}" --out "$D/runs" --name "$algo${TAG:-}" --overwrite ${EXTRA:-} \
          2>&1 | tr '\r' '\n' | grep -v "^$" | tail -6
    done
    find "$D/runs" -name checkpoints -type d -prune -exec rm -rf {} +
    ;;
  bc)
    timeout "${RUN_TIMEOUT:-275}" python3 -m experiments.run --env multigoal_ant --algo bc --seeds "${SEEDS:-3}" \
        --num-envs "${NUM_ENVS:-2048}" --iterations 5000 --eval-episodes 100 --time-budget "${BUDGET:-220}" \
        --out "$D/runs" --name "bc${TAG:-}" --overwrite ${EXTRA:-} 2>&1 | tr '\r' '\n' | grep -v "^$" | tail -4
    find "$D/runs" -name checkpoints -type d -prune -exec rm -rf {} +
    ;;
  *) echo "unknown PART=$PART"; exit 2 ;;
esac
# one archive: a copy of the run directories is too deep to come back from the device. metrics.jsonl is left
# out (metrics.csv holds the same numbers): with it, four Ant runs are too big to come back in one call
tar czf "$O/gpu_runs_multigoal_ant.tgz" --exclude=metrics.jsonl "$D"
ls -la "$O" "$D"
