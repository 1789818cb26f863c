#!/usr/bin/env bash
# Fig. 5 over the paper's range of each transfer task's parameter, every value x seed one lane of a
# single compiled program per method (`experiments.sweep --grid theta=...` / `k=...`: the env takes the
# value as data). One device call per PART, each under 600 s (every sweep has its own `timeout`).
#   PART=slope_hopper    theta in {1, 5, 10, 15} degrees, CAIRL+softplus and GAIL, 3 seeds each
#   PART=slope_walker2d  the same on slope_walker2d
#   PART=crippled_ant    k in {0.01, 0.25, 0.5, 0.75, 1}, CAIRL+softplus and GAIL, 2 seeds each
# Usage on the device (after `source experiments/gpu/device_setup.sh`):
#   PART=slope_hopper OUT_DIR=/tmp/o bash experiments/gpu/fig5_params.sh; tar czf $OUT/o.tgz -C /tmp o
# Not run yet (2026-12-17: no device could be started). ALGOS, SEEDS and ITERS override the defaults.
set -uo pipefail
O=${OUT_DIR:-/tmp/o}
mkdir -p "$O"
case "${PART:?set PART}" in
  slope_hopper|slope_walker2d) GRID="theta=1,5,10,15"; SEEDS=${SEEDS:-3} ;;
  crippled_ant) GRID="k=0.01,0.25,0.5,0.75,1"; SEEDS=${SEEDS:-2} ;;
  *) echo "unknown PART=$PART"; exit 2 ;;
esac
timeout 560 python3 -m experiments.sweep --env "$PART" --algo "${ALGOS:-cairl_softplus,gail}" --seeds "$SEEDS" \
    --grid "$GRID" ${ITERS:+--iterations $ITERS} --eval-episodes 20 --json "$O/fig5_params_$PART.json" 2>&1 \
    | tr '\r' '\n' | grep -v "it  " | grep -v "^$" | tail -20
ls -la "$O"
