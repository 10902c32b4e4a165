//! One device steering the quadruped's CPG gait (the one-device drive; the page's pointer
//! drives it so too): the handle's forward displacement is the speed (the step's length and,
//! with it, the network's frequency: a rate command, as a joystick's), its lateral one the
//! turn (one side's steps longer than the other's), its vertical one the body's height.
//!
//! The handle at its zero stands the robot square: no step, no lift. Turning needs steps,
//! so it turns only while it walks. A handle that falls silent leaves the gait fading to
//! standing over [`STAND_S`] ([`SteerMapping::fade`]), so that its feet do not jump.

use nalgebra::Vector3;

use crate::gait::cpg::Steer;
use crate::mapping::pairs::is_left;

/// How long a silent handle's gait takes to fade to standing, s.
pub const STAND_S: f64 = 0.5;

/// The handle's ranges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteerMapping {
    /// The handle's x for full speed (the gait's own step and frequency), m.
    pub speed_full_m: f64,
    /// Its y for a full turn (one side's steps doubled, the other's stopped), m.
    pub turn_full_m: f64,
    /// The body's height change per metre of handle z, m/m.
    pub height_gain: f64,
    /// The body's height change's range, m.
    pub height_range_m: (f64, f64),
}

/// A handle pose that is not finite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("x_do is not finite")]
pub struct NonFinite;

impl SteerMapping {
    /// The steer for handle pose `x_do` (Ω, m): with u = x / x_full and v = y / y_full, each
    /// clamped to [−1, 1], leg steps u (1 ± v) (the right legs' +, so a handle moved left
    /// turns the robot left), lift |u|, the network at 0.5 + 0.5 |u| of its rate, and the
    /// body raised by the height gain times z, within its range.
    pub fn steer(&self, x_do: Vector3<f64>) -> Result<Steer, NonFinite> {
        if !x_do.iter().all(|v| v.is_finite()) {
            return Err(NonFinite);
        }
        let u = (x_do[0] / self.speed_full_m).clamp(-1.0, 1.0);
        let v = (x_do[1] / self.turn_full_m).clamp(-1.0, 1.0);
        let (lo, hi) = self.height_range_m;
        Ok(Steer {
            step: std::array::from_fn(|leg| {
                let side = if is_left(leg) { -1.0 } else { 1.0 };
                u * (1.0 + side * v)
            }),
            lift: u.abs(),
            height_m: (self.height_gain * x_do[2]).clamp(lo, hi),
            rate: 0.5 + 0.5 * u.abs(),
        })
    }

    /// Standing at body height `height_m` (no step, no lift): where a silent handle's gait
    /// ends.
    pub fn stand(height_m: f64) -> Steer {
        Self::fade(&Steer::AS_IS, 0.0, height_m)
    }

    /// `steer` the fraction `k` of the way from standing (at body height `height_m`) to
    /// itself: its steps and lift times k, its rate that far from standing's 0.5.
    pub fn fade(steer: &Steer, k: f64, height_m: f64) -> Steer {
        let k = k.clamp(0.0, 1.0);
        Steer {
            step: steer.step.map(|s| s * k),
            lift: steer.lift * k,
            height_m,
            rate: 0.5 + (steer.rate - 0.5) * k,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mapping() -> SteerMapping {
        SteerMapping {
            speed_full_m: 0.04,
            turn_full_m: 0.04,
            height_gain: 0.5,
            height_range_m: (-0.05, 0.03),
        }
    }

    /// By hand: at zero the robot stands; 2 cm forward is half speed (steps ×0.5, lift 0.5,
    /// rate 0.75); 1 cm left on top makes the right legs' steps 0.5 × 1.25 and the left's
    /// 0.5 × 0.75; 20 cm up is clamped to the 3 cm the range allows; half speed half faded
    /// is a quarter.
    #[test]
    fn the_handle_steers_by_hand() {
        let m = mapping();
        assert_eq!(m.steer(Vector3::zeros()).unwrap(), SteerMapping::stand(0.0));
        let half = m.steer(Vector3::new(0.02, 0.0, 0.0)).unwrap();
        assert_eq!(half.step, [0.5; 4]);
        assert_eq!((half.lift, half.rate), (0.5, 0.75));
        let turning = m.steer(Vector3::new(0.02, 0.01, 0.2)).unwrap();
        assert_eq!(turning.step, [0.625, 0.375, 0.625, 0.375]);
        assert_eq!(turning.height_m, 0.03);
        assert_eq!(m.steer(Vector3::new(f64::NAN, 0.0, 0.0)), Err(NonFinite));
        assert_eq!(
            m.steer(Vector3::new(-1.0, 0.0, 0.0)).unwrap().step,
            [-1.0; 4]
        );
        // Half faded: steps and lift halved, the rate half way back to standing's 0.5.
        let faded = SteerMapping::fade(&half, 0.5, 0.01);
        assert_eq!(faded.step, [0.25; 4]);
        assert_eq!(
            (faded.lift, faded.rate, faded.height_m),
            (0.25, 0.625, 0.01)
        );
    }
}
