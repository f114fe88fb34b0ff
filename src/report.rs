//! The morning report of `reachtab batch`: one static HTML page with no external assets (the
//! pictures are embedded as `data:` PNGs), the summary table first and then one section per
//! spec with its inspect summary and its picture, failures first.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One spec's row and section.
pub struct Row {
    /// The spec's path.
    pub spec: String,
    /// The spec's name, where it parsed.
    pub name: Option<String>,
    /// `solved`, `skipped`, `numerical`, ...
    pub status: &'static str,
    /// Whether the solve (or its verification) failed: failures come first.
    pub failed: bool,
    /// Seconds.
    pub wall_time_s: f64,
    /// Peak resident memory of the solve (bytes).
    pub peak_memory_bytes: Option<u64>,
    /// The batch's memory estimate (bytes).
    pub memory_estimate_bytes: Option<u128>,
    /// Solver steps.
    pub steps: Option<u64>,
    /// The verification's cell text (`passed`, `VIOLATED k/n`, `error`) and its detail.
    pub verification: Option<(String, String)>,
    /// The table, where one exists.
    pub table: Option<PathBuf>,
    /// The error, for a failure.
    pub error: Option<String>,
}

/// `&`, `<`, `>`, `"` and `'` escaped for HTML text and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// Standard base64 with padding (RFC 4648), for `data:` URIs.
pub fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], chunk.get(1).copied().unwrap_or(0), chunk.get(2).copied().unwrap_or(0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for (i, shift) in [18u32, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(char::from(ABC[((n >> shift) & 63) as usize]));
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// An HTML id from a spec name: letters, digits, `-` and `_` kept, the rest `-`.
fn anchor(i: usize, name: &str) -> String {
    let clean: String = name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '-' }).collect();
    format!("spec-{i}-{clean}")
}

fn mib(b: f64) -> String {
    format!("{:.1}", b / f64::from(1 << 20))
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em;max-width:1200px;color:#222}\
table{border-collapse:collapse;font-size:14px}th,td{border:1px solid #bbb;padding:3px 8px;text-align:left}\
th{background:#eee}td.n{text-align:right}tr.fail td{background:#fde2e2}tr.ok td.status{color:#176117}\
pre{background:#f6f6f6;padding:8px;overflow-x:auto;font-size:12px}pre.error{background:#fde2e2}\
section{border-top:2px solid #ccc;margin-top:2em}img{max-width:100%;border:1px solid #ddd}\
.fail h3{color:#a00}";

/// The page for `rows` (in the batch's order), written by `reachtab batch` into `title`'s
/// directory.
pub fn html(title: &str, written: &str, rows: &[Row]) -> String {
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by_key(|&i| (!rows[i].failed, i));
    let failed = rows.iter().filter(|r| r.failed).count();
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>reachtab batch: {t}</title>\
         <style>{STYLE}</style></head><body>\n<h1>reachtab batch: {t}</h1>\n<p>{w}. {n} specs, {f} failed \
         (failures first). Wall time includes the verification; peak memory is the solve's resident peak, \
         the estimate what the memory budget reserved.</p>\n",
        t = escape(title),
        w = escape(written),
        n = rows.len(),
        f = failed
    );
    h.push_str(
        "<table id=\"summary\"><tr><th>spec</th><th>status</th><th>wall (s)</th><th>peak (MiB)</th>\
         <th>estimate (MiB)</th><th>steps</th><th>verification</th><th>table / error</th></tr>\n",
    );
    for &i in &order {
        let r = &rows[i];
        let name = r.name.clone().unwrap_or_else(|| r.spec.clone());
        let what = r.error.clone().or_else(|| r.table.as_ref().map(|t| t.display().to_string())).unwrap_or_default();
        let _ = writeln!(
            h,
            "<tr class=\"{cls}\" data-spec=\"{spec}\"><td><a href=\"#{a}\">{name}</a></td><td class=\"status\">{st}</td>\
             <td class=\"n\">{wall:.2}</td><td class=\"n\">{peak}</td><td class=\"n\">{est}</td><td class=\"n\">{steps}</td>\
             <td>{ver}</td><td>{what}</td></tr>",
            cls = if r.failed { "fail" } else { "ok" },
            spec = escape(&r.spec),
            a = anchor(i, &name),
            name = escape(&name),
            st = escape(r.status),
            wall = r.wall_time_s,
            peak = r.peak_memory_bytes.map_or("-".into(), |b| mib(b as f64)),
            est = r.memory_estimate_bytes.map_or("-".into(), |b| mib(b as f64)),
            steps = r.steps.map_or("-".into(), |s| s.to_string()),
            ver = r.verification.as_ref().map_or("-".into(), |(c, _)| escape(c)),
            what = escape(&what),
        );
    }
    h.push_str("</table>\n");
    for &i in &order {
        let r = &rows[i];
        let name = r.name.clone().unwrap_or_else(|| r.spec.clone());
        let _ = write!(
            h,
            "<section id=\"{a}\" class=\"{cls}\" data-spec=\"{spec}\"><h3>{name}: {st}</h3>\n<p>spec {spec}</p>\n",
            a = anchor(i, &name),
            cls = if r.failed { "fail" } else { "ok" },
            spec = escape(&r.spec),
            name = escape(&name),
            st = escape(r.status),
        );
        if let Some(e) = &r.error {
            let _ = writeln!(h, "<pre class=\"error\">{}</pre>", escape(e));
        }
        if let Some((cell, detail)) = &r.verification {
            let cls = if cell == "passed" { "" } else { " class=\"error\"" };
            let _ = writeln!(h, "<p>verification: {}</p><pre{cls}>{}</pre>", escape(cell), escape(detail));
        }
        if let Some(path) = &r.table {
            section_of_table(&mut h, path, &name);
        }
        h.push_str("</section>\n");
    }
    h.push_str("</body></html>\n");
    h
}

/// The table's inspect summary and its picture (or why there is none).
fn section_of_table(h: &mut String, path: &Path, name: &str) {
    let file = match reachtab_runtime::TableFile::open(path) {
        Ok(f) => f,
        Err(e) => {
            let _ = writeln!(
                h,
                "<pre class=\"error\">{}: {}</pre>",
                escape(&path.display().to_string()),
                escape(&crate::chain(&e))
            );
            return;
        }
    };
    let table = file.table();
    let _ = writeln!(
        h,
        "<pre class=\"inspect\">{}</pre>",
        escape(&crate::inspect::report_text(&table, path.display().to_string()))
    );
    match crate::inspect::default_png(&table, name) {
        Ok(png) => {
            let _ = writeln!(
                h,
                "<img alt=\"{alt}\" src=\"data:image/png;base64,{data}\">",
                alt = escape(&format!("{name}: the picture of reachtab inspect --png")),
                data = base64(&png)
            );
        }
        Err(e) => {
            let _ = writeln!(h, "<p class=\"nopicture\">no picture: {}</p>", escape(&e.to_string()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded, "{plain}");
        }
        // A PNG's signature, as every embedded picture begins.
        assert!(base64(&[0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a]).starts_with("iVBORw0KGgo"));
    }

    #[test]
    fn escape_leaves_no_markup() {
        assert_eq!(escape("<a href=\"x\">&'"), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;");
    }
}
