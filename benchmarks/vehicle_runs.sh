#!/usr/bin/env bash
# The runs behind the occupancy and motion-prior tables of docs/results/vehicles.md
# "Ground vehicles: measured (issue 14)". Slow on a
# shared CPU: run with nice. Usage: benchmarks/vehicle_runs.sh OUT_DIR [STEP ...]
# Steps (in this order by default): occ (GT-pose map + tracked run of sample_data), noise,
# dropout, tum (TUM with the realtime-tum preset, same changes).
set -euo pipefail
B=${1:?output folder}; shift
STEPS=${*:-occ noise dropout tum}
# realtime preset (offline: every frame) with 6 neural tracking iterations after the odometry front end, so the
# prior acts in tracking (the preset alone runs 1); its 3 mapping iterations do not refine
# keyframe poses (pose updates every 5), so the prior has no bundle-adjustment share here.
SET=(--preset realtime --set realtime.offline=true --set tracking.iterations=6)
mkdir -p "$B"
for step in $STEPS; do
  case $step in
    occ)
      slam map sample_data -o "$B/sample_gtmap" --poses gt --preset realtime --set realtime.offline=true
      slam mesh "$B/sample_gtmap"
      slam run sample_data -o "$B/sample_run" "${SET[@]}"
      slam mesh "$B/sample_run" ;;
    noise|dropout)
      [ -d "$B/noisy" ] || slam prepare synthetic --scene warehouse --frames 40 --resize 320x240 \
          --noise --seed 0 -o "$B/noisy"
      seq="$B/noisy"
      if [ "$step" = dropout ]; then
        [ -d "$B/dropout" ] || python benchmarks/blank_depth.py "$B/noisy" "$B/dropout" --frames 10:13,25:28
        seq="$B/dropout"
      fi
      slam run "$seq" -o "$B/${step}_none" "${SET[@]}"
      slam run "$seq" -o "$B/${step}_ground" "${SET[@]}" --set tracking.motion_prior=ground ;;
    tum)
      [ -d "$B/rpy" ] || slam prepare ../shared/data/tum_fr1_rpy_150 -o "$B/rpy"
      TUM=(--preset realtime-tum --set realtime.offline=true --set tracking.iterations=6)
      slam run "$B/rpy" -o "$B/rpy_none" "${TUM[@]}"
      slam run "$B/rpy" -o "$B/rpy_ground" "${TUM[@]}" --set tracking.motion_prior=ground ;;
  esac
done
