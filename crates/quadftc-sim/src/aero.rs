//! Aerodynamics beyond eqs. (1)-(2), the scenario's `[aero]` section: the
//! airframe's parasitic drag quadratic in the airspeed, the rotors' drag
//! (H-force) against the in-plane airspeed, induced inflow (thrust falling
//! with the axial airspeed), blade flapping (a moment from the in-plane
//! airspeed) and ground effect (Cheeseman-Bennett). Every term is off by
//! default, so that the paper's presets stay bit for bit what they are.
//!
//! The terms have RotorPy's form (Folk et al., the `Multirotor` model of
//! github.com/spencerfolk/rotorpy): each rotor sees the airspeed at its hub,
//! v_i = v_b + ω × r_i, with v_b = Rᵀ(v − w) the body airspeed, and
//!
//! - parasitic drag D = −|v_b|·diag(c_Dx, c_Dy, c_Dz)·v_b at the centre of mass;
//! - rotor drag and induced inflow H_i = −Ω_i·diag(k_d, k_d, k_z)·v_i at the hub;
//! - blade flapping M_i = k_flap·Ω_i·(v_i × e_z), which pitches the vehicle
//!   away from the relative wind (nose up when it flies forward: the disc
//!   flaps back). RotorPy writes the opposite sign, with k_flap = 0 in every
//!   vehicle it ships.
//!
//! The rotor terms scale with (1 − f_i) like the thrust of eq. (9): a damaged
//! blade loses that share of its aerodynamic action. docs/paper.md gives
//! the equations and the S500 coefficients' sources.

use serde::{Deserialize, Serialize};

use crate::math::Vec3;
use crate::schema::Field;
use crate::vehicle::{RAD_PER_S_PER_RPM, VehicleParams};

/// Air density at sea level, ISA `[kg/m³]`.
pub const AIR_DENSITY_KGPM3: f64 = 1.225;

/// The S500's propeller radius, 11 inches across `[m]`.
pub const S500_ROTOR_RADIUS_M: f64 = 0.1397;

/// The `[aero]` declarations (see [`crate::schema`]).
pub const FIELDS: &[Field] = &[
    Field::flag("aero.parasitic_drag", "Parasitic drag").doc("airframe drag quadratic in the airspeed on or off"),
    Field::flag("aero.rotor_drag", "Rotor drag")
        .doc("rotor drag (H-force) against each hub's in-plane airspeed on or off"),
    Field::flag("aero.induced_inflow", "Induced inflow")
        .doc("thrust changing with each hub's axial airspeed on or off"),
    Field::flag("aero.blade_flapping", "Blade flapping")
        .doc("the blade-flapping moment from the in-plane airspeed on or off"),
    Field::flag("aero.ground_effect", "Ground effect")
        .doc("thrust rising near the ground (Cheeseman-Bennett) on or off"),
    Field::number("aero.parasitic_drag_kgpm[]", "Parasitic drag coefficient", "N/(m/s)²")
        .parts("x y z")
        .at_least(0.0)
        .at_most(1.0)
        .step(0.001)
        .doc("c_D along body x, y, z"),
    Field::number("aero.rotor_drag_kgprad", "Rotor drag coefficient", "N/((m/s)·(rad/s))")
        .at_least(0.0)
        .at_most(0.01)
        .step(1e-5)
        .doc("k_d: one rotor's H-force per in-plane airspeed and rotor speed"),
    Field::number("aero.induced_inflow_kgprad", "Induced-inflow coefficient", "N/((m/s)·(rad/s))")
        .at_least(0.0)
        .at_most(0.01)
        .step(1e-5)
        .doc("k_z: one rotor's thrust lost per axial airspeed and rotor speed"),
    Field::number("aero.flapping_kgmprad", "Blade-flapping coefficient", "N·m/((m/s)·(rad/s))")
        .at_least(0.0)
        .at_most(1e-3)
        .step(1e-7)
        .doc("k_flap: one rotor's flapping moment per in-plane airspeed and rotor speed"),
    Field::number("aero.rotor_radius_m", "Rotor radius", "m")
        .above(0.0)
        .at_most(2.0)
        .step(0.01)
        .doc("the propeller's radius R, for ground effect"),
    Field::number("aero.rotor_height_m", "Rotor height", "m")
        .at_least(0.0)
        .at_most(2.0)
        .step(0.01)
        .doc("the rotor plane's height above the landing gear's feet"),
];

/// The `[aero]` section: which terms act, and their coefficients (S500
/// values by default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AeroSettings {
    /// Airframe drag quadratic in the airspeed.
    pub parasitic_drag: bool,
    /// Rotor drag (H-force) against the in-plane airspeed of each hub.
    pub rotor_drag: bool,
    /// Thrust changing with the axial airspeed of each hub.
    pub induced_inflow: bool,
    /// Blade-flapping moment from the in-plane airspeed.
    pub blade_flapping: bool,
    /// Thrust rising near the ground (Cheeseman-Bennett).
    pub ground_effect: bool,
    /// Parasitic drag coefficients (c_Dx, c_Dy, c_Dz) along body x, y, z
    /// `[N/(m/s)²]`. S500: 0.011, 0.011, 0.022, RotorPy's Hummingbird
    /// (0.005, 0.005, 0.01 for 0.5 kg) scaled by the frontal area, as the
    /// mass to the power 2/3: (1.6 / 0.5)^(2/3) = 2.17.
    pub parasitic_drag_kgpm: [f64; 3],
    /// Rotor drag coefficient k_d `[N/((m/s)·(rad/s))]`. S500: 5.7e-4,
    /// RotorPy's Hummingbird (k_d = 1.19e-4 with k_η = 5.57e-6 N/(rad/s)²,
    /// R = 0.10 m) at the same k_d·R/k_η = 2.14, the ratio that keeps H/T
    /// per unit advance ratio v/(ΩR): with the S500's k_η = 3.71e-5 and
    /// R = 0.1397 m. At hover the four rotors then drag 0.74 N per m/s,
    /// 0.46 /s per unit mass, the Hummingbird's figure (0.45 /s).
    pub rotor_drag_kgprad: f64,
    /// Induced-inflow coefficient k_z `[N/((m/s)·(rad/s))]`: the thrust of
    /// one rotor falls by k_z·Ω·v_z in a climb at v_z. S500: 5.7e-4, the
    /// slope dT/dV_c at hover of blade-element momentum theory (Leishman,
    /// Principles of Helicopter Aerodynamics, ch. 2-3) with solidity 0.1,
    /// lift slope 5.7 /rad (see [`induced_inflow_slope_npmps`]).
    pub induced_inflow_kgprad: f64,
    /// Blade-flapping coefficient k_flap `[N·m/((m/s)·(rad/s))]`. S500:
    /// 3.0e-6, the thrust tilted by the longitudinal flapping of a hinged
    /// blade at small advance ratio, β = μ·(8θ/3 − 2λ) (Leishman ch. 4;
    /// Hoffmann et al. 2007 for quadrotors), acting 5 cm above the centre of
    /// mass: k_flap = k_η·(8θ/3 − 2λ)·h / R with θ = 0.17 rad (a 4.5-inch
    /// pitch at 0.75 R) and λ = 0.112 at hover. A stiff propeller flaps less;
    /// this is an upper estimate.
    pub flapping_kgmprad: f64,
    /// Rotor radius R `[m]`, for ground effect.
    pub rotor_radius_m: f64,
    /// Height of the rotor plane above the landing gear's feet, where the
    /// plant's altitude z is measured `[m]` (an S500's skids: 0.2 m).
    pub rotor_height_m: f64,
}

impl Default for AeroSettings {
    fn default() -> Self {
        AeroSettings {
            parasitic_drag: false,
            rotor_drag: false,
            induced_inflow: false,
            blade_flapping: false,
            ground_effect: false,
            parasitic_drag_kgpm: [0.011, 0.011, 0.022],
            rotor_drag_kgprad: 5.7e-4,
            induced_inflow_kgprad: 5.7e-4,
            flapping_kgmprad: 3.0e-6,
            rotor_radius_m: S500_ROTOR_RADIUS_M,
            rotor_height_m: 0.2,
        }
    }
}

impl AeroSettings {
    /// Every term on, S500 coefficients.
    pub fn all_on() -> Self {
        AeroSettings {
            parasitic_drag: true,
            rotor_drag: true,
            induced_inflow: true,
            blade_flapping: true,
            ground_effect: true,
            ..AeroSettings::default()
        }
    }

    /// True when any term acts.
    pub fn any(&self) -> bool {
        self.parasitic_drag || self.rotor_drag || self.induced_inflow || self.blade_flapping || self.ground_effect
    }
}

/// The slope of one rotor's thrust against the axial (climb) speed at hover,
/// from blade-element momentum theory for an ideally twisted rotor with
/// uniform inflow (Leishman ch. 3): thrust T = (σaρA(ΩR)²/2)(θ/3 − λ/2)
/// and T = 2ρA·v_i·(V_c + v_i), linearised about V_c = 0:
/// dT/dV_c = −(K/2) / (1 + K/(4ρA·v_h)) with K = σaρAΩR/4 `[N/(m/s)]`.
pub fn induced_inflow_slope_npmps(
    solidity: f64,
    lift_slope_per_rad: f64,
    radius_m: f64,
    rotor_speed_radps: f64,
    thrust_n: f64,
) -> f64 {
    let area = core::f64::consts::PI * radius_m * radius_m;
    let k = solidity * lift_slope_per_rad * AIR_DENSITY_KGPM3 * area * rotor_speed_radps * radius_m / 4.0;
    let induced_velocity = libm::sqrt(thrust_n / (2.0 * AIR_DENSITY_KGPM3 * area));
    -(k / 2.0) / (1.0 + k / (4.0 * AIR_DENSITY_KGPM3 * area * induced_velocity))
}

/// The thrust of a rotor in ground effect over the thrust out of it, at
/// the same rotor speed: 1 / (1 − (R / 4z)²), Cheeseman and Bennett
/// (1955, ARC R&M 3021), from the method of images. Held at z = R/2 below
/// (4/3), where the image model stops holding `[-]`.
pub fn ground_effect_factor(rotor_radius_m: f64, rotor_height_above_ground_m: f64) -> f64 {
    let height_m = rotor_height_above_ground_m.max(0.5 * rotor_radius_m);
    let ratio = rotor_radius_m / (4.0 * height_m);
    1.0 / (1.0 - ratio * ratio)
}

/// The aerodynamic terms as the equations of motion use them: coefficients
/// in rpm units, and the rotor hubs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AeroModel {
    parasitic_drag_kgpm: Option<[f64; 3]>,
    /// k_d, k_d, k_z per rpm (zero where the term is off) `[N/((m/s)·rpm)]`.
    rotor_drag_per_rpm: Option<[f64; 3]>,
    flapping_per_rpm: Option<f64>,
    ground_effect: Option<(f64, f64)>,
    /// Each hub's x, y, x², y² and x·y in the body frame, a row per
    /// moment (`[m]`, `[m²]`): the weights of the speed-weighted sums.
    hub_moments_m: [[f64; 4]; 5],
}

/// What the air adds to the rotors' wrench of eqs. (6)-(7).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AeroWrench {
    /// Factor on the rotors' thrust and roll/pitch torque, ground effect `[-]`.
    pub thrust_factor: f64,
    /// Force in the body frame `[N]`.
    pub force_body_n: Vec3,
    /// Torque about the centre of mass in the body frame `[N·m]`.
    pub torque_body_nm: Vec3,
}

impl AeroModel {
    /// The model of these settings on this vehicle; `None` when every term is off.
    pub fn new(settings: &AeroSettings, vehicle: &VehicleParams) -> Option<Self> {
        if !settings.any() {
            return None;
        }
        let k_d = if settings.rotor_drag { settings.rotor_drag_kgprad * RAD_PER_S_PER_RPM } else { 0.0 };
        let k_z = if settings.induced_inflow { settings.induced_inflow_kgprad * RAD_PER_S_PER_RPM } else { 0.0 };
        Some(AeroModel {
            parasitic_drag_kgpm: settings.parasitic_drag.then_some(settings.parasitic_drag_kgpm),
            rotor_drag_per_rpm: (settings.rotor_drag || settings.induced_inflow).then_some([k_d, k_d, k_z]),
            flapping_per_rpm: settings.blade_flapping.then_some(settings.flapping_kgmprad * RAD_PER_S_PER_RPM),
            ground_effect: settings.ground_effect.then_some((settings.rotor_radius_m, settings.rotor_height_m)),
            hub_moments_m: {
                let rotors = vehicle.rotors();
                [
                    rotors.map(|r| r.x_m),
                    rotors.map(|r| r.y_m),
                    rotors.map(|r| r.x_m * r.x_m),
                    rotors.map(|r| r.y_m * r.y_m),
                    rotors.map(|r| r.x_m * r.y_m),
                ]
            },
        })
    }

    /// The wrench at one instant: body airspeed `[m/s]`, body rates
    /// `[rad/s]`, rotor speeds `[rpm]`, rotor losses, and the altitude of
    /// the landing gear above the ground `[m]`.
    #[inline]
    pub fn wrench(
        &self,
        airspeed_body_mps: Vec3,
        angular_velocity_body_radps: Vec3,
        rotor_speed_rpm: &[f64; 4],
        losses: &[f64; 4],
        altitude_m: f64,
    ) -> AeroWrench {
        let mut force = Vec3::zeros();
        let mut torque = Vec3::zeros();
        if let Some([cx, cy, cz]) = self.parasitic_drag_kgpm {
            let v = airspeed_body_mps;
            let speed = v.norm();
            force = Vec3::new(-cx * speed * v.x, -cy * speed * v.y, -cz * speed * v.z);
        }
        if self.rotor_drag_per_rpm.is_some() || self.flapping_per_rpm.is_some() {
            let [k_d, _, k_z] = self.rotor_drag_per_rpm.unwrap_or([0.0; 3]);
            let k_flap = self.flapping_per_rpm.unwrap_or(0.0);
            // Every hub lies in the body's x-y plane, so the sums over the
            // rotors of H_i, r_i × H_i and M_i need only the speed-weighted
            // moments of the hub positions: Σw, Σw·x, Σw·y, Σw·x², Σw·y², Σw·x·y
            // with w_i = (1 − f_i)·Ω_i (written out per rotor, this costs
            // twice as much; the reference test checks the sums), each a dot
            // product of the weights with a row of hub moments.
            let w: [f64; 4] = core::array::from_fn(|i| (1.0 - losses[i]) * rotor_speed_rpm[i]);
            let weighted = |row: &[f64; 4]| w[0] * row[0] + w[1] * row[1] + w[2] * row[2] + w[3] * row[3];
            let s = w[0] + w[1] + w[2] + w[3];
            let [sx, sy, sxx, syy, sxy] = self.hub_moments_m.each_ref().map(weighted);
            let (p, q, r) =
                (angular_velocity_body_radps.x, angular_velocity_body_radps.y, angular_velocity_body_radps.z);
            let v = airspeed_body_mps;
            // Σ w_i·v_i, with v_i = v + ω × r_i = v + (−r·y_i, r·x_i, p·y_i − q·x_i).
            let a = Vec3::new(s * v.x - r * sy, s * v.y + r * sx, s * v.z + p * sy - q * sx);
            force += Vec3::new(-k_d * a.x, -k_d * a.y, -k_z * a.z);
            // Σ r_i × H_i = Σ (y_i·H_z, −x_i·H_z, x_i·H_y − y_i·H_x), and the
            // flapping Σ k_flap·w_i·(v_i × e_z) = k_flap·(a_y, −a_x, 0).
            torque = Vec3::new(
                -k_z * (sy * v.z + p * syy - q * sxy) + k_flap * a.y,
                k_z * (sx * v.z + p * sxy - q * sxx) - k_flap * a.x,
                -k_d * (sx * v.y - sy * v.x + r * (sxx + syy)),
            );
        }
        let thrust_factor = match self.ground_effect {
            Some((radius_m, height_m)) => ground_effect_factor(radius_m, altitude_m + height_m),
            None => 1.0,
        };
        AeroWrench { thrust_factor, force_body_n: force, torque_body_nm: torque }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover_radps() -> f64 {
        VehicleParams::s500().hover_rotor_speed_rpm() * RAD_PER_S_PER_RPM
    }

    #[test]
    fn default_coefficients_follow_from_their_stated_sources() {
        let v = VehicleParams::s500();
        let k_eta = v.thrust_coefficient / (RAD_PER_S_PER_RPM * RAD_PER_S_PER_RPM);
        let s = AeroSettings::default();
        // Rotor drag: RotorPy's Hummingbird ratio k_d·R/k_η.
        let hummingbird_ratio = 1.19e-4 * 0.10 / 5.57e-6;
        let k_d = hummingbird_ratio * k_eta / S500_ROTOR_RADIUS_M;
        assert!((s.rotor_drag_kgprad - k_d).abs() < 0.01 * k_d, "{k_d}");
        let per_mass = 4.0 * s.rotor_drag_kgprad * hover_radps() / v.mass_kg;
        assert!((per_mass - 0.46).abs() < 0.01, "{per_mass}");
        // Induced inflow: the BEMT slope at hover.
        let slope = induced_inflow_slope_npmps(0.1, 5.7, S500_ROTOR_RADIUS_M, hover_radps(), v.weight_n() / 4.0);
        let k_z = -slope / hover_radps();
        assert!((s.induced_inflow_kgprad - k_z).abs() < 0.01 * k_z, "{k_z}");
        // Flapping: k_η·(8θ/3 − 2λ)·h/R.
        let area = core::f64::consts::PI * S500_ROTOR_RADIUS_M * S500_ROTOR_RADIUS_M;
        let inflow =
            libm::sqrt(v.weight_n() / 4.0 / (2.0 * AIR_DENSITY_KGPM3 * area)) / (hover_radps() * S500_ROTOR_RADIUS_M);
        assert!((inflow - 0.112).abs() < 0.002, "{inflow}");
        let k_flap = k_eta * (8.0 * 0.17 / 3.0 - 2.0 * inflow) * 0.05 / S500_ROTOR_RADIUS_M;
        assert!((s.flapping_kgmprad - k_flap).abs() < 0.02 * k_flap, "{k_flap}");
        // Parasitic drag: the Hummingbird's, scaled by (1.6 / 0.5)^(2/3).
        let scale = libm::pow(v.mass_kg / 0.5, 2.0 / 3.0);
        assert!((s.parasitic_drag_kgpm[0] - 0.005 * scale).abs() < 0.0005);
        assert!((s.parasitic_drag_kgpm[2] - 0.01 * scale).abs() < 0.001);
    }

    /// The linear k_z against the exact blade-element momentum solution in
    /// climb and descent up to 1 m/s (a fifth of the induced velocity,
    /// 5.1 m/s): the linearisation's error grows with V_c/v_h, 5.1 % at
    /// 1 m/s (printed with `--nocapture`), 10 % allowed.
    #[test]
    fn induced_inflow_matches_blade_element_momentum_theory_near_hover() {
        let v = VehicleParams::s500();
        let (sigma, a, radius) = (0.1, 5.7, S500_ROTOR_RADIUS_M);
        let omega = hover_radps();
        let tip = omega * radius;
        let area = core::f64::consts::PI * radius * radius;
        let rho = AIR_DENSITY_KGPM3;
        let c = sigma * a * rho * area * tip * tip / 2.0;
        let hover_thrust = v.weight_n() / 4.0;
        let v_h = libm::sqrt(hover_thrust / (2.0 * rho * area));
        let theta_third = hover_thrust / c + v_h / (2.0 * tip);
        // 2ρA·v_i² + (2ρA·V_c + C/(2ΩR))·v_i − C(θ/3 − V_c/(2ΩR)) = 0.
        let exact_thrust = |climb: f64| {
            let (qa, qb) = (2.0 * rho * area, 2.0 * rho * area * climb + c / (2.0 * tip));
            let qc = -c * (theta_third - climb / (2.0 * tip));
            let v_i = (-qb + libm::sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa);
            c * (theta_third - (climb + v_i) / (2.0 * tip))
        };
        assert!((exact_thrust(0.0) - hover_thrust).abs() < 1e-9);
        let model = AeroModel::new(&AeroSettings { induced_inflow: true, ..AeroSettings::default() }, &v).expect("on");
        let hover_rpm = v.hover_rotor_speed_rpm();
        for climb in [-1.0, -0.5, 0.5, 1.0] {
            let w = model.wrench(Vec3::new(0.0, 0.0, climb), Vec3::zeros(), &[hover_rpm; 4], &[0.0; 4], 10.0);
            let modelled = w.force_body_n.z / 4.0;
            let exact = exact_thrust(climb) - hover_thrust;
            std::println!(
                "{climb:+} m/s: {modelled:.4} N, BEMT {exact:.4} N ({:+.1} %)",
                100.0 * (modelled / exact - 1.0)
            );
            assert!((modelled - exact).abs() < 0.10 * exact.abs(), "{climb} m/s: {modelled} vs {exact}");
        }
    }

    /// Against RotorPy's equations written again in NumPy
    /// (tests/data/aero_reference.py, its output committed beside it): 64
    /// seeded states, every term but ground effect. The same formulas in
    /// f64 differ only by rounding, a few ulps of the largest term, so
    /// 1e-12 relative to the wrench's size.
    #[test]
    fn the_wrench_matches_an_independent_implementation_of_rotorpys_model() {
        let v = VehicleParams::s500();
        let settings = AeroSettings { ground_effect: false, ..AeroSettings::all_on() };
        let model = AeroModel::new(&settings, &v).expect("on");
        let csv = include_str!("../tests/data/aero_reference.csv");
        let mut rows = 0;
        for line in csv.lines().skip(1) {
            let x: Vec<f64> = line.split(',').map(|c| c.parse().expect("a number")).collect();
            let w = model.wrench(
                Vec3::new(x[0], x[1], x[2]),
                Vec3::new(x[3], x[4], x[5]),
                &[x[6], x[7], x[8], x[9]],
                &[0.0; 4],
                10.0,
            );
            let force = Vec3::new(x[10], x[11], x[12]);
            let torque = Vec3::new(x[13], x[14], x[15]);
            assert!((w.force_body_n - force).norm() < 1e-12 * force.norm().max(1.0), "{line}: {w:?}");
            assert!((w.torque_body_nm - torque).norm() < 1e-12 * torque.norm().max(1.0), "{line}: {w:?}");
            rows += 1;
        }
        assert_eq!(rows, 64);
    }

    #[test]
    fn rotor_terms_scale_with_the_loss_and_the_closed_forms_hold_at_hover() {
        // Pure in-plane airspeed, no rotation: H = −k_d·ΣΩ_i·v, flapping
        // k_flap·ΣΩ_i·(v_y, −v_x, 0); a loss f removes its share of rotor i's.
        let v = VehicleParams::s500();
        let s = AeroSettings::all_on();
        let model = AeroModel::new(&s, &v).expect("on");
        let hover = v.hover_rotor_speed_rpm();
        let air = Vec3::new(3.0, -2.0, 0.0);
        let w = model.wrench(air, Vec3::zeros(), &[hover; 4], &[0.0, 0.5, 0.0, 0.0], 10.0);
        let omega_sum = 3.5 * hover * RAD_PER_S_PER_RPM;
        let parasitic =
            Vec3::new(-s.parasitic_drag_kgpm[0] * air.norm() * 3.0, s.parasitic_drag_kgpm[1] * air.norm() * 2.0, 0.0);
        let expected = parasitic + air * (-s.rotor_drag_kgprad * omega_sum);
        assert!((w.force_body_n - expected).norm() < 1e-12, "{w:?} vs {expected:?}");
        let flapping = Vec3::new(-2.0, -3.0, 0.0) * (s.flapping_kgmprad * omega_sum);
        // The H-forces are in the rotor plane through the centre of mass: yaw only, from the unequal rotor 2.
        assert!((w.torque_body_nm.x - flapping.x).abs() < 1e-12 && (w.torque_body_nm.y - flapping.y).abs() < 1e-12);
        // Forward flight pitches the nose up (negative about body y).
        let forward = model.wrench(Vec3::new(5.0, 0.0, 0.0), Vec3::zeros(), &[hover; 4], &[0.0; 4], 10.0);
        assert!(forward.torque_body_nm.y < 0.0 && forward.torque_body_nm.x.abs() < 1e-15);
    }

    #[test]
    fn ground_effect_is_cheeseman_bennett() {
        // 1/(1 − (1/4)²) at z = R, 1/(1 − (1/8)²) at 2R, 4/3 at and below R/2.
        let r = 0.14;
        assert!((ground_effect_factor(r, r) - 16.0 / 15.0).abs() < 1e-12);
        assert!((ground_effect_factor(r, 2.0 * r) - 64.0 / 63.0).abs() < 1e-12);
        assert!((ground_effect_factor(r, 0.5 * r) - 4.0 / 3.0).abs() < 1e-12);
        assert!((ground_effect_factor(r, 0.0) - 4.0 / 3.0).abs() < 1e-12);
        assert!(ground_effect_factor(r, 10.0) - 1.0 < 2e-5);
    }

    #[test]
    fn every_term_off_is_no_model() {
        assert!(AeroModel::new(&AeroSettings::default(), &VehicleParams::s500()).is_none());
    }
}
