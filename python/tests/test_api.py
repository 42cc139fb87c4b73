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

REPO = __import__("pathlib").Path(__file__).resolve().parents[2]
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
    from rled import _rled

    rled.sweep("mc_robust_box50", arms=16, progress=False, out=workdir / "r.arrow", **QUICK)
    stream = _rled.read_table(str(workdir / "r.arrow"))
    allocated_by_rled = stream.value_buffer_address("e_tail_max")
    table = pa.RecordBatchReader.from_stream(stream).read_all()
    column = table.column("e_tail_max")
    assert column.num_chunks == 1
    # pyarrow wraps the very buffer rled allocated,
    assert column.chunks[0].buffers()[1].address == allocated_by_rled, "pyarrow copied the column"
    # and so does polars (it hands its buffer back to pyarrow without a
    # copy too, so the address would differ had either side copied).
    frame = pl.from_arrow(table)
    assert frame["e_tail_max"].to_arrow().buffers()[1].address == allocated_by_rled, "polars copied the column"


def test_the_gil_is_released_while_a_sweep_runs(workdir):
    ticks = []
    stop = threading.Event()

    def counter():
        while not stop.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.001)

    thread = threading.Thread(target=counter)
    thread.start()
    start = time.monotonic()
    # Tenths of a second on one thread on any CPU this was measured on.
    rled.sweep("mc_robust_box50", arms=64, t_end=2.0, check_dt=0, threads=1, progress=False)
    end = time.monotonic()
    stop.set()
    thread.join()
    during = [t for t in ticks if start < t < end]
    # Rust code holding the GIL gives no other Python thread a turn: with
    # it held, the counter would not tick at all while the sweep ran.
    assert len(during) >= 10, f"{len(during)} ticks in {end - start:.2f} s"


def test_two_threads_calls_run_one_after_the_other_with_their_own_rows(workdir):
    results = {}

    def call(seed):
        results[seed] = rled.sweep("mc_robust_box50", arms=8, seed=seed, progress=False, **QUICK)

    threads = [threading.Thread(target=call, args=(seed,)) for seed in (1, 2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for seed in (1, 2):
        alone = rled.sweep("mc_robust_box50", arms=8, seed=seed, progress=False, **QUICK)
        assert bits(results[seed].column("e_tail_max")) == bits(alone.column("e_tail_max"))
    assert bits(results[1].column("e_tail_max")) != bits(results[2].column("e_tail_max"))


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


def test_a_key_set_leaves_the_design_grid(workdir):
    s = rled.Scenario.load("mc_design_eps").with_(eps_e=5.0)
    assert "eps_e = [" not in s.to_toml() and "eps_l = [" in s.to_toml()
    table = rled.sweep(s, arms=4, progress=False, **QUICK)
    # Still the five designs of eps_l, every one at eps_e = 5.
    assert sorted(set(table.column("d_eps_l").to_pylist())) == sorted(set(rled.sweep("mc_design_eps", arms=4, progress=False, **QUICK).column("d_eps_l").to_pylist()))
    assert "d_eps_e" not in table.schema.names
    both = rled.Scenario.load("mc_design_eps").with_(eps_e=5.0, eps_l=0.5)
    assert "[design]" not in both.to_toml()


def test_an_n_link_arm_from_python(workdir):
    # The 6-axis Puma: its lane groups need a deep stack on the command's thread.
    trajectory = rled.simulate("puma560_robust", t_end=0.002)
    assert trajectory.num_rows > 0 and "q6" in trajectory.schema.names
    text = rled.Scenario.load("puma560_robust").to_toml().replace('builtin = "puma560"', 'urdf = "arms/puma560.urdf"')
    os.chdir(REPO)
    mine = rled.Scenario.from_toml(text.replace('name = "puma560_robust"', 'name = "my_puma"'))
    assert mine.name == "my_puma" and str(REPO / "arms" / "puma560.urdf") in mine.to_toml()
    os.chdir(workdir)
    assert rled.simulate(mine, t_end=0.002).num_rows == trajectory.num_rows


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
    kept = workdir / "kept.arrow"
    rled.sweep("mc_robust_box50", arms=4, progress=False, out=kept, **QUICK)
    again = rled.rerun(kept, arm=2)
    assert again.num_rows > 0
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
