//! Layer horizons: the tops of a layered seabed's layers given as surfaces (depths below the
//! datum at every (north, east)) instead of as depths below the mudline.
//!
//! A layered seabed ([`Layer`]s, top first) has each layer's top at `top_depth_m` below the
//! mudline, so every layer follows the mudline. [`LayerHorizons`] lets a layer's top be a
//! surface of its own, a horizon h(north, east) below the datum (a [`ValidMudline`], which is
//! defined at every point: a grid is extended beyond its edges). At (north, east) under the
//! mudline m there, the layers are ([`LayerHorizons::layers_at`]):
//! 1. each layer's top below the mudline: h − m for a layer given a horizon, its own
//!    `top_depth_m` otherwise (the first layer's top is the mudline, 0);
//! 2. a top above the mudline is at it (the horizon has cropped out: the layers above it are
//!    absent there), and a top above the top of the layer before it is at that top (the two
//!    horizons cross there; a site's reader refuses crossing horizons where the bore can go,
//!    [`LayerHorizons::crossing_at`]);
//! 3. a layer whose top is at the next layer's top has pinched out and is left out, so the
//!    layers' tops increase strictly from 0.
//!
//! A bore's steer stage takes the layers at its start point ([`crate::bore`]): over one stage,
//! whose G moves by a few metres, each horizon is taken parallel to the mudline, as the stage
//! model takes the mudline itself as a plane over the stage.

use crate::site::grid::ValidMudline;
use crate::soil::Layer;

/// One surface or none per layer of a seabed (see the module doc).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LayerHorizons {
    tops: Vec<Option<ValidMudline>>,
}

/// Two layers whose tops cross at a point ([`LayerHorizons::crossing_at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// The upper layer's index.
    pub upper: usize,
    /// Its top below the mudline there, m.
    pub upper_top_m: f64,
    /// The lower layer's index (> `upper`).
    pub lower: usize,
    /// Its top below the mudline there, m (< `upper_top_m`).
    pub lower_top_m: f64,
}

impl LayerHorizons {
    /// The horizons of a seabed's layers, one entry per layer, top first: `Some` a surface of
    /// the layer's top (depths below the datum), `None` its own `top_depth_m` below the
    /// mudline. The first layer's top is the mudline: an entry for it is ignored.
    pub fn new(tops: Vec<Option<ValidMudline>>) -> Self {
        Self { tops }
    }

    /// The number of layers the horizons are for.
    pub fn len(&self) -> usize {
        self.tops.len()
    }

    /// Whether there are no entries.
    pub fn is_empty(&self) -> bool {
        self.tops.is_empty()
    }

    /// Whether any layer's top is a surface of its own.
    pub fn any(&self) -> bool {
        self.tops.iter().skip(1).any(Option::is_some)
    }

    /// The entries.
    pub fn tops(&self) -> &[Option<ValidMudline>] {
        &self.tops
    }

    /// Each layer's top below `mudline` at (north, east), m, as given (step 1 of the module
    /// doc): the first is 0, a horizon's may be negative (above the mudline). `layers` are
    /// the seabed's, as many as the entries.
    pub fn raw_tops_at(
        &self,
        layers: &[Layer],
        mudline: &ValidMudline,
        north_m: f64,
        east_m: f64,
    ) -> Vec<f64> {
        let m = mudline.depth_at(north_m, east_m);
        layers
            .iter()
            .enumerate()
            .map(|(i, l)| match self.tops.get(i) {
                _ if i == 0 => 0.0,
                Some(Some(h)) => h.depth_at(north_m, east_m) - m,
                _ => l.top_depth_m,
            })
            .collect()
    }

    /// The first two layers whose tops cross at (north, east): a lower layer's top (at or
    /// below the mudline) above an upper one's. Tops above the mudline count as at it.
    pub fn crossing_at(
        &self,
        layers: &[Layer],
        mudline: &ValidMudline,
        north_m: f64,
        east_m: f64,
    ) -> Option<Crossing> {
        let tops: Vec<f64> = self
            .raw_tops_at(layers, mudline, north_m, east_m)
            .into_iter()
            .map(|t| t.max(0.0))
            .collect();
        for lower in 1..tops.len() {
            for upper in 0..lower {
                if tops[lower] < tops[upper] {
                    return Some(Crossing {
                        upper,
                        upper_top_m: tops[upper],
                        lower,
                        lower_top_m: tops[lower],
                    });
                }
            }
        }
        None
    }

    /// The layers at (north, east) under `mudline` (see the module doc): `layers` with their
    /// tops taken from the horizons, pinched-out layers left out; their tops increase strictly
    /// from 0. A non-finite top (a horizon's NaN) is taken as the top of the layer before.
    pub fn layers_at(
        &self,
        layers: &[Layer],
        mudline: &ValidMudline,
        north_m: f64,
        east_m: f64,
    ) -> Vec<Layer> {
        let mut tops = self.raw_tops_at(layers, mudline, north_m, east_m);
        let mut above = 0.0f64;
        for t in tops.iter_mut() {
            *t = if t.is_finite() { t.max(above) } else { above };
            above = *t;
        }
        let mut out = Vec::with_capacity(layers.len());
        for (i, l) in layers.iter().enumerate() {
            if tops.get(i + 1).is_some_and(|&next| next <= tops[i]) {
                continue;
            }
            out.push(Layer {
                top_depth_m: tops[i],
                soil: l.soil,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::site::grid::{Grid, GridSpec, Mudline};
    use crate::soil::Soil;
    use std::sync::Arc;

    /// The plane z = a + b · north over north, east in [−50, 50].
    fn plane(a: f64, b: f64) -> ValidMudline {
        let values = (0..3)
            .flat_map(|r| (0..3).map(move |_| a + b * (-50.0 + 50.0 * r as f64)))
            .collect();
        let g = Grid::new(GridSpec {
            origin_east_m: -50.0,
            origin_north_m: -50.0,
            cell_east_m: 50.0,
            cell_north_m: 50.0,
            rows: 3,
            cols: 3,
            values,
        })
        .unwrap();
        ValidMudline::new(Mudline::Grid(Arc::new(g))).unwrap()
    }

    fn layers(tops: &[f64]) -> Vec<Layer> {
        let soils = ["paper-a", "middle", "hard"];
        tops.iter()
            .zip(soils)
            .map(|(&t, s)| Layer {
                top_depth_m: t,
                soil: Soil::preset(s).unwrap(),
            })
            .collect()
    }

    /// A horizon rising northward through a mudline 10 m deep: below it, at it and above it
    /// (cropped out: the top layer pinches out), with a fixed third layer 6 m down.
    #[test]
    fn a_rising_horizon_thins_then_crops_out_its_upper_layer() {
        let seabed = layers(&[0.0, 1.0, 6.0]);
        let mud = ValidMudline::new(Mudline::Flat { depth_m: 10.0 }).unwrap();
        // the horizon 13 m deep at north 0, rising 0.1 m per m northward
        let h = LayerHorizons::new(vec![None, Some(plane(13.0, -0.1)), None]);
        let at = |n: f64| h.layers_at(&seabed, &mud, n, 0.0);
        let l = at(0.0);
        assert_eq!(l.len(), 3);
        assert!((l[1].top_depth_m - 3.0).abs() < 1e-12);
        assert_eq!(l[2].top_depth_m, 6.0);
        // at north 30 the horizon is at the mudline: layer 0 is gone
        let l = at(30.0);
        assert_eq!(l.len(), 2);
        assert_eq!(l[0].top_depth_m, 0.0);
        assert_eq!(l[0].soil, seabed[1].soil);
        assert_eq!(at(45.0), l, "above the mudline: the same");
        assert_eq!(h.crossing_at(&seabed, &mud, 45.0, 0.0), None);
        // at north −40 the horizon is 17 m deep, 7 m below the mudline: below layer 2's top
        let c = h.crossing_at(&seabed, &mud, -40.0, 0.0).unwrap();
        assert_eq!((c.upper, c.lower), (1, 2));
        assert!((c.upper_top_m - 7.0).abs() < 1e-12 && c.lower_top_m == 6.0);
        // there layer 2's top is taken at layer 1's, 7 m down, and layer 1 pinches out
        let l = at(-40.0);
        assert_eq!(l.len(), 2);
        assert!((l[1].top_depth_m - 7.0).abs() < 1e-12);
        assert_eq!(l[1].soil, seabed[2].soil);
        for n in [-45.0, -40.0, 0.0, 20.0, 30.0, 45.0] {
            let l = at(n);
            assert_eq!(l[0].top_depth_m, 0.0);
            assert!(l.windows(2).all(|w| w[0].top_depth_m < w[1].top_depth_m));
        }
    }

    /// Without horizons, and with a horizon parallel to the mudline, the layers are the
    /// seabed's own.
    #[test]
    fn no_horizon_or_a_parallel_one_keeps_the_layers() {
        let seabed = layers(&[0.0, 2.5]);
        let mud = plane(20.0, 0.05);
        let none = LayerHorizons::new(vec![None, None]);
        assert!(!none.any());
        assert_eq!(none.layers_at(&seabed, &mud, 12.0, 3.0), seabed);
        let parallel = LayerHorizons::new(vec![None, Some(plane(22.5, 0.05))]);
        let l = parallel.layers_at(&seabed, &mud, 12.0, 3.0);
        assert_eq!(l.len(), 2);
        assert!((l[1].top_depth_m - 2.5).abs() < 1e-12);
    }
}
