#!/usr/bin/env bash
# The snapshot figures of docs/BEYOND.md: one corner the paper fails and extended passes (Fig. 8,
# phi_1 = 90 deg, ell_0 = 1 m, 2 eta = 0.40 m, seed 0) and the second corner of Fig. 9 (M = 2,
# 2 eta = 0.40 m, seed 0) where the extended method without DETOUR gets stuck and with it passes.
#
#   scripts/beyond_snapshots.sh [OUT]   (default OUT = docs/results/beyond)
#
# Writes OUT/{corner_paper,corner_extended,corner2_nodetour,corner2_extended}/ with the run's
# metrics.json and snapshots.png (the trajectory and time series stay in a temporary folder).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
OUT=${1:-"$ROOT/docs/results/beyond"}
EXP="$ROOT/scripts/experiment.sh"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

# one NAME WORLD STEPS WINDOW: run WORLD, keep metrics.json and the snapshots at STEPS
one() {
  local name=$1 world=$2 steps=$3 window=$4
  # shellcheck disable=SC2086  # STEPS and WINDOW are lists of numbers
  "$EXP" run --world "$world" --out "$TMP/$name" --quiet >/dev/null 2>"$TMP/$name.err" \
    || { cat "$TMP/$name.err" >&2; exit 1; }
  "$EXP" plot --run "$TMP/$name" --out "$TMP/$name/plots" --steps $steps --window $window \
    >/dev/null
  mkdir -p "$OUT/$name"
  cp "$TMP/$name/metrics.json" "$OUT/$name/metrics.json"
  cp "$TMP/$name/plots/snapshots.png" "$OUT/$name/snapshots.png"
  python3 -c "import json,sys; m=json.load(open(sys.argv[1])); print(sys.argv[2], m['method'], \
m['outcome'], m['steps'], 'steps', 'violations', sum(m['violations'].values()))" \
    "$OUT/$name/metrics.json" "$name"
}

"$EXP" world --study fig8 --case phi90_l0-1 --width 0.40 --seed 0 --out "$TMP/c1_paper.yaml" \
  2>/dev/null
"$EXP" world --study fig8 --case phi90_l0-1 --width 0.40 --seed 0 --method extended \
  --out "$TMP/c1_ext.yaml" 2>/dev/null
one corner_paper "$TMP/c1_paper.yaml" "0 800 1400 2000 -1" "-1 3 -1.2 2"
one corner_extended "$TMP/c1_ext.yaml" "0 600 1000 1400 1800 -1" "-1 3 -1.2 2"

"$EXP" world --study fig9 --case M2 --width 0.40 --seed 0 --method extended \
  --out "$TMP/c2_ext.yaml" 2>/dev/null
# the extended method without DETOUR: the same world with the other terms listed
cp "$TMP/c2_ext.yaml" "$TMP/c2_nodetour.yaml"
echo "extended_terms: [slide, close, compact, margin, turn]" >> "$TMP/c2_nodetour.yaml"
one corner2_nodetour "$TMP/c2_nodetour.yaml" "1000 1500 2000 -1" "-0.5 3.5 -0.8 2.5"
one corner2_extended "$TMP/c2_ext.yaml" "1000 1500 2000 2500 3000 -1" "-0.5 3.5 -0.8 2.5"
