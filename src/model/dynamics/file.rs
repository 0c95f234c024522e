//! A [`NeuralModel`]'s file: weights and embeddings as safetensors, the configuration and the
//! normaliser as JSON metadata, written atomically.

use std::collections::HashMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{ModelConfig, NeuralModel};
use crate::model::{ModelError, Normalizer};
use crate::nn::tensors;

/// What a model file records besides the weights.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ModelMeta {
    format: u32,
    state_dim: usize,
    action_dim: usize,
    n_tasks: usize,
    config: ModelConfig,
    normalizer: Normalizer,
}

const FORMAT: u32 = 1;
const META_KEY: &str = "mac-rl.model";

impl NeuralModel {
    /// Saves weights, embeddings, normaliser and configuration to one safetensors file,
    /// atomically (written beside the target, then renamed).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let file_err = |m: String| ModelError::File {
            path: path.display().to_string(),
            message: m,
        };
        let mut named = self.net.named_tensors("net");
        if let Some(e) = &self.embeddings {
            named.push((
                "embeddings".into(),
                vec![self.n_tasks, self.config.embedding_dim],
                e.clone(),
            ));
        }
        let meta = ModelMeta {
            format: FORMAT,
            state_dim: self.state_dim,
            action_dim: self.action_dim,
            n_tasks: self.n_tasks,
            config: self.config.clone(),
            normalizer: self.normalizer.clone(),
        };
        let json = serde_json::to_string(&meta).map_err(|e| file_err(e.to_string()))?;
        let info = HashMap::from([(META_KEY.to_string(), json)]);
        let bytes = tensors::serialize(&named, Some(info)).map_err(|e| file_err(e.to_string()))?;
        crate::data::write_atomic(path, &bytes).map_err(|e| file_err(e.to_string()))
    }

    /// Loads a model written by [`NeuralModel::save`]; a truncated, foreign or inconsistent
    /// file is an error that names the file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let file_err = |m: String| ModelError::File {
            path: path.display().to_string(),
            message: m,
        };
        let bytes = std::fs::read(path).map_err(|e| file_err(e.to_string()))?;
        let st_meta = tensors::metadata(&bytes).map_err(|e| file_err(e.to_string()))?;
        let json = st_meta
            .as_ref()
            .and_then(|m| m.get(META_KEY))
            .ok_or_else(|| file_err("no mac-rl model metadata (not a model file?)".into()))?;
        let meta: ModelMeta =
            serde_json::from_str(json).map_err(|e| file_err(format!("bad metadata: {e}")))?;
        if meta.format != FORMAT {
            return Err(file_err(format!(
                "format {} but this build reads {FORMAT}",
                meta.format
            )));
        }
        let mut map =
            tensors::deserialize(&bytes).map_err(|e| file_err(format!("corrupt tensors: {e}")))?;
        let mut model = Self::new(meta.state_dim, meta.action_dim, meta.n_tasks, meta.config)?;
        model.normalizer = meta.normalizer;
        model
            .net
            .load_named(&mut map, "net")
            .map_err(|e| file_err(e.to_string()))?;
        if model.embeddings.is_some() {
            let shape = [model.n_tasks, model.config.embedding_dim];
            let e = tensors::take(&mut map, "embeddings", &shape)
                .map_err(|e| file_err(e.to_string()))?;
            model.embeddings = Some(e);
        }
        Ok(model)
    }
}
