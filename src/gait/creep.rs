//! The creep gait of "Quadruped Gait Learning: Design of Control System for Quadruped using
//! Central Pattern Generators" (its "Gait Pattern" slide): each leg's hip follows a
//! three-piece activation of period T, its knee a half sine while the hip swings forward,
//! the legs a quarter period apart, and a stance fraction β ≥ 0.75 keeps three feet on the
//! ground at every moment.
//!
//! With τ = (t − s_i T/4) mod T for the leg's slot s_i, the hip activation is
//!
//! - θ_h sin(τπ/(βT) + π) on 0 ≤ τ ≤ βT/2 (stance: 0 → −θ_h),
//! - θ_h sin(τπ/((1−β)T) + (3−4β)π/(2(1−β))) on βT/2 ≤ τ ≤ (2−β)T/2 (swing: −θ_h → +θ_h),
//! - θ_h sin(τπ/(βT) + (β−1)π/β) on (2−β)T/2 ≤ τ ≤ T (stance: +θ_h → 0),
//!
//! and the knee's θ_k sin(τπ/((1−β)T) − βπ/(2(1−β))) while the hip swings (0 otherwise): a
//! half sine over the swing, its peak at τ = T/2. The pieces join: −θ_h at βT/2, +θ_h at
//! (2−β)T/2, 0 at 0 and T.
//!
//! Chosen here where the slide is silent or loose (the next engineer: see also `cpg`'s note):
//!
//! - **The knee is shifted too.** The slide writes the knee in t, not t − iT/4, and so would
//!   lift every knee at once; τ is used for both, as the hip's shift and the half sine's
//!   interval (the hip's swing) require.
//! - **One sign for every leg.** The slide negates legs 2 and 3 (hip, and the knee's
//!   condition with it): its rear legs are mirrored. The quadruped's four legs share one
//!   joint convention (`kinematics::leg3`: angles from −z towards +x), so every leg takes the
//!   first form: in stance the hip angle falls, the foot moves back under the hip and the
//!   trunk forwards.
//! - **The order is the lateral sequence** RL → FL → RR → FR (slots 0, 1, 2, 3): each hind
//!   foot followed by the fore foot of its own side, the statically most stable creep of
//!   McGhee and Frank (1968); the slide gives no mapping from i to legs.
//! - Activations are offsets from a standing posture; θ_h, θ_k, T and β are the gait's
//!   parameters (the slide gives no values).
//! - **The body shift** ([`BodyShift`]; the slide reports the toppling towards the swinging
//!   leg and no remedy). With one leg up the feet left form a triangle whose long side is a
//!   diagonal of the stance through the trunk's middle: a centred CoM sits on it, margin 0.
//!   The trunk is moved, relative to its feet, away from the swinging leg: sideways towards
//!   the other side while a left or a right leg swings (both left legs swing in turn, RL then
//!   FL: a lateral shift of period T centred between their swings), and fore and aft away from
//!   it (a hind leg's swing, then a fore leg's: a fore-aft shift of period T/2). Sinusoids
//!   rather than steps: a step of the trunk in a four-legged phase this short (T/4 − (1−β)T)
//!   would throw the ZMP out of the support with the acceleration it takes.

use std::f64::consts::PI;

use super::LEGS;

/// Each leg's slot in the sequence (legs in the CPG report's order FR, FL, RR, RL): RL
/// first, then FL, RR, FR.
pub const SLOTS: [u32; LEGS] = [3, 1, 2, 0];

/// The creep gait's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Creep {
    /// T, the stride period, s.
    pub period: f64,
    /// β, the stance fraction (≥ 0.75: at most one leg in swing).
    pub beta: f64,
    /// θ_h, the hip's amplitude, rad.
    pub hip: f64,
    /// θ_k, the knee's amplitude, rad.
    pub knee: f64,
}

/// What one leg does at one moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Activation {
    /// The hip's offset from the standing posture, rad.
    pub hip: f64,
    /// The knee's, rad.
    pub knee: f64,
    /// Whether the leg swings (its foot in the air).
    pub swing: bool,
}

/// The trunk's shift relative to its feet, in the trunk's frame (the module's note).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyShift {
    /// The fore-aft amplitude, m.
    pub fore_aft: f64,
    /// The lateral amplitude, m.
    pub lateral: f64,
}

impl BodyShift {
    /// The shift (x forward, y left) at `t` s of `gait`: x = a cos(4π(t − T/2)/T), largest
    /// forward at the middle of RL's swing (τ = T/2 of slot 0) and of RR's, backward at FL's
    /// and FR's; y = −b cos(2π(t − 5T/8)/T), rightwards most at the middle between the left
    /// legs' swings (slots 0 and 1: T/2 and 3T/4), leftwards between the right legs'.
    pub fn at(&self, gait: &Creep, t: f64) -> [f64; 2] {
        let period = gait.period;
        [
            self.fore_aft * (4.0 * PI * (t - period / 2.0) / period).cos(),
            -self.lateral * (2.0 * PI * (t - 5.0 * period / 8.0) / period).cos(),
        ]
    }
}

impl Creep {
    /// Leg `leg`'s activation at `t` s.
    pub fn at(&self, leg: usize, t: f64) -> Activation {
        let (period, beta) = (self.period, self.beta);
        let tau = (t - f64::from(SLOTS[leg]) * period / 4.0).rem_euclid(period);
        let lift = beta * period / 2.0;
        let land = (2.0 - beta) * period / 2.0;
        let swing_rate = PI / ((1.0 - beta) * period);
        if tau < lift {
            Activation {
                hip: self.hip * (tau * PI / (beta * period) + PI).sin(),
                knee: 0.0,
                swing: false,
            }
        } else if tau <= land {
            Activation {
                hip: self.hip
                    * (tau * swing_rate + (3.0 - 4.0 * beta) * PI / (2.0 * (1.0 - beta))).sin(),
                knee: self.knee * (tau * swing_rate - beta * PI / (2.0 * (1.0 - beta))).sin(),
                swing: true,
            }
        } else {
            Activation {
                hip: self.hip * (tau * PI / (beta * period) + (beta - 1.0) * PI / beta).sin(),
                knee: 0.0,
                swing: false,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GAIT: Creep = Creep {
        period: 2.0,
        beta: 0.8,
        hip: 0.3,
        knee: 0.5,
    };

    /// The pieces join where the module doc says: RL (slot 0) at 0, βT/2 = 0.8 s,
    /// (2−β)T/2 = 1.2 s and T; the knee peaks at T/2 = 1 s.
    #[test]
    fn the_pieces_join() {
        let rl = |t: f64| GAIT.at(3, t);
        let near = |a: f64, b: f64| (a - b).abs() < 1e-9;
        assert!(near(rl(0.0).hip, 0.0));
        for (t, hip) in [(0.8, -0.3), (1.2, 0.3), (2.0 - 1e-12, 0.0)] {
            assert!(
                near(rl(t - 1e-12).hip, hip) && near(rl(t + 1e-12).hip, hip),
                "{t}"
            );
        }
        assert!(near(rl(1.0).knee, 0.5) && near(rl(1.0).hip, 0.0));
        assert!(near(rl(0.8 + 1e-12).knee, 0.0) && near(rl(1.2 - 1e-12).knee, 0.0));
        assert!(!rl(0.5).swing && rl(1.0).swing && !rl(1.5).swing);
    }

    /// Sampled every ms over two strides: never more than one leg swings at β = 0.8, each
    /// swings (1 − β)T = 0.4 s of every 2 s, and their swings begin RL, FL, RR, FR a quarter
    /// period apart.
    #[test]
    fn one_leg_swings_at_a_time_in_the_lateral_sequence() {
        let mut swung = [0_u32; LEGS];
        let mut starts: Vec<(f64, usize)> = Vec::new();
        let mut was = [false; LEGS];
        for tick in 0..4000 {
            let t = f64::from(tick) * 1e-3;
            let now: Vec<bool> = (0..LEGS).map(|leg| GAIT.at(leg, t).swing).collect();
            assert!(now.iter().filter(|s| **s).count() <= 1, "{t}: {now:?}");
            for leg in 0..LEGS {
                swung[leg] += u32::from(now[leg]);
                // A leg already swinging at 0 did not start then.
                if now[leg] && !was[leg] && tick > 0 {
                    starts.push((t, leg));
                }
                was[leg] = now[leg];
            }
        }
        assert!(swung.iter().all(|n| n.abs_diff(800) <= 2), "{swung:?}");
        // RL's swing starts at βT/2 = 0.8 s, FL's 0.5 s later, RR's, FR's (at 2.3 s, and so
        // 0.3 s: the sequence is cyclic).
        let first = starts.iter().position(|(_, leg)| *leg == 3).unwrap();
        let order: Vec<usize> = starts[first..]
            .iter()
            .map(|(_, leg)| *leg)
            .take(4)
            .collect();
        assert_eq!(order, [3, 1, 2, 0], "{starts:?}");
        assert!((starts[first].0 - 0.8).abs() < 2e-3, "{starts:?}");
        assert!(starts
            .windows(2)
            .all(|w| ((w[1].0 - w[0].0) - 0.5).abs() < 2e-3));
    }

    /// At the middle of each swing the trunk is shifted away from the swinging leg: forward
    /// for a hind leg, back for a fore leg, right for a left leg, left for a right one.
    #[test]
    fn the_body_shift_leans_away_from_the_swinging_leg() {
        let shift = BodyShift {
            fore_aft: 0.03,
            lateral: 0.04,
        };
        for (leg, slot) in SLOTS.iter().enumerate() {
            let middle = f64::from(*slot) * GAIT.period / 4.0 + GAIT.period / 2.0;
            assert!(GAIT.at(leg, middle).swing);
            let [x, y] = shift.at(&GAIT, middle);
            let (fore, left) = (leg < 2, leg % 2 == 1);
            assert!(
                (x < 0.0) == fore && (x.abs() - 0.03).abs() < 1e-12,
                "{leg}: x = {x}"
            );
            assert!((y < 0.0) == left && y.abs() > 0.04 * 0.7, "{leg}: y = {y}");
        }
    }
}
