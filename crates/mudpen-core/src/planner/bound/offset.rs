//! The steers' offset from the axis path (step 1 of the proofs in [`super`]), from the
//! capacity table of the dynamics.

use std::f64::consts::PI;

use crate::planner::WreckSpec;

/// One row of the capacity of the dynamics.
#[derive(Debug, Clone, PartialEq)]
pub struct CapacityRow {
    /// Depth of the steer's start, m.
    pub depth_m: f64,
    /// Largest deflection of a steer down (toolface 180°) over the propulsion limits, rad.
    pub max_deflection_down_rad: f64,
    /// Largest deflection of a steer up (toolface 0°), rad.
    pub max_deflection_up_rad: f64,
    /// The larger of the two per metre of the stage's translation, rad/m.
    pub max_deflection_per_m: f64,
    /// Largest translation of G along the plate of one steer (either toolface), m.
    pub max_translation_m: f64,
    /// (deflection rad, translation m) of a steer down at each tabulated propulsion level,
    /// from the lowest propulsion to the highest.
    pub down: Vec<(f64, f64)>,
    /// The same for a steer up.
    pub up: Vec<(f64, f64)>,
}

impl CapacityRow {
    /// Whether both toolfaces' deflection and translation do not fall as the propulsion
    /// grows (assumption A1 of the module doc of [`super`], checked on the tabulated levels).
    fn monotone(&self) -> bool {
        [&self.down, &self.up].iter().all(|levels| {
            levels
                .windows(2)
                .all(|p| p[1].0 >= p[0].0 && p[1].1 >= p[0].1)
        })
    }
}

/// The largest translation of G along the plate of a steer whose deflection is at most
/// `theta` rad, m (module doc of [`super`], step 1 and assumptions A1-A3).
///
/// Between two tabulated depths a steer's deflection at each propulsion level is at least the
/// smallest of the two rows' (both toolfaces) and its translation at most the largest (A2).
/// A steer that deflects at most θ therefore pushes with less than the first level at which
/// that smallest deflection exceeds θ (A1), and translates at most the largest translation at
/// that level. Below the deepest row the row's largest translation holds (A3). A table that
/// is not monotone in the propulsion (A1 fails on it), or has rows of different lengths, gets
/// the largest translation of the whole table.
pub fn translation_for(capacity: &[CapacityRow], theta: f64) -> f64 {
    let t_max = capacity
        .iter()
        .map(|r| r.max_translation_m)
        .fold(0.0, f64::max);
    let Some(deepest) = capacity.last() else {
        return 0.0;
    };
    let levels = deepest.down.len();
    let regular = capacity
        .iter()
        .all(|r| r.monotone() && r.down.len() == levels && r.up.len() == levels);
    if !regular || levels == 0 {
        return t_max;
    }
    let mut t = deepest.max_translation_m;
    let last = capacity.len() - 1;
    for i in 0..=last.saturating_sub(1) {
        let (a, b) = (&capacity[i], &capacity[(i + 1).min(last)]);
        let rows = [&a.down, &a.up, &b.down, &b.up];
        let least = |j: usize| rows.iter().map(|r| r[j].0).fold(f64::INFINITY, f64::min);
        let most = |j: usize| rows.iter().map(|r| r[j].1).fold(0.0, f64::max);
        let s = match (0..levels).find(|&j| least(j) > theta) {
            Some(j) => most(j),
            None => (0..levels).map(most).fold(0.0, f64::max),
        };
        t = t.max(s);
    }
    t
}

/// The steers' translation as the bounds use it (module doc of [`super`], step 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteerOffset {
    /// Largest translation of G along the plate of a steer deflecting at most
    /// `deflection_rad`, T(θ₁) ([`translation_for`]), m.
    pub translation_m: f64,
    /// Largest deflection of one steer, θ₁, rad: the smaller of the table's and the judge's
    /// single-steer limit `bend_window_m / min_bend_radius_m`.
    pub deflection_rad: f64,
    /// How far one steer can move G off the axis path, e = 2 T(θ₁) sin((α + θ₁)/2), m.
    pub offset_m: f64,
    /// Most steers of a schedule: the stage budget.
    pub steers: usize,
}

impl SteerOffset {
    /// The offset of `w`'s steers from its capacity table.
    pub fn of(w: &WreckSpec, capacity: &[CapacityRow]) -> Self {
        // an empty table bounds nothing: only the judge's limit
        let table = if capacity.is_empty() {
            f64::INFINITY
        } else {
            capacity
                .iter()
                .map(|r| r.max_deflection_down_rad.max(r.max_deflection_up_rad))
                .fold(0.0, f64::max)
        };
        let deflection_rad = table.min(w.bend_window_m / w.min_bend_radius_m);
        let translation_m = translation_for(capacity, deflection_rad);
        let beta = (w.bore.plate.guiding_angle_rad.abs() + deflection_rad).min(PI);
        Self {
            translation_m,
            deflection_rad,
            offset_m: 2.0 * translation_m * (0.5 * beta).sin(),
            steers: w.max_stages,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(depth_m: f64, down: Vec<(f64, f64)>, up: Vec<(f64, f64)>) -> CapacityRow {
        let all = down.iter().chain(&up);
        CapacityRow {
            depth_m,
            max_deflection_down_rad: down.iter().map(|x| x.0).fold(0.0, f64::max),
            max_deflection_up_rad: up.iter().map(|x| x.0).fold(0.0, f64::max),
            max_deflection_per_m: 0.0,
            max_translation_m: all.map(|x| x.1).fold(0.0, f64::max),
            down,
            up,
        }
    }

    /// Hand calc: two rows, three levels. A steer deflecting at most 0.1 rad pushes below the
    /// level at which the smallest deflection of the bracket passes 0.1 (level 1: 0.12), so it
    /// translates at most that level's largest translation (0.2 m); the deepest row alone
    /// allows 0.25 m below it. Above every level's smallest deflection, the whole table's.
    #[test]
    fn translation_envelope_hand_calc() {
        let cap = vec![
            row(
                0.0,
                vec![(0.05, 0.1), (0.15, 0.2), (0.3, 0.3)],
                vec![(0.06, 0.1), (0.14, 0.2), (0.28, 0.3)],
            ),
            row(
                0.5,
                vec![(0.04, 0.08), (0.12, 0.15), (0.2, 0.25)],
                vec![(0.04, 0.08), (0.13, 0.15), (0.22, 0.25)],
            ),
        ];
        assert_eq!(translation_for(&cap, 0.1), 0.25);
        assert_eq!(translation_for(&cap, 0.03), 0.25);
        assert_eq!(translation_for(&cap, 0.25), 0.3);
        // the deepest row's own translation is the floor: drop it and the bracket decides
        let shallow = vec![cap[0].clone(), {
            let mut r = cap[1].clone();
            r.max_translation_m = 0.0;
            r
        }];
        assert_eq!(translation_for(&shallow, 0.1), 0.2);
        assert_eq!(translation_for(&shallow, 0.03), 0.1);
        // not monotone in the propulsion: the whole table's largest translation
        let mut bent = cap.clone();
        bent[0].down[1].0 = 0.01;
        assert_eq!(translation_for(&bent, 0.03), 0.3);
        assert_eq!(translation_for(&[], 0.1), 0.0);
    }

    /// The envelope never falls as the allowed deflection grows, and never passes the
    /// table's largest translation, on a seeded family of monotone tables.
    #[test]
    fn translation_envelope_is_monotone_and_capped() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        for _ in 0..200 {
            let rows: Vec<CapacityRow> = (0..rng.random_range(1..5))
                .map(|i| {
                    let level = |rng: &mut rand_xoshiro::Xoshiro256PlusPlus| {
                        let (mut d, mut s) = (0.0, 0.0);
                        (0..4)
                            .map(|_| {
                                d += rng.random_range(0.0..0.1);
                                s += rng.random_range(0.0..0.1);
                                (d, s)
                            })
                            .collect::<Vec<_>>()
                    };
                    let (d, u) = (level(&mut rng), level(&mut rng));
                    row(0.5 * i as f64, d, u)
                })
                .collect();
            let t_max = rows.iter().map(|r| r.max_translation_m).fold(0.0, f64::max);
            let mut last = 0.0;
            for k in 0..50 {
                let t = translation_for(&rows, 0.01 * k as f64);
                assert!(t >= last && t <= t_max, "{t} {last} {t_max}");
                last = t;
            }
        }
    }
}
