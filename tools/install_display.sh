#!/usr/bin/env bash
# A display for the MuJoCo-window tests (tests/evaluate/test_driving.py): Debian's `xvfb` (a virtual X
# server) and `xdotool` (key presses sent to the window). Installs them when missing and this user may run
# apt-get; otherwise says so: outside CI those tests then skip, in CI (CI=true) this fails.
set -uo pipefail
if command -v Xvfb >/dev/null 2>&1 && command -v xdotool >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq xvfb xdotool >/dev/null \
    && exit 0
fi
if [ "${CI:-}" = true ]; then
  echo "install_display: no Xvfb or xdotool and they could not be installed (CI needs them for the window tests)" >&2
  exit 1
fi
echo "install_display: no Xvfb or xdotool (apt-get install xvfb xdotool as root); the window tests will skip" >&2
exit 0
