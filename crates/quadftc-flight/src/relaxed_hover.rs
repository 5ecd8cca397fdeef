//! Relaxed hover (Mueller and D'Andrea, "Relaxed hover solutions for
//! multicopters", ICRA 2014 and IJRR 2016): the equilibrium of a vehicle
//! that has given up yaw, derived from its own figures for any set of rotor
//! losses. The vehicle spins at a constant rate about the vertical; in the
//! body frame its angular velocity ω̄, its thrust axis's direction n̄ (the
//! world's up seen from the body) and its rotor thrusts are constant. The
//! derivation and the notation are docs/paper.md's "Relaxed hover" section
//! (equations RH1-RH6 there); this module solves them.
//!
//! The equilibrium is a family: seven unknowns (four thrusts, three body
//! rates) and four equations (three torque balances, one vertical force
//! balance). We pick the member that leaves each rotor that still has
//! thrust the most room to both of its limits (the smallest room is the
//! largest), which is the room the axis controller has to steer with; a
//! loss set for which that room is negative has no relaxed hover within
//! the rotors' limits (two adjacent rotors of the S500, for example).

use crate::math::{AllFinite, Vec3};
use crate::vehicle::VehicleModel;

/// rpm to rad/s.
const RAD_PER_S_PER_RPM: f32 = core::f32::consts::PI / 30.0;

/// A rotor whose effectiveness 1 − f is below this gives no thrust the
/// equilibrium may count on: it is held at its slowest speed and its thrust
/// is fixed, (1 − f)·b·Ω_min² `[-]`. The mixer's limit: beyond a loss of
/// 0.9 a rotor would need ten times its thrust per newton asked.
pub const MIN_EFFECTIVENESS: f32 = 1.0 - crate::mixer::MAX_COMPENSATED_LOSS;

/// Smallest n̄_z the solver looks at, cos 60°: beyond it the thrust's
/// horizontal part exceeds 1.7 times its vertical part and the vehicle
/// would circle at more than 1.7 g; no relaxed hover of interest lies there.
const MIN_AXIS_VERTICAL: f32 = 0.5;

/// Fixed-point iterations of the rate balance (RH4-RH5) per evaluation:
/// the couplings between the three equations (the roll/pitch drag, the
/// (I_xx − I_yy)·p·q term) are under 1 % of the terms they correct, so
/// each iteration gains two digits and six reach f32's.
const SPIN_ITERATIONS: usize = 6;

/// Largest angular acceleration left at an accepted balance `[rad/s²]`:
/// 1e-4 of the 10 rad/s² that 0.2 N on one S500 arm gives, and a hundred
/// times f32's rounding of the 100 rad/s² terms of (RH2).
const BALANCE_TOLERANCE_RADPS2: f32 = 1e-3;

/// Iterations of the thrust scaling that meets the vertical balance (RH6):
/// the tilt hardly depends on the scale (RH5 makes p/r scale-free but for
/// the rotor momentum), so each iteration gains more than two digits.
const SCALE_ITERATIONS: usize = 4;

/// The rank of a split no spin balances, less its roll and pitch torque
/// in N·m: below any balanced split's smallest room, which is at least
/// minus the largest rotor's thrust.
const UNBALANCED_RANK: f32 = -1e4;

/// Largest number of candidates the search evaluates (each up to five
/// balances): the S500's single-rotor losses of 0.5-1.0 converge in 313 on
/// average and 708 at worst (printed by the tests).
pub const MAX_EVALUATIONS: u32 = 1500;

/// The relaxed hover of a vehicle with a set of rotor losses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelaxedHover {
    /// Thrust of each rotor T̄_i `[N]`.
    pub rotor_thrust_n: [f32; 4],
    /// Speed of each rotor Ω̄_i `[rpm]`: √(T̄_i/((1 − f_i)·b)), the slowest
    /// speed for a rotor without thrust.
    pub rotor_speed_rpm: [f32; 4],
    /// Body angular velocity ω̄ = ε·n̄ `[rad/s]`.
    pub angular_velocity_body_radps: Vec3,
    /// The world's up in the body frame n̄ (unit, n̄_z > 0): the direction
    /// the thrust axis is tilted from `[-]`.
    pub thrust_axis_body: Vec3,
    /// Spin ε about the world's vertical, positive counter-clockwise seen
    /// from above `[rad/s]`.
    pub spin_rate_radps: f32,
    /// Angle between the body z axis and the vertical, acos n̄_z `[rad]`.
    pub tilt_rad: f32,
    /// Collective thrust ΣT̄_i = m·g/n̄_z `[N]`.
    pub total_thrust_n: f32,
    /// The rotors' torque on the body τ̄ `[N·m]`.
    pub torque_body_nm: Vec3,
    /// The rotor momentum J_T·Σ spin_i·Ω̄_i along body z `[N·m·s]`.
    pub rotor_momentum_nms: f32,
    /// The rotors that have thrust; the others are held at their slowest
    /// speed.
    pub free: [bool; 4],
    /// The smallest room, over the rotors that have thrust, from the thrust
    /// to either limit `[N]`; negative when the best split breaks a limit.
    pub margin_n: f32,
    /// Radius of the circle the centre of mass flies while the tilted
    /// thrust turns with the spin, U·sin(tilt)/(m·ε²) `[m]`.
    pub circle_radius_m: f32,
    /// Candidates the search evaluated.
    pub evaluations: u32,
}

/// Why there is no relaxed hover.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RelaxedHoverError {
    /// The vehicle's figures are not valid ([`VehicleModel::is_valid`]).
    InvalidVehicle,
    /// Nothing resists the spin (k_ψ = 0): no steady spin rate exists.
    NoYawDamping,
    /// No split of the thrust balances the vehicle within the rotors'
    /// limits; `margin_n` is how far the best split breaks them `[N]`.
    Infeasible {
        /// The best split's smallest room, negative `[N]`.
        margin_n: f32,
    },
}

/// The balance of one thrust split: what (RH2)-(RH6) give for it.
#[derive(Clone, Copy, Debug)]
struct Balance {
    rates_radps: Vec3,
    axis: Vec3,
    spin_radps: f32,
    torque_nm: Vec3,
    momentum_nms: f32,
    total_n: f32,
}

/// The vehicle and its losses, as the search uses them.
#[derive(Clone, Copy, Debug)]
struct Problem {
    vehicle: VehicleModel,
    effectiveness: [f32; 4],
    /// Thrust bounds (1 − f)·b·Ω_min² and (1 − f)·b·Ω_max² `[N]`.
    lower_n: [f32; 4],
    upper_n: [f32; 4],
    /// Rotors with thrust to give.
    free: [bool; 4],
}

impl Problem {
    /// The rotor speed that gives `thrust_n` on rotor `i` `[rpm]`.
    fn speed_rpm(&self, i: usize, thrust_n: f32) -> f32 {
        if self.free[i] {
            libm::sqrtf((thrust_n / (self.effectiveness[i] * self.vehicle.thrust_coefficient)).max(0.0))
        } else {
            self.vehicle.rotor_speed_min_rpm
        }
    }

    /// (RH2)-(RH5) for a thrust split: the torque, the rotor momentum and
    /// the body rates that balance them; `None` when no spin balances them
    /// with n̄_z ≥ cos 60°.
    fn balance(&self, thrust_n: &[f32; 4]) -> Option<Balance> {
        let v = &self.vehicle;
        let mut torque = Vec3::zeros();
        let mut momentum = 0.0f32;
        for i in 0..4 {
            torque += v.torque_per_thrust_m(i) * thrust_n[i];
            momentum += v.rotors[i].spin * self.speed_rpm(i, thrust_n[i]) * RAD_PER_S_PER_RPM;
        }
        let momentum = v.rotor_inertia_kgm2 * momentum;
        let rates = spin_balance(v, torque, momentum)?;
        let speed = rates.norm();
        let (axis, spin) = if speed < 1e-6 {
            (Vec3::new(0.0, 0.0, 1.0), 0.0)
        } else {
            let spin = if rates.z < 0.0 { -speed } else { speed };
            (rates * (1.0 / spin), spin)
        };
        if !(axis.z >= MIN_AXIS_VERTICAL) {
            return None;
        }
        let total = thrust_n.iter().sum();
        Some(Balance {
            rates_radps: rates,
            axis,
            spin_radps: spin,
            torque_nm: torque,
            momentum_nms: momentum,
            total_n: total,
        })
    }

    /// The split nearest `shape` that meets (RH6), U·n̄_z = m·g: the free
    /// rotors' thrusts scaled together; with its balance.
    fn on_vertical_balance(&self, shape: &[f32; 4]) -> Option<([f32; 4], Balance)> {
        let weight = self.vehicle.weight_n();
        let mut thrust = *shape;
        for _ in 0..SCALE_ITERATIONS {
            let balance = self.balance(&thrust)?;
            let fixed: f32 = (0..4).filter(|&i| !self.free[i]).map(|i| thrust[i]).sum();
            let free = balance.total_n - fixed;
            if !(free > 0.0) {
                return None;
            }
            let scale = (weight / balance.axis.z - fixed) / free;
            if !(scale > 0.0 && scale.is_finite()) {
                return None;
            }
            for i in 0..4 {
                if self.free[i] {
                    thrust[i] *= scale;
                }
            }
        }
        let balance = self.balance(&thrust)?;
        Some((thrust, balance))
    }

    /// The start of the search: the split nearest the middle of each free
    /// rotor's range (each rotor's distance weighed by its range) that
    /// carries the weight with no roll or pitch torque, clamped to the
    /// limits; `None` when no split cancels both torques. Such a split is a
    /// balance of (RH3)-(RH5) at once: the yaw drag of the rotors' unequal
    /// thrusts spins the vehicle about its vertical body axis, p = q = 0.
    /// The search then trades some of that room for tilt. Starting from a
    /// split that leaves a roll or pitch torque instead (the weight shared
    /// in proportion to each rotor's largest thrust) first drives the
    /// torque out by making the thrusts equal: the hover that keeps yaw,
    /// which breaks the damaged rotor's limit, and from which the search
    /// crawled towards the spin along a narrow ridge and ran out of
    /// candidates for 3 % of rotor 1's losses between 0.5 and 1.0.
    fn torque_free_start(&self) -> Option<[f32; 4]> {
        let v = &self.vehicle;
        // Rows: the thrust, the roll torque, the pitch torque per newton.
        let row = |i: usize| {
            let t = v.torque_per_thrust_m(i);
            [1.0, t.x, t.y]
        };
        let mut wanted = [v.weight_n(), 0.0, 0.0];
        let mut middle = [0.0f32; 4];
        let mut spread = [0.0f32; 4];
        for i in 0..4 {
            let a = row(i);
            if self.free[i] {
                middle[i] = 0.5 * (self.lower_n[i] + self.upper_n[i]);
                let range = self.upper_n[i] - self.lower_n[i];
                spread[i] = range * range;
            }
            // What the held rotors and the middles already give.
            let given = if self.free[i] { middle[i] } else { self.lower_n[i] };
            for r in 0..3 {
                wanted[r] -= a[r] * given;
            }
        }
        // T = m + S·Aᵀ·(A·S·Aᵀ)⁻¹·(c − A·m), the 3×3 padded to invert4's size.
        let mut normal = [[0.0f32; 4]; 4];
        normal[3][3] = 1.0;
        for i in (0..4).filter(|&i| self.free[i]) {
            let a = row(i);
            for r in 0..3 {
                for c in 0..3 {
                    normal[r][c] += spread[i] * a[r] * a[c];
                }
            }
        }
        let inverse = crate::math::invert4(normal)?;
        let multiplier: [f32; 3] = core::array::from_fn(|r| (0..3).map(|c| inverse[r][c] * wanted[c]).sum());
        let mut start = [0.0f32; 4];
        for i in 0..4 {
            start[i] = if self.free[i] {
                let a = row(i);
                let shift: f32 = (0..3).map(|r| a[r] * multiplier[r]).sum();
                (middle[i] + spread[i] * shift).clamp(self.lower_n[i], self.upper_n[i])
            } else {
                self.lower_n[i]
            };
        }
        // A near-singular system (two free rotors) leaves the torque.
        let torque = (0..4).fold(Vec3::zeros(), |t, i| t + v.torque_per_thrust_m(i) * start[i]);
        let residual = libm::fabsf(torque.x) + libm::fabsf(torque.y);
        (start.iter().all(|t| t.is_finite()) && residual < 1e-3 * v.weight_n()).then_some(start)
    }

    /// The smallest room to a limit over the free rotors, and the mean
    /// room, which ranks splits of equal smallest room `[N]`.
    fn margins(&self, thrust_n: &[f32; 4]) -> (f32, f32) {
        let mut smallest = f32::INFINITY;
        let (mut sum, mut count) = (0.0f32, 0.0f32);
        for i in 0..4 {
            if self.free[i] {
                let room = (thrust_n[i] - self.lower_n[i]).min(self.upper_n[i] - thrust_n[i]);
                smallest = smallest.min(room);
                sum += room;
                count += 1.0;
            }
        }
        (smallest, sum / count)
    }
}

/// (RH3)-(RH5): the body rates at which the rotors' torque `torque_nm`,
/// the gyroscopic torque of the rotor momentum `momentum` (J_T·Σ spin_i·Ω_i
/// `[N·m·s]`) and the airframe's drag balance, or `None` when the balance
/// is singular. r from the yaw balance, then q and p from the roll and
/// pitch balances, which are linear in them once r is known.
fn spin_balance(v: &VehicleModel, torque_nm: Vec3, momentum: f32) -> Option<Vec3> {
    let inertia = v.inertia_kgm2;
    let drag = v.rotational_drag_nmsprad2;
    let (mut p, mut q, mut r) = (0.0f32, 0.0f32, 0.0f32);
    for _ in 0..SPIN_ITERATIONS {
        let yaw = torque_nm.z + (inertia.x - inertia.y) * p * q;
        r = libm::copysignf(libm::sqrtf(libm::fabsf(yaw) / drag.z), yaw);
        q = divide(drag.x * p * libm::fabsf(p) - torque_nm.x, (inertia.y - inertia.z) * r - momentum)?;
        p = divide(drag.y * q * libm::fabsf(q) - torque_nm.y, (inertia.z - inertia.x) * r + momentum)?;
    }
    // Far from a balance (a large p feeding the drag of q and back) the
    // iteration does not converge; what it leaves is no balance.
    let rates = Vec3::new(p, q, r);
    let residual = angular_acceleration_body_radps2(v, rates, torque_nm, momentum);
    (rates.is_finite() && residual.norm() < BALANCE_TOLERANCE_RADPS2).then_some(rates)
}

/// a/b, with 0/0 read as 0 (a balanced vehicle that does not spin) and
/// anything else over a vanishing b as no balance.
fn divide(a: f32, b: f32) -> Option<f32> {
    if libm::fabsf(b) > 1e-9 {
        Some(a / b)
    } else if libm::fabsf(a) < 1e-9 {
        Some(0.0)
    } else {
        None
    }
}

/// The body's angular acceleration at body rates `rates_radps` under the
/// rotor torque `torque_nm` and the rotor momentum `momentum`
/// (J_T·Σ spin_i·Ω_i `[N·m·s]`): eq. (2) as the plant integrates it (RH2);
/// zero at a relaxed hover `[rad/s²]`.
pub fn angular_acceleration_body_radps2(v: &VehicleModel, rates_radps: Vec3, torque_nm: Vec3, momentum: f32) -> Vec3 {
    let (p, q, r) = (rates_radps.x, rates_radps.y, rates_radps.z);
    let (i, k) = (v.inertia_kgm2, v.rotational_drag_nmsprad2);
    Vec3::new(
        ((i.y - i.z) * q * r + torque_nm.x - q * momentum - k.x * p * libm::fabsf(p)) / i.x,
        ((i.z - i.x) * p * r + torque_nm.y + p * momentum - k.y * q * libm::fabsf(q)) / i.y,
        ((i.x - i.y) * p * q + torque_nm.z - k.z * r * libm::fabsf(r)) / i.z,
    )
}

/// One candidate of the search: the split, its balance (none when no spin
/// balances it), its smallest room and its rank.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    thrust_n: [f32; 4],
    balance: Option<Balance>,
    margin_n: f32,
    rank: f32,
}

/// Moves of the search per step size: for each pair (i, j) of rotors and
/// each sign, rotor i alone (j = i) or an exchange of thrust from j to i.
const MOVES: u32 = 32;

/// The search for the relaxed hover of one loss set, resumable so that the
/// flight code can spread it over several control periods (a bounded number
/// of candidates per period): a pattern search over the free rotors'
/// thrusts, each candidate scaled onto the vertical balance (RH6), for the
/// split of the best rank (RH7). It starts from the torque-free split
/// (`Problem::torque_free_start`), moves by 1 N and halves the move
/// whenever none of the single moves and exchanges between two rotors
/// improves, down to 1 mN; at most [`MAX_EVALUATIONS`] candidates.
#[derive(Clone, Copy, Debug)]
pub struct Search {
    problem: Problem,
    losses: [f32; 4],
    best: Candidate,
    step_n: f32,
    next_move: u32,
    evaluations: u32,
    outcome: Option<Result<RelaxedHover, RelaxedHoverError>>,
}

impl Search {
    /// The search for `vehicle` with the rotor losses `losses` (each 0 to
    /// 1, a NaN read as 0), after its first balance.
    pub fn new(vehicle: &VehicleModel, losses: &[f32; 4]) -> Self {
        let losses = losses.map(|f| if f.is_finite() { f.clamp(0.0, 1.0) } else { 0.0 });
        let effectiveness: [f32; 4] = losses.map(|f| 1.0 - f);
        let b = vehicle.thrust_coefficient;
        let (low2, high2) = (
            vehicle.rotor_speed_min_rpm * vehicle.rotor_speed_min_rpm,
            vehicle.rotor_speed_max_rpm * vehicle.rotor_speed_max_rpm,
        );
        let problem = Problem {
            vehicle: *vehicle,
            effectiveness,
            lower_n: core::array::from_fn(|i| effectiveness[i] * b * low2),
            upper_n: core::array::from_fn(|i| effectiveness[i] * b * high2),
            free: core::array::from_fn(|i| effectiveness[i] >= MIN_EFFECTIVENESS),
        };
        let unbalanced =
            Candidate { thrust_n: [0.0; 4], balance: None, margin_n: f32::NEG_INFINITY, rank: f32::NEG_INFINITY };
        let mut search =
            Search { problem, losses, best: unbalanced, step_n: 1.0, next_move: 0, evaluations: 0, outcome: None };
        if !vehicle.is_valid() {
            search.outcome = Some(Err(RelaxedHoverError::InvalidVehicle));
        } else if !(vehicle.rotational_drag_nmsprad2.z > 0.0) {
            search.outcome = Some(Err(RelaxedHoverError::NoYawDamping));
        } else if !problem.free.iter().any(|&f| f) {
            search.outcome = Some(Err(RelaxedHoverError::Infeasible { margin_n: f32::NEG_INFINITY }));
        } else {
            let start = problem.torque_free_start().unwrap_or_else(|| {
                // No split cancels the roll and pitch torque (fewer than
                // three free rotors off one line): the weight shared in
                // proportion to what each rotor can give.
                let capacity: f32 = (0..4).filter(|&i| problem.free[i]).map(|i| problem.upper_n[i]).sum();
                core::array::from_fn(|i| {
                    if problem.free[i] {
                        vehicle.weight_n() * problem.upper_n[i] / capacity
                    } else {
                        problem.lower_n[i]
                    }
                })
            });
            search.best = search.evaluate(&start);
        }
        search
    }

    /// The losses this search is for.
    pub fn losses(&self) -> [f32; 4] {
        self.losses
    }

    /// The result, once the search is over.
    pub fn outcome(&self) -> Option<Result<RelaxedHover, RelaxedHoverError>> {
        self.outcome
    }

    /// Ranks a split: balanced splits by their smallest room less the
    /// thrust the tilt spends without lifting, U − m·g (RH7), with a
    /// hundredth of the mean room to separate splits of equal smallest
    /// room. A split no spin balances (the start, when the lost rotor
    /// leaves a large roll or pitch torque) ranks below every balanced one
    /// by its roll and pitch torque, so the search first brings that torque
    /// down until a balance exists.
    fn evaluate(&mut self, shape: &[f32; 4]) -> Candidate {
        self.evaluations += 1;
        let problem = &self.problem;
        match problem.on_vertical_balance(shape) {
            Some((thrust_n, balance)) => {
                let (smallest, mean) = problem.margins(&thrust_n);
                let spent_on_tilt = balance.total_n - problem.vehicle.weight_n();
                Candidate {
                    thrust_n,
                    balance: Some(balance),
                    margin_n: smallest,
                    rank: smallest - spent_on_tilt + 0.01 * mean,
                }
            }
            None => {
                let torque = (0..4).fold(Vec3::zeros(), |t, i| t + problem.vehicle.torque_per_thrust_m(i) * shape[i]);
                let rank = UNBALANCED_RANK - libm::sqrtf(torque.x * torque.x + torque.y * torque.y);
                Candidate { thrust_n: *shape, balance: None, margin_n: f32::NEG_INFINITY, rank }
            }
        }
    }

    /// Evaluates up to `evaluations` more candidates; returns the outcome once the
    /// search is over.
    pub fn advance(&mut self, evaluations: u32) -> Option<Result<RelaxedHover, RelaxedHoverError>> {
        let mut left = evaluations;
        while self.outcome.is_none() && left > 0 {
            if self.step_n <= 1e-3 || self.evaluations >= MAX_EVALUATIONS {
                self.outcome = Some(self.finish());
                break;
            }
            if self.next_move >= MOVES {
                self.step_n *= 0.5;
                self.next_move = 0;
                continue;
            }
            let k = self.next_move;
            self.next_move += 1;
            let (i, j, sign) =
                ((k / 8) as usize, ((k / 2) % 4) as usize, if k.is_multiple_of(2) { 1.0f32 } else { -1.0 });
            // j == i: rotor i alone; else an exchange from j to i (one sign).
            if !self.problem.free[i] || (j != i && (!self.problem.free[j] || sign < 0.0)) {
                continue;
            }
            let mut shape = self.best.thrust_n;
            shape[i] += sign * self.step_n;
            if j != i {
                shape[j] -= self.step_n;
            }
            left -= 1;
            let candidate = self.evaluate(&shape);
            if candidate.rank > self.best.rank + 1e-7 {
                self.best = candidate;
                self.next_move = 0;
            }
        }
        self.outcome
    }

    /// The solution from the best split, or why there is none.
    fn finish(&self) -> Result<RelaxedHover, RelaxedHoverError> {
        let Candidate { thrust_n: thrust, balance, margin_n: margin, .. } = self.best;
        let Some(balance) = balance.filter(|_| margin > 0.0) else {
            return Err(RelaxedHoverError::Infeasible { margin_n: margin });
        };
        let vehicle = &self.problem.vehicle;
        let tilt = libm::acosf(balance.axis.z.min(1.0));
        let spin2 = balance.spin_radps * balance.spin_radps;
        let horizontal_n = balance.total_n * libm::sinf(tilt);
        Ok(RelaxedHover {
            rotor_thrust_n: thrust,
            rotor_speed_rpm: core::array::from_fn(|i| self.problem.speed_rpm(i, thrust[i])),
            angular_velocity_body_radps: balance.rates_radps,
            thrust_axis_body: balance.axis,
            spin_rate_radps: balance.spin_radps,
            tilt_rad: tilt,
            total_thrust_n: balance.total_n,
            torque_body_nm: balance.torque_nm,
            rotor_momentum_nms: balance.momentum_nms,
            free: self.problem.free,
            margin_n: margin,
            circle_radius_m: if spin2 > 0.0 { horizontal_n / (vehicle.mass_kg * spin2) } else { 0.0 },
            evaluations: self.evaluations,
        })
    }
}

/// The relaxed hover of `vehicle` with the rotor losses `losses`, or why
/// there is none: [`Search`] run to its end.
pub fn solve(vehicle: &VehicleModel, losses: &[f32; 4]) -> Result<RelaxedHover, RelaxedHoverError> {
    let mut search = Search::new(vehicle, losses);
    loop {
        if let Some(outcome) = search.advance(MAX_EVALUATIONS) {
            return outcome;
        }
    }
}

/// True when a hover that keeps yaw exists with these losses: the thrust
/// split of eq. (8) at the weight and no torque is within every rotor's
/// limits, (1 − f_i)·b·Ω_max² above it. Beyond, only a relaxed hover
/// holds the vehicle.
pub fn yaw_can_be_kept(vehicle: &VehicleModel, actuation: &crate::vehicle::Actuation, losses: &[f32; 4]) -> bool {
    let (low2, high2) = (
        vehicle.rotor_speed_min_rpm * vehicle.rotor_speed_min_rpm,
        vehicle.rotor_speed_max_rpm * vehicle.rotor_speed_max_rpm,
    );
    (0..4).all(|i| {
        let loss = if losses[i].is_finite() { losses[i].clamp(0.0, 1.0) } else { 0.0 };
        let squares = actuation.inverse[i][0] * vehicle.weight_n();
        let effective = (1.0 - loss) * high2;
        squares <= effective && squares >= (1.0 - loss) * low2
    })
}

/// Gains of the relaxed-hover controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelaxedHoverGains {
    /// Rate at which the spin axis's error to the desired thrust direction
    /// decays, k of (RH8) `[1/s]`.
    pub axis_per_s: f32,
    /// Largest axis-correction rate `[rad/s]`.
    pub max_axis_rate_radps: f32,
    /// Bandwidth of the body-rate loop (RH9) `[1/s]`.
    pub rate_per_s: f32,
    /// Integral gain on the axis error, k_I of (RH8) `[1/s²]`: the plant's
    /// torques differ from the equilibrium's by a few hundredths of a N·m
    /// (the spin settles 1 rad/s below ε̄), which without it the rate law
    /// answers with a lasting axis error: the body then leans by 15°
    /// instead of the equilibrium's 9°, at the 15° of a safe touchdown.
    pub axis_integral_per_s2: f32,
    /// Largest integral rate `[rad/s]`.
    pub max_axis_integral_radps: f32,
    /// Candidates of the equilibrium search evaluated per control period
    /// (each up to five balances).
    pub evaluations_per_step: u32,
}

impl Default for RelaxedHoverGains {
    /// The reduced-attitude law's 5 /s and 3.5 rad/s, and the sliding
    /// mode's 15 rad/s (the 30 ms motors follow it); 2 candidates a
    /// period (about 5,800 Cortex-M4F instructions each: the worst step of
    /// `cargo xtask pil --preset prop-lost-hover --bench` is 52,186 with 2,
    /// 63,646 with 4) keep the step within its 54,000 and finish the S500's
    /// searches for a propeller gone (128-178 candidates) within 0.9 s.
    fn default() -> Self {
        RelaxedHoverGains {
            axis_per_s: 5.0,
            max_axis_rate_radps: 3.5,
            rate_per_s: 15.0,
            axis_integral_per_s2: 2.0,
            max_axis_integral_radps: 1.0,
            evaluations_per_step: 2,
        }
    }
}

/// The cascade's relaxed-hover setting.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RelaxedHoverConfig {
    /// Fly a relaxed hover whenever the identified losses leave no hover
    /// that keeps yaw ([`yaw_can_be_kept`]); off by default, and the
    /// emergency logic does not choose it yet.
    pub enabled: bool,
    /// The controller's gains.
    pub gains: RelaxedHoverGains,
}

/// What the controller asks of the rotors in one period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelaxedHoverCommand {
    /// Rotor speed commands `[rpm]`.
    pub rotor_speed_cmd_rpm: [f32; 4],
    /// The body rates (RH8) asked for `[rad/s]`.
    pub angular_velocity_cmd_body_radps: Vec3,
    /// Collective thrust and torque asked for `[N]`, `[N·m]`.
    pub thrust_n: f32,
    /// Body torque asked for `[N·m]`.
    pub torque_body_nm: Vec3,
    /// Rotors left at a limit.
    pub rotor_at_limit: [bool; 4],
}

/// The controller that flies a relaxed hover: points the spin axis (the
/// body vector n̄) along the thrust direction the position loop asks for,
/// at the thrust that gives its magnitude (RH8-RH10).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelaxedHoverController {
    equilibrium: RelaxedHover,
    /// ΔT_i per change of (U, τ_x, τ_y, τ_z) from the equilibrium (RH10).
    allocation: [[f32; 4]; 4],
    effectiveness: [f32; 4],
    lower_n: [f32; 4],
    upper_n: [f32; 4],
    /// k_I·∫ n̄ × δ dt of (RH8), in the body frame `[rad/s]`.
    axis_integral_radps: Vec3,
}

impl Search {
    /// The controller for the equilibrium found, once the search is over
    /// and found one.
    pub fn controller(&self) -> Option<RelaxedHoverController> {
        let equilibrium = self.outcome?.ok()?;
        let problem = &self.problem;
        let v = &problem.vehicle;
        // (RH10): B has a column per free rotor, the rows (U, τx, τy, τz)
        // per newton; rows weighed per newton of thrust (torques over the
        // arm length), the yaw row a thousandth: yaw is free.
        let arm2 =
            (0..4).map(|i| v.rotors[i].x_m * v.rotors[i].x_m + v.rotors[i].y_m * v.rotors[i].y_m).sum::<f32>() / 4.0;
        let kappa = v.drag_coefficient / v.thrust_coefficient;
        let weights = [1.0, 1.0 / arm2, 1.0 / arm2, 1e-3 / (kappa * kappa)];
        let column = |i: usize| -> [f32; 4] {
            if !problem.free[i] {
                return [0.0; 4];
            }
            let t = v.torque_per_thrust_m(i);
            [1.0, t.x, t.y, t.z]
        };
        let mut normal = [[0.0f32; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                let (a, b) = (column(i), column(j));
                normal[i][j] = (0..4).map(|r| a[r] * weights[r] * b[r]).sum();
            }
            if !problem.free[i] {
                normal[i][i] = 1.0;
            }
        }
        let inverse = crate::math::invert4(normal)?;
        let mut allocation = [[0.0f32; 4]; 4];
        for i in 0..4 {
            for r in 0..4 {
                allocation[i][r] = (0..4).map(|j| inverse[i][j] * column(j)[r] * weights[r]).sum();
            }
        }
        Some(RelaxedHoverController {
            equilibrium,
            allocation,
            effectiveness: problem.effectiveness,
            lower_n: problem.lower_n,
            upper_n: problem.upper_n,
            axis_integral_radps: Vec3::zeros(),
        })
    }
}

impl RelaxedHoverController {
    /// The equilibrium flown about.
    pub fn equilibrium(&self) -> &RelaxedHover {
        &self.equilibrium
    }

    /// One period of `dt_s`: `lift_world_mps2` is the position loop's
    /// a + g·ẑ (the thrust per kilogram it asks for), `attitude` and
    /// `angular_velocity_body_radps` the estimate.
    pub fn update(
        &mut self,
        vehicle: &VehicleModel,
        gains: &RelaxedHoverGains,
        lift_world_mps2: Vec3,
        attitude: crate::math::Quaternion,
        angular_velocity_body_radps: Vec3,
        dt_s: f32,
    ) -> RelaxedHoverCommand {
        let e = &self.equilibrium;
        let n_bar = e.thrust_axis_body;
        let lift = if lift_world_mps2.is_finite() && lift_world_mps2.z > 0.1 * vehicle.gravity_mps2 {
            lift_world_mps2
        } else {
            Vec3::new(0.0, 0.0, vehicle.gravity_mps2)
        };
        let lift_norm = lift.norm();
        // (RH8): the desired direction in the body, its error to n̄ across
        // n̄, and the rates that make it decay at k whatever the spin.
        let desired = attitude.rotate_world_to_body(lift * (1.0 / lift_norm));
        let error = desired - n_bar;
        let error = error - n_bar * error.dot(&n_bar);
        let omega = if angular_velocity_body_radps.is_finite() {
            angular_velocity_body_radps
        } else {
            e.angular_velocity_body_radps
        };
        let spin = omega.dot(&n_bar);
        let correction = n_bar.cross(&error) * gains.axis_per_s;
        let cap = gains.max_axis_rate_radps;
        let correction = if correction.norm() > cap { correction * (cap / correction.norm()) } else { correction };
        // The error is constant in the body at a steady spin, so its
        // body-frame integral removes a lasting one.
        let integral = self.axis_integral_radps + n_bar.cross(&error) * (gains.axis_integral_per_s2 * dt_s);
        let integral = integral - n_bar * integral.dot(&n_bar);
        let integral_cap = gains.max_axis_integral_radps;
        let integral =
            if integral.norm() > integral_cap { integral * (integral_cap / integral.norm()) } else { integral };
        if integral.is_finite() {
            self.axis_integral_radps = integral;
        }
        let rate_cmd = n_bar * spin + correction + self.axis_integral_radps + error * spin;
        // (RH9): the roll and pitch rows of eq. (2) inverted, the rate
        // error decaying at λ.
        let (i, k, h) = (vehicle.inertia_kgm2, vehicle.rotational_drag_nmsprad2, e.rotor_momentum_nms);
        let (p, q, r) = (omega.x, omega.y, omega.z);
        let lambda = gains.rate_per_s;
        let torque_x = i.x * lambda * (rate_cmd.x - p) - (i.y - i.z) * q * r + q * h + k.x * p * libm::fabsf(p);
        let torque_y = i.y * lambda * (rate_cmd.y - q) - (i.z - i.x) * p * r - p * h + k.y * q * libm::fabsf(q);
        // The thrust whose part along the spin axis is m·|a + g·ẑ| (RH10).
        let thrust = vehicle.mass_kg * lift_norm / n_bar.z;
        let change = [thrust - e.total_thrust_n, torque_x - e.torque_body_nm.x, torque_y - e.torque_body_nm.y, 0.0];
        let mut command = [0.0f32; 4];
        let mut at_limit = [false; 4];
        let mut torque = Vec3::zeros();
        let mut achieved_thrust = 0.0;
        for rotor in 0..4 {
            let wanted =
                e.rotor_thrust_n[rotor] + (0..4).map(|row| self.allocation[rotor][row] * change[row]).sum::<f32>();
            let given = if e.free[rotor] {
                wanted.clamp(self.lower_n[rotor], self.upper_n[rotor])
            } else {
                self.lower_n[rotor]
            };
            at_limit[rotor] = e.free[rotor] && given != wanted;
            let speed = if e.free[rotor] {
                libm::sqrtf((given / (self.effectiveness[rotor] * vehicle.thrust_coefficient)).max(0.0))
            } else {
                vehicle.rotor_speed_min_rpm
            };
            command[rotor] = if speed.is_finite() {
                speed.clamp(vehicle.rotor_speed_min_rpm, vehicle.rotor_speed_max_rpm)
            } else {
                vehicle.rotor_speed_min_rpm
            };
            torque += vehicle.torque_per_thrust_m(rotor) * given;
            achieved_thrust += given;
        }
        RelaxedHoverCommand {
            rotor_speed_cmd_rpm: command,
            angular_velocity_cmd_body_radps: rate_cmd,
            thrust_n: achieved_thrust,
            torque_body_nm: torque,
            rotor_at_limit: at_limit,
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::vehicle::S500;

    /// The rotor momentum J_T·Σ spin_i·Ω_i of a solution `[N·m·s]`.
    fn momentum(solution: &RelaxedHover) -> f32 {
        let sum: f32 = (0..4).map(|i| S500.rotors[i].spin * solution.rotor_speed_rpm[i] * RAD_PER_S_PER_RPM).sum();
        S500.rotor_inertia_kgm2 * sum
    }

    /// Asserts that `solution` is an equilibrium of (RH2) and (RH6): the
    /// angular acceleration at ω̄ is zero to f32 rounding (1e-3 rad/s² is
    /// 1e-4 of the 20 rad/s² a single rotor's thrust of 2 N gives), the
    /// vertical thrust is the weight, ω̄ is along n̄, and every thrust
    /// is within its rotor's limits.
    fn assert_equilibrium(solution: &RelaxedHover, losses: &[f32; 4]) {
        let torque: Vec3 =
            (0..4).fold(Vec3::zeros(), |t, i| t + S500.torque_per_thrust_m(i) * solution.rotor_thrust_n[i]);
        assert!((torque - solution.torque_body_nm).norm() < 1e-5);
        let residual =
            angular_acceleration_body_radps2(&S500, solution.angular_velocity_body_radps, torque, momentum(solution));
        assert!(residual.norm() < 1e-3, "{residual:?} at {solution:?}");
        let vertical = solution.total_thrust_n * solution.thrust_axis_body.z;
        assert!((vertical - S500.weight_n()).abs() < 1e-3 * S500.weight_n(), "{vertical}");
        assert!(solution.angular_velocity_body_radps.cross(&solution.thrust_axis_body).norm() < 1e-4);
        for i in 0..4 {
            let upper = (1.0 - losses[i]) * S500.thrust_coefficient * 4500.0 * 4500.0;
            let thrust = solution.rotor_thrust_n[i];
            assert!((0.0..=upper + 1e-4).contains(&thrust), "rotor {}: {thrust} of {upper}", i + 1);
        }
    }

    #[test]
    fn with_a_propeller_gone_the_s500_spins_at_about_20_radps_on_the_other_three() {
        // Rotor 1 gone: rotors 2 and 4 carry the weight at 7.4 N of their
        // 8.24 N, rotor 3 gives as much room to zero as they have to their
        // limit, about 0.8 N, which tilts the axis about 6° (RH5:
        // p ≈ l·T3/|(I_zz − I_xx)·r + H|), and the yaw drag of the three,
        // d/b·(T2 + T4 − T3) = 0.29 N·m, spins the vehicle at
        // √(0.29/6.35e-4) ≈ 21 rad/s clockwise (RH3).
        for rotor in 0..4 {
            let mut losses = [0.0; 4];
            losses[rotor] = 1.0;
            let s = solve(&S500, &losses).expect("one propeller gone is flyable");
            assert_equilibrium(&s, &losses);
            let (opposite, sides) = ((rotor + 2) % 4, [(rotor + 1) % 4, (rotor + 3) % 4]);
            std::println!(
                "rotor {} gone: T = {:.3?} N, spin {:.2} rad/s, tilt {:.2}°, margin {:.3} N, circle {:.2} mm, {} evaluations",
                rotor + 1,
                s.rotor_thrust_n,
                s.spin_rate_radps,
                s.tilt_rad.to_degrees(),
                s.margin_n,
                s.circle_radius_m * 1e3,
                s.evaluations
            );
            for side in sides {
                assert!((s.rotor_thrust_n[side] - 7.4).abs() < 0.1, "{s:?}");
            }
            assert!(s.rotor_thrust_n[opposite] > 0.8 && s.rotor_thrust_n[opposite] < 1.6, "{s:?}");
            assert!((s.spin_rate_radps.abs() - 21.0).abs() < 1.0, "{s:?}");
            // The spin follows the two side rotors' yaw torque −spin·d/b·T,
            // which the weaker opposite rotor does not cancel: rotors 2 and
            // 4 turn counter-clockwise, so with rotor 1 or 3 gone the body
            // turns clockwise.
            let yaw_sign = -S500.rotors[sides[0]].spin;
            assert_eq!(s.spin_rate_radps.signum(), yaw_sign, "{s:?}");
            assert!(s.tilt_rad.to_degrees() > 5.0 && s.tilt_rad.to_degrees() < 12.0, "{s:?}");
        }
    }

    #[test]
    fn with_two_opposite_propellers_gone_the_other_two_carry_half_the_weight_each() {
        // Rotors 1 and 3 gone: T2 = T4 = W/2 = 7.85 N (95 % of 8.24 N), no
        // roll or pitch torque, so the axis is the body z axis, and the
        // spin is √(d/b·W/k_ψ) = √(0.325/6.35e-4) ≈ 22.6 rad/s.
        for pair in [[0usize, 2], [1, 3]] {
            let mut losses = [0.0; 4];
            for i in pair {
                losses[i] = 1.0;
            }
            let s = solve(&S500, &losses).expect("two opposite propellers gone is flyable");
            assert_equilibrium(&s, &losses);
            std::println!(
                "rotors {:?} gone: T = {:.3?} N, spin {:.2} rad/s, tilt {:.3}°, margin {:.3} N, {} evaluations",
                pair.map(|i| i + 1),
                s.rotor_thrust_n,
                s.spin_rate_radps,
                s.tilt_rad.to_degrees(),
                s.margin_n,
                s.evaluations
            );
            let expected_spin =
                libm::sqrtf(S500.drag_coefficient / S500.thrust_coefficient * S500.weight_n() / 6.35e-4);
            assert!((s.spin_rate_radps.abs() - expected_spin).abs() < 0.05, "{s:?}");
            for i in 0..4 {
                if !pair.contains(&i) {
                    assert!((s.rotor_thrust_n[i] - S500.weight_n() / 2.0).abs() < 0.01, "{s:?}");
                }
            }
            assert!(s.tilt_rad < 0.5f32.to_radians() && (s.margin_n - 0.39).abs() < 0.02, "{s:?}");
        }
    }

    #[test]
    fn two_adjacent_propellers_gone_leave_no_relaxed_hover_within_the_limits() {
        // Rotors 1 and 2 gone: T3 and T4 must carry the weight, but
        // their torques l·(−T4, T3) can only be balanced gyroscopically
        // at a spin the yaw drag of their difference d/b·(T3 − T4) cannot
        // reach: more than 20 rad/s needs T3 − T4 ≥ 12 N.
        for pair in [[0usize, 1], [1, 2], [2, 3], [3, 0]] {
            let mut losses = [0.0; 4];
            for i in pair {
                losses[i] = 1.0;
            }
            let result = solve(&S500, &losses);
            assert!(matches!(result, Err(RelaxedHoverError::Infeasible { .. })), "{pair:?}: {result:?}");
        }
        assert!(matches!(solve(&S500, &[1.0, 1.0, 1.0, 0.0]), Err(RelaxedHoverError::Infeasible { .. })));
    }

    #[test]
    fn partial_losses_beyond_the_yaw_limit_have_a_slower_spin() {
        // 60-90 % on rotor 2: the damaged rotor still gives some thrust,
        // so less yaw torque is left over and the spin is slower than a
        // propeller gone, and rises with the loss.
        let mut previous = 0.0f32;
        for loss in [0.6f32, 0.7, 0.8, 0.9, 1.0] {
            let losses = [0.0, loss, 0.0, 0.0];
            let s = solve(&S500, &losses).expect("one rotor's loss is flyable");
            assert_equilibrium(&s, &losses);
            std::println!(
                "rotor 2 at {loss}: T = {:.3?} N, spin {:.2} rad/s, tilt {:.2}°, margin {:.3} N",
                s.rotor_thrust_n,
                s.spin_rate_radps,
                s.tilt_rad.to_degrees(),
                s.margin_n
            );
            assert!(s.spin_rate_radps.abs() > previous, "{loss}: {s:?}");
            previous = s.spin_rate_radps.abs();
        }
    }

    #[test]
    fn every_single_rotor_loss_from_half_to_whole_has_a_relaxed_hover() {
        // The whole range on each rotor, 0.5 to 1.0 in steps of 1/400, and
        // the two losses the campaign of docs/paper.md's "Relaxed hover"
        // read where the search, started from the weight shared in
        // proportion to each rotor's largest thrust, ran out of candidates
        // (0.6174 and 0.7923 on rotor 1): each is an equilibrium within the
        // limits, found within the candidate budget.
        let mut cases: std::vec::Vec<(usize, f32)> = std::vec![(0, 0.617_426), (0, 0.792_345_8)];
        for rotor in 0..4 {
            cases.extend((0..=200).map(|k| (rotor, 0.5 + 0.5 * k as f32 / 200.0)));
        }
        let (mut sum, mut worst) = (0u64, 0u32);
        for &(rotor, loss) in &cases {
            let mut losses = [0.0; 4];
            losses[rotor] = loss;
            let s = solve(&S500, &losses).unwrap_or_else(|e| panic!("rotor {} at {loss}: {e:?}", rotor + 1));
            assert_equilibrium(&s, &losses);
            assert!(s.margin_n > 0.0 && s.evaluations < MAX_EVALUATIONS, "rotor {} at {loss}: {s:?}", rotor + 1);
            sum += u64::from(s.evaluations);
            worst = worst.max(s.evaluations);
        }
        std::println!(
            "{} single-rotor losses of 0.5-1.0: candidates evaluated, mean {}, worst {worst}",
            cases.len(),
            sum / cases.len() as u64
        );
    }

    #[test]
    fn the_x_layout_has_its_own_relaxed_hover_from_the_same_figures() {
        // The rotor table turned 45° (rotor 1 front-left): nothing in the
        // derivation knows the layout but through the rotor positions, and
        // a propeller gone is flyable there too. The equilibrium residual
        // is checked on the X vehicle's own torques.
        use crate::vehicle::Rotor;
        let h = 0.243 * core::f32::consts::FRAC_1_SQRT_2;
        let mut x = S500;
        x.rotors = [
            Rotor { x_m: h, y_m: h, spin: -1.0 },
            Rotor { x_m: -h, y_m: h, spin: 1.0 },
            Rotor { x_m: -h, y_m: -h, spin: -1.0 },
            Rotor { x_m: h, y_m: -h, spin: 1.0 },
        ];
        let s = solve(&x, &[1.0, 0.0, 0.0, 0.0]).expect("a propeller gone is flyable in the X layout");
        let torque: Vec3 = (0..4).fold(Vec3::zeros(), |t, i| t + x.torque_per_thrust_m(i) * s.rotor_thrust_n[i]);
        let residual =
            angular_acceleration_body_radps2(&x, s.angular_velocity_body_radps, torque, s.rotor_momentum_nms);
        assert!(
            residual.norm() < 1e-3 && (s.total_thrust_n * s.thrust_axis_body.z - x.weight_n()).abs() < 0.02,
            "{s:?}"
        );
        std::println!(
            "X layout, rotor 1 gone: T = {:.3?} N, spin {:.2} rad/s, tilt {:.2}°",
            s.rotor_thrust_n,
            s.spin_rate_radps,
            s.tilt_rad.to_degrees()
        );
        assert!(s.spin_rate_radps.abs() > 15.0 && s.margin_n > 0.0, "{s:?}");
    }

    #[test]
    fn nonsense_is_refused_and_nan_losses_read_as_none() {
        let mut vehicle = S500;
        vehicle.rotational_drag_nmsprad2.z = 0.0;
        assert_eq!(solve(&vehicle, &[1.0, 0.0, 0.0, 0.0]), Err(RelaxedHoverError::NoYawDamping));
        vehicle.mass_kg = f32::NAN;
        assert_eq!(solve(&vehicle, &[1.0, 0.0, 0.0, 0.0]), Err(RelaxedHoverError::InvalidVehicle));
        assert!(matches!(solve(&S500, &[1.0; 4]), Err(RelaxedHoverError::Infeasible { .. })));
        let s = solve(&S500, &[f32::NAN, 1.0, 0.0, 0.0]).expect("NaN is no loss");
        assert!(s.rotor_thrust_n[0] > 0.0);
    }
}
