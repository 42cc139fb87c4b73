"""How results reach Python: the cost of rled.read (rled's reader, checksums
checked, handed over by the Arrow C stream interface) against pyarrow's and
polars' own readers of the same file, and whether polars copies.

    python scripts/python_handoff.py [ARMS]

writes a sweep of ARMS arms (default 100000, a 1 ms horizon so that the
sweep is quick) into a temporary folder and prints a Markdown table of the
median of 5 runs of each reader. docs/benchmarks.md quotes it.
"""

import statistics
import sys
import tempfile
import time
from pathlib import Path

import polars as pl
import pyarrow as pa
import pyarrow.ipc as ipc

import rled


def timed(f, runs=5):
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        value = f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), value


def main():
    arms = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sweep.arrow"
        rled.sweep("mc_robust_box50", arms=arms, t_end=0.001, check_dt=0, progress=False, out=path)
        size = path.stat().st_size
        rows = []
        t, table = timed(lambda: rled.read(path))
        rows.append(("rled.read (checksums checked, C stream)", t))
        before = pa.total_allocated_bytes()
        rled.read(path)
        rled_alloc = pa.total_allocated_bytes() - before
        t, _ = timed(lambda: ipc.open_file(str(path)).read_all())
        rows.append(("pyarrow.ipc.open_file(...).read_all()", t))
        t, _ = timed(lambda: pl.read_ipc(path))
        rows.append(("polars.read_ipc", t))
        t, frame = timed(lambda: pl.from_arrow(table, rechunk=False))
        rows.append(("polars.from_arrow(rled table, rechunk=False)", t))
        column = table.column("e_tail_max")
        addresses = {c.buffers()[1].address for c in column.chunks}
        # polars gives its buffers back to pyarrow without a copy: the same
        # addresses, chunk by chunk, had neither side copied.
        chunks = frame["e_tail_max"].get_chunks()
        polars_pointers = {c.to_arrow().buffers()[1].address for c in chunks}
        print(f"polars holds e_tail_max in {len(chunks)} chunks")
        print(f"{arms} arms, {len(table.schema)} columns, {size / 2**20:.1f} MiB file, {column.num_chunks} batches")
        print(f"pyarrow allocated {rled_alloc} bytes for rled.read's table; polars shares its buffers: {polars_pointers <= addresses}")
        print()
        print("| reader | median of 5 |")
        print("|---|---|")
        for name, t in rows:
            print(f"| {name} | {t * 1e3:.1f} ms |")


if __name__ == "__main__":
    main()
