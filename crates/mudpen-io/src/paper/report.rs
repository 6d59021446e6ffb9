//! `report.html` of `mudpen paper`: one self-contained page, the skeleton in the template
//! `report.html` (named slots `{{name}}`), the sections rendered here.

use mudpen_core::params::NUMERIC_KEYS;

use super::figures::Figure;
use super::{
    sig, BandCount, CaseDir, PaperConstants, Record, StudyRole, StudyWorst, Trend, MISS_THRESHOLD,
};
use crate::output::{escape_html, fill_template};
use crate::posterior::{Band, RecordBand};

/// The page skeleton: head, style sheet, title, introduction and footer, with the named slots
/// `{{version}}`, `{{cases}}`, `{{records}}`, `{{elapsed}}`, `{{source}}` and `{{sections}}`.
const TEMPLATE: &str = include_str!("report.html");

// ---------------------------------------------------------------------------------------------
// report.html
// ---------------------------------------------------------------------------------------------

/// A constant for the report's table: 5 significant digits, trailing zeros dropped (the exact
/// values are in `reproduction.json` and `constants.toml`).
pub(crate) fn constant(v: f64) -> String {
    let s = sig(v, 5);
    let trim = |m: &str| -> String {
        if m.contains('.') {
            m.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            m.to_string()
        }
    };
    match s.split_once('e') {
        Some((mantissa, exp)) => format!("{}e{exp}", trim(mantissa)),
        None => trim(&s),
    }
}

/// A relative error in percent, `+4.3 %`, with a no-break space so that a table cell never
/// breaks it.
pub(crate) fn pct(e: f64) -> String {
    format!("{:+.1}\u{a0}%", e * 100.0)
}

/// One band cell of the records table: `p05 – p95 (p50)`, and, when `paper` lies outside,
/// the word "outside" in `class` (`out`: the model band's neutral mark; `fail`: the predictive
/// band's red one). `median`: show p50.
pub(crate) fn band_cell(b: &Band, paper: Option<f64>, class: &str, median: bool) -> String {
    let outside = paper.is_some_and(|p| !b.contains(p));
    format!(
        "<td class=\"n\">{} – {}{}{}</td>",
        escape_html(&sig(b.p05, 4)),
        escape_html(&sig(b.p95, 4)),
        if median {
            format!(" ({})", escape_html(&sig(b.p50, 4)))
        } else {
            String::new()
        },
        if outside {
            format!(" <span class=\"{class}\">outside</span>")
        } else {
            String::new()
        }
    )
}

pub(crate) fn record_use(r: &Record) -> &'static str {
    match StudyRole::of(&r.study) {
        StudyRole::Fitted if r.paper.is_none() => "not reported by the paper",
        role => role.label(),
    }
}

pub(crate) fn is_miss(r: &Record) -> bool {
    r.rel_error().is_some_and(|e| e.abs() > MISS_THRESHOLD)
}

pub(crate) struct ReportPage<'a> {
    pub(crate) constants: &'a serde_json::Map<String, serde_json::Value>,
    pub(crate) pc: &'a PaperConstants,
    pub(crate) source: &'a str,
    pub(crate) records: &'a [Record],
    pub(crate) bands: Option<&'a [RecordBand]>,
    pub(crate) worst: &'a [StudyWorst],
    pub(crate) band_counts: &'a [BandCount],
    pub(crate) trends: &'a [Trend],
    pub(crate) case_dirs: &'a [CaseDir],
    pub(crate) figures: &'a [Figure],
    pub(crate) elapsed_s: f64,
}

impl ReportPage<'_> {
    pub(crate) fn render(&self) -> String {
        let mut sections = String::new();
        let h = &mut sections;
        // The verdict first (worst errors, the bands' counts, the trends), the constants last.
        self.contents(h);
        self.worst_section(h);
        self.trends_section(h);
        self.records_section(h);
        self.figures_section(h);
        self.files_section(h);
        self.constants_section(h);
        fill_template(
            TEMPLATE,
            &[
                ("version", escape_html(env!("CARGO_PKG_VERSION"))),
                ("cases", self.case_dirs.len().to_string()),
                ("records", self.records.len().to_string()),
                ("elapsed", format!("{:.2}", self.elapsed_s)),
                ("source", escape_html(self.source)),
                ("sections", sections),
            ],
        )
    }

    pub(crate) fn contents(&self, h: &mut String) {
        h.push_str(
            "<nav><a href=\"#worst\">Worst error per study</a> · <a href=\"#trends\">Trends</a> \
             · <a href=\"#records\">Paper vs model</a> · <a href=\"#figures\">Figures</a> · \
             <a href=\"#files\">Files</a> · <a href=\"#constants\">Constants</a></nav>\n",
        );
    }

    pub(crate) fn constants_section(&self, h: &mut String) {
        h.push_str("<h2 id=\"constants\">Constant set and closure options</h2>\n");
        match &self.pc.group_abc {
            Some((k, v)) => h.push_str(&format!(
                "<p>Declared A/B/C group constant: <code>{}</code> = {} in studies A, B and \
                 C; D, E and F use {} (highlighted row).</p>\n",
                escape_html(k),
                escape_html(&constant(*v)),
                escape_html(&self.pc.bit.get(k).map_or("?".into(), constant)),
            )),
            None => h.push_str(
                "<p>No group constant is declared: all six studies use the same set.</p>\n",
            ),
        }
        h.push_str(
            "<table>\n<tr><th>key (unit in the name)</th><th>value (D, E, F)</th>\
             <th>value in A, B, C</th></tr>\n",
        );
        let mut keys: Vec<&str> = NUMERIC_KEYS
            .iter()
            .copied()
            .filter(|k| self.constants.contains_key(*k))
            .collect();
        for k in self.constants.keys() {
            if !keys.contains(&k.as_str()) && k != "group_abc" {
                keys.push(k);
            }
        }
        for k in keys {
            let v = &self.constants[k];
            let shown = match v {
                serde_json::Value::String(s) => format!("<code>{}</code>", escape_html(s)),
                serde_json::Value::Number(n) => {
                    escape_html(&n.as_f64().map_or(n.to_string(), constant))
                }
                other => escape_html(&other.to_string()),
            };
            let group = self.pc.group_abc.as_ref().filter(|(g, _)| g == k);
            let (class, abc) = match group {
                Some((_, gv)) => (
                    " class=\"group\"",
                    format!("{} (declared group constant)", escape_html(&constant(*gv))),
                ),
                None => ("", "same".to_string()),
            };
            h.push_str(&format!(
                "<tr{class}><td><code>{}</code></td><td class=\"n\">{shown}</td><td>{abc}</td></tr>\n",
                escape_html(k)
            ));
        }
        h.push_str("</table>\n");
    }

    pub(crate) fn worst_section(&self, h: &mut String) {
        h.push_str("<h2 id=\"worst\">Worst relative error per study</h2>\n");
        let with_bands = !self.band_counts.is_empty();
        if with_bands {
            h.push_str(
                "<p>The last two columns count the study's published numbers inside their two \
                 90 % bands over the posterior sample: the <b>model band</b> is the spread of \
                 the model value itself; the <b>predictive band</b> is where a published number \
                 should fall, the model value plus the error model's relative model error σ \
                 and the rounding of the printed number. The predictive band is the one to \
                 judge a published number by: the model band of a force is a few tenths of a \
                 percent wide, narrower than the rounding of a four-digit number.</p>\n",
            );
        }
        h.push_str(&format!(
            "<table>\n<tr><th>study</th><th>use of the paper's numbers</th><th>worst error</th>\
             <th>where</th><th>model vs paper</th>{}</tr>\n",
            if with_bands {
                "<th>inside the model band</th><th>inside the predictive band</th>"
            } else {
                ""
            }
        ));
        for w in self.worst {
            let counts = match self.band_counts.iter().find(|c| c.study == w.study) {
                Some(c) if c.published > 0 => format!(
                    "<td class=\"n\">{} of {}</td><td class=\"n\">{} of {}</td>",
                    c.inside_model, c.published, c.inside_predictive, c.published
                ),
                Some(_) => "<td>–</td><td>–</td>".to_string(),
                None => String::new(),
            };
            match &w.worst {
                Some(e) => h.push_str(&format!(
                    "<tr><td>{}</td><td>{}</td><td class=\"n\">{}</td><td>{} · <code>{}</code></td>\
                     <td class=\"n\">{} vs {}</td>{counts}</tr>\n",
                    escape_html(w.study),
                    escape_html(w.role.label()),
                    escape_html(&pct(e.rel_error)),
                    escape_html(&e.case),
                    escape_html(&e.quantity),
                    escape_html(&sig(e.model, 4)),
                    escape_html(&e.paper.to_string()),
                )),
                None => h.push_str(&format!(
                    "<tr><td>{}</td><td>{}</td><td>no paper value to compare</td><td></td>\
                     <td></td>{counts}</tr>\n",
                    escape_html(w.study),
                    escape_html(w.role.label())
                )),
            }
        }
        h.push_str("</table>\n");
        let compared: Vec<&Record> = self
            .records
            .iter()
            .filter(|r| r.rel_error().is_some())
            .collect();
        let misses: Vec<&&Record> = compared.iter().filter(|r| is_miss(r)).collect();
        if misses.is_empty() {
            h.push_str(&format!(
                "<p>All {} numbers with a paper value are within {:.0} % of the paper.</p>\n",
                compared.len(),
                MISS_THRESHOLD * 100.0
            ));
        } else {
            h.push_str(&format!(
                "<p><b>{} of the {} numbers with a paper value miss it by more than {:.0} %.</b> \
                 They are stated here and shaded red in the table of every record, not hidden:</p>\n<ul>\n",
                misses.len(),
                compared.len(),
                MISS_THRESHOLD * 100.0
            ));
            for r in misses {
                h.push_str(&format!(
                    "<li>{} · {} · <code>{}</code>: model {} against paper {} {} ({})</li>\n",
                    escape_html(&r.study),
                    escape_html(&r.case),
                    escape_html(&r.quantity),
                    escape_html(&sig(r.model.unwrap_or(f64::NAN), 4)),
                    escape_html(&r.paper.map_or(String::new(), |p| p.to_string())),
                    escape_html(&r.unit),
                    escape_html(&r.rel_error().map_or(String::new(), pct)),
                ));
            }
            h.push_str("</ul>\n");
        }
    }

    pub(crate) fn trends_section(&self, h: &mut String) {
        h.push_str(
            "<h2 id=\"trends\">Trends</h2>\n<p>The paper's stated trends of the final \
             deflection θ, checked on the model's records (strictly monotone along the \
             cases, in the order listed).</p>\n<table>\n<tr><th>study</th><th>the paper \
             states</th><th>model θ (deg)</th><th>paper θ (deg)</th><th>result</th></tr>\n",
        );
        for t in self.trends {
            let arrow = |vals: Vec<String>| vals.join(" → ");
            let model = arrow(
                t.points
                    .iter()
                    .map(|p| {
                        format!(
                            "{}: {}",
                            escape_html(&p.case),
                            escape_html(&sig(p.model_deg, 3))
                        )
                    })
                    .collect(),
            );
            let paper = if t.points.iter().any(|p| p.paper_deg.is_some()) {
                arrow(
                    t.points
                        .iter()
                        .map(|p| {
                            p.paper_deg
                                .map_or("–".into(), |v| escape_html(&v.to_string()))
                        })
                        .collect(),
                )
            } else {
                "withheld".to_string()
            };
            let result = if t.holds {
                "<span class=\"pass\">pass</span>"
            } else {
                "<span class=\"fail\">FAIL</span>"
            };
            h.push_str(&format!(
                "<tr><td>{}</td><td>{}</td><td>{model}</td><td>{paper}</td><td>{result}</td></tr>\n",
                escape_html(t.study),
                escape_html(t.statement)
            ));
        }
        h.push_str("</table>\n");
    }

    pub(crate) fn records_section(&self, h: &mut String) {
        h.push_str(&format!(
            "<h2 id=\"records\">Paper vs model: every record</h2>\n<p>One row per case × \
             reported quantity, as in <code>reproduction.json</code>. A row is shaded red \
             where the model misses the paper by more than {:.0} %.</p>\n",
            MISS_THRESHOLD * 100.0,
        ));
        if self.bands.is_some() {
            h.push_str(
                "<p>Both bands are 90 % bands over the posterior sample: p05 – p95, the median \
                 in brackets. <b>Model band</b>: the model value's spread. <b>Predictive \
                 band</b>: where a published number should fall (the model value plus the \
                 error model's σ and, for a published number, the rounding of its printed \
                 digits; a withheld number has no printed form, so its band has σ only). A \
                 published number outside a band is marked after it: <span \
                 class=\"out\">outside</span> beside the model band is expected where that band is \
                 narrower than the rounding of the printed number or than the model error σ, \
                 and is no failure by itself; \
                 <span class=\"fail\">outside</span> beside the predictive band is a number \
                 the error model does not explain. <b>r</b>: the standardised residual \
                 (published − predictive median) / predictive sd.</p>\n",
            );
        }
        h.push_str(&format!(
            "<table class=\"records\">\n<tr><th>study</th><th>case</th><th>quantity</th>\
             <th>unit</th><th>paper</th><th>model</th><th>error</th><th>use</th>{}</tr>\n",
            if self.bands.is_some() {
                "<th>model band</th><th>predictive band</th><th>r</th>"
            } else {
                ""
            },
        ));
        for (i, r) in self.records.iter().enumerate() {
            let class = if is_miss(r) { " class=\"miss\"" } else { "" };
            let bands = self
                .bands
                .and_then(|b| b.get(i))
                .map_or(String::new(), |b| {
                    format!(
                        "{}{}<td class=\"n\">{}</td>",
                        band_cell(&b.band, r.paper, "out", true),
                        band_cell(&b.predictive, r.paper, "fail", false),
                        b.standardised_residual()
                            .map_or("–".into(), |v| format!("{v:+.2}"))
                    )
                });
            h.push_str(&format!(
                "<tr{class}><td>{}</td><td>{}</td><td><code>{}</code></td><td>{}</td>\
                 <td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
                 <td>{}</td>{bands}</tr>\n",
                escape_html(&r.study),
                escape_html(&r.case),
                escape_html(&r.quantity),
                escape_html(&r.unit),
                escape_html(&r.paper.map_or("–".into(), |p| p.to_string())),
                escape_html(&r.model.map_or("–".into(), |m| sig(m, 4))),
                escape_html(&r.rel_error().map_or("–".into(), pct)),
                escape_html(record_use(r)),
            ));
        }
        h.push_str("</table>\n");
    }

    pub(crate) fn figures_section(&self, h: &mut String) {
        h.push_str(
            "<h2 id=\"figures\">Figures</h2>\n<p>The paper's Figs. 5-17, each overlaying the \
             cases of its study (legend: the case labels). Also written to \
             <code>figures/</code>.</p>\n",
        );
        if self.bands.is_some() {
            h.push_str(
                "<p>After them, the records of every study with their two 90 % bands over the \
                 posterior sample (<code>figures/bands_&lt;study&gt;.svg</code>): the model \
                 band (bar) and the predictive band (shaded box), with the published number \
                 (cross); for A, C, D and E a check of the fit, for B and F predictions.</p>\n\
                 <p>Then the posterior predictive check of A, C, D and E \
                 (<code>figures/ppc_&lt;study&gt;.svg</code>; B and F print no number, so they \
                 have none): one row per published number, its standardised residual r = \
                 (published − predictive median) / predictive sd. Read it as a standard \
                 normal: if the error model is right, about 9 in 10 points lie in the shaded \
                 ±1.645 strip, scattered on both sides of the zero line; a red triangle is a \
                 number outside the 90 % predictive interval: noise about one time in ten, \
                 structural where no constant set of the posterior moves it (E soft's Z; \
                 docs/calibration.md, \"Posterior predictive check\").</p>\n",
            );
        }
        for f in self.figures {
            h.push_str("<figure>\n");
            h.push_str(&f.svg);
            h.push_str(&format!(
                "<figcaption>{} <code>figures/{}</code></figcaption>\n</figure>\n",
                escape_html(&f.caption),
                escape_html(f.file)
            ));
        }
    }

    pub(crate) fn files_section(&self, h: &mut String) {
        h.push_str(
            "<h2 id=\"files\">Files</h2>\n<p>Each case's <code>trajectory.csv</code>, \
             <code>events.csv</code> and <code>summary.json</code> are in \
             <code>&lt;study&gt;/&lt;case directory&gt;/</code>. Case labels are mapped to \
             directory names by keeping ASCII letters, digits and <code>= - . _ +</code> and \
             replacing every other character (such as <code>/</code>) by <code>_</code>. \
             <code>reproduction.json</code> holds the constants and every record; \
             <code>constants.toml</code> is the constant set in the format \
             <code>--constants</code> reads.</p>\n<table>\n<tr><th>study</th><th>case label</th>\
             <th>directory</th></tr>\n",
        );
        for d in self.case_dirs {
            h.push_str(&format!(
                "<tr><td>{}</td><td>{}</td><td><code>{}/</code></td></tr>\n",
                escape_html(&d.study),
                escape_html(&d.case),
                escape_html(&d.dir.to_string_lossy().replace('\\', "/"))
            ));
        }
        h.push_str("</table>\n");
    }
}
