#!/usr/bin/env bash
# Rebuilds assets/three-<version>.min.js from npm: three.js plus its OrbitControls as one minified ES module.
# three 0.187 on npm ships no minified builds (build/ has three.core.js and three.module.js, 2.1 MB), so
# the two files and OrbitControls are bundled and minified with esbuild. Needs node and npm; run it from
# anywhere, then update THREE_VERSION in src/lib.rs and the include_str! in src/page.rs if the version
# changed, and run `cargo test -p zing3d-viewer`.
set -euo pipefail
THREE_VERSION="${1:-0.187.0}"
ESBUILD_VERSION="0.28.2"
ASSETS="$(cd "$(dirname "$0")" && pwd)"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
cd "$WORK"
npm init -y >/dev/null
npm install --no-audit --no-fund "three@$THREE_VERSION" "esbuild@$ESBUILD_VERSION"
cat > entry.js <<'JS'
export * from 'three';
export { OrbitControls } from 'three/addons/controls/OrbitControls.js';
JS
node_modules/.bin/esbuild entry.js --bundle --format=esm --minify --legal-comments=eof --target=es2020 \
  --outfile="$ASSETS/three-$THREE_VERSION.min.js"
cp node_modules/three/LICENSE "$ASSETS/three.LICENSE"
ls -l "$ASSETS/three-$THREE_VERSION.min.js"
sha256sum "$ASSETS/three-$THREE_VERSION.min.js"
