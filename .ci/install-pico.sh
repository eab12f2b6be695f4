#!/usr/bin/env bash
# The emulated Pico's harness (controller/pico): node (20 tested; rp2040js needs 18 or newer) and npm,
# then rp2040js from the lock file.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v node >/dev/null || ! command -v npm >/dev/null \
   || [ "$(node -p 'process.versions.node.split(".")[0]')" -lt 18 ]; then
    apt-get update
    apt-get install -y --no-install-recommends nodejs npm
fi
node -e 'if (+process.versions.node.split(".")[0] < 18) { console.error("node " + process.version + ": the emulated Pico needs node 18 or newer (20 tested)"); process.exit(1) }'
cd controller/pico
if [ ! -d node_modules/rp2040js ] || ! npm ls --silent >/dev/null 2>&1; then
    npm ci --no-audit --no-fund
fi
