"""What a Python user is told, checked against files rled just wrote.

Run by tests/python_interop.rs as

    python check_docs.py REPO WORKDIR

with WORKDIR holding the files the docs name (results/...). It

1. runs every ```python block of README.md and docs/*.md, extracted from
   the docs themselves (so docs and test cannot drift), with WORKDIR as the
   current folder;
2. holds the results files to the column tables of docs/results.md: every
   column a file has is documented, with the documented type, a column
   documented as never null has no null, one that may be null is nullable,
   and every documented column that is not conditional is in the file;
3. checks that pyarrow (schema and footer) and polars see the same columns
   and the run metadata.

Exit status 0 when everything holds; otherwise every failure is printed.
"""

import contextlib
import io
import os
import re
import sys
from pathlib import Path

import polars as pl
import pyarrow as pa
import pyarrow.ipc as ipc

failures = []


def fail(message):
    failures.append(message)
    print("FAIL:", message)


def snippets(repo):
    """(file, line, code) of every ```python block of README.md and docs/*.md."""
    files = [repo / "README.md"] + sorted((repo / "docs").glob("*.md"))
    for path in files:
        lines = path.read_text(encoding="utf-8").splitlines()
        i = 0
        while i < len(lines):
            if lines[i].strip() == "```python":
                start = i + 1
                j = start
                while j < len(lines) and lines[j].strip() != "```":
                    j += 1
                yield path.relative_to(repo), start + 1, "\n".join(lines[start:j])
                i = j
            i += 1


def run_snippets(repo):
    count = 0
    for where, line, code in snippets(repo):
        count += 1
        # Every results file a snippet reads must be one the test made.
        for name in re.findall(r'"(results/[^"]+\.arrow)"', code):
            if not Path(name).exists():
                fail(f"{where}:{line}: the snippet reads {name}, which the test did not make (add it to tests/python_interop.rs)")
        out = io.StringIO()
        try:
            with contextlib.redirect_stdout(out):
                exec(compile(code, f"{where}:{line}", "exec"), {"__name__": "__snippet__"})
        except Exception as e:  # noqa: BLE001 - any failure of a documented snippet is a finding
            fail(f"{where}:{line}: the snippet raises {type(e).__name__}: {e}")
        else:
            print(f"ok: {where}:{line} ({len(out.getvalue().splitlines())} lines of output)")
    if count == 0:
        fail("no ```python snippet found in README.md or docs/*.md")


TYPES = {"u64": pa.uint64(), "f64": pa.float64(), "utf8": pa.string(), "bool": pa.bool_()}


def documented_columns(text, heading):
    """The column table under `heading` of docs/results.md: a list of
    (pattern, type, null_when) with the names as regular expressions."""
    section = text.split(heading, 1)[1]
    rows = []
    started = False
    for line in section.splitlines():
        if line.startswith("| column |"):
            started = True
            continue
        if not started:
            continue
        if not line.startswith("|"):
            if rows:
                break
            continue
        if line.startswith("|---"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        names, kind = cells[0], cells[1]
        null_when = cells[2] if len(cells) > 3 else None
        for name in re.findall(r"`([^`]+)`", names):
            # <j>, <h>, <name>, <x>: a family of columns.
            pattern = re.sub(r"<\w+>", r"\\w+", name)
            rows.append((name, re.compile(pattern + r"$"), kind, null_when))
    return rows


def check_table(path, documented, conditional_words):
    reader = ipc.open_file(path)
    table = reader.read_all()
    schema = table.schema
    for field in schema:
        # The exact name first, then a family.
        matches = sorted((r for r in documented if r[1].match(field.name)), key=lambda r: "<" in r[0])
        if not matches:
            fail(f"{path}: column {field.name} is not documented in docs/results.md")
            continue
        name, _, kind, null_when = matches[0]
        if kind not in TYPES:
            fail(f"docs/results.md: column {name} has the unknown type {kind!r}")
        elif field.type != TYPES[kind]:
            fail(f"{path}: column {field.name} is {field.type}, documented as {kind}")
        if null_when is not None:
            if null_when == "never":
                if table.column(field.name).null_count:
                    fail(f"{path}: column {field.name} has {table.column(field.name).null_count} nulls, documented as never null")
            elif not field.nullable:
                fail(f"{path}: column {field.name} is not nullable, documented as null when {null_when}")
    # Every unconditional documented column is there.
    for name, pattern, _, _ in documented:
        if "<" in name:
            continue
        if not any(pattern.match(f.name) for f in schema) and not conditional_words(name):
            fail(f"{path}: the documented column {name} is missing")
    return reader


def check_metadata(path, keys, footer=()):
    """`keys` in the schema (as pyarrow reads it from the footer, and as a
    stream reader reads it from the file's start), `footer` in the footer's
    custom metadata."""
    reader = ipc.open_file(path)
    with open(path, "rb") as f:
        data = f.read()
    # The stream after the magic and the writer's padding (its first message
    # starts with the continuation marker at a multiple of 8): the schema at
    # the file's start.
    start = next(i for i in range(8, 256, 8) if data[i : i + 4] == b"\xff\xff\xff\xff")
    stream_schema = ipc.open_stream(pa.BufferReader(data[start:])).schema
    for key in keys:
        k = key.encode()
        if k not in (reader.schema.metadata or {}):
            fail(f"{path}: metadata {key} is not in the footer's schema")
        if k not in (stream_schema.metadata or {}):
            fail(f"{path}: metadata {key} is not in the schema at the file's start")
    for key in footer:
        if key.encode() not in (reader.metadata or {}):
            fail(f"{path}: metadata {key} is not in the footer's custom metadata")
    frame = pl.read_ipc(path)
    if frame.columns != reader.schema.names:
        fail(f"{path}: polars sees the columns {frame.columns[:5]}…, pyarrow {reader.schema.names[:5]}…")
    if frame.height != reader.read_all().num_rows:
        fail(f"{path}: polars sees {frame.height} rows, pyarrow {reader.read_all().num_rows}")


def main():
    repo, workdir = Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve()
    os.chdir(workdir)
    run_snippets(repo)
    text = (repo / "docs" / "results.md").read_text(encoding="utf-8")
    sweep = documented_columns(text, "## Sweep results")
    # Columns that only a design sweep has.
    design_only = lambda name: name == "design"  # noqa: E731
    check_table("results/mc_robust_box50.arrow", sweep, design_only)
    worst = sweep + documented_columns(text, "## Worst-case search results")
    check_table("results/mc_robust_box50_worst-e_tail_max.arrow", worst, design_only)
    trajectory = documented_columns(text, "## `trajectory.arrow`")
    # The trajectory table has no type column: every column is f64.
    trajectory = [(n, p, "f64", None) for n, p, _, _ in trajectory]
    check_table("results/paper_fig2/trajectory.arrow", trajectory, lambda name: False)
    check_metadata("results/mc_robust_box50.arrow", ["rled.run", "rled.version", "rled.seed"], ["rled.elapsed_s", "rled.threads"])
    check_metadata("results/mc_robust_box50_worst-e_tail_max.arrow", ["rled.run", "rled.objective"])
    check_metadata("results/paper_fig2/trajectory.arrow", ["rled.run", "rled.stats", "rled.version"])
    if failures:
        print(f"{len(failures)} failures")
        sys.exit(1)
    print("all documented Python and schemas hold")


if __name__ == "__main__":
    main()
