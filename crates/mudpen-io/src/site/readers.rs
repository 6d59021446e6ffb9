//! The site's survey files: hull meshes (STL, Wavefront OBJ) and mudline grids (ESRI ASCII
//! grid, XYZ CSV on a regular lattice, GeoTIFF), read into the core's [`Mesh`] and [`GridSpec`], and
//! the placed mesh and the mudline written back (binary STL, ESRI ASCII grid).
//!
//! - **STL** (binary and ASCII) is read and written with the maintained `stl_io` crate, which
//!   tells the two apart and merges the corners that STL repeats per facet into shared
//!   vertices (so a watertight surface is closed for [`Mesh::is_closed`]). Its coordinates are
//!   `f32`.
//! - **OBJ** is read with `tobj` (positions and faces only, triangulated; materials, normals
//!   and texture coordinates are ignored). Its coordinates are `f32` too, and it numbers the
//!   vertices in the order the faces use them.
//! - **ESRI ASCII grid** (`.asc`) is hand-parsed: it is six `key value` header lines
//!   (`ncols`, `nrows`, `xllcorner` or `xllcenter`, `yllcorner` or `yllcenter`, `cellsize`,
//!   optional `NODATA_value`) followed by `nrows` rows of numbers, the first row the
//!   northernmost. A crate for it (gdal) would bring a C library for twenty lines of parsing.
//!   x is east, y north, the value the mudline depth below the datum; a `NODATA_value` cell
//!   becomes NaN (nodata in [`GridSpec`]). A `*corner` origin is the corner of the lower-left
//!   cell, so its node (the cell's centre) is half a cell inside.
//! - **XYZ CSV** (`east_m, north_m, depth_m` columns, with a header line, read with the `csv`
//!   crate): the points must fill a regular lattice, each (east, north) node once, in any
//!   order; an empty depth, or a node no row gives, is nodata. The lattice's spacing is the
//!   span of the distinct coordinates over their count less one, and the first row off that
//!   lattice is refused by number.
//!
//! - **GeoTIFF** (`.tif`, `.tiff`): a single-band raster read with the `tiff` crate, see
//!   [`super::geotiff`].
//!
//! A grid's values are depths below the datum unless `site.mudline.values = "elevation"`
//! ([`GridValues`]). Every error names the file ([`SurveyError`]); the geometry's own checks are the core's
//! ([`SiteError`]).

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use mudpen_core::site::grid::{Grid, GridSpec};

use super::geotiff::parse_geotiff;
use mudpen_core::site::mesh::Mesh;
use mudpen_core::site::SiteError;
use nalgebra::Vector3;

/// What is wrong with a survey file; every variant names it.
#[derive(Debug, thiserror::Error)]
pub enum SurveyError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file's extension is not one of the readable formats.
    #[error("{}: unknown {what} format (expected {expected})", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// "mesh" or "grid".
        what: &'static str,
        /// The extensions read.
        expected: &'static str,
    },
    /// The file does not parse.
    #[error("{}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line or row.
        message: String,
    },
    /// The geometry it holds is invalid (empty, NaN, degenerate, wrong units, ...).
    #[error("{}: {source}", path.display())]
    Geometry {
        /// The file.
        path: PathBuf,
        /// The core's error.
        #[source]
        source: SiteError,
    },
}

fn parse_err(path: &Path, message: impl Into<String>) -> SurveyError {
    SurveyError::Parse {
        path: path.to_owned(),
        message: message.into(),
    }
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, SurveyError> {
    std::fs::read(path).map_err(|source| SurveyError::Read {
        path: path.to_owned(),
        source,
    })
}

/// Reads a hull mesh (`.stl`, binary or ASCII, or `.obj`), its coordinates multiplied by
/// `scale` (metres per file unit), and checks it ([`Mesh::new`]) and its extent
/// ([`Mesh::check_hull_extent`]: a hull 30 km or 3 cm long is in the wrong units).
pub fn read_mesh(path: &Path, scale: f64) -> Result<Mesh, SurveyError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let (vertices, triangles) = match ext.as_deref() {
        Some("stl") => stl_triangles(path)?,
        Some("obj") => obj_triangles(path)?,
        _ => {
            return Err(SurveyError::Format {
                path: path.to_owned(),
                what: "mesh",
                expected: ".stl or .obj",
            })
        }
    };
    let geometry = |source| SurveyError::Geometry {
        path: path.to_owned(),
        source,
    };
    let vertices = vertices.into_iter().map(|v| v * scale).collect();
    let mesh = Mesh::new(vertices, triangles).map_err(geometry)?;
    mesh.check_hull_extent().map_err(geometry)?;
    Ok(mesh)
}

type Triangles = (Vec<Vector3<f64>>, Vec<[u32; 3]>);

fn stl_triangles(path: &Path) -> Result<Triangles, SurveyError> {
    let bytes = read_bytes(path)?;
    let stl = stl_io::read_stl(&mut Cursor::new(bytes))
        .map_err(|e| parse_err(path, format!("not a valid STL file: {e}")))?;
    let vertices = stl
        .vertices
        .iter()
        .map(|v| Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64))
        .collect();
    let triangles = stl
        .faces
        .iter()
        .map(|f| f.vertices.map(|i| i as u32))
        .collect();
    Ok((vertices, triangles))
}

fn obj_triangles(path: &Path) -> Result<Triangles, SurveyError> {
    let bytes = read_bytes(path)?;
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj_buf(&mut Cursor::new(bytes), &opts, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| parse_err(path, format!("not a valid OBJ file: {e}")))?;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for m in &models {
        let base = vertices.len() as u32;
        vertices.extend(
            m.mesh
                .positions
                .chunks_exact(3)
                .map(|p| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)),
        );
        triangles.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|t| [base + t[0], base + t[1], base + t[2]]),
        );
    }
    Ok((vertices, triangles))
}

/// The placed mesh as binary STL (site frame: x north, y east, z depth below the datum).
pub fn stl_bytes(mesh: &Mesh) -> Vec<u8> {
    let v = |p: &Vector3<f64>| stl_io::Vertex::new([p.x as f32, p.y as f32, p.z as f32]);
    let triangles: Vec<stl_io::Triangle> = (0..mesh.triangles().len())
        .map(|i| {
            let [a, b, c] = mesh.triangle(i);
            let n = (b - a).cross(&(c - a)).normalize();
            stl_io::Triangle {
                normal: v(&n),
                vertices: [v(&a), v(&b), v(&c)],
            }
        })
        .collect();
    let mut out = Vec::new();
    stl_io::write_stl(&mut out, triangles.iter()).expect("writing to memory cannot fail");
    out
}

/// How a grid file's values are read: depths below the datum (down positive), or elevations
/// above it (up positive, negated on reading). `site.mudline.values`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum GridValues {
    /// Depths below the datum, m (the default).
    #[default]
    Depth,
    /// Elevations above the datum, m: the depth is the value negated.
    Elevation,
}

/// Reads a grid of depths below the datum: `.asc` (ESRI ASCII grid), `.csv`/`.xyz` (XYZ CSV)
/// or `.tif`/`.tiff` (GeoTIFF, [`super::geotiff`]), and checks it ([`Grid::new`]).
pub fn read_grid(path: &Path) -> Result<Grid, SurveyError> {
    read_grid_as(path, GridValues::Depth)
}

/// [`read_grid`] with the file's values read as `values` says.
pub fn read_grid_as(path: &Path, values: GridValues) -> Result<Grid, SurveyError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let text =
        |bytes: Vec<u8>| String::from_utf8(bytes).map_err(|_| parse_err(path, "not UTF-8 text"));
    let mut spec = match ext.as_deref() {
        Some("asc") => parse_asc(&text(read_bytes(path)?)?).map_err(|m| parse_err(path, m))?,
        Some("csv") | Some("xyz") => {
            parse_xyz(&text(read_bytes(path)?)?).map_err(|m| parse_err(path, m))?
        }
        Some("tif") | Some("tiff") => {
            parse_geotiff(&read_bytes(path)?).map_err(|m| parse_err(path, m))?
        }
        _ => {
            return Err(SurveyError::Format {
                path: path.to_owned(),
                what: "grid",
                expected: ".asc, .csv, .xyz, .tif or .tiff",
            })
        }
    };
    if values == GridValues::Elevation {
        spec.values.iter_mut().for_each(|v| *v = -*v);
    }
    Grid::new(spec).map_err(|source| SurveyError::Geometry {
        path: path.to_owned(),
        source,
    })
}

/// Parses an ESRI ASCII grid (see the module doc) into a [`GridSpec`]; the error says which
/// line or key is wrong.
///
/// ```
/// let g = mudpen_io::site::readers::parse_asc(
///     "ncols 2\nnrows 2\nxllcenter 10\nyllcenter 20\ncellsize 5\nNODATA_value -9999\n\
///      1 2\n3 -9999\n",
/// )
/// .unwrap();
/// // the first data row is the northernmost: row 0 of the grid is the last line
/// assert_eq!(g.values[0], 3.0);
/// assert!(g.values[1].is_nan());
/// assert_eq!((g.origin_east_m, g.origin_north_m), (10.0, 20.0));
/// ```
pub fn parse_asc(text: &str) -> Result<GridSpec, String> {
    let mut tokens = text.split_whitespace().peekable();
    let mut header: BTreeMap<String, f64> = BTreeMap::new();
    while let Some(t) = tokens.peek() {
        if t.parse::<f64>().is_ok() {
            break;
        }
        let key = tokens.next().unwrap_or_default().to_ascii_lowercase();
        let value = tokens
            .next()
            .ok_or_else(|| format!("header key `{key}` has no value"))?;
        let v: f64 = value
            .parse()
            .map_err(|_| format!("header `{key} {value}`: not a number"))?;
        header.insert(key, v);
    }
    let get = |k: &str| {
        header
            .get(k)
            .copied()
            .ok_or_else(|| format!("header `{k}` missing"))
    };
    let count = |k: &str| -> Result<usize, String> {
        let v = get(k)?;
        if v.fract() != 0.0 || v < 2.0 {
            return Err(format!("header `{k} {v}`: expected an integer >= 2"));
        }
        Ok(v as usize)
    };
    let (cols, rows) = (count("ncols")?, count("nrows")?);
    let cell = get("cellsize")?;
    if !(cell.is_finite() && cell > 0.0) {
        return Err(format!("header `cellsize {cell}`: expected a size > 0"));
    }
    let half = |k: &str| {
        if header.contains_key(k) {
            0.5 * cell
        } else {
            0.0
        }
    };
    let x0 = get("xllcenter").or_else(|_| get("xllcorner"))? + half("xllcorner");
    let y0 = get("yllcenter").or_else(|_| get("yllcorner"))? + half("yllcorner");
    let nodata = header.get("nodata_value").copied();
    let mut file_rows = Vec::with_capacity(rows * cols);
    for (i, t) in tokens.enumerate() {
        let v: f64 = t.parse().map_err(|_| {
            format!(
                "data value {} (row {}, col {}) `{t}` is not a number",
                i + 1,
                i / cols + 1,
                i % cols + 1
            )
        })?;
        file_rows.push(if Some(v) == nodata { f64::NAN } else { v });
    }
    if file_rows.len() != rows * cols {
        return Err(format!(
            "{} data values for nrows {rows} × ncols {cols} = {}",
            file_rows.len(),
            rows * cols
        ));
    }
    // the file's first row is the northernmost; the grid's row 0 is the southernmost
    let values = rows_reversed(&file_rows, cols);
    Ok(GridSpec {
        origin_east_m: x0,
        origin_north_m: y0,
        cell_east_m: cell,
        cell_north_m: cell,
        rows,
        cols,
        values,
    })
}

/// The `NODATA_value` that [`asc_text`] writes for a NaN node.
pub const ASC_NODATA: f64 = -9999.0;

/// A grid as ESRI ASCII grid text (x east, y north, `xllcenter`/`yllcenter` the node (0, 0),
/// the first row the northernmost), each value to the micrometre. Square cells only: the
/// format has one `cellsize`.
pub fn asc_text(spec: &GridSpec) -> String {
    let mut s = format!(
        "ncols {}\nnrows {}\nxllcenter {}\nyllcenter {}\ncellsize {}\nNODATA_value {}\n",
        spec.cols, spec.rows, spec.origin_east_m, spec.origin_north_m, spec.cell_east_m, ASC_NODATA
    );
    for row in spec.values.chunks_exact(spec.cols).rev() {
        let line: Vec<String> = row
            .iter()
            .map(|v| {
                if v.is_nan() {
                    format!("{ASC_NODATA}")
                } else {
                    format!("{v:.6}")
                }
            })
            .collect();
        s.push_str(&line.join(" "));
        s.push('\n');
    }
    s
}

/// `values`, rows of `cols` each, with the rows in the reverse order: a raster written north
/// row first, as the grid's row 0 is the southernmost.
pub(super) fn rows_reversed(values: &[f64], cols: usize) -> Vec<f64> {
    values.chunks_exact(cols).rev().flatten().copied().collect()
}

/// Parses an XYZ CSV (see the module doc) into a [`GridSpec`]; the error names the first row
/// (1-based, after the header) that is off the lattice, repeated or unreadable.
pub fn parse_xyz(text: &str) -> Result<GridSpec, String> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let mut points = Vec::new();
    for (i, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| format!("row {}: {e}", i + 1))?;
        let num = |k: usize, name: &str| -> Result<f64, String> {
            let t = rec.get(k).unwrap_or("");
            if k == 2 && t.is_empty() {
                return Ok(f64::NAN);
            }
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("row {}: {name} `{t}` is not a finite number", i + 1))
        };
        points.push((num(0, "east_m")?, num(1, "north_m")?, num(2, "depth_m")?));
    }
    if points.len() < 4 {
        return Err(format!(
            "{} points: a grid needs at least 2 × 2",
            points.len()
        ));
    }
    let axis = |f: fn(&(f64, f64, f64)) -> f64| -> (f64, f64, usize) {
        let mut v: Vec<f64> = points.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        let step = if v.len() > 1 {
            (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64
        } else {
            0.0
        };
        (v[0], step, v.len())
    };
    let (e0, de, cols) = axis(|p| p.0);
    let (n0, dn, rows) = axis(|p| p.1);
    if cols < 2 || rows < 2 {
        return Err(format!(
            "the points span {cols} east × {rows} north values: a grid needs at least 2 × 2"
        ));
    }
    let mut values = vec![f64::NAN; rows * cols];
    let mut seen = vec![false; rows * cols];
    for (i, &(e, n, z)) in points.iter().enumerate() {
        let (c, r) = ((e - e0) / de, (n - n0) / dn);
        let (ci, ri) = (c.round(), r.round());
        let tol = 1e-6;
        if (c - ci).abs() > tol
            || (r - ri).abs() > tol
            || ci as usize >= cols
            || ri as usize >= rows
        {
            return Err(format!(
                "row {}: (east {e}, north {n}) is off the regular lattice of origin ({e0}, {n0}) \
                 and spacing ({de}, {dn}) m: the points are irregular",
                i + 1
            ));
        }
        let k = ri as usize * cols + ci as usize;
        if seen[k] {
            return Err(format!(
                "row {}: (east {e}, north {n}) repeats a node",
                i + 1
            ));
        }
        seen[k] = true;
        values[k] = z;
    }
    Ok(GridSpec {
        origin_east_m: e0,
        origin_north_m: n0,
        cell_east_m: de,
        cell_north_m: dn,
        rows,
        cols,
        values,
    })
}

#[cfg(test)]
mod tests {
    use super::{asc_text, parse_asc, parse_xyz, read_mesh, stl_bytes, SurveyError};
    use mudpen_core::site::generate::{hull_mesh, HullKind, HullParams};

    fn barge() -> mudpen_core::site::mesh::Mesh {
        hull_mesh(&HullParams {
            kind: HullKind::Barge,
            length_m: 30.0,
            beam_m: 8.0,
            depth_m: 3.0,
            bilge_m: 1.0,
            sections: 5,
            section_points: 12,
        })
        .unwrap()
    }

    #[test]
    fn binary_and_ascii_stl_and_obj_read_the_same_closed_mesh() {
        let m = barge();
        let dir = tempfile::tempdir().unwrap();
        let bin = dir.path().join("hull.stl");
        std::fs::write(&bin, stl_bytes(&m)).unwrap();
        let b = read_mesh(&bin, 1.0).unwrap();
        assert_eq!(b.triangles().len(), m.triangles().len());
        assert!(b.is_closed(), "shared corners are merged");
        let mut ascii = String::from("solid hull\n");
        let mut obj = String::new();
        for v in m.vertices() {
            obj.push_str(&format!("v {} {} {}\n", v.x, v.y, v.z));
        }
        for (i, t) in m.triangles().iter().enumerate() {
            let [a, b2, c] = m.triangle(i);
            ascii.push_str("facet normal 0 0 0\nouter loop\n");
            for p in [a, b2, c] {
                ascii.push_str(&format!("vertex {} {} {}\n", p.x, p.y, p.z));
            }
            ascii.push_str("endloop\nendfacet\n");
            obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
        }
        ascii.push_str("endsolid hull\n");
        let asc = dir.path().join("ascii.stl");
        std::fs::write(&asc, ascii).unwrap();
        let a = read_mesh(&asc, 1.0).unwrap();
        assert_eq!(a.triangles().len(), m.triangles().len());
        assert!(a.is_closed());
        let objp = dir.path().join("hull.obj");
        std::fs::write(&objp, obj).unwrap();
        let o = read_mesh(&objp, 1.0).unwrap();
        // tobj numbers the vertices in the order the faces use them, in f32: the same
        // triangles, corner for corner, to f32's precision
        assert_eq!(o.triangles().len(), m.triangles().len());
        assert!(o.is_closed());
        for i in 0..m.triangles().len() {
            for (p, q) in o.triangle(i).iter().zip(m.triangle(i)) {
                assert!((p - q).norm() < 1e-5, "triangle {i}: {p:?} vs {q:?}");
            }
        }
        // the same hull in km is 3 cm long: refused, naming the file
        let e = read_mesh(&objp, 0.001).unwrap_err();
        assert!(matches!(e, SurveyError::Geometry { .. }));
        assert!(
            e.to_string().contains("hull.obj") && e.to_string().contains("wrong units"),
            "{e}"
        );
    }

    #[test]
    fn asc_round_trips_and_corner_origin_is_half_a_cell_out() {
        let g = parse_asc("ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 2\n1 2 3\n4 5 6\n")
            .unwrap();
        assert_eq!((g.origin_east_m, g.origin_north_m), (1.0, 1.0));
        assert_eq!(g.values, vec![4.0, 5.0, 6.0, 1.0, 2.0, 3.0]);
        let back = parse_asc(&asc_text(&g)).unwrap();
        assert_eq!(back, g);
        assert!(
            parse_asc("ncols 3\nnrows 2\ncellsize 2\nxllcorner 0\nyllcorner 0\n1 2\n")
                .unwrap_err()
                .contains("2 data values")
        );
    }

    #[test]
    fn xyz_finds_the_lattice_and_names_an_irregular_row() {
        let g = parse_xyz("east_m,north_m,depth_m\n0,0,1\n2,0,2\n0,3,3\n2,3,\n").unwrap();
        assert_eq!(
            (g.cols, g.rows, g.cell_east_m, g.cell_north_m),
            (2, 2, 2.0, 3.0)
        );
        assert_eq!(&g.values[..3], &[1.0, 2.0, 3.0]);
        assert!(g.values[3].is_nan());
        let e =
            parse_xyz("east_m,north_m,depth_m\n0,0,1\n2,0,2\n0,3,3\n2,3,4\n1.3,3,4\n").unwrap_err();
        assert!(e.starts_with("row 5:"), "{e}");
    }
}
