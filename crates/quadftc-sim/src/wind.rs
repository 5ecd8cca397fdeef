//! The wind, the scenario's `[wind]` section: a steady wind with a height
//! profile, Dryden turbulence in the low-altitude form of MIL-HDBK-1797,
//! and discrete 1 − cosine gusts, sampled once per plant step from its own
//! seeded random stream (the same bits on every target). The plant feels
//! it through the airspeed (`dynamics.rs`, `aero.rs`).
//!
//! Dryden (MIL-HDBK-1797, section 3.7 and its appendix; MIL-F-8785C
//! 3.7.2.3 in the notation used here), below 1000 ft, h in feet:
//!
//! - scale lengths L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2;
//! - intensities σ_w = 0.1·W20, σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4,
//!   with W20 the wind speed at 20 ft: 15 kt light, 30 kt moderate, 45 kt
//!   severe (MIL-HDBK-1797 fig. 266);
//! - one-sided spectra in ω `[rad/s]` through frozen turbulence at the
//!   speed V past the air mass: Φ_u = σ_u²·(2L_u/πV) / (1 + (L_u ω/V)²),
//!   Φ_{v,w} = σ²·(L/πV)·(1 + 3(L ω/V)²) / (1 + (L ω/V)²)².
//!
//! (The handbook writes the same spectra with halved lengths, L_v = L_u/2
//! and L_w = h/2, and doubled factors inside.) u lies along the mean wind,
//! v across it, w vertical. A hovering vehicle moves through the air at the
//! mean wind's speed, so V is the speed of the vehicle relative to the mean
//! wind, at least [`MIN_FROZEN_SPEED_MPS`].

use alloc::vec::Vec;

use serde::{Deserialize, Serialize};

use crate::math::Vec3;
use crate::rng::Rng;
use crate::schema::{Choice, Expr, Field, Limit};

/// The random stream of the turbulence (sensors use 1-7, the world 101-102).
pub const WIND_STREAM: u64 = 201;

/// One foot `[m]`.
const FOOT_M: f64 = 0.3048;
/// One knot `[m/s]`.
const KNOT_MPS: f64 = 1852.0 / 3600.0;

/// Lowest frozen-turbulence speed V `[m/s]`: in still mean air a hovering
/// vehicle would see frozen turbulence that never passes it (V → 0).
pub const MIN_FROZEN_SPEED_MPS: f64 = 1.0;

/// Interval between turbulence samples `[s]`, interpolated linearly at the
/// plant steps in between: 100 Hz is a hundred times the Dryden corner
/// V/L of a light wind at low altitude (5 m/s over 6 m), and drawing three
/// Gaussian samples per 1 ms plant step would cost more than the plant.
pub const TURBULENCE_SAMPLE_S: f64 = 0.01;

/// Most discrete gusts a wind may hold: a gust is checked against every
/// plant step's time, so the count bounds that work.
pub const MAX_GUSTS: f64 = 64.0;

/// The `[wind]` declarations (see [`crate::schema`]).
pub const FIELDS: &[Field] = &[
    Field::number("wind.speed_mps", "Wind speed", "m/s")
        .at_least(0.0)
        .at_most(30.0)
        .step(0.5)
        .doc("mean wind speed at the reference height"),
    Field::number("wind.from_deg", "Wind from", "°")
        .at_least(-360.0)
        .at_most(360.0)
        .step(5.0)
        .doc("where the wind blows from, clockwise from north"),
    Field::number("wind.reference_height_m", "Reference height", "m")
        .above(0.0)
        .at_most(300.0)
        .step(1.0)
        .doc("the height at which the wind speed is given"),
    Field::number("wind.profile_exponent", "Profile exponent", "")
        .at_least(0.0)
        .at_most(1.0)
        .step(0.01)
        .doc("α of the power-law profile w(h) = w_ref·(h/h_ref)^α; 0 is a uniform wind"),
    Field::choice(
        "wind.turbulence",
        "Turbulence",
        &[
            Choice { value: "none", label: "None" },
            Choice { value: "light", label: "Light (MIL-HDBK-1797)" },
            Choice { value: "moderate", label: "Moderate (MIL-HDBK-1797)" },
            Choice { value: "severe", label: "Severe (MIL-HDBK-1797)" },
        ],
    )
    .doc("Dryden turbulence by MIL-HDBK-1797's low-altitude levels"),
    Field::number("wind.turbulence_sigma_mps[]", "Turbulence intensity", "m/s")
        .parts("u v w")
        .at_least(0.0)
        .at_most(10.0)
        .step(0.1)
        .doc("explicit σ_u, σ_v, σ_w, replacing the level's"),
    Field::number("wind.turbulence_scale_m[]", "Turbulence scale", "m")
        .parts("u v w")
        .at_least(1.0)
        .at_most(2000.0)
        .step(1.0)
        .doc("explicit scale lengths L_u, L_v, L_w, replacing the level's"),
    Field::list("wind.gusts", "Gusts")
        .parts("Gust")
        .at_least(0.0)
        .at_most(MAX_GUSTS)
        .doc("discrete 1 − cosine gusts (MAX_GUSTS)"),
    Field::number("wind.gusts[].at_s", "Start", "s")
        .at_least(0.0)
        .max(Limit::Closed(Expr::Field("duration_s")))
        .required()
        .doc("when the gust begins"),
    Field::number("wind.gusts[].duration_s", "Duration", "s")
        .above(0.0)
        .at_most(60.0)
        .required()
        .doc("how long the gust lasts"),
    Field::number("wind.gusts[].peak_mps[]", "Peak", "m/s")
        .parts("x y z")
        .at_least(-30.0)
        .at_most(30.0)
        .required()
        .doc("the gust's peak velocity in the world frame"),
];

/// The `[wind]` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindSettings {
    /// Mean wind speed at the reference height `[m/s]`.
    pub speed_mps: f64,
    /// Where the wind blows from, clockwise from north (0 from the north,
    /// 90 from the east), the meteorological convention `[deg]`.
    pub from_deg: f64,
    /// Height at which `speed_mps` is measured `[m]` (10 m, the standard
    /// anemometer height).
    pub reference_height_m: f64,
    /// Power-law exponent α of the profile w(h) = w_ref·(h/h_ref)^α `[-]`;
    /// 1/7 for open country (Counihan 1975). 0 is a uniform wind.
    pub profile_exponent: f64,
    /// Dryden turbulence by MIL-HDBK-1797's levels.
    pub turbulence: TurbulenceLevel,
    /// Explicit intensities (σ_u, σ_v, σ_w) `[m/s]`, replacing the level's
    /// height-dependent ones.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turbulence_sigma_mps: Option<[f64; 3]>,
    /// Explicit scale lengths (L_u, L_v, L_w) `[m]`, replacing the
    /// height-dependent ones.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turbulence_scale_m: Option<[f64; 3]>,
    /// Discrete gusts.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub gusts: Vec<Gust>,
}

impl Default for WindSettings {
    fn default() -> Self {
        WindSettings {
            speed_mps: 0.0,
            from_deg: 0.0,
            reference_height_m: 10.0,
            profile_exponent: 1.0 / 7.0,
            turbulence: TurbulenceLevel::None,
            turbulence_sigma_mps: None,
            turbulence_scale_m: None,
            gusts: Vec::new(),
        }
    }
}

/// MIL-HDBK-1797's turbulence levels at low altitude.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TurbulenceLevel {
    /// No turbulence (unless explicit intensities are given).
    #[default]
    None,
    /// W20 = 15 kt.
    Light,
    /// W20 = 30 kt.
    Moderate,
    /// W20 = 45 kt.
    Severe,
}

impl TurbulenceLevel {
    /// The wind speed at 20 ft that sets this level `[m/s]`.
    pub fn wind_at_20_ft_mps(self) -> f64 {
        KNOT_MPS
            * match self {
                TurbulenceLevel::None => 0.0,
                TurbulenceLevel::Light => 15.0,
                TurbulenceLevel::Moderate => 30.0,
                TurbulenceLevel::Severe => 45.0,
            }
    }
}

/// A discrete gust, MIL-HDBK-1797's 1 − cosine shape in time:
/// w(t) = (w_peak/2)·(1 − cos(2π(t − t0)/duration)) for t0 ≤ t ≤ t0 + duration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gust {
    /// Start `[s]`.
    pub at_s: f64,
    /// Length `[s]`.
    pub duration_s: f64,
    /// Peak wind in the world frame (x east, y north, z up) `[m/s]`.
    pub peak_mps: [f64; 3],
}

/// Dryden scale lengths and intensities at one height.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrydenParameters {
    /// (L_u, L_v, L_w) `[m]`.
    pub scale_m: [f64; 3],
    /// (σ_u, σ_v, σ_w) `[m/s]`.
    pub sigma_mps: [f64; 3],
}

/// MIL-HDBK-1797's low-altitude lengths and intensities at `height_m`
/// (held within 10-1000 ft, where the low-altitude form applies) for a
/// wind of `wind_at_20_ft_mps`.
pub fn dryden_low_altitude(height_m: f64, wind_at_20_ft_mps: f64) -> DrydenParameters {
    let h_ft = (height_m / FOOT_M).clamp(10.0, 1000.0);
    let base = 0.177 + 0.000823 * h_ft;
    let length_ft = h_ft / libm::pow(base, 1.2);
    let sigma_w = 0.1 * wind_at_20_ft_mps;
    let sigma_uv = sigma_w / libm::pow(base, 0.4);
    DrydenParameters {
        scale_m: [length_ft * FOOT_M, length_ft * FOOT_M, h_ft * FOOT_M],
        sigma_mps: [sigma_uv, sigma_uv, sigma_w],
    }
}

/// The one-sided Dryden spectrum of axis `axis` (0 u, 1 v, 2 w) at
/// `omega_radps` for frozen-turbulence speed `speed_mps` `[(m/s)²/(rad/s)]`;
/// its integral over ω from 0 to ∞ is σ².
pub fn dryden_psd(parameters: &DrydenParameters, axis: usize, speed_mps: f64, omega_radps: f64) -> f64 {
    let length = parameters.scale_m[axis];
    let sigma = parameters.sigma_mps[axis];
    let x = length * omega_radps / speed_mps;
    if axis == 0 {
        sigma * sigma * 2.0 * length / (core::f64::consts::PI * speed_mps) / (1.0 + x * x)
    } else {
        sigma * sigma * length / (core::f64::consts::PI * speed_mps) * (1.0 + 3.0 * x * x)
            / ((1.0 + x * x) * (1.0 + x * x))
    }
}

/// Shaping filters of the three axes, advanced one turbulence sample at a
/// time. u is H_u(s) = σ_u·sqrt(2T_u)/(1 + T_u s) driven by unit white
/// noise, discretised exactly (an Ornstein-Uhlenbeck process); v and w are
/// H(s) = σ·sqrt(T)·(1 + √3·T s)/(1 + T s)², T = L/V, as two first-order
/// lags: the first exact, the second integrating the first's trapezoid
/// (error of order (Δt/T)², 1e-4 at 100 Hz for T = 1 s), output
/// x2 + √3·(x1 − x2).
#[derive(Clone, Debug, Default, PartialEq)]
struct DrydenFilters {
    u: f64,
    v: [f64; 2],
    w: [f64; 2],
}

/// The wind as the plant samples it.
#[derive(Clone, Debug)]
pub struct WindField {
    settings: WindSettings,
    /// Unit vector the mean wind blows toward (world, horizontal).
    downwind: Vec3,
    /// Unit vector across it (world, horizontal, 90° counter-clockwise).
    crosswind: Vec3,
    turbulent: bool,
    filters: DrydenFilters,
    rng: Rng,
    /// Plant steps between turbulence samples.
    steps_per_sample: u64,
    /// Time between turbulence samples `[s]`.
    sample_interval_s: f64,
    /// Plant steps since the last sample.
    phase: u64,
    /// Mean wind and turbulence at the last and next sample (world) `[m/s]`.
    previous_mps: Vec3,
    next_mps: Vec3,
    /// The interpolation's change per plant step `[m/s]`.
    change_per_step_mps: Vec3,
    /// Turbulence samples drawn so far.
    samples: u64,
    /// The conditions of the shaping filters, refreshed every
    /// [`REFRESH_SAMPLES`] samples.
    conditions: Conditions,
}

/// Turbulence samples between two refreshes of the mean wind at the
/// vehicle's height and of the filters' coefficients: 0.1 s, in which a
/// vehicle climbing at 2 m/s changes L_w by 3 % at 6 m. The powers and
/// exponentials they take would otherwise cost more than the plant step.
pub const REFRESH_SAMPLES: u64 = 10;

/// The mean wind and the shaping filters' coefficients at the vehicle's
/// height and speed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Conditions {
    mean_mps: Vec3,
    /// e^(−Δt·V/L) per axis.
    decay: [f64; 3],
    /// σ per axis `[m/s]`.
    sigma_mps: [f64; 3],
}

impl WindField {
    /// The field of a scenario, seeded by `seed`, sampled every `plant_step_s`.
    pub fn new(settings: &WindSettings, seed: u64, plant_step_s: f64) -> Self {
        let from = settings.from_deg.to_radians();
        // Blowing from the compass direction `from`: toward −(sin, cos) in (east, north).
        let downwind = Vec3::new(-libm::sin(from), -libm::cos(from), 0.0);
        let crosswind = Vec3::new(-downwind.y, downwind.x, 0.0);
        let turbulent = settings.turbulence != TurbulenceLevel::None || settings.turbulence_sigma_mps.is_some();
        let steps_per_sample = libm::round(TURBULENCE_SAMPLE_S / plant_step_s).max(1.0) as u64;
        WindField {
            settings: settings.clone(),
            downwind,
            crosswind,
            turbulent,
            filters: DrydenFilters::default(),
            rng: Rng::new(seed, WIND_STREAM),
            steps_per_sample,
            sample_interval_s: steps_per_sample as f64 * plant_step_s,
            phase: 0,
            previous_mps: Vec3::zeros(),
            next_mps: Vec3::zeros(),
            change_per_step_mps: Vec3::zeros(),
            samples: 0,
            conditions: Conditions::default(),
        }
    }

    /// The mean wind at a height above the ground `[m/s]` (world).
    pub fn mean_wind_mps(&self, height_m: f64) -> Vec3 {
        let s = &self.settings;
        if s.speed_mps == 0.0 {
            return Vec3::zeros();
        }
        let ratio = (height_m / s.reference_height_m).max(0.0);
        self.downwind * (s.speed_mps * libm::pow(ratio, s.profile_exponent))
    }

    /// The Dryden lengths and intensities at a height.
    pub fn dryden_at(&self, height_m: f64) -> DrydenParameters {
        let s = &self.settings;
        let mut parameters = dryden_low_altitude(height_m, s.turbulence.wind_at_20_ft_mps());
        if let Some(sigma) = s.turbulence_sigma_mps {
            parameters.sigma_mps = sigma;
        }
        if let Some(scale) = s.turbulence_scale_m {
            parameters.scale_m = scale;
        }
        parameters
    }

    /// The wind at the start of the next plant step, for a vehicle at
    /// `position_world_m` moving at `velocity_world_mps`, at time `t_s`;
    /// advances the field by one plant step.
    #[inline]
    pub fn update(&mut self, t_s: f64, position_world_m: Vec3, velocity_world_mps: Vec3) -> Vec3 {
        if self.phase == 0 {
            if self.samples == 0 {
                self.next_mps = self.sample(position_world_m, velocity_world_mps);
            }
            self.previous_mps = self.next_mps;
            self.next_mps = self.sample(position_world_m, velocity_world_mps);
            self.change_per_step_mps = (self.next_mps - self.previous_mps) * (1.0 / self.steps_per_sample as f64);
        }
        let mut wind = self.previous_mps + self.change_per_step_mps * self.phase as f64;
        // A counter, not a division of the step count: this runs every plant step.
        self.phase += 1;
        if self.phase == self.steps_per_sample {
            self.phase = 0;
        }
        for gust in &self.settings.gusts {
            let since_s = t_s - gust.at_s;
            if since_s > 0.0 && since_s < gust.duration_s {
                let shape = 0.5 * (1.0 - libm::cos(2.0 * core::f64::consts::PI * since_s / gust.duration_s));
                wind += Vec3::from(gust.peak_mps) * shape;
            }
        }
        wind
    }

    /// The mean wind plus one new turbulence sample at this height.
    fn sample(&mut self, position_world_m: Vec3, velocity_world_mps: Vec3) -> Vec3 {
        if self.samples.is_multiple_of(REFRESH_SAMPLES) {
            self.conditions = self.conditions_at(position_world_m.z.max(0.0), velocity_world_mps);
        }
        self.samples += 1;
        let c = self.conditions;
        if !self.turbulent {
            return c.mean_mps;
        }
        let [sigma_u, sigma_v, sigma_w] = c.sigma_mps;
        let [decay_u, decay_v, decay_w] = c.decay;
        let f = &mut self.filters;
        f.u = decay_u * f.u + sigma_u * libm::sqrt(1.0 - decay_u * decay_u) * self.rng.standard_normal();
        let v = second_order(&mut f.v, decay_v, sigma_v, self.rng.standard_normal());
        let w = second_order(&mut f.w, decay_w, sigma_w, self.rng.standard_normal());
        c.mean_mps + self.downwind * f.u + self.crosswind * v + Vec3::new(0.0, 0.0, w)
    }

    /// The mean wind and filter coefficients at a height, for a vehicle
    /// moving at `velocity_world_mps`: V is its speed past the mean wind.
    fn conditions_at(&self, height_m: f64, velocity_world_mps: Vec3) -> Conditions {
        let mean_mps = self.mean_wind_mps(height_m);
        if !self.turbulent {
            return Conditions { mean_mps, ..Conditions::default() };
        }
        let parameters = self.dryden_at(height_m);
        let speed = (velocity_world_mps - mean_mps).norm().max(MIN_FROZEN_SPEED_MPS);
        let decay = parameters.scale_m.map(|length| libm::exp(-self.sample_interval_s * speed / length));
        Conditions { mean_mps, decay, sigma_mps: parameters.sigma_mps }
    }
}

/// One step of σ·sqrt(T)·(1 + √3·T s)/(1 + T s)² (see [`DrydenFilters`]):
/// x1 is exact with stationary variance σ²/2, x2 follows x1's trapezoid.
fn second_order(state: &mut [f64; 2], decay: f64, sigma: f64, normal: f64) -> f64 {
    let [x1, x2] = *state;
    let x1_next = decay * x1 + sigma * libm::sqrt(0.5 * (1.0 - decay * decay)) * normal;
    let x2_next = decay * x2 + (1.0 - decay) * 0.5 * (x1 + x1_next);
    *state = [x1_next, x2_next];
    x2_next + libm::sqrt(3.0) * (x1_next - x2_next)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_low_altitude_formulas_give_the_handbook_figures() {
        // At 20 ft: L_w = 20 ft, L_u = 20 / 0.19346^1.2 = 143.5 ft; light:
        // σ_w = 1.5 kt, σ_u = 1.5 / 0.19346^0.4 = 2.894 kt.
        let p = dryden_low_altitude(20.0 * FOOT_M, TurbulenceLevel::Light.wind_at_20_ft_mps());
        assert!((p.scale_m[2] / FOOT_M - 20.0).abs() < 1e-9);
        assert!((p.scale_m[0] / FOOT_M - 143.5).abs() < 0.1, "{:?}", p);
        assert!((p.sigma_mps[2] / KNOT_MPS - 1.5).abs() < 1e-9);
        assert!((p.sigma_mps[0] / KNOT_MPS - 2.894).abs() < 0.002, "{:?}", p);
        // Held at 10 ft below.
        assert_eq!(dryden_low_altitude(0.5, 7.0), dryden_low_altitude(10.0 * FOOT_M, 7.0));
    }

    #[test]
    fn each_spectrum_integrates_to_its_variance() {
        let p = DrydenParameters { scale_m: [40.0, 40.0, 6.0], sigma_mps: [1.4, 1.4, 0.8] };
        for axis in 0..3 {
            // ω = tan(θ): ∫Φ dω = ∫Φ(tan θ)/cos²θ dθ over (0, π/2), midpoint rule.
            let n = 200_000;
            let integral: f64 = (0..n)
                .map(|k| {
                    let theta = (k as f64 + 0.5) / n as f64 * core::f64::consts::FRAC_PI_2;
                    let c = libm::cos(theta);
                    dryden_psd(&p, axis, 5.0, libm::tan(theta)) / (c * c)
                })
                .sum::<f64>()
                * core::f64::consts::FRAC_PI_2
                / n as f64;
            let variance = p.sigma_mps[axis] * p.sigma_mps[axis];
            assert!((integral - variance).abs() < 1e-4 * variance, "axis {axis}: {integral} vs {variance}");
        }
    }

    #[test]
    fn the_mean_wind_follows_its_direction_and_profile() {
        let settings = WindSettings { speed_mps: 5.0, from_deg: 90.0, ..WindSettings::default() };
        let field = WindField::new(&settings, 1, 0.001);
        // From the east: blowing toward −x; 5 m/s at 10 m, (2/10)^(1/7) of it at 2 m.
        let at_ten = field.mean_wind_mps(10.0);
        assert!((at_ten.x + 5.0).abs() < 1e-12 && at_ten.y.abs() < 1e-12, "{at_ten:?}");
        let at_two = field.mean_wind_mps(2.0);
        assert!((at_two.x + 5.0 * libm::pow(0.2, 1.0 / 7.0)).abs() < 1e-12);
        assert_eq!(field.mean_wind_mps(0.0), Vec3::zeros());
    }

    #[test]
    fn a_gust_is_one_minus_cosine() {
        let gust = Gust { at_s: 1.0, duration_s: 2.0, peak_mps: [0.0, 4.0, 0.0] };
        let settings = WindSettings { gusts: alloc::vec![gust], ..WindSettings::default() };
        let mut field = WindField::new(&settings, 1, 0.001);
        let winds: Vec<Vec3> =
            (0..4000).map(|k| field.update(k as f64 * 0.001, Vec3::zeros(), Vec3::zeros())).collect();
        assert_eq!(winds[1000], Vec3::zeros());
        assert!((winds[2000].y - 4.0).abs() < 1e-12, "peak at mid-gust: {:?}", winds[2000]);
        assert!((winds[1500].y - 2.0).abs() < 1e-9, "half at a quarter: {:?}", winds[1500]);
        assert_eq!(winds[3500], Vec3::zeros());
    }

    /// An in-place radix-2 FFT of `re`, `im` (length a power of two).
    fn fft(re: &mut [f64], im: &mut [f64]) {
        let n = re.len();
        let mut j = 0;
        for i in 1..n {
            let mut bit = n >> 1;
            while j & bit != 0 {
                j ^= bit;
                bit >>= 1;
            }
            j |= bit;
            if i < j {
                re.swap(i, j);
                im.swap(i, j);
            }
        }
        let mut len = 2;
        while len <= n {
            let angle = -2.0 * core::f64::consts::PI / len as f64;
            for start in (0..n).step_by(len) {
                for k in 0..len / 2 {
                    let (s, c) = (libm::sin(angle * k as f64), libm::cos(angle * k as f64));
                    let (a, b) = (start + k, start + k + len / 2);
                    let (tr, ti) = (re[b] * c - im[b] * s, re[b] * s + im[b] * c);
                    re[b] = re[a] - tr;
                    im[b] = im[a] - ti;
                    re[a] += tr;
                    im[a] += ti;
                }
            }
            len <<= 1;
        }
    }

    /// Welch's estimate of the one-sided spectrum in ω of `x` sampled at
    /// `rate_hz`: Hann-windowed segments of `n`, half overlapping; returns
    /// (ω `[rad/s]`, Φ `[(m/s)²/(rad/s)]`) per bin.
    fn welch(x: &[f64], rate_hz: f64, n: usize) -> Vec<(f64, f64)> {
        let window: Vec<f64> =
            (0..n).map(|k| 0.5 - 0.5 * libm::cos(2.0 * core::f64::consts::PI * k as f64 / n as f64)).collect();
        let power: f64 = window.iter().map(|w| w * w).sum();
        let mut sum = alloc::vec![0.0; n / 2];
        let mut segments = 0;
        let mut start = 0;
        while start + n <= x.len() {
            let mean = x[start..start + n].iter().sum::<f64>() / n as f64;
            let mut re: Vec<f64> = (0..n).map(|k| (x[start + k] - mean) * window[k]).collect();
            let mut im = alloc::vec![0.0; n];
            fft(&mut re, &mut im);
            for (bin, s) in sum.iter_mut().enumerate() {
                *s += re[bin] * re[bin] + im[bin] * im[bin];
            }
            segments += 1;
            start += n / 2;
        }
        // One-sided per hertz: 2|X|²/(f_s·Σw²); per rad/s: divided by 2π.
        let scale = 2.0 / (rate_hz * power * segments as f64) / (2.0 * core::f64::consts::PI);
        sum.iter()
            .enumerate()
            .map(|(bin, s)| (2.0 * core::f64::consts::PI * bin as f64 * rate_hz / n as f64, s * scale))
            .collect()
    }

    /// MIL-HDBK-1797's form from a long seeded run: ten hours of light
    /// turbulence at 20 ft in a 5 m/s wind (at 10 m), sampled where the
    /// plant samples it. Each axis's standard deviation within 10 % of σ,
    /// and Welch's spectrum averaged over octave bands from 0.025 to 6.4 Hz
    /// within 10 % of the Dryden spectrum averaged over the same bins
    /// (statistical error per band a few per cent: hundreds of segments).
    #[test]
    fn dryden_turbulence_has_the_handbooks_spread_and_spectrum() {
        let settings = WindSettings { speed_mps: 5.0, turbulence: TurbulenceLevel::Light, ..WindSettings::default() };
        let position = Vec3::new(0.0, 0.0, 20.0 * FOOT_M);
        let mut field = WindField::new(&settings, 17, TURBULENCE_SAMPLE_S);
        let mean = field.mean_wind_mps(position.z);
        let parameters = field.dryden_at(position.z);
        let speed = mean.norm();
        let rate_hz = 1.0 / TURBULENCE_SAMPLE_S;
        let samples = (10.0 * 3600.0 * rate_hz) as usize;
        let mut axes = [Vec::with_capacity(samples), Vec::with_capacity(samples), Vec::with_capacity(samples)];
        for k in 0..samples {
            let gust = field.update(k as f64 * TURBULENCE_SAMPLE_S, position, Vec3::zeros()) - mean;
            axes[0].push(gust.dot(&field.downwind));
            axes[1].push(gust.dot(&field.crosswind));
            axes[2].push(gust.z);
        }
        for (axis, x) in axes.iter().enumerate() {
            let m = x.iter().sum::<f64>() / x.len() as f64;
            let sd = libm::sqrt(x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len() as f64);
            let sigma = parameters.sigma_mps[axis];
            std::println!("axis {axis}: sd {sd:.4} m/s, sigma {sigma:.4} m/s ({:+.1} %)", 100.0 * (sd / sigma - 1.0));
            assert!((sd - sigma).abs() < 0.1 * sigma, "axis {axis}: sd {sd} vs σ {sigma}");
            let spectrum = welch(x, rate_hz, 16384);
            let mut band_low_hz = 0.025;
            while band_low_hz < 6.4 {
                let (low, high) =
                    (2.0 * core::f64::consts::PI * band_low_hz, 4.0 * core::f64::consts::PI * band_low_hz);
                let bins: Vec<&(f64, f64)> = spectrum.iter().filter(|(w, _)| *w >= low && *w < high).collect();
                let measured = bins.iter().map(|(_, p)| p).sum::<f64>() / bins.len() as f64;
                let expected =
                    bins.iter().map(|(w, _)| dryden_psd(&parameters, axis, speed, *w)).sum::<f64>() / bins.len() as f64;
                std::println!(
                    "  {band_low_hz:.3}-{:.3} Hz: {measured:.4e} vs {expected:.4e} ({:+.1} %)",
                    2.0 * band_low_hz,
                    100.0 * (measured / expected - 1.0)
                );
                assert!((measured - expected).abs() < 0.1 * expected, "axis {axis}, band from {band_low_hz} Hz");
                band_low_hz *= 2.0;
            }
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_wind() {
        let settings =
            WindSettings { speed_mps: 5.0, turbulence: TurbulenceLevel::Moderate, ..WindSettings::default() };
        let run = |seed| {
            let mut field = WindField::new(&settings, seed, 0.001);
            (0..500)
                .map(|k| field.update(k as f64 * 0.001, Vec3::new(0.0, 0.0, 12.0), Vec3::zeros()))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }
}
