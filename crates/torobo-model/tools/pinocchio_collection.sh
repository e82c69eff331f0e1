#!/usr/bin/env bash
# Compare the loader and the dynamics with Pinocchio 4.1 on every URDF of Gepetto's
# example-robot-data at a pinned commit (docs/torobo-model.md, "Loading any URDF").
#
#   crates/torobo-model/tools/pinocchio_collection.sh [--table]
#
# Needs python3 (venv) and network for `pip install pin` and the collection, unless
#   ERD_GIT_DIR  a git directory (bare is fine) holding the commit below, and
#   VENV         a venv with `pin` installed (default: <repo>/.venv, created if missing)
# are given. Exit status 1 if a file Pinocchio loads is refused or a result differs (> 1e-9).
set -euo pipefail
ERD_COMMIT=39aa94379908fa743da90b21dc9e1fb8308f746b
ERD_URL=https://github.com/Gepetto/example-robot-data
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../../.." && pwd)"
venv="${VENV:-$repo/.venv}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import pinocchio' 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q pin==4.1.0 numpy
fi
if [ -z "${ERD_GIT_DIR:-}" ]; then
    git clone -q --filter=blob:none --no-checkout "$ERD_URL" "$work/erd.git" --bare
    ERD_GIT_DIR="$work/erd.git"
fi
files=()
while IFS= read -r p; do
    mkdir -p "$work/$(dirname "$p")"
    git --git-dir="$ERD_GIT_DIR" show "$ERD_COMMIT:$p" > "$work/$p"
    files+=("$work/$p")
done < <(git --git-dir="$ERD_GIT_DIR" ls-tree -r --name-only "$ERD_COMMIT" | grep '\.urdf$')
echo "example-robot-data $ERD_COMMIT: ${#files[@]} URDF files"
cd "$repo"
cargo run -q -p torobo-model --example urdf_dynamics -- --lenient --states 3 "${files[@]}" > "$work/ours.json"
"$venv/bin/python" "$here/pinocchio_collection.py" "$work/ours.json" "$@"
