#!/usr/bin/env bash
# Where lavapipe (Mesa's llvmpipe JIT) spends a GPU sweep's time, by
# instruction. llvmpipe's compiled kernel has no symbols, so `perf report`
# shows bare addresses in "[JIT]"; this script samples a running sweep with
# `perf record -p`, copies the hottest JIT region out of the process
# (/proc/PID/mem), disassembles it with objdump and puts the samples next
# to the instructions.
#
#   scripts/profile-lavapipe.sh [OUTDIR] [-- SWEEP ARGS...]
#
# Default sweep: `rled sweep --backend gpu --arms 4096 --t-end 2` (f32).
# WARM (default 6 s) is waited first, past the kernel's compilation; perf
# then samples for SAMPLE seconds (default 3). Writes OUTDIR/annotated.txt
# (every instruction with its samples), OUTDIR/summary.md (samples by
# instruction, with "[stack]" for spill traffic, and the share of
# llvmpipe's lane-by-lane storage-buffer loads) and the raw files.
# Needs perf, objdump (binutils) and python3; reading another process's
# memory needs the same rights as perf -p (root, or ptrace_scope 0).
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/results/profile-lavapipe}
shift || true
if [[ "${1:-}" == "--" ]]; then shift; fi
args=("$@")
if [[ ${#args[@]} -eq 0 ]]; then args=(--backend gpu --arms 4096 --t-end 2); fi
rled=${RLED:-$root/target/release/rled}
for tool in perf objdump python3; do
    command -v "$tool" >/dev/null || { echo "profile-lavapipe: $tool is not installed" >&2; exit 2; }
done
[[ -x "$rled" ]] || { echo "profile-lavapipe: $rled not built (cargo build --release)" >&2; exit 2; }
mkdir -p "$out"

"$rled" sweep "${args[@]}" --out "$out/sweep.arrow" --force >"$out/sweep.log" 2>&1 &
pid=$!
trap 'kill $pid 2>/dev/null || true' EXIT
sleep "${WARM:-6}"
kill -0 $pid 2>/dev/null || { echo "profile-lavapipe: the sweep ended before sampling (see $out/sweep.log; raise --t-end)" >&2; exit 1; }
perf record -q -o "$out/perf.data" -p $pid -- sleep "${SAMPLE:-3}" >/dev/null 2>&1
perf script -i "$out/perf.data" -F ip 2>/dev/null | sort | uniq -c | sort -rn >"$out/ips.txt"

# The mapping that holds the hottest sample, copied out of the live process.
python3 - "$pid" "$out" <<'PY'
import sys
pid, out = sys.argv[1], sys.argv[2]
hot = int(open(f"{out}/ips.txt").readline().split()[1], 16)
for line in open(f"/proc/{pid}/maps"):
    lo, hi = (int(v, 16) for v in line.split()[0].split("-"))
    if lo <= hot < hi:
        with open(f"/proc/{pid}/mem", "rb") as mem:
            mem.seek(lo)
            open(f"{out}/jit.bin", "wb").write(mem.read(hi - lo))
        open(f"{out}/jit.base", "w").write(hex(lo))
        break
else:
    sys.exit(f"profile-lavapipe: the hottest sample {hot:#x} is in no mapping")
PY
kill $pid 2>/dev/null || true
objdump -D -b binary -mi386:x86-64 --adjust-vma="$(cat "$out/jit.base")" "$out/jit.bin" >"$out/jit.asm"

python3 - "$out" <<'PY'
import collections, re, sys
out = sys.argv[1]
samples = {}
for line in open(f"{out}/ips.txt"):
    n, ip = line.split()
    samples[int(ip, 16)] = int(n)
total = sum(samples.values())
kinds, annotated, counts = collections.Counter(), [], []
for line in open(f"{out}/jit.asm").read().splitlines():
    m = re.match(r"\s*([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*(\S+)\s*(.*)", line)
    n = samples.get(int(m.group(1), 16), 0) if m else 0
    if n:
        kind = m.group(2) + (" [stack]" if "(%rsp)" in m.group(3) or "(%rbp)" in m.group(3) else "")
        kinds[kind] += n
    annotated.append(f"{n:6d} {line}")
    counts.append(n)
open(f"{out}/annotated.txt", "w").write("\n".join(annotated) + "\n")
inside = sum(kinds.values())
# llvmpipe loads a storage buffer element by element: a loop over the lanes
# that tests each lane's mask bit (testb $1, mask(%rsp,lane,2)), checks the
# bounds and inserts one scalar: about 10 instructions before each such
# test and 16 after it, counted once.
in_loops = set()
for i, line in enumerate(annotated):
    if re.search(r"testb\s+\$0x1,0x[0-9a-f]+\(%rsp,%r\w+,2\)", line):
        in_loops.update(range(max(0, i - 10), min(len(counts), i + 17)))
lane_loops = sum(counts[i] for i in in_loops)
with open(f"{out}/summary.md", "w") as f:
    f.write(f"# lavapipe profile\n\n{total} samples, {inside} ({100 * inside / max(total, 1):.1f}%) in the hottest JIT region.\n\n")
    f.write(f"Lane-by-lane storage-buffer loads: about {100 * lane_loops / max(inside, 1):.1f}% of the region's samples.\n\n")
    f.write("| instruction | samples | share |\n|---|---|---|\n")
    for kind, n in kinds.most_common(30):
        f.write(f"| {kind} | {n} | {100 * n / inside:.1f}% |\n")
print(open(f"{out}/summary.md").read())
PY
