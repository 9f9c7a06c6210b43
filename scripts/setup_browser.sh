#!/usr/bin/env bash
# Install Debian's headless Chromium for the browser tests (tests/test_viewer_browser.py), if missing.
# A browser named by $PPM_PIN_CHROMIUM, or chromium / chromium-browser / google-chrome on PATH, is used as is.
# Needs root and apt-get to install; elsewhere it says what to do and the browser tests skip.
set -euo pipefail
if [ -n "${PPM_PIN_CHROMIUM:-}" ] && command -v "$PPM_PIN_CHROMIUM" >/dev/null 2>&1; then
  echo "setup_browser: using \$PPM_PIN_CHROMIUM = $(command -v "$PPM_PIN_CHROMIUM")"
  exit 0
fi
for exe in chromium chromium-browser google-chrome google-chrome-stable; do
  if command -v "$exe" >/dev/null 2>&1; then
    echo "setup_browser: using $(command -v "$exe")"
    exit 0
  fi
done
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
  echo "setup_browser: installing Debian chromium (about 25 s)"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  echo "setup_browser: installed $(command -v chromium)"
else
  echo "setup_browser: no Chromium found and cannot apt-get install it; browser tests will skip." >&2
  echo "setup_browser: install it with: sudo apt-get install chromium (or set PPM_PIN_CHROMIUM)" >&2
fi
