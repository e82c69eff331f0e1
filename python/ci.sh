#!/usr/bin/env bash
# CI step of the Python package (called by .ci/run): build the wheel (profile `wheel`, no fat
# LTO), install it into a fresh virtual environment with numpy, pytest, matplotlib and mypy
# (the stubs' check, tests/test_docs.py) from the registry, and run python/tests. Prints
# pytest's summary line and the step's wall time.
#
# PVRNN_XTASK names the `cargo xtask` binary the bit-for-bit tests compare with; .ci/run passes
# the one `cargo test --workspace` built (target/debug/xtask), so the comparison is not skipped.
# PVRNN_WHEEL_PROFILE picks the cargo profile of the wheel (default `wheel`); .ci/run passes
# `bench-quick`, the same settings (release without fat LTO), whose dependencies the bench step
# has just built, so the wheel compiles little more than pyo3 and the extension.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
# pytest runs in a temporary folder: a relative PVRNN_XTASK counts from the repository.
case "${PVRNN_XTASK:-}" in
    "" | /*) ;;
    *) export PVRNN_XTASK="$root/$PVRNN_XTASK" ;;
esac
start=$(date +%s)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 -m venv "$work/venv"
py="$work/venv/bin/python"
"$py" -m pip install -q --disable-pip-version-check maturin numpy pytest matplotlib mypy
(cd python && "$work/venv/bin/maturin" build --quiet --profile "${PVRNN_WHEEL_PROFILE:-wheel}" -o "$work/wheels")
"$py" -m pip install -q --disable-pip-version-check "$work"/wheels/*.whl
# Issue 24: the wheel runs on another x86-64 CPU. Under qemu-user emulating one without AVX and
# FMA (Nehalem: x86-64 v2, numpy's baseline), it imports, trains 3 epochs on the portable kernels
# and writes the native run's model.bin to the byte (the portable path computes the output
# layer's products itself, in faer's order; faer alone multiplies and adds separately there).
if [ "$(uname -m)" = x86_64 ] && command -v qemu-x86_64 >/dev/null; then
    cat > "$work/portable.py" <<'EOF_PY'
import sys
import pvrnn_hri as ph
cfg = {"train": {"epochs": 3, "seed": 3, "log_every": 1, "checkpoint_every": 3}}
assert ph.train(cfg, sys.argv[1], sys.argv[2], profile="mod")["finished"]
EOF_PY
    "$py" "$work/portable.py" datasets/primitives "$work/native"
    qemu-x86_64 -cpu Nehalem "$py" "$work/portable.py" datasets/primitives "$work/emulated"
    cmp "$work/native/model.bin" "$work/emulated/model.bin" || {
        echo "python: the model trained under qemu-x86_64 -cpu Nehalem differs from the native one" >&2
        exit 1
    }
    echo "python: the wheel imports and trains under qemu-x86_64 -cpu Nehalem (the native run's model.bin, byte for byte)"
fi
export PVRNN_REQUIRE_XTASK=${PVRNN_XTASK:+1}
set +e
(cd "$work" && "$py" -m pytest -q -p no:cacheprovider "$root/python/tests") > "$work/pytest.log" 2>&1
rc=$?
set -e
if [ $rc -ne 0 ]; then cat "$work/pytest.log"; fi
echo "python: $(tail -n 1 "$work/pytest.log") ($(( $(date +%s) - start )) s for the wheel build and the tests)"
exit $rc
