"""Shared by the pytest suite of the rled package.

The command-line binary the API is held against is RLED_BIN, or the
workspace's target/release/rled (which `cargo build --release` makes).
"""

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def rled_bin() -> Path:
    path = Path(os.environ.get("RLED_BIN", REPO / "target" / "release" / "rled"))
    if not path.is_file():
        pytest.fail(f"no rled binary at {path}: build it (cargo build --release) or set RLED_BIN")
    return path


@pytest.fixture()
def workdir(tmp_path, monkeypatch) -> Path:
    """A fresh working folder, also the process's temporary folder, so that
    a test sees every file a call leaves."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.chdir(tmp_path)
    return tmp_path
