"""The type stubs: mypy accepts a correct use of the API and rejects a wrong one."""

import subprocess
import sys
import textwrap

GOOD = textwrap.dedent(
    """
    import pyarrow as pa
    import rled
    s: rled.Scenario = rled.Scenario.load("mc_robust_box50").with_(eps_e=5.0)
    t: pa.Table = rled.sweep(s, arms=10, design={"k_l": [10.0, 20.0]})
    table, arm = rled.worst(s, budget=64)
    name: str = arm.name
    """
)
BAD = 'import rled\nrled.sweep("mc_robust_box50", arms="ten")\n'


def mypy(tmp_path, code):
    path = tmp_path / "use.py"
    path.write_text(code)
    return subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental", "--disable-error-code", "import-untyped", str(path)], capture_output=True, text=True)


def test_stubs_type_check(tmp_path):
    good = mypy(tmp_path, GOOD)
    assert good.returncode == 0, good.stdout + good.stderr
    bad = mypy(tmp_path, BAD)
    assert bad.returncode != 0 and "arms" in bad.stdout, bad.stdout
