//! `emsus compare --report`: `report.html`, one self-contained page to send: the scenario, the
//! comparison table with the paper's claims, the frequency picture and its bands, and how to
//! reproduce it. Images are embedded (base64 data URIs); no script, no external file.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context as _;
use base64::Engine as _;

use crate::compare::Comparison;

/// Escapes text for HTML.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A number as the table prints it.
fn num(x: f64) -> String {
    if !x.is_finite() {
        "-".into()
    } else if x != 0.0 && (x.abs() < 0.01 || x.abs() >= 1e5) {
        format!("{x:.4e}")
    } else {
        format!("{x:.4}")
    }
}

/// The command line, quoted for a POSIX shell where needed.
pub fn command_line(args: &[String]) -> String {
    args.iter()
        .map(|a| {
            if !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
            {
                a.clone()
            } else {
                format!("'{}'", a.replace('\'', "'\\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// What the report is made of.
pub struct Report<'a> {
    /// The comparison.
    pub comparison: &'a Comparison,
    /// The resolved scenario, as TOML.
    pub scenario_toml: &'a str,
    /// `bands.csv`'s text, if written.
    pub bands_csv: Option<&'a str>,
    /// How the spectra were estimated (`Spectra::describe`).
    pub spectra: Option<&'a str>,
    /// Images to embed, PNG files with captions.
    pub images: Vec<(&'a Path, String)>,
    /// The command that made it.
    pub command: String,
}

/// Writes `report.html` into `dir`.
pub fn write(dir: &Path, r: &Report) -> anyhow::Result<()> {
    let c = r.comparison;
    let mut h = String::new();
    let title = format!("{}: passive against {}", c.scenario, c.controller);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title>\n<style>\
         body{{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}}\
         table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}}\
         th{{background:#eee}}td:first-child,th:first-child{{text-align:left}}\
         .better{{color:#1a7f37}}.worse{{color:#a61b1b}}pre{{background:#f6f6f6;padding:1em;overflow-x:auto}}\
         figure{{margin:1em 0}}img{{max-width:100%;border:1px solid #ddd}}</style></head><body>\n",
        esc(&title)
    );
    let seeds = c.seeds.len();
    let _ = writeln!(
        h,
        "<h1>{}</h1>\n<p>{} seed{} ({}){}; emsus {}.</p>",
        esc(&title),
        seeds,
        if seeds == 1 { "" } else { "s" },
        esc(&c
            .seeds
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .join(", ")),
        if c.interrupted {
            ", <strong>interrupted</strong>: only the seeds listed were run"
        } else {
            ""
        },
        env!("CARGO_PKG_VERSION")
    );
    h += "<h2 id=\"comparison\">The comparison</h2>\n<p>Change = (active - passive) / passive per seed, \
          its mean, standard deviation and range over the seeds; negative is a reduction. \
          The paper's column is its claim.</p>\n<table id=\"comparison-table\"><tr><th>quantity</th>\
          <th>passive</th><th>active</th><th>change %</th><th>std</th><th>min..max</th>\
          <th>paper %</th></tr>\n";
    for row in &c.rows {
        let class = if row.change_pct_mean < 0.0 {
            "better"
        } else {
            "worse"
        };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td class=\"{class}\">{:+.2}</td><td>{:.2}</td>\
             <td>{:.1}..{:.1}</td><td>{}</td></tr>",
            esc(&row.quantity),
            num(row.passive_mean),
            num(row.active_mean),
            row.change_pct_mean,
            row.change_pct_std,
            row.change_pct_range[0],
            row.change_pct_range[1],
            row.paper_change_pct
                .map_or_else(|| "-".to_string(), |p| format!("{p:+.2}"))
        );
    }
    h += "</table>\n";
    if !r.images.is_empty() || r.spectra.is_some() {
        h += "<h2 id=\"spectra\">The frequency picture</h2>\n";
    }
    if let Some(s) = r.spectra {
        let _ = writeln!(
            h,
            "<p>The power spectral densities are Welch estimates ({}). The figure shows those of \
             the body's heave, pitch and roll acceleration and of the front-left tyre load, the \
             passive car in grey and the active one in red, with the car's natural modes marked. \
             <code>psd.csv</code> holds every signal's (the W_k-weighted heave, each tyre load, \
             the road under each wheel), <code>bands.csv</code> the band table below.</p>",
            esc(&s.replacen("Welch, ", "", 1))
        );
    }
    for (path, caption) in &r.images {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        let _ = writeln!(
            h,
            "<figure><img alt=\"{0}\" src=\"data:image/png;base64,{1}\"><figcaption>{0}</figcaption></figure>",
            esc(caption),
            base64::engine::general_purpose::STANDARD.encode(bytes)
        );
    }
    if let Some(bands) = r.bands_csv {
        h += &bands_table(bands);
    }
    let _ = write!(
        h,
        "<h2 id=\"reproduce\">To reproduce</h2>\n<p>With emsus {} (the seeds come from the scenario \
         and <code>--seeds</code>; the same command gives the same numbers):</p>\n<pre>{}</pre>\n\
         <h2 id=\"scenario\">The scenario (resolved)</h2>\n<pre>{}</pre>\n</body></html>\n",
        env!("CARGO_PKG_VERSION"),
        esc(&r.command),
        esc(r.scenario_toml)
    );
    let path = dir.join("report.html");
    emsus_run::whole::write(&path, h.as_bytes())
}

/// A band whose passive RMS is below this fraction of the passive car's largest band holds no
/// energy of the road's: a ratio there is of nothing.
const NO_ENERGY: f64 = 1e-3;

/// The report's band table from `bands.csv`; a band where the passive car has no energy has no
/// ratio, and says so.
fn bands_table(bands: &str) -> String {
    let mut lines = bands.lines();
    let Some(header) = lines.next() else {
        return String::new();
    };
    let heads: Vec<&str> = header.split(',').collect();
    let col = |name: &str| heads.iter().position(|h| *h == name);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let passive = |row: &[&str]| {
        col("passive_rms")
            .and_then(|i| row.get(i))
            .and_then(|v| v.parse::<f64>().ok())
    };
    let largest = rows
        .iter()
        .filter_map(|r| passive(r))
        .fold(0.0_f64, f64::max);
    let mut h = String::from(
        "<h3>W_k-weighted heave acceleration per ISO 2631-1 one-third-octave band (m/s^2)</h3>\n\
         <table id=\"bands-table\">\n<tr>",
    );
    for head in &heads {
        let _ = write!(h, "<th>{}</th>", esc(head));
    }
    h += "</tr>\n";
    let mut empty = 0;
    for row in &rows {
        let no_energy = passive(row).is_some_and(|p| p < NO_ENERGY * largest);
        empty += usize::from(no_energy);
        h += "<tr>";
        for (i, cell) in row.iter().enumerate() {
            let text = match cell.parse::<f64>() {
                _ if no_energy && Some(i) == col("ratio") => "no passive energy".to_string(),
                Ok(x) => num(x),
                Err(_) => cell.to_string(),
            };
            let _ = write!(h, "<td>{}</td>", esc(&text));
        }
        h += "</tr>\n";
    }
    h += "</table>\n";
    if empty > 0 {
        let _ = writeln!(
            h,
            "<p>In the {empty} band{} marked <em>no passive energy</em> the road gives the \
             passive car less than a thousandth of the RMS of its largest band (the road's \
             spectrum ends below them at this speed): a ratio there would be of nothing, and what \
             the active car shows there is its own.</p>",
            if empty == 1 { "" } else { "s" }
        );
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_lines_are_quoted_for_a_shell() {
        let args = [
            "emsus",
            "compare",
            "a b.toml",
            "--set",
            "road={kind=\"sine\"}",
            "it's",
        ]
        .map(String::from);
        assert_eq!(
            command_line(&args),
            "emsus compare 'a b.toml' --set 'road={kind=\"sine\"}' 'it'\\''s'"
        );
    }

    #[test]
    fn html_is_escaped() {
        assert_eq!(esc("<a & \"b\">"), "&lt;a &amp; &quot;b&quot;&gt;");
    }
}
