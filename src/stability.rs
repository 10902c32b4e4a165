//! A legged robot's static and dynamic stability, as the creep gait of "Quadruped Gait
//! Learning: Design of Control System for Quadruped using Central Pattern Generators" (its
//! ZMP and fitness slides) measures it: the support polygon of the feet in contact, the zero
//! moment point (ZMP) of the whole multibody's motion, the centre of pressure (CoP) of the
//! feet's contact forces, and the stability margin, the signed distance from a point to the
//! nearest edge of the support polygon. A leaf: it depends on nothing else in telerun.
//!
//! Frames: W, z up, the ground the plane z = 0; points in the ground plane are (x, y), m.
//!
//! Why the ZMP and the CoP are two numbers: on rigid flat ground they are the same point
//! (the ZMP is where the contact forces' resultant must act for the motion observed). Here
//! they are computed from different things, the ZMP from the bodies' accelerations and the
//! CoP from the compliant pads' forces, which act a few mm below z = 0 with tangential
//! components (a moment the plane formula leaves out) at points that move over the interval
//! the accelerations span; the gap measures those (on the creeping quadruped, four feet down:
//! 0.3 mm median, 0.7 mm at most, `tests/it/quadruped.rs`).
//!
//! Hand-written rather than parry's `convex_hull2` and `ConvexPolygon` (already built for
//! rapier): those allocate on every call, and this runs on the loop's thread every tick,
//! where nothing allocates. Four points need a few lines on the stack.

use nalgebra::{Vector2, Vector3};

/// The most feet a support polygon is made of.
pub const MAX_FEET: usize = 4;

/// A point of the ground plane, m.
pub type Point = Vector2<f64>;

/// The feet in contact, as the ground supports them: their convex hull, counter-clockwise,
/// held on the stack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Support {
    corners: [Point; MAX_FEET],
    len: usize,
}

impl Support {
    /// The convex hull of `feet` (their positions projected onto the ground; at most
    /// [`MAX_FEET`], the rest ignored). Coincident and collinear feet leave fewer corners:
    /// two for a support line, one for a single foot.
    pub fn of(feet: &[Point]) -> Self {
        let mut points = [Point::zeros(); MAX_FEET];
        let n = feet.len().min(MAX_FEET);
        points[..n].copy_from_slice(&feet[..n]);
        let points = &mut points[..n];
        points.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        // Andrew's monotone chain: the lower hull left to right, then the upper right to
        // left; a corner that does not turn left is dropped.
        let mut hull = [Point::zeros(); 2 * MAX_FEET];
        let mut len = 0;
        for pass in 0..2 {
            let start = len;
            for k in 0..n {
                let p = if pass == 0 {
                    points[k]
                } else {
                    points[n - 1 - k]
                };
                while len >= start + 2 && cross(hull[len - 2], hull[len - 1], p) <= 1e-12 {
                    len -= 1;
                }
                hull[len] = p;
                len += 1;
            }
            // The last point of each chain is the first of the other.
            len = len.saturating_sub(1);
        }
        let mut corners = [Point::zeros(); MAX_FEET];
        // One foot (or all at one place): the chains leave nothing; keep the point.
        let len = match (n, len) {
            (0, _) => 0,
            (_, 0) => {
                corners[0] = points[0];
                1
            }
            (_, len) => {
                corners[..len].copy_from_slice(&hull[..len]);
                len
            }
        };
        Self { corners, len }
    }

    /// Its corners, counter-clockwise.
    pub fn corners(&self) -> &[Point] {
        &self.corners[..self.len]
    }

    /// The stability margin of `p`: inside a polygon, its distance to the nearest edge
    /// (positive); outside, minus its distance to the polygon; on a support line or at a
    /// single foot, minus its distance to it (a point there is at best on the edge). `None`
    /// without a foot in contact.
    pub fn margin(&self, p: Point) -> Option<f64> {
        let c = self.corners();
        match c.len() {
            0 => None,
            1 => Some(-(p - c[0]).norm()),
            2 => Some(-segment_distance(p, c[0], c[1])),
            n => {
                let edges = (0..n).map(|i| (c[i], c[(i + 1) % n]));
                let inside = edges.clone().all(|(a, b)| cross(a, b, p) >= 0.0);
                let nearest = edges
                    .map(|(a, b)| segment_distance(p, a, b))
                    .fold(f64::INFINITY, f64::min);
                Some(if inside { nearest } else { -nearest })
            }
        }
    }
}

impl Support {
    /// The chord of the support through `p` along the ground axis `axis` (0: x, 1: y): the
    /// least and the greatest coordinate along that axis of the support's points on the line
    /// through `p` parallel to it. `None` when the line misses the support (or there is none).
    /// A support line crossed by it gives one point (least = greatest).
    pub fn chord(&self, p: Point, axis: usize) -> Option<(f64, f64)> {
        let c = self.corners();
        let (along, across) = (axis.min(1), 1 - axis.min(1));
        let level = p[across];
        let mut range: Option<(f64, f64)> = None;
        let mut take = |v: f64| {
            range = Some(range.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))));
        };
        // A polygon's edges close the loop; a support line is one edge, a foot a point.
        let edges = if c.len() <= 2 {
            c.len().min(1)
        } else {
            c.len()
        };
        for i in 0..edges {
            let (a, b) = (c[i], c[(i + 1) % c.len()]);
            let (da, db) = (a[across] - level, b[across] - level);
            if da == 0.0 && db == 0.0 {
                // The edge lies on the line (or a single foot does).
                take(a[along]);
                take(b[along]);
            } else if (da <= 0.0 && db >= 0.0) || (da >= 0.0 && db <= 0.0) {
                let s = da / (da - db);
                take(a[along] + s * (b[along] - a[along]));
            }
        }
        range
    }
}

impl Support {
    /// The margin's gradient at `p`: the unit direction in which `p` gains margin fastest
    /// (inside, away from the nearest edge; outside, on a support line or beside a single
    /// foot, towards the nearest point of the support). `None` without a foot in contact, or
    /// exactly on the boundary of a support line or point (no direction gains there).
    pub fn gradient(&self, p: Point) -> Option<Point> {
        let c = self.corners();
        let nearest = |a: Point, b: Point| {
            let ab = b - a;
            let along = if ab.norm_squared() > 0.0 {
                ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            a + ab * along
        };
        let (q, inside) = match c.len() {
            0 => return None,
            1 => (c[0], false),
            2 => (nearest(c[0], c[1]), false),
            n => {
                let q = (0..n)
                    .map(|i| nearest(c[i], c[(i + 1) % n]))
                    .min_by(|a, b| (p - a).norm().total_cmp(&(p - b).norm()))?;
                let inside = (0..n).all(|i| cross(c[i], c[(i + 1) % n], p) >= 0.0);
                (q, inside)
            }
        };
        let away = if inside { p - q } else { q - p };
        let norm = away.norm();
        (norm > 0.0).then(|| away / norm)
    }
}

/// (b − a) × (p − a): positive when p is left of the line from a to b.
fn cross(a: Point, b: Point, p: Point) -> f64 {
    let (ab, ap) = (b - a, p - a);
    ab[0] * ap[1] - ab[1] * ap[0]
}

/// The distance from `p` to the segment from `a` to `b`.
fn segment_distance(p: Point, a: Point, b: Point) -> f64 {
    let ab = b - a;
    let along = if ab.norm_squared() > 0.0 {
        ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * along)).norm()
}

/// One rigid body's motion, in W, for the ZMP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyMotion {
    /// Its mass, kg.
    pub mass: f64,
    /// Its centre of mass, m.
    pub position: Vector3<f64>,
    /// Its centre of mass's acceleration, m/s².
    pub acceleration: Vector3<f64>,
    /// The rate of change of its angular momentum about its own centre of mass,
    /// I α + ω × I ω, N m.
    pub spin_rate: Vector3<f64>,
}

/// The ZMP of a multibody on flat ground under gravity `g` (m/s², acting along −z): the point
/// of the ground about which the gravito-inertial wrench has no horizontal moment,
/// x = −M_y / F_z and y = M_x / F_z, with F = Σ m_i (g − a_i) and
/// M = Σ (c_i × m_i (g − a_i) − L̇_i) about W's origin. `None` when F_z vanishes (the whole
/// robot falling freely: no point of the ground can carry it).
pub fn zmp(bodies: &[BodyMotion], g: f64) -> Option<Point> {
    let gravity = Vector3::new(0.0, 0.0, -g);
    let (force, moment) = bodies
        .iter()
        .fold((Vector3::zeros(), Vector3::zeros()), |(f, m), b| {
            let fi = b.mass * (gravity - b.acceleration);
            (f + fi, m + b.position.cross(&fi) - b.spin_rate)
        });
    (force[2].abs() > 1e-9).then(|| Point::new(-moment[1] / force[2], moment[0] / force[2]))
}

/// The centre of pressure of contact forces on flat ground: each contact's point and the
/// vertical (normal) force there, N; the points weighted by their normal force, projected
/// onto the ground. `None` when nothing presses.
pub fn centre_of_pressure(contacts: &[(Vector3<f64>, f64)]) -> Option<Point> {
    let (weighted, total) = contacts
        .iter()
        .filter(|(_, f_z)| *f_z > 0.0)
        .fold((Point::zeros(), 0.0), |(w, t), (p, f_z)| {
            (w + Point::new(p[0], p[1]) * *f_z, t + f_z)
        });
    (total > 0.0).then(|| weighted / total)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point {
        Point::new(x, y)
    }

    /// A 0.4 × 0.2 m rectangle of feet (given in any order, one repeated): its four corners;
    /// the centre 0.1 m from the long edges; a point 5 cm outside −0.05; three feet (a
    /// triangle): margins worked by hand from its hypotenuse.
    #[test]
    fn the_margin_is_the_signed_distance_to_the_nearest_edge() {
        let rect = Support::of(&[p(0.2, -0.1), p(-0.2, 0.1), p(0.2, 0.1), p(-0.2, -0.1)]);
        assert_eq!(rect.corners().len(), 4);
        let near = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-12;
        assert!(near(rect.margin(p(0.0, 0.0)), 0.1));
        assert!(near(rect.margin(p(0.15, 0.0)), 0.05));
        assert!(near(rect.margin(p(0.25, 0.0)), -0.05));
        // Outside past a corner: the distance to the corner.
        assert!(near(rect.margin(p(0.23, 0.14)), -0.05));
        // Three feet FR (0.2, −0.1), FL (0.2, 0.1), RR (−0.2, −0.1): the origin lies on the
        // hypotenuse from FL to RR, margin 0; (0.1, 0) is 0.1·sin(atan(0.5)) = 0.0447 m in.
        let triangle = Support::of(&[p(0.2, -0.1), p(0.2, 0.1), p(-0.2, -0.1)]);
        assert_eq!(triangle.corners().len(), 3);
        assert!(triangle.margin(p(0.0, 0.0)).unwrap().abs() < 1e-12);
        assert!(near(triangle.margin(p(0.1, 0.0)), 0.1 / 5.0_f64.sqrt()));
        // (−0.1, 0.05), beyond the hypotenuse: 0.04 / √0.2 = 0.2 / √5 out.
        assert!(near(triangle.margin(p(-0.1, 0.05)), -0.2 / 5.0_f64.sqrt()));
    }

    /// Two feet are a support line (a point on it has margin 0, off it minus its distance);
    /// one foot a point; none nothing; collinear feet a line.
    #[test]
    fn fewer_feet_support_less() {
        let line = Support::of(&[p(0.2, -0.1), p(-0.2, 0.1)]);
        assert_eq!(line.corners().len(), 2);
        assert!(line.margin(p(0.0, 0.0)).unwrap().abs() < 1e-12);
        // (0.1, 0.1) is |(−0.4, 0.2) × (−0.1, 0.2)| / |(−0.4, 0.2)| = 0.06 / √0.2 off it.
        let d = line.margin(p(0.1, 0.1)).unwrap();
        assert!((d + 0.06 / 0.2_f64.sqrt()).abs() < 1e-12, "{d}");
        let collinear = Support::of(&[p(0.0, 0.0), p(0.1, 0.0), p(0.3, 0.0)]);
        assert_eq!(collinear.corners().len(), 2);
        let one = Support::of(&[p(0.1, 0.2)]);
        assert!((one.margin(p(0.1, 0.0)).unwrap() + 0.2).abs() < 1e-12);
        assert_eq!(Support::of(&[]).margin(p(0.0, 0.0)), None);
    }

    /// Chords worked by hand: the 0.4 × 0.2 rectangle through its centre spans x ∈ [−0.2, 0.2]
    /// and y ∈ [−0.1, 0.1]; the triangle FR, FL, RR through (0, 0.05) along x runs from the
    /// hypotenuse FL–RR (x = 2y: 0.1) to the front edge x = 0.2; the diagonal support line
    /// from (0.2, −0.1) to (−0.2, 0.1) (y = −x/2) is crossed by y = 0.05 at x = −0.1 and by
    /// x = 0 at y = 0, single points; a line beside the support misses it.
    #[test]
    fn a_chord_is_the_support_cut_by_a_line() {
        let rect = Support::of(&[p(0.2, -0.1), p(-0.2, 0.1), p(0.2, 0.1), p(-0.2, -0.1)]);
        let near = |a: Option<(f64, f64)>, b: (f64, f64)| {
            let a = a.unwrap();
            (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12
        };
        assert!(near(rect.chord(p(0.0, 0.0), 0), (-0.2, 0.2)));
        assert!(near(rect.chord(p(0.0, 0.0), 1), (-0.1, 0.1)));
        // Along an edge: the edge itself.
        assert!(near(rect.chord(p(0.0, 0.1), 0), (-0.2, 0.2)));
        let triangle = Support::of(&[p(0.2, -0.1), p(0.2, 0.1), p(-0.2, -0.1)]);
        assert!(near(triangle.chord(p(0.0, 0.05), 0), (0.1, 0.2)));
        let line = Support::of(&[p(0.2, -0.1), p(-0.2, 0.1)]);
        assert!(near(line.chord(p(0.3, 0.05), 0), (-0.1, -0.1)));
        assert!(near(line.chord(p(0.0, 0.3), 1), (0.0, 0.0)));
        assert_eq!(rect.chord(p(0.0, 0.3), 0), None);
        assert_eq!(Support::of(&[]).chord(p(0.0, 0.0), 0), None);
        let one = Support::of(&[p(0.1, 0.2)]);
        assert!(near(one.chord(p(0.0, 0.2), 0), (0.1, 0.1)));
    }

    /// The gradient points inwards from the nearest edge inside the rectangle (from (0.15, 0)
    /// the front edge is nearest: −x), towards the support outside it and towards a support
    /// line from beside it (the line y = −x/2 from (0.1, 0.1): along (−1, −2)/√5).
    #[test]
    fn the_gradient_points_where_the_margin_grows() {
        let rect = Support::of(&[p(0.2, -0.1), p(-0.2, 0.1), p(0.2, 0.1), p(-0.2, -0.1)]);
        let near = |a: Option<Point>, b: Point| (a.unwrap() - b).norm() < 1e-12;
        assert!(near(rect.gradient(p(0.15, 0.0)), p(-1.0, 0.0)));
        assert!(near(rect.gradient(p(0.0, 0.08)), p(0.0, -1.0)));
        assert!(near(rect.gradient(p(0.3, 0.0)), p(-1.0, 0.0)));
        let line = Support::of(&[p(0.2, -0.1), p(-0.2, 0.1)]);
        let g = line.gradient(p(0.1, 0.1)).unwrap();
        assert!((g - p(-1.0, -2.0) / 5.0_f64.sqrt()).norm() < 1e-12, "{g}");
        assert_eq!(line.gradient(p(0.0, 0.0)), None);
        assert_eq!(Support::of(&[]).gradient(p(0.0, 0.0)), None);
    }

    /// A body at rest is its own ZMP; accelerating forwards at a moves the ZMP back by
    /// z a / g (the cart-table model); a body pitching nose down (L̇_y > 0) needs the ground's
    /// push behind its centre of mass, L̇ / (m g) back.
    #[test]
    fn the_zmp_follows_the_cart_table_model() {
        let g = 9.81;
        let body = BodyMotion {
            mass: 12.0,
            position: Vector3::new(0.05, -0.02, 0.25),
            acceleration: Vector3::zeros(),
            spin_rate: Vector3::zeros(),
        };
        let at_rest = zmp(&[body], g).unwrap();
        assert!((at_rest - p(0.05, -0.02)).norm() < 1e-12, "{at_rest}");
        let pushed = zmp(
            &[BodyMotion {
                acceleration: Vector3::new(2.0, 0.0, 0.0),
                ..body
            }],
            g,
        )
        .unwrap();
        assert!(
            (pushed[0] - (0.05 - 0.25 * 2.0 / g)).abs() < 1e-12,
            "{pushed}"
        );
        let pitched = zmp(
            &[BodyMotion {
                spin_rate: Vector3::new(0.0, 1.2, 0.0),
                ..body
            }],
            g,
        )
        .unwrap();
        assert!(
            (pitched[0] - (0.05 - 1.2 / (12.0 * g))).abs() < 1e-12,
            "{pitched}"
        );
        let falling = BodyMotion {
            acceleration: Vector3::new(0.0, 0.0, -g),
            ..body
        };
        assert_eq!(zmp(&[falling], g), None);
        // Two bodies at rest: their mass-weighted mean.
        let two = zmp(
            &[
                body,
                BodyMotion {
                    mass: 4.0,
                    position: Vector3::new(-0.15, 0.02, 0.1),
                    ..body
                },
            ],
            g,
        )
        .unwrap();
        assert!((two - p(0.0, -0.01)).norm() < 1e-12, "{two}");
    }

    /// Three feet pressing 30, 60 and 30 N: the CoP is their force-weighted mean; a foot that
    /// pulls (no contact) does not count.
    #[test]
    fn the_centre_of_pressure_weights_the_feet_by_their_force() {
        let cop = centre_of_pressure(&[
            (Vector3::new(0.2, -0.1, -0.002), 30.0),
            (Vector3::new(0.2, 0.1, -0.001), 60.0),
            (Vector3::new(-0.2, -0.1, 0.0), 30.0),
            (Vector3::new(-0.2, 0.1, 0.05), -5.0),
        ])
        .unwrap();
        assert!((cop - p(0.1, 0.0)).norm() < 1e-12, "{cop}");
        assert_eq!(centre_of_pressure(&[]), None);
    }
}
