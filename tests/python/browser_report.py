"""A report.html in a real headless Chromium, driven by Playwright.

Run by tests/browser.rs as

    python browser_report.py CHROMIUM REPORT.html ROWS SCREENSHOT.png

where ROWS is a comma-separated list of the body-row counts the page's
tables must have, in order (counted from report.md by the test). The page
must load from disk with no console error or warning, no uncaught
exception, and no request but the file itself and its data: URIs; every
image must decode; a click on a numeric column's header must sort that
column ascending, a second click descending; the screenshot (the first
screenful) must not be blank. Exit status 0 when all of that holds.
"""

import struct
import sys
import zlib
from pathlib import Path

from playwright.sync_api import sync_playwright

FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def png_pixels(data):
    """(width, height, rows of bytes) of an 8-bit RGB or RGBA PNG, unfiltered."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos : pos + 8])
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    width, height, depth, color = header[:4]
    assert depth == 8 and color in (2, 6), f"PNG depth {depth} color type {color}"
    bpp = 3 if color == 2 else 4
    raw = zlib.decompress(idat)
    stride = width * bpp
    rows, prev = [], bytearray(stride)
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return width, height, bpp, rows


def main():
    chromium, report, rows, shot = sys.argv[1:5]
    expected = [int(n) for n in rows.split(",") if n]
    url = Path(report).resolve().as_uri()
    problems, requests = [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=FLAGS)
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type in ("error", "warning") else None)
        page.on("pageerror", lambda e: problems.append(f"uncaught: {e}"))
        page.on("request", lambda r: requests.append(r.url))
        page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
        page.goto(url, wait_until="load")
        outside = [u for u in requests if u != url and not u.startswith("data:")]
        if outside:
            problems.append(f"the page fetched {outside}")
        counts = page.eval_on_selector_all("table", "ts => ts.map(t => t.tBodies.length ? t.tBodies[0].rows.length : 0)")
        if counts != expected:
            problems.append(f"table body rows {counts}, expected {expected}")
        broken = page.eval_on_selector_all("img", "is => is.filter(i => !i.complete || i.naturalWidth === 0).length")
        images = page.eval_on_selector_all("img", "is => is.length")
        if broken or images == 0:
            problems.append(f"{broken} of {images} images do not decode")
        # Sorting: the first table with three or more rows and a column of
        # numbers; one click ascending, another descending.
        column = page.evaluate(
            """() => {
            const tables = [...document.querySelectorAll('table')];
            for (let t = 0; t < tables.length; t++) {
                const body = tables[t].tBodies[0];
                if (!body || body.rows.length < 3) continue;
                for (let c = 0; c < body.rows[0].cells.length; c++) {
                    const all = [...body.rows].every(r => !isNaN(parseFloat(r.cells[c].textContent.replace(/\\u2212/g, '-'))));
                    const distinct = new Set([...body.rows].map(r => r.cells[c].textContent)).size;
                    if (all && distinct > 2) return [t, c];
                }
            }
            return null;
        }"""
        )
        if column is None:
            problems.append("no table with a numeric column to sort")
        else:
            t, c = column
            header = page.locator("table").nth(t).locator("thead th").nth(c)
            read = f"""() => [...document.querySelectorAll('table')[{t}].tBodies[0].rows]
                        .map(r => parseFloat(r.cells[{c}].textContent.replace(/\\u2212/g, '-')))"""
            header.click()
            up = page.evaluate(read)
            header.click()
            down = page.evaluate(read)
            if up != sorted(up) or down != sorted(down, reverse=True):
                problems.append(f"table {t} column {c} does not sort: {up} / {down}")
            if header.get_attribute("aria-sort") != "descending":
                problems.append("the sorted header does not say so (aria-sort)")
        page.screenshot(path=shot)
        browser.close()
    width, height, bpp, pixels = png_pixels(Path(shot).read_bytes())
    # Not blank: a real page has many distinct colours and ink on most of its height.
    colours = set()
    inked_rows = 0
    for row in pixels[::4]:
        px = {row[i : i + 3] for i in range(0, len(row), bpp * 4)}
        colours |= px
        inked_rows += any(p != b"\xff\xff\xff" for p in px)
    if len(colours) < 50 or inked_rows < len(pixels[::4]) // 4:
        problems.append(f"the screenshot looks blank: {len(colours)} colours, ink on {inked_rows} of {len(pixels[::4])} sampled rows")
    for p in problems:
        print("FAIL:", p)
    print(f"{len(counts)} tables, {images} images, screenshot {width}x{height}, {len(colours)} colours")
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
