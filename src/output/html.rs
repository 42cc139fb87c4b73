//! `report.html`: a report's markdown as one self-contained page. The
//! figures are inline (PNG data URIs), the style sheet and the script are
//! inline, and nothing is fetched, so the file opens from disk in any
//! browser, is mailed or archived alone, and shows the same thing in ten
//! years. Every table sorts by a click on (or Enter in) a column's header:
//! numbers as numbers, text as text.

use pulldown_cmark::{html, CowStr, Event, Options, Parser, Tag};
use std::path::Path;

/// The page of `markdown` (a report whose images are files in `dir`, named
/// relative to it). An image that cannot be read is an error: the page
/// never points at a missing resource.
pub(crate) fn page(title: &str, markdown: &str, dir: &Path) -> Result<String, String> {
    let mut failure = None;
    let events = Parser::new_ext(markdown, Options::ENABLE_TABLES).map(|event| match event {
        Event::Start(Tag::Image { link_type, dest_url, title, id }) => {
            let uri = match std::fs::read(dir.join(dest_url.as_ref())) {
                Ok(bytes) => format!("data:{};base64,{}", media_type(&dest_url), base64(&bytes)),
                Err(e) => {
                    failure.get_or_insert(format!("{}: {e}", dir.join(dest_url.as_ref()).display()));
                    String::new()
                }
            };
            Event::Start(Tag::Image { link_type, dest_url: CowStr::from(uri), title, id })
        }
        // Nothing in a report is markup: whatever looks like HTML is text.
        Event::Html(text) | Event::InlineHtml(text) => Event::Text(text),
        other => other,
    });
    let mut body = String::new();
    html::push_html(&mut body, events);
    if let Some(why) = failure {
        return Err(format!("a figure of the report cannot be read: {why}"));
    }
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<main>\n{body}</main>\n<script>{SCRIPT}</script>\n</body>\n</html>\n",
        escape(title)
    ))
}

fn media_type(name: &str) -> &'static str {
    match name.rsplit('.').next().map(str::to_ascii_lowercase).as_deref() {
        Some("png") => "image/png",
        Some("svg") => "image/svg+xml",
        Some("jpg" | "jpeg") => "image/jpeg",
        _ => "application/octet-stream",
    }
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Standard base64 (RFC 4648, with padding).
pub(crate) fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

const STYLE: &str = r#"
body { font: 15px/1.5 system-ui, -apple-system, "Segoe UI", sans-serif; color: #1a1a1a; background: #fff; margin: 0; }
main { max-width: 1100px; margin: 0 auto; padding: 1.5em 2em 4em; }
h1, h2, h3 { line-height: 1.25; } h2 { border-bottom: 1px solid #ddd; padding-bottom: .2em; margin-top: 2em; }
code { font: 13px ui-monospace, "DejaVu Sans Mono", monospace; background: #f3f3f3; padding: .1em .3em; border-radius: 3px; }
table { border-collapse: collapse; margin: 1em 0; font-size: 13px; display: block; overflow-x: auto; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: left; white-space: nowrap; }
th { background: #f0f0f0; cursor: pointer; user-select: none; position: sticky; top: 0; }
th:focus { outline: 2px solid #4a7bd0; }
th[aria-sort="ascending"]::after { content: " \25B2"; } th[aria-sort="descending"]::after { content: " \25BC"; }
tbody tr:nth-child(even) { background: #fafafa; } tbody tr:hover { background: #eef4ff; }
img { max-width: 100%; height: auto; border: 1px solid #eee; margin: .5em 0; }
"#;

/// Sorting: a header click (or Enter) sorts its table's rows by that
/// column, ascending then descending; cells that read as numbers (1.3e-4,
/// −0.51) sort as numbers, the rest as text, numbers first.
const SCRIPT: &str = r#"
(function () {
  function key(cell) {
    var text = cell.textContent.trim().replace(/\u2212/g, "-");
    var value = parseFloat(text);
    return isNaN(value) ? { n: false, v: text } : { n: true, v: value };
  }
  function compare(a, b) {
    if (a.n && b.n) return a.v - b.v;
    if (a.n !== b.n) return a.n ? -1 : 1;
    return a.v.localeCompare(b.v);
  }
  function sort(table, column, header) {
    var body = table.tBodies[0];
    if (!body) return;
    var order = header.getAttribute("aria-sort") === "ascending" ? "descending" : "ascending";
    Array.prototype.forEach.call(header.parentNode.cells, function (c) { c.removeAttribute("aria-sort"); });
    header.setAttribute("aria-sort", order);
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (x, y) {
      var c = compare(key(x.cells[column]), key(y.cells[column]));
      return order === "ascending" ? c : -c;
    });
    rows.forEach(function (r) { body.appendChild(r); });
  }
  Array.prototype.forEach.call(document.querySelectorAll("table"), function (table) {
    if (!table.tHead) return;
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (header, column) {
      header.tabIndex = 0;
      header.title = "sort by this column";
      header.addEventListener("click", function () { sort(table, column, header); });
      header.addEventListener("keydown", function (e) { if (e.key === "Enter") sort(table, column, header); });
    });
  });
})();
"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_4648_test_vectors() {
        for (plain, encoded) in
            [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("fooba", "Zm9vYmE="), ("foobar", "Zm9vYmFy")]
        {
            assert_eq!(base64(plain.as_bytes()), encoded);
        }
    }

    #[test]
    fn the_page_inlines_its_figures_and_refuses_a_missing_one() {
        let dir = std::env::temp_dir().join(format!("rled-html-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("a.png"), b"\x89PNG fake").unwrap();
        let md = "# T <b>\n\n| x | y |\n|---|---|\n| 1 | <script>alert(1)</script> |\n\n![a.png](a.png)\n";
        let page = page("t & u", md, &dir).unwrap();
        assert!(page.contains(&format!("src=\"data:image/png;base64,{}\"", base64(b"\x89PNG fake"))));
        assert!(page.contains("<table>") && page.contains("<title>t &amp; u</title>"));
        // Text that looks like markup stays text.
        assert!(!page.contains("<script>alert") && !page.contains("<b>"));
        // No reference leaves the file.
        assert!(!page.contains("src=\"a.png\"") && !page.contains("http"));
        let missing = super::page("t", "![b.png](b.png)", &dir).unwrap_err();
        assert!(missing.contains("b.png"), "{missing}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
