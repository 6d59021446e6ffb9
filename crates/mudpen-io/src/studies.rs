//! The paper's Section IV studies as cases (docs/model.md §10), and their paper-vs-model records.
//!
//! Pure: cases are built from a [`PaperConstants`] set, run on the one stage simulator, and
//! turned into `reproduction.json` records. Files and figures are written by the callers.
//!
//! Between studies only the paper's stated inputs change (soil, guiding angle, propulsion,
//! plate area, geology change). Studies A, B and C may use one declared extra constant
//! ([`PaperConstants::group_abc`]); docs/model.md §8 shows that they do not share IV.D's
//! baseline. Study F uses the main set: it is predicted, not fitted.

use mudpen_core::soil::{Seabed, Soil};
use mudpen_core::stage::summary::{Quantity, Summary};
use mudpen_core::stage::{run_stage, stage_summary, StageRun, StageSpec};
use mudpen_core::StageError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The published Section IV numbers (A, C, D, E), shipped as data.
pub const PAPER_DATA_JSON: &str = include_str!("../../../data/paper-iv.json");

pub use crate::config::{PaperConstants, PaperConstantsToml};

/// One case of one study.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Study letter, `A`..`F`.
    pub study: &'static str,
    /// The exact case label of docs/model.md §10.
    pub label: String,
    /// The stage to simulate.
    pub spec: StageSpec,
    /// The summary keys the study reports.
    pub quantities: &'static [&'static str],
}

/// The studies in order.
pub const STUDIES: [&str; 6] = ["A", "B", "C", "D", "E", "F"];

const Q_A: &[&str] = &["p1_initial_n", "p1_max_n", "p2_max_n"];
const Q_B: &[&str] = &[
    "p1_max_n",
    "q_max_deg_s",
    "theta_final_deg",
    "x_final_m",
    "z_final_m",
];
const Q_C: &[&str] = &["theta_final_deg"];
const Q_D: &[&str] = &[
    "x_final_m",
    "z_final_m",
    "v_xi_max_m_s",
    "v_zeta_max_m_s",
    "theta_final_deg",
    "q_max_deg_s",
];
const Q_E: &[&str] = &["x_final_m", "z_final_m", "theta_final_deg"];
const Q_F: &[&str] = &[
    "p1_max_n",
    "p2_max_n",
    "x_final_m",
    "z_final_m",
    "theta_final_deg",
];

fn preset(name: &str) -> Soil {
    Soil::preset(name).expect("a shipped preset")
}

/// Builds every case of Section IV (A-F) from one constant set.
pub fn paper_cases(pc: &PaperConstants) -> Result<Vec<Case>, StageError> {
    let base = |study: &str| -> Result<StageSpec, StageError> {
        Ok(StageSpec {
            constants: pc.for_study(study)?,
            initial_depth_m: pc.initial_depth_m,
            solver: pc.solver,
            ..StageSpec::paper_baseline()
        })
    };
    let mut cases = Vec::new();
    let mut push = |study: &'static str, label: String, spec: StageSpec, quantities| {
        cases.push(Case {
            study,
            label,
            spec,
            quantities,
        })
    };
    push("A", "baseline".into(), base("A")?, Q_A);
    for t in [0.2, 0.5] {
        let mut s = base("B")?;
        s.seabed = Seabed::uniform(preset("paper-a")).with_change(t, preset("middle"));
        push("B", format!("change-{t}s"), s, Q_B);
    }
    for (label, div) in [
        ("alpha=pi/4", 4.0),
        ("alpha=pi/6", 6.0),
        ("alpha=pi/10", 10.0),
    ] {
        let mut s = base("C")?;
        s.plate.guiding_angle_rad = std::f64::consts::PI / div;
        push("C", label.into(), s, Q_C);
    }
    for f in [2500.0, 3000.0, 3500.0] {
        let mut s = base("D")?;
        s.propulsion_n = f;
        push("D", format!("F={f}N"), s, Q_D);
    }
    for soil in ["soft", "middle", "hard"] {
        let mut s = base("E")?;
        s.propulsion_n = 3500.0;
        s.seabed = Seabed::uniform(preset(soil));
        push("E", soil.into(), s, Q_E);
    }
    for a in [0.00625, 0.0125, 0.025, 0.0375, 0.05] {
        let mut s = base("F")?;
        s.plate.area_m2 = a;
        push("F", format!("area={a}"), s, Q_F);
    }
    Ok(cases)
}

/// A summary quantity by its `summary.json` key ([`Quantity::of`]); `None` for an unknown key
/// or an event that never happened.
pub fn quantity(s: &Summary, key: &str) -> Option<f64> {
    Quantity::from_key(key)?.of(s)
}

/// The unit of a summary key ([`Quantity::unit`]); empty for an unknown key.
pub fn unit_of(key: &str) -> &'static str {
    Quantity::from_key(key).map_or("", Quantity::unit)
}

/// One paper-vs-model number (docs/model.md §9 `reproduction.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// Study letter.
    pub study: String,
    /// Case label.
    pub case: String,
    /// Summary key.
    pub quantity: String,
    /// Unit of the quantity.
    pub unit: String,
    /// The model's value (absent in a reference-data file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<f64>,
    /// The paper's value, or null where the paper gives none.
    pub paper: Option<f64>,
}

impl Record {
    /// Relative error (model − paper)/paper, when both exist.
    pub fn rel_error(&self) -> Option<f64> {
        match (self.model, self.paper) {
            (Some(m), Some(p)) if p != 0.0 => Some((m - p) / p),
            _ => None,
        }
    }
}

/// A set of reference records (the shape of `data/paper-iv.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceData {
    /// Where the numbers come from.
    #[serde(default)]
    pub source: String,
    /// The records; `model` is ignored.
    pub records: Vec<Record>,
}

impl ReferenceData {
    /// The shipped published numbers.
    pub fn published() -> Self {
        serde_json::from_str(PAPER_DATA_JSON).expect("data/paper-iv.json is valid")
    }

    /// The paper value of (study, case, quantity), if any.
    pub fn lookup(&self, study: &str, case: &str, quantity: &str) -> Option<f64> {
        self.records
            .iter()
            .find(|r| r.study == study && r.case == case && r.quantity == quantity)
            .and_then(|r| r.paper)
    }
}

/// A case and its recorded run.
pub struct CaseRun {
    /// The case.
    pub case: Case,
    /// Its recorded stage.
    pub run: StageRun,
}

/// Runs cases in parallel (rayon), recording trajectories; `progress` is called after each.
pub fn run_cases(
    cases: Vec<Case>,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<CaseRun>, StageError> {
    cases
        .into_par_iter()
        .map(|case| {
            let run = run_stage(&case.spec)?;
            progress();
            Ok(CaseRun { case, run })
        })
        .collect()
}

/// Runs cases for their summaries only (the fast path used by calibration), sequentially.
pub fn summarise_cases(cases: &[Case]) -> Result<Vec<Summary>, StageError> {
    cases.iter().map(|c| stage_summary(&c.spec)).collect()
}

/// Paper-vs-model records for every case × reported quantity.
pub fn records(runs: &[(&Case, &Summary)], reference: &ReferenceData) -> Vec<Record> {
    let mut out = Vec::new();
    for (case, summary) in runs {
        for q in case.quantities {
            out.push(Record {
                study: case.study.to_string(),
                case: case.label.clone(),
                quantity: (*q).to_string(),
                unit: unit_of(q).to_string(),
                model: quantity(summary, q),
                paper: reference.lookup(case.study, &case.label, q),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_published_number_has_a_case() {
        let cases = paper_cases(&PaperConstants::reference()).unwrap();
        let data = ReferenceData::published();
        assert_eq!(data.records.len(), 33);
        for r in &data.records {
            let case = cases
                .iter()
                .find(|c| c.study == r.study && c.label == r.case)
                .unwrap_or_else(|| panic!("no case {} {}", r.study, r.case));
            assert!(case.quantities.contains(&r.quantity.as_str()), "{r:?}");
        }
        let labels: Vec<_> = cases
            .iter()
            .map(|c| format!("{}:{}", c.study, c.label))
            .collect();
        assert_eq!(
            labels,
            [
                "A:baseline",
                "B:change-0.2s",
                "B:change-0.5s",
                "C:alpha=pi/4",
                "C:alpha=pi/6",
                "C:alpha=pi/10",
                "D:F=2500N",
                "D:F=3000N",
                "D:F=3500N",
                "E:soft",
                "E:middle",
                "E:hard",
                "F:area=0.00625",
                "F:area=0.0125",
                "F:area=0.025",
                "F:area=0.0375",
                "F:area=0.05",
            ]
        );
    }

    #[test]
    fn constants_file_round_trips() {
        let mut pc = PaperConstants::reference();
        pc.bit.k3_n_m = 12_345.678;
        pc.bit.plate_reaction = mudpen_core::params::PlateReaction::Mobilised;
        pc.bit.rotation_viscosity_n_m_s_rad = 900.0;
        pc.bit.rotation_model = mudpen_core::params::RotationModel::QuasiStatic;
        pc.group_abc = Some(("k3_n_m".into(), 5000.5));
        let back = PaperConstants::from_toml_str(&pc.to_toml()).unwrap();
        assert_eq!(back, pc);
        let err = PaperConstants::from_toml_str("[group_abc]\nk3_n_m = 1.0\nmass_kg = 2.0\n")
            .unwrap_err();
        assert_eq!(err.key_path(), "group_abc");
        let err = PaperConstants::from_toml_str("[group_abc]\nmass_kg = -2.0\n").unwrap_err();
        assert_eq!(err.key_path(), "group_abc.mass_kg");
        let err = PaperConstants::from_toml_str("[bit]\nmas_kg = 2.0\n").unwrap_err();
        assert_eq!(err.key_path(), "bit.mas_kg");
    }

    #[test]
    fn group_constant_applies_to_a_b_c_only() {
        let mut pc = PaperConstants::reference();
        pc.group_abc = Some(("k3_n_m".into(), 5000.0));
        for c in paper_cases(&pc).unwrap() {
            let expect = if matches!(c.study, "A" | "B" | "C") {
                5000.0
            } else {
                27_700.0
            };
            assert_eq!(c.spec.constants.k3_n_m, expect, "{} {}", c.study, c.label);
        }
    }
}
