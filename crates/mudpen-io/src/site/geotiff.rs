//! GeoTIFF mudline rasters (`.tif`, `.tiff`), read with image-rs's pure-Rust `tiff` crate into
//! the core's [`GridSpec`].
//!
//! A raster is read when it is a single-band (one sample per pixel) grey image of floats
//! (32 or 64 bit) or integers (8 to 64 bit, signed or not), georeferenced without rotation:
//! - the geometry comes from `ModelPixelScaleTag` (33550) with the first `ModelTiepointTag`
//!   (33922), or from a `ModelTransformationTag` (34264) whose rotation terms are 0;
//! - the raster type from `GTRasterTypeGeoKey` (1025) in the `GeoKeyDirectoryTag` (34735):
//!   pixel-is-area (1, the default when the key is absent) puts a grid node at each pixel's
//!   centre, pixel-is-point (2) at the raster coordinate itself;
//! - a geographic model (`GTModelTypeGeoKey` 1024 = 2, degrees) or a projected linear unit
//!   other than the metre (`ProjLinearUnitsGeoKey` 3076 ≠ 9001) is refused: the site frame is
//!   in metres;
//! - nodata from `GDAL_NODATA` (42113, ASCII): a pixel equal to it (compared in the raster's
//!   own precision), or a NaN pixel, becomes NaN (nodata in [`GridSpec`]).
//!
//! x is east and y north, as in the other grid formats; a north-up raster (its rows going
//! south) is flipped so that the grid's row 0 is the southernmost. The first image of the file
//! is read (later ones are a GDAL file's overviews).

use std::io::Cursor;

use mudpen_core::site::grid::{Grid, GridSpec};
use tiff::decoder::{Decoder, DecodingResult};
use tiff::encoder::{colortype, TiffEncoder};
use tiff::tags::Tag;
use tiff::ColorType;

/// `GTModelTypeGeoKey`: the model's coordinate system (2: geographic).
const GT_MODEL_TYPE: u16 = 1024;
/// `GTRasterTypeGeoKey`: 1 pixel-is-area, 2 pixel-is-point.
const GT_RASTER_TYPE: u16 = 1025;
/// `ProjLinearUnitsGeoKey`: the projected unit's EPSG code (9001: metre).
const PROJ_LINEAR_UNITS: u16 = 3076;

/// The affine map of a north-up raster: raster coordinate (I, J) is at east `x0 + I · dx`,
/// north `y0 + J · dy`, with the grid node of pixel (col, row) at raster (col + h, row + h).
#[derive(Debug, Clone, Copy)]
struct Georef {
    x0: f64,
    dx: f64,
    y0: f64,
    dy: f64,
    /// 0.5 for pixel-is-area, 0 for pixel-is-point.
    h: f64,
}

fn tag_f64s(dec: &mut Decoder<Cursor<&[u8]>>, tag: Tag) -> Result<Option<Vec<f64>>, String> {
    dec.find_tag(tag)
        .and_then(|v| v.map(|v| v.into_f64_vec()).transpose())
        .map_err(|e| format!("its {tag:?} is unreadable: {e}"))
}

/// The value of a GeoKey stored in the directory itself (location 0), if present.
fn geo_key(directory: &[u16], key: u16) -> Option<u16> {
    directory
        .get(4..)?
        .chunks_exact(4)
        .find(|k| k[0] == key && k[1] == 0)
        .map(|k| k[3])
}

/// The raster's georeferencing (see the module doc); the error says which tag is missing or
/// what it holds that the site frame cannot take.
fn georef(dec: &mut Decoder<Cursor<&[u8]>>) -> Result<Georef, String> {
    let keys = match dec.find_tag(Tag::GeoKeyDirectoryTag) {
        Ok(Some(v)) => v
            .into_u16_vec()
            .map_err(|e| format!("its GeoKeyDirectoryTag is unreadable: {e}"))?,
        Ok(None) => Vec::new(),
        Err(e) => return Err(format!("its GeoKeyDirectoryTag is unreadable: {e}")),
    };
    if geo_key(&keys, GT_MODEL_TYPE) == Some(2) {
        return Err(
            "a geographic raster (GTModelTypeGeoKey 2, degrees): expected a projected \
                    raster in metres"
                .into(),
        );
    }
    if let Some(unit) = geo_key(&keys, PROJ_LINEAR_UNITS).filter(|&u| u != 9001) {
        return Err(format!(
            "ProjLinearUnitsGeoKey {unit}: expected metres (9001)"
        ));
    }
    let h = match geo_key(&keys, GT_RASTER_TYPE) {
        None | Some(1) => 0.5,
        Some(2) => 0.0,
        Some(v) => {
            return Err(format!(
                "GTRasterTypeGeoKey {v}: expected 1 (pixel is area) or 2 (pixel is point)"
            ))
        }
    };
    let scale = tag_f64s(dec, Tag::ModelPixelScaleTag)?;
    let tie = tag_f64s(dec, Tag::ModelTiepointTag)?;
    let transform = tag_f64s(dec, Tag::ModelTransformationTag)?;
    let g = match (transform, scale, tie) {
        (Some(t), _, _) => {
            if t.len() != 16 {
                return Err(format!(
                    "ModelTransformationTag has {} values: expected 16",
                    t.len()
                ));
            }
            if t[1] != 0.0 || t[4] != 0.0 {
                return Err(format!(
                    "a rotated or sheared raster (ModelTransformationTag terms {} and {}): \
                     expected a north-up raster",
                    t[1], t[4]
                ));
            }
            Georef {
                x0: t[3],
                dx: t[0],
                y0: t[7],
                dy: t[5],
                h,
            }
        }
        (None, Some(s), Some(p)) => {
            if s.len() < 2 || p.len() < 6 {
                return Err(format!(
                    "ModelPixelScaleTag has {} values and ModelTiepointTag {}: expected 3 and 6",
                    s.len(),
                    p.len()
                ));
            }
            Georef {
                x0: p[3] - p[0] * s[0],
                dx: s[0],
                y0: p[4] + p[1] * s[1],
                dy: -s[1],
                h,
            }
        }
        _ => {
            return Err(
                "no georeferencing: expected ModelPixelScaleTag (33550) and \
                        ModelTiepointTag (33922), or ModelTransformationTag (34264)"
                    .into(),
            )
        }
    };
    if !(g.x0.is_finite() && g.y0.is_finite()) {
        return Err(format!(
            "the raster's origin ({}, {}) is not finite",
            g.x0, g.y0
        ));
    }
    if !(g.dx.is_finite() && g.dx > 0.0) {
        return Err(format!(
            "pixel width {} m: expected a finite width > 0 (columns going east)",
            g.dx
        ));
    }
    if !(g.dy.is_finite() && g.dy != 0.0) {
        return Err(format!(
            "pixel height {} m: expected a finite height ≠ 0",
            g.dy
        ));
    }
    Ok(g)
}

/// The GDAL_NODATA value, if the tag is present.
fn nodata(dec: &mut Decoder<Cursor<&[u8]>>) -> Result<Option<f64>, String> {
    let Some(v) = dec
        .find_tag(Tag::GdalNodata)
        .map_err(|e| format!("its GDAL_NODATA tag is unreadable: {e}"))?
    else {
        return Ok(None);
    };
    let s = v
        .into_string()
        .map_err(|e| format!("its GDAL_NODATA tag is not text: {e}"))?;
    let t = s.trim_matches(char::from(0)).trim();
    t.parse::<f64>()
        .map(Some)
        .map_err(|_| format!("GDAL_NODATA `{t}` is not a number"))
}

/// The pixels as f64, in the file's order (rows top first), nodata as NaN.
fn pixels(data: DecodingResult, nodata: Option<f64>) -> Result<Vec<f64>, String> {
    fn ints<T: Copy + Into<f64>>(v: Vec<T>, nodata: Option<f64>) -> Vec<f64> {
        v.into_iter()
            .map(|x| {
                let x: f64 = x.into();
                if Some(x) == nodata {
                    f64::NAN
                } else {
                    x
                }
            })
            .collect()
    }
    // 64-bit integers are exact in f64 up to 2^53, far beyond any depth
    let wide = |v: Vec<f64>| ints(v, nodata);
    Ok(match data {
        DecodingResult::F64(v) => v
            .into_iter()
            .map(|x| if Some(x) == nodata { f64::NAN } else { x })
            .collect(),
        DecodingResult::F32(v) => {
            let nd = nodata.map(|n| n as f32);
            v.into_iter()
                .map(|x| if Some(x) == nd { f64::NAN } else { x as f64 })
                .collect()
        }
        DecodingResult::I8(v) => ints(v, nodata),
        DecodingResult::I16(v) => ints(v, nodata),
        DecodingResult::I32(v) => ints(v, nodata),
        DecodingResult::U8(v) => ints(v, nodata),
        DecodingResult::U16(v) => ints(v, nodata),
        DecodingResult::U32(v) => ints(v, nodata),
        DecodingResult::I64(v) => wide(v.into_iter().map(|x| x as f64).collect()),
        DecodingResult::U64(v) => wide(v.into_iter().map(|x| x as f64).collect()),
        DecodingResult::F16(_) => {
            return Err("16-bit float pixels: expected 32- or 64-bit floats or integers".into())
        }
    })
}

/// Parses a GeoTIFF raster (see the module doc) into a [`GridSpec`] of its values as stored
/// (the caller applies the sign of `site.mudline.values`); the error says what is wrong.
pub fn parse_geotiff(bytes: &[u8]) -> Result<GridSpec, String> {
    let mut dec = Decoder::new(Cursor::new(bytes))
        .map_err(|e| format!("not a GeoTIFF (not a TIFF file: {e})"))?;
    let (width, height) = dec
        .dimensions()
        .map_err(|e| format!("not a readable TIFF image: {e}"))?;
    match dec.colortype() {
        Ok(ColorType::Gray(_)) => {}
        Ok(ColorType::Multiband { num_samples, .. }) => {
            return Err(format!(
                "{num_samples} bands: expected a single-band raster"
            ))
        }
        Ok(other) => return Err(format!("{other:?} pixels: expected a single-band raster")),
        Err(e) => return Err(format!("unsupported pixels: {e}")),
    }
    let g = georef(&mut dec)?;
    let nodata = nodata(&mut dec)?;
    let data = dec
        .read_image()
        .map_err(|e| format!("its pixels cannot be decoded: {e}"))?;
    let file_rows = pixels(data, nodata)?;
    let (cols, rows) = (width as usize, height as usize);
    if file_rows.len() != rows * cols {
        return Err(format!("{} pixels for {cols} × {rows}", file_rows.len()));
    }
    // the grid's row 0 is the southernmost: a north-up raster (dy < 0) is flipped
    let (origin_north_m, cell_north_m, values) = if g.dy < 0.0 {
        let values = super::readers::rows_reversed(&file_rows, cols);
        (g.y0 + ((rows - 1) as f64 + g.h) * g.dy, -g.dy, values)
    } else {
        (g.y0 + g.h * g.dy, g.dy, file_rows)
    };
    Ok(GridSpec {
        origin_east_m: g.x0 + g.h * g.dx,
        origin_north_m,
        cell_east_m: g.dx,
        cell_north_m,
        rows,
        cols,
        values,
    })
}

type Out<'a> = &'a mut Cursor<Vec<u8>>;

/// Writing a validated grid's TIFF to memory cannot fail.
const IN_MEMORY: &str = "writing a validated grid's TIFF to memory cannot fail";

/// A TIFF file written in memory by `f`.
fn tiff_with(f: impl for<'a> FnOnce(&mut TiffEncoder<Out<'a>>)) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    let mut enc = TiffEncoder::new(&mut out).expect(IN_MEMORY);
    f(&mut enc);
    out.into_inner()
}

/// How [`geotiff_bytes`] georeferences a raster.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Referencing {
    /// Pixel scale and tiepoint, pixel is area.
    AreaTiepoint,
    /// Pixel scale and tiepoint, pixel is point.
    PointTiepoint,
    /// A transformation matrix, pixel is area.
    AreaTransform,
}

/// `grid` as a north-up single-band f64 GeoTIFF georeferenced as `how` says, NaN written as
/// the GDAL_NODATA -9999: what [`parse_geotiff`] reads back node for node (for tests and
/// for converting a grid).
pub fn geotiff_bytes(grid: &Grid, how: Referencing) -> Vec<u8> {
    let spec = grid.spec();
    let (w, h) = (spec.cols as u32, spec.rows as u32);
    let data: Vec<f64> = spec
        .values
        .chunks_exact(spec.cols)
        .rev()
        .flatten()
        .map(|v| if v.is_nan() { -9999.0 } else { *v })
        .collect();
    let half = if how == Referencing::PointTiepoint {
        0.0
    } else {
        0.5
    };
    let (dx, dy) = (spec.cell_east_m, spec.cell_north_m);
    // raster (0, 0): the top-left pixel's corner (area) or centre (point)
    let x0 = spec.origin_east_m - half * dx;
    let y0 = spec.origin_north_m + ((spec.rows - 1) as f64 + half) * dy;
    let raster_type = if how == Referencing::PointTiepoint {
        2
    } else {
        1
    };
    tiff_with(|enc| {
        let mut img = enc
            .new_image::<colortype::Gray64Float>(w, h)
            .expect(IN_MEMORY);
        let keys: [u16; 12] = [1, 1, 0, 2, 1024, 0, 1, 1, 1025, 0, 1, raster_type];
        let e = img.encoder();
        e.write_tag(Tag::GeoKeyDirectoryTag, &keys[..])
            .expect(IN_MEMORY);
        match how {
            Referencing::AreaTiepoint | Referencing::PointTiepoint => {
                e.write_tag(Tag::ModelPixelScaleTag, &[dx, dy, 0.0][..])
                    .expect(IN_MEMORY);
                e.write_tag(Tag::ModelTiepointTag, &[0.0, 0.0, 0.0, x0, y0, 0.0][..])
                    .expect(IN_MEMORY);
            }
            Referencing::AreaTransform => {
                let m = [
                    dx, 0.0, 0.0, x0, 0.0, -dy, 0.0, y0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
                ];
                e.write_tag(Tag::ModelTransformationTag, &m[..])
                    .expect(IN_MEMORY);
            }
        }
        e.write_tag(Tag::GdalNodata, "-9999").expect(IN_MEMORY);
        img.write_data(&data).expect(IN_MEMORY);
    })
}

#[cfg(test)]
mod tests {
    use mudpen_core::site::grid::{Grid, GridSpec};
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;
    use tiff::encoder::{colortype, DirectoryEncoder, TiffKindStandard};
    use tiff::tags::Tag;

    type Dir<'a, 'b> = DirectoryEncoder<'b, Out<'a>, TiffKindStandard>;

    /// A 2 × 2 f64 (or RGB8) image with the tags `f` writes.
    fn small(f: impl for<'a, 'b> Fn(&mut Dir<'a, 'b>), rgb: bool) -> Vec<u8> {
        tiff_with(|enc| {
            if rgb {
                let mut img = enc.new_image::<colortype::RGB8>(2, 2).unwrap();
                f(img.encoder());
                img.write_data(&[0; 12]).unwrap();
            } else {
                let mut img = enc.new_image::<colortype::Gray64Float>(2, 2).unwrap();
                f(img.encoder());
                img.write_data(&[1.0; 4]).unwrap();
            }
        })
    }

    fn georef_2m(e: &mut Dir<'_, '_>) {
        e.write_tag(Tag::ModelPixelScaleTag, &[2.0, 2.0, 0.0][..])
            .unwrap();
        e.write_tag(Tag::ModelTiepointTag, &[0.0, 0.0, 0.0, 10.0, 20.0, 0.0][..])
            .unwrap();
    }

    use super::{geotiff_bytes, parse_geotiff, tiff_with, Out, Referencing};
    use crate::site::readers::{asc_text, parse_asc};

    /// Seeded grids (sizes, origins, cells, values to the micrometre, some nodata) read the
    /// same, node for node, from their `.asc` text and from a GeoTIFF georeferenced each way.
    #[test]
    fn seeded_geotiffs_read_node_for_node_as_their_asc() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(23);
        for case in 0..24 {
            let (rows, cols) = (rng.random_range(2..40), rng.random_range(2..40));
            let cell = [0.5, 1.0, 2.0, 5.0][case % 4];
            let values = (0..rows * cols)
                .map(|_| {
                    if rng.random_bool(0.05) {
                        f64::NAN
                    } else {
                        (rng.random_range(5.0..60.0) * 1e6_f64).round() / 1e6
                    }
                })
                .collect();
            let spec = GridSpec {
                origin_east_m: rng.random_range(-500..500) as f64 * cell,
                origin_north_m: rng.random_range(-500..500) as f64 * cell,
                cell_east_m: cell,
                cell_north_m: cell,
                rows,
                cols,
                values,
            };
            let asc = parse_asc(&asc_text(&spec)).unwrap();
            for how in [
                Referencing::AreaTiepoint,
                Referencing::PointTiepoint,
                Referencing::AreaTransform,
            ] {
                let grid = Grid::new(spec.clone()).unwrap();
                let tif = parse_geotiff(&geotiff_bytes(&grid, how)).unwrap();
                assert_eq!(
                    (tif.rows, tif.cols, tif.cell_east_m, tif.cell_north_m),
                    (asc.rows, asc.cols, asc.cell_east_m, asc.cell_north_m),
                    "case {case} {how:?}"
                );
                assert!(
                    (tif.origin_east_m - asc.origin_east_m).abs() < 1e-9
                        && (tif.origin_north_m - asc.origin_north_m).abs() < 1e-9,
                    "case {case} {how:?}: origin ({}, {}) vs ({}, {})",
                    tif.origin_east_m,
                    tif.origin_north_m,
                    asc.origin_east_m,
                    asc.origin_north_m
                );
                for (k, (a, b)) in tif.values.iter().zip(&asc.values).enumerate() {
                    assert!(
                        a == b || (a.is_nan() && b.is_nan()),
                        "case {case} {how:?} node {k}: {a} vs {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn f32_and_integer_rasters_and_their_nodata_are_read() {
        let f32s = tiff_with(|enc| {
            let mut img = enc.new_image::<colortype::Gray32Float>(2, 2).unwrap();
            georef_2m(img.encoder());
            img.encoder()
                .write_tag(Tag::GdalNodata, "-3.4028234663852886e+38")
                .unwrap();
            img.write_data(&[1.5, f32::MIN, 3.25, 4.0]).unwrap();
        });
        let g = parse_geotiff(&f32s).unwrap();
        // the top row (1.5, nodata) is the northern one: grid row 1
        assert_eq!(&g.values[..2], &[3.25, 4.0]);
        assert_eq!(g.values[2], 1.5);
        assert!(g.values[3].is_nan());
        assert_eq!((g.origin_east_m, g.origin_north_m), (11.0, 17.0));
        let i16s = tiff_with(|enc| {
            let mut img = enc.new_image::<colortype::GrayI16>(2, 2).unwrap();
            georef_2m(img.encoder());
            img.encoder().write_tag(Tag::GdalNodata, "-32768").unwrap();
            img.write_data(&[-12, -13, i16::MIN, -15]).unwrap();
        });
        let g = parse_geotiff(&i16s).unwrap();
        assert!(g.values[0].is_nan());
        assert_eq!(&g.values[1..], &[-15.0, -12.0, -13.0]);
    }

    #[test]
    fn rasters_the_site_cannot_take_are_refused_saying_why() {
        let spec = GridSpec {
            origin_east_m: 0.0,
            origin_north_m: 0.0,
            cell_east_m: 1.0,
            cell_north_m: 1.0,
            rows: 2,
            cols: 2,
            values: vec![1.0; 4],
        };
        let err = |b: &[u8]| parse_geotiff(b).unwrap_err();
        assert!(err(b"ncols 2\nnrows 2\n").starts_with("not a GeoTIFF"));
        let e = err(&small(|_| {}, false));
        assert!(e.starts_with("no georeferencing"), "{e}");
        let e = err(&small(
            |e| {
                let m = [
                    1.0, 0.2, 0.0, 0.0, 0.2, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
                ];
                e.write_tag(Tag::ModelTransformationTag, &m[..]).unwrap();
            },
            false,
        ));
        assert!(e.contains("rotated"), "{e}");
        let e = err(&small(|_| {}, true));
        assert!(e.contains("single-band"), "{e}");
        let e = err(&small(
            |e| {
                let keys: [u16; 8] = [1, 1, 0, 1, 1024, 0, 1, 2];
                e.write_tag(Tag::GeoKeyDirectoryTag, &keys[..]).unwrap();
            },
            false,
        ));
        assert!(e.contains("geographic"), "{e}");
        let e = err(&small(
            |e| {
                let keys: [u16; 8] = [1, 1, 0, 1, 3076, 0, 1, 9002];
                e.write_tag(Tag::GeoKeyDirectoryTag, &keys[..]).unwrap();
            },
            false,
        ));
        assert!(e.contains("9002") && e.contains("metres"), "{e}");
        // the good one reads
        let grid = Grid::new(spec).unwrap();
        assert!(parse_geotiff(&geotiff_bytes(&grid, Referencing::AreaTiepoint)).is_ok());
    }
}
