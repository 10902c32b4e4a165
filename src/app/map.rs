//! One device position through the whole mapping chain, every stage kept: what `telerun map`
//! prints, for checking a robot and device file by hand.

use nalgebra::Vector3;
use serde::Serialize;

use crate::config::{DeviceDescription, NoPlanarLeg, RobotDescription};
use crate::kinematics::Side;
use crate::mapping::{LegMapping, MapError};

/// Why a mapper could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapperError {
    /// A leg was named for a robot with one.
    #[error("the robot `{0}` has one leg")]
    OneLeg(String),
    /// The robot has no planar leg to map.
    #[error(transparent)]
    NoPlanarLeg(#[from] NoPlanarLeg),
}

/// Every stage of one mapping (SI units, pairs [x, z] in the base frame B).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MapAnswer<'a> {
    /// The names of the joints `q_da` commands.
    pub joints: &'a [String],
    /// The device position, Ω.
    pub x_do: [f64; 3],
    /// Whether it lies in the device's workspace.
    pub in_device_workspace: bool,
    /// K_S x_do + x_0: scaled and offset into B (the argument of SAT in eq. 3.2).
    pub x_in: [f64; 2],
    /// SAT of it, into the reachable set (eq. 3.2).
    pub x_sat: [f64; 2],
    /// Whether SAT moved it.
    pub saturated: bool,
    /// r_o = |x_in| − |x_sat|, the signed radial excess that drives the overdrive, m.
    pub r_o: f64,
    /// δ, the overdrive's knee closing (eq. 3.4), rad.
    pub delta: f64,
    /// The leg's joint angles for `x_sat` (SOLVE, eq. 3.3).
    pub q_sat: [f64; 2],
    /// The joint targets (the hopper's two motors; the biped's hip, knee and ankle).
    pub q_da: Vec<f64>,
    /// Forward kinematics of `q_sat`.
    pub foot: [f64; 2],
}

/// A robot's leg mapping for one device model and leg.
#[derive(Debug, Clone)]
pub struct Mapper {
    mapping: LegMapping,
    device: DeviceDescription,
    joints: Vec<String>,
}

impl Mapper {
    /// The mapping of `robot`'s leg `leg` (the biped's; `None` for the hopper, or the biped's
    /// left) for `device`. Every leg maps alike: the leg only names the joints.
    pub fn new(
        robot: &RobotDescription,
        device: DeviceDescription,
        leg: Option<Side>,
    ) -> Result<Self, MapperError> {
        let first_joint = match (robot, leg) {
            (RobotDescription::Hopper(_), Some(_)) => {
                return Err(MapperError::OneLeg(robot.name().to_string()))
            }
            (RobotDescription::Hopper(_), None) => 1,
            (RobotDescription::Biped(_), leg) => 1 + 3 * leg.unwrap_or(Side::Left).index(),
            (RobotDescription::Quadruped(_), _) => 0,
        };
        let mapping = robot.leg_mapping()?;
        let count = if mapping.has_ankle() { 3 } else { 2 };
        Ok(Self {
            mapping,
            device,
            joints: (first_joint..first_joint + count)
                .map(|j| format!("q_da_{j}"))
                .collect(),
        })
    }

    /// Maps the device position `pos` at base pitch `gamma` (the biped's ankle rule, eq.
    /// 4.1/4.2).
    pub fn answer(&self, pos: [f64; 3], gamma: f64) -> Result<MapAnswer<'_>, MapError> {
        let x_do = Vector3::from(pos);
        let t = self.mapping.map(x_do, gamma)?;
        let mut q_da = vec![t.q_da[0], t.q_da[1]];
        q_da.extend(t.ankle);
        Ok(MapAnswer {
            joints: &self.joints,
            x_do: pos,
            in_device_workspace: self.device.contains(x_do),
            x_in: t.x_in.into(),
            x_sat: t.x_sat.into(),
            saturated: t.saturated,
            r_o: t.r_o,
            delta: t.delta,
            q_sat: t.q_sat.into(),
            q_da,
            foot: t.foot.into(),
        })
    }
}
