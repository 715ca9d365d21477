//! `multifrac drive`: one material point through a piecewise-linear history (calibration).
use crate::choices::PlaneChoice;
use crate::config::RawMaterial;
use crate::input::{BadInput, Source};
use multifrac::material::drive::{drive_bulk, drive_cohesive, write_bulk_csv, write_cohesive_csv, History};
use multifrac::material::Material;
use multifrac::voigt::Plane;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDrive {
    dt: f64,
    #[serde(default)]
    plane: PlaneChoice,
    material: RawMaterial,
    history: BTreeMap<String, Vec<f64>>,
}

/// The CSV of the history of the drive config `path` (the API's [`crate::api::drive`]).
pub(crate) fn drive_csv(path: &Path) -> Result<String, BadInput> {
    let src = Source::read(path)?;
    crate::schema::check_drive(&src)?;
    let raw: RawDrive = src.parse()?;
    let plane = Plane::from(raw.plane);
    let material = raw.material.build(&src, "material")?;
    let time = raw.history.get("time").cloned().ok_or_else(|| src.error("history", "time", "missing: expected the breakpoint times"))?;
    let columns: &[&str] = match material {
        Material::Bulk(_) => &["eps_xx", "eps_yy", "gamma_xy"],
        Material::Cohesive(_) => &["delta_n", "delta_t"],
    };
    for key in raw.history.keys() {
        if key != "time" && !columns.contains(&key.as_str()) {
            return Err(src.error("history", key, format!("unknown column for this law: expected time, {}", columns.join(", "))));
        }
    }
    let zeros = vec![0.0; time.len()];
    let cols: Vec<(&str, &[f64])> = columns.iter().map(|k| (*k, raw.history.get(*k).map(|v| v.as_slice()).unwrap_or(&zeros))).collect();
    let hist = History::from_columns(time, &cols).map_err(|e| src.error("history", "", e))?;
    let mut buf = Vec::new();
    let written = match &material {
        Material::Bulk(law) => write_bulk_csv(&drive_bulk(law, plane, &hist, raw.dt).map_err(|e| src.error("", "dt", e))?, &mut buf),
        Material::Cohesive(law) => write_cohesive_csv(&drive_cohesive(law, &hist, raw.dt).map_err(|e| src.error("", "dt", e))?, &mut buf),
    };
    written.expect("writing to memory cannot fail");
    Ok(String::from_utf8(buf).expect("the CSV writers write UTF-8"))
}
