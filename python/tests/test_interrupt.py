"""Ctrl-C during a sweep: KeyboardInterrupt within about a second, no files left."""

import os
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
    env = dict(os.environ, TMPDIR=str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    child = subprocess.Popen([sys.executable, "-c", CHILD, out], stdout=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    assert child.stdout.readline().strip() == "started"
    time.sleep(1.5)
    sent = time.monotonic()
    child.send_signal(signal.SIGINT)
    line = child.stdout.readline().strip()
    stopped = time.monotonic() - sent
    child.wait(timeout=60)
    return line, stopped, child.returncode


def test_ctrl_c_raises_keyboard_interrupt_and_leaves_no_files(tmp_path):
    line, stopped, code = run_and_interrupt(tmp_path, "")
    assert line == "interrupted" and code == 0
    # The bound is loose for a shared machine; a sweep that ignored the
    # interrupt would run for minutes.
    assert stopped < 5.0, f"stopped {stopped:.2f} s after SIGINT"
    assert list((tmp_path / "tmp").iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tmp"]


def test_ctrl_c_with_an_output_file_leaves_only_the_checkpoint(tmp_path):
    out = tmp_path / "results" / "sweep.arrow"
    line, stopped, code = run_and_interrupt(tmp_path, str(out))
    assert line == "interrupted" and code == 0
    assert stopped < 5.0, f"stopped {stopped:.2f} s after SIGINT"
    assert not out.exists()
    # No temporary file beside it: only the checkpoint of its finished
    # batches, which `resume=True` continues from.
    assert [p.name for p in out.parent.iterdir() if p.name != ".sweep.arrow.partial"] == []
    assert list((tmp_path / "tmp").iterdir()) == []
