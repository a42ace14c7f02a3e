#!/usr/bin/env bash
# The final refinement of `realtime-tum` (1000 bundle-adjustment iterations on the keyframes,
# pose lr 3e-3) tried on the `tum` preset (Co-SLAM's budget), which has none: `slam run SEQ
# --preset tum` on fr1/rpy (150 frames) and fr1/xyz (37 frames) from ../shared/data, one
# thread, printing the ATE RMSE before the refinement (= the `tum` preset as it is) and after
# it, the wall clock and the refinement's seconds (docs/decisions/tum-preset-drift.md
# "The tum preset with a final refinement").
#   bash benchmarks/drift_tum_preset.sh [WORK] [LEVER...]   (default WORK: bench-out/drift-tum)
# LEVER: extra --set overrides (default: the realtime-tum refinement).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${1:-$ROOT/bench-out/drift-tum}"
shift || true
LEVER=("$@")
[ ${#LEVER[@]} -gt 0 ] || LEVER=(mapping.final_iterations=1000 mapping.pose_lr_rot=3e-3
                                  mapping.pose_lr_trans=3e-3)
DATA="$ROOT/../shared/data"
mkdir -p "$WORK"
sets=()
for s in "${LEVER[@]}"; do sets+=(--set "$s"); done
for seq in rpy_150 xyz_37; do
  [ -d "$WORK/tum_$seq" ] || slam prepare "$DATA/tum_fr1_$seq" -o "$WORK/tum_$seq" >/dev/null
  out="$WORK/$seq-refine"
  rm -rf "$out"
  start=$(date +%s)
  slam run "$WORK/tum_$seq" --preset tum -o "$out" --set system.threads=1 "${sets[@]}" \
    > "$out.log" 2>&1
  printf '%s | before %s | after %s | %s s wall | refine %s s\n' "$seq" \
    "$(grep -o 'ATE RMSE [0-9.]* cm before' "$out.log" | grep -o '[0-9.]* cm')" \
    "$(grep -o 'ATE RMSE [0-9.]* cm after' "$out.log" | grep -o '[0-9.]* cm')" \
    "$(( $(date +%s) - start ))" \
    "$(python -c "import json,sys; print(round(json.load(open(sys.argv[1]))['refine_s'], 1))" \
       "$out/timing.json" 2>/dev/null || echo '?')"
done
