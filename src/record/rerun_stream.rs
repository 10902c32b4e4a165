//! The loop's samples as a rerun recording: into the `.rrd` file beside a CSV recording, and
//! live to a viewer (`--rerun spawn | connect[=ADDR] | save=PATH | off` on every loop command).
//!
//! What is logged, on the duration timeline `time` (loop time, s):
//! - `signals/<column>`: `Scalars`, one entity per CSV column of
//!   [`columns`](crate::recording::columns) (the same names and values as the CSV), at
//!   [`SIGNAL_HZ`] (the loop's samples, one in four at 1 kHz). They are sent in column batches of [`BATCH`] samples, which costs far less
//!   than one log call per value.
//! - `world/robot`: `LineStrips2D`, the robot drawn in W (x forwards, z up, m) by
//!   [`Figure`](crate::robot::figure::Figure), and `world/ground` (static) the line z = 0; at
//!   [`DRAW_HZ`] (a viewer shows no more, and 1 kHz drawings would make the file ten times
//!   larger).
//! - for a robot in 3-D (the quadruped), `world3d/…` ([`Scene`](crate::robot::figure::Scene)):
//!   `robot` (`LineStrips3D`: the trunk's ring of hips, each leg hip → knee → foot), `feet`
//!   (`Points3D`, green while standing), `support` (the support polygon on the ground), `com`
//!   and `com_ground` (the centre of mass and a line down to the ground), `zmp`; at
//!   [`DRAW_HZ`]. `world/robot` is then its side view.
//! - `device/<i>/position` and `device/<i>/force`: `Arrows2D` in the device's x–z plane: from
//!   the device origin to the handle (m), and the force sent, from the handle, at
//!   [`FORCE_SCALE_M_PER_N`]; also at [`DRAW_HZ`].
//!
//! Files and the live viewer are two rerun streams: the files are the record, so failing to
//! write them is an error; the live view is best effort. `connect` refuses an address where no
//! viewer listens (rerun's client would wait for it forever, and stall the logging); a viewer
//! that goes away later costs nothing, and [`RerunStream::finish`] gives the live stream
//! [`LIVE_FLUSH`] to drain. Rerun writes from a background thread of its own; `finish` waits
//! until the files are complete. A file cut by SIGKILL keeps what rerun had written (the CSV,
//! flushed every 100 ms, is the record that promises a bound).

use std::path::PathBuf;
use std::str::FromStr;

#[cfg(feature = "rerun")]
pub use stream::RerunStream;

/// Rate of the scalar signals, Hz: what a viewer plots (a 2 Hz gait's contacts are 4 ms
/// apart at it); every loop sample of a 1 kHz loop made the `.rrd` half again as large as the
/// CSV, 30 bytes a value (rerun gives each row a 16-byte id). The CSV and MCAP keep every
/// sample.
pub const SIGNAL_HZ: f64 = 250.0;

/// Samples per batch of scalar columns (one second of [`SIGNAL_HZ`]).
pub const BATCH: usize = 250;

/// Rate of the drawings (robot, device arrows), Hz.
pub const DRAW_HZ: f64 = 60.0;

/// Length of a device-force arrow per newton, m.
pub const FORCE_SCALE_M_PER_N: f64 = 0.005;

/// How long [`RerunStream::finish`] lets a live stream drain.
pub const LIVE_FLUSH: std::time::Duration = std::time::Duration::from_secs(1);

/// How long opening a live stream waits for the viewer to accept a connection.
#[cfg(feature = "rerun")]
const VIEWER_PROBE: std::time::Duration = std::time::Duration::from_secs(1);

/// The rerun viewer's default gRPC port.
#[cfg(feature = "rerun")]
const DEFAULT_PORT: u16 = 9876;

/// Where a live rerun stream goes (`--rerun`).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum RerunTarget {
    /// No live stream.
    #[default]
    Off,
    /// Start a viewer (`rerun` on PATH) and stream to it. The viewer is the user's window, not
    /// a part of the run: it is started as rerun's own SDK starts it (`rerun::spawn`, reusing a
    /// viewer already on the port) and stays open when telerun exits, so that the run can be
    /// looked at afterwards; the user closes it. The only process telerun starts on purpose
    /// to outlive it, and so no test uses it (the tests stream to a viewer of their own,
    /// stopped with them).
    Spawn,
    /// Stream to a running viewer: `HOST:PORT` or a `rerun+http://…/proxy` URL
    /// (127.0.0.1:9876 when not given).
    Connect(Option<String>),
    /// Write an `.rrd` file.
    Save(PathBuf),
}

/// Why a rerun stream could not be opened or written.
#[derive(Debug, thiserror::Error)]
pub enum RerunError {
    /// The target's text is none of the accepted forms.
    #[error("`{0}`: expected spawn, connect[=ADDR], save=PATH or off")]
    BadTarget(String),
    /// The address is not a rerun gRPC proxy address.
    #[error("connect={address}: {message}")]
    BadAddress {
        /// The address given.
        address: String,
        /// What is wrong with it.
        message: String,
    },
    /// The file exists and overwriting was not asked for.
    #[error("rerun file")]
    Exists(#[from] crate::overwrite::Exists),
    /// The `.rrd` file could not be created.
    #[error("{path}: {message}", path = path.display())]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The viewer could not be started.
    #[error("starting the rerun viewer: {0}")]
    Spawn(String),
    /// Rerun refused the data or the stream.
    #[error("rerun: {0}")]
    Stream(String),
    /// A live stream was asked of a build without the `rerun` feature (the Python extension).
    #[error("this build of telerun has no rerun stream (the `rerun` feature is off)")]
    NotBuilt,
}

impl FromStr for RerunTarget {
    type Err = RerunError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text.split_once('=') {
            None if text == "off" => Ok(Self::Off),
            None if text == "spawn" => Ok(Self::Spawn),
            None if text == "connect" => Ok(Self::Connect(None)),
            Some(("connect", addr)) if !addr.is_empty() => Ok(Self::Connect(Some(addr.into()))),
            Some(("save", path)) if !path.is_empty() => Ok(Self::Save(PathBuf::from(path))),
            _ => Err(RerunError::BadTarget(text.into())),
        }
    }
}

/// The stream itself, built with the `rerun` feature (the default; the Python extension
/// leaves it out).
#[cfg(feature = "rerun")]
mod stream {
    use std::path::Path;

    use rerun::external::re_uri;
    use rerun::sink::{FileSink, GrpcSink, LogSink};
    use rerun::{
        Arrows2D, Color, LineStrips2D, LineStrips3D, Points3D, RecordingStream,
        RecordingStreamBuilder, Scalars, TimeColumn,
    };

    use super::*;
    use crate::kinematics::leg3::Vec3;
    use crate::record::recorder::for_each_value;
    use crate::recording::{columns, Shape};
    use crate::robot::figure::{Figure, Scene};
    use crate::teleop::sample::Sample;

    /// A rerun recording fed with samples, to files and/or a live viewer.
    pub struct RerunStream {
        /// The `.rrd` files, if any.
        files: Option<RecordingStream>,
        /// The live viewer, if any.
        live: Option<RecordingStream>,
        figure: Figure,
        shape: Shape,
        /// `signals/<column>` for every column but `t`.
        entities: Vec<String>,
        times: Vec<f64>,
        /// One buffer per entity.
        values: Vec<Vec<f64>>,
        next_drawing: f64,
        last_slot: f64,
    }

    /// A 3-D robot's scene under `world3d/`: the links, the feet (green standing, grey in the
    /// air), the support polygon, the centre of mass (with a line down to the ground) and the
    /// ZMP.
    fn log_scene(rec: &RecordingStream, scene: &Scene) -> Result<(), rerun::RecordingStreamError> {
        let f = |p: &Vec3| [p[0] as f32, p[1] as f32, p[2] as f32];
        let strips = scene
            .strips
            .iter()
            .map(|s| s.iter().map(f).collect::<Vec<_>>());
        rec.log("world3d/robot", &LineStrips3D::new(strips))?;
        let feet = Points3D::new(scene.feet.iter().map(|(p, _)| f(p)))
            .with_colors(scene.feet.iter().map(|(_, down)| {
                if *down {
                    Color::from_rgb(40, 160, 60)
                } else {
                    Color::from_rgb(150, 150, 150)
                }
            }))
            .with_radii([0.02_f32]);
        rec.log("world3d/feet", &feet)?;
        rec.log(
            "world3d/support",
            &LineStrips3D::new([scene.support.iter().map(f).collect::<Vec<_>>()]),
        )?;
        let ground = Vec3::new(scene.com[0], scene.com[1], 0.0);
        rec.log(
            "world3d/com",
            &Points3D::new([f(&scene.com)]).with_radii([0.015_f32]),
        )?;
        rec.log(
            "world3d/com_ground",
            &LineStrips3D::new([[f(&scene.com), f(&ground)]]),
        )?;
        rec.log(
            "world3d/zmp",
            &Points3D::new(scene.zmp.iter().map(f))
                .with_colors([Color::from_rgb(255, 127, 14)])
                .with_radii([0.012_f32]),
        )
    }

    impl RerunStream {
        /// Opens a stream to `file` (an `.rrd`, refused if it exists unless `force`) and to the
        /// live `target`; `None` when both are off.
        pub fn open(
            file: Option<&Path>,
            target: &RerunTarget,
            force: bool,
            figure: Figure,
            shape: Shape,
        ) -> Result<Option<Self>, RerunError> {
            let mut files: Vec<Box<dyn LogSink>> = Vec::new();
            let saved = match target {
                RerunTarget::Save(path) => Some(path.as_path()),
                _ => None,
            };
            for path in file.into_iter().chain(saved) {
                crate::overwrite::refuse(path, force)?;
                let sink = FileSink::new(path).map_err(|e| RerunError::File {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                })?;
                files.push(Box::new(sink));
            }
            let live = match target {
                RerunTarget::Off | RerunTarget::Save(_) => None,
                RerunTarget::Spawn => {
                    let info = rerun::spawn(&rerun::SpawnOptions::default())
                        .map_err(|e| RerunError::Spawn(e.to_string()))?;
                    Some(grpc(&format!("127.0.0.1:{}", info.port))?)
                }
                RerunTarget::Connect(address) => Some(grpc(
                    address
                        .as_deref()
                        .unwrap_or(&format!("127.0.0.1:{DEFAULT_PORT}")),
                )?),
            };
            let stream = |sinks: Vec<Box<dyn LogSink>>| -> Result<RecordingStream, RerunError> {
                let rec = RecordingStreamBuilder::new("telerun")
                    .set_sinks(sinks)
                    .map_err(|e| RerunError::Stream(e.to_string()))?;
                rec.log_static(
                    "world/ground",
                    &LineStrips2D::new([[[-1000.0_f32, 0.0], [1000.0, 0.0]]]),
                )
                .map_err(|e| RerunError::Stream(e.to_string()))?;
                Ok(rec)
            };
            let files = (!files.is_empty()).then(|| stream(files)).transpose()?;
            let live = live
                .map(|sink| stream(vec![Box::new(sink) as Box<dyn LogSink>]))
                .transpose()?;
            if files.is_none() && live.is_none() {
                return Ok(None);
            }
            let entities: Vec<String> = columns(shape)
                .into_iter()
                .skip(1)
                .map(|c| format!("signals/{c}"))
                .collect();
            Ok(Some(Self {
                files,
                live,
                figure,
                shape,
                values: vec![Vec::with_capacity(BATCH); entities.len()],
                entities,
                times: Vec::with_capacity(BATCH),
                next_drawing: f64::NEG_INFINITY,
                last_slot: f64::NEG_INFINITY,
            }))
        }

        /// Logs one sample: its values when they are due (batched), the drawings when one is
        /// due.
        pub fn log(&mut self, s: &Sample) -> Result<(), RerunError> {
            if s.t >= self.next_drawing {
                self.next_drawing = s.t + 1.0 / DRAW_HZ;
                self.draw(s)?;
            }
            // One sample per slot of 1/SIGNAL_HZ on a fixed grid (a microsecond early, so that
            // loop times summed from periods do not skip one): SIGNAL_HZ at any faster rate.
            let slot = (s.t * SIGNAL_HZ + 1e-6).floor();
            if slot <= self.last_slot {
                return Ok(());
            }
            self.last_slot = slot;
            let mut column = 0;
            let values = &mut self.values;
            for_each_value(s, self.shape, |v| {
                // The first value is t, kept as the time column.
                if column > 0 {
                    values[column - 1].push(v);
                }
                column += 1;
            });
            self.times.push(s.t);
            if self.times.len() >= BATCH {
                self.send_scalars()?;
            }
            Ok(())
        }

        fn streams(&self) -> impl Iterator<Item = &RecordingStream> {
            self.files.iter().chain(self.live.iter())
        }

        fn draw(&self, s: &Sample) -> Result<(), RerunError> {
            let failed = |e: rerun::RecordingStreamError| RerunError::Stream(e.to_string());
            let drawing = self.figure.draw(&s.robot);
            let robot = LineStrips2D::new(drawing.strips().iter().map(|strip| {
                strip
                    .points()
                    .iter()
                    .map(|p| [p[0] as f32, p[1] as f32])
                    .collect::<Vec<_>>()
            }));
            let arrows: Vec<_> = s.device[..self.shape.devices]
                .iter()
                .map(|d| {
                    let handle = [d.position[0] as f32, d.position[2] as f32];
                    let force = [
                        (d.force[0] * FORCE_SCALE_M_PER_N) as f32,
                        (d.force[2] * FORCE_SCALE_M_PER_N) as f32,
                    ];
                    (
                        Arrows2D::from_vectors([handle]).with_origins([[0.0_f32, 0.0]]),
                        Arrows2D::from_vectors([force]).with_origins([handle]),
                    )
                })
                .collect();
            let scene = self.figure.scene(&s.robot);
            for rec in self.streams() {
                rec.set_duration_secs("time", s.t);
                rec.log("world/robot", &robot).map_err(failed)?;
                if let Some(scene) = &scene {
                    log_scene(rec, scene).map_err(failed)?;
                }
                for (i, (position, force)) in arrows.iter().enumerate() {
                    rec.log(format!("device/{i}/position"), position)
                        .map_err(failed)?;
                    rec.log(format!("device/{i}/force"), force)
                        .map_err(failed)?;
                }
            }
            Ok(())
        }

        fn send_scalars(&mut self) -> Result<(), RerunError> {
            if self.times.is_empty() {
                return Ok(());
            }
            let time = TimeColumn::new_duration_secs("time", self.times.drain(..));
            for (entity, values) in self.entities.iter().zip(&mut self.values) {
                let column: Vec<_> = Scalars::new(values.drain(..))
                    .columns_of_unit_batches()
                    .map_err(|e| RerunError::Stream(e.to_string()))?
                    .collect();
                for rec in self.files.iter().chain(self.live.iter()) {
                    rec.send_columns(entity.as_str(), [time.clone()], column.iter().cloned())
                        .map_err(|e| RerunError::Stream(e.to_string()))?;
                }
            }
            Ok(())
        }

        /// Sends what is batched, waits until the files are complete and gives the live stream
        /// [`LIVE_FLUSH`] to drain (best effort: its failure is not an error).
        pub fn finish(mut self) -> Result<(), RerunError> {
            self.send_scalars()?;
            if let Some(live) = &self.live {
                let _ = live.flush_with_timeout(LIVE_FLUSH);
            }
            match &self.files {
                Some(files) => files
                    .flush_blocking()
                    .map_err(|e| RerunError::Stream(e.to_string())),
                None => Ok(()),
            }
        }
    }

    /// A gRPC sink to `address` (`HOST:PORT` or a full `rerun+http://…/proxy` URL).
    fn grpc(address: &str) -> Result<GrpcSink, RerunError> {
        let url = if address.contains("://") {
            address.to_string()
        } else {
            format!("rerun+http://{address}/proxy")
        };
        let bad = |message: String| RerunError::BadAddress {
            address: address.into(),
            message,
        };
        let uri = match url.parse::<re_uri::RedapUri>() {
            Ok(re_uri::RedapUri::Proxy(uri)) => uri,
            Ok(_) => return Err(bad("not a proxy address (…/proxy)".into())),
            Err(e) => return Err(bad(e.to_string())),
        };
        // Rerun's gRPC client retries a viewer that is not there forever, and once its queue is
        // full every log call and the final flush wait for it: so look first.
        let authority = format!("{}:{}", uri.origin.host, uri.origin.port);
        let reachable = std::net::ToSocketAddrs::to_socket_addrs(&authority)
            .map_err(|e| bad(e.to_string()))?
            .any(|a| std::net::TcpStream::connect_timeout(&a, VIEWER_PROBE).is_ok());
        if !reachable {
            return Err(bad(format!(
                "no rerun viewer listens at {authority} (start one with `rerun`, or spawn one)"
            )));
        }
        Ok(GrpcSink::new(uri))
    }
}
