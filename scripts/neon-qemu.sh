#!/usr/bin/env bash
# The NEON lane path of aarch64, run on an x86-64 machine under QEMU's user
# mode: the lane checks of tests/lanes.rs (every NEON operation and whole
# sweeps bit for bit against the aarch64 scalar path), then the sweeps of
# tests/fingerprint.rs run by the aarch64 `rled` on the NEON and the scalar
# path, compared column by column with the same sweeps run natively here.
# Equal columns mean the NEON path reproduces the committed fingerprints,
# which the native run is held to by `cargo test`.
#
# Usage: scripts/neon-qemu.sh            (as root, for apt-get; about 15
# minutes on 2 cores, most of it the first aarch64 build of the dependencies)
# Environment: CARGO_TARGET_DIR_AARCH64 (default /tmp/rled-aarch64-target),
# PYTHON (a Python with pyarrow, for the comparison; default python3).
#
# Needs: the Rust standard library for aarch64-unknown-linux-gnu (`rustup
# target add aarch64-unknown-linux-gnu`), and Debian's gcc-aarch64-linux-gnu,
# libc6-dev-arm64-cross and qemu-user (installed here when missing).
set -euo pipefail
cd "$(dirname "$0")/.."
target=aarch64-unknown-linux-gnu
dir="${CARGO_TARGET_DIR_AARCH64:-/tmp/rled-aarch64-target}"
python="${PYTHON:-python3}"

if ! rustup target list --installed | grep -qx "$target"; then
  rustup target add "$target"
fi
if ! command -v qemu-aarch64 >/dev/null || ! command -v aarch64-linux-gnu-gcc >/dev/null; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user >/dev/null
fi
export CARGO_TARGET_DIR="$dir"
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu"

# 1. The lane checks, on aarch64: NEON required.
RLED_REQUIRE_NEON=1 cargo test --release --target "$target" --test lanes

# 2. The fingerprint sweeps, aarch64 (NEON and scalar) against this machine.
cargo build --release --target "$target" --bin rled
unset CARGO_TARGET_DIR
cargo build --release --bin rled
arm="qemu-aarch64 -L /usr/aarch64-linux-gnu $dir/$target/release/rled"
native=target/release/rled
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sweeps=(
  "robust_f64|mc_robust_box50 --arms 21 --t-end 0.3 --seed 11"
  "robust_f32|mc_robust_box50 --arms 21 --t-end 0.3 --seed 11 --precision f32"
  "corrective_f64|mc_corrective_box50 --arms 13 --t-end 0.3 --seed 5"
  "corrective_f32|mc_corrective_box50 --arms 13 --t-end 0.3 --seed 5 --precision f32"
  "corrective_diverging|mc_corrective_box50 --arms 24 --dt 2e-3 --t-end 3"
)
for entry in "${sweeps[@]}"; do
  name="${entry%%|*}"
  read -r -a args <<<"${entry#*|}"
  $native sweep "${args[@]}" --check-dt 0 --quiet --out "$work/$name-native.arrow" >/dev/null
  for path in neon scalar; do
    RLED_SIMD=$path $arm sweep "${args[@]}" --check-dt 0 --quiet --out "$work/$name-$path.arrow" >/dev/null
  done
done
"$python" - "$work" "${sweeps[@]%%|*}" <<'EOF'
import sys
import pyarrow.ipc as ipc
work, names = sys.argv[1], sys.argv[2:]
bad = 0
for name in names:
    native = ipc.open_file(f"{work}/{name}-native.arrow").read_all()
    for path in ["neon", "scalar"]:
        other = ipc.open_file(f"{work}/{name}-{path}.arrow").read_all()
        differ = [c for c in native.column_names if c not in other.column_names or not native[c].equals(other[c])]
        print(f"{name}: aarch64 {path}: {other.num_rows} rows, " + (f"columns differ: {differ}" if differ else "every column equal to the native run"))
        bad += bool(differ) or other.num_rows != native.num_rows
sys.exit(1 if bad else 0)
EOF
