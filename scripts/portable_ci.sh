#!/usr/bin/env bash
# Issue 24, one binary for every CPU (called by .ci/run after `cargo test --workspace`):
# 1. no build flag names a target CPU (.cargo/config.toml, python/pyproject.toml, RUSTFLAGS);
# 2. the dispatch-path test (crates/mtrnn-cells/tests/dispatch_paths.rs) on this CPU: every
#    kernel path it supports against the portable one, bit for bit (it prints what it ran);
#    selected with --workspace, so that it reuses the build of `cargo test --workspace` (with
#    -p mtrnn-cells the features unify otherwise and cargo rebuilt: the step took 299 s, now 7 s);
# 3. the same test binary under qemu-user emulating a CPU without AVX (`-cpu qemu64`, x86-64
#    v1): the whole binary runs there (no SIGILL) and takes the portable path. Installs
#    qemu-user when missing; prints the step's wall time;
# 4. pvrnn-core's product tests under the same emulation: faer multiplies and adds separately on
#    a CPU without FMA, so the portable path computes `Real::gemm` itself, in order with one
#    fused multiply-add per product (the bits of faer on every CPU with FMA).
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
if grep -nE -- 'target-cpu *=|"target-cpu"|target-feature' .cargo/config.toml python/pyproject.toml \
    || [[ "${RUSTFLAGS:-} ${CARGO_ENCODED_RUSTFLAGS:-}" == *target-cpu* ]]; then
    echo "portable: a build flag above names a target CPU or feature (issue 24)" >&2
    exit 1
fi
cargo test -q --workspace --test dispatch_paths -- --nocapture 2>&1 | grep -E 'path|test result'
if [ "$(uname -m)" != x86_64 ]; then
    echo "portable: not x86_64, no emulation step ($(( $(date +%s) - start )) s)"
    exit 0
fi
command -v qemu-x86_64 >/dev/null ||
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends qemu-user >/dev/null 2>&1 ||
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends qemu-user >/dev/null; }
bin=$(cargo test -q --workspace --test dispatch_paths --no-run --message-format=json 2>/dev/null |
    python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "dispatch_paths":
        print(m["executable"])')
out=$(qemu-x86_64 -cpu qemu64 "$bin" --nocapture 2>&1) || {
    echo "$out"
    echo "portable: the test binary failed under qemu-x86_64 -cpu qemu64 (a CPU without AVX)" >&2
    exit 1
}
echo "$out" | grep -E 'path|test result'
grep -q 'skipped the avx2 path' <<<"$out" || {
    echo "portable: qemu64 should lack AVX2, but the avx2 path ran" >&2
    exit 1
}
core=$(cargo test -q --workspace --lib --no-run --message-format=json 2>/dev/null |
    python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "pvrnn_core":
        print(m["executable"])')
out=$(qemu-x86_64 -cpu qemu64 "$core" gemm 2>&1) || {
    echo "$out"
    echo "portable: pvrnn-core's products differ under qemu-x86_64 -cpu qemu64 (no FMA)" >&2
    exit 1
}
echo "$out" | grep -E 'test result'
echo "portable: no target CPU in the build flags; dispatch paths bit-identical; runs on qemu64; products in order without FMA ($(( $(date +%s) - start )) s)"
