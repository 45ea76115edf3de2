//! What a training run leaves on disk: the checkpoint (model, Adam moments and progress in
//! one safetensors file, for an exact resume), the per-epoch CSV log, and where both go
//! beside a model output.

use super::adam::AdamState;
use super::trainer::{EpochLog, TrainConfig, TrainState};
use crate::net::{Config, Model};
use crate::{Error, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Writes model, Adam moments and progress into one safetensors file, atomically.
pub fn save_checkpoint(state: &TrainState, path: &Path) -> Result<()> {
    use safetensors::{tensor::TensorView, Dtype};
    let mut named: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    let shapes: BTreeMap<String, Vec<usize>> =
        state.model.config.tensor_specs().into_iter().collect();
    for (prefix, map) in [
        ("", state.model.tensors()),
        ("adam.m.", &state.adam.m),
        ("adam.v.", &state.adam.v),
    ] {
        for (k, v) in map {
            named.push((
                format!("{prefix}{k}"),
                shapes[k].clone(),
                bytemuck::cast_slice(v).to_vec(),
            ));
        }
    }
    let views: Vec<(String, TensorView)> = named
        .iter()
        .map(|(n, s, b)| {
            (
                n.clone(),
                TensorView::new(Dtype::F32, s.clone(), b).expect("shapes match"),
            )
        })
        .collect();
    let mut meta = std::collections::HashMap::new();
    meta.insert(
        "fcl_config".into(),
        serde_json::to_string(&state.model.config).unwrap(),
    );
    meta.insert(
        "fcl_train".into(),
        serde_json::to_string(&state.train).unwrap(),
    );
    meta.insert("fcl_progress".into(), serde_json::json!({ "stage": state.stage, "epoch": state.epoch, "adam_step": state.adam.step }).to_string());
    let bytes = safetensors::serialize(views, Some(meta))
        .map_err(|e| Error::Invalid(format!("checkpoint: {e}")))?;
    crate::io::write_atomic(path, &bytes)
}

/// Reads a checkpoint written by [`save_checkpoint`].
pub fn load_checkpoint(path: &Path) -> Result<TrainState> {
    use safetensors::SafeTensors;
    let bytes = crate::io::read_file(path)?;
    let bad = |m: String| {
        Error::Format(format!(
            "{}: not a training checkpoint: {m}",
            path.display()
        ))
    };
    let (_, meta) = SafeTensors::read_metadata(&bytes).map_err(|e| bad(e.to_string()))?;
    let meta = meta
        .metadata()
        .clone()
        .ok_or_else(|| bad("no metadata".into()))?;
    let get = |k: &str| meta.get(k).cloned().ok_or_else(|| bad(format!("no '{k}'")));
    let config: Config =
        serde_json::from_str(&get("fcl_config")?).map_err(|e| bad(e.to_string()))?;
    let train: TrainConfig =
        serde_json::from_str(&get("fcl_train")?).map_err(|e| bad(e.to_string()))?;
    let progress: serde_json::Value =
        serde_json::from_str(&get("fcl_progress")?).map_err(|e| bad(e.to_string()))?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| bad(e.to_string()))?;
    let read = |name: &str| -> Result<Vec<f32>> {
        let t = st.tensor(name).map_err(|e| bad(format!("{name}: {e}")))?;
        Ok(t.data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect())
    };
    let mut given = BTreeMap::new();
    let mut adam = AdamState::default();
    for (name, shape) in config.tensor_specs() {
        given.insert(name.clone(), (shape, read(&name)?));
        adam.m
            .insert(name.clone(), read(&format!("adam.m.{name}"))?);
        adam.v
            .insert(name.clone(), read(&format!("adam.v.{name}"))?);
    }
    adam.step = progress["adam_step"].as_u64().unwrap_or(0);
    Ok(TrainState {
        model: Model::from_tensors(config, given)?,
        adam,
        stage: progress["stage"].as_u64().unwrap_or(0) as usize,
        epoch: progress["epoch"].as_u64().unwrap_or(0) as usize,
        train,
    })
}

/// A CSV header and row writer for [`EpochLog`]s.
pub fn csv_row(l: &EpochLog) -> String {
    format!(
        "{},{},{},{:.6},{:.6},{:.6},{:.6},{:.4},{:.1}",
        l.stage,
        l.epoch,
        l.lr,
        l.losses.mn,
        l.losses.cls,
        l.losses.normal,
        l.losses.total,
        l.val_e_a,
        l.samples_per_s
    )
}

/// The CSV header matching [`csv_row`].
pub const CSV_HEADER: &str =
    "stage,epoch,lr,loss_mn,loss_cls,loss_normal,loss_total,val_e_a_deg,samples_per_s";

/// Paths beside a model output: `<stem>.ckpt.safetensors` and `<stem>.csv`.
pub fn side_paths(out: &Path) -> (PathBuf, PathBuf) {
    let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("model");
    (
        out.with_file_name(format!("{stem}.ckpt.safetensors")),
        out.with_file_name(format!("{stem}.csv")),
    )
}
