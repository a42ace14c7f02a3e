#!/usr/bin/env bash
# Issue 13's levers on the current `--realtime` presets, each alone and combined, beside
# Open3D's frame-to-frame odometry on the same frames, on every sequence of ../shared/data
# (TUM fr1/xyz 37, fr1/rpy 150; Replica office0 rendered along its real camera path, 250
# frames at 320x181) and on the noisy synthetic warehouse (100 frames), one thread a run
# (docs/decisions/levers-on-current-presets.md "Drift: the levers on the current presets"):
#   bash benchmarks/drift_levers.sh [WORK]   (default WORK: bench-out/drift-levers)
# Prints levers.py's table per case into WORK/CASE.log.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${1:-$ROOT/bench-out/drift-levers}"
DATA="$ROOT/../shared/data"
mkdir -p "$WORK"
LEVERS=(--lever preset --lever render --lever sdf --lever sdf+render --lever loops
        --lever ba+cur --lever cur)
OFFICE="$WORK/office0_250_320x181"
[ -f "$OFFICE/sequence.json" ] || slam prepare "$DATA/replica_office0_4frames/office0_mesh.ply" \
  --trajectory "$DATA/replica_office0_4frames/office0/traj.txt" --frames 0:250:1 \
  --size 320x181 -o "$OFFICE" >/dev/null
run() {  # NAME ARGS...
  local name="$1"; shift
  python "$ROOT/benchmarks/levers.py" "$@" --base realtime --set system.threads=1 \
    "${LEVERS[@]}" --out "$WORK/$name" > "$WORK/$name.log" 2>&1
  tail -n 14 "$WORK/$name.log"
}
run xyz --case xyz
run rpy --case rpy
run synthetic --case synthetic --frames 100
run office0 --sequence "$OFFICE"
