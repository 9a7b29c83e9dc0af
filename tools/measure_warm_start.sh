#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
# Warm start measurement: tune on the ideal Hummingbird (no rotor limits, no motor lag: the MPC's
# own model), then on the full-fidelity Hummingbird (config/vehicles/hummingbird.yaml: rotor
# limits, rotor drag, 5 ms motor lag) from a cold start and from the ideal run's probabilities
# (--init-from, softening SOFTENING), each seed. Prints iterations, best and learned cost per run.
# Usage: sh tools/measure_warm_start.sh [OUT] [LEARNING_RATE] [SOFTENING] [SEEDS]
# (defaults: runs/warm_start, the paper's 0.01, 0.5, "0 1 2 3")
set -e
OUT=${1:-runs/warm_start}
LR=${2:-0.01}
SOFT=${3:-0.5}
SEEDS=${4:-0 1 2 3}
QM=${QUAD_MPC:-quad-mpc}
mkdir -p "$OUT"
grep -v '^ *rotor\.\|^ *motor\.' config/vehicles/hummingbird.yaml \
  | sed 's/vehicle.name: hummingbird/vehicle.name: hummingbird_ideal/' > "$OUT/ideal_hummingbird.yaml"
T="tune --learning-rate $LR --max-iterations 5000 --no-plots --quiet --overwrite"
$QM $T --vehicle "$OUT/ideal_hummingbird.yaml" --out "$OUT/ideal" > "$OUT/ideal.json"
for s in $SEEDS; do
  $QM $T --vehicle hummingbird --seed $s --out "$OUT/cold$s" > "$OUT/cold$s.json"
  $QM $T --vehicle hummingbird --seed $s --out "$OUT/warm$s" --init-from "$OUT/ideal" --init-softening "$SOFT" > "$OUT/warm$s.json"
done
for f in "$OUT"/*.json; do
  python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(sys.argv[1], d['iterations'], d['best_cost'], d['learned_cost'])" "$f"
done
