#!/usr/bin/env bash
# The refinement and front-end levers on TUM drift (docs/decisions/refinement-levers.md
# "Drift: the refinement levers"):
# `slam run SEQ --realtime --offline` on fr1/xyz (37 frames) and fr1/rpy (150 frames) from
# ../shared/data, one thread, each lever as --set overrides on the preset, printing the ATE
# RMSE before and after the final refinement and the frame rate.
#   bash benchmarks/drift_refinement.sh [WORK]          (default WORK: bench-out/drift)
# The levers are written against the realtime-tum preset as it was before this study
# (20 front-end iterations, pose lr 1e-3, 300 refinement iterations), so "base" sets those.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${1:-$ROOT/bench-out/drift}"
DATA="$ROOT/../shared/data"
mkdir -p "$WORK"
OLD=(tracking.frontend_iterations=20 mapping.pose_lr_rot=1e-3 mapping.pose_lr_trans=1e-3
     mapping.final_iterations=300)
run() {  # sequence name overrides...
  local seq=$1 name=$2; shift 2
  local out="$WORK/$seq-$name" sets=()
  for s in "${OLD[@]}" "$@"; do sets+=(--set "$s"); done
  rm -rf "$out"
  slam run "$WORK/tum_$seq" --realtime --offline -o "$out" --set system.threads=1 \
    "${sets[@]}" > "$out.log" 2>&1
  printf '%s %s | %s | %s | %s\n' "$seq" "$name" \
    "$(grep -o 'ATE RMSE [0-9.]* cm before' "$out.log" | grep -o '[0-9.]* cm')" \
    "$(grep -o 'ATE RMSE [0-9.]* cm after' "$out.log" | grep -o '[0-9.]* cm')" \
    "$(grep -o '[0-9.]* fps' "$out.log" | tail -1)"
}
for seq in xyz_37 rpy_150; do
  [ -d "$WORK/tum_$seq" ] || slam prepare "$DATA/tum_fr1_$seq" -o "$WORK/tum_$seq" >/dev/null
  run "$seq" base
  run "$seq" norefine mapping.final_iterations=0
  run "$seq" poselr3e-4 mapping.pose_lr_rot=3e-4 mapping.pose_lr_trans=3e-4
  run "$seq" poselr3e-3 mapping.pose_lr_rot=3e-3 mapping.pose_lr_trans=3e-3
  run "$seq" poselr1e-2 mapping.pose_lr_rot=1e-2 mapping.pose_lr_trans=1e-2
  run "$seq" refine1000 mapping.final_iterations=1000
  run "$seq" poselr3e-3-r1000 mapping.pose_lr_rot=3e-3 mapping.pose_lr_trans=3e-3 \
    mapping.final_iterations=1000
  run "$seq" poselr1e-2-r1000 mapping.pose_lr_rot=1e-2 mapping.pose_lr_trans=1e-2 \
    mapping.final_iterations=1000
  run "$seq" kf2 mapping.keyframe_every=2
  run "$seq" map2 mapping.map_every=2
  run "$seq" it40 tracking.frontend_iterations=40
  run "$seq" it80 tracking.frontend_iterations=80
  run "$seq" dmax3 tracking.frontend_depth_max=3.0
  run "$seq" it40-lr3e-3 tracking.frontend_iterations=40 mapping.pose_lr_rot=3e-3 \
    mapping.pose_lr_trans=3e-3
  run "$seq" it40-lr3e-3-r1000 tracking.frontend_iterations=40 mapping.pose_lr_rot=3e-3 \
    mapping.pose_lr_trans=3e-3 mapping.final_iterations=1000   # = the realtime-tum preset now
done
