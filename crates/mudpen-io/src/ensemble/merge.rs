//! `mudpen merge`: complete shards concatenated, and their summary.

use super::run::manifest_difference;
use super::run::EnsembleReport;
use super::store::Manifest;
use super::summary::summarise;
use super::summary::RowBlocks;
use super::summary::BLOCK_BYTES;
use super::MANIFEST_JSON;
use super::SAMPLES_CSV;
use super::SUMMARY_JSON;
use crate::output::ensure_dir;
use crate::output::remove_if_exists;
use crate::output::write_atomic;
use anyhow::bail;
use anyhow::Context;
use anyhow::Result;
use std::fs::File;
use std::io::BufRead;
use std::io::BufReader;
use std::io::Write;
use std::path::Path;
use std::path::PathBuf;
use std::time::Instant;

/// `mudpen merge DIR... --out DIR`: combines the output directories of complete shards of one
/// ensemble (same scenario, seed and size; index ranges that tile 0..N, in any order) into
/// one directory whose `samples.csv`, `ensemble.json` and `summary.json` are byte-identical to
/// those of a single unsharded run. Nothing is written unless every input checks out.
pub fn merge_command(inputs: &[PathBuf], out: &Path) -> Result<EnsembleReport> {
    let t0 = Instant::now();
    if inputs.is_empty() {
        bail!("merge: no input directories");
    }
    let mut parts = Vec::new();
    for dir in inputs {
        let m = Manifest::read(dir).with_context(|| format!("merging {}", dir.display()))?;
        parts.push((dir.clone(), m));
    }
    parts.sort_by_key(|(_, m)| m.first_sample);
    let first = parts[0].1.clone();
    check_tiling(&parts)?;
    let out_abs = std::fs::canonicalize(out).ok();
    for (dir, _) in &parts {
        if out_abs.is_some() && std::fs::canonicalize(dir).ok() == out_abs {
            bail!("merge: --out {} is one of the inputs", out.display());
        }
    }
    let layout = first.layout();
    let header = layout.header();
    // check every shard completely before writing anything
    check_complete(&parts, &header)?;
    ensure_dir(out)?;
    remove_if_exists(&out.join(SUMMARY_JSON))?;
    let merged = Manifest {
        shard: None,
        first_sample: 0,
        end_sample: first.samples,
        ..first.clone()
    };
    concatenate(&parts, &header, out)?;
    write_atomic(&out.join(MANIFEST_JSON), &merged.bytes()?)?;
    let (summary, failed) = summarise(out)?;
    Ok(EnsembleReport {
        out: out.to_path_buf(),
        kind: merged.kind,
        samples: merged.samples,
        range: 0..merged.samples,
        resumed_rows: None,
        computed: 0,
        merged_shards: Some(parts.len()),
        failed,
        elapsed_s: t0.elapsed().as_secs_f64(),
        summary,
    })
}

/// The shards are of one ensemble (manifests equal but for the shard) and tile its samples
/// without gap or overlap; `parts` sorted by first sample.
fn check_tiling(parts: &[(PathBuf, Manifest)]) -> Result<()> {
    let first = &parts[0].1;
    let mut next = 0u64;
    for (dir, m) in parts {
        let same = m.kind == first.kind
            && m.seed == first.seed
            && m.samples == first.samples
            && m.fingerprint == first.fingerprint
            && m.columns == first.columns
            && m.title == first.title
            && m.context == first.context;
        if !same {
            bail!(
                "merging {}: not a shard of the same ensemble as {} ({})",
                dir.display(),
                parts[0].0.display(),
                // shards differ in their shard by design: compare the rest
                manifest_difference(
                    first,
                    &Manifest {
                        shard: first.shard,
                        ..m.clone()
                    }
                )
            );
        }
        if m.first_sample != next {
            bail!(
                "merging: the shards do not tile 0..{}: {} starts at sample {} but {} was \
                 expected (a missing or overlapping shard)",
                first.samples,
                dir.display(),
                m.first_sample,
                next
            );
        }
        next = m.end_sample;
    }
    if next != first.samples {
        bail!(
            "merging: the shards end at sample {next}, not at {}: a shard is missing",
            first.samples
        );
    }
    Ok(())
}

/// Every shard's samples.csv holds all of its rows.
fn check_complete(parts: &[(PathBuf, Manifest)], header: &str) -> Result<()> {
    for (dir, m) in parts {
        let blocks = RowBlocks::open(&dir.join(SAMPLES_CSV), header, m.first_sample, BLOCK_BYTES)
            .with_context(|| format!("merging {}", dir.display()))?;
        let (_, rows) = blocks
            .pass(|| (), |_, _| {})
            .with_context(|| format!("merging {}", dir.display()))?;
        if rows != m.end_sample - m.first_sample {
            bail!(
                "merging {}: {rows} of {} rows: the shard is incomplete; finish it with \
                 --resume",
                dir.display(),
                m.end_sample - m.first_sample
            );
        }
    }
    Ok(())
}

/// Writes `out`/samples.csv: the header, then each shard's rows in order, through a temporary
/// file renamed into place.
fn concatenate(parts: &[(PathBuf, Manifest)], header: &str, out: &Path) -> Result<()> {
    let mut tmp = tempfile::Builder::new()
        .prefix(".mudpen-")
        .suffix(".tmp")
        .tempfile_in(out)
        .with_context(|| format!("creating a temporary file in {}", out.display()))?;
    {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, tmp.as_file_mut());
        w.write_all(format!("{header}\n").as_bytes())?;
        for (dir, _) in parts {
            let mut r = BufReader::new(File::open(dir.join(SAMPLES_CSV))?);
            let mut first_line = String::new();
            r.read_line(&mut first_line)?;
            std::io::copy(&mut r, &mut w)?;
        }
        w.flush()?;
    }
    tmp.as_file().sync_all()?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))?;
    }
    tmp.persist(out.join(SAMPLES_CSV))
        .map_err(|e| e.error)
        .with_context(|| format!("writing {}", out.join(SAMPLES_CSV).display()))?;
    Ok(())
}
