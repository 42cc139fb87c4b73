"""Ctrl-C during a sweep: KeyboardInterrupt within about a second, no files left."""

import os
import selectors
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

CHILD = textwrap.dedent(
    """
    import sys, time
    import rled
    print("started", flush=True)
    t0 = time.monotonic()
    try:
        # Minutes of work: only the interrupt ends it early.
        rled.sweep("mc_robust_box50", arms=4000, check_dt=0, progress=False, out=sys.argv[1] or None)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(0)
    print("finished", flush=True)
    sys.exit(1)
    """
)


def run_and_interrupt(tmp_path: Path, out: str):
    """Starts the child, interrupts it 1.5 s into its sweep, and returns its
    output, the seconds from SIGINT to its exit, and its exit status."""
    env = dict(os.environ, TMPDIR=str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    child = subprocess.Popen([sys.executable, "-c", CHILD, out], stdout=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    # Its first line, with a deadline (a child that never starts fails the test, not the suite).
    ready = selectors.DefaultSelector()
    ready.register(child.stdout, selectors.EVENT_READ)
    assert ready.select(timeout=60), "the child did not start its sweep"
    assert child.stdout.readline().strip() == "started"
    time.sleep(1.5)
    sent = time.monotonic()
    child.send_signal(signal.SIGINT)
    try:
        rest, _ = child.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        child.kill()
        raise AssertionError("the sweep went on for a minute after SIGINT")
    return rest.strip(), time.monotonic() - sent, child.returncode


def test_ctrl_c_raises_keyboard_interrupt_and_leaves_no_files(tmp_path):
    line, stopped, code = run_and_interrupt(tmp_path, "")
    assert line == "interrupted" and code == 0, line
    # The bound is loose for a shared machine (it includes the child's
    # exit); a sweep that ignored the interrupt would run for minutes.
    assert stopped < 5.0, f"stopped {stopped:.2f} s after SIGINT"
    assert list((tmp_path / "tmp").iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tmp"]


def test_ctrl_c_with_an_output_file_leaves_only_the_checkpoint(tmp_path):
    out = tmp_path / "results" / "sweep.arrow"
    line, stopped, code = run_and_interrupt(tmp_path, str(out))
    assert line == "interrupted" and code == 0, line
    assert stopped < 5.0, f"stopped {stopped:.2f} s after SIGINT"
    assert not out.exists()
    # No temporary file beside it: only the checkpoint, which `resume=True`
    # continues from.
    assert sorted(p.name for p in out.parent.iterdir()) == [".sweep.arrow.partial"]
    assert list((tmp_path / "tmp").iterdir()) == []


TWO = textwrap.dedent(
    """
    import sys, threading, time
    import rled
    other = {}
    def run_other():
        try:
            other["rows"] = rled.sweep("mc_robust_box50", arms=8, t_end=2.0, check_dt=0, progress=False).num_rows
        except BaseException as e:
            other["error"] = repr(e)
    thread = threading.Thread(target=run_other)
    thread.start()
    time.sleep(0.2)
    print("started", flush=True)
    try:
        rled.sweep("mc_robust_box50", arms=4000, check_dt=0, progress=False)
    except KeyboardInterrupt:
        thread.join()
        print("interrupted", other, flush=True)
        sys.exit(0)
    sys.exit(1)
    """
)


def test_ctrl_c_stops_the_main_threads_call_and_no_other(tmp_path):
    global CHILD
    saved, CHILD = CHILD, TWO
    try:
        line, stopped, code = run_and_interrupt(tmp_path, "")
    finally:
        CHILD = saved
    assert code == 0 and line == "interrupted {'rows': 8}", line
    assert stopped < 60
