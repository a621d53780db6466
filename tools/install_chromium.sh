#!/usr/bin/env bash
# The system Chromium for the web-viewer test (tests/evaluate/test_viewer.py drives it with Playwright;
# nothing is downloaded by Playwright itself). Installs Debian's `chromium` when missing and this user
# may run apt-get; otherwise says so: outside CI the test then skips, in CI (CI=true) this fails.
set -uo pipefail
if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null \
    && exit 0
fi
if [ "${CI:-}" = true ]; then
  echo "install_chromium: no chromium and it could not be installed (CI needs it for the web-viewer test)" >&2
  exit 1
fi
echo "install_chromium: no chromium (apt-get install chromium as root); the web-viewer test will skip" >&2
exit 0
