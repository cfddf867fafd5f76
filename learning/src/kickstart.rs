//! Kickstarting: PPO with an extra cross-entropy towards a non-learned
//! teacher's advisories, its weight decaying to zero (Schmitt et al.,
//! *Kickstarting deep reinforcement learning*, 2018).
//!
//! The learner plays every episode itself; at every state it visits, the
//! teacher (an [`agents::Controller`]: a baseline alone or under the MVP
//! shield, `--kickstart shielded-rule-shared`) names the advisory it
//! would take, `a*`. The rule, MVP and shielded teachers see what the learner sees;
//! the planner teacher is privileged: it knows the episode's whole traffic
//! ([`agents::planner`]) and names the advisory towards its planned speed
//! for the aircraft. An update's loss gains
//!
//! ```text
//! c_t · L_teacher,   L_teacher = −E[ln π(a* | s)],
//! c_t = floor + (coef − floor) · max(0, 1 − e / episodes)
//! ```
//!
//! with `e` the episodes trained before the update. With a `critical`
//! weight `κ ≠ 1`, the cross-entropy is a weighted mean,
//! `L_teacher = −E[w ln π(a* | s)]`, `w = κ` at the states where the
//! teacher's own shield overrode its policy (the shielded-rule teacher's
//! last-moment resolutions: about 1–2 % of the states on a real sector)
//! and 1 elsewhere; a teacher without a shield weighs every state 1.
//! Since the learner, not
//! the teacher, plays, its best weights are always weights that played.
//! With `floor = 0` (Schmitt et al.'s schedule) the run is plain PPO past
//! `episodes`; a positive floor keeps the teacher's pull for the whole run,
//! because plain PPO on real sectors did not keep what the teacher gave it
//! (`docs/real-airspace.md`).
//!
//! ```
//! use agents::{Baseline, Controller};
//! use learning::kickstart::Kickstart;
//! let k = Kickstart { teacher: Controller::alone(Baseline::Rule), coef: 1.0, episodes: 400, floor: 0.0, critical: 1.0 };
//! assert_eq!(k.coef_at(0), 1.0);
//! assert_eq!(k.coef_at(100), 0.75);
//! assert_eq!(k.coef_at(400), 0.0);
//! assert_eq!(k.coef_at(1_000), 0.0);
//! let kept = Kickstart { floor: 0.2, ..k };
//! assert_eq!(kept.coef_at(200), 0.6);
//! assert_eq!(kept.coef_at(1_000), 0.2);
//! ```

use agents::{Controller, Controllers, Env, Policy};
use airspace::SpeedAdvisory;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A teacher at work in one environment: the policy it runs.
pub struct Teaching {
    policy: Box<dyn Policy>,
    advice: Vec<SpeedAdvisory>,
    /// [`Kickstart::critical`]: the weight of a state its shield overrode.
    critical: f32,
    weights: Vec<f32>,
    overridden: Vec<bool>,
    // Only a random teacher draws from it: the others are deterministic.
    rng: ChaCha8Rng,
}

impl Teaching {
    /// `kickstart`'s teacher, made by `teacher` (its
    /// [`Controller::for_scenario`], built once for every environment).
    pub fn new(kickstart: &Kickstart, teacher: &Controllers) -> Self {
        let policy = teacher.make();
        Self {
            policy,
            advice: Vec::new(),
            critical: kickstart.critical,
            weights: Vec::new(),
            overridden: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }

    /// The teacher's advisories for model `model`'s agents in `env`'s
    /// current observation, in the batch's order.
    pub fn advise(&mut self, env: &Env, model: usize) -> &[SpeedAdvisory] {
        let batch = &env.observation().groups[model];
        self.advice.clear();
        self.advice.resize(batch.len(), SpeedAdvisory::Hold);
        self.policy.act(batch, env.normalisation(), &mut self.rng, &mut self.advice, None);
        &self.advice
    }

    /// The weight of each state of the last [`Teaching::advise`] in the
    /// cross-entropy (module docs); empty while every weight is 1, so that
    /// the loss keeps its plain mean.
    pub fn weights(&mut self) -> &[f32] {
        self.weights.clear();
        #[allow(clippy::float_cmp)]
        if self.critical != 1.0 {
            let shielded = self.policy.overridden(&mut self.overridden);
            let critical = |i: usize| shielded && self.overridden[i];
            self.weights
                .extend((0..self.advice.len()).map(|i| if critical(i) { self.critical } else { 1.0 }));
        }
        &self.weights
    }
}

/// Kickstarting settings (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Kickstart {
    /// Whose advisories: the teacher.
    pub teacher: Controller,
    /// The weight of the teacher's cross-entropy at the first update.
    pub coef: f32,
    /// Training episodes over which the weight falls linearly to `floor`.
    pub episodes: u64,
    /// The weight kept after `episodes`, at most `coef` (0: plain PPO then).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub floor: f32,
    /// The weight, inside the cross-entropy, of a state where the
    /// teacher's shield overrode its policy (module docs; 1: every state alike).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub critical: f32,
}

fn is_zero(x: &f32) -> bool {
    *x == 0.0
}

fn one() -> f32 {
    1.0
}

#[allow(clippy::float_cmp, clippy::trivially_copy_pass_by_ref)]
fn is_one(x: &f32) -> bool {
    *x == 1.0
}

impl Kickstart {
    /// The weight of the teacher's cross-entropy in the update that follows
    /// `episode` training episodes.
    pub fn coef_at(&self, episode: u64) -> f32 {
        let left = 1.0 - episode as f64 / self.episodes.max(1) as f64;
        let (coef, floor) = (f64::from(self.coef), f64::from(self.floor));
        // In [floor, coef]: f32 is the losses' precision.
        #[allow(clippy::cast_possible_truncation)]
        let w = (floor + (coef - floor) * left.max(0.0)) as f32;
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agents::{Decisions, EnvConfig, MvpPolicy, RulePolicy, Shield};
    use scenarios::Scenario;

    /// Flown by the shielded-rule teacher's own advice over a real sector's
    /// episode, its label at every decision is MVP's advisory exactly where
    /// an independent rule-under-MVP shield overrides the rule, and the
    /// rule's everywhere else, weighted `critical` exactly there; and the
    /// episode has both kinds to tell apart.
    #[test]
    fn the_shielded_rule_teacher_names_mvp_exactly_where_the_shield_overrides_the_rule() {
        let scenario = Scenario::suite("de-south").unwrap();
        let nominal = scenario.performance.speed_initial;
        let mut env = Env::new(scenario.clone(), EnvConfig::default()).unwrap();
        let kickstart = Kickstart {
            teacher: Controller::shielded(agents::Baseline::Rule),
            coef: 1.0,
            episodes: 1,
            floor: 0.0,
            critical: 4.0,
        };
        let mut teaching = Teaching::new(&kickstart, &kickstart.teacher.for_scenario(&scenario));
        let mut shield = Shield::new(Box::new(RulePolicy::new(nominal)), Box::new(MvpPolicy::new(nominal)));
        let (mut rule, mut mvp) = (RulePolicy::new(nominal), MvpPolicy::new(nominal));
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let (mut by_rule, mut by_mvp, mut flags) = (Vec::new(), Vec::new(), Vec::new());
        let mut decisions = Decisions::default();
        let (mut overrides, mut kept) = (0, 0);
        env.reset(7);
        while !env.is_done() {
            decisions.resize_for(env.observation());
            for g in 0..env.observation().groups.len() {
                let advice = teaching.advise(&env, g).to_vec();
                let weights = teaching.weights().to_vec();
                let (batch, norm) = (&env.observation().groups[g], env.normalisation());
                for (p, out) in [(&mut rule as &mut dyn Policy, &mut by_rule), (&mut mvp, &mut by_mvp)] {
                    out.clear();
                    out.resize(batch.len(), SpeedAdvisory::Hold);
                    p.act(batch, norm, &mut rng, out, None);
                }
                let mut shielded = vec![SpeedAdvisory::Hold; batch.len()];
                shield.act(batch, norm, &mut rng, &mut shielded, None);
                assert!(shield.overridden(&mut flags));
                for i in 0..batch.len() {
                    let want = if flags[i] { by_mvp[i] } else { by_rule[i] };
                    assert_eq!(advice[i], want, "agent {i} of group {g} at t = {} s", env.sim().time());
                    assert_eq!(weights[i], if flags[i] { 4.0 } else { 1.0 });
                    overrides += usize::from(flags[i]);
                    kept += usize::from(!flags[i] && by_rule[i] != by_mvp[i]);
                }
                decisions.actions[g].copy_from_slice(&advice);
            }
            env.step(&decisions).unwrap();
        }
        assert!(overrides > 0, "the episode must exercise the shield's substitutions");
        assert!(kept > 0, "and decisions where the rule's advisory, not MVP's, stands");
    }
}
