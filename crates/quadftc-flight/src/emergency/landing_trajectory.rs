//! The way down to a chosen site (section 2, "the trajectory generation
//! unit generates a controllable trajectory toward the selected landing
//! site"): a minimum-jerk approach at the current altitude, a minimum-jerk
//! descent to a flare height that ends at the touchdown speed, then a
//! constant slow descent until the ground stops the vehicle. Each move is a
//! quintic from the current reference's position, velocity and acceleration,
//! so a re-plan never makes the reference jump. The limits on speed, tilt
//! and descent rate shrink with the identified loss.

use crate::math::Vec3;
use crate::trajectory::Reference;

/// How hard the damaged vehicle may be asked to move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionLimits {
    /// Peak horizontal speed `[m/s]`.
    pub horizontal_speed_mps: f32,
    /// Largest tilt the position loop may command `[rad]`.
    pub tilt_rad: f32,
    /// Peak descent rate `[m/s]`.
    pub descent_speed_mps: f32,
}

impl Default for MotionLimits {
    /// The healthy vehicle's limits for an emergency: 2 m/s, 20°, and a
    /// 1.5 m/s descent (well below the vortex-ring onset of a small
    /// multirotor, some 3 m/s).
    fn default() -> Self {
        MotionLimits { horizontal_speed_mps: 2.0, tilt_rad: 20f32.to_radians(), descent_speed_mps: 1.5 }
    }
}

impl MotionLimits {
    /// The limits for an identified loss: scaled linearly from `self` at no
    /// loss down to `min_fraction` of it at `max_loss`, the largest loss the
    /// vehicle survives. A rotor that has lost thrust runs closer to its
    /// speed limit, so less is left for moving (beyond 52 % it cannot carry
    /// its share of the weight: docs/paper.md, "Controllability").
    pub fn for_loss(self, loss: f32, max_loss: f32, min_fraction: f32) -> MotionLimits {
        let used = if max_loss > 0.0 { (loss / max_loss).clamp(0.0, 1.0) } else { 1.0 };
        let fraction = 1.0 - (1.0 - min_fraction.clamp(0.0, 1.0)) * used;
        MotionLimits {
            horizontal_speed_mps: self.horizontal_speed_mps * fraction,
            tilt_rad: self.tilt_rad * fraction,
            descent_speed_mps: self.descent_speed_mps * fraction,
        }
    }

    /// The peak acceleration a planned move may use `[m/s²]`: half of what
    /// the tilt limit allows, the other half left to the position loop's
    /// feedback.
    pub fn planned_acceleration_mps2(&self, gravity_mps2: f32) -> f32 {
        0.5 * gravity_mps2 * crate::math::tan(self.tilt_rad)
    }
}

/// A quintic on one axis over `[0, duration_s]` from (p0, v0, a0) to
/// (p1, v1, 0): the minimum-jerk move between those boundary states.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Quintic {
    coefficients: [f32; 6],
    duration_s: f32,
}

impl Quintic {
    fn new(start: [f32; 3], end_position: f32, end_velocity: f32, duration_s: f32) -> Quintic {
        let [p0, v0, a0] = start;
        let t = duration_s.max(1e-3);
        let h = end_position - p0 - v0 * t - 0.5 * a0 * t * t;
        let dv = end_velocity - v0 - a0 * t;
        let da = -a0;
        let (t2, t3) = (t * t, t * t * t);
        Quintic {
            coefficients: [
                p0,
                v0,
                0.5 * a0,
                (10.0 * h - 4.0 * dv * t + 0.5 * da * t2) / t3,
                (-15.0 * h + 7.0 * dv * t - da * t2) / (t3 * t),
                (6.0 * h - 3.0 * dv * t + 0.5 * da * t2) / (t3 * t2),
            ],
            duration_s: t,
        }
    }

    /// Position, velocity and acceleration at `t_s`, held at the end state
    /// after the end (moving on at the end velocity).
    fn at(&self, t_s: f32) -> [f32; 3] {
        let c = &self.coefficients;
        let t = t_s.clamp(0.0, self.duration_s);
        let p = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))));
        let [v, a] = self.velocity_acceleration_at(t);
        let beyond = (t_s - self.duration_s).max(0.0);
        if beyond > 0.0 { [p + v * beyond, v, 0.0] } else { [p, v, a] }
    }

    /// The largest |velocity| and |acceleration| over the move, sampled,
    /// without the position: a plan stretches a move up to a dozen times,
    /// and this loop is most of a planning step's cost.
    fn peaks(&self) -> (f32, f32) {
        let mut peaks = (0.0f32, 0.0f32);
        // An axis at rest throughout (the height on an approach, x and y on
        // the way down) peaks at zero: the samples would only cost time.
        if self.coefficients[1..].iter().all(|c| *c == 0.0) {
            return peaks;
        }
        for k in 0..=48 {
            let t = (self.duration_s * k as f32 / 48.0).clamp(0.0, self.duration_s);
            let [v, a] = self.velocity_acceleration_at(t);
            peaks = (peaks.0.max(v.abs()), peaks.1.max(a.abs()));
        }
        peaks
    }

    /// Velocity and acceleration at `t` within the move.
    #[inline(always)]
    fn velocity_acceleration_at(&self, t: f32) -> [f32; 2] {
        let c = &self.coefficients;
        let v = c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5])));
        let a = 2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5]));
        [v, a]
    }
}

/// The longest a planned move may take `[s]`: a bound on the stretching, far
/// above any move the limits ask for.
const MAX_MOVE_S: f32 = 120.0;

/// A minimum-jerk move in three axes, timed to respect horizontal speed
/// and acceleration limits and a vertical speed limit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Move3 {
    axes: [Quintic; 3],
}

impl Move3 {
    fn plan(start: &Reference, end_world_m: Vec3, end_velocity_mps: Vec3, limits: &Move3Limits) -> Move3 {
        let axis_start =
            |i: usize| [start.position_world_m[i], start.velocity_world_mps[i], start.acceleration_world_mps2[i]];
        let build = |duration_s: f32| Move3 {
            axes: core::array::from_fn(|i| {
                Quintic::new(axis_start(i), end_world_m[i], end_velocity_mps[i], duration_s)
            }),
        };
        let delta = end_world_m - start.position_world_m;
        let horizontal_m = libm::sqrtf(delta.x * delta.x + delta.y * delta.y);
        // A re-plan may start faster or harder than the limits (it starts
        // from the reference being flown): no duration undoes the start
        // state, so the limits the stretch aims at are raised to it.
        let (v0, a0) = (start.velocity_world_mps, start.acceleration_world_mps2);
        let limits = Move3Limits {
            horizontal_speed_mps: limits.horizontal_speed_mps.max(libm::sqrtf(v0.x * v0.x + v0.y * v0.y)),
            horizontal_acceleration_mps2: limits
                .horizontal_acceleration_mps2
                .max(libm::sqrtf(a0.x * a0.x + a0.y * a0.y)),
            vertical_speed_mps: limits.vertical_speed_mps.max(libm::fabsf(v0.z)),
            ..*limits
        };
        // A rest-to-rest quintic peaks at 1.875 times its mean speed and at
        // 5.77 d/T² in acceleration; start from there and stretch until the
        // sampled peaks (which include the start velocity) fit.
        let mut duration_s = limits
            .min_duration_s
            .max(1.875 * horizontal_m / limits.horizontal_speed_mps.max(0.05))
            .max(1.875 * libm::fabsf(delta.z) / limits.vertical_speed_mps.max(0.05))
            .max(libm::sqrtf(5.774 * horizontal_m / limits.horizontal_acceleration_mps2.max(0.05)));
        let stretch_of = |planned: &Move3| {
            let (vx, ax) = planned.axes[0].peaks();
            let (vy, ay) = planned.axes[1].peaks();
            let (vz, _) = planned.axes[2].peaks();
            (libm::sqrtf(vx * vx + vy * vy) / limits.horizontal_speed_mps)
                .max(libm::sqrtf(libm::sqrtf(ax * ax + ay * ay) / limits.horizontal_acceleration_mps2))
                .max(vz / limits.vertical_speed_mps)
        };
        let mut planned = build(duration_s);
        let mut stretch = stretch_of(&planned);
        for _ in 0..12 {
            if !(stretch > 1.0) {
                break;
            }
            duration_s = (duration_s * stretch * 1.02).min(MAX_MOVE_S);
            let longer = build(duration_s);
            let longer_stretch = stretch_of(&longer);
            // From a hard start a longer move can overshoot more: stop
            // where stretching stops helping, or helps by less than 5 %
            // (a move that must first reverse a start velocity fits its
            // limits only slowly, and each try costs the step some 6,000
            // instructions on a Cortex-M4F).
            if !(longer_stretch < stretch) {
                break;
            }
            let slow = longer_stretch > 0.95 * stretch;
            (planned, stretch) = (longer, longer_stretch);
            if slow {
                break;
            }
        }
        planned
    }

    fn duration_s(&self) -> f32 {
        self.axes[0].duration_s
    }

    fn at(&self, t_s: f32) -> (Vec3, Vec3, Vec3) {
        let [x, y, z] = self.axes.map(|axis| axis.at(t_s));
        (Vec3::new(x[0], y[0], z[0]), Vec3::new(x[1], y[1], z[1]), Vec3::new(x[2], y[2], z[2]))
    }
}

/// The limits one move is timed by.
#[derive(Clone, Copy, Debug)]
struct Move3Limits {
    horizontal_speed_mps: f32,
    horizontal_acceleration_mps2: f32,
    vertical_speed_mps: f32,
    min_duration_s: f32,
}

/// A planned way to a point on the ground: approach, descent, final
/// descent; or, with `descend` false, a move to a point held at altitude
/// (the hold after a fault, the steer before a safe crash).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LandingPlan {
    /// Flight time the plan starts `[s]`.
    pub start_s: f32,
    approach: Move3,
    descent: Move3,
    /// Whether the plan goes down after the approach.
    pub descend: bool,
    /// The point the approach ends over, at its altitude `[m]`.
    pub target_world_m: Vec3,
    /// Height at which the constant final descent begins `[m]`.
    pub flare_altitude_m: f32,
    /// Speed of the final descent, the touchdown speed `[m/s]`.
    pub touchdown_speed_mps: f32,
    /// Heading held throughout `[rad]`.
    pub yaw_rad: f32,
}

/// Settings of the landing path that do not change with the loss.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DescentProfile {
    /// Height at which the constant final descent begins `[m]`.
    pub flare_altitude_m: f32,
    /// Speed of the final descent `[m/s]`: the touchdown speed, below the
    /// 0.5 m/s target (docs/paper.md) with room for the position loop's error.
    pub touchdown_speed_mps: f32,
    /// Gravity, for the acceleration the tilt limit allows `[m/s²]`.
    pub gravity_mps2: f32,
}

impl LandingPlan {
    /// A plan from the reference `start` at `now_s` to the ground at
    /// `site_world_m` (its z is ignored), or to `site_world_m` at the start
    /// altitude and held there when `descend` is false.
    pub fn new(
        start: &Reference,
        now_s: f32,
        site_world_m: Vec3,
        limits: &MotionLimits,
        profile: &DescentProfile,
        descend: bool,
    ) -> LandingPlan {
        let cruise_altitude_m = start.position_world_m.z;
        let target_world_m = Vec3::new(site_world_m.x, site_world_m.y, cruise_altitude_m);
        let horizontal = Move3Limits {
            horizontal_speed_mps: limits.horizontal_speed_mps,
            horizontal_acceleration_mps2: limits.planned_acceleration_mps2(profile.gravity_mps2),
            vertical_speed_mps: limits.descent_speed_mps,
            min_duration_s: 1.0,
        };
        let approach = Move3::plan(start, target_world_m, Vec3::zeros(), &horizontal);
        let flare_altitude_m = profile.flare_altitude_m.min(cruise_altitude_m);
        let at_target = Reference { position_world_m: target_world_m, ..Reference::default() };
        let flare_world_m = Vec3::new(target_world_m.x, target_world_m.y, flare_altitude_m);
        // A plan held at altitude never descends: planning its descent
        // would only spend the step's time (a plan costs some 20,000
        // instructions on a Cortex-M4F).
        let descent = if descend {
            Move3::plan(
                &at_target,
                flare_world_m,
                Vec3::new(0.0, 0.0, -profile.touchdown_speed_mps),
                &Move3Limits { min_duration_s: 0.5, ..horizontal },
            )
        } else {
            Move3::default()
        };
        LandingPlan {
            start_s: now_s,
            approach,
            descent,
            descend,
            target_world_m,
            flare_altitude_m,
            touchdown_speed_mps: profile.touchdown_speed_mps,
            yaw_rad: start.yaw_rad,
        }
    }

    /// Flight time the approach ends `[s]`.
    pub fn approach_end_s(&self) -> f32 {
        self.start_s + self.approach.duration_s()
    }

    /// Flight time the final constant descent begins `[s]`.
    pub fn flare_s(&self) -> f32 {
        self.approach_end_s() + self.descent.duration_s()
    }

    /// The reference at flight time `time_s`.
    pub fn reference_at(&self, time_s: f32) -> Reference {
        let (position, velocity, acceleration) = if time_s < self.approach_end_s() || !self.descend {
            self.approach.at(time_s - self.start_s)
        } else if time_s < self.flare_s() {
            self.descent.at(time_s - self.approach_end_s())
        } else {
            // Down at the touchdown speed until the ground stops the vehicle;
            // the reference goes on below ground, which keeps the thrust low
            // once the vehicle rests.
            let below_s = time_s - self.flare_s();
            let position = Vec3::new(
                self.target_world_m.x,
                self.target_world_m.y,
                self.flare_altitude_m - self.touchdown_speed_mps * below_s,
            );
            (position, Vec3::new(0.0, 0.0, -self.touchdown_speed_mps), Vec3::zeros())
        };
        Reference {
            position_world_m: position,
            velocity_world_mps: velocity,
            acceleration_world_mps2: acceleration,
            yaw_rad: self.yaw_rad,
            yaw_rate_radps: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PROFILE: DescentProfile =
        DescentProfile { flare_altitude_m: 1.5, touchdown_speed_mps: 0.3, gravity_mps2: 9.80665 };

    fn at_rest(x: f32, y: f32, z: f32) -> Reference {
        Reference { position_world_m: Vec3::new(x, y, z), ..Reference::default() }
    }

    /// Peak horizontal speed, horizontal acceleration and descent rate of a
    /// plan, sampled every 10 ms until 5 s after the flare.
    fn peaks(plan: &LandingPlan) -> (f32, f32, f32) {
        let mut peaks = (0.0f32, 0.0f32, 0.0f32);
        let mut t = plan.start_s;
        while t < plan.flare_s() + 5.0 {
            let r = plan.reference_at(t);
            let (v, a) = (r.velocity_world_mps, r.acceleration_world_mps2);
            peaks.0 = peaks.0.max(libm::sqrtf(v.x * v.x + v.y * v.y));
            peaks.1 = peaks.1.max(libm::sqrtf(a.x * a.x + a.y * a.y));
            peaks.2 = peaks.2.max(-v.z);
            t += 0.01;
        }
        peaks
    }

    #[test]
    fn the_limits_shrink_with_the_loss_to_the_floor_at_the_survivable_limit() {
        let nominal = MotionLimits::default();
        let cases = [(0.0, 1.0), (0.275, 0.7), (0.55, 0.4), (0.9, 0.4)];
        for (loss, fraction) in cases {
            let limits = nominal.for_loss(loss, 0.55, 0.4);
            assert!((limits.horizontal_speed_mps - 2.0 * fraction).abs() < 1e-5, "{loss}: {limits:?}");
            assert!((limits.descent_speed_mps - 1.5 * fraction).abs() < 1e-5, "{loss}: {limits:?}");
            assert!((limits.tilt_rad - nominal.tilt_rad * fraction).abs() < 1e-5, "{loss}: {limits:?}");
        }
    }

    #[test]
    fn a_plan_respects_speed_tilt_and_descent_limits_for_every_loss() {
        for loss in [0.1f32, 0.3, 0.5] {
            let limits = MotionLimits::default().for_loss(loss, 0.55, 0.4);
            let allowed_acceleration = limits.planned_acceleration_mps2(PROFILE.gravity_mps2);
            for (x, y) in [(12.0f32, 0.0f32), (-3.0, 7.5), (0.4, 0.2)] {
                let plan =
                    LandingPlan::new(&at_rest(0.0, 0.0, 15.0), 2.0, Vec3::new(x, y, 0.0), &limits, &PROFILE, true);
                let (speed, acceleration, descent) = peaks(&plan);
                assert!(speed <= limits.horizontal_speed_mps * 1.001, "loss {loss}, to ({x}, {y}): {speed} m/s");
                assert!(acceleration <= allowed_acceleration * 1.001, "loss {loss}: {acceleration} m/s²");
                assert!(descent <= limits.descent_speed_mps * 1.001, "loss {loss}: descent {descent} m/s");
            }
        }
    }

    #[test]
    fn a_plan_starts_at_its_start_reaches_the_site_and_ends_at_the_touchdown_speed() {
        let limits = MotionLimits::default();
        let start = Reference {
            position_world_m: Vec3::new(1.0, 2.0, 10.0),
            velocity_world_mps: Vec3::new(0.5, -0.3, 0.1),
            acceleration_world_mps2: Vec3::new(0.1, 0.0, 0.0),
            ..Reference::default()
        };
        let plan = LandingPlan::new(&start, 3.0, Vec3::new(-4.0, 6.0, 0.0), &limits, &PROFILE, true);
        let first = plan.reference_at(3.0);
        assert!((first.position_world_m - start.position_world_m).norm() < 1e-4);
        assert!((first.velocity_world_mps - start.velocity_world_mps).norm() < 1e-4);
        assert!((first.acceleration_world_mps2 - start.acceleration_world_mps2).norm() < 1e-4);
        let over = plan.reference_at(plan.approach_end_s());
        assert!((over.position_world_m - Vec3::new(-4.0, 6.0, 10.0)).norm() < 1e-3, "{over:?}");
        let flare = plan.reference_at(plan.flare_s());
        assert!((flare.position_world_m.z - 1.5).abs() < 1e-3 && (flare.velocity_world_mps.z + 0.3).abs() < 1e-3);
        let later = plan.reference_at(plan.flare_s() + 2.0);
        assert!((later.position_world_m.z - 0.9).abs() < 1e-4 && later.velocity_world_mps.z == -0.3);
        // Velocity is the derivative of position all along (no jumps at the joints).
        let mut t = 3.01f32;
        while t < plan.flare_s() + 1.0 {
            let (before, now, after) = (plan.reference_at(t - 1e-3), plan.reference_at(t), plan.reference_at(t + 1e-3));
            let velocity = (after.position_world_m - before.position_world_m) * 500.0;
            assert!((velocity - now.velocity_world_mps).norm() < 3e-2, "t = {t}: {velocity:?} vs {now:?}");
            t += 0.13;
        }
    }

    #[test]
    fn a_replan_from_a_hard_start_still_reaches_its_site() {
        // Accelerating away from the new site at the limit, and sinking
        // faster than allowed: the plan must still turn back and arrive.
        let limits = MotionLimits::default().for_loss(0.47, 0.55, 0.5);
        let start = Reference {
            position_world_m: Vec3::new(1.0, -0.3, 9.0),
            velocity_world_mps: Vec3::new(1.0, -0.4, -1.2),
            acceleration_world_mps2: Vec3::new(limits.planned_acceleration_mps2(9.81), 0.0, 0.0),
            ..Reference::default()
        };
        let plan = LandingPlan::new(&start, 16.0, Vec3::new(1.15, 3.8, 0.0), &limits, &PROFILE, true);
        assert!(plan.approach_end_s() - 16.0 < 30.0, "approach takes {} s", plan.approach_end_s() - 16.0);
        let over = plan.reference_at(plan.approach_end_s());
        assert!((over.position_world_m - Vec3::new(1.15, 3.8, 9.0)).norm() < 1e-3, "{over:?}");
        let mut t = 16.0;
        while t < plan.approach_end_s() {
            let p = plan.reference_at(t).position_world_m;
            assert!((p - start.position_world_m).norm() < 8.0, "t = {t}: the reference wandered to {p:?}");
            t += 0.1;
        }
    }

    #[test]
    fn a_hold_plan_stays_at_its_altitude() {
        let plan = LandingPlan::new(
            &at_rest(0.0, 0.0, 8.0),
            0.0,
            Vec3::new(3.0, 0.0, 0.0),
            &MotionLimits::default(),
            &PROFILE,
            false,
        );
        let late = plan.reference_at(100.0);
        assert!((late.position_world_m - Vec3::new(3.0, 0.0, 8.0)).norm() < 1e-4, "{late:?}");
        assert!(late.velocity_world_mps.norm() < 1e-5, "{late:?}");
    }
}
