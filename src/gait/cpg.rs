//! Gaits from a central pattern generator: the coupled Hopf oscillators of "Quadruped
//! Locomotion with Central Pattern Generators and Deep Reinforcement Learning" (EPFL
//! MICRO-507, §2), one per leg in its order FR, FL, RR, RL (§1.2.1), integrated as its
//! Listing 2.1 does (forward Euler, phases kept in [0, 2π)), each mapped to its foot's target
//! in the leg's hip frame (eqs. 2.3–2.4), and the report's gaits as named presets (§2.3).
//!
//! Where the report is loose, chosen here (and why):
//!
//! - **Swing and stance.** ω_swing while 0 ≤ θ ≤ π and ω_stance otherwise (Listing 2.1,
//!   lines 41–44); the foot is in swing where sin θ > 0 (eq. 2.4). Stance therefore lasts
//!   π/ω_stance and swing π/ω_swing: the slow trot's stride is 1/3 + 1/12 s = 0.417 s. The
//!   report's "0.67 s stance, 0.17 s swing" are 2π/ω, twice what its own equations give.
//! - **The walk is a diagonal-sequence walk.** Eq. 2.2's coupling term sin(θ_j − θ_i − φ_ij)
//!   drives θ_j − θ_i to φ_ij. With §2.2.1's φ_walk, RL runs a quarter cycle ahead of FR and
//!   RR a quarter behind, so the feet lift off FR → RR → FL → RL: each hind foot is followed
//!   by the *opposite* fore foot, a diagonal sequence, although §2.3.3 calls its walk a
//!   lateral-sequence walk. The network and the matrix are kept exactly as written (they are
//!   what the report simulated and measured); the preset is named for what it does
//!   (`walk-fast`, `walk-slow`, documented as diagonal) and the footfall order is tested.
//!   Reading φ_ij with the opposite sign (φ_walkᵀ) would give the lateral sequence.
//! - **Gains.** Table 2.2 for the slow trot and the pace (§2.3.2: "the same as for the slow
//!   trot"); table 2.3 (K_d,c = 100) for the fast trot and the bound, whose frequencies are the
//!   fast trot's (§2.3.4 says only "the same as for the trot"); table 2.4 for the fast walk,
//!   and for the slow walk the same with its two 72s made 70 (§2.3.3's "q1 and q2", in
//!   §1.2.1's names q0..q2 the thigh and the calf, which is where table 2.4's 72s stand).

use std::f64::consts::{PI, TAU};
use std::fmt;
use std::str::FromStr;

pub use super::LEGS;

/// Table 2.1: α, the amplitude's rate of convergence, 1/s (Listing 2.1 hard-codes it).
pub const ALPHA: f64 = 50.0;

/// Table 2.1: the integration step, s.
pub const DT: f64 = 0.001;

/// The four footfall patterns of §2.2.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pattern {
    /// Diagonal pairs FR+RL and FL+RR, half a cycle apart.
    Trot,
    /// Lateral pairs FR+RR and FL+RL, half a cycle apart.
    Pace,
    /// Fore pair FR+FL and hind pair RR+RL, half a cycle apart.
    Bound,
    /// One leg after another, a quarter cycle apart: FR → RR → FL → RL (the module's note).
    Walk,
}

impl Pattern {
    /// §2.2.1: φ_ij, the phase offset between leg i and leg j, rad (skew-symmetric).
    pub fn phase_offsets(self) -> [[f64; LEGS]; LEGS] {
        const H: f64 = PI / 2.0;
        match self {
            Self::Walk => [
                [0.0, -PI, -H, H],
                [PI, 0.0, H, -H],
                [H, -H, 0.0, PI],
                [-H, H, -PI, 0.0],
            ],
            Self::Trot => [
                [0.0, -PI, -PI, 0.0],
                [PI, 0.0, 0.0, PI],
                [PI, 0.0, 0.0, PI],
                [0.0, -PI, -PI, 0.0],
            ],
            Self::Pace => [
                [0.0, PI, 0.0, PI],
                [-PI, 0.0, -PI, 0.0],
                [0.0, PI, 0.0, PI],
                [-PI, 0.0, -PI, 0.0],
            ],
            Self::Bound => [
                [0.0, 0.0, PI, PI],
                [0.0, 0.0, PI, PI],
                [-PI, -PI, 0.0, 0.0],
                [-PI, -PI, 0.0, 0.0],
            ],
        }
    }
}

/// The oscillators' parameters (eqs. 2.1–2.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hopf {
    /// μ: the squared amplitude of the limit cycle (table 2.1: 1).
    pub mu: f64,
    /// w_ij, one for every pair (table 2.1: 1), 1/s.
    pub coupling: f64,
    /// ω_stance, rad/s.
    pub omega_stance: f64,
    /// ω_swing, rad/s.
    pub omega_swing: f64,
}

/// The foot's path in its hip frame (eqs. 2.3–2.4), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootPath {
    /// d_step: half the step's length at r = 1.
    pub d_step: f64,
    /// g_c: the greatest ground clearance in swing.
    pub g_c: f64,
    /// g_p: the greatest ground penetration in stance.
    pub g_p: f64,
    /// h: the robot's height, the hip above the ground (table 2.1: 0.25).
    pub h: f64,
}

/// The rigid robot's controller (001's tables 2.2–2.4): a joint PD and a Cartesian PD on the
/// foot, τ = K_p (q_d − q) − K_d q̇ + Jᵀ (K_p,c (p_d − p) − K_d,c v).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Joint K_p (abduction, hip, knee), N m/rad.
    pub kp: [f64; 3],
    /// Joint K_d, N m s/rad.
    pub kd: [f64; 3],
    /// K_p,c on x, y and z, N/m.
    pub kp_c: f64,
    /// K_d,c, N s/m.
    pub kd_c: f64,
}

/// A gait: the pattern, the oscillators, the feet's path and the rigid robot's gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gait {
    /// Which legs move together.
    pub pattern: Pattern,
    /// The oscillators.
    pub hopf: Hopf,
    /// The feet.
    pub path: FootPath,
    /// The rigid setting's controller.
    pub gains: Gains,
    /// The trunk's attitude fed back into the feet (telerun's, not the report's).
    pub attitude: Attitude,
}

/// A trunk-attitude term on a gait's feet, which the CPG report does not have: each foot's
/// target height moves by `roll_m_per_rad` · roll on the left legs (minus on the right) and by
/// −`pitch_m_per_rad` · pitch on the front legs (plus at the rear), so that the low side's legs
/// push and the high side's give, levelling the trunk. Only the pace has one
/// ([`Preset::gait`]): on the elastic robot it rolls over sideways within 2 s without it
/// (roll 1.14 rad at the fall), and runs with 0.2 m/rad (0.1 is too little, 0.5 stops it
/// walking).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Attitude {
    /// m of foot height per rad of roll.
    pub roll_m_per_rad: f64,
    /// m of foot height per rad of pitch.
    pub pitch_m_per_rad: f64,
}

/// Table 2.2.
const TABLE_2_2: Gains = Gains {
    kp: [150.0, 70.0, 70.0],
    kd: [5.0, 1.0, 1.0],
    kp_c: 2500.0,
    kd_c: 40.0,
};

/// Table 2.3: table 2.2 with K_d,c = 100.
const TABLE_2_3: Gains = Gains {
    kd_c: 100.0,
    ..TABLE_2_2
};

/// Table 2.4 with table 2.2's Cartesian gains ("the same as the pace gait").
const TABLE_2_4: Gains = Gains {
    kp: [150.0, 72.0, 72.0],
    kd: [2.0, 1.0, 1.0],
    ..TABLE_2_2
};

impl Gait {
    /// The names of the parameters an optimisation searches (Θ of a CPG gait): the
    /// oscillators' frequencies and coupling, the feet's path.
    pub const THETA: [&'static str; 7] = [
        "omega_stance",
        "omega_swing",
        "coupling",
        "d_step",
        "g_c",
        "g_p",
        "h",
    ];

    /// Parameter `name` of [`Gait::THETA`], or `None` if there is none of that name.
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "omega_stance" => self.hopf.omega_stance,
            "omega_swing" => self.hopf.omega_swing,
            "coupling" => self.hopf.coupling,
            "d_step" => self.path.d_step,
            "g_c" => self.path.g_c,
            "g_p" => self.path.g_p,
            "h" => self.path.h,
            _ => return None,
        })
    }

    /// Sets parameter `name` of [`Gait::THETA`]; `None` if there is none of that name.
    pub fn set(&mut self, name: &str, value: f64) -> Option<()> {
        let slot = match name {
            "omega_stance" => &mut self.hopf.omega_stance,
            "omega_swing" => &mut self.hopf.omega_swing,
            "coupling" => &mut self.hopf.coupling,
            "d_step" => &mut self.path.d_step,
            "g_c" => &mut self.path.g_c,
            "g_p" => &mut self.path.g_p,
            "h" => &mut self.path.h,
            _ => return None,
        };
        *slot = value;
        Some(())
    }

    /// The stride period, s: a cycle of θ, π at ω_swing and π at ω_stance (eq. 2.2 with the
    /// network locked, each oscillator at its own rate).
    pub fn stride_s(&self) -> f64 {
        PI / self.hopf.omega_swing + PI / self.hopf.omega_stance
    }

    /// The share of a stride in stance, π/ω_stance over the stride: the duty factor the
    /// pattern commands.
    pub fn duty_factor(&self) -> f64 {
        PI / self.hopf.omega_stance / self.stride_s()
    }
}

/// The presets of §2.3, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// §2.3.1, the slower trot: 3π/12π, g_c 0.03, d_step 0.03, g_p 0.01, table 2.2.
    TrotSlow,
    /// §2.3.1, the faster trot: 5π/15π, g_c 0.05, d_step 0.03, g_p 0.01, table 2.3.
    TrotFast,
    /// §2.3.2: 4π/12π, g_c 0.05, d_step 0.04, g_p 0.01, table 2.2; with telerun's roll term
    /// ([`Attitude`]).
    Pace,
    /// §2.3.3, the faster (diagonal-sequence) walk: 3π/12π, 0.03, 0.03, 0.01, table 2.4.
    WalkFast,
    /// §2.3.3, the slower walk: π/4π, otherwise the faster walk's (K_p 72 → 70).
    WalkSlow,
    /// §2.3.4: 5π/15π, g_c 0.03, d_step 0.03, g_p 0.005, table 2.3.
    Bound,
}

impl Preset {
    /// Every preset, in the report's order.
    pub const ALL: [Self; 6] = [
        Self::TrotSlow,
        Self::TrotFast,
        Self::Pace,
        Self::WalkFast,
        Self::WalkSlow,
        Self::Bound,
    ];

    /// Its name (`trot-slow`, …).
    pub const fn name(self) -> &'static str {
        match self {
            Self::TrotSlow => "trot-slow",
            Self::TrotFast => "trot-fast",
            Self::Pace => "pace",
            Self::WalkFast => "walk-fast",
            Self::WalkSlow => "walk-slow",
            Self::Bound => "bound",
        }
    }

    /// Its gait, with table 2.1's μ = 1, coupling 1 and h = 0.25 m.
    pub fn gait(self) -> Gait {
        let (pattern, stance, swing, g_c, d_step, g_p, gains) = match self {
            Self::TrotSlow => (Pattern::Trot, 3.0, 12.0, 0.03, 0.03, 0.01, TABLE_2_2),
            Self::TrotFast => (Pattern::Trot, 5.0, 15.0, 0.05, 0.03, 0.01, TABLE_2_3),
            Self::Pace => (Pattern::Pace, 4.0, 12.0, 0.05, 0.04, 0.01, TABLE_2_2),
            Self::WalkFast => (Pattern::Walk, 3.0, 12.0, 0.03, 0.03, 0.01, TABLE_2_4),
            Self::WalkSlow => (
                Pattern::Walk,
                1.0,
                4.0,
                0.03,
                0.03,
                0.01,
                Gains {
                    kp: [150.0, 70.0, 70.0],
                    ..TABLE_2_4
                },
            ),
            Self::Bound => (Pattern::Bound, 5.0, 15.0, 0.03, 0.03, 0.005, TABLE_2_3),
        };
        Gait {
            pattern,
            hopf: Hopf {
                mu: 1.0,
                coupling: 1.0,
                omega_stance: stance * PI,
                omega_swing: swing * PI,
            },
            path: FootPath {
                d_step,
                g_c,
                g_p,
                h: 0.25,
            },
            gains,
            attitude: Attitude {
                roll_m_per_rad: if self == Self::Pace { 0.2 } else { 0.0 },
                pitch_m_per_rad: 0.0,
            },
        }
    }
}

/// A name that is no preset.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}`: no such CPG gait (trot-slow, trot-fast, pace, walk-fast, walk-slow, bound)")]
pub struct UnknownPreset(pub String);

impl FromStr for Preset {
    type Err = UnknownPreset;

    fn from_str(name: &str) -> Result<Self, UnknownPreset> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| UnknownPreset(name.to_string()))
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How a handle steers a CPG gait while it runs (telerun's one-device drive of the quadruped,
/// not the report's): each leg's step scaled (signed: backwards below zero; the two sides
/// apart to turn), the feet's lift scaled (zero: they stay down), the body raised, and the
/// network's time run faster or slower (its ω and its coupling's pull together).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Steer {
    /// Per leg, the factor on eq. 2.3's d_step.
    pub step: [f64; LEGS],
    /// The factor on eq. 2.4's g_c and g_p.
    pub lift: f64,
    /// Added to h, m.
    pub height_m: f64,
    /// The network's time per second, 1 as the gait is.
    pub rate: f64,
}

impl Steer {
    /// The gait as it is.
    pub const AS_IS: Self = Self {
        step: [1.0; LEGS],
        lift: 1.0,
        height_m: 0.0,
        rate: 1.0,
    };

    /// Eq. 2.3–2.4 steered: leg `leg`'s foot target (x, z) from the network's `target` for a
    /// gait of robot height `h`: x scaled by its step, the lift above (or press below) −h
    /// scaled, the whole moved down by the height.
    pub fn foot(&self, leg: usize, target: [f64; 2], h: f64) -> [f64; 2] {
        if *self == Self::AS_IS {
            return target;
        }
        [
            target[0] * self.step[leg],
            -(h + self.height_m) + (target[1] + h) * self.lift,
        ]
    }
}

/// The network: one oscillator per leg, r_i and θ_i.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    hopf: Hopf,
    path: FootPath,
    phi: [[f64; LEGS]; LEGS],
    r: [f64; LEGS],
    theta: [f64; LEGS],
}

impl Network {
    /// `gait`'s network starting at amplitudes `r` and phases `theta` (rad, any value: kept
    /// in [0, 2π)).
    pub fn new(gait: &Gait, r: [f64; LEGS], theta: [f64; LEGS]) -> Self {
        Self {
            hopf: gait.hopf,
            path: gait.path,
            phi: gait.pattern.phase_offsets(),
            r,
            theta: theta.map(|t| t.rem_euclid(TAU)),
        }
    }

    /// The amplitudes r_i.
    pub fn r(&self) -> [f64; LEGS] {
        self.r
    }

    /// The phases θ_i, rad in [0, 2π).
    pub fn theta(&self) -> [f64; LEGS] {
        self.theta
    }

    /// Eqs. 2.1–2.2, one forward Euler step of `dt` s from the current state of every
    /// oscillator (Listing 2.1): ṙ_i = α(μ − r_i²) r_i and
    /// θ̇_i = ω_i + Σ_{j≠i} r_j w_ij sin(θ_j − θ_i − φ_ij), ω_i = ω_swing on 0 ≤ θ_i ≤ π and
    /// ω_stance beyond.
    pub fn step(&mut self, dt: f64) {
        let (r, theta) = (self.r, self.theta);
        for i in 0..LEGS {
            let r_dot = ALPHA * (self.hopf.mu - r[i] * r[i]) * r[i];
            let omega = if theta[i] <= PI {
                self.hopf.omega_swing
            } else {
                self.hopf.omega_stance
            };
            let coupling: f64 = (0..LEGS)
                .filter(|&j| j != i)
                .map(|j| r[j] * self.hopf.coupling * (theta[j] - theta[i] - self.phi[i][j]).sin())
                .sum();
            self.r[i] = r[i] + r_dot * dt;
            self.theta[i] = (theta[i] + (omega + coupling) * dt).rem_euclid(TAU);
        }
    }

    /// Whether leg `leg`'s foot is in swing (eq. 2.4: sin θ > 0).
    pub fn in_swing(&self, leg: usize) -> bool {
        self.theta[leg].sin() > 0.0
    }

    /// Eqs. 2.3–2.4: each foot's target (x forward, z up) in its hip frame, m:
    /// x = −d_step r cos θ; z = −h + g_c sin θ in swing, −h + g_p sin θ in stance.
    pub fn foot_targets(&self) -> [[f64; 2]; LEGS] {
        std::array::from_fn(|i| {
            let (s, c) = self.theta[i].sin_cos();
            let lift = if s > 0.0 {
                self.path.g_c
            } else {
                self.path.g_p
            };
            [-self.path.d_step * self.r[i] * c, -self.path.h + lift * s]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every phase matrix is skew-symmetric (§2.2.1) and consistent with one set of phases:
    /// φ_ij = φ_0j − φ_0i modulo 2π.
    #[test]
    fn the_phase_matrices_are_skew_and_consistent() {
        for pattern in [Pattern::Trot, Pattern::Pace, Pattern::Bound, Pattern::Walk] {
            let phi = pattern.phase_offsets();
            for i in 0..LEGS {
                for j in 0..LEGS {
                    assert_eq!(phi[i][j], -phi[j][i], "{pattern:?} {i} {j}");
                    let via_fr = (phi[0][j] - phi[0][i] - phi[i][j]).rem_euclid(TAU);
                    assert!(via_fr.min(TAU - via_fr) < 1e-12, "{pattern:?} {i} {j}");
                }
            }
        }
    }

    /// Eqs. 2.3–2.4 at the four quarter phases of the slow trot (d_step 0.03, g_c 0.03,
    /// g_p 0.01, h 0.25, r = 1): liftoff behind the hip, the top of the swing above it,
    /// touchdown ahead, the deepest of the stance below it.
    #[test]
    fn the_foot_follows_eqs_2_3_and_2_4() {
        let gait = Preset::TrotSlow.gait();
        let quarter = [0.0, PI / 2.0, PI, 1.5 * PI];
        let network = Network::new(&gait, [1.0; LEGS], quarter);
        let expected = [[-0.03, -0.25], [0.0, -0.22], [0.03, -0.25], [0.0, -0.26]];
        for (got, want) in network.foot_targets().iter().zip(expected) {
            assert!(
                (got[0] - want[0]).abs() < 1e-12 && (got[1] - want[1]).abs() < 1e-12,
                "{got:?} vs {want:?}"
            );
        }
        // sin π is 1.2e-16 in floating point: the boundary itself is left out.
        assert_eq!([0, 1, 3].map(|i| network.in_swing(i)), [false, true, false]);
    }

    /// Without coupling, one oscillator's stride is π/ω_swing + π/ω_stance: 1/12 + 1/3 s for
    /// the slow trot, 416.7 ms. Listing 2.1's Euler step chooses ω at the step's start, so
    /// from θ = 0 the swing takes the 84 ticks with θ ≤ π (12π × 1 ms = 0.0377 rad each,
    /// ending 0.025 rad past π) and the stance the 331 ticks of 3π × 1 ms that reach 2π from
    /// there: the first stride ends at tick 415, and every later one within a tick of it.
    /// r settles at √μ = 1 from 0.1.
    #[test]
    fn an_uncoupled_stride_lasts_a_swing_and_a_stance() {
        let gait = Gait {
            hopf: Hopf {
                coupling: 0.0,
                ..Preset::TrotSlow.gait().hopf
            },
            ..Preset::TrotSlow.gait()
        };
        let mut network = Network::new(&gait, [0.1; LEGS], [0.0; LEGS]);
        let mut wraps: Vec<u32> = Vec::new();
        for tick in 1..=2000 {
            let before = network.theta()[0];
            network.step(DT);
            if network.theta()[0] < before {
                wraps.push(tick);
            }
        }
        assert_eq!(wraps[0], 415, "{wraps:?}");
        assert!(
            wraps.windows(2).all(|w| (w[1] - w[0]).abs_diff(415) <= 1),
            "{wraps:?}"
        );
        assert!((network.r()[0] - 1.0).abs() < 1e-9, "{:?}", network.r());
    }

    #[test]
    fn presets_are_found_by_name() {
        for p in Preset::ALL {
            assert_eq!(p.name().parse::<Preset>(), Ok(p));
        }
        assert!("gallop"
            .parse::<Preset>()
            .unwrap_err()
            .to_string()
            .contains("trot-slow"));
    }
}
