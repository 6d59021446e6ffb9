//! The scene as plain, validated data: named meshes, coloured lines and labelled markers in
//! the site frame (north, east, depth below datum positive down), in metres.

use std::fmt;

use serde::Serialize;

/// A point of the site frame: `[north_m, east_m, down_m]`, depth below datum positive down.
pub type SitePoint = [f64; 3];

/// An sRGB colour with its opacity: `a` = 255 is opaque, 0 invisible.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Rgba {
    /// Red, sRGB 0–255.
    pub r: u8,
    /// Green, sRGB 0–255.
    pub g: u8,
    /// Blue, sRGB 0–255.
    pub b: u8,
    /// Opacity, 0 (invisible) to 255 (opaque).
    pub a: u8,
}

impl Rgba {
    /// An opaque colour.
    pub const fn rgb(r: u8, g: u8, b: u8) -> Self {
        Self { r, g, b, a: 255 }
    }

    /// The same colour with opacity `opacity` (0 to 1, clamped).
    pub fn with_opacity(self, opacity: f64) -> Self {
        Self {
            a: (opacity.clamp(0.0, 1.0) * 255.0).round() as u8,
            ..self
        }
    }

    /// Whether the colour is see-through (drawn after the opaque ones, blended).
    pub fn is_translucent(self) -> bool {
        self.a < 255
    }

    /// Red, green, blue and opacity in linear light, 0 to 1: what glTF's `baseColorFactor`
    /// and `COLOR_0` hold (the sRGB transfer function, IEC 61966-2-1, undone).
    pub fn linear(self) -> [f32; 4] {
        let lin = |c: u8| {
            let c = f64::from(c) / 255.0;
            let l = if c <= 0.04045 {
                c / 12.92
            } else {
                ((c + 0.055) / 1.055).powf(2.4)
            };
            l as f32
        };
        [
            lin(self.r),
            lin(self.g),
            lin(self.b),
            f32::from(self.a) / 255.0,
        ]
    }
}

/// Why a scene part was refused. Each variant names the part and what is wrong with it.
#[derive(Debug, Clone, PartialEq)]
pub enum SceneError {
    /// A coordinate or value is NaN or infinite.
    NonFinite {
        /// The mesh, line or marker.
        part: String,
        /// Which list: `vertices`, `points`, `values`, `position` or `stops`.
        list: &'static str,
        /// Its index in that list.
        index: usize,
    },
    /// A triangle names a vertex the mesh does not have.
    VertexOutOfRange {
        /// The mesh.
        part: String,
        /// The triangle's index.
        triangle: usize,
        /// The vertex index it names.
        vertex: u32,
        /// How many vertices the mesh has.
        vertices: usize,
    },
    /// A line has not one value per point.
    ValueCount {
        /// The line.
        part: String,
        /// Its number of points.
        points: usize,
        /// Its number of values.
        values: usize,
    },
    /// A line has fewer than two points.
    TooFewPoints {
        /// The line.
        part: String,
        /// Its number of points.
        points: usize,
    },
    /// A required clearance that is not a positive finite length.
    RequiredClearance {
        /// The value given (m).
        required_m: f64,
    },
    /// A colour map has no stop, or its stop values decrease.
    ColourStops {
        /// The colour map's label.
        part: String,
    },
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite { part, list, index } => {
                write!(f, "{part}: {list}[{index}] is not finite")
            }
            Self::VertexOutOfRange {
                part,
                triangle,
                vertex,
                vertices,
            } => write!(
                f,
                "{part}: triangle {triangle} names vertex {vertex}, but the mesh has {vertices}"
            ),
            Self::ValueCount {
                part,
                points,
                values,
            } => write!(f, "{part}: {values} values for {points} points"),
            Self::TooFewPoints { part, points } => {
                write!(f, "{part}: {points} point(s), a line needs at least 2")
            }
            Self::RequiredClearance { required_m } => write!(
                f,
                "required clearance {required_m} m: it must be a positive finite length"
            ),
            Self::ColourStops { part } => write!(
                f,
                "{part}: a colour map needs at least one stop, in increasing order of value"
            ),
        }
    }
}

impl std::error::Error for SceneError {}

/// The first non-finite coordinate of `points`, as an error on `part`.
fn check_points(part: &str, list: &'static str, points: &[SitePoint]) -> Result<(), SceneError> {
    match points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        Some(index) => Err(SceneError::NonFinite {
            part: part.to_string(),
            list,
            index,
        }),
        None => Ok(()),
    }
}

/// A named triangle mesh: the hull, or the mudline as a triangulated grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneMesh {
    name: String,
    vertices: Vec<SitePoint>,
    triangles: Vec<[u32; 3]>,
    colour: Rgba,
}

impl SceneMesh {
    /// A mesh of `vertices` (site frame, m) and `triangles` (indices into `vertices`), drawn
    /// in `colour`: translucent when its opacity is below 255. Refuses a non-finite vertex
    /// and a triangle naming a vertex that does not exist.
    pub fn new(
        name: impl Into<String>,
        vertices: Vec<SitePoint>,
        triangles: Vec<[u32; 3]>,
        colour: Rgba,
    ) -> Result<Self, SceneError> {
        let name = name.into();
        check_points(&name, "vertices", &vertices)?;
        for (triangle, t) in triangles.iter().enumerate() {
            if let Some(&vertex) = t.iter().find(|&&v| v as usize >= vertices.len()) {
                return Err(SceneError::VertexOutOfRange {
                    part: name,
                    triangle,
                    vertex,
                    vertices: vertices.len(),
                });
            }
        }
        Ok(Self {
            name,
            vertices,
            triangles,
            colour,
        })
    }

    /// The mesh's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The vertices, site frame, m.
    pub fn vertices(&self) -> &[SitePoint] {
        &self.vertices
    }

    /// The triangles, as indices into [`Self::vertices`].
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// The colour and opacity.
    pub fn colour(&self) -> Rgba {
        self.colour
    }
}

/// One stop of a [`ColourMap`]: from this value on, this colour (blending linearly in sRGB
/// to the next stop).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ColourStop {
    /// The value, in the map's unit.
    pub value: f64,
    /// The colour at that value.
    pub colour: Rgba,
}

/// A map from a scalar to a colour, piecewise linear between stops. Below the first stop it
/// is the first colour, past the last the last. Two stops at the same value make a step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColourMap {
    label: String,
    stops: Vec<ColourStop>,
}

/// The clearance map's red: below the required clearance.
pub const CLEARANCE_RED: Rgba = Rgba::rgb(215, 25, 28);
/// The clearance map's yellow: the required clearance, just met.
pub const CLEARANCE_YELLOW: Rgba = Rgba::rgb(250, 210, 40);
/// The clearance map's green: twice the required clearance.
pub const CLEARANCE_GREEN: Rgba = Rgba::rgb(40, 170, 80);
/// The clearance map's blue: three times the required clearance and more.
pub const CLEARANCE_BLUE: Rgba = Rgba::rgb(30, 100, 200);

impl ColourMap {
    /// A map with legend `label` (with its unit, e.g. `clearance (m)`) and `stops` in
    /// non-decreasing order of value. Refuses no stop, a non-finite value and a decrease.
    pub fn new(label: impl Into<String>, stops: Vec<ColourStop>) -> Result<Self, SceneError> {
        let label = label.into();
        if let Some(index) = stops.iter().position(|s| !s.value.is_finite()) {
            return Err(SceneError::NonFinite {
                part: label,
                list: "stops",
                index,
            });
        }
        if stops.is_empty() || stops.windows(2).any(|w| w[1].value < w[0].value) {
            return Err(SceneError::ColourStops { part: label });
        }
        Ok(Self { label, stops })
    }

    /// The clearance map of a bore that must pass `required_m` (m) from the hull: red below
    /// it (a step at the requirement), yellow at it, green at twice and blue from three
    /// times on. Refuses a `required_m` that is not positive and finite.
    pub fn clearance(required_m: f64) -> Result<Self, SceneError> {
        if !(required_m.is_finite() && required_m > 0.0) {
            return Err(SceneError::RequiredClearance { required_m });
        }
        let r = required_m;
        let stop = |value, colour| ColourStop { value, colour };
        Ok(Self {
            label: "clearance (m)".into(),
            stops: vec![
                stop(0.0, CLEARANCE_RED),
                stop(r, CLEARANCE_RED),
                stop(r, CLEARANCE_YELLOW),
                stop(2.0 * r, CLEARANCE_GREEN),
                stop(3.0 * r, CLEARANCE_BLUE),
            ],
        })
    }

    /// The legend's label.
    pub fn label(&self) -> &str {
        &self.label
    }

    /// The stops, in non-decreasing order of value.
    pub fn stops(&self) -> &[ColourStop] {
        &self.stops
    }

    /// The colour of `value` (the viewer's `mapColour` does the same in JavaScript).
    pub fn colour(&self, value: f64) -> Rgba {
        let s = &self.stops;
        for w in s.windows(2) {
            if value < w[1].value {
                if value <= w[0].value {
                    return w[0].colour;
                }
                let t = (value - w[0].value) / (w[1].value - w[0].value);
                let mix =
                    |a: u8, b: u8| (f64::from(a) + t * (f64::from(b) - f64::from(a))).round() as u8;
                let (a, b) = (w[0].colour, w[1].colour);
                return Rgba {
                    r: mix(a.r, b.r),
                    g: mix(a.g, b.g),
                    b: mix(a.b, b.b),
                    a: mix(a.a, b.a),
                };
            }
        }
        s[s.len() - 1].colour
    }
}

/// A named polyline with a scalar per point, coloured through a [`ColourMap`]: the bore,
/// coloured by its clearance from the hull.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneLine {
    name: String,
    points: Vec<SitePoint>,
    values: Vec<f64>,
    colour_map: ColourMap,
}

impl SceneLine {
    /// A line through `points` (site frame, m) with `values[i]` at `points[i]`. Refuses
    /// fewer than two points, a value count other than the point count and non-finite
    /// numbers.
    pub fn new(
        name: impl Into<String>,
        points: Vec<SitePoint>,
        values: Vec<f64>,
        colour_map: ColourMap,
    ) -> Result<Self, SceneError> {
        let name = name.into();
        if points.len() < 2 {
            return Err(SceneError::TooFewPoints {
                part: name,
                points: points.len(),
            });
        }
        if values.len() != points.len() {
            return Err(SceneError::ValueCount {
                part: name,
                points: points.len(),
                values: values.len(),
            });
        }
        check_points(&name, "points", &points)?;
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(SceneError::NonFinite {
                part: name,
                list: "values",
                index,
            });
        }
        Ok(Self {
            name,
            points,
            values,
            colour_map,
        })
    }

    /// The line's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The points, site frame, m.
    pub fn points(&self) -> &[SitePoint] {
        &self.points
    }

    /// The value at each point.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The colour map of the values.
    pub fn colour_map(&self) -> &ColourMap {
        &self.colour_map
    }
}

/// A named, labelled point: the entry, the exit, the point of least clearance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Marker {
    name: String,
    label: String,
    position: SitePoint,
    colour: Rgba,
}

impl Marker {
    /// A marker `name` at `position` (site frame, m), shown as a sphere in `colour` with the
    /// text `label` beside it. Refuses a non-finite position.
    pub fn new(
        name: impl Into<String>,
        label: impl Into<String>,
        position: SitePoint,
        colour: Rgba,
    ) -> Result<Self, SceneError> {
        let name = name.into();
        check_points(&name, "position", &[position])?;
        Ok(Self {
            name,
            label: label.into(),
            position,
            colour,
        })
    }

    /// The marker's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The text shown beside it.
    pub fn label(&self) -> &str {
        &self.label
    }

    /// Its position, site frame, m.
    pub fn position(&self) -> SitePoint {
        self.position
    }

    /// Its colour.
    pub fn colour(&self) -> Rgba {
        self.colour
    }
}

/// The length unit of every coordinate of a scene: metres.
pub const SCENE_UNITS: &str = "m";

/// A site scene: what [`super::scene_html`] and [`super::scene_glb`] show. Every coordinate
/// is in the site frame (north, east, depth below datum positive down), in metres.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scene {
    /// The title, shown in the viewer's panel and written as the glTF scene's name.
    pub title: String,
    /// The length unit of the coordinates, always [`SCENE_UNITS`] (written so that a reader
    /// of the embedded JSON needs no other document).
    units: &'static str,
    /// The triangle meshes.
    pub meshes: Vec<SceneMesh>,
    /// The coloured lines.
    pub lines: Vec<SceneLine>,
    /// The labelled points.
    pub markers: Vec<Marker>,
}

impl Scene {
    /// An empty scene titled `title`.
    pub fn new(title: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            units: SCENE_UNITS,
            meshes: Vec::new(),
            lines: Vec::new(),
            markers: Vec::new(),
        }
    }

    /// The length unit of the coordinates ([`SCENE_UNITS`]).
    pub fn units(&self) -> &'static str {
        self.units
    }

    /// Every point of the scene: mesh vertices, line points and marker positions.
    pub fn points(&self) -> impl Iterator<Item = SitePoint> + '_ {
        let meshes = self.meshes.iter().flat_map(|m| m.vertices.iter().copied());
        let lines = self.lines.iter().flat_map(|l| l.points.iter().copied());
        meshes
            .chain(lines)
            .chain(self.markers.iter().map(|m| m.position))
    }

    /// The bounding box `(min, max)` of [`Self::points`], site frame, m; `None` for a scene
    /// with no point.
    pub fn bounds(&self) -> Option<(SitePoint, SitePoint)> {
        self.points().fold(None, |acc, p| {
            let (mut lo, mut hi) = acc.unwrap_or((p, p));
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
            Some((lo, hi))
        })
    }

    /// The centre of the bounding box (the origin of the viewer's and the glb's coordinates)
    /// and the box's diagonal (m, at least 1 m: it sets the tube and sphere sizes and the
    /// camera distance).
    pub fn centre_and_size(&self) -> (SitePoint, f64) {
        match self.bounds() {
            Some((lo, hi)) => {
                let centre = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
                let d = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
                (centre, d.max(1.0))
            }
            None => ([0.0; 3], 1.0),
        }
    }
}
