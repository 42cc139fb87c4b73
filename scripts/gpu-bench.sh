#!/usr/bin/env bash
# The GPU measurements of docs/benchmarks.md in one run, for the day a
# workstation or datacenter GPU is at hand (sized to finish in under 8
# minutes on one):
#
#   rled adapters; rled validate (CPU f64 / CPU f32 / GPU f32 / GPU f64);
#   sweeps of 10^4, 10^5 and 10^6 arms of mc_robust_box50 in f32 and f64
#   on the GPU (T = 1 s: 40,000 RK4 steps per arm); rled bench --gpu-only
#   up to 10^6 arms; the 6-axis Puma (mc_puma560_box30, the n-link kernel)
#   on 10^4 and 10^5 arms in f32 and f64 (T = 0.1 s: 4,000 steps), beside
#   10^3 arms on the CPU's lanes.
#
# Usage: scripts/gpu-bench.sh [OUTDIR]      (default: results/gpu-bench-<UTC time>)
# Environment: RLED (the binary; default target/release/rled, built if
# missing), ADAPTER (an adapter name substring; default the best),
# STEP_LIMIT (seconds any one step may take; default 150).
#
# Everything, with the commands and the machine, goes to OUTDIR/figures.md;
# the sweeps' files stay in OUTDIR for a look. A step that fails or runs out
# of time is recorded as such and the next one runs.
set -uo pipefail
cd "$(dirname "$0")/.."
out="${1:-results/gpu-bench-$(date -u +%Y%m%dT%H%M%SZ)}"
rled="${RLED:-target/release/rled}"
limit="${STEP_LIMIT:-150}"
adapter=()
if [ -n "${ADAPTER:-}" ]; then adapter=(--adapter "$ADAPTER"); fi
mkdir -p "$out"
log="$out/figures.md"
if [ ! -x "$rled" ]; then cargo build --release --quiet; fi

step() {
  local title=$1
  shift
  local t0 rc
  t0=$(date +%s.%N)
  {
    echo "## $title"
    echo
    echo '```'
    echo "\$ $*"
  } >>"$log"
  timeout "$limit" "$@" >>"$log" 2>&1
  rc=$?
  {
    echo '```'
    echo
    printf 'exit %s, %.1f s wall%s\n\n' "$rc" "$(echo "$(date +%s.%N) - $t0" | bc)" "$([ "$rc" = 124 ] && echo " (stopped at the ${limit} s limit)")"
  } >>"$log"
  echo "$title: exit $rc" >&2
}

{
  echo "# rled GPU benchmark, $(date -u '+%Y-%m-%d %H:%M UTC')"
  echo
  echo "- commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
  echo "- host: $(uname -srm), $(nproc) CPU threads, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
  if command -v nvidia-smi >/dev/null 2>&1; then
    echo "- GPU: $(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | paste -sd ';')"
  fi
  echo
} >"$log"

step "Adapters" "$rled" adapters
step "Validation: the same 64 arms on every backend, T = 2 s" "$rled" validate --arms 64 --t-end 2 "${adapter[@]}"
for precision in f32 f64; do
  for arms in 10000 100000 1000000; do
    step "Sweep: $arms arms, GPU $precision, T = 1 s" "$rled" sweep mc_robust_box50 --backend gpu --precision "$precision" \
      "${adapter[@]}" --arms "$arms" --t-end 1 --check-dt 0 -q --force --out "$out/sweep-$precision-$arms.arrow"
  done
done
for precision in f32 f64; do
  for arms in 10000 100000; do
    step "Sweep: $arms arms of the 6-axis Puma, GPU $precision, T = 0.1 s" "$rled" sweep mc_puma560_box30 --backend gpu \
      --precision "$precision" "${adapter[@]}" --arms "$arms" --t-end 0.1 --check-dt 0 -q --force --out "$out/puma-$precision-$arms.arrow"
  done
done
step "Sweep: 1000 arms of the 6-axis Puma, CPU f64, T = 0.1 s (the peer)" "$rled" sweep mc_puma560_box30 --backend cpu \
  --arms 1000 --t-end 0.1 --check-dt 0 -q --force --out "$out/puma-cpu-1000.arrow"
step "rled bench --gpu-only" "$rled" bench --gpu-only --max-arms 1000000 --steps 200 --repeats 3 "${adapter[@]}"
echo "wrote $log" >&2
