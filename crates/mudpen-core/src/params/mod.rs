//! Model constants, the guiding plate, and closure options (docs/model.md §3-§5, §8, §13).
//!
//! The paper gives none of these constants; the defaults are the reference set V1 of
//! docs/model.md §8, which the verification cases of §11 use. Every field carries its unit in
//! its name.
//!
//! # One declaration per constant
//!
//! Each constant of [`BitConstants`] is declared exactly once, in the `bit_constants!` table
//! at the bottom of this file: its `[bit]` key, unit, physically meaningful valid range, V1
//! default, a one-line reason for the range, and its doc. The table generates the struct and
//! its serde form (behind the `serde` feature, with the TOML spellings), [`BitConstants::V1`],
//! the range checks of [`BitConstants::validate`], get/set by key ([`BitKey`],
//! [`BitConstants::value`], [`BitConstants::set_value`]), the key list [`NUMERIC_KEYS`], the
//! key/value listing [`BitConstants::entries`], and the Markdown reference table of
//! `docs/scenario.md` ([`bit_constants_markdown`]). Adding a constant means adding one row.
//!
//! The macro is hand-written because no crate declares a physical-parameter table with units
//! and ranges; `macro_rules!` keeps it dependency-free.
//!
//! ```
//! use mudpen_core::params::{BitConstants, BitKey};
//! let key: BitKey = "k3_n_m".parse().unwrap();
//! assert_eq!(key.name(), "k3_n_m");
//! assert_eq!(BitConstants::V1.value(key), 27_700.0);
//! let mut c = BitConstants::V1;
//! let err = c.set_value(key, 2e8).unwrap_err();
//! assert_eq!(err.name, "bit.k3_n_m");
//! assert_eq!(err.to_string(), "bit.k3_n_m = 200000000 is not allowed: expected a value in [0, 1e8] N/m");
//! ```

use std::fmt;
use std::str::FromStr;

pub mod key;

use key::{ParamError, ParamKey};

/// A closed or open interval of valid values, in the key's unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
    /// Whether the lower end itself is excluded.
    pub min_open: bool,
    /// Whether the upper end itself is excluded.
    pub max_open: bool,
}

impl Interval {
    /// The closed interval [min, max].
    pub const fn closed(min: f64, max: f64) -> Self {
        Self {
            min,
            max,
            min_open: false,
            max_open: false,
        }
    }

    /// The open interval (min, max).
    pub const fn open(min: f64, max: f64) -> Self {
        Self {
            min,
            max,
            min_open: true,
            max_open: true,
        }
    }

    /// [min, max).
    pub const fn closed_open(min: f64, max: f64) -> Self {
        Self {
            min,
            max,
            min_open: false,
            max_open: true,
        }
    }

    /// (min, max].
    pub const fn open_closed(min: f64, max: f64) -> Self {
        Self {
            min,
            max,
            min_open: true,
            max_open: false,
        }
    }

    /// Whether `v` lies in the interval (NaN never does).
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.min_open {
            v > self.min
        } else {
            v >= self.min
        };
        let below = if self.max_open {
            v < self.max
        } else {
            v <= self.max
        };
        above && below
    }

    /// Checks `v`, naming `key` and the interval (with `unit`) in the error.
    pub fn check(&self, key: impl Into<ParamKey>, v: f64, unit: &str) -> Result<(), ParamError> {
        if self.contains(v) {
            Ok(())
        } else {
            Err(ParamError::new(key, v, self.describe(unit)))
        }
    }

    /// [`Self::check`] with the key built only for the error: a key path formatted from a
    /// prefix costs an allocation, which a valid value (the usual case, once per stage) spares.
    pub fn check_with<K: Into<ParamKey>>(
        &self,
        key: impl FnOnce() -> K,
        v: f64,
        unit: &str,
    ) -> Result<(), ParamError> {
        if self.contains(v) {
            Ok(())
        } else {
            Err(ParamError::new(key(), v, self.describe(unit)))
        }
    }

    /// "a value in [0, 1e8] N/m": the interval in words, for errors.
    pub fn describe(&self, unit: &str) -> String {
        if unit.is_empty() || unit == "–" {
            format!("a value in {self}")
        } else {
            format!("a value in {self} {unit}")
        }
    }
}

impl fmt::Display for Interval {
    /// `[0.1, 1e4]`, `(0, 90)`: numbers as a user would write them.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}{}, {}{}",
            if self.min_open { '(' } else { '[' },
            short_number(self.min),
            short_number(self.max),
            if self.max_open { ')' } else { ']' }
        )
    }
}

/// A number as a user writes it: `0`, `0.4`, `27700`, `2e-5`, `1e8`.
pub fn short_number(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-3..1e5).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Declares a closure-option enum once: variants, their TOML spelling and docs. Generates the
/// serde form (behind the `serde` feature), [`FromStr`], [`fmt::Display`] and `ALL`.
macro_rules! option_enum {
    (
        $(#[doc = $doc:literal])*
        $name:ident {
            $( $(#[doc = $vdoc:literal])* $variant:ident = $spelling:literal, )+
        }
    ) => {
        $(#[doc = $doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        pub enum $name {
            $(
                $(#[doc = $vdoc])*
                #[cfg_attr(feature = "serde", serde(rename = $spelling))]
                $variant,
            )+
        }

        impl $name {
            /// Every variant, in declaration order.
            pub const ALL: &'static [Self] = &[$(Self::$variant),+];

            /// The TOML spelling.
            pub fn as_str(self) -> &'static str {
                match self {
                    $(Self::$variant => $spelling,)+
                }
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl FromStr for $name {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                Self::ALL
                    .iter()
                    .copied()
                    .find(|v| v.as_str() == s)
                    .ok_or_else(|| {
                        let all: Vec<String> =
                            Self::ALL.iter().map(|v| format!("\"{}\"", v.as_str())).collect();
                        format!("expected one of {}", all.join(", "))
                    })
            }
        }
    };
}

option_enum! {
    /// The drill-pipe bending law g(α) of the pipe torque M (docs/model.md §4).
    PipeLaw {
        /// g = 1: the bending follows the translation along the path.
        Path = "path",
        /// g = sin α / sin 30°: the bending is set by the lateral offset S sin α.
        Lateral = "lateral",
    }
}

option_enum! {
    /// How the P2-P4 terms enter the soil's resisting-torque capacity (docs/model.md §5).
    TorqueMode {
        /// The P2-P4 terms always use the formula values.
        Capacity = "capacity",
        /// While the translation is stuck the P2-P4 terms are scaled by
        /// clamp(F cos α, 0, R_cap) / R_cap: the soil only carries the reaction it is asked for.
        Reaction = "reaction",
    }
}

option_enum! {
    /// How the plate-normal load enters the soil's resisting-torque capacity
    /// (docs/model.md §13).
    PlateReaction {
        /// The reference closure: the Rankine P1 always acts in full, P1·L/2.
        Rankine = "rankine",
        /// The mobilised reaction N = min(λ + k_s r^nks A |θ| L/2, P1) replaces P1: the plate
        /// slides along itself, so it carries only the normal load equilibrium needs (λ, the
        /// channel constraint force), plus the Winkler reaction that a rotation θ about G
        /// mobilises by pushing the plate centroid θ·L/2 into the soil. The Rankine P1 is its
        /// limit.
        Mobilised = "mobilised",
    }
}

option_enum! {
    /// How the deflection rate follows from the moment balance (docs/model.md §13).
    RotationModel {
        /// The reference: I_y q̇ = T_d − T_r, q integrated.
        Inertial = "inertial",
        /// The inertia-free limit of viscous rotation: while sliding, q is the rate at which
        /// c_q r^nq q balances T_d − sign(q)·T_cap. Not stiff, so it is the fast path with
        /// viscous rotation. Needs c_q > 0 and a CG at G (x_G = z_G = 0).
        QuasiStatic = "quasi-static",
    }
}

/// The guiding plate: its angle α and area A = L·B (docs/model.md §2, §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuidingPlate {
    /// Guiding angle α, rad, in (0, π/2): [`GuidingPlate::ANGLE_DEG`] in degrees.
    pub guiding_angle_rad: f64,
    /// Plate area A, m², in [`GuidingPlate::AREA_M2`]. A change of area keeps L and changes
    /// the width B.
    pub area_m2: f64,
}

impl GuidingPlate {
    /// Valid guiding angles, degrees: a plate at 0° does not steer and one at 90° blocks the
    /// bit.
    pub const ANGLE_DEG: Interval = Interval::open(0.0, 90.0);
    /// Valid plate areas, m²: 1 cm² to 10 m² (the paper's plates are 0.0125-0.0375 m²).
    pub const AREA_M2: Interval = Interval::closed(1e-4, 10.0);

    /// Checks the ranges; errors name `PREFIX.guiding_angle_deg` (in degrees) and
    /// `PREFIX.area_m2`.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        let a = self.guiding_angle_rad;
        if !(a.is_finite() && a > 0.0 && a < std::f64::consts::FRAC_PI_2) {
            return Err(ParamError::new(
                format!("{prefix}.guiding_angle_deg"),
                a.to_degrees(),
                "a guiding angle in (0, 90) degrees",
            ));
        }
        Self::AREA_M2.check_with(|| format!("{prefix}.area_m2"), self.area_m2, "m²")
    }
}

/// Valid propulsion F, N (`stage.propulsion_n`): 0 (the bit at rest) up to 1 MN, a hundred
/// times the paper's 2.5-3.5 kN and beyond any jacking rig.
pub const PROPULSION_N: Interval = Interval::closed(0.0, 1e6);

/// Valid initial depth H0 of G below the seabed, m (`stage.initial_depth_m`): at the seabed to
/// 1 km down, far below any threading job.
pub const INITIAL_DEPTH_M: Interval = Interval::closed(0.0, 1000.0);

/// Valid relative tolerance of the ODE solver (`solver.rtol`): below 1e-14 it is under f64
/// round-off, above 0.1 the solution has no significant digit.
pub const RTOL: Interval = Interval::closed(1e-14, 0.1);

/// Valid absolute tolerance of the ODE solver (`solver.atol`, in the state's m, rad, m/s and
/// rad/s): from 1e-16 to 1e-3 (a millimetre or a milliradian; coarser makes the deflection
/// meaningless).
pub const ATOL: Interval = Interval::closed(1e-16, 1e-3);

/// The value of one `[bit]` key: a number or a closure option.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BitValue {
    /// A numeric constant, in the key's unit.
    Number(f64),
    /// A closure option, by its TOML spelling.
    Option(&'static str),
}

/// The static description of one numeric constant: one row of the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BitKeyInfo {
    /// The `[bit]` key (TOML spelling).
    pub name: &'static str,
    /// Unit, as printed in docs (`–` for a pure number).
    pub unit: &'static str,
    /// The physically meaningful valid range.
    pub range: Interval,
    /// Why this range.
    pub range_reason: &'static str,
    /// The V1 default.
    pub default: f64,
    /// What the constant is: its doc comment, as written (lines joined with `\n`).
    pub doc: &'static str,
}

/// Declares every constant of [`BitConstants`] once; see the module doc.
macro_rules! bit_constants {
    (
        numeric {
            $(
                $(#[doc = $doc:literal])+
                $variant:ident $field:ident : $unit:literal in [$min:expr, $max:expr]
                    because $reason:literal, default $default:expr;
            )+
        }
        options {
            $(
                $(#[doc = $odoc:literal])+
                $ofield:ident : $oty:ident = $odefault:ident, after $oafter:ident;
            )+
        }
    ) => {
        /// Constants of the bit, the drill pipe and the compaction laws.
        ///
        /// Defaults are docs/model.md §8's reference set V1, chosen to reproduce the
        /// verification cases. Each field's doc gives its unit, valid range and V1 default;
        /// `docs/scenario.md` has the same as a table, with the reason of each range. With the
        /// `serde` feature the struct (de)serializes as the `[bit]` table: absent keys take V1,
        /// unknown keys are rejected. Deserializing does not check ranges: call
        /// [`BitConstants::validate`].
        #[derive(Clone, Copy, PartialEq)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        #[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
        pub struct BitConstants {
            $(
                $(#[doc = $doc])+
                #[doc = concat!("\n\nUnit ", $unit, "; valid range [", stringify!($min), ", ",
                    stringify!($max), "]; V1 default ", stringify!($default), ".")]
                pub $field: f64,
            )+
            $(
                $(#[doc = $odoc])+
                #[doc = concat!("\n\nV1 default [`", stringify!($oty), "::", stringify!($odefault), "`].")]
                pub $ofield: $oty,
            )+
        }

        impl Default for BitConstants {
            fn default() -> Self {
                Self::V1
            }
        }

        /// Each option prints after the numeric key of its row's `after`: the field order of
        /// the first release, which ensemble fingerprints hash.
        impl fmt::Debug for BitConstants {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                let options: &[(&str, &str, &dyn fmt::Debug)] =
                    &[$((stringify!($ofield), stringify!($oafter), &self.$ofield)),+];
                let mut d = f.debug_struct("BitConstants");
                $(
                    d.field(stringify!($field), &self.$field);
                    for (name, after, v) in options {
                        if *after == stringify!($field) {
                            d.field(name, v);
                        }
                    }
                )+
                d.finish()
            }
        }

        impl BitConstants {
            /// docs/model.md §8's reference constants V1.
            pub const V1: Self = Self {
                $($field: $default,)+
                $($ofield: $oty::$odefault,)+
            };

            /// The numeric constant `key`, in its unit.
            pub fn value(&self, key: BitKey) -> f64 {
                match key {
                    $(BitKey::$variant => self.$field,)+
                }
            }

            fn slot(&mut self, key: BitKey) -> &mut f64 {
                match key {
                    $(BitKey::$variant => &mut self.$field,)+
                }
            }

            /// Every `[bit]` key with its value: the numeric constants in [`NUMERIC_KEYS`]
            /// order, then the closure options.
            pub fn entries(&self) -> Vec<(&'static str, BitValue)> {
                vec![
                    $((stringify!($field), BitValue::Number(self.$field)),)+
                    $((stringify!($ofield), BitValue::Option(self.$ofield.as_str())),)+
                ]
            }
        }

        /// A numeric constant of [`BitConstants`], by its `[bit]` key.
        ///
        /// [`FromStr`] and [`fmt::Display`] use the TOML spelling (`k3_n_m`).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum BitKey {
            $(
                #[doc = concat!("`", stringify!($field), "`, ", $unit, ".")]
                $variant,
            )+
        }

        impl BitKey {
            /// Every numeric key, in table order.
            pub const ALL: &'static [BitKey] = &[$(BitKey::$variant),+];

            /// The row of the table: key, unit, range, reason, default and meaning.
            pub fn info(self) -> BitKeyInfo {
                match self {
                    $(BitKey::$variant => BitKeyInfo {
                        name: stringify!($field),
                        unit: $unit,
                        range: Interval::closed($min, $max),
                        range_reason: $reason,
                        default: $default,
                        doc: concat!($($doc, "\n"),+),
                    },)+
                }
            }
        }

        /// The numeric constants of [`BitConstants`] by scenario key (the `[bit]` table), for
        /// calibration, sensitivities and ensembles that address constants by name.
        pub const NUMERIC_KEYS: [&str; [$(stringify!($field)),+].len()] = [$(stringify!($field)),+];

        /// The closure options of [`BitConstants`]: key, the TOML spellings, V1's spelling and
        /// the first line of the doc.
        fn option_rows() -> Vec<(&'static str, Vec<&'static str>, &'static str, &'static str)> {
            vec![
                $((
                    stringify!($ofield),
                    $oty::ALL.iter().map(|v| v.as_str()).collect(),
                    $oty::$odefault.as_str(),
                    concat!($($odoc, "\n"),+),
                ),)+
            ]
        }
    };
}

bit_constants! {
    numeric {
        /// Bit mass m. V1's 36 kg gives IV.D's peak speed over travel (13.9 s⁻¹) with the
        /// 2.8·10⁴ N/m P4 spring.
        Mass mass_kg: "kg" in [0.1, 1e4]
            because "from a hand-held 0.1 kg probe to a 10 t penetrator", default 36.0;
        /// Pitch moment of inertia I_y about G. V1's 900 kg·m² is not physical for a 36 kg
        /// bit: it only reproduces the paper's slow rotation under the reference closure.
        PitchInertia pitch_inertia_kg_m2: "kg·m²" in [1e-3, 1e5]
            because "a 0.1 kg probe's 1e-3 kg·m² up to 100 times V1's already non-physical 900", default 900.0;
        /// Centre-of-gravity offset x_G along the bit axis (also within 10 plate lengths of G).
        CgX cg_x_m: "m" in [-10.0, 10.0]
            because "no penetrator is longer than 10 m", default 0.0;
        /// Centre-of-gravity offset z_G across the bit axis (also within 10 plate lengths of G).
        CgZ cg_z_m: "m" in [-10.0, 10.0]
            because "no penetrator is wider than 10 m", default 0.0;
        /// Guiding-plate length L.
        PlateLength plate_length_m: "m" in [0.01, 10.0]
            because "a 1 cm to 10 m guiding plate", default 0.4;
        /// Blade thickness h (P3 acts on B·h, Eq. 13).
        BladeThickness blade_thickness_m: "m" in [1e-4, 0.5]
            because "a 0.1 mm foil to a 0.5 m slab", default 0.01;
        /// Steel-soil friction coefficient μ (P2, Eq. 12), pinned by IV.A's 1412 N and 387 N.
        FrictionCoefficient friction_coefficient: "–" in [0.0, 2.0]
            because "steel-soil friction is below tan φ < 1; 2 leaves room for calibration", default 0.1387;
        /// k1 of P4 = r^n4 (k1 S³ + k2 S² + k3 S) (Eq. 14).
        K1 k1_n_m3: "N/m³" in [0.0, 1e8]
            because "its P4 term at S = 1 m stays below 100 times the largest propulsion", default 0.0;
        /// k2 of P4.
        K2 k2_n_m2: "N/m²" in [0.0, 1e8]
            because "its P4 term at S = 1 m stays below 100 times the largest propulsion", default 0.0;
        /// k3 of P4: IV.D's linear compaction spring.
        K3 k3_n_m: "N/m" in [0.0, 1e8]
            because "its P4 term at S = 1 m stays below 100 times the largest propulsion", default 27_700.0;
        /// Soil-scaling exponent n4 of P4; r = σ(H)/49 kPa.
        N4 n4: "–" in [0.0, 4.0]
            because "r⁴ already spans 8 decades over r in [0.01, 1]", default 0.0;
        /// c1 of P5 = r^n5 (c2 θ² + c1 |θ|) (Eq. 15).
        C1 c1_n_rad: "N/rad" in [0.0, 1e8]
            because "P5 at θ = 1 rad stays below 100 times the largest propulsion", default 0.0;
        /// c2 of P5.
        C2 c2_n_rad2: "N/rad²" in [0.0, 1e8]
            because "P5 at θ = 1 rad stays below 100 times the largest propulsion", default 50_000.0;
        /// Soil-scaling exponent n5 of P5.
        N5 n5: "–" in [0.0, 4.0]
            because "r⁴ already spans 8 decades over r in [0.01, 1]", default 0.5;
        /// Pipe bending stiffness k_MS of M = k_MS g(α) r^nM S − k_Mθ θ (docs/model.md §4).
        KMs k_ms_n: "N·m/m" in [0.0, 1e6]
            because "M at S = 1 m stays below the moment of the largest propulsion on a 1 m lever", default 600.0;
        /// Pipe relief stiffness k_Mθ.
        KMtheta k_mtheta_n_m_rad: "N·m/rad" in [0.0, 1e6]
            because "M at θ = 1 rad stays below the moment of the largest propulsion on a 1 m lever", default 3000.0;
        /// Soil-scaling exponent nM of the pipe torque.
        NM n_m: "–" in [0.0, 4.0]
            because "r⁴ already spans 8 decades over r in [0.01, 1]", default 0.5;
        /// Viscous rotational soil resistance c_q of T_r = T_cap·sign(q) + c_q r^nq q while the
        /// rotation slides. 0 is the rate-independent reference closure; underwater mud is
        /// rate-sensitive, close to a Bingham material (docs/model.md §13).
        RotationViscosity rotation_viscosity_n_m_s_rad: "N·m·s/rad" in [0.0, 1e7]
            because "1e7 N·m·s/rad makes a slow 0.1 rad/s rotation cost 1e6 N·m, beyond any drive torque", default 0.0;
        /// Soil-scaling exponent nq of the viscous term.
        NQ n_q: "–" in [0.0, 4.0]
            because "r⁴ already spans 8 decades over r in [0.01, 1]", default 0.0;
        /// Creep-stop rate q_ε: with c_q > 0 a sliding rotation ends when |q| falls below it
        /// after having exceeded it, and a stuck one restarts only if its quasi-static creep
        /// rate (|T_req| − T_cap)/c_q would exceed it. V1's 2·10⁻⁵ rad/s: dividing it by 10
        /// moves final angles by < 0.001° (docs/model.md §13). Unused when c_q = 0.
        CreepRate creep_rate_rad_s: "rad/s" in [1e-9, 0.1]
            because "> 0; above 0.1 rad/s (6°/s) a creep stop would cut real rotations short", default 2e-5;
        /// Winkler modulus k_s of the mobilised plate reaction.
        WinklerModulus winkler_modulus_pa_m: "Pa/m" in [0.0, 1e10]
            because "soil subgrade moduli are 1e5 to 1e8 Pa/m; 1e10 is rock", default 0.0;
        /// Soil-scaling exponent nks of the Winkler modulus.
        NKs n_ks: "–" in [0.0, 4.0]
            because "r⁴ already spans 8 decades over r in [0.01, 1]", default 0.0;
    }
    options {
        /// Pipe bending law g(α): `path` is g = 1 (bending follows the translation), `lateral`
        /// is g = sin α / sin 30° (bending set by the lateral offset S sin α).
        pipe_law: PipeLaw = Path, after n_m;
        /// How P2-P4 enter the soil's resisting-torque capacity: `capacity` always uses the
        /// formula values; `reaction` scales them by clamp(F cos α, 0, R_cap)/R_cap while the
        /// translation is stuck.
        torque_mode: TorqueMode = Capacity, after n_m;
        /// Plate-normal load in the moment: `rankine` is the full P1·L/2; `mobilised` is N·L/2
        /// with N = min(λ + k_s r^nks A |θ| L/2, P1).
        plate_reaction: PlateReaction = Rankine, after creep_rate_rad_s;
        /// Rotation model: `inertial` integrates I_y q̇ = T_d − T_r; `quasi-static` is its
        /// inertia-free limit with viscous rotation (needs c_q > 0 and the CG at G).
        rotation_model: RotationModel = Inertial, after n_ks;
    }
}

impl fmt::Display for BitKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for BitKey {
    type Err = ParamError;

    /// Parses a `[bit]` key; the error lists the keys.
    fn from_str(s: &str) -> Result<Self, ParamError> {
        BitKey::ALL
            .iter()
            .copied()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                ParamError::new(
                    ParamKey::Other(format!("bit.{s}")),
                    f64::NAN,
                    format!("a numeric [bit] key, one of {}", NUMERIC_KEYS.join(", ")),
                )
            })
    }
}

impl BitKey {
    /// The `[bit]` key (TOML spelling).
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The key's valid range.
    pub fn range(self) -> Interval {
        self.info().range
    }

    /// Checks `v` against the key's range alone; the error names `bit.KEY`.
    pub fn check(self, v: f64) -> Result<(), ParamError> {
        let info = self.info();
        info.range.check(ParamKey::Bit(self), v, info.unit)
    }
}

impl BitConstants {
    /// Checks every constant's range (the table's), then the rules between keys: the CG within
    /// 10 plate lengths of G, and the quasi-static rotation model's needs (c_q > 0, CG at G).
    ///
    /// Errors name `PREFIX.KEY`, the value and the range; `prefix` is the table's key path,
    /// `bit` in a scenario (then the error's key is a [`ParamKey::Bit`]).
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        self.check_ranges().map_err(|e| {
            if prefix == "bit" {
                e
            } else {
                let key = e.name.to_string();
                let key = key.strip_prefix("bit.").unwrap_or(&key);
                ParamError {
                    name: ParamKey::from_path(format!("{prefix}.{key}")),
                    ..e
                }
            }
        })
    }

    fn check_ranges(&self) -> Result<(), ParamError> {
        for &key in BitKey::ALL {
            key.check(self.value(key))?;
        }
        if self.rotation_model == RotationModel::QuasiStatic {
            if self.rotation_viscosity_n_m_s_rad <= 0.0 {
                return Err(ParamError::new(
                    BitKey::RotationViscosity,
                    self.rotation_viscosity_n_m_s_rad,
                    "a viscosity > 0 with rotation_model = \"quasi-static\"",
                ));
            }
            for (k, v) in [(BitKey::CgX, self.cg_x_m), (BitKey::CgZ, self.cg_z_m)] {
                if v != 0.0 {
                    return Err(ParamError::new(
                        k,
                        v,
                        "0 with rotation_model = \"quasi-static\" (the inertia-free limit needs the CG at G)",
                    ));
                }
            }
        }
        for (k, v) in [(BitKey::CgX, self.cg_x_m), (BitKey::CgZ, self.cg_z_m)] {
            if v.abs() > self.plate_length_m * 10.0 {
                return Err(ParamError::new(
                    k,
                    v,
                    "a finite offset within 10 plate lengths of G",
                ));
            }
        }
        Ok(())
    }

    /// Sets a numeric constant and re-validates the whole set; a rejected value leaves the
    /// constants unchanged.
    pub fn set_value(&mut self, key: BitKey, value: f64) -> Result<(), ParamError> {
        let mut next = *self;
        *next.slot(key) = value;
        next.check_ranges()?;
        *self = next;
        Ok(())
    }

    /// The value of a numeric constant by its `[bit]` key, or `None` for an unknown key.
    ///
    /// ```
    /// use mudpen_core::params::BitConstants;
    /// assert_eq!(BitConstants::V1.get("k3_n_m"), Some(27_700.0));
    /// ```
    pub fn get(&self, key: &str) -> Option<f64> {
        key.parse::<BitKey>().ok().map(|k| self.value(k))
    }

    /// Sets a numeric constant by its `[bit]` key and re-validates the set
    /// ([`Self::set_value`]).
    pub fn set(&mut self, key: &str, value: f64) -> Result<(), ParamError> {
        let key: BitKey = key
            .parse()
            .map_err(|e: ParamError| ParamError { value, ..e })?;
        self.set_value(key, value)
    }
}

/// The `[bit]` reference table of `docs/scenario.md`, generated from the one declaration of
/// the constants: key, unit, V1 default, valid range, meaning, and why that range.
pub fn bit_constants_markdown() -> String {
    let one_line = |doc: &str| doc.split_whitespace().collect::<Vec<_>>().join(" ");
    let cell = |s: &str| s.replace('|', "\\|");
    let mut out = String::from(
        "| key | unit | V1 default | valid range | meaning | why this range |\n\
         |---|---|---|---|---|---|\n",
    );
    for &key in BitKey::ALL {
        let i = key.info();
        out.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {} |\n",
            i.name,
            i.unit,
            short_number(i.default),
            i.range,
            cell(&one_line(i.doc)),
            cell(i.range_reason),
        ));
    }
    for (name, spellings, default, doc) in option_rows() {
        let all: Vec<String> = spellings.iter().map(|s| format!("`\"{s}\"`")).collect();
        out.push_str(&format!(
            "| `{name}` | string | `\"{default}\"` | {} | {} | the closures of docs/model.md §13 |\n",
            all.join(", "),
            cell(&one_line(doc)),
        ));
    }
    out
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_numeric_key_round_trips() {
        for &key in BitKey::ALL {
            let mut c = BitConstants::V1;
            let v = c.get(key.name()).unwrap_or_else(|| panic!("{key}"));
            assert_eq!(v, key.info().default, "{key}: V1 is the table's default");
            let next = v + (key.range().max - v) * 0.25;
            c.set(key.name(), next).unwrap();
            assert_eq!(c.get(key.name()), Some(next), "{key}");
            assert_eq!(key.name().parse::<BitKey>().unwrap(), key);
        }
        let mut c = BitConstants::V1;
        assert!(c.set("mass_kg", -1.0).is_err());
        assert_eq!(
            c,
            BitConstants::V1,
            "a rejected set leaves the constants unchanged"
        );
        assert!(c.set("nope", 1.0).is_err());
    }

    /// Every range is checked at both ends, NaN and the infinities are rejected, and the error
    /// names the key and the range.
    #[test]
    fn every_range_is_enforced_at_both_ends() {
        for &key in BitKey::ALL {
            let r = key.range();
            for ok in [r.min, r.max, 0.5 * (r.min + r.max)] {
                let mut c = BitConstants::V1;
                // the CG rule ties cg_* to 10 plate lengths: give the plate room
                c.plate_length_m = 10.0;
                assert!(c.set_value(key, ok).is_ok(), "{key} = {ok}");
            }
            let span = (r.max - r.min).max(1.0);
            for bad in [
                r.min - 1e-3 * span,
                r.max * (1.0 + 1e-9) + 1e-9,
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ] {
                let mut c = BitConstants::V1;
                c.plate_length_m = 10.0;
                let e = c.set_value(key, bad).unwrap_err();
                assert_eq!(e.name, ParamKey::Bit(key));
                assert!(e.expected.contains(&r.to_string()), "{key}: {}", e.expected);
            }
        }
    }

    #[test]
    fn cross_key_rules() {
        let mut c = BitConstants::V1;
        c.cg_x_m = 4.5; // > 10 L = 4 m
        assert_eq!(c.validate("bit").unwrap_err().name, "bit.cg_x_m");
        let mut q = BitConstants {
            rotation_model: RotationModel::QuasiStatic,
            ..BitConstants::V1
        };
        assert_eq!(
            q.validate("bit").unwrap_err().name,
            "bit.rotation_viscosity_n_m_s_rad"
        );
        q.rotation_viscosity_n_m_s_rad = 100.0;
        assert!(q.validate("bit").is_ok());
        assert_eq!(
            q.validate("constants.group")
                .map_err(|e| e.name.to_string()),
            Ok(())
        );
        q.cg_z_m = 0.1;
        assert_eq!(
            q.validate("start").unwrap_err().name.to_string(),
            "start.cg_z_m"
        );
    }

    #[test]
    fn table_lists_every_key_once() {
        let md = bit_constants_markdown();
        let rows: Vec<&str> = md.lines().skip(2).collect();
        assert_eq!(rows.len(), NUMERIC_KEYS.len() + 4);
        for key in NUMERIC_KEYS.iter().chain(&[
            "pipe_law",
            "torque_mode",
            "plate_reaction",
            "rotation_model",
        ]) {
            assert_eq!(
                rows.iter()
                    .filter(|r| r.starts_with(&format!("| `{key}` |")))
                    .count(),
                1,
                "{key}"
            );
        }
        let e = BitConstants::V1.entries();
        assert_eq!(e.len(), NUMERIC_KEYS.len() + 4);
        assert_eq!(e[9], ("k3_n_m", BitValue::Number(27_700.0)));
        assert_eq!(
            e[NUMERIC_KEYS.len() + 3],
            ("rotation_model", BitValue::Option("inertial"))
        );
    }

    #[test]
    fn option_enums_parse_their_spelling() {
        for &v in RotationModel::ALL {
            assert_eq!(v.as_str().parse::<RotationModel>(), Ok(v));
        }
        assert_eq!("quasi-static".parse(), Ok(RotationModel::QuasiStatic));
        assert!("quasi_static".parse::<RotationModel>().is_err());
        assert_eq!(PipeLaw::Lateral.to_string(), "lateral");
    }
}

/// Adding a bit constant means adding one row to the table: this test-only copy of the table
/// has one row more than mass, and the struct field, V1 default, key, range, key list, entries
/// and docs row all follow from that row alone.
#[cfg(test)]
#[allow(dead_code)]
mod one_row_more {
    use super::{BitKeyInfo, BitValue, Interval, PipeLaw};
    use std::fmt;

    bit_constants! {
        numeric {
            /// Bit mass m.
            Mass mass_kg: "kg" in [0.1, 1e4]
                because "from a hand-held probe to a 10 t penetrator", default 36.0;
            /// A new constant: viscous drag on the pipe.
            PipeDrag pipe_drag_n_s_m: "N·s/m" in [0.0, 1e5]
                because "a test range", default 12.5;
        }
        options {
            /// Pipe bending law.
            pipe_law: PipeLaw = Path, after n_m;
        }
    }

    #[test]
    fn one_row_declares_everything() {
        let _ = fmt::Error;
        let v1 = BitConstants::V1;
        assert_eq!(v1.pipe_drag_n_s_m, 12.5);
        assert_eq!(NUMERIC_KEYS, ["mass_kg", "pipe_drag_n_s_m"]);
        assert_eq!(v1.value(BitKey::PipeDrag), 12.5);
        assert_eq!(BitKey::PipeDrag.info().range, Interval::closed(0.0, 1e5));
        assert_eq!(BitKey::PipeDrag.info().unit, "N·s/m");
        assert_eq!(v1.entries()[1], ("pipe_drag_n_s_m", BitValue::Number(12.5)));
        let mut c = v1;
        *c.slot(BitKey::PipeDrag) = 3.0;
        assert_eq!(c.pipe_drag_n_s_m, 3.0);
        assert_eq!(option_rows()[0].0, "pipe_law");
        let info: BitKeyInfo = BitKey::PipeDrag.info();
        assert!(info.doc.contains("viscous drag"));
    }
}
