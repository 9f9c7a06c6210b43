#!/usr/bin/env bash
# Install Debian's headless Chromium for the browser tests, if it is missing.
# Needs root and apt-get; elsewhere it says what to do and the browser tests skip.
set -euo pipefail
for exe in chromium chromium-browser google-chrome; do
  if command -v "$exe" >/dev/null 2>&1; then
    echo "setup_browser: using $(command -v "$exe")"
    exit 0
  fi
done
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
  echo "setup_browser: installing Debian chromium (about 25 s)"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  command -v chromium
else
  echo "setup_browser: no Chromium found and cannot apt-get install it; browser tests will skip." >&2
  echo "setup_browser: install it with: sudo apt-get install chromium" >&2
fi
