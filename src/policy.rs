//! A learned policy run inside telerun, without Python: the multilayer perceptron of a
//! stable-baselines3 SAC actor (the thesis's balance agent, 3.5), read from a safetensors
//! file, acting deterministically (tanh of the mean).
//!
//! # File format: `telerun.policy/1`
//! A [safetensors](https://huggingface.co/docs/safetensors) file: every framework of the
//! ecosystem reads it (PyTorch, numpy, JAX), it holds nothing executable (unlike a pickle), and
//! an MLP's weights are all a deterministic SAC actor is, so a graph format (ONNX) and its
//! runtime would add a large dependency for nothing. Tensors, all `F32`:
//! - `layers.{i}.weight` `[out, in]` and `layers.{i}.bias` `[out]`, i = 0, 1, …, n − 1, in the
//!   order they are applied (PyTorch's `nn.Linear` layout);
//! - every layer but the last is followed by ReLU, the last by tanh: the action in [−1, 1].
//!
//! Metadata (the file's `__metadata__`, strings): `format` = `telerun.policy/1` (required),
//! `env` (the Gymnasium id it was trained on), and free text the trainer adds (`command`,
//! `seed`, `timesteps`, `wall_time_s`). [`Policy::act`] allocates nothing: the layer buffers are
//! made once, when the file is read.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};
use safetensors::{Dtype, SafeTensors};

/// The `format` metadata value this module reads.
pub const FORMAT: &str = "telerun.policy/1";

/// Why a policy file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The file is not safetensors.
    #[error("{path}: not a safetensors file: {message}")]
    Safetensors {
        /// The file.
        path: PathBuf,
        /// What the reader said.
        message: String,
    },
    /// The file's metadata has no `format` = `telerun.policy/1`.
    #[error("{path}: metadata `format` is {found:?}, expected \"{FORMAT}\"")]
    Format {
        /// The file.
        path: PathBuf,
        /// What it says, if anything.
        found: Option<String>,
    },
    /// A layer's tensor is missing, not F32, or of a shape that does not chain.
    #[error("{path}: tensor `{tensor}`: {message}")]
    Tensor {
        /// The file.
        path: PathBuf,
        /// Which tensor.
        tensor: String,
        /// What is wrong.
        message: String,
    },
    /// An observation of the wrong size was given.
    #[error("an observation of {got} values; the policy takes {expected}")]
    Observation {
        /// Values given.
        got: usize,
        /// Values expected.
        expected: usize,
    },
}

/// One `nn.Linear`: y = W x + b.
#[derive(Debug, Clone)]
struct Layer {
    weight: DMatrix<f32>,
    bias: DVector<f32>,
    /// Its output, reused.
    out: DVector<f32>,
}

/// A deterministic MLP policy (`telerun.policy/1`).
#[derive(Debug, Clone)]
pub struct Policy {
    layers: Vec<Layer>,
    /// The observation in f32, reused.
    input: DVector<f32>,
    metadata: HashMap<String, String>,
}

impl Policy {
    /// Reads the policy at `path`.
    pub fn open(path: &Path) -> Result<Self, PolicyError> {
        let bytes = std::fs::read(path).map_err(|source| PolicyError::Io {
            path: path.into(),
            source,
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// Reads a policy from the bytes of a file; `path` names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, PolicyError> {
        let bad = |e: safetensors::SafeTensorError| PolicyError::Safetensors {
            path: path.into(),
            message: e.to_string(),
        };
        let (_, header) = SafeTensors::read_metadata(bytes).map_err(bad)?;
        let metadata: HashMap<String, String> = header
            .metadata()
            .as_ref()
            .map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
            .unwrap_or_default();
        let found = metadata.get("format").cloned();
        if found.as_deref() != Some(FORMAT) {
            return Err(PolicyError::Format {
                path: path.into(),
                found,
            });
        }
        let tensors = SafeTensors::deserialize(bytes).map_err(bad)?;
        let tensor_error = |tensor: &str, message: String| PolicyError::Tensor {
            path: path.into(),
            tensor: tensor.into(),
            message,
        };
        let read = |name: &str, dims: usize| -> Result<(Vec<usize>, Vec<f32>), PolicyError> {
            let view = tensors
                .tensor(name)
                .map_err(|e| tensor_error(name, e.to_string()))?;
            if view.dtype() != Dtype::F32 {
                return Err(tensor_error(
                    name,
                    format!("{:?}, expected F32", view.dtype()),
                ));
            }
            if view.shape().len() != dims {
                return Err(tensor_error(
                    name,
                    format!("shape {:?}, expected {dims} dimensions", view.shape()),
                ));
            }
            let values = view
                .data()
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            Ok((view.shape().to_vec(), values))
        };
        let mut layers: Vec<Layer> = Vec::new();
        while tensors
            .names()
            .contains(&format!("layers.{}.weight", layers.len()).as_str())
        {
            let i = layers.len();
            let weight_name = format!("layers.{i}.weight");
            let bias_name = format!("layers.{i}.bias");
            let (shape, w) = read(&weight_name, 2)?;
            let (bias_shape, b) = read(&bias_name, 1)?;
            let (rows, cols) = (shape[0], shape[1]);
            if rows == 0 || cols == 0 {
                return Err(tensor_error(
                    &weight_name,
                    format!("shape {shape:?} is empty"),
                ));
            }
            if bias_shape[0] != rows {
                return Err(tensor_error(
                    &bias_name,
                    format!("{} values for a layer of {rows} outputs", bias_shape[0]),
                ));
            }
            if let Some(previous) = layers.last() {
                if previous.out.len() != cols {
                    return Err(tensor_error(
                        &weight_name,
                        format!(
                            "takes {cols} inputs, the layer before gives {}",
                            previous.out.len()
                        ),
                    ));
                }
            }
            layers.push(Layer {
                // PyTorch's [out, in] is row-major.
                weight: DMatrix::from_row_slice(rows, cols, &w),
                bias: DVector::from_vec(b),
                out: DVector::zeros(rows),
            });
        }
        let Some(first) = layers.first() else {
            return Err(tensor_error("layers.0.weight", "missing".into()));
        };
        let input = DVector::zeros(first.weight.ncols());
        Ok(Self {
            layers,
            input,
            metadata,
        })
    }

    /// Values in an observation.
    pub fn observation_size(&self) -> usize {
        self.input.len()
    }

    /// Values in an action.
    pub fn action_size(&self) -> usize {
        self.layers.last().map_or(0, |l| l.out.len())
    }

    /// The file's metadata.
    pub fn metadata(&self) -> &HashMap<String, String> {
        &self.metadata
    }

    /// The action for `observation` into `action` (each in [−1, 1]); allocates nothing.
    pub fn act(&mut self, observation: &[f64], action: &mut [f64]) -> Result<(), PolicyError> {
        if observation.len() != self.input.len() {
            return Err(PolicyError::Observation {
                got: observation.len(),
                expected: self.input.len(),
            });
        }
        for (x, &o) in self.input.iter_mut().zip(observation) {
            *x = o as f32;
        }
        let last = self.layers.len() - 1;
        for i in 0..self.layers.len() {
            let (before, rest) = self.layers.split_at_mut(i);
            let layer = &mut rest[0];
            let x = before.last().map_or(&self.input, |l| &l.out);
            layer.out.copy_from(&layer.bias);
            layer.out.gemv(1.0, &layer.weight, x, 1.0);
            if i < last {
                layer.out.apply(|v| *v = v.max(0.0));
            }
        }
        for (a, &y) in action.iter_mut().zip(self.layers[last].out.iter()) {
            *a = f64::from(y.tanh());
        }
        Ok(())
    }
}
