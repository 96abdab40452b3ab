//! A self-contained HTML page: inline SVG figures and tables, no external resources.

use std::fmt::Write as _;

/// Escape text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// An SVG document made fit for inlining: the namespace URL is dropped (HTML5 parsers
/// put `<svg>` in the SVG namespace themselves, and the page must name no URL) and the
/// fixed size becomes a responsive width.
pub fn inline_svg(svg: &str) -> String {
    let body = svg.trim_start_matches(|c: char| c != '<');
    let body = body
        .strip_prefix("<?xml")
        .and_then(|rest| rest.split_once("?>").map(|(_, r)| r.trim_start()))
        .unwrap_or(body);
    let Some(end) = body.find('>') else {
        return String::new();
    };
    let (open, rest) = body.split_at(end);
    let mut attrs = String::new();
    let mut view_box = String::new();
    // Keep only viewBox from the opening tag.
    if let Some(i) = open.find("viewBox=\"") {
        let v = &open[i + 9..];
        if let Some(j) = v.find('"') {
            view_box = v[..j].to_string();
        }
    }
    if !view_box.is_empty() {
        let _ = write!(attrs, " viewBox=\"{view_box}\"");
    }
    format!("<svg{attrs} role=\"img\" style=\"width:100%;height:auto\"{rest}")
}

/// Escaped text with `code` spans (pairs of backticks) as `<code>`.
fn inline(s: &str) -> String {
    let mut out = String::new();
    for (i, part) in escape(s).split('`').enumerate() {
        if i % 2 == 1 {
            let _ = write!(out, "<code>{part}</code>");
        } else {
            out.push_str(part);
        }
    }
    out
}

/// A tiny Markdown subset (headings, pipe tables, paragraphs, `code` spans) to HTML, for
/// summary.md and the report's text sections.
pub fn markdown_to_html(md: &str, heading_offset: usize) -> String {
    let mut out = String::new();
    let mut in_table = false;
    let mut header_done = false;
    for line in md.lines() {
        let l = line.trim();
        if l.starts_with('|') {
            if !in_table {
                out.push_str("<table>\n");
                in_table = true;
                header_done = false;
            }
            if l.trim_matches(|c| c == '|' || c == '-' || c == ' ' || c == ':')
                .is_empty()
            {
                continue;
            }
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            let tag = if header_done { "td" } else { "th" };
            out.push_str("<tr>");
            for c in cells {
                let _ = write!(out, "<{tag}>{}</{tag}>", inline(c));
            }
            out.push_str("</tr>\n");
            header_done = true;
            continue;
        }
        if in_table {
            out.push_str("</table>\n");
            in_table = false;
        }
        if l.is_empty() {
            continue;
        }
        let hashes = l.chars().take_while(|c| *c == '#').count();
        if hashes > 0 && l[hashes..].starts_with(' ') {
            let level = (hashes + heading_offset).min(6);
            let _ = writeln!(out, "<h{level}>{}</h{level}>", escape(l[hashes..].trim()));
        } else {
            let _ = writeln!(out, "<p>{}</p>", inline(l));
        }
    }
    if in_table {
        out.push_str("</table>\n");
    }
    out
}

/// Inline style sheet of the page.
pub const CSS: &str = "body{font-family:'DejaVu Sans',sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}\
th,td{border:1px solid #bbb;padding:0.3em 0.6em;text-align:left}\
th{background:#f0f0f0}\
figure{margin:1.5em 0;border-top:1px solid #ddd;padding-top:0.8em}\
figcaption{font-size:0.9em;color:#555;margin-top:0.3em}\
h1{font-size:1.6em}h2{font-size:1.3em;margin-top:2em}";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_svg_drops_the_namespace_url_and_keeps_content() {
        let s = "<svg width=\"10\" height=\"20\" viewBox=\"0 0 10 20\" xmlns=\"http://www.w3.org/2000/svg\">\n<rect/>\n</svg>\n";
        let o = inline_svg(s);
        assert!(!o.contains("http"), "{o}");
        assert!(o.starts_with("<svg viewBox=\"0 0 10 20\""), "{o}");
        assert!(o.contains("<rect/>") && o.trim_end().ends_with("</svg>"));
    }

    #[test]
    fn markdown_tables_and_headings_convert() {
        let h = markdown_to_html(
            "# T <1>\n\ntext & `more`\n\n| a | `b` |\n|---|---|\n| 1 | 2 |\n",
            1,
        );
        assert_eq!(
            h,
            "<h2>T &lt;1&gt;</h2>\n<p>text &amp; <code>more</code></p>\n<table>\n<tr><th>a</th><th><code>b</code></th></tr>\n<tr><td>1</td><td>2</td></tr>\n</table>\n"
        );
    }
}
