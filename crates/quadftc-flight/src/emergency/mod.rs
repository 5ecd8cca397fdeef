//! The onboard half of section 2's autonomous emergency landing
//! architecture (AELA, Fig. 1): the message the companion computer sends
//! (candidate landing sites), the decision maker that ranks them and
//! chooses landing or a safe crash, the landing trajectory and the state
//! machine that sequences them after a fault identification.
//!
//! Like the rest of the flight code it is `no_std`, allocates nothing and
//! never panics; the companion computer (the paper's Raspberry Pi) does the
//! image processing and only its fixed-size [`LandingReport`] crosses over.

/// Declares a `#[repr(u8)]` enum whose codes count 0, 1, 2… in order (its
/// telemetry codes and image labels), with `ALL` in code order,
/// `from_code` and `name`: written from one list, so that a code, the
/// table and a name can never disagree. Variants take their doc comments
/// and attributes (`#[default]`) as in a plain enum.
macro_rules! coded_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $($(#[$variant_meta:meta])* $variant:ident = $code:literal => $text:literal,)+
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        #[repr(u8)]
        pub enum $name {
            $($(#[$variant_meta])* $variant = $code,)+
        }

        impl $name {
            /// Every value, in code order.
            pub const ALL: [$name; [$($code),+].len()] = [$($name::$variant),+];

            /// The value with this code, if there is one.
            pub fn from_code(code: u8) -> Option<$name> {
                $name::ALL.get(usize::from(code)).copied()
            }

            /// Its name, for plots and logs.
            pub fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $text,)+
                }
            }
        }

        // `from_code` indexes `ALL`: the codes must count up from zero.
        const _: () = {
            let mut i = 0;
            while i < $name::ALL.len() {
                assert!($name::ALL[i] as usize == i, "codes must be 0, 1, 2… in order");
                i += 1;
            }
        };
    };
}

pub mod decision;
pub mod landing_trajectory;
pub mod state_machine;

use crate::math::Vec3;

pub use decision::{CriteriaWeights, Verdict};
pub use landing_trajectory::{DescentProfile, LandingPlan, MotionLimits};
pub use state_machine::{
    Emergency, EmergencyConfig, EmergencyInputs, EmergencyOutput, Phase, RelaxedHoverRoom, RelaxedHoverStatus,
    TransitionReason,
};

/// Most candidate sites one report carries: the message has a fixed size
/// so the flight code can hold it without an allocator.
pub const MAX_CANDIDATES: usize = 8;

coded_enum! {
    /// What the ground is at a point, as the companion's segmentation labels it.
    pub enum GroundType {
        /// Open grass: the best place to land.
        #[default]
        Grass = 0 => "grass",
        /// A road or a paved area: flat, but traffic may come.
        Road = 1 => "road",
        /// A building.
        Building = 2 => "building",
        /// A tree.
        Tree = 3 => "tree",
        /// Water.
        Water = 4 => "water",
        /// A person.
        Person = 5 => "person",
    }
}

impl GroundType {
    /// True where a vehicle may touch down: flat and free (grass, road).
    pub fn is_landable(self) -> bool {
        matches!(self, GroundType::Grass | GroundType::Road)
    }

    /// How suitable the ground is to land on, the decision maker's
    /// ground-type criterion in [0, 1]: grass is soft and empty, a road is
    /// flat but may carry traffic, the rest is not landable.
    pub fn suitability(self) -> f32 {
        match self {
            GroundType::Grass => 1.0,
            GroundType::Road => 0.5,
            _ => 0.0,
        }
    }
}

/// One landing site the companion found free.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SiteCandidate {
    /// Where it is on the ground (z = 0) `[m]`.
    pub position_world_m: Vec3,
    /// Distance from it to the nearest obstacle, the image border or (less
    /// a safety margin) a person `[m]`.
    pub clearance_m: f32,
    /// The ground there.
    pub ground: GroundType,
    /// The companion's own score in [0, 1]: near the image centre (section 2:
    /// "the area that is free from the obstacle and closest to the center of
    /// the image") with room to spare.
    pub detector_score: f32,
}

/// The companion computer's message to the flight code, one per processed
/// camera frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LandingReport {
    /// The candidates, best detector score first; the first `count` are valid.
    pub candidates: [SiteCandidate; MAX_CANDIDATES],
    /// How many candidates are valid (at most [`MAX_CANDIDATES`]).
    pub count: u8,
    /// The point in view farthest from people, buildings and roads: where
    /// to cut the motors if the vehicle cannot land `[m]`.
    pub emptiest_world_m: Option<Vec3>,
    /// Its distance to the nearest of them `[m]`.
    pub emptiest_clearance_m: f32,
    /// The clearance at the site the flight code last told the companion
    /// it is flying to, when that site is in view `[m]`.
    pub target_clearance_m: Option<f32>,
    /// The clearance the companion asks of a site `[m]`.
    pub required_clearance_m: f32,
    /// Distance from the point below the vehicle to the nearest person,
    /// building or road, when that point is in view `[m]`.
    pub nadir_clearance_m: Option<f32>,
}

impl LandingReport {
    /// The valid candidates.
    pub fn candidates(&self) -> &[SiteCandidate] {
        &self.candidates[..usize::from(self.count).min(MAX_CANDIDATES)]
    }
}
