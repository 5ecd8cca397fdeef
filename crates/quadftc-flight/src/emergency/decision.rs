//! The multi-criteria decision maker (MCDM) of section 2: "manages the
//! strategic decision and controls the whole architecture". Two decisions:
//!
//! - **Land or crash safely.** "The emergency landing mission continues as
//!   long as the number of functioning motors provides controllability of
//!   the drone otherwise MCDM switches to a safe crash." Controllable means
//!   an identified loss at most the survivable limit (50 % by default: from
//!   52.4 % the faulty rotor cannot give its share of the weight at full
//!   speed and no allocation holds yaw, docs/paper.md section 2), a single faulty rotor (the detector's second-fault monitor:
//!   eq. 25's mixer compensates one f̂, not two), and no sign of lost
//!   control (tilt beyond a limit, roll/pitch saturation that does not end).
//! - **Which site.** The paper names no method; this is Simple Additive
//!   Weighting (SAW, the weighted sum; Hwang and Yoon, "Multiple Attribute
//!   Decision Making", Springer 1981, ch. 3; Triantaphyllou, "Multi-criteria
//!   Decision Making Methods: A Comparative Study", Kluwer 2000, ch. 2): each
//!   criterion is normalised over the candidates by a linear scale
//!   transformation (benefit: x / max, cost: 1 − x / max), and the site with
//!   the largest weighted sum wins. Max-min scaling was rejected: with two
//!   candidates it turns every criterion into all or nothing, so a site
//!   1 m nearer beats one with five times the clearance. SAW rather than
//!   TOPSIS: its score explains itself in telemetry (weight times
//!   criterion), and with at most eight candidates the two rarely differ.

use super::landing_trajectory::MotionLimits;
use super::{MAX_CANDIDATES, SiteCandidate};
use crate::math::Vec3;

/// The weights of the five criteria; they need not sum to one (the
/// ranking only compares sums).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CriteriaWeights {
    /// Horizontal distance from the vehicle to the site (cost).
    pub distance: f32,
    /// Clearance of the site (benefit).
    pub clearance: f32,
    /// Suitability of the ground type (benefit).
    pub ground: f32,
    /// Remaining control authority after the flight there (benefit): the
    /// share of the reach the loss leaves that the flight does not use.
    pub authority: f32,
    /// Estimated time to touchdown (cost).
    pub time: f32,
}

impl Default for CriteriaWeights {
    /// Clearance first (a site with room absorbs the position error), then
    /// distance and ground, then authority and time.
    fn default() -> Self {
        CriteriaWeights { distance: 0.2, clearance: 0.3, ground: 0.2, authority: 0.15, time: 0.15 }
    }
}

/// What the decision about landing concluded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Verdict {
    /// The vehicle stays controllable: land.
    #[default]
    Land,
    /// The loss is beyond the survivable limit, but the vehicle can hover
    /// spinning (a relaxed hover exists for its figures): land in it.
    LandInRelaxedHover,
    /// The identified loss is beyond the survivable limit.
    LossBeyondLimit,
    /// The vehicle is losing control (tilt or saturation).
    ControlLost,
    /// More than one rotor is faulty.
    SecondFault,
    /// The vehicle can fly, but the search found no landable site in its
    /// time or radius (the state machine's verdict; [`verdict`] never
    /// gives it, having no view of the search).
    NoSiteFound,
}

/// Land or crash safely, from the identified loss, the detector's second
/// fault and the control monitor.
pub fn verdict(loss: f32, max_survivable_loss: f32, second_fault: bool, control_lost: bool) -> Verdict {
    if control_lost {
        Verdict::ControlLost
    } else if second_fault {
        Verdict::SecondFault
    } else if !(loss <= max_survivable_loss) {
        Verdict::LossBeyondLimit
    } else {
        Verdict::Land
    }
}

/// What the ranking needs besides the candidates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RankingContext {
    /// Where the vehicle is `[m]`.
    pub position_world_m: Vec3,
    /// The limits for the identified loss.
    pub limits: MotionLimits,
    /// The identified loss, in [0, 1].
    pub loss: f32,
    /// The survivable limit of the loss.
    pub max_survivable_loss: f32,
    /// How far the healthy vehicle may fly to a site `[m]`; the loss
    /// shortens it in proportion to the authority left.
    pub max_reach_m: f32,
    /// The authority left as a share of the healthy vehicle's, when it is
    /// measured rather than read from the loss: in relaxed hover, the
    /// equilibrium's smallest room over the healthy hover's `[-]`.
    pub authority: Option<f32>,
    /// Smallest clearance a site must have to be chosen `[m]`: the
    /// companion's own, widened in relaxed hover by the position error the
    /// spinning vehicle is flying with.
    pub min_clearance_m: f32,
    /// The criteria's weights.
    pub weights: CriteriaWeights,
}

impl RankingContext {
    /// How far the damaged vehicle may fly to a site `[m]`: the healthy
    /// reach times the authority left, at least a fifth of it.
    pub fn reach_m(&self) -> f32 {
        let from_loss =
            || if self.max_survivable_loss > 0.0 { 1.0 - self.loss / self.max_survivable_loss } else { 0.0 };
        let authority = self.authority.unwrap_or_else(from_loss);
        self.max_reach_m * authority.clamp(0.2, 1.0)
    }
}

/// One candidate's criteria, before normalisation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Criteria {
    /// Horizontal distance `[m]`.
    pub distance_m: f32,
    /// Clearance `[m]`.
    pub clearance_m: f32,
    /// Ground suitability in [0, 1].
    pub ground: f32,
    /// Share of the reach left after the flight, in [0, 1].
    pub authority: f32,
    /// Estimated time to touchdown `[s]`.
    pub time_s: f32,
}

/// The ranking of a report's candidates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ranking {
    /// Each candidate's weighted sum, in report order; `None` for
    /// candidates out of reach or not landable.
    pub scores: [Option<f32>; MAX_CANDIDATES],
    /// The winner's index in the report.
    pub best: Option<usize>,
}

/// The criteria of one candidate seen from `context`, with the vehicle at
/// `altitude_m` (for the time estimate).
pub fn criteria(candidate: &SiteCandidate, context: &RankingContext, altitude_m: f32) -> Criteria {
    let offset = candidate.position_world_m - context.position_world_m;
    let distance_m = libm::sqrtf(offset.x * offset.x + offset.y * offset.y);
    let limits = &context.limits;
    // Mean speed of a minimum-jerk move is its peak over 1.875.
    let approach_s = 1.875 * distance_m / limits.horizontal_speed_mps.max(0.05);
    let descent_s = 1.875 * altitude_m.max(0.0) / limits.descent_speed_mps.max(0.05);
    Criteria {
        distance_m,
        clearance_m: candidate.clearance_m,
        ground: candidate.ground.suitability(),
        authority: (1.0 - distance_m / context.reach_m().max(1e-3)).max(0.0),
        time_s: approach_s + descent_s,
    }
}

/// Linear scale normalisation of a non-negative `value` by the largest
/// among the candidates: x / max for a benefit, 1 − x / max for a cost.
fn normalised(value: f32, max: f32, benefit: bool) -> f32 {
    if !(max > 1e-6) {
        return if benefit { 0.0 } else { 1.0 };
    }
    if benefit { value / max } else { 1.0 - value / max }
}

/// Ranks `candidates` by SAW. Candidates that are not landable, out of
/// the damaged vehicle's reach or with less clearance than
/// `context.min_clearance_m` are not scored, unless none is left: then
/// the nearest landable one is taken, since landing anywhere free beats
/// hovering until the battery runs out.
pub fn rank(candidates: &[SiteCandidate], context: &RankingContext, altitude_m: f32) -> Ranking {
    let mut ranking = Ranking::default();
    let count = candidates.len().min(MAX_CANDIDATES);
    let all: [Criteria; MAX_CANDIDATES] = core::array::from_fn(|i| {
        if i < count { criteria(&candidates[i], context, altitude_m) } else { Criteria::default() }
    });
    let landable = |i: usize| candidates[i].ground.is_landable();
    let reach = context.reach_m();
    let mut eligible = [false; MAX_CANDIDATES];
    for i in 0..count {
        eligible[i] = landable(i) && all[i].distance_m <= reach && !(all[i].clearance_m < context.min_clearance_m);
    }
    if !eligible.iter().any(|e| *e) {
        let nearest =
            (0..count).filter(|&i| landable(i)).min_by(|&a, &b| all[a].distance_m.total_cmp(&all[b].distance_m));
        if let Some(i) = nearest {
            eligible[i] = true;
        }
    }
    let fields: [fn(&Criteria) -> f32; 5] =
        [|c| c.distance_m, |c| c.clearance_m, |c| c.ground, |c| c.authority, |c| c.time_s];
    let benefit = [false, true, true, true, false];
    let w = &context.weights;
    let weights = [w.distance, w.clearance, w.ground, w.authority, w.time];
    let mut largest = [0.0f32; 5];
    for i in (0..count).filter(|&i| eligible[i]) {
        for (k, field) in fields.iter().enumerate() {
            largest[k] = largest[k].max(field(&all[i]));
        }
    }
    let mut best: Option<(usize, f32)> = None;
    for i in (0..count).filter(|&i| eligible[i]) {
        let mut score = 0.0;
        for k in 0..5 {
            score += weights[k] * normalised(fields[k](&all[i]), largest[k], benefit[k]);
        }
        ranking.scores[i] = Some(score);
        // Ties keep the earlier candidate: the companion's own order
        // (nearest the image centre first).
        if best.is_none_or(|(_, top)| score > top) {
            best = Some((i, score));
        }
    }
    ranking.best = best.map(|(i, _)| i);
    ranking
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::emergency::GroundType;

    fn site(x: f32, y: f32, clearance_m: f32, ground: GroundType) -> SiteCandidate {
        SiteCandidate { position_world_m: Vec3::new(x, y, 0.0), clearance_m, ground, detector_score: 0.5 }
    }

    fn context(loss: f32) -> RankingContext {
        RankingContext {
            position_world_m: Vec3::new(0.0, 0.0, 10.0),
            limits: MotionLimits::default().for_loss(loss, 0.55, 0.4),
            loss,
            max_survivable_loss: 0.55,
            max_reach_m: 30.0,
            authority: None,
            min_clearance_m: 0.0,
            weights: CriteriaWeights::default(),
        }
    }

    /// The winner of `sites` under `context`.
    fn winner(sites: &[SiteCandidate], context: &RankingContext) -> Option<usize> {
        rank(sites, context, 10.0).best
    }

    #[test]
    fn the_ranking_follows_each_criterion() {
        use GroundType::{Building, Grass, Road};
        let cases: &[(&str, &[SiteCandidate], f32, Option<usize>)] = &[
            ("equal but nearer", &[site(8.0, 0.0, 3.0, Grass), site(2.0, 0.0, 3.0, Grass)], 0.2, Some(1)),
            ("equal but roomier", &[site(4.0, 0.0, 1.5, Grass), site(0.0, 4.0, 4.0, Grass)], 0.2, Some(1)),
            ("grass over road", &[site(3.0, 0.0, 3.0, Road), site(0.0, 3.0, 3.0, Grass)], 0.2, Some(1)),
            ("never a building", &[site(1.0, 0.0, 9.0, Building), site(6.0, 0.0, 2.0, Road)], 0.2, Some(1)),
            ("nothing landable", &[site(1.0, 0.0, 9.0, Building)], 0.2, None),
            // At 50 % the reach is 30·(1 − 0.5/0.55) → its floor, 6 m: the
            // roomy far site is out of reach and the near one wins.
            ("out of reach when damaged", &[site(20.0, 0.0, 8.0, Grass), site(4.0, 0.0, 1.6, Grass)], 0.5, Some(1)),
            // A roomy site twice as far: its clearance wins with a light
            // fault, and it is out of reach at 50 %.
            ("roomier when lightly damaged", &[site(8.0, 0.0, 6.0, Grass), site(4.0, 0.0, 1.6, Grass)], 0.05, Some(0)),
            ("nearer when badly damaged", &[site(8.0, 0.0, 6.0, Grass), site(4.0, 0.0, 1.6, Grass)], 0.5, Some(1)),
            ("nearest when none in reach", &[site(25.0, 0.0, 8.0, Grass), site(18.0, 0.0, 2.0, Grass)], 0.5, Some(1)),
        ];
        for (name, sites, loss, expected) in cases {
            assert_eq!(winner(sites, &context(*loss)), *expected, "{name}");
        }
    }

    #[test]
    fn a_measured_authority_sets_the_reach_and_a_clearance_floor_rules_out_tight_sites() {
        use GroundType::Grass;
        // At 50 % the loss reads a reach of 6 m, and the roomy site 8 m off
        // is out of it; a measured authority of half the healthy vehicle's
        // reaches 15 m, and its clearance wins.
        let sites = [site(8.0, 0.0, 8.0, Grass), site(4.0, 0.0, 1.6, Grass)];
        assert_eq!(winner(&sites, &context(0.5)), Some(1));
        assert_eq!(winner(&sites, &RankingContext { authority: Some(0.5), ..context(0.5) }), Some(0));
        // A near site with 1.6 m wins over a far one with 2.5 m, unless the
        // clearance asked is 2 m; with only tight sites the nearest is taken.
        let sites = [site(2.0, 0.0, 1.6, Grass), site(5.0, 0.0, 2.5, Grass)];
        let floor = RankingContext { min_clearance_m: 2.0, ..context(0.2) };
        assert_eq!(winner(&sites, &context(0.2)), Some(0));
        assert_eq!(winner(&sites, &floor), Some(1));
        assert_eq!(winner(&sites[..1], &floor), Some(0));
    }

    #[test]
    fn scores_are_the_weighted_sum_of_normalised_criteria() {
        // Two sites 3 m away: distance and time (costs, 1 − x/max) score 0
        // for both, authority (x/max) 0.15 for both. The first has half the
        // clearance (0.3 · 0.5) on grass (0.2 · 1), the second all of it
        // (0.3) on a road (0.2 · 0.5).
        let sites = [site(3.0, 0.0, 2.0, GroundType::Grass), site(0.0, 3.0, 4.0, GroundType::Road)];
        let ranking = rank(&sites, &context(0.2), 10.0);
        let [first, second] = [ranking.scores[0].expect("scored"), ranking.scores[1].expect("scored")];
        assert!((first - 0.5).abs() < 1e-5, "{first}");
        assert!((second - 0.55).abs() < 1e-5, "{second}");
        assert_eq!(ranking.best, Some(1));
    }

    #[test]
    fn the_verdict_lands_only_while_controllable() {
        let cases = [
            (0.4, false, false, Verdict::Land),
            (0.55, false, false, Verdict::Land),
            (0.6, false, false, Verdict::LossBeyondLimit),
            (f32::NAN, false, false, Verdict::LossBeyondLimit),
            (0.2, true, false, Verdict::SecondFault),
            (0.2, true, true, Verdict::ControlLost),
            (0.2, false, true, Verdict::ControlLost),
        ];
        for (loss, second, lost, expected) in cases {
            assert_eq!(verdict(loss, 0.55, second, lost), expected, "loss {loss}, second {second}, lost {lost}");
        }
    }
}
