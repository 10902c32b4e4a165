//! Recordings as one LeRobot v3 dataset (`codebase_version` `v3.0`, LeRobot 0.4 and later),
//! an episode per recording, written with arrow-rs and its parquet writer:
//!
//! ```text
//! DATASET/meta/info.json                          fps, features (dtype, shape, names), paths
//! DATASET/meta/stats.json                         min, max, mean, std, count, q01…q99 per feature
//! DATASET/meta/tasks.parquet                      task_index, the task text as pandas' index
//! DATASET/meta/episodes/chunk-000/file-000.parquet  one row per episode: length, rows, file
//! DATASET/data/chunk-000/file-000.parquet         one row per frame, every episode
//! ```
//!
//! Features, all `float64` so that every value is the recording's own (LeRobot's default
//! `float32` would round them): `observation.state` (per joint the motor and link angles and
//! rates `q_a_j`, `qd_a_j`, `q_u_j`, `qd_u_j`, then the base `base_x` … `gamma_rate`, named by
//! the recording's columns), `action` (the joint targets `q_da_j`),
//! `observation.device.position` (`dev<d>_x,y,z`, m) and `observation.device.force` (the force
//! sent, `dev<d>_fx,fy,fz`, N); then LeRobot's own `timestamp` (`float32`, s from the episode's
//! start), `frame_index`, `episode_index`, `index` and `task_index` (`int64`).
//!
//! Resampling: frame k of an episode is at k / fps after its first row and holds the last
//! loop sample at or before that time (no interpolation: every value in the dataset is one
//! the loop had); an episode has ⌊duration · fps⌋ + 1 frames. The tasks file carries the
//! pandas metadata that makes the task text the index, as pandas writes it
//! (`__index_level_0__`), which both LeRobot and rerun read. Per-episode statistics are not
//! written (LeRobot drops them on load); the dataset's are.
//!
//! Read back ([`read_episode`], what `telerun fit DATASET --episode N` fits): an episode's
//! `float64` or `float32` vector features with names, as columns so named, and `t` =
//! `frame_index` / fps: any v3 dataset's (whose channels to fit are then its own names).

use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{ListBuilder, StringBuilder};
use arrow_array::cast::AsArray;
use arrow_array::types::{Float32Type, Float64Type, Int64Type};
use arrow_array::{
    Array, ArrayRef, FixedSizeListArray, Float32Array, Float64Array, Int64Array, RecordBatch,
    StringArray,
};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;
use serde_json::{json, Value};

use super::{Recording, Rows};
use crate::table::ReadError;

/// The data files' path template (LeRobot's).
pub const DATA_PATH: &str = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet";

/// Why a dataset could not be written.
#[derive(Debug, thiserror::Error)]
pub enum LerobotError {
    /// The frame rate is not positive or higher than a recording's loop rate.
    #[error("--fps {fps}: must be positive and at most the loop rate ({rate_hz} Hz)")]
    Fps {
        /// The rate asked for.
        fps: f64,
        /// The lowest loop rate among the recordings.
        rate_hz: f64,
    },
    /// The recordings are of different robots or device counts.
    #[error("{path}: its columns differ from the first recording's; one dataset holds one robot", path = path.display())]
    Mixed {
        /// The recording that differs.
        path: std::path::PathBuf,
    },
    /// A recording lacks a column a feature needs.
    #[error("{path}: no column `{column}`", path = path.display())]
    MissingColumn {
        /// The recording.
        path: std::path::PathBuf,
        /// The column.
        column: String,
    },
    /// The dataset folder exists and overwriting was not asked for.
    #[error("LeRobot dataset")]
    Exists(#[from] crate::overwrite::Exists),
    /// A file could not be written.
    #[error("{path}: {error}", path = path.display())]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        error: String,
    },
}

/// The dataset's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Frames per second.
    pub fps: f64,
    /// The task of every episode.
    pub task: String,
}

/// A feature: its key and the recording columns it holds.
struct Feature {
    key: &'static str,
    columns: Vec<String>,
}

/// The features of recordings with these columns (the module doc's list).
fn features(columns: &[String]) -> Vec<Feature> {
    let shape = crate::recording::shape(columns);
    let (joints, devices) = (shape.joints, shape.devices);
    let mut state = Vec::new();
    for j in 1..=joints {
        for s in ["q_a", "qd_a", "q_u", "qd_u"] {
            state.push(format!("{s}_{j}"));
        }
    }
    state.extend(crate::recording::BASE.map(String::from));
    if shape.spatial {
        state.extend(crate::recording::SPATIAL.map(String::from));
    }
    let device = |s: &str| -> Vec<String> {
        (0..devices)
            .flat_map(|d| ["x", "y", "z"].map(|a| format!("dev{d}_{s}{a}")))
            .collect()
    };
    // A robot no device drives (the quadruped replaying a CPG gait) has no device features:
    // an empty one is no feature (and parquet cannot hold a list of width 0).
    let features = vec![
        Feature {
            key: "observation.state",
            columns: state,
        },
        Feature {
            key: "action",
            columns: (1..=joints).map(|j| format!("q_da_{j}")).collect(),
        },
        Feature {
            key: "observation.device.position",
            columns: device(""),
        },
        Feature {
            key: "observation.device.force",
            columns: device("f"),
        },
    ];
    features
        .into_iter()
        .filter(|f| !f.columns.is_empty())
        .collect()
}

/// The rows of `recording` at `fps`: frame k holds the last row at or before t0 + k / fps.
pub fn resample(t: &[f64], fps: f64) -> Vec<usize> {
    let Some((&t0, &end)) = t.first().zip(t.last()) else {
        return Vec::new();
    };
    // Loop times are sums of periods: allow them some rounding against k / fps (a millionth
    // of a frame in the count, a nanosecond in the times).
    let frames = ((end - t0) * fps + 1e-6).floor() as usize + 1;
    let mut row = 0;
    (0..frames)
        .map(|k| {
            let at = t0 + k as f64 / fps + 1e-9;
            while row + 1 < t.len() && t[row + 1] <= at {
                row += 1;
            }
            row
        })
        .collect()
}

/// Statistics of one feature over every frame, per dimension: LeRobot's keys.
fn stats(values: &[Vec<f64>]) -> Value {
    let dims = values.first().map_or(0, Vec::len);
    let n = values.len() as f64;
    let mut per_dim: Vec<[f64; 9]> = Vec::with_capacity(dims);
    for i in 0..dims {
        let c: Vec<f64> = values.iter().map(|v| v[i]).collect();
        let mean = c.iter().sum::<f64>() / n;
        let std = (c.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        let q = |p| quantile(&c, p);
        let min = c.iter().copied().fold(f64::INFINITY, f64::min);
        let max = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        per_dim.push([
            min,
            max,
            mean,
            std,
            q(0.01),
            q(0.1),
            q(0.5),
            q(0.9),
            q(0.99),
        ]);
    }
    let mut out = serde_json::Map::new();
    let keys = [
        "min", "max", "mean", "std", "q01", "q10", "q50", "q90", "q99",
    ];
    for (k, key) in keys.iter().enumerate() {
        out.insert(
            (*key).into(),
            per_dim.iter().map(|d| d[k]).collect::<Vec<_>>().into(),
        );
    }
    out.insert("count".into(), json!([values.len()]));
    Value::Object(out)
}

/// The `q` quantile of `values`, linear between order statistics (numpy's default).
fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let at = q * (v.len() - 1) as f64;
    let (lo, hi) = (at.floor() as usize, at.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (at - lo as f64)
}

impl Dataset {
    /// Writes `recordings` (one episode each, in order) as the dataset `dir`; the files
    /// written.
    pub fn write(
        &self,
        recordings: &[Recording],
        dir: &Path,
        force: bool,
    ) -> Result<Vec<PathBuf>, LerobotError> {
        let Some(first) = recordings.first() else {
            return Ok(Vec::new());
        };
        let rate_hz = recordings
            .iter()
            .map(|r| r.metadata.rate_hz)
            .fold(f64::INFINITY, f64::min);
        if !(self.fps > 0.0 && self.fps <= rate_hz) {
            return Err(LerobotError::Fps {
                fps: self.fps,
                rate_hz,
            });
        }
        if let Some(r) = recordings
            .iter()
            .find(|r| r.metadata.columns != first.metadata.columns)
        {
            return Err(LerobotError::Mixed {
                path: r.path.to_path_buf(),
            });
        }
        if dir.join("meta").exists() {
            if !force {
                return Err(crate::overwrite::Exists {
                    path: dir.to_path_buf(),
                }
                .into());
            }
            // A dataset's files are all read (data/*/*.parquet): none of the old may stay.
            for part in ["meta", "data"] {
                let old = dir.join(part);
                if old.exists() {
                    std::fs::remove_dir_all(&old).map_err(|e| bad(&old, e))?;
                }
            }
        }
        let features = features(&first.metadata.columns);
        let index = |column: &String| {
            first
                .metadata
                .columns
                .iter()
                .position(|c| c == column)
                .ok_or_else(|| LerobotError::MissingColumn {
                    path: first.path.to_path_buf(),
                    column: column.clone(),
                })
        };
        let places: Vec<Vec<usize>> = features
            .iter()
            .map(|f| f.columns.iter().map(index).collect())
            .collect::<Result<_, _>>()?;

        // Every frame of every episode, in order.
        let mut values: Vec<Vec<Vec<f64>>> = vec![Vec::new(); features.len()];
        let (mut timestamp, mut frame, mut episode) = (Vec::new(), Vec::new(), Vec::new());
        let mut episodes = Vec::new();
        for (e, r) in recordings.iter().enumerate() {
            let t: Vec<f64> = r.rows.iter().map(|row| row[0]).collect();
            let rows = resample(&t, self.fps);
            let from = frame.len();
            for (k, &row) in rows.iter().enumerate() {
                for (v, p) in values.iter_mut().zip(&places) {
                    v.push(p.iter().map(|&i| r.rows[row][i]).collect());
                }
                timestamp.push((k as f64 / self.fps) as f32);
                frame.push(k as i64);
                episode.push(e as i64);
            }
            episodes.push((from, frame.len()));
        }
        let total = frame.len();
        let mut written = Vec::new();
        let write = |path: PathBuf, batch: RecordBatch, written: &mut Vec<PathBuf>| {
            write_parquet(&dir.join(&path), &batch)?;
            written.push(dir.join(path));
            Ok::<_, LerobotError>(())
        };

        // The frames.
        let mut fields = Vec::new();
        let mut arrays: Vec<ArrayRef> = Vec::new();
        for (f, v) in features.iter().zip(&values) {
            let item = Arc::new(Field::new("item", DataType::Float64, true));
            let flat = Float64Array::from(v.iter().flatten().copied().collect::<Vec<_>>());
            let n = f.columns.len() as i32;
            let list = FixedSizeListArray::try_new(item.clone(), n, Arc::new(flat), None)
                .map_err(|e| bad(dir, e))?;
            fields.push(Field::new(f.key, DataType::FixedSizeList(item, n), true));
            arrays.push(Arc::new(list));
        }
        let ints =
            |name: &str, v: Vec<i64>, fields: &mut Vec<Field>, arrays: &mut Vec<ArrayRef>| {
                fields.push(Field::new(name, DataType::Int64, true));
                arrays.push(Arc::new(Int64Array::from(v)));
            };
        fields.push(Field::new("timestamp", DataType::Float32, true));
        arrays.push(Arc::new(Float32Array::from(timestamp.clone())));
        ints("frame_index", frame.clone(), &mut fields, &mut arrays);
        ints("episode_index", episode.clone(), &mut fields, &mut arrays);
        ints(
            "index",
            (0..total as i64).collect(),
            &mut fields,
            &mut arrays,
        );
        ints("task_index", vec![0; total], &mut fields, &mut arrays);
        let batch =
            RecordBatch::try_new(Arc::new(Schema::new(fields)), arrays).map_err(|e| bad(dir, e))?;
        let data = PathBuf::from("data/chunk-000/file-000.parquet");
        write(data, batch, &mut written)?;

        // The tasks, with the task text as pandas' index.
        let pandas = json!({
            "index_columns": ["__index_level_0__"],
            "column_indexes": [{"name": null, "field_name": null, "pandas_type": "unicode",
                                "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
            "columns": [
                {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                 "numpy_type": "int64", "metadata": null},
                {"name": null, "field_name": "__index_level_0__", "pandas_type": "unicode",
                 "numpy_type": "object", "metadata": null}],
            "creator": {"library": "telerun", "version": env!("CARGO_PKG_VERSION")},
            "pandas_version": "2.2.3",
        });
        let schema = Schema::new_with_metadata(
            vec![
                Field::new("task_index", DataType::Int64, true),
                Field::new("__index_level_0__", DataType::Utf8, true),
            ],
            HashMap::from([("pandas".to_string(), pandas.to_string())]),
        );
        let tasks = RecordBatch::try_new(
            Arc::new(schema),
            vec![
                Arc::new(Int64Array::from(vec![0])),
                Arc::new(StringArray::from(vec![self.task.as_str()])),
            ],
        )
        .map_err(|e| bad(dir, e))?;
        write("meta/tasks.parquet".into(), tasks, &mut written)?;

        // The episodes.
        let mut task_lists = ListBuilder::new(StringBuilder::new());
        for _ in &episodes {
            task_lists.values().append_value(&self.task);
            task_lists.append(true);
        }
        let n = episodes.len();
        let column = |f: &dyn Fn(usize, (usize, usize)) -> i64| -> ArrayRef {
            Arc::new(Int64Array::from(
                episodes
                    .iter()
                    .enumerate()
                    .map(|(e, r)| f(e, *r))
                    .collect::<Vec<_>>(),
            ))
        };
        let tasks_list: ArrayRef = Arc::new(task_lists.finish());
        let columns: Vec<(&str, ArrayRef)> = vec![
            ("episode_index", column(&|e, _| e as i64)),
            ("tasks", tasks_list),
            ("length", column(&|_, (a, b)| (b - a) as i64)),
            ("data/chunk_index", column(&|_, _| 0)),
            ("data/file_index", column(&|_, _| 0)),
            ("dataset_from_index", column(&|_, (a, _)| a as i64)),
            ("dataset_to_index", column(&|_, (_, b)| b as i64)),
            ("meta/episodes/chunk_index", column(&|_, _| 0)),
            ("meta/episodes/file_index", column(&|_, _| 0)),
        ];
        let schema = Schema::new(
            columns
                .iter()
                .map(|(name, a)| Field::new(*name, a.data_type().clone(), true))
                .collect::<Vec<_>>(),
        );
        let batch =
            RecordBatch::try_new(Arc::new(schema), columns.into_iter().map(|c| c.1).collect())
                .map_err(|e| bad(dir, e))?;
        write(
            "meta/episodes/chunk-000/file-000.parquet".into(),
            batch,
            &mut written,
        )?;

        // info.json and stats.json.
        let vector = |f: &Feature| json!({"dtype": "float64", "shape": [f.columns.len()], "names": f.columns});
        let scalar = |dtype: &str| json!({"dtype": dtype, "shape": [1], "names": null});
        let mut feature_info = serde_json::Map::new();
        for f in &features {
            feature_info.insert(f.key.into(), vector(f));
        }
        feature_info.insert("timestamp".into(), scalar("float32"));
        for k in ["frame_index", "episode_index", "index", "task_index"] {
            feature_info.insert(k.into(), scalar("int64"));
        }
        let info = json!({
            "codebase_version": "v3.0",
            "robot_type": first.metadata.robot,
            "total_episodes": n,
            "total_frames": total,
            "total_tasks": 1,
            "chunks_size": 1000,
            "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 200,
            // LeRobot's own datasets give an integer rate.
            "fps": if self.fps.fract() == 0.0 { json!(self.fps as u64) } else { json!(self.fps) },
            "splits": {"train": format!("0:{n}")},
            "data_path": DATA_PATH,
            "video_path": null,
            "features": feature_info,
        });
        let mut stat = serde_json::Map::new();
        for (f, v) in features.iter().zip(&values) {
            stat.insert(f.key.into(), stats(v));
        }
        let scalars = |v: &[f64]| v.iter().map(|x| vec![*x]).collect::<Vec<_>>();
        let as_f64 = |v: &[i64]| v.iter().map(|x| *x as f64).collect::<Vec<_>>();
        let timestamps: Vec<f64> = timestamp.iter().map(|t| f64::from(*t)).collect();
        stat.insert("timestamp".into(), stats(&scalars(&timestamps)));
        stat.insert("frame_index".into(), stats(&scalars(&as_f64(&frame))));
        stat.insert("episode_index".into(), stats(&scalars(&as_f64(&episode))));
        let index: Vec<f64> = (0..total).map(|i| i as f64).collect();
        stat.insert("index".into(), stats(&scalars(&index)));
        stat.insert("task_index".into(), stats(&scalars(&vec![0.0; total])));
        for (name, value) in [
            ("meta/info.json", info),
            ("meta/stats.json", Value::Object(stat)),
        ] {
            let path = dir.join(name);
            let text = serde_json::to_string_pretty(&value).map_err(|e| bad(&path, e))?;
            std::fs::write(&path, text + "\n").map_err(|e| bad(&path, e))?;
            written.push(path);
        }
        Ok(written)
    }
}

/// A write error on `path`.
fn bad(path: &Path, error: impl std::fmt::Display) -> LerobotError {
    LerobotError::Write {
        path: path.to_path_buf(),
        error: error.to_string(),
    }
}

/// Writes `batch` as the zstd-compressed parquet file `path` (its folder made).
fn write_parquet(path: &Path, batch: &RecordBatch) -> Result<(), LerobotError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| bad(dir, e))?;
    }
    let file = File::create(path).map_err(|e| bad(path, e))?;
    let properties = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::default()))
        .build();
    let mut writer =
        ArrowWriter::try_new(file, batch.schema(), Some(properties)).map_err(|e| bad(path, e))?;
    writer.write(batch).map_err(|e| bad(path, e))?;
    writer.close().map_err(|e| bad(path, e))?;
    Ok(())
}

/// Episode `episode` of the LeRobot v3 dataset `dir`: every `float64` vector feature with
/// names, one column per name, and `t` = frame_index / fps.
pub fn read_episode(dir: &Path, episode: usize) -> Result<Rows, ReadError> {
    let bad = |message: String| ReadError::Format {
        path: dir.to_path_buf(),
        message,
    };
    let info_path = dir.join("meta/info.json");
    let text = std::fs::read_to_string(&info_path).map_err(|error| ReadError::Io {
        path: info_path.clone(),
        error,
    })?;
    let info: Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("meta/info.json: {e}")))?;
    let fps = info["fps"]
        .as_f64()
        .filter(|f| f.is_finite() && *f > 0.0)
        .ok_or_else(|| bad("meta/info.json has no positive fps".into()))?;
    let features: Vec<(String, Vec<String>)> = info["features"]
        .as_object()
        .ok_or_else(|| bad("meta/info.json has no features".into()))?
        .iter()
        .filter(|(_, f)| {
            f["dtype"] == "float64" && f["shape"].as_array().is_some_and(|s| s.len() == 1)
        })
        .filter_map(|(key, f)| {
            let names = f["names"]
                .as_array()?
                .iter()
                .map(|n| n.as_str().map(String::from));
            Some((key.clone(), names.collect::<Option<Vec<_>>>()?))
        })
        .collect();
    let mut columns = vec!["t".to_string()];
    columns.extend(features.iter().flat_map(|(_, n)| n.iter().cloned()));
    let mut rows = Vec::new();
    let data = dir.join("data");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&data)
        .map_err(|error| ReadError::Io {
            path: data.clone(),
            error,
        })?
        .filter_map(Result::ok)
        .flat_map(|chunk| std::fs::read_dir(chunk.path()).into_iter().flatten())
        .filter_map(Result::ok)
        .map(|f| f.path())
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
        .collect();
    files.sort();
    for file in files {
        let failed = |e: &dyn std::fmt::Display| bad(format!("{}: {e}", file.display()));
        let opened = File::open(&file).map_err(|e| failed(&e))?;
        let reader = ParquetRecordBatchReaderBuilder::try_new(opened)
            .and_then(|b| b.build())
            .map_err(|e| failed(&e))?;
        for batch in reader {
            let batch = batch.map_err(|e| failed(&e))?;
            let int = |key: &str| {
                batch
                    .column_by_name(key)
                    .and_then(|c| c.as_primitive_opt::<Int64Type>())
                    .ok_or_else(|| failed(&format!("no int64 column `{key}`")))
            };
            let (episodes, frames) = (int("episode_index")?, int("frame_index")?);
            let vectors = features
                .iter()
                .map(|(key, names)| {
                    let list = batch
                        .column_by_name(key)
                        .and_then(|c| c.as_fixed_size_list_opt())
                        .filter(|l| l.value_length() as usize == names.len())
                        .ok_or_else(|| {
                            failed(&format!("`{key}` is not a list of {}", names.len()))
                        })?;
                    let values = list.values();
                    let values: Vec<f64> = match values.as_primitive_opt::<Float64Type>() {
                        Some(v) => v.values().to_vec(),
                        None => values
                            .as_primitive_opt::<Float32Type>()
                            .ok_or_else(|| failed(&format!("`{key}` is not float64 or float32")))?
                            .values()
                            .iter()
                            .map(|v| f64::from(*v))
                            .collect(),
                    };
                    Ok((values, names.len()))
                })
                .collect::<Result<Vec<_>, ReadError>>()?;
            for r in 0..batch.num_rows() {
                if episodes.value(r) != episode as i64 {
                    continue;
                }
                let mut row = vec![frames.value(r) as f64 / fps];
                for (values, n) in &vectors {
                    row.extend_from_slice(&values[r * n..(r + 1) * n]);
                }
                rows.push(row);
            }
        }
    }
    if rows.is_empty() {
        return Err(bad(format!("no episode {episode}")));
    }
    Ok(Rows {
        columns,
        rows,
        truncated: false,
    })
}
