# Create (once) or reuse the local virtual environment .venv and activate it.
# Sourced by scripts/demo and scripts/test. torch is pinned first to the CPU build 2.13.0 so
# that no multi-GB CUDA build is pulled; users with a GPU may install any torch>=2.1 instead.
set -e
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
. "$ROOT/scripts/check-system.sh"
VENV="${SLAM_VENV:-$ROOT/.venv}"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
# shellcheck disable=SC1091
. "$VENV/bin/activate"
# The stamp names the checkout the editable install points at: a venv shared with another
# clone (SLAM_VENV) is re-pointed here instead of silently running the other clone's code.
STAMP="$VENV/.slam-installed"
if [ ! -f "$STAMP" ] || [ "$ROOT/pyproject.toml" -nt "$STAMP" ] || [ "$(cat "$STAMP")" != "$ROOT" ]; then
  python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
  python -c "import torch" 2>/dev/null || python -m pip install -q "torch==2.13.0"
  python -m pip install -q -e "$ROOT[test]"
  echo "$ROOT" > "$STAMP"
fi
# tcmalloc makes eager PyTorch up to 2x faster on CPU (DESIGN.md section 9), when present.
for lib in /usr/lib/x86_64-linux-gnu/libtcmalloc_minimal.so.4 /usr/lib/aarch64-linux-gnu/libtcmalloc_minimal.so.4; do
  if [ -f "$lib" ] && [[ "${LD_PRELOAD:-}" != *tcmalloc* ]]; then export LD_PRELOAD="$lib${LD_PRELOAD:+:$LD_PRELOAD}"; fi
done
# How OpenMP's idle threads wait, as `slam` sets it (slamcore/workflows/openmp.py).
eval "$(python -m slamcore.workflows.openmp)"
cd "$ROOT"
