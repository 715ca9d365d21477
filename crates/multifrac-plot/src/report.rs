//! `report.html`: one self-contained page (figures inlined as base64 PNG data URIs, inline
//! CSS, no external references) with the inputs, the summary, the figures and the step table.

use crate::figures::{FigureEntry, SummaryTable};
use crate::results::{Elimination, LoadStep};
use crate::PlotError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Standard base64 (RFC 4648 §4, with `=` padding), enough for data URIs.
pub(crate) fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Escapes text for HTML element content and attribute values.
pub(crate) fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// Summary values as a reader wants them: strings bare, integers exact, other numbers to four
/// significant digits, lists comma-separated (long ones shortened), objects as `key: value`.
fn show_value(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Null => "—".into(),
        serde_json::Value::Number(n) if n.is_i64() || n.is_u64() => n.to_string(),
        serde_json::Value::Number(n) => n.as_f64().map_or_else(|| n.to_string(), significant),
        serde_json::Value::Array(a) if a.is_empty() => "none".into(),
        serde_json::Value::Array(a) if a.len() > 24 => {
            let head: Vec<String> = a.iter().take(20).map(show_value).collect();
            format!("{}, … ({} values)", head.join(", "), a.len())
        }
        serde_json::Value::Array(a) => a.iter().map(show_value).collect::<Vec<_>>().join(", "),
        serde_json::Value::Object(o) => o.iter().map(|(k, v)| format!("{k}: {}", show_value(v))).collect::<Vec<_>>().join("; "),
        other => other.to_string(),
    }
}

/// `x` with four significant digits, without a trailing exponent for ordinary magnitudes.
fn significant(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return x.to_string();
    }
    let digits = 3 - x.abs().log10().floor() as i32;
    if (-3..=6).contains(&(3 - digits)) {
        format!("{:.*}", digits.max(0) as usize, x)
    } else {
        format!("{x:.3e}")
    }
}

const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;\
max-width:1000px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
h1{font-size:1.6em;border-bottom:2px solid #1f77b4;padding-bottom:.2em}\
h2{font-size:1.25em;margin-top:1.8em;color:#1f4e79}\
table{border-collapse:collapse;margin:.5em 0}\
td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}\
th{background:#eef3f8}td.k,th.k{text-align:left}\
tbody tr:nth-child(even){background:#f8f8f8}\
pre{background:#f4f4f4;border:1px solid #ddd;padding:.8em;overflow-x:auto}\
figure{margin:1.5em 0}figure img{max-width:100%;height:auto;border:1px solid #ddd}\
figcaption{font-size:.92em;color:#444}.steps{max-height:32em;overflow-y:auto}";

/// What the report shows; every part is optional and is replaced by a note when absent.
pub(crate) struct ReportInput<'a> {
    pub title: String,
    pub summary: Option<&'a serde_json::Map<String, serde_json::Value>>,
    pub config: Option<String>,
    pub figures: &'a [FigureEntry],
    pub tables: &'a [SummaryTable],
    pub notes: &'a [String],
    pub steps: Option<&'a [LoadStep]>,
    pub eliminated: Option<&'a [Elimination]>,
}

/// Writes `dir/report.html` and returns its path.
pub(crate) fn write_report(dir: &Path, r: &ReportInput) -> Result<PathBuf, PlotError> {
    let mut h = String::new();
    // `write!` into a String cannot fail; the results are ignored on purpose.
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{t}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{t}</h1>\n",
        t = escape(&r.title)
    );
    // First things first: the load–displacement figure opens the report.
    let first = r.figures.iter().position(|f| f.name == "load_displacement");
    if let Some(k) = first {
        figure(&mut h, &r.figures[k])?;
    }
    h.push_str("<h2 id=\"summary\">Summary</h2>\n");
    match r.summary {
        Some(m) => {
            // Nested objects (the timing) get their own table below.
            let table = |h: &mut String, rows: &mut dyn Iterator<Item = (&String, &serde_json::Value)>| {
                h.push_str("<table>\n<tbody>\n");
                for (k, v) in rows {
                    let _ = writeln!(h, "<tr><td class=\"k\">{}</td><td class=\"k\">{}</td></tr>", escape(k), escape(&show_value(v)));
                }
                h.push_str("</tbody>\n</table>\n");
            };
            table(&mut h, &mut m.iter().filter(|(_, v)| !v.is_object()));
            for (k, v) in m.iter().filter(|(_, v)| v.is_object()) {
                let title = if k == "timing" { "Timing (seconds; counts where named)".to_string() } else { k.clone() };
                let _ = writeln!(h, "<h3 id=\"{}\">{}</h3>", escape(k), escape(&title));
                if let Some(o) = v.as_object() {
                    table(&mut h, &mut o.iter());
                }
            }
        }
        None => h.push_str("<p>No summary.json in this directory.</p>\n"),
    }
    h.push_str("<h2 id=\"inputs\">Inputs</h2>\n");
    match &r.config {
        Some(c) => {
            let _ = writeln!(h, "<p>config.toml</p>\n<pre>{}</pre>", escape(c));
        }
        None => h.push_str("<p>No config.toml copy in this directory.</p>\n"),
    }
    h.push_str("<h2 id=\"figures\">Figures</h2>\n");
    if r.figures.is_empty() {
        h.push_str("<p>No figures could be drawn from this directory.</p>\n");
    }
    for (k, f) in r.figures.iter().enumerate() {
        if Some(k) != first {
            figure(&mut h, f)?;
        }
    }
    for t in r.tables {
        let _ = writeln!(h, "<h3 id=\"{}\">{}</h3>\n<div class=\"steps\">\n<table>\n<thead>\n<tr>", escape(&t.id), escape(&t.title));
        for c in &t.header {
            let _ = write!(h, "<th>{}</th>", escape(c));
        }
        h.push_str("</tr>\n</thead>\n<tbody>\n");
        for row in &t.rows {
            h.push_str("<tr>");
            for c in row {
                let _ = write!(h, "<td>{}</td>", escape(c));
            }
            h.push_str("</tr>\n");
        }
        h.push_str("</tbody>\n</table>\n</div>\n");
    }
    if !r.notes.is_empty() {
        h.push_str("<h2 id=\"notes\">Notes</h2>\n<ul>\n");
        for n in r.notes {
            let _ = writeln!(h, "<li>{}</li>", escape(n));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("<h2 id=\"steps\">Per-step results</h2>\n");
    match r.steps {
        Some(steps) => {
            h.push_str(
                "<div class=\"steps\">\n<table>\n<thead>\n<tr><th>step</th><th>time</th>\
                 <th>displacement</th><th>load</th><th class=\"k\">eliminated elements</th></tr>\n\
                 </thead>\n<tbody>\n",
            );
            for s in steps {
                let gone: Vec<&str> = r.eliminated.unwrap_or(&[]).iter().filter(|e| e.step == s.step).map(|e| e.element.as_str()).collect();
                let _ = writeln!(
                    h,
                    "<tr><td>{}</td><td>{:.6}</td><td>{:.6e}</td><td>{:.6e}</td><td class=\"k\">{}</td></tr>",
                    s.step,
                    s.time,
                    s.displacement,
                    s.load,
                    escape(&gone.join(", "))
                );
            }
            h.push_str("</tbody>\n</table>\n</div>\n");
        }
        None => h.push_str("<p>No load_displacement.csv in this directory.</p>\n"),
    }
    h.push_str("</body>\n</html>\n");
    let path = dir.join(multifrac::io::layout::REPORT);
    std::fs::write(&path, h).map_err(|e| PlotError::io(&path, e))?;
    Ok(path)
}

/// One figure: the PNG inlined, its caption under it.
fn figure(h: &mut String, f: &FigureEntry) -> Result<(), PlotError> {
    let png = std::fs::read(&f.figure.png).map_err(|e| PlotError::io(&f.figure.png, e))?;
    let _ = writeln!(
        h,
        "<figure id=\"{id}\">\n<img src=\"data:image/png;base64,{data}\" alt=\"{alt}\">\n\
         <figcaption>{alt}</figcaption>\n</figure>",
        id = escape(&f.name),
        data = base64(&png),
        alt = escape(&f.caption)
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    // Source: RFC 4648 §10 test vectors. Expected: exact strings (an encoding has no tolerance).
    #[test]
    fn base64_matches_rfc4648_vectors() {
        let cases = [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("fooba", "Zm9vYmE="), ("foobar", "Zm9vYmFy")];
        for (plain, enc) in cases {
            assert_eq!(base64(plain.as_bytes()), enc, "{plain}");
        }
    }

    // Source: the rounding rule of `significant` (four significant digits, plain notation
    // from 1e-3 to 1e6). Expected: exact strings; integers and text untouched.
    #[test]
    fn summary_values_are_rounded_for_reading() {
        use serde_json::json;
        assert_eq!(show_value(&json!(36.81045205923479)), "36.81");
        assert_eq!(show_value(&json!(0.0046934)), "0.004693");
        assert_eq!(show_value(&json!(1.2e-7)), "1.200e-7");
        assert_eq!(show_value(&json!(9080)), "9080");
        assert_eq!(show_value(&json!([1, 2.5, "x"])), "1, 2.500, x");
        assert_eq!(show_value(&json!({"a": 1.23456, "b": null})), "a: 1.235; b: —");
        let long: Vec<u32> = (0..30).collect();
        assert!(show_value(&json!(long)).ends_with(", … (30 values)"));
    }

    // Source: HTML5 spec character references. Expected: the five markup characters escaped,
    // other text (including non-ASCII σ) untouched.
    #[test]
    fn escape_markup_characters() {
        assert_eq!(escape("a<b>&\"c'σ"), "a&lt;b&gt;&amp;&quot;c&#39;σ");
    }
}
