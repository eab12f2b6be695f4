#!/usr/bin/env bash
# The design page's browser tests (tests/test_web_browser.py) drive Debian's chromium headless
# with Playwright (from PyPI, in the dev extra; Playwright's own browser downloads are not used).
# Idempotent: installs only what is missing.
set -euo pipefail
if command -v chromium >/dev/null 2>&1 && fc-list 2>/dev/null | grep -qi dejavu; then
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends chromium fonts-dejavu-core >/dev/null
