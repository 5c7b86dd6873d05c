#!/usr/bin/env bash
# One-time (and idempotent) set-up: system packages, the Python 3.12 virtual environment in
# .venv, and this project installed into it in editable mode with its test, policy and cluster
# (Ray) extras.
# Re-running is cheap: it reinstalls only when pyproject.toml changed.
set -euo pipefail
cd "$(dirname "$0")/.."

# System packages (Debian), installed only if missing and only when we are root:
#   libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 - MuJoCo's offscreen renderer on the CPU
#                                                      (RGB frames for datasets; depth also works without GL)
#   libusb-1.0-0  - loaded by open3d (the Geom baseline's registration)
#   chromium      - the real browser the studio's browser tests drive (never a downloaded one)
#   libavdevice<N> - FFmpeg's shared libraries (it pulls libavcodec, libavformat, libavfilter,
#                    libswscale ...), which torchcodec, lerobot's default video decoder, loads;
#                    without them every dataset open logs a torchcodec traceback and lerobot-info
#                    fails. The package name carries the FFmpeg soname: the first this release has.
APT_PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 libusb-1.0-0 chromium)
ffmpeg_package() {
  for pkg in libavdevice61 libavdevice60 libavdevice59 libavdevice58; do
    if [ -n "$(apt-cache show "$pkg" 2>/dev/null | grep '^Package:' || true)" ]; then echo "$pkg"; return 0; fi
  done
  return 1
}
if ! ldconfig -p 2>/dev/null | grep -q 'libavdevice\.so\.'; then
  # (a fresh image may have no package lists yet: update them once, as root, to find the name)
  pkg=$(ffmpeg_package) || { [ "$(id -u)" = 0 ] && apt-get update -qq && pkg=$(ffmpeg_package); } || pkg=""
  if [ -n "$pkg" ]; then APT_PACKAGES+=("$pkg"); else echo "setup: no FFmpeg library package (libavdevice*) found: lerobot will decode video with PyAV" >&2; fi
fi
missing=()
for pkg in "${APT_PACKAGES[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then
    echo "setup: installing system packages: ${missing[*]}"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
  else
    echo "setup: please install these Debian packages first: sudo apt-get install ${missing[*]}" >&2
    exit 1
  fi
fi

find_python() {
  local candidates=("${PYTHON:-}" python3.12 /usr/bin/python3.12 /usr/local/bin/python3.12)
  if command -v pyenv >/dev/null 2>&1; then
    candidates+=("$(pyenv root)"/versions/3.12*/bin/python3.12)
  fi
  candidates+=("$HOME"/.pyenv/versions/3.12*/bin/python3.12)
  for py in "${candidates[@]}"; do
    [ -n "$py" ] || continue
    if "$py" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' >/dev/null 2>&1; then
      echo "$py"; return 0
    fi
  done
  return 1
}

if [ ! -x .venv/bin/python ]; then
  py=$(find_python) || { echo "setup: Python 3.12 not found (set PYTHON=/path/to/python3.12)" >&2; exit 1; }
  echo "setup: creating .venv with $py"
  "$py" -m venv .venv
fi

stamp=.venv/.lndf-installed
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "setup: installing lndf-studio and its dependencies into .venv (first time: a few minutes)"
  # (pip's warnings about find-links folders of this machine's pip config are noise: hidden)
  .venv/bin/python -m pip install -q --upgrade pip 2> >(grep -v "^WARNING: Location 'file:" >&2) >/dev/null
  .venv/bin/python -m pip install -q -e '.[test,policy,cluster]' 2> >(grep -v "^WARNING: Location 'file:" >&2)
  echo "$want" > "$stamp"
fi
