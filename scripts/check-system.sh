# Check the system libraries slam needs that pip cannot install; sourced by scripts/env.sh
# (so by scripts/demo and scripts/test). Prints the one command that installs what is
# missing, and fails, instead of Open3D's import error.
slam_missing_libusb() {
  [ "$(uname -s)" = "Linux" ] || return 1
  if command -v ldconfig >/dev/null 2>&1; then
    # the whole cache is read first: a `| grep -q` would stop at an early match and let
    # ldconfig die of SIGPIPE, which fails the pipeline under `set -o pipefail` (.ci/run)
    local cache
    cache="$(ldconfig -p 2>/dev/null || true)"
    case "$cache" in *libusb-1.0.so.0*) return 1 ;; *) return 0 ;; esac
  else
    ! ls /usr/lib/*/libusb-1.0.so.0 /usr/lib/libusb-1.0.so.0 /lib/*/libusb-1.0.so.0 >/dev/null 2>&1
  fi
}
if slam_missing_libusb; then
  echo "error: the system library libusb-1.0 is missing (Open3D needs it); install it with:" >&2
  if command -v apt-get >/dev/null 2>&1; then
    echo "    sudo apt-get install -y libusb-1.0-0" >&2
  elif command -v dnf >/dev/null 2>&1; then
    echo "    sudo dnf install -y libusbx" >&2
  else
    echo "    your package manager's libusb-1.0 package" >&2
  fi
  return 1 2>/dev/null || exit 1
fi
