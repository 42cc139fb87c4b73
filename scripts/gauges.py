#!/usr/bin/env python3
"""Architecture gauges of the library (issue 26): how much of it is public,
how large its rooms are, and which imports go up the layer order.

    python3 scripts/gauges.py [SRC_DIR]

Counts, over src/**/*.rs:
- in the library (outside src/cli and src/main.rs, the binary), bare `pub` items (fn, struct, enum, const, static, type, trait, mod, use,
  macro re-exports) and bare `pub` fields, beside `pub(crate)`/`pub(super)`;
- files over 600 lines and functions over 100 lines (by brace matching);
- upward imports: `crate::X` in a module that stands above X in the layer
  list of src/lib.rs (read from its doc comment, so this cannot drift).
It reads text and guesses nothing it cannot see: macros that generate items
count as the lines written, not what they expand to.
"""
import pathlib
import re
import sys

src = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "src")
every_file = sorted(src.rglob("*.rs"))
files = [p for p in every_file if "cli" not in p.relative_to(src).parts[:1] and p.name != "main.rs"]

item = re.compile(r"^\s*pub\s+(?:unsafe\s+|const\s+(?=fn)|async\s+)*(fn|struct|enum|const|static|type|trait|mod|use|union)\b")
field = re.compile(r"^\s*pub\s+[A-Za-z_][A-Za-z0-9_]*\s*:")
restricted = re.compile(r"^\s*pub\((crate|super|in [^)]*)\)")
fn_start = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?(?:const\s+|unsafe\s+|async\s+|extern\s+\"C\"\s+)*fn\s+(\w+)")

bare_items = bare_fields = restricted_count = 0
big_files, long_fns = [], []
for path in every_file:
    library = path in files
    lines = path.read_text().splitlines()
    if len(lines) > 600:
        big_files.append((len(lines), str(path)))
    for i, line in enumerate(lines):
        if not library:
            pass
        elif restricted.match(line):
            restricted_count += 1
        elif item.match(line):
            bare_items += 1
        elif field.match(line):
            bare_fields += 1
        m = fn_start.match(line)
        if m:
            depth, opened = 0, False
            for j in range(i, len(lines)):
                code = re.sub(r"//.*", "", lines[j])
                code = re.sub(r"'(?:\\.|[^\\'])'", "", code)
                code = re.sub(r'"(?:\\.|[^"\\])*"', '""', code)
                depth += code.count("{") - code.count("}")
                if "{" in code:
                    opened = True
                if opened and depth <= 0:
                    break
                if not opened and code.rstrip().endswith(";"):
                    break
            length = j - i + 1
            if opened and length > 100:
                long_fns.append((length, f"{path}:{i + 1} {m.group(1)}"))

# The layer order, as src/lib.rs states it: "- [`name`] — …" lines.
lib = (src / "lib.rs").read_text()
order = re.findall(r"^//!\s*-\s*\[`(\w+)`\]", lib, re.M)
rank = {name: k for k, name in enumerate(order)}
upward = []
for path in files:
    rel = path.relative_to(src).parts
    top = rel[0].removesuffix(".rs")
    if top not in rank:
        continue
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if line.lstrip().startswith("//"):
            continue
        for used in re.findall(r"crate::(\w+)", line):
            if used in rank and rank[used] > rank[top]:
                upward.append(f"{path}:{n} {top} uses {used}")

print(f"bare pub items: {bare_items}")
print(f"bare pub fields: {bare_fields}")
print(f"pub(crate)/pub(super)/pub(in): {restricted_count}")
print(f"files over 600 lines: {len(big_files)}")
for n, p in sorted(big_files, reverse=True):
    print(f"  {n:5} {p}")
print(f"functions over 100 lines: {len(long_fns)}")
for n, p in sorted(long_fns, reverse=True):
    print(f"  {n:5} {p}")
print(f"layer order (src/lib.rs): {' > '.join(order)}")
print(f"upward imports: {len(upward)}")
for u in upward:
    print(f"  {u}")
