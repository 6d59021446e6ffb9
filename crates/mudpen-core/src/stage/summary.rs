//! The stage summary of docs/model.md §9, accumulated from samples and events without storing them.
//!
//! The summary holds typed values: angles in radians, the end reason as an [`EndReason`], and
//! `Option`s for times that may never happen. The JSON shape of `summary.json` (degrees, the
//! `end_reason` strings) is the I/O layer's job.
//!
//! Maxima are found by the simulator on the integrator's dense output, including the partial
//! step that ends at an event (see [`crate::stage::Peaks`]), and are never extrapolated; the
//! builder takes the larger of those and of the samples it sees.

use super::spec::{EndReason, EventKind, Sample, StageEvent, StageObserver, StageOutcome};
use crate::dynamics::DofMode;

/// Solver statistics of a stage summary (reported in `summary.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SolverCounts {
    /// Accepted steps.
    pub steps: usize,
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
    /// Hybrid events.
    pub events: usize,
}

/// The summary of one stage (docs/model.md §9), in typed values: SI units with angles in
/// radians, and an [`EndReason`]. [`Summary::theta_final_deg`] and [`Summary::q_max_deg_s`]
/// give the two angles in the degrees that `summary.json` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Final ξ, m.
    pub x_final_m: f64,
    /// Final ζ, m (down positive).
    pub z_final_m: f64,
    /// Final translation S, m.
    pub s_final_m: f64,
    /// Final deflection θ, rad.
    pub theta_final_rad: f64,
    /// Final depth below the seabed, m.
    pub depth_final_m: f64,
    /// max |ξ̇|, m/s.
    pub v_xi_max_m_s: f64,
    /// max |ζ̇|, m/s.
    pub v_zeta_max_m_s: f64,
    /// max |q|, rad/s.
    pub q_max_rad_s: f64,
    /// P1 at t = 0, N.
    pub p1_initial_n: f64,
    /// max P1, N.
    pub p1_max_n: f64,
    /// max P2, N.
    pub p2_max_n: f64,
    /// max P3, N.
    pub p3_max_n: f64,
    /// max P4, N.
    pub p4_max_n: f64,
    /// max P5, N.
    pub p5_max_n: f64,
    /// max |M|, N·m.
    pub pipe_torque_max_n_m: f64,
    /// Last time the translation stuck, s.
    pub t_translation_stop_s: Option<f64>,
    /// First time the rotation started, s.
    pub t_rotation_start_s: Option<f64>,
    /// Last time the rotation stuck, s.
    pub t_rotation_stop_s: Option<f64>,
    /// End time, s.
    pub t_end_s: f64,
    /// Why the stage ended.
    pub end_reason: EndReason,
    /// Solver statistics.
    pub solver: SolverCounts,
}

impl Summary {
    /// Final deflection θ, degrees.
    pub fn theta_final_deg(&self) -> f64 {
        self.theta_final_rad.to_degrees()
    }

    /// max |q|, deg/s.
    pub fn q_max_deg_s(&self) -> f64 {
        self.q_max_rad_s.to_degrees()
    }
}

/// How a summary quantity reads when its event never happens in a stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Edge {
    /// Every stage has a value: a final state, a maximum over the stage, the end time.
    Always,
    /// The time of an event that may never happen (a stop, a start): `null` in
    /// `summary.json`, an empty cell in an ensemble row, an undefined sensitivity.
    NullIfNever,
}

/// A [`Summary`] field as [`Quantity::of`] reads it.
trait QuantityValue {
    fn quantity_value(self) -> Option<f64>;
}

impl QuantityValue for f64 {
    fn quantity_value(self) -> Option<f64> {
        Some(self)
    }
}

impl QuantityValue for Option<f64> {
    fn quantity_value(self) -> Option<f64> {
        self
    }
}

/// Declares the summary quantities once: variant, `summary.json` key, unit, edge convention
/// and accessor. Generates [`Quantity`] with its `ALL`, `key`, `unit`, `edge`, `of` and
/// [`std::str::FromStr`]; the JSON shape, the paper studies, the sensitivities and the
/// ensemble columns read every quantity through it.
macro_rules! summary_quantities {
    ($(
        $(#[doc = $doc:literal])+
        $variant:ident $key:ident: $unit:literal, $edge:ident, |$s:ident| $get:expr;
    )+) => {
        /// A quantity of the stage summary, by its `summary.json` key; see the declaration
        /// table in this module's source for key, unit, edge convention and accessor.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Quantity {
            $( $(#[doc = $doc])+ $variant, )+
        }

        impl Quantity {
            /// Every quantity, in `summary.json` order.
            pub const ALL: &'static [Quantity] = &[$(Quantity::$variant),+];

            /// The `summary.json` key.
            pub const fn key(self) -> &'static str {
                match self {
                    $(Quantity::$variant => stringify!($key),)+
                }
            }

            /// The unit, as records and figures print it (`deg`, `m/s`, `N·m`, ...).
            pub const fn unit(self) -> &'static str {
                match self {
                    $(Quantity::$variant => $unit,)+
                }
            }

            /// How the quantity reads when its event never happens.
            pub const fn edge(self) -> Edge {
                match self {
                    $(Quantity::$variant => Edge::$edge,)+
                }
            }

            /// The quantity's value in `s` (degrees for the `_deg` keys); `None` only for an
            /// [`Edge::NullIfNever`] quantity whose event did not happen.
            pub fn of(self, s: &Summary) -> Option<f64> {
                match self {
                    $(Quantity::$variant => {
                        let $s = s;
                        QuantityValue::quantity_value($get)
                    })+
                }
            }
        }
    };
}

summary_quantities! {
    /// Final ξ of G, m.
    XFinalM x_final_m: "m", Always, |s| s.x_final_m;
    /// Final ζ of G, m (down positive).
    ZFinalM z_final_m: "m", Always, |s| s.z_final_m;
    /// Final translation S, m.
    SFinalM s_final_m: "m", Always, |s| s.s_final_m;
    /// Final deflection θ, degrees.
    ThetaFinalDeg theta_final_deg: "deg", Always, |s| s.theta_final_deg();
    /// Final depth below the seabed, m.
    DepthFinalM depth_final_m: "m", Always, |s| s.depth_final_m;
    /// max |ξ̇|, m/s.
    VXiMaxMS v_xi_max_m_s: "m/s", Always, |s| s.v_xi_max_m_s;
    /// max |ζ̇|, m/s.
    VZetaMaxMS v_zeta_max_m_s: "m/s", Always, |s| s.v_zeta_max_m_s;
    /// max |q|, deg/s.
    QMaxDegS q_max_deg_s: "deg/s", Always, |s| s.q_max_deg_s();
    /// P1 at t = 0, N: σ(H0)·A, a quantity with known elasticities (the analytic checks).
    P1InitialN p1_initial_n: "N", Always, |s| s.p1_initial_n;
    /// max P1, N.
    P1MaxN p1_max_n: "N", Always, |s| s.p1_max_n;
    /// max P2, N.
    P2MaxN p2_max_n: "N", Always, |s| s.p2_max_n;
    /// max P3, N.
    P3MaxN p3_max_n: "N", Always, |s| s.p3_max_n;
    /// max P4, N.
    P4MaxN p4_max_n: "N", Always, |s| s.p4_max_n;
    /// max P5, N.
    P5MaxN p5_max_n: "N", Always, |s| s.p5_max_n;
    /// max |M|, N·m.
    PipeTorqueMaxNM pipe_torque_max_n_m: "N·m", Always, |s| s.pipe_torque_max_n_m;
    /// Last time the translation stuck, s.
    TTranslationStopS t_translation_stop_s: "s", NullIfNever, |s| s.t_translation_stop_s;
    /// First time the rotation started, s.
    TRotationStartS t_rotation_start_s: "s", NullIfNever, |s| s.t_rotation_start_s;
    /// Last time the rotation stuck, s.
    TRotationStopS t_rotation_stop_s: "s", NullIfNever, |s| s.t_rotation_stop_s;
    /// End time, s.
    TEndS t_end_s: "s", Always, |s| s.t_end_s;
}

impl Quantity {
    /// The quantity of a `summary.json` key, if it is one.
    pub fn from_key(key: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|q| q.key() == key)
    }
}

impl std::str::FromStr for Quantity {
    type Err = String;

    /// Parses a `summary.json` key; the error lists the keys.
    fn from_str(key: &str) -> Result<Self, String> {
        Self::from_key(key).ok_or_else(|| {
            let keys: Vec<&str> = Self::ALL.iter().map(|q| q.key()).collect();
            format!("expected a summary key, one of {}", keys.join(", "))
        })
    }
}

/// Running maximum of |f| over the samples.
#[derive(Debug, Clone, Copy, Default)]
struct PeakTracker {
    best: f64,
}

impl PeakTracker {
    fn push(&mut self, _t: f64, v: f64) {
        let v = v.abs();
        if v > self.best {
            self.best = v;
        }
    }

    /// The larger of the samples' maximum and the maximum found on the dense output.
    fn value(&self, on_dense_output: f64) -> f64 {
        self.best.max(on_dense_output)
    }
}

/// Accumulates a [`Summary`] as a [`StageObserver`].
#[derive(Debug, Clone, Default)]
pub struct SummaryBuilder {
    v_xi: PeakTracker,
    v_zeta: PeakTracker,
    q: PeakTracker,
    p: [PeakTracker; 5],
    pipe: PeakTracker,
    p1_initial: Option<f64>,
    t_translation_stop: Option<f64>,
    t_rotation_start: Option<f64>,
    t_rotation_stop: Option<f64>,
}

impl StageObserver for SummaryBuilder {
    fn on_sample(&mut self, s: &Sample) {
        let t = s.t_s;
        if self.p1_initial.is_none() {
            self.p1_initial = Some(s.forces.p1_n);
        }
        self.v_xi.push(t, s.v_xi_m_s);
        self.v_zeta.push(t, s.v_zeta_m_s);
        self.q.push(t, s.state.q_rad_s);
        let f = &s.forces;
        for (tr, v) in self
            .p
            .iter_mut()
            .zip([f.p1_n, f.p2_n, f.p3_n, f.p4_n, f.p5_n])
        {
            tr.push(t, v);
        }
        self.pipe.push(t, s.pipe_torque_n_m);
    }

    fn on_event(&mut self, e: &StageEvent) {
        match e.kind {
            EventKind::TranslationStop => self.t_translation_stop = Some(e.t_s),
            EventKind::RotationStart(m) if m != DofMode::Stuck => {
                self.t_rotation_start.get_or_insert(e.t_s);
            }
            EventKind::RotationStop => self.t_rotation_stop = Some(e.t_s),
            _ => {}
        }
    }
}

impl SummaryBuilder {
    /// Finishes the summary with the stage outcome.
    pub fn finish(self, outcome: &StageOutcome) -> Summary {
        let f = &outcome.final_sample;
        let pk = &outcome.peaks;
        Summary {
            x_final_m: f.state.xi_m,
            z_final_m: f.state.zeta_m,
            s_final_m: f.state.s_m,
            theta_final_rad: f.state.theta_rad,
            depth_final_m: f.depth_m,
            v_xi_max_m_s: self.v_xi.value(pk.v_xi_m_s),
            v_zeta_max_m_s: self.v_zeta.value(pk.v_zeta_m_s),
            q_max_rad_s: self.q.value(pk.q_rad_s),
            p1_initial_n: self.p1_initial.unwrap_or(f.forces.p1_n),
            p1_max_n: self.p[0].value(pk.p_n[0]),
            p2_max_n: self.p[1].value(pk.p_n[1]),
            p3_max_n: self.p[2].value(pk.p_n[2]),
            p4_max_n: self.p[3].value(pk.p_n[3]),
            p5_max_n: self.p[4].value(pk.p_n[4]),
            pipe_torque_max_n_m: self.pipe.value(pk.pipe_torque_n_m),
            t_translation_stop_s: self.t_translation_stop,
            t_rotation_start_s: self.t_rotation_start,
            t_rotation_stop_s: self.t_rotation_stop,
            t_end_s: f.t_s,
            end_reason: outcome.end_reason,
            solver: SolverCounts {
                steps: outcome.stats.steps,
                rhs_evals: outcome.stats.rhs_evals,
                events: outcome.stats.events,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::soil::{Seabed, Soil};
    use crate::stage::{stage_summary, StageSpec};

    /// The unit a key's suffix names (`_deg_s` deg/s, `_m_s` m/s, `_n_m` N·m, ...).
    fn suffix_unit(key: &str) -> &'static str {
        [
            ("_deg_s", "deg/s"),
            ("_deg", "deg"),
            ("_m_s", "m/s"),
            ("_n_m", "N·m"),
            ("_m", "m"),
            ("_n", "N"),
            ("_s", "s"),
        ]
        .iter()
        .find(|(suffix, _)| key.ends_with(suffix))
        .map_or("", |&(_, unit)| unit)
    }

    #[test]
    fn keys_parse_back_and_units_follow_the_suffix() {
        for &q in Quantity::ALL {
            assert_eq!(q.key().parse::<Quantity>(), Ok(q));
            assert_eq!(q.unit(), suffix_unit(q.key()), "{}", q.key());
        }
        assert!("theta_final_rad".parse::<Quantity>().is_err());
    }

    /// Over a family of stages (four soils, three propulsions, with and without a geology
    /// change), an `Always` quantity always has a finite value and a `NullIfNever` one is
    /// missing exactly when its summary field is.
    #[test]
    fn the_edge_convention_holds_on_a_family_of_stages() {
        for (i, soil) in ["paper-a", "soft", "middle", "hard"].iter().enumerate() {
            for f in [1000.0, 3000.0, 3500.0] {
                let mut spec = StageSpec::paper_baseline();
                spec.propulsion_n = f;
                spec.seabed = Seabed::uniform(Soil::preset(soil).unwrap());
                if i % 2 == 1 {
                    spec.seabed = spec
                        .seabed
                        .with_change(0.1, Soil::preset("middle").unwrap());
                }
                let s = stage_summary(&spec).unwrap();
                for &q in Quantity::ALL {
                    match q.edge() {
                        Edge::Always => assert!(q.of(&s).unwrap().is_finite(), "{}", q.key()),
                        Edge::NullIfNever => {
                            let field = match q {
                                Quantity::TTranslationStopS => s.t_translation_stop_s,
                                Quantity::TRotationStartS => s.t_rotation_start_s,
                                Quantity::TRotationStopS => s.t_rotation_stop_s,
                                _ => panic!("{} is not an event time", q.key()),
                            };
                            assert_eq!(q.of(&s), field);
                        }
                    }
                }
            }
        }
    }
}
