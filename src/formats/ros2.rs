//! A recording's row as ROS 2 messages: the channels of an MCAP file, their `ros2msg` schemas
//! and their CDR encoding, all made from one table ([`channels`]) of which recording column
//! goes into which message field.
//!
//! Wire format (each message): CDR, little endian, as ROS 2's rmw writes it: the 4-byte
//! encapsulation header `00 01 00 00`, then the fields in order, each primitive aligned to its
//! own size counted from the end of the encapsulation header; `T[N]` is N values, `T[]` a
//! `uint32` count then the values, `string` a `uint32` length counting a closing NUL, then the
//! bytes and the NUL. ROS's own `JointState` begins with its `std_msgs/Header` (stamp: the
//! sample's time); telerun's types have no header (the MCAP log time is the time).
//!
//! | topic | type | fields (recording columns) |
//! |---|---|---|
//! | `/device/<d>` | `telerun_msgs/msg/Device` | `float32[3] position` (`dev<d>_x,y,z`, m), `velocity` (m/s), `force` (N sent), `bool live` |
//! | `/mapping/<d>` | `telerun_msgs/msg/Mapping` | `x_in`, `x_sat` (m, B), `q_sat` (rad), `delta` (rad), `f_ext` (N, B) |
//! | `/joint_states` | `sensor_msgs/msg/JointState` | `name` (`joint_1`…), `float64[] position` (`q_u_j`, rad), `velocity` (`qd_u_j`), `effort` (`tau_j_j`, N m) |
//! | `/motors` | `telerun_msgs/msg/Motors` | `float32[] q_da` (target), `q_a`, `qd_a` (motor side, rad, rad/s) |
//! | `/base` | `telerun_msgs/msg/Base` | `energy` (J), `x`, `z`, `vx`, `vz`, `ax`, `az` (W), `gamma`, `gamma_rate`, `com_x`, `com_z` |
//! | `/foot/<d>` | `telerun_msgs/msg/Foot` | `contact`, `fx`, `fz` (N, W), `x`, `z` (B), `wx`, `wz` (W), `clearance` (m) |
//!
//! A row's loop time is its messages' MCAP log time (ns since the epoch) less the recording's
//! start (`t0_ns` in each channel's metadata): no message of its own. The signals are
//! `float32` (7 significant digits, finer than any sensor telerun reads, and what keeps a
//! zstd-compressed file without message indexes under a fifth of the CSV: the low bits of a
//! double are noise no compressor removes); the joint states are `float64`, as ROS defines
//! them, holding the same `float32`-rounded values (their low bits zero, so they compress like
//! the rest). The CSV stays the record with every bit.
//!
//! The `cdr` crate encodes serde types known at compile time; these messages are made from a
//! recording's columns at run time (one field list per robot), so the few lines of CDR below
//! are written out instead.

use crate::recording::shape;

/// What a field holds, and so its ROS 2 type.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// `float32`, one column.
    F32,
    /// `float32[N]`, N columns.
    F32Array,
    /// `float32[]`, any number of columns.
    F32Seq,
    /// `float64`, one column.
    F64,
    /// `float64[]`, any number of columns.
    F64Seq,
    /// `bool`, one column (0 or 1).
    Bool,
    /// `string[]`, constant names (no columns).
    Names(Vec<String>),
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Its name in the schema.
    pub name: &'static str,
    /// Its type.
    pub kind: Kind,
    /// The recording columns it holds, in order.
    pub columns: Vec<String>,
}

/// One channel: a topic, its message type and fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// The topic (`/device/0`).
    pub topic: String,
    /// The ROS 2 type (`telerun_msgs/msg/Device`).
    pub schema: &'static str,
    /// `header.frame_id` of a message with a `std_msgs/Header` (ROS's types); telerun's carry
    /// their time in the MCAP message's log time only.
    pub header: Option<&'static str>,
    /// The fields after the header.
    pub fields: Vec<Field>,
}

impl Channel {
    /// The schema in ROS 2's `ros2msg` encoding: the message's definition, then those of the
    /// types it uses, each after a line of 80 `=` and `MSG: <type>`.
    pub fn definition(&self) -> String {
        let mut text = String::new();
        if self.header.is_some() {
            text.push_str("std_msgs/Header header\n");
        }
        for f in &self.fields {
            let ty = match &f.kind {
                Kind::F32 => "float32".to_string(),
                Kind::F32Array => format!("float32[{}]", f.columns.len()),
                Kind::F32Seq => "float32[]".to_string(),
                Kind::F64 => "float64".to_string(),
                Kind::F64Seq => "float64[]".to_string(),
                Kind::Bool => "bool".to_string(),
                Kind::Names(_) => "string[]".to_string(),
            };
            text.push_str(&format!("{ty} {}\n", f.name));
        }
        if self.header.is_some() {
            let rule = "=".repeat(80);
            text.push_str(&format!(
                "{rule}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
                 {rule}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
            ));
        }
        text
    }

    /// Every column of the recording this channel holds.
    pub fn columns(&self) -> impl Iterator<Item = &String> {
        self.fields.iter().flat_map(|f| f.columns.iter())
    }
}

/// The channels of a recording with these `columns` (the recorder's): the table in the
/// module doc, for the devices, legs and joints the columns have; `t` is in none of them.
pub fn channels(columns: &[String]) -> Vec<Channel> {
    let shape = shape(columns);
    let (joints, devices) = (shape.joints, shape.devices);
    let numbered =
        |prefix: &str| -> Vec<String> { (1..=joints).map(|j| format!("{prefix}{j}")).collect() };
    let each = |d: usize, names: &[&str]| -> Vec<String> {
        names
            .iter()
            .map(|n| n.replace("{d}", &d.to_string()))
            .collect()
    };
    let field = |name, kind, columns| Field {
        name,
        kind,
        columns,
    };
    let mut out = Vec::new();
    for d in 0..devices {
        let axes = |s: &str| ["x", "y", "z"].map(|a| format!("dev{d}_{s}{a}")).to_vec();
        out.push(Channel {
            topic: format!("/device/{d}"),
            schema: "telerun_msgs/msg/Device",
            header: None,
            fields: vec![
                field("position", Kind::F32Array, axes("")),
                field("velocity", Kind::F32Array, axes("v")),
                field("force", Kind::F32Array, axes("f")),
                field("live", Kind::Bool, each(d, &["dev{d}_live"])),
            ],
        });
    }
    for d in 0..devices {
        out.push(Channel {
            topic: format!("/mapping/{d}"),
            schema: "telerun_msgs/msg/Mapping",
            header: None,
            fields: vec![
                field("x_in", Kind::F32Array, each(d, &["x_in{d}_x", "x_in{d}_z"])),
                field(
                    "x_sat",
                    Kind::F32Array,
                    each(d, &["x_sat{d}_x", "x_sat{d}_z"]),
                ),
                field(
                    "q_sat",
                    Kind::F32Array,
                    vec![
                        format!("q_sat_{}", 3 * d + 1),
                        format!("q_sat_{}", 3 * d + 2),
                    ],
                ),
                field("delta", Kind::F32, each(d, &["delta{d}"])),
                field(
                    "f_ext",
                    Kind::F32Array,
                    each(d, &["f_ext{d}_x", "f_ext{d}_z"]),
                ),
            ],
        });
    }
    let names = numbered("joint_");
    out.push(Channel {
        topic: "/joint_states".into(),
        schema: "sensor_msgs/msg/JointState",
        header: Some(""),
        fields: vec![
            field("name", Kind::Names(names), Vec::new()),
            field("position", Kind::F64Seq, numbered("q_u_")),
            field("velocity", Kind::F64Seq, numbered("qd_u_")),
            field("effort", Kind::F64Seq, numbered("tau_j_")),
        ],
    });
    out.push(Channel {
        topic: "/motors".into(),
        schema: "telerun_msgs/msg/Motors",
        header: None,
        fields: vec![
            field("q_da", Kind::F32Seq, numbered("q_da_")),
            field("q_a", Kind::F32Seq, numbered("q_a_")),
            field("qd_a", Kind::F32Seq, numbered("qd_a_")),
        ],
    });
    let base = [
        ("energy", "energy"),
        ("x", "base_x"),
        ("z", "base_z"),
        ("vx", "base_vx"),
        ("vz", "base_vz"),
        ("ax", "base_ax"),
        ("az", "base_az"),
        ("gamma", "gamma"),
        ("gamma_rate", "gamma_rate"),
        ("com_x", "com_x"),
        ("com_z", "com_z"),
    ];
    out.push(Channel {
        topic: "/base".into(),
        schema: "telerun_msgs/msg/Base",
        header: None,
        fields: base
            .iter()
            .map(|(name, c)| field(name, Kind::F32, vec![c.to_string()]))
            .collect(),
    });
    if shape.spatial {
        out.push(Channel {
            topic: "/base3d".into(),
            schema: "telerun_msgs/msg/Base3d",
            header: None,
            fields: crate::recording::SPATIAL
                .iter()
                .chain(&crate::recording::ATTITUDE)
                .map(|c| field(c, Kind::F32, vec![c.to_string()]))
                .collect(),
        });
    }
    for d in 0..shape.feet {
        out.push(Channel {
            topic: format!("/foot/{d}"),
            schema: "telerun_msgs/msg/Foot",
            header: None,
            fields: shape
                .foot_columns()
                .iter()
                .map(|s| field(s, Kind::F32, vec![format!("foot{d}_{s}")]))
                .collect(),
        });
    }
    out
}

/// A channel's fields as positions in a row of the recording's columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The channel.
    pub channel: Channel,
    /// Per field, the row positions of its columns.
    pub index: Vec<Vec<usize>>,
}

impl Layout {
    /// `channel` over a row of `columns`; the first column it needs that `columns` lacks is
    /// the error.
    pub fn new(channel: Channel, columns: &[String]) -> Result<Self, String> {
        let index = channel
            .fields
            .iter()
            .map(|f| {
                f.columns
                    .iter()
                    .map(|c| columns.iter().position(|k| k == c).ok_or_else(|| c.clone()))
                    .collect::<Result<Vec<_>, _>>()
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { channel, index })
    }

    /// The message of `row` at `stamp_ns` (ns since the epoch) into `out` (cleared first).
    pub fn encode(&self, row: &[f64], stamp_ns: u64, out: &mut Vec<u8>) {
        let mut w = Writer(out);
        w.0.clear();
        w.0.extend_from_slice(&[0, 1, 0, 0]);
        if let Some(frame) = self.channel.header {
            w.u32((stamp_ns / 1_000_000_000) as u32);
            w.u32((stamp_ns % 1_000_000_000) as u32);
            w.string(frame);
        }
        for (f, index) in self.channel.fields.iter().zip(&self.index) {
            let values = index.iter().map(|&i| row[i]);
            match &f.kind {
                Kind::F32 | Kind::F32Array => values.for_each(|v| w.f32(v)),
                Kind::F32Seq => {
                    w.u32(index.len() as u32);
                    values.for_each(|v| w.f32(v));
                }
                Kind::F64 => values.for_each(|v| w.f64(v)),
                Kind::F64Seq => {
                    w.u32(index.len() as u32);
                    values.for_each(|v| w.f64(f64::from(v as f32)));
                }
                Kind::Bool => values.for_each(|v| w.0.push(u8::from(v != 0.0))),
                Kind::Names(names) => {
                    w.u32(names.len() as u32);
                    names.iter().for_each(|n| w.string(n));
                }
            }
        }
    }

    /// The inverse of [`Layout::encode`]: the message's values into their places in `row`;
    /// a message too short or with other array sizes than the layout's is the error.
    pub fn decode(&self, data: &[u8], row: &mut [f64]) -> Result<(), String> {
        if data.get(..4) != Some(&[0, 1, 0, 0]) {
            return Err("not little-endian CDR".into());
        }
        let mut r = Reader { data, at: 4 };
        if self.channel.header.is_some() {
            r.u32()?;
            r.u32()?;
            r.string()?;
        }
        for (f, index) in self.channel.fields.iter().zip(&self.index) {
            let count = |r: &mut Reader| -> Result<(), String> {
                let n = r.u32()? as usize;
                if n == index.len() {
                    Ok(())
                } else {
                    Err(format!(
                        "`{}` holds {n} values, not {}",
                        f.name,
                        index.len()
                    ))
                }
            };
            match &f.kind {
                Kind::F32 | Kind::F32Array => {
                    for &i in index {
                        row[i] = f64::from(r.f32()?);
                    }
                }
                Kind::F32Seq => {
                    count(&mut r)?;
                    for &i in index {
                        row[i] = f64::from(r.f32()?);
                    }
                }
                Kind::F64 => {
                    for &i in index {
                        row[i] = r.f64()?;
                    }
                }
                Kind::F64Seq => {
                    count(&mut r)?;
                    for &i in index {
                        row[i] = r.f64()?;
                    }
                }
                Kind::Bool => {
                    for &i in index {
                        row[i] = f64::from(r.take(1)?[0]);
                    }
                }
                Kind::Names(_) => {
                    let n = r.u32()?;
                    for _ in 0..n {
                        r.string()?;
                    }
                }
            }
        }
        Ok(())
    }
}

/// CDR out: aligned little-endian primitives after the 4-byte encapsulation header.
struct Writer<'a>(&'a mut Vec<u8>);

impl Writer<'_> {
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f64) {
        self.align(4);
        self.0.extend_from_slice(&(v as f32).to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
}

/// CDR in: the reverse of [`Writer`].
struct Reader<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let bytes = self
            .data
            .get(self.at..self.at + n)
            .ok_or_else(|| format!("ends at byte {} of {} needed", self.data.len(), self.at + n))?;
        self.at += n;
        Ok(bytes)
    }
    fn align(&mut self, n: usize) {
        self.at += (n - (self.at - 4) % n) % n;
    }
    fn u32(&mut self) -> Result<u32, String> {
        self.align(4);
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().unwrap_or_default(),
        ))
    }
    fn f32(&mut self) -> Result<f32, String> {
        self.align(4);
        Ok(f32::from_le_bytes(
            self.take(4)?.try_into().unwrap_or_default(),
        ))
    }
    fn f64(&mut self) -> Result<f64, String> {
        self.align(8);
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().unwrap_or_default(),
        ))
    }
    fn string(&mut self) -> Result<(), String> {
        let n = self.u32()? as usize;
        self.take(n).map(|_| ())
    }
}
