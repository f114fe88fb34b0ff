//! `reachtab export TABLE --npy DIR`: one NumPy `.npy` file per section (the dtype and shape
//! of the section, row-major) and `table.json`, the table's `inspect --format json` report
//! with the file of each section, so that `numpy.load` and MATLAB's `.npy` readers open a
//! table without a parser of the format.

use crate::Outcome;
use anyhow::Context;
use ndarray::{ArrayViewD, IxDyn};
use reachtab_runtime::TableFile;
use reachtab_tables::{Dtype, SectionKind};
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// The table (.rtab), its checksum verified.
    table: PathBuf,
    /// The directory to write into (created if missing; files of the same names replaced).
    #[arg(long, value_name = "DIR")]
    npy: PathBuf,
}

/// Writes `bytes` to `path` through a temporary file beside it and a rename, so that a crash
/// leaves either the old file or the whole new one.
fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> anyhow::Result<()>) -> anyhow::Result<()> {
    let tmp = path.with_extension("npy.part");
    write(&tmp)?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

fn write_npy<T: ndarray_npy::WritableElement>(path: &Path, shape: &[usize], data: &[T]) -> anyhow::Result<()> {
    let view = ArrayViewD::from_shape(IxDyn(shape), data).context("section shape and length disagree")?;
    write_atomic(path, |tmp| ndarray_npy::write_npy(tmp, &view).with_context(|| format!("writing {}", tmp.display())))
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let file = match TableFile::open(&args.table) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {}: {}", args.table.display(), crate::chain(&e));
            return Ok(Outcome::BadInput);
        }
    };
    let table = file.table();
    std::fs::create_dir_all(&args.npy).with_context(|| format!("creating {}", args.npy.display()))?;
    let mut files = serde_json::Map::new();
    for info in table.sections() {
        if info.kind == SectionKind::Metadata {
            // Decoded into table.json's `metadata`.
            continue;
        }
        let section = table.section(info.kind).context("a listed section is missing")?;
        let shape: Vec<usize> = info.shape().iter().map(|&n| usize::try_from(n)).collect::<Result<_, _>>()?;
        let name = format!("{}.npy", info.kind.name());
        let path = args.npy.join(&name);
        match info.dtype {
            Dtype::F32 => write_npy(&path, &shape, section.as_f32().context("an f32 section")?)?,
            Dtype::F64 => write_npy(&path, &shape, section.as_f64().context("an f64 section")?)?,
            Dtype::U32 => write_npy(&path, &shape, section.as_u32().context("a u32 section")?)?,
            Dtype::U8 => write_npy(&path, &shape, section.bytes)?,
        }
        files.insert(info.kind.name().to_string(), json!(name));
    }
    let mut report = crate::inspect::report_value(&table, args.table.display().to_string())?;
    report["npy"] = serde_json::Value::Object(files);
    let json_path = args.npy.join("table.json");
    let text = serde_json::to_string_pretty(&report)? + "\n";
    let tmp = json_path.with_extension("json.part");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &json_path).with_context(|| format!("writing {}", json_path.display()))?;
    eprintln!(
        "exported {} sections of {} to {} (table.json: axes, scalars, parameters, metadata)",
        report["npy"].as_object().map_or(0, |m| m.len()),
        args.table.display(),
        args.npy.display()
    );
    Ok(Outcome::Success)
}
