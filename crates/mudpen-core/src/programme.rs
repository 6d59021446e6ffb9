//! The precision of a printed control programme: lengths to the millimetre, propulsions to the
//! newton, toolfaces to a tenth of a degree. The planner builds every candidate schedule at
//! this precision ([`BoreStage::quantised`]), so what it judges is what `schedule.csv` prints
//! and what a replay of that file simulates.

use crate::bore::BoreStage;

/// The precision of a printed control programme, m: lengths are commanded to the millimetre.
///
/// A schedule is simulated, judged and written at exactly this precision
/// ([`BoreStage::quantised`]), so a crew's printed programme replays to the plan.
pub const LENGTH_QUANTUM_M: f64 = 1e-3;
/// The precision of a commanded propulsion, N: the newton (a drill rig's gauge reads no finer).
pub const PROPULSION_QUANTUM_N: f64 = 1.0;
/// The precision of a commanded toolface, degrees: a tenth of a degree, finer than any
/// toolface a rig can hold and far below what moves the exit (0.1° of roll over 60 m of bore
/// moves it by millimetres).
pub const TOOLFACE_QUANTUM_DEG: f64 = 0.1;

/// `length_m` rounded to the nearest [`LENGTH_QUANTUM_M`]: the nearest `f64` to k mm, which
/// is what the decimal `format!("{:.3}")` writes reads back to.
pub fn quantise_length_m(length_m: f64) -> f64 {
    (length_m * 1e3).round() / 1e3 + 0.0
}

/// `length_m` rounded up to the next [`LENGTH_QUANTUM_M`] (a drill that must be at least this
/// long, e.g. to clear a bend window).
pub fn quantise_length_up_m(length_m: f64) -> f64 {
    (length_m * 1e3).ceil() / 1e3 + 0.0
}

/// `propulsion_n` rounded to the nearest [`PROPULSION_QUANTUM_N`].
pub fn quantise_propulsion_n(propulsion_n: f64) -> f64 {
    propulsion_n.round() + 0.0
}

/// `toolface_rad` rounded to the nearest [`TOOLFACE_QUANTUM_DEG`] in degrees, back in
/// radians exactly as a written `toolface_deg` of one decimal is read (`deg.to_radians()`).
pub fn quantise_toolface_rad(toolface_rad: f64) -> f64 {
    ((toolface_rad.to_degrees() * 10.0).round() / 10.0 + 0.0).to_radians()
}

impl BoreStage {
    /// The stage at the programme's precision: a drill's length to [`LENGTH_QUANTUM_M`], a
    /// steer's propulsion to [`PROPULSION_QUANTUM_N`] and toolface to
    /// [`TOOLFACE_QUANTUM_DEG`]. Idempotent; written with 3, 0 and 1 decimals and read back,
    /// a quantised stage is the same `f64`s.
    ///
    /// ```
    /// use mudpen_core::bore::BoreStage;
    /// let s = BoreStage::Drill { length_m: 6.7500089999999995 }.quantised();
    /// assert_eq!(s, BoreStage::Drill { length_m: 6.75 });
    /// assert_eq!(s.quantised(), s);
    /// let t = BoreStage::Steer { toolface_rad: 0.05, propulsion_n: 2833.3333333333335 }.quantised();
    /// let BoreStage::Steer { toolface_rad, propulsion_n } = t else { unreachable!() };
    /// assert_eq!((format!("{:.1}", toolface_rad.to_degrees()), propulsion_n), ("2.9".into(), 2833.0));
    /// assert_eq!(toolface_rad, "2.9".parse::<f64>().unwrap().to_radians());
    /// ```
    pub fn quantised(self) -> Self {
        match self {
            Self::Steer {
                toolface_rad,
                propulsion_n,
            } => Self::Steer {
                toolface_rad: quantise_toolface_rad(toolface_rad),
                propulsion_n: quantise_propulsion_n(propulsion_n),
            },
            Self::Drill { length_m } => Self::Drill {
                length_m: quantise_length_m(length_m),
            },
        }
    }
}
