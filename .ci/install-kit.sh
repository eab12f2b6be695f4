#!/usr/bin/env bash
# Issue 11 (kit): PrusaSlicer, headless, for the tests that slice the parts and plates
# (tests/test_kit_slicer.py), and admesh for checking STL files by hand. Idempotent.
set -euo pipefail
if command -v prusa-slicer >/dev/null 2>&1 && command -v admesh >/dev/null 2>&1; then
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y --no-install-recommends prusa-slicer admesh
