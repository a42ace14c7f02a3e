#!/usr/bin/env bash
# Regenerate the bundled sample_data/ bit for bit (creates or reuses .venv): 40 frames of the
# synthetic warehouse drive at 320x240, seed 0, no sensor noise. The generator is
# deterministic, so the committed files must come out byte-identical (`git status` stays clean).
. "$(dirname "$0")/env.sh"
TMP="sample_data.tmp.$$"
trap 'rm -rf "$TMP"' EXIT
slam prepare synthetic --scene warehouse --frames 40 --seed 0 --resize 320x240 -o "$TMP"
rm -rf sample_data
mv "$TMP" sample_data
echo "wrote sample_data/ ($(du -sh sample_data | cut -f1))"
