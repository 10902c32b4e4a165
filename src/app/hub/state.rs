//! The page's `state` as a pure function of the loop's latest sample and the hub's status:
//! the robot drawn in W, each device's handle, target and force mapped into the view, the live
//! speed and cost of transport, and the loop's counters.

use std::collections::VecDeque;
use std::sync::atomic::Ordering;

use nalgebra::Vector3;

use crate::config::quadruped::QuadrupedDescription;
use crate::kinematics::Vec2;
use crate::mapping::LegMapping;
use crate::replay::cost_of_transport;
use crate::robot::figure::Figure;
use crate::robot::sim::rotate;
use crate::robot::RobotState;
use crate::server::protocol::{
    DeviceState, LoopStatus, RecordingStatus, State, TopView, LIVE_WINDOW_S,
};
use crate::teleop::sample::Sample;
use crate::teleop::stats::LiveStats;

/// Live v and CoT over the last [`LIVE_WINDOW_S`].
#[derive(Debug, Default)]
pub struct LiveMetrics {
    /// (t, base x, the robot's eq. 3.11 energy).
    window: VecDeque<(f64, f64, f64)>,
}

impl LiveMetrics {
    /// Adds `s` and forgets what is older than the window.
    pub fn mark(&mut self, s: &Sample) {
        self.window
            .push_back((s.t, s.robot.base.position[0], s.robot.energy));
        while self
            .window
            .front()
            .is_some_and(|(t, _, _)| s.t - t > LIVE_WINDOW_S)
        {
            self.window.pop_front();
        }
    }

    /// (v, CoT by eq. 2.1 when the robot moved at least 1 cm).
    pub fn values(&self, mass_kg: f64) -> (f64, Option<f64>) {
        match (self.window.front(), self.window.back()) {
            (Some(a), Some(b)) if b.0 > a.0 => {
                let distance = b.1 - a.1;
                let cot = (distance.abs() >= 0.01)
                    .then(|| cost_of_transport(b.2 - a.2, mass_kg, distance));
                (distance / (b.0 - a.0), cot)
            }
            _ => (0.0, None),
        }
    }
}

/// The quadruped's handle in the page's side view: its 4 cm of full speed drawn as 16 cm.
pub const STEER_VIEW_GAIN: f64 = 4.0;

/// How the page draws a device's handle in its side view and turns a pointer drag into a
/// handle move: Ω's (x, z) scaled into the base frame B and placed there, and the ring of
/// radii drawn about the hip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandleView {
    /// The gain (x, z): a planar leg's K_S.
    pub k_s: Vec2,
    /// Where the handle's zero is drawn, in B, m: a planar leg's x_0.
    pub x0: Vec2,
    /// The ring's inner radius, m.
    pub r_min: f64,
    /// Its outer radius, m.
    pub r_max: f64,
}

impl HandleView {
    /// A planar leg's: eq. 3.2's K_S and x_0 (the handle drawn where it commands the foot),
    /// SAT's radii.
    pub fn leg(m: &LegMapping) -> Self {
        Self {
            k_s: m.k_s,
            x0: m.x0,
            r_min: m.workspace.r_min,
            r_max: m.workspace.r_max,
        }
    }

    /// The quadruped's one-device drive (`mapping::steer`): the handle drawn at a standing
    /// foot under the trunk, h below it, scaled by [`STEER_VIEW_GAIN`]; the legs' workspace
    /// radii.
    pub fn steer(d: &QuadrupedDescription) -> Self {
        Self {
            k_s: Vec2::new(STEER_VIEW_GAIN, STEER_VIEW_GAIN),
            x0: Vec2::new(0.0, -d.legs.height_m),
            r_min: d.workspace.r_min_m,
            r_max: d.workspace.r_max_m,
        }
    }

    /// A handle position in Ω drawn in B (x, z; y dropped).
    pub fn scale(&self, x_do: Vector3<f64>) -> Vec2 {
        self.k_s.component_mul(&Vec2::new(x_do[0], x_do[2])) + self.x0
    }

    /// The handle displacement (x, z in Ω) that moves its drawing by `d` in B.
    pub fn unscale_step(&self, d: Vec2) -> Vec2 {
        d.component_div(&self.k_s)
    }
}

/// What `state` says beside the sample: the hub's own status when it is sent.
#[derive(Debug, Clone)]
pub struct Status {
    /// The page's target of each device, Ω, m.
    pub targets: Vec<Vector3<f64>>,
    /// v, m/s, and CoT ([`LiveMetrics::values`]).
    pub motion: (f64, Option<f64>),
    /// The recording.
    pub recording: RecordingStatus,
    /// The loop's counters.
    pub loop_: LoopStatus,
    /// The client in control.
    pub controller: Option<u64>,
    /// The job running.
    pub busy: Option<&'static str>,
    /// The newest study's progress or result.
    pub study: Option<serde_json::Value>,
}

/// `state` for sample `s` of a robot drawn as `figure` whose handles the page draws by `view`
/// (every leg maps alike: `Mapper`'s note).
pub fn project(figure: &Figure, view: &HandleView, s: &Sample, status: Status) -> State {
    let r = &s.robot;
    let world = |p_b: Vec2| {
        let w = r.base.position + rotate(p_b, r.base.gamma);
        [w[0], w[1]]
    };
    let devices = (0..s.devices)
        .map(|i| {
            let d = &s.device[i];
            let target = status.targets.get(i).copied().unwrap_or_default();
            DeviceState {
                pos: d.position.into(),
                force: d.force.into(),
                target: target.into(),
                live: d.live,
                foot_target: world(s.leg[i].x_sat),
                handle_w: world(view.scale(d.position)),
                target_w: world(view.scale(target)),
                force_w: rotate(Vec2::new(d.force[0], d.force[2]), r.base.gamma).into(),
            }
        })
        .collect();
    State {
        t: s.t,
        tick_ns: s.woke_ns,
        base: [r.base.position[0], r.base.position[1], r.base.gamma],
        feet: (0..r.feet)
            .map(|i| [r.foot[i].in_world[0], r.foot[i].in_world[1]])
            .collect(),
        contacts: (0..r.feet).map(|i| r.foot[i].contact).collect(),
        devices,
        strips: wire_strips(figure, r),
        top: top_view(r),
        q_da: s.q_da[..r.joints].to_vec(),
        q_a: r.q_a[..r.joints].to_vec(),
        tau_j: r.tau_j[..r.joints].to_vec(),
        v: status.motion.0,
        cot: status.motion.1,
        recording: status.recording,
        loop_: status.loop_,
        controller: status.controller,
        busy: status.busy,
        study: status.study,
    }
}

/// A 3-D base's top view (none for the planar robots): its feet, the support polygon of those
/// in contact, the CoM and the ZMP on the ground, in W.
pub fn top_view(r: &RobotState) -> Option<TopView> {
    if !r.spatial.is_filled() {
        return None;
    }
    let [zx, zy] = r.spatial.zmp;
    Some(TopView {
        feet: r.foot[..r.feet]
            .iter()
            .map(|f| [f.in_world[0], f.lateral.in_world])
            .collect(),
        support: r.support().corners().iter().map(|p| [p[0], p[1]]).collect(),
        com: [r.com[0], r.spatial.com_y[0]],
        zmp: (zx.is_finite() && zy.is_finite()).then_some([zx, zy]),
        margin: r.spatial.margin.is_finite().then_some(r.spatial.margin),
    })
}

/// The loop's counters as `state` carries them (all zero when no loop runs).
pub fn loop_status(live: Option<&LiveStats>, dropped: u64, error: Option<String>) -> LoopStatus {
    let load = |f: fn(&LiveStats) -> &std::sync::atomic::AtomicU64| {
        live.map_or(0, |l| f(l).load(Ordering::Relaxed))
    };
    LoopStatus {
        ticks: load(|l| &l.ticks),
        overruns: load(|l| &l.overruns),
        stale: load(|l| &l.stale),
        rejected: load(|l| &l.rejected),
        dropped,
        period_us: load(|l| &l.last_period_ns) as f64 / 1e3,
        compute_us: load(|l| &l.last_compute_ns) as f64 / 1e3,
        error,
    }
}

/// `state`'s drawing as the wire carries it: each strip's points in W.
pub fn wire_strips(figure: &Figure, state: &RobotState) -> Vec<Vec<[f64; 2]>> {
    figure
        .draw(state)
        .strips()
        .iter()
        .map(|strip| strip.points().iter().map(|p| [p[0], p[1]]).collect())
        .collect()
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use super::*;
    use crate::config::RobotDescription;

    fn status() -> Status {
        Status {
            targets: vec![Vector3::new(0.01, 0.0, -0.03)],
            motion: (0.5, Some(1.5)),
            recording: RecordingStatus {
                active: false,
                file: None,
                rows: 0,
            },
            loop_: loop_status(None, 3, None),
            controller: Some(7),
            busy: Some("fit"),
            study: None,
        }
    }

    /// The hopper (K_S = 1, x_0 = (0, −0.22) m) with its base at (1, 0.5) m pitched by
    /// γ = π/2 (counter-clockwise: B's (x, z) is W's (−z, x)): each point of the view worked
    /// by hand.
    #[test]
    fn a_sample_is_drawn_through_the_base_into_w() {
        let robot = RobotDescription::load("hopper").unwrap();
        let mut s = Sample {
            t: 2.5,
            devices: 1,
            ..Sample::default()
        };
        s.robot.base.position = Vec2::new(1.0, 0.5);
        s.robot.base.gamma = FRAC_PI_2;
        s.device[0].position = Vector3::new(0.02, 0.0, 0.01);
        s.device[0].force = Vector3::new(3.0, 0.0, 4.0);
        s.leg[0].x_sat = Vec2::new(0.1, -0.2);
        let state = project(
            &Figure::new(&robot),
            &HandleView::leg(&robot.leg_mapping().unwrap()),
            &s,
            status(),
        );
        let d = &state.devices[0];
        let near = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-12;
        // Handle: x_in = (0.02, 0.01 − 0.22) in B.
        assert!(near(d.handle_w, [1.21, 0.52]), "{:?}", d.handle_w);
        // Target: (0.01, −0.03 − 0.22) in B.
        assert!(near(d.target_w, [1.25, 0.51]), "{:?}", d.target_w);
        assert!(near(d.foot_target, [1.2, 0.6]), "{:?}", d.foot_target);
        assert!(near(d.force_w, [-4.0, 3.0]), "{:?}", d.force_w);
        assert_eq!((d.target, d.force), ([0.01, 0.0, -0.03], [3.0, 0.0, 4.0]));
        assert_eq!(state.base, [1.0, 0.5, FRAC_PI_2]);
        assert_eq!((state.t, state.v, state.cot), (2.5, 0.5, Some(1.5)));
        assert_eq!((state.controller, state.busy), (Some(7), Some("fit")));
        assert_eq!((state.loop_.ticks, state.loop_.dropped), (0, 3));
    }

    /// v and CoT over the window: 1 m in 2 s at a cost of 2 kg × 9.81 m/s² × 1 m (CoT 1); what
    /// left the 3 s window no longer counts.
    #[test]
    fn live_metrics_follow_the_window() {
        let mut m = LiveMetrics::default();
        let mut at = |t: f64, x: f64, energy: f64| {
            let mut s = Sample {
                t,
                ..Sample::default()
            };
            s.robot.base.position = Vec2::new(x, 0.0);
            s.robot.energy = energy;
            m.mark(&s);
        };
        at(0.0, 5.0, 100.0);
        at(1.5, 0.0, 0.0);
        at(3.5, 1.0, 2.0 * 9.81);
        let (v, cot) = m.values(2.0);
        assert!((v - 0.5).abs() < 1e-12, "{v}");
        assert!((cot.unwrap() - 1.0).abs() < 1e-3, "{cot:?}");
    }
}
