#!/usr/bin/env bash
# The learner issue's device calls: PPO on the true reward (the oracle) and CAIRL candidates at Table 3's
# rollout shape (64 envs x 32 steps = 2048 samples, 3 epochs x 5 minibatches = 15 gradient steps), each a
# separate process on the one GPU (its seeds one vmapped program), all at once. One call per PART:
#   PART=hopper   hopper, 4 demos: the oracle (5 seeds) and CAIRL+softplus as shipped, with Table 3's three
#                 discriminator rollouts, with the per-step target potential, with a 100x gradient penalty
#                 and with a 100x shaping penalty (3 seeds each); halfcheetah's and walker2d's oracles (3 seeds)
#   PART=shape    the same at 10 PPO epochs x 8 or 32 minibatches (80 or 320 gradient steps per rollout)
#   PART=methods  at 10 x 8 with three discriminator rollouts (today's default), evaluating every 100
#                 iterations: CAIRL on hopper (5 new seeds), halfcheetah, walker2d, slope_hopper; AIRL and GAIL
#                 on hopper; candidates against the swing on hopper: a 4x slower discriminator learning rate
#                 (CAIRL, 3 seeds), learning rates decayed linearly to 0 over 1200 iterations (the oracle's
#                 policy, 5 seeds; CAIRL's policy and discriminators, 3 seeds)
#   PART=full     four runs at the default's full length: CAIRL on walker2d, halfcheetah and slope_hopper, FAIRL
#                 on hopper (3 seeds each); PART=full2: hopper CAIRL with --disc-lr 1e-4 and with 5 new seeds,
#                 walker2d's oracle, hopper AIRL
#   PART=t4       Table 4 cells at the task's default (its length too, unless ITERS): ENV=hopper DEMOS=4
#                 [ALGOS="gail fairl airl cairl_softplus"] [SEEDS=5], one process per method (oracle: PPO on the
#                 true reward), seeds 100-104; the policies come back in $OUT/p_<run>.tgz. DEMOS=4,100: each method's
#                 demo counts as lanes of its one program (--grid demos=4,100, the fastest layout:
#                 docs/results/table4/throughput.md), split into a cell folder per count (experiments.split_grid)
#   PART=candidates  the learner's open candidates on hopper at the full length, 5 seeds (100-104) each: CAIRL
#                 with one log-std vector (--policy-std param), with the discriminators replaying the last 10
#                 rollouts (--disc-rollouts 10), with the pooled observation normaliser and with PPO's
#                 updates stopped at a target KL of 0.02 (--ppo-target-kl 0.02)
#   PART=custom   RUNS="name|flags;name|flags;..." (each flags string is passed to experiments.run as is); with ENV
#                 (DEMOS, T4_SEED: the runs' --seed, default 100) that task's demos are drawn once before they start,
#                 with DRAW="env:demos,env:demos,..." each of those demo sets (runs of several tasks or demo counts)
# BUDGET (s, default 430) cuts each run's training (experiments.run --time-budget); ITERS (default 1500).
# Usage on the device, after `source experiments/gpu/device_setup.sh`:
#   PART=hopper OUT_DIR=/tmp/o bash experiments/gpu/learner.sh   (writes $OUT/o.tgz: tar xzf o.tgz here)
# Four processes at a time keep one H100 busiest: nine shared it at 1.4 iterations a second each (80k env
# steps/s in all), four at 4.8 (137k env steps/s; docs/results/learner.md); a PART of more runs is slower.
set -uo pipefail
O=${OUT_DIR:-/tmp/o}
mkdir -p "$O/runs"
# Every run starts from 3 x 5 PPO steps and one discriminator rollout (the settings these calls were made
# against), whatever the task's default is now; a run's own flags, after these, override them.
case "${DEMOS:-4}" in  # a list of counts: each method's --grid demos=... (PART=t4), or DRAW's sets (custom)
  *,*) DEMO_FLAG=""; case "$PART" in t4|custom) ;; *) echo "DEMOS=$DEMOS: a list only with PART=t4 or custom"; exit 2 ;; esac ;;
  *) DEMO_FLAG="--demos ${DEMOS:-4}" ;;
esac
SHAPE="$DEMO_FLAG --num-envs 64 --unroll-length 32 --ppo-epochs 3 --ppo-minibatches 5 --disc-rollouts 1"
SHAPE+=" --iterations ${ITERS:-1500} --time-budget ${BUDGET:-430} --no-plots"
ORACLE="--algo cairl_jax.methods:ENV_REWARD --alpha 0.1"
case "${PART:?set PART}" in
  hopper)
    RUNS="hopper_oracle|--env hopper $ORACLE --seeds 5;"
    RUNS+="hopper_cairl|--env hopper --algo cairl_softplus --seeds 3;"
    RUNS+="hopper_cairl_dr3|--env hopper --algo cairl_softplus --seeds 3 --disc-rollouts 3;"
    RUNS+="hopper_cairl_step|--env hopper --algo cairl_softplus --seeds 3 --target-potential step;"
    RUNS+="hopper_cairl_gp1e-2|--env hopper --algo cairl_softplus --seeds 3 --gp-coef 1e-2;"
    RUNS+="hopper_cairl_shape1e-2|--env hopper --algo cairl_softplus --seeds 3 --shaping-coef 1e-2;"
    RUNS+="halfcheetah_oracle|--env halfcheetah $ORACLE --seeds 3;"
    RUNS+="walker2d_oracle|--env walker2d $ORACLE --seeds 3"
    ;;
  shape)
    S10x8="--ppo-epochs 10 --ppo-minibatches 8"; S10x32="--ppo-epochs 10 --ppo-minibatches 32"
    RUNS="hopper_oracle_e10m8|--env hopper $ORACLE --seeds 5 $S10x8;"
    RUNS+="hopper_oracle_e10m32|--env hopper $ORACLE --seeds 5 $S10x32;"
    RUNS+="hopper_cairl_e10m8|--env hopper --algo cairl_softplus --seeds 3 $S10x8;"
    RUNS+="hopper_cairl_e10m8_dr3|--env hopper --algo cairl_softplus --seeds 3 $S10x8 --disc-rollouts 3;"
    RUNS+="hopper_cairl_e10m32|--env hopper --algo cairl_softplus --seeds 3 $S10x32;"
    RUNS+="halfcheetah_oracle_e10m8|--env halfcheetah $ORACLE --seeds 3 $S10x8;"
    RUNS+="walker2d_oracle_e10m8|--env walker2d $ORACLE --seeds 3 $S10x8;"
    RUNS+="walker2d_oracle_e10m32|--env walker2d $ORACLE --seeds 3 $S10x32"
    ;;
  methods)
    C="--ppo-epochs 10 --ppo-minibatches 8 --disc-rollouts 3 --eval-every 100"
    RUNS="hopper_cairl_e10m8_dr3_s100|--env hopper --algo cairl_softplus --seeds 5 --seed 100 $C;"
    RUNS+="hopper_airl_e10m8_dr3|--env hopper --algo airl --seeds 3 $C;"
    RUNS+="hopper_gail_e10m8_dr3|--env hopper --algo gail --seeds 3 $C;"
    RUNS+="halfcheetah_cairl_e10m8_dr3|--env halfcheetah --algo cairl_softplus --seeds 3 $C;"
    RUNS+="walker2d_cairl_e10m8_dr3|--env walker2d --algo cairl_softplus --seeds 3 $C;"
    RUNS+="slope_hopper_cairl_e10m8_dr3|--env slope_hopper --algo cairl_softplus --seeds 3 $C;"
    RUNS+="hopper_cairl_disclr1e-4|--env hopper --algo cairl_softplus --seeds 3 $C --disc-lr 1e-4;"
    RUNS+="hopper_oracle_lrdecay|--env hopper $ORACLE --seeds 5 $C --lr-decay policy --iterations 1200;"
    RUNS+="hopper_cairl_lrdecay|--env hopper --algo cairl_softplus --seeds 3 $C --lr-decay all --iterations 1200"
    ;;
  full)  # four runs to the task's full default length (BUDGET=450: at four a card, ~4.8 hopper iterations a second)
    C="--ppo-epochs 10 --ppo-minibatches 8 --disc-rollouts 3 --eval-every 100"
    RUNS="walker2d_cairl_full|--env walker2d --algo cairl_softplus --seeds 3 $C;"
    RUNS+="halfcheetah_cairl_full|--env halfcheetah --algo cairl_softplus --seeds 3 $C --iterations 900;"
    RUNS+="slope_hopper_cairl_full|--env slope_hopper --algo cairl_softplus --seeds 3 $C;"
    RUNS+="hopper_fairl_full|--env hopper --algo fairl --seeds 3 $C"
    ;;
  full2)
    C="--ppo-epochs 10 --ppo-minibatches 8 --disc-rollouts 3 --eval-every 100"
    RUNS="hopper_cairl_disclr1e-4_full|--env hopper --algo cairl_softplus --seeds 3 $C --disc-lr 1e-4;"
    RUNS+="hopper_cairl_s100_full|--env hopper --algo cairl_softplus --seeds 5 --seed 100 $C;"
    RUNS+="walker2d_oracle_full|--env walker2d $ORACLE --seeds 3 $C;"
    RUNS+="hopper_airl_full|--env hopper --algo airl --seeds 3 $C"
    ;;
  t4)  # the task's own default shape, not SHAPE's: each run's flags below override it
    T4_SEED=${T4_SEED:-100}  # Table 4's seeds are 100-104
    C="--ppo-epochs 10 --ppo-minibatches 8 --disc-rollouts 3 --eval-every 100 --seeds ${SEEDS:-5} --seed $T4_SEED"
    # the task's default length (halfcheetah 900) unless ITERS says otherwise
    C+=" --iterations ${ITERS:-$(python3 -c "from cairl_jax.tasks import env_defaults; print(env_defaults('${ENV:?set ENV}')['iterations'])")}"
    RUNS=""
    for a in ${ALGOS:-gail fairl airl cairl_softplus}; do
      algo=$a; [ "$a" = oracle ] && algo="cairl_jax.methods:ENV_REWARD --alpha 0.1"
      case "${DEMOS:-4}" in
        *,*) if [ "$a" = oracle ]; then  # PPO on the true reward learns from no demos: one cell
               RUNS+="${ENV:?set ENV}_oracle_d${DEMOS%%,*}_t4|--env $ENV --algo $algo $C --demos ${DEMOS%%,*};"
             else RUNS+="${ENV:?set ENV}_${a}_t4|--env $ENV --algo $algo $C --grid demos=$DEMOS;"; fi ;;
        *) RUNS+="${ENV:?set ENV}_${a}_d${DEMOS:-4}_t4|--env $ENV --algo $algo $C;" ;;
      esac
    done
    RUNS=${RUNS%;}
    ;;
  candidates)  # the learner's open candidates at the default's full length, Table 4's seeds (100-104)
    C="--ppo-epochs 10 --ppo-minibatches 8 --disc-rollouts 3 --eval-every 100 --seeds 5 --seed 100"
    RUNS="hopper_cairl_paramstd|--env hopper --algo cairl_softplus $C --policy-std param;"
    RUNS+="hopper_cairl_replay10|--env hopper --algo cairl_softplus $C --disc-rollouts 10;"
    RUNS+="hopper_cairl_pooled|--env hopper --algo cairl_softplus $C --obs-norm pooled;"
    RUNS+="hopper_cairl_targetkl0.02|--env hopper --algo cairl_softplus $C --ppo-target-kl 0.02"
    ;;
  custom) RUNS=${RUNS:?set RUNS} ;;  # with ENV (and DEMOS, T4_SEED: the runs' --seed), its demos are drawn first
  *) echo "unknown PART=$PART"; exit 2 ;;
esac
# One process draws the cells' demos (into the demo cache, with experiments.run's key 10_000 + seed) before
# they start: four processes that each drew their own, with the same key, got four demo sets on halfcheetah
# (returns 3708-3766 on one H100).
if [ -z "${DRAW:-}" ] && [ -n "${ENV:-}" ]; then  # ENV's demo sets, one per count of DEMOS
  counts=${DEMOS:-4}; DRAW=""
  for n in ${counts//,/ }; do DRAW+="$ENV:$n,"; done; DRAW=${DRAW%,}
fi
DRAW=${DRAW:-}
for pair in ${DRAW//,/ }; do
  python3 -c "import jax, sys; from cairl_jax import experts, tasks
experts.expert_demos(tasks.env_defaults(sys.argv[1])['source'], jax.random.PRNGKey(10_000 + int(sys.argv[3])),
                     int(sys.argv[2]), demo_actions='mean', physics='fast')" "${pair%%:*}" "${pair##*:}" "${T4_SEED:-100}"
done
IFS=';' read -ra specs <<< "$RUNS"
n=${#specs[@]}
frac=$(python3 -c "print(round(0.9 / $n, 3))")
pids=()
# A cell that an earlier call on this warm machine left in $O/runs goes on from its checkpoint: a finished
# run cut by BUDGET trains on to its length, an interrupted one (.partial) resumes, a complete one is skipped.
# A warm machine keeps /tmp for 30 s after a call: sent again at once, the same command finishes its cells.
left_iterations() {  # prints how many iterations the finished run in $1 has still to train (0: complete)
  python3 -c "import json,sys; d=sys.argv[1]; e=json.load(open(d+'/eval.json')); c=json.load(open(d+'/config.json'))
print(c['args']['iterations'] - e['iterations_done'])" "$1"
}
for spec in "${specs[@]}"; do
  name=${spec%%|*}; flags=${spec#*|}
  if [ -f "$O/runs/$name/eval.json" ]; then
    if [ "$(left_iterations "$O/runs/$name")" -le 0 ]; then echo "$name: complete, skipped"; continue; fi
    how=(--resume "$O/runs/$name" --force --time-budget "${BUDGET:-430}")
  elif [ -d "$O/runs/.$name.partial/checkpoints" ]; then
    how=(--resume "$O/runs/.$name.partial" --force --time-budget "${BUDGET:-430}")
  else
    rm -rf "$O/runs/$name"_demos*  # a demos grid's cells of an earlier call: made anew once it finishes
    shape=$SHAPE; case "$flags" in *"--grid demos="*) shape=${SHAPE#"$DEMO_FLAG"} ;; esac  # the grid sets the demos
    # shellcheck disable=SC2206
    how=($shape $flags --eval-episodes 20 --out "$O/runs" --name "$name" --overwrite)
  fi
  XLA_PYTHON_CLIENT_MEM_FRACTION=$frac timeout "${RUN_TIMEOUT:-560}" python3 -m experiments.run "${how[@]}" \
      >> "$O/$name.log" 2>&1 &
  pids+=($!)
done
wait "${pids[@]}"
# A run of --grid demos=... becomes a cell folder per demo count (<name>_demos<N>, made anew each call).
cells_of() {  # the folders a spec's policies come back from: its split cells, or the run itself
  case "$1" in *"--grid demos="*) ls -d "runs/${1%%|*}"_demos* 2>/dev/null ;; *) echo "runs/${1%%|*}" ;; esac
}
for spec in "${specs[@]}"; do
  name=${spec%%|*}
  case "$spec" in *"--grid demos="*)
    if [ -f "$O/runs/$name/eval.json" ]; then
      rm -rf "$O/runs/$name"_demos*; python3 -m experiments.split_grid "$O/runs/$name" >> "$O/$name.log" 2>&1
    fi ;;
  esac
done
for spec in "${specs[@]}"; do
  name=${spec%%|*}; echo "== $name"; tr '\r' '\n' < "$O/$name.log" | grep -v "^$" | tail -4
done
# What comes back is a few files of at most 16 MiB: one archive of each run's small files and the logs
# (1-2 MB for ten runs; the policies, rewards, checkpoints and metrics.jsonl stay on the device).
(cd "$O" && find runs \( -name eval.json -o -name config.json -o -name evals.jsonl -o -name metrics.csv \
    -o -name report.md \) | tar czf "${OUT:-/tmp}/o.tgz" -T - ./*.log)
# Table 4's policies, for their Gymnasium v4 scores back here (about 0.56 MB a seed): an archive per run of this
# call, p_<name>.tgz (cells an earlier call left on the warm machine, or ten lanes of four methods in one archive,
# would take it past the 16 MiB a file returns).
if [ "$PART" = t4 ] || [ -n "${KEEP_POLICIES:-}" ]; then
  rm -f "${OUT:-/tmp}"/p_*.tgz
  # a cell that failed or was cut before it finished has only runs/.<name>.partial, whose checkpoints stay here
  for spec in "${specs[@]}"; do
    (cd "$O" && for d in $(cells_of "$spec"); do if [ -d "$d" ]; then find "$d" -name 'policy*.npz'; fi; done \
        | tar czf "${OUT:-/tmp}/p_${spec%%|*}.tgz" -T -)
  done
fi
