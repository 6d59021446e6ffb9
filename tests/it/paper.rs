//! `mudpen paper` through the library API: the reproduction package of Section IV
//! (docs/model.md §9 `reproduction.json`, §10 studies A-F), written to temporary directories.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mudpen_core::params::NUMERIC_KEYS;
use mudpen_io::paper::{
    case_dir_name, paper_command, PaperOptions, PaperReport, BAND_FIGURE_FILES, FIGURE_FILES,
    PPC_FIGURE_FILES,
};
use serde_json::Value;

/// The cases of docs/model.md §10 with their exact labels, and the number of quantities each
/// reports (B: our choice, at least one).
const CASES: [(&str, &str); 17] = [
    ("A", "baseline"),
    ("B", "change-0.2s"),
    ("B", "change-0.5s"),
    ("C", "alpha=pi/4"),
    ("C", "alpha=pi/6"),
    ("C", "alpha=pi/10"),
    ("D", "F=2500N"),
    ("D", "F=3000N"),
    ("D", "F=3500N"),
    ("E", "soft"),
    ("E", "middle"),
    ("E", "hard"),
    ("F", "area=0.00625"),
    ("F", "area=0.0125"),
    ("F", "area=0.025"),
    ("F", "area=0.0375"),
    ("F", "area=0.05"),
];

fn default_options() -> PaperOptions {
    PaperOptions {
        constants: None,
        progress: false,
    }
}

/// Runs `mudpen paper` into a fresh temporary directory (kept alive by the returned guard).
fn run() -> (tempfile::TempDir, PathBuf, PaperReport) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("paper");
    let report = paper_command(&out, &default_options()).unwrap();
    (tmp, out, report)
}

fn read_json(path: &Path) -> Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

fn all_files(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path.strip_prefix(root).unwrap().to_path_buf();
                out.insert(rel, std::fs::read(&path).unwrap());
            }
        }
    }
    out
}

#[test]
fn reproduction_json_has_the_constants_and_one_record_per_case_and_quantity() {
    let (_tmp, out, report) = run();
    let doc = read_json(&out.join("reproduction.json"));
    let top: Vec<&str> = doc
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(top, ["constants", "records"]);

    // Constants: every [bit] key, the closure options as strings, H0, the group constant.
    let constants = doc["constants"].as_object().unwrap();
    for key in NUMERIC_KEYS {
        assert!(
            constants[key].is_f64(),
            "constants.{key} = {}",
            constants[key]
        );
    }
    for key in ["pipe_law", "torque_mode", "plate_reaction"] {
        assert!(constants[key].is_string(), "constants.{key}");
    }
    assert!(constants["initial_depth_m"].is_f64());
    let group = &constants["group_abc"];
    assert!(
        group.is_null() || group.as_object().is_some_and(|g| g.len() == 1),
        "group_abc = {group}"
    );

    // Records: exactly the six keys, one per case × quantity of docs/model.md §10.
    let records = doc["records"].as_array().unwrap();
    assert_eq!(records.len(), report.records.len());
    let mut per_case: BTreeMap<(String, String), usize> = BTreeMap::new();
    for r in records {
        let mut keys: Vec<&str> = r.as_object().unwrap().keys().map(String::as_str).collect();
        keys.sort_unstable();
        // `band`: the model band and `predictive`: the predictive band of the shipped
        // posterior sample (crates/mudpen-io/src/posterior/bands.rs) with its sd and the standardised residual
        // (null without a paper value); `inside_*` only with a paper value.
        let mut expect = vec![
            "band",
            "case",
            "model",
            "paper",
            "predictive",
            "predictive_sd",
            "quantity",
            "standardised_residual",
            "study",
            "unit",
        ];
        if !r["paper"].is_null() {
            expect.extend(["inside_model", "inside_predictive"]);
        }
        expect.sort_unstable();
        assert_eq!(keys, expect, "{r}");
        for band in ["band", "predictive"] {
            let b = &r[band];
            assert!(
                b["p05"].as_f64() <= b["p50"].as_f64() && b["p50"].as_f64() <= b["p95"].as_f64(),
                "{band}: {r}"
            );
        }
        assert!(r["model"].is_f64(), "{r}");
        let (study, case) = (r["study"].as_str().unwrap(), r["case"].as_str().unwrap());
        *per_case.entry((study.into(), case.into())).or_default() += 1;
        if matches!(study, "B" | "F") {
            assert!(r["paper"].is_null(), "{study} gives no paper number: {r}");
        }
    }
    let labels: Vec<(String, String)> = CASES
        .iter()
        .map(|(s, c)| (s.to_string(), c.to_string()))
        .collect();
    let mut seen: Vec<(String, String)> = Vec::new();
    for r in records {
        let key = (
            r["study"].as_str().unwrap().to_string(),
            r["case"].as_str().unwrap().to_string(),
        );
        if seen.last() != Some(&key) {
            seen.push(key);
        }
    }
    assert_eq!(
        seen, labels,
        "cases in docs/model.md §10 order with their exact labels"
    );
    let per_study = |s: &str| -> usize {
        per_case
            .iter()
            .filter(|((study, _), _)| study == s)
            .map(|(_, n)| n)
            .sum()
    };
    assert_eq!(per_study("A"), 3);
    assert_eq!(per_study("C"), 3);
    assert_eq!(per_study("D"), 18);
    assert_eq!(per_study("E"), 9);
    assert_eq!(per_study("F"), 25);
    for case in ["change-0.2s", "change-0.5s"] {
        assert!(per_case[&("B".to_string(), case.to_string())] >= 1);
    }

    // Every published number (data/paper-iv.json) appears with its paper value.
    let published = read_json(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/paper-iv.json"));
    let published = published["records"].as_array().unwrap();
    assert_eq!(published.len(), 33);
    for p in published {
        let found = records
            .iter()
            .find(|r| {
                r["study"] == p["study"] && r["case"] == p["case"] && r["quantity"] == p["quantity"]
            })
            .unwrap_or_else(|| panic!("no record for {p}"));
        assert_eq!(
            found["paper"].as_f64(),
            p["paper"].as_f64(),
            "paper value of {p}"
        );
        assert_eq!(found["unit"], p["unit"], "unit of {p}");
    }
    // And study F's numbers are never taken from anywhere.
    assert!(published.iter().all(|p| p["study"] != "F"));
}

#[test]
fn every_case_directory_has_its_three_files() {
    let (_tmp, out, report) = run();
    let expected_dirs = [
        "A/baseline",
        "B/change-0.2s",
        "B/change-0.5s",
        "C/alpha=pi_4",
        "C/alpha=pi_6",
        "C/alpha=pi_10",
        "D/F=2500N",
        "D/F=3000N",
        "D/F=3500N",
        "E/soft",
        "E/middle",
        "E/hard",
        "F/area=0.00625",
        "F/area=0.0125",
        "F/area=0.025",
        "F/area=0.0375",
        "F/area=0.05",
    ];
    assert_eq!(report.case_dirs.len(), CASES.len());
    for (((study, label), dir), mapped) in CASES.iter().zip(expected_dirs).zip(&report.case_dirs) {
        assert_eq!(format!("{study}/{}", case_dir_name(label)), dir);
        assert_eq!(mapped.case, *label);
        assert_eq!(mapped.dir, PathBuf::from(dir));
        for file in ["trajectory.csv", "summary.json", "events.csv"] {
            let path = out.join(dir).join(file);
            let len = std::fs::metadata(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
                .len();
            assert!(len > 0, "{} is empty", path.display());
        }
        let summary = read_json(&out.join(dir).join("summary.json"));
        assert!(summary["theta_final_deg"].is_f64(), "{dir}");
        let csv = std::fs::read_to_string(out.join(dir).join("trajectory.csv")).unwrap();
        assert!(csv.starts_with("t_s,xi_m,zeta_m,"), "{dir}");
        assert!(csv.lines().count() > 10, "{dir}");
    }
}

#[test]
fn every_figure_is_valid_svg_with_the_case_labels() {
    let (_tmp, out, report) = run();
    // Figure → paper figure number and the studies whose case labels its legend must show.
    let legends: [(&str, &[&str]); 13] = [
        ("Fig. 5", &["A"]),
        ("Fig. 6", &["B"]),
        ("Fig. 7", &["B"]),
        ("Fig. 8", &["C"]),
        ("Fig. 9", &["D"]),
        ("Fig. 10", &["D"]),
        ("Fig. 11", &["D"]),
        ("Fig. 12", &["D"]),
        ("Fig. 13", &["E"]),
        ("Fig. 14", &["E"]),
        ("Fig. 15", &["F"]),
        ("Fig. 16", &["F"]),
        ("Fig. 17", &["F"]),
    ];
    for (file, (number, studies)) in FIGURE_FILES.iter().zip(legends) {
        let path = out.join("figures").join(file);
        let svg =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(svg.starts_with("<svg"), "{file}");
        assert!(svg.trim_end().ends_with("</svg>"), "{file}");
        assert_eq!(
            svg.matches("<svg").count(),
            svg.matches("</svg>").count(),
            "{file}: unbalanced <svg>"
        );
        assert!(!svg.contains("NaN"), "{file} contains NaN");
        assert!(!svg.to_lowercase().contains("inf"), "{file} contains inf");
        assert!(
            svg.contains(&format!("{number} ")),
            "{file}: title lacks {number}"
        );
        assert!(
            svg.contains("t (s)") || svg.contains("ξ (m)"),
            "{file}: axis with units"
        );
        assert!(svg.contains("<polyline"), "{file}: no curve");
        for (study, label) in CASES.iter().filter(|(s, _)| studies.contains(s)) {
            let legend = legend_text(label);
            assert!(
                svg.contains(&format!("\n{legend}")),
                "{file}: legend lacks {study} case {label} as {legend:?}"
            );
        }
    }
    // The shipped constants come with the shipped posterior sample: every study's records are
    // drawn with their bands, one category a case (its legend label) and one bar a record.
    for (study, file) in BAND_FIGURE_FILES {
        let path = out.join("figures").join(file);
        let svg =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{file}"
        );
        assert!(!svg.contains("NaN"), "{file} contains NaN");
        assert!(svg.contains(&format!("Study IV.{study}")), "{file}: title");
        for (s, label) in CASES.iter().filter(|(s, _)| *s == study) {
            let legend = legend_text(label);
            assert!(
                svg.contains(&legend),
                "{file}: lacks {s} case {label} as {legend:?}"
            );
        }
        // The key names both bands (issue 26 item 1).
        for key in [
            "predictive band (90 %): where a published number should fall",
            "model band (90 %): the model value over the posterior",
        ] {
            assert!(svg.contains(key), "{file}: key lacks {key:?}");
        }
        let records = report.records.iter().filter(|r| r.study == study).count();
        // One predictive box per record, and the key's swatch.
        let boxes = svg
            .split('<')
            .filter(|e| e.starts_with("rect") && e.contains("#FF7F0E"))
            .count();
        assert_eq!(boxes, records + 1, "{file}: one predictive box a record");
        // Three polylines (bar and two caps) in the band colour per record.
        let bars = svg
            .split('<')
            .filter(|e| e.starts_with("polyline") && e.contains("#1F77B4"))
            .count();
        assert_eq!(bars, 3 * records, "{file}: one bar a record");
    }
    for pose in ["A1", "A2", "A3", "A4"] {
        let fig5 = std::fs::read_to_string(out.join("figures").join(FIGURE_FILES[0])).unwrap();
        assert!(
            fig5.contains(&format!("\n{pose}\n")),
            "Fig. 5 lacks pose {pose}"
        );
    }
}

#[test]
fn report_is_self_contained_and_names_every_case() {
    let (_tmp, out, report) = run();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.trim_end().ends_with("</html>"));
    assert!(html.matches("<svg").count() >= FIGURE_FILES.len());
    let lower = html.to_lowercase();
    for asset in [
        "src=\"http",
        "href=\"http",
        "src='http",
        "href='http",
        "url(http",
        "<link",
        "<script",
        "<img",
        "@import",
    ] {
        assert!(
            !lower.contains(asset),
            "external asset {asset:?} in report.html"
        );
    }
    for (_, label) in CASES {
        assert!(html.contains(label), "report lacks case {label}");
    }
    for n in 5..=17 {
        assert!(
            html.contains(&format!("Fig. {n}.")),
            "report lacks Fig. {n}"
        );
    }
    assert!(html.contains(&format!("mudpen {}", env!("CARGO_PKG_VERSION"))));
    for text in [
        "fitting target",
        "figures only",
        "predicted (paper values withheld)",
        "deflection grows with propulsion",
        "deflection grows as the guiding angle falls",
        "deflection falls as the soil hardens",
        "deflection falls as the plate area grows",
        "pipe_law",
        "k3_n_m",
        "alpha=pi_4/",
    ] {
        assert!(html.contains(text), "report lacks {text:?}");
    }
    // One table row per record, and the report's own summary agrees.
    assert!(html.matches("<tr").count() > report.records.len());
    assert_eq!(report.worst.len(), 6);
    assert_eq!(report.trends.len(), 4);
    for w in &report.worst {
        assert_eq!(w.worst.is_none(), matches!(w.study, "B" | "F"), "{w:?}");
    }
}

#[test]
fn reruns_are_byte_identical() {
    let (_a, out_a, _) = run();
    let (_b, out_b, _) = run();
    let (a, b) = (all_files(&out_a), all_files(&out_b));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "same files"
    );
    assert_eq!(
        a[Path::new("reproduction.json")],
        b[Path::new("reproduction.json")]
    );
    for (rel, bytes) in &a {
        // The report states the run time; everything else is a pure function of the inputs.
        if rel != Path::new("report.html") {
            assert!(bytes == &b[rel], "{} differs between runs", rel.display());
        }
    }
}

#[test]
fn constants_file_errors_name_the_file_and_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    for (text, key) in [
        ("[bit]\nmass_kg = -36.0\n", "bit.mass_kg"),
        ("[bit]\nmas_kg = 36.0\n", "bit.mas_kg"),
        ("[group_abc]\nk3_n_m = -1.0\n", "group_abc.k3_n_m"),
        ("initial_depth_m = \"deep\"\n", "initial_depth_m"),
    ] {
        let file = tmp.path().join("bad.toml");
        std::fs::write(&file, text).unwrap();
        let out = tmp.path().join("out");
        let err = paper_command(
            &out,
            &PaperOptions {
                constants: Some(file.clone()),
                progress: false,
            },
        )
        .unwrap_err();
        let msg = format!("{err:#}");
        assert!(msg.contains(key), "{text:?}: {msg}");
        assert!(msg.contains(&file.display().to_string()), "{msg}");
        assert!(!out.exists(), "a rejected run writes nothing");
    }
    let missing = tmp.path().join("missing.toml");
    let err = paper_command(
        &tmp.path().join("out"),
        &PaperOptions {
            constants: Some(missing.clone()),
            progress: false,
        },
    )
    .unwrap_err();
    assert!(format!("{err:#}").contains(&missing.display().to_string()));
}

#[test]
fn a_declared_group_constant_is_recorded_and_marked() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("group.toml");
    let shipped = mudpen_io::paper::CALIBRATED_TOML;
    // The shipped set plus a group constant (replacing any it may already declare).
    let base = shipped.split("[group_abc]").next().unwrap();
    std::fs::write(&file, format!("{base}\n[group_abc]\nk3_n_m = 9000.0\n")).unwrap();
    let out = tmp.path().join("out");
    paper_command(
        &out,
        &PaperOptions {
            constants: Some(file),
            progress: false,
        },
    )
    .unwrap();
    let doc = read_json(&out.join("reproduction.json"));
    assert_eq!(
        doc["constants"]["group_abc"]["k3_n_m"].as_f64(),
        Some(9000.0)
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("declared group constant"));
    assert!(html.contains("Declared A/B/C group constant"));
    let toml = std::fs::read_to_string(out.join("constants.toml")).unwrap();
    assert!(toml.contains("[group_abc]\nk3_n_m = 9000.0"), "{toml}");
}

/// Issue 26 item 1: a published number is the model value plus an error, so it is judged by the
/// predictive band, not by the model value's band. Every record with a paper value says
/// whether it lies in each band, consistently with the bands written beside it; the predictive
/// band holds the model band's median on every record, and the whole model band where the
/// paper gives a number; and the report counts, per study, the numbers inside each.
#[test]
fn records_say_whether_the_paper_lies_in_each_band() {
    let (_tmp, out, report) = run();
    let doc = read_json(&out.join("reproduction.json"));
    let records = doc["records"].as_array().unwrap();
    let (mut published, mut in_model, mut in_predictive) = (0, 0, 0);
    for r in records {
        let band = |k: &str| -> (f64, f64) {
            (r[k]["p05"].as_f64().unwrap(), r[k]["p95"].as_f64().unwrap())
        };
        let (m, p) = (band("band"), band("predictive"));
        // The predictive band is the 5 % and 95 % quantiles of the equal-weight mixture of
        // N(m_i, s_i²) over the kept sets. At least half of the m_i lie at or below the model
        // band's median, each contributing at least ½ to the mixture's distribution function
        // there, so that function is at least ¼ at the median, and by symmetry at most ¾:
        // the median lies inside the predictive band on every record.
        let median = r["band"]["p50"].as_f64().unwrap();
        assert!(
            p.0 <= median && median <= p.1,
            "predictive holds the median: {r}"
        );
        let Some(paper) = r["paper"].as_f64() else {
            // The whole model band need not lie inside the predictive band: a sparse tail of
            // model values can reach past the mixture's quantile (measured: IV.F's θ at the
            // largest plate, model p95 7.654° against predictive p95 7.636°).
            assert!(r.get("inside_model").is_none() && r.get("inside_predictive").is_none());
            continue;
        };
        // Where the paper gives a number, the predictive band holds the whole model band:
        // measured on the shipped sample (all 33), not implied by the definition.
        assert!(p.0 <= m.0 && m.1 <= p.1, "predictive holds model band: {r}");
        let inside_model = r["inside_model"].as_bool().expect("inside_model is a bool");
        let inside_predictive = r["inside_predictive"].as_bool().expect("a bool");
        assert_eq!(inside_model, (m.0..=m.1).contains(&paper), "{r}");
        assert_eq!(inside_predictive, (p.0..=p.1).contains(&paper), "{r}");
        published += 1;
        in_model += usize::from(inside_model);
        in_predictive += usize::from(inside_predictive);
    }
    assert_eq!(published, 33);
    // The model band is the narrower: it must miss some rounded published numbers that the
    // predictive band holds.
    assert!(in_model < in_predictive, "{in_model} vs {in_predictive}");
    let counts = &report.band_counts;
    assert_eq!(counts.iter().map(|c| c.published).sum::<usize>(), published);
    assert_eq!(
        counts.iter().map(|c| c.inside_model).sum::<usize>(),
        in_model
    );
    assert_eq!(
        counts.iter().map(|c| c.inside_predictive).sum::<usize>(),
        in_predictive
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let worst = &html[html.find("id=\"worst\"").unwrap()..html.find("id=\"trends\"").unwrap()];
    for c in counts.iter().filter(|c| c.published > 0) {
        let row = worst
            .split("<tr>")
            .find(|row| row.starts_with(&format!("<td>{}</td>", c.study)))
            .unwrap_or_else(|| panic!("no row of study {}", c.study));
        assert!(
            row.contains(&format!(
                "<td class=\"n\">{} of {}</td><td class=\"n\">{} of {}</td>",
                c.inside_model, c.published, c.inside_predictive, c.published
            )),
            "{row}"
        );
    }
}

/// Issue 26 item 4: every record of `reproduction.json` carries its standardised residual
/// r = (paper − predictive.p50) / predictive_sd, null where the paper gives no number, with the
/// sign of "the paper printed more than the model predicts".
#[test]
fn standardised_residuals_are_recomputed_from_reproduction_json() {
    let (_tmp, out, _report) = run();
    let doc = read_json(&out.join("reproduction.json"));
    let (mut published, mut positive) = (0, 0);
    for r in doc["records"].as_array().unwrap() {
        let residual = &r["standardised_residual"];
        let sd = r["predictive_sd"].as_f64().expect("predictive_sd");
        assert!(sd > 0.0, "{r}");
        let Some(paper) = r["paper"].as_f64() else {
            assert!(residual.is_null(), "no paper value, no residual: {r}");
            continue;
        };
        let median = r["predictive"]["p50"].as_f64().unwrap();
        let got = residual
            .as_f64()
            .expect("a number where the paper gives one");
        let want = (paper - median) / sd;
        assert!(
            (got - want).abs() <= 1e-12 * want.abs().max(1.0),
            "{got} vs {want}: {r}"
        );
        // The sign convention on its own: above the predictive median is positive.
        if paper != median {
            assert_eq!(got > 0.0, paper > median, "{r}");
        }
        // The ±1.645 band is the predictive band (the mixture is near-normal).
        assert_eq!(
            got.abs() > 1.645,
            !r["inside_predictive"].as_bool().unwrap(),
            "{r}"
        );
        published += 1;
        positive += usize::from(got > 0.0);
    }
    assert_eq!(published, 33);
    // Both signs occur: a flipped convention cannot pass as a one-signed set.
    assert!(
        positive > 0 && positive < published,
        "{positive} of {published}"
    );
    // E soft's Z: the paper's 0.130 m is below the model (0.155 m), so its residual is
    // negative.
    let soft_z = doc["records"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["case"] == "soft" && r["quantity"] == "z_final_m")
        .unwrap();
    assert!(
        soft_z["standardised_residual"].as_f64().unwrap() < -1.645,
        "{soft_z}"
    );
}

/// Issue 26 item 4: one residual figure per study with published numbers (A, C, D, E), naming
/// each published number by case · quantity and marking those outside ±1.645; none for B and
/// F; the report shows each.
#[test]
fn every_study_with_paper_values_has_a_residual_figure() {
    let (_tmp, out, report) = run();
    let bands = report
        .bands
        .as_ref()
        .expect("the shipped sample gives bands");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let studies: Vec<&str> = PPC_FIGURE_FILES.iter().map(|(s, _)| *s).collect();
    assert_eq!(studies, ["A", "C", "D", "E"]);
    for study in ["B", "F"] {
        let file = format!("ppc_{}.svg", study.to_lowercase());
        assert!(!out.join("figures").join(&file).exists(), "{file}");
        assert!(
            bands.iter().all(|b| b.study != study || b.paper.is_none()),
            "{study} has paper values but no residual figure"
        );
    }
    for (study, file) in PPC_FIGURE_FILES {
        let path = out.join("figures").join(file);
        let svg =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(!svg.contains("NaN"), "{file}");
        assert!(svg.contains(&format!("Study IV.{study}")), "{file}: title");
        let texts: Vec<&str> = svg.split("<text").collect();
        let mut outside = 0;
        for b in bands
            .iter()
            .filter(|b| b.study == study && b.paper.is_some())
        {
            let (legend, tail) = (legend_text(&b.case), format!("· {}\n", b.quantity));
            assert!(
                texts
                    .iter()
                    .any(|t| t.contains(&legend) && t.contains(&tail)),
                "{file}: no point {} · {}",
                b.case,
                b.quantity
            );
            let r = b.standardised_residual().unwrap();
            if r.abs() > 1.645 {
                outside += 1;
                assert!(
                    svg.contains(&format!("r = {r:+.1}")),
                    "{file}: {} {} r = {r} not marked",
                    b.case,
                    b.quantity
                );
            }
        }
        // One red triangle an outside point, and the key's.
        let marks = svg
            .split('<')
            .filter(|e| e.starts_with("polygon") && e.contains("#C80000"))
            .count();
        assert_eq!(marks, outside + 1, "{file}");
        assert!(
            html.contains(&format!("figures/{file}")),
            "report lacks {file}"
        );
    }
    assert!(html.contains("posterior predictive check"));
}

/// Issue 28 item 6: the report opens with its verdict (the worst error per study, then the
/// trends); the constants come last.
#[test]
fn report_opens_with_the_worst_error_per_study() {
    let (_tmp, out, _) = run();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let at = |needle: &str| {
        html.find(needle)
            .unwrap_or_else(|| panic!("report lacks {needle:?}"))
    };
    let first_table = at("<table");
    assert!(
        at("<h2 id=\"worst\">") < first_table,
        "the first table is the worst errors"
    );
    assert!(html[first_table..].starts_with("<table>\n<tr><th>study</th><th>use of the paper"));
    assert!(at("<h2 id=\"worst\">") < at("<h2 id=\"trends\">"));
    for later in ["records", "figures", "files"] {
        assert!(
            at(&format!("<h2 id=\"{later}\">")) < at("<h2 id=\"constants\">"),
            "{later}"
        );
    }
    assert!(at("<h2 id=\"constants\">") > at("<h2 id=\"files\">"));
    // The table's marks are explained, and its numbers do not wrap.
    assert!(html.contains("is no failure by itself"));
    assert!(html
        .contains("td.n{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}"));
    assert!(!html.contains("paper outside"));
}

/// The legend text of a case label: the paper's symbol with its unit (issue 13).
fn legend_text(label: &str) -> String {
    match label.split_once('=') {
        Some(("alpha", v)) => format!("α = {}", v.replace("pi", "π")),
        Some(("F", v)) => format!("F = {} N", v.trim_end_matches('N')),
        Some(("area", v)) => format!("A = {v} m²"),
        _ => match label.strip_prefix("change-") {
            Some(t) => format!("paper-a → middle at t = {} s", t.trim_end_matches('s')),
            None if ["soft", "middle", "hard"].contains(&label) => format!("{label} (C = "),
            None => label.to_string(),
        },
    }
}

/// Issue 28 item 6, checked in a browser: headless Chromium lays out `report.html` at 1400 px
/// and a script (in a copy of the page; the report itself has none) measures it. The verdict
/// is on the first screen, no number cell of a table wraps, and the two-panel figures are
/// shown at 0.85 of their size or more (their tick labels then at least 12 px). Skipped, with
/// the reason printed, when `chromium` is not installed (Debian: `apt-get install -y
/// chromium`).
#[test]
fn report_reads_at_1400_px_in_chromium() {
    let found = std::process::Command::new("chromium")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        eprintln!("skipped: no chromium on PATH (apt-get install -y chromium)");
        return;
    }
    let (tmp, out, _) = run();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let probe = r#"<script>
var r = [];
var worst = document.getElementById("worst").getBoundingClientRect().top;
r.push("worst_top=" + Math.round(worst));
var wrapped = 0;
document.querySelectorAll("td.n").forEach(function (td) {
  // A cell is as tall as its row: count the lines of its own text instead.
  var range = document.createRange();
  range.selectNodeContents(td);
  var tops = {};
  Array.prototype.forEach.call(range.getClientRects(), function (b) {
    if (b.width > 0) tops[Math.round(b.bottom)] = true;
  });
  if (Object.keys(tops).length > 1) wrapped++;
});
r.push("wrapped=" + wrapped);
var scale = 1e9;
document.querySelectorAll("figure > svg").forEach(function (svg) {
  var w = parseFloat(svg.getAttribute("width"));
  if (w > 1000) scale = Math.min(scale, svg.getBoundingClientRect().width / w);
});
r.push("min_wide_scale=" + scale.toFixed(3));
document.body.setAttribute("data-probe", r.join(" "));
</script></body>"#;
    let page = tmp.path().join("probe.html");
    std::fs::write(&page, html.replace("</body>", probe)).unwrap();
    let profile = tempfile::tempdir().unwrap();
    let dom = std::process::Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--window-size=1400,2000",
            "--dump-dom",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("running chromium");
    let dom = String::from_utf8_lossy(&dom.stdout);
    let probe = dom
        .split("data-probe=\"")
        .nth(1)
        .and_then(|p| p.split('"').next())
        .unwrap_or_else(|| panic!("chromium ran no probe: {}", &dom[..dom.len().min(400)]));
    let value = |key: &str| -> f64 {
        probe
            .split(' ')
            .find_map(|kv| kv.strip_prefix(&format!("{key}=")))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{key} missing from {probe}"))
    };
    assert!(
        value("worst_top") < 1000.0,
        "verdict below the first screen: {probe}"
    );
    assert_eq!(value("wrapped"), 0.0, "number cells wrap: {probe}");
    let scale = value("min_wide_scale");
    assert!(
        (0.85..1e9).contains(&scale),
        "two-panel figures shrunk: {probe}"
    );
}
