"""The API against the command line, and what a Python user expects of it."""

import math
import os
import sys
import subprocess
import threading
import struct
import time

import pyarrow as pa
import pytest

import rled

# A short horizon keeps every sweep here to a second or so; --check-dt 0
# skips the dt/2 reruns (tested through the CLI's own suite).
QUICK = dict(t_end=0.2, check_dt=0)


def bits(column: pa.ChunkedArray) -> list:
    """A column's values, floats as their bit patterns (NaN equals NaN)."""
    if pa.types.is_floating(column.type):
        return [None if v is None else struct.pack("<d", v) for v in column.to_pylist()]
    return column.to_pylist()


def test_sweep_rows_are_the_command_lines_bit_for_bit(workdir, rled_bin):
    table = rled.sweep("mc_robust_box50", arms=24, seed=5, progress=False, **QUICK)
    out = workdir / "cli.arrow"
    subprocess.run(
        [rled_bin, "sweep", "mc_robust_box50", "--arms", "24", "--seed", "5", "--t-end", "0.2", "--check-dt", "0", "--out", out, "-q"],
        check=True,
        capture_output=True,
    )
    cli = rled.read(out)
    assert table.num_rows == cli.num_rows == 24
    assert table.schema.names == cli.schema.names
    for name in cli.schema.names:
        if name in ("elapsed_s",):
            continue
        assert bits(table.column(name)) == bits(cli.column(name)), name
    # The same run record: the scenario, the seed, the arms.
    meta, cli_meta = table.schema.metadata, cli.schema.metadata
    assert meta[b"rled.seed"] == cli_meta[b"rled.seed"] == b"5"
    assert b"rled.run" in meta


def test_a_design_sweep_and_the_scenarios_overrides(workdir):
    s = rled.Scenario.load("mc_robust_box50").with_(eps_e=5.0)
    assert s.name == "mc_robust_box50-eps_e=5.0"
    assert "eps_e = 5.0" in s.to_toml()
    table = rled.sweep(s, arms=8, design={"k_l": [10, 20]}, progress=False, **QUICK)
    assert table.num_rows == 16
    assert sorted(set(table.column("d_k_l").to_pylist())) == [10.0, 20.0]


def test_results_come_without_a_copy(workdir):
    import polars as pl

    rled.sweep("mc_robust_box50", arms=16, progress=False, out=workdir / "r.arrow", **QUICK)
    before = pa.total_allocated_bytes()
    table = rled.read(workdir / "r.arrow")
    # The batches are rled's buffers: pyarrow allocated nothing for them.
    assert pa.total_allocated_bytes() == before
    assert table.column("e_tail_max").num_chunks == 1
    frame = pl.from_arrow(table)
    address = table.column("e_tail_max").chunks[0].buffers()[1].address
    # polars hands its buffers back to pyarrow without a copy too: the same
    # address, had neither side copied.
    assert frame["e_tail_max"].to_arrow().buffers()[1].address == address, "polars copied the column"


def test_the_gil_is_released_while_a_sweep_runs(workdir):
    ticks = []
    stop = threading.Event()

    def counter():
        while not stop.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.005)

    thread = threading.Thread(target=counter)
    thread.start()
    start = time.monotonic()
    rled.sweep("mc_robust_box50", arms=64, t_end=1.0, check_dt=0, threads=1, progress=False)
    end = time.monotonic()
    stop.set()
    thread.join()
    during = [t for t in ticks if start < t < end]
    # A held GIL would give the counter no turn at all while the sweep ran.
    assert end - start > 0.3
    assert len(during) > (end - start) / 0.005 / 4, f"{len(during)} ticks in {end - start:.2f} s"


def test_progress_counts_every_arm(workdir):
    seen = []
    from rled import _rled

    _rled.run(["sweep", "mc_robust_box50", "--arms", "40", "--t-end", "0.5", "--check-dt", "0", "--out", str(workdir / "p.arrow")], lambda d, t: seen.append((d, t)))
    assert seen, "the progress callback was never called"
    assert seen[-1] == (40, 40)
    assert all(a[0] <= b[0] for a, b in zip(seen, seen[1:]))


def test_bad_input_raises_value_error_with_the_command_lines_message(workdir):
    bad = workdir / "bad.toml"
    bad.write_text(rled.Scenario.load("mc_robust_box50").to_toml().replace("[controller]", "[controller]\nk_l = -3.0", 1))
    with pytest.raises(ValueError, match="bad.toml") as e:
        rled.Scenario.load(bad)
    assert "k_l" in str(e.value)
    with pytest.raises(ValueError, match="no such scenario key"):
        rled.Scenario.load("mc_robust_box50").with_(no_such_key=1.0)
    with pytest.raises(ValueError, match="not a built-in scenario"):
        rled.sweep("no_such_scenario")
    with pytest.raises(ValueError, match="--arms"):
        rled.sweep("mc_robust_box50", arms=0, progress=False)
    # Nothing was left behind by the refused calls.
    assert list((workdir / "tmp").iterdir()) == []


def test_a_missing_adapter_raises_runtime_error(workdir):
    with pytest.raises(RuntimeError, match="adapter"):
        rled.sweep("mc_robust_box50", arms=4, backend="gpu", adapter="no such adapter at all", progress=False, **QUICK)


def test_simulate_worst_report_and_adapters(workdir):
    trajectory = rled.simulate("paper_fig2", t_end=0.05)
    assert trajectory.num_rows > 10 and "t" in trajectory.schema.names
    assert math.isclose(trajectory.column("t").to_pylist()[-1], 0.05, rel_tol=1e-9)
    table, worst_arm = rled.worst("mc_robust_box50", budget=32, t_end=0.2, progress=False)
    assert table.num_rows >= 32
    assert isinstance(worst_arm, rled.Scenario)
    again = rled.simulate(worst_arm, t_end=0.2)
    assert again.num_rows > 0
    swept = rled.sweep("mc_robust_box50", arms=16, progress=False, **QUICK)
    md = rled.report(swept.slice(0, 16), workdir / "report", plots=False)
    assert md.read_text().startswith("# Sweep report: mc_robust_box50")
    info = rled.adapters()
    assert info["cpu"]["current"] in info["cpu"]["available"]
    assert list((workdir / "tmp").iterdir()) == []


def test_an_unconverged_sweep_warns_and_still_returns(workdir):
    with pytest.warns(rled.UnconvergedWarning, match="dt"):
        table = rled.sweep("mc_robust_box50", arms=8, dt=2e-4, t_end=0.5, check_dt=2, progress=False)
    assert table.num_rows == 8


def test_a_panic_in_rled_is_a_python_exception(tmp_path):
    code = (
        "import rled\n"
        "try:\n"
        "    rled.sweep('mc_robust_box50', arms=2, t_end=0.01, check_dt=0, progress=False)\n"
        "except RuntimeError as e:\n"
        "    print('RuntimeError:', e)\n"
        "print('the interpreter goes on')\n"
    )
    env = dict(os.environ, RLED_FAULT="panic", TMPDIR=str(tmp_path))
    o = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert o.returncode == 0, o.stderr
    assert "RuntimeError: rled panicked" in o.stdout and "RLED_FAULT=panic" in o.stdout
    assert o.stdout.rstrip().endswith("the interpreter goes on")
