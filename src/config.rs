//! One experiment's configuration: the domain, the model, the teacher's rates and the
//! learner's hyper-parameters (SPEC §3, §4 and §5), all plain data.
//!
//! A [`Config`] is what `tics run` takes on its command line and what a sweep file's
//! experiment expands to. [`Config::validate`] refuses bad values before any work starts, and
//! [`Config::stream_key`] is the "configuration" part of a session's random stream (SPEC §6).

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::domain::{maze, sorting, Domain};
use crate::Error;

/// Which task the learner is taught.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum DomainKind {
    /// Object sorting, 8 actions (SPEC §2.1).
    Sorting,
    /// The standard maze, or the map file given with `map` (SPEC §2.2).
    Maze,
    /// The simplified maze: one optimal action in every cell.
    MazeSimplified,
}

impl DomainKind {
    pub fn name(self) -> &'static str {
        match self {
            DomainKind::Sorting => "sorting",
            DomainKind::Maze => "maze",
            DomainKind::MazeSimplified => "maze-simplified",
        }
    }
}

impl fmt::Display for DomainKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How the Instruction Model learns what a signal means (SPEC §4.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Interpretation {
    /// Policy-based updating: the task model's change is mirrored onto the signal.
    Pu,
    /// Reward-based updating: signals are the states of a second actor-critic.
    Ru,
}

/// A learner: its evaluation sources and optional interpretation method (SPEC §4.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Model {
    /// Learns from the reward function.
    pub rl: bool,
    /// Learns from the teacher's evaluative feedback.
    pub fb: bool,
    /// Learns the meaning of instructions; `None` means no instructions are given.
    pub interpretation: Option<Interpretation>,
}

impl Model {
    /// Whether the model has an interpretation method, so the teacher instructs it.
    pub fn interprets(self) -> bool {
        self.interpretation.is_some()
    }

    /// Whether the model learns a critic — the task model's with RL, the instruction
    /// model's with RU — and so uses `α` and `γ`.
    pub fn has_critic(self) -> bool {
        self.rl || self.interpretation == Some(Interpretation::Ru)
    }

    /// Whether `parameter` can influence this model (SPEC §6).
    pub fn uses(self, parameter: Relevance) -> bool {
        match parameter {
            Relevance::Always => true,
            Relevance::Interpretation => self.interprets(),
            Relevance::Feedback => self.fb,
            Relevance::Critic => self.has_critic(),
        }
    }

    /// The nine models of SPEC §4.5, in the spec's order.
    pub const ALL: [&'static str; 9] = [
        "RL", "FB", "RL+FB", "RL+PU", "FB+PU", "RL+FB+PU", "RL+RU", "FB+RU", "RL+FB+RU",
    ];
}

impl FromStr for Model {
    type Err = Error;

    fn from_str(text: &str) -> Result<Self, Error> {
        let mut model = Model {
            rl: false,
            fb: false,
            interpretation: None,
        };
        let mut order = 0;
        for part in text.split('+') {
            // Components must come in the canonical order RL, FB, PU|RU, each once.
            let (rank, seen) = match part.trim().to_ascii_uppercase().as_str() {
                "RL" => (1, std::mem::replace(&mut model.rl, true)),
                "FB" => (2, std::mem::replace(&mut model.fb, true)),
                "PU" => (
                    3,
                    model.interpretation.replace(Interpretation::Pu).is_some(),
                ),
                "RU" => (
                    3,
                    model.interpretation.replace(Interpretation::Ru).is_some(),
                ),
                _ => return Err(Error::Model(text.to_string())),
            };
            if seen || rank <= order {
                return Err(Error::Model(text.to_string()));
            }
            order = rank;
        }
        if !model.rl && !model.fb {
            return Err(Error::Model(text.to_string()));
        }
        Ok(model)
    }
}

impl fmt::Display for Model {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::with_capacity(3);
        if self.rl {
            parts.push("RL");
        }
        if self.fb {
            parts.push("FB");
        }
        match self.interpretation {
            Some(Interpretation::Pu) => parts.push("PU"),
            Some(Interpretation::Ru) => parts.push("RU"),
            None => {}
        }
        f.write_str(&parts.join("+"))
    }
}

impl Serialize for Model {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Model {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// How the Shaping Component picks the model that acts (SPEC §4.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Decision {
    /// The more confident of the task model and the instruction model acts.
    Arbitrate,
    /// The instruction model acts whenever a signal is shown.
    ImOnly,
}

impl Decision {
    pub fn name(self) -> &'static str {
        match self {
            Decision::Arbitrate => "arbitrate",
            Decision::ImOnly => "im-only",
        }
    }
}

impl fmt::Display for Decision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Which part of the learner a parameter needs in order to matter (SPEC §6).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relevance {
    /// Every model.
    Always,
    /// Models with PU or RU: the teacher instructs them and the shaping component decides.
    Interpretation,
    /// Models with FB: the teacher evaluates their actions.
    Feedback,
    /// Models with a critic, RL or RU (see [`Model::has_critic`]).
    Critic,
}

/// A parameter that some models ignore: its `tics run` name, what it needs in order to
/// matter, and how to put it back to its default.
pub struct Conditional {
    pub name: &'static str,
    pub needs: Relevance,
    reset: fn(&mut Config, &Config),
}

/// The parameters that some models ignore (SPEC §6). Every other parameter matters to every
/// model.
pub const CONDITIONAL_PARAMETERS: [Conditional; 7] = [
    Conditional {
        name: "decision",
        needs: Relevance::Interpretation,
        reset: |c, d| c.decision = d.decision,
    },
    Conditional {
        name: "instruction-rate",
        needs: Relevance::Interpretation,
        reset: |c, d| c.instruction_rate = d.instruction_rate,
    },
    Conditional {
        name: "instruction-error",
        needs: Relevance::Interpretation,
        reset: |c, d| c.instruction_error = d.instruction_error,
    },
    Conditional {
        name: "feedback-rate",
        needs: Relevance::Feedback,
        reset: |c, d| c.feedback_rate = d.feedback_rate,
    },
    Conditional {
        name: "feedback-error",
        needs: Relevance::Feedback,
        reset: |c, d| c.feedback_error = d.feedback_error,
    },
    Conditional {
        name: "gamma",
        needs: Relevance::Critic,
        reset: |c, d| c.gamma = d.gamma,
    },
    Conditional {
        name: "alpha",
        needs: Relevance::Critic,
        reset: |c, d| c.alpha = d.alpha,
    },
];

/// Everything that defines one experiment. Defaults are SPEC's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct Config {
    pub domain: DomainKind,
    /// A maze map file replacing the shipped map; only with `domain = maze`.
    pub map: Option<PathBuf>,
    pub model: Model,
    pub decision: Decision,
    pub sessions: u32,
    pub episodes: u32,
    pub max_steps: u32,
    /// `p_i`: probability that a state is in the teacher's instructable subset.
    pub instruction_rate: f64,
    /// `e_i`: probability that an instruction is perceived as a wrong signal.
    pub instruction_error: f64,
    /// `p_f`: probability that a state-action pair is in the evaluated subset.
    pub feedback_rate: f64,
    /// `e_f`: probability that a given feedback is flipped.
    pub feedback_error: f64,
    pub gamma: f64,
    pub alpha: f64,
    pub beta: f64,
    /// `ε0`, the exploration rate at the session's first step.
    pub epsilon: f64,
    /// Subtracted from ε after every step of the session.
    pub epsilon_decay: f64,
    /// Length of the run of good episodes that marks convergence (SPEC §5).
    pub stable_episodes: u32,
    pub seed: u64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            domain: DomainKind::Sorting,
            map: None,
            model: Model {
                rl: false,
                fb: true,
                interpretation: Some(Interpretation::Pu),
            },
            decision: Decision::Arbitrate,
            sessions: 1000,
            episodes: 1000,
            max_steps: 1000,
            instruction_rate: 1.0,
            instruction_error: 0.0,
            feedback_rate: 1.0,
            feedback_error: 0.0,
            gamma: 0.9,
            alpha: 0.1,
            beta: 0.1,
            epsilon: 0.1,
            epsilon_decay: 0.001,
            stable_episodes: 100,
            seed: 0,
        }
    }
}

/// The largest number of steps one session may take: the contingency counts and the
/// session's step counter are exact up to here.
pub const MAX_SESSION_STEPS: u64 = 1 << 31;

impl Config {
    /// Refuses values the simulator cannot honour, naming the parameter and its range.
    pub fn validate(&self) -> Result<(), Error> {
        let unit = |name: &str, value: f64| -> Result<(), Error> {
            if (0.0..=1.0).contains(&value) {
                Ok(())
            } else {
                Err(Error::param(
                    name,
                    format!("{value} is not a probability; give a value from 0 to 1"),
                ))
            }
        };
        unit("instruction-rate", self.instruction_rate)?;
        unit("instruction-error", self.instruction_error)?;
        unit("feedback-rate", self.feedback_rate)?;
        unit("feedback-error", self.feedback_error)?;
        unit("gamma", self.gamma)?;
        unit("epsilon", self.epsilon)?;
        // Step sizes above 1 overshoot every update and drive the tables to infinity
        // (SPEC §4 reads them as fractions of the error).
        let step_size = |name: &str, value: f64| -> Result<(), Error> {
            if (0.0..=1.0).contains(&value) {
                Ok(())
            } else {
                Err(Error::param(
                    name,
                    format!("{value} is not a step size; give a value from 0 to 1"),
                ))
            }
        };
        step_size("alpha", self.alpha)?;
        step_size("beta", self.beta)?;
        let positive = |name: &str, value: f64| -> Result<(), Error> {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(Error::param(
                    name,
                    format!("{value} must be a finite number ≥ 0"),
                ))
            }
        };
        positive("epsilon-decay", self.epsilon_decay)?;
        let at_least_one = |name: &str, value: u32| -> Result<(), Error> {
            if value >= 1 {
                Ok(())
            } else {
                Err(Error::param(name, "must be at least 1"))
            }
        };
        at_least_one("sessions", self.sessions)?;
        at_least_one("episodes", self.episodes)?;
        at_least_one("max-steps", self.max_steps)?;
        at_least_one("stable-episodes", self.stable_episodes)?;
        if self.stable_episodes > self.episodes {
            return Err(Error::param(
                "stable-episodes",
                format!(
                    "{} is longer than the session ({} episodes), so no session could converge; lower it or raise --episodes",
                    self.stable_episodes, self.episodes
                ),
            ));
        }
        if u64::from(self.episodes) * u64::from(self.max_steps) > MAX_SESSION_STEPS {
            return Err(Error::param(
                "episodes",
                format!("episodes × max-steps must not exceed {MAX_SESSION_STEPS}"),
            ));
        }
        if self.map.is_some() && self.domain != DomainKind::Maze {
            return Err(Error::param(
                "map",
                format!(
                    "a map file only goes with domain `maze`, not `{}`",
                    self.domain
                ),
            ));
        }
        Ok(())
    }

    /// The parameters this configuration's model ignores (SPEC §6), by their `tics run`
    /// names, in [`CONDITIONAL_PARAMETERS`] order.
    pub fn inert_parameters(&self) -> Vec<&'static str> {
        CONDITIONAL_PARAMETERS
            .iter()
            .filter(|p| !self.model.uses(p.needs))
            .map(|p| p.name)
            .collect()
    }

    /// The configuration as its model sees it (SPEC §6): every parameter the model ignores
    /// is set to its default, so that two configurations that differ only in such
    /// parameters are equal, and run the same sessions.
    pub fn normalized(&self) -> Config {
        let default = Config::default();
        let mut config = self.clone();
        for p in &CONDITIONAL_PARAMETERS {
            if !self.model.uses(p.needs) {
                (p.reset)(&mut config, &default);
            }
        }
        config
    }

    /// Builds the domain's tables, reading the map file if one is given.
    pub fn build_domain(&self) -> Result<Domain, Error> {
        match (self.domain, &self.map) {
            (DomainKind::Sorting, None) => Ok(sorting::build()),
            (DomainKind::Maze, None) => maze::standard(),
            (DomainKind::MazeSimplified, None) => maze::simplified(),
            (DomainKind::Maze, Some(path)) => {
                let text = std::fs::read_to_string(path).map_err(|e| Error::read(path, e))?;
                maze::parse(&path.display().to_string(), &text)
            }
            (kind, Some(_)) => Err(Error::param(
                "map",
                format!("a map file only goes with domain `maze`, not `{kind}`"),
            )),
        }
    }

    /// The configuration's share of every session's random stream (SPEC §6).
    ///
    /// It covers everything that changes what a session does — the domain's tables, the
    /// model, the teacher's rates, the hyper-parameters and the seed — and leaves out
    /// `sessions`, `episodes` and `stable_episodes`. So session `k` of a 100-session run is
    /// session `k` of a 1000-session run, and a 300-episode session is the start of the
    /// 1000-episode one; only the measures differ. Parameters the model ignores are
    /// normalised away first ([`Config::normalized`]), so they never change a session.
    pub fn stream_key(&self, domain: &Domain) -> u64 {
        let this = self.normalized();
        let mut hash = Fnv::new();
        hash.write(domain.fingerprint().as_bytes());
        hash.write(this.model.to_string().as_bytes());
        hash.write(this.decision.name().as_bytes());
        hash.write(&this.max_steps.to_le_bytes());
        for value in [
            this.instruction_rate,
            this.instruction_error,
            this.feedback_rate,
            this.feedback_error,
            this.gamma,
            this.alpha,
            this.beta,
            this.epsilon,
            this.epsilon_decay,
        ] {
            hash.write(&value.to_bits().to_le_bytes());
        }
        hash.write(&this.seed.to_le_bytes());
        hash.finish()
    }
}

/// FNV-1a, 64 bit: tiny, fixed forever, so stream keys never change between releases.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    fn write(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.0 ^= u64::from(byte);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
        // A separator, so that ("ab", "c") and ("a", "bc") hash apart.
        self.0 ^= 0xff;
        self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_nine_models_round_trip() {
        for name in Model::ALL {
            let model: Model = name.parse().unwrap();
            assert_eq!(model.to_string(), name);
        }
    }

    #[test]
    fn malformed_models_are_refused() {
        for bad in [
            "", "PU", "RU", "FB+FB", "PU+FB", "RL+PU+RU", "FB+XX", "FB+RL",
        ] {
            assert!(bad.parse::<Model>().is_err(), "{bad} was accepted");
        }
        assert_eq!("rl+fb+pu".parse::<Model>().unwrap().to_string(), "RL+FB+PU");
    }

    #[test]
    fn validation_names_the_parameter() {
        let bad = Config {
            feedback_error: 1.5,
            ..Config::default()
        };
        let message = bad.validate().unwrap_err().to_string();
        assert!(message.contains("feedback-error"), "{message}");
        let bad = Config {
            stable_episodes: 200,
            episodes: 100,
            ..Config::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("stable-episodes"));
        let bad = Config {
            map: Some("x.map".into()),
            ..Config::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("map"));
        assert!(Config::default().validate().is_ok());
    }

    #[test]
    fn a_parameter_enters_the_stream_exactly_when_the_model_uses_it() {
        let domain = Config::default().build_domain().unwrap();
        // Every conditional parameter away from its default.
        let moved = |model: Model| Config {
            model,
            decision: Decision::ImOnly,
            instruction_rate: 0.5,
            instruction_error: 0.25,
            feedback_rate: 0.5,
            feedback_error: 0.25,
            gamma: 0.5,
            alpha: 0.5,
            ..Config::default()
        };
        for name in Model::ALL {
            let model: Model = name.parse().unwrap();
            let all = moved(model);
            let inert = all.inert_parameters();
            for p in &CONDITIONAL_PARAMETERS {
                let mut back = all.clone();
                (p.reset)(&mut back, &Config::default());
                assert_ne!(back, all, "{} has no effect on the config", p.name);
                let same = back.stream_key(&domain) == all.stream_key(&domain);
                assert_eq!(same, !model.uses(p.needs), "{name}: {}", p.name);
                assert_eq!(inert.contains(&p.name), !model.uses(p.needs));
            }
            assert_eq!(all.normalized().normalized(), all.normalized());
            assert_eq!(
                all.normalized().stream_key(&domain),
                all.stream_key(&domain)
            );
        }
        // The study's baselines: one RL and one FB whatever the decision rule.
        let rl: Model = "RL".parse().unwrap();
        assert_eq!(
            moved(rl).normalized(),
            Config {
                model: rl,
                gamma: 0.5,
                alpha: 0.5,
                ..Config::default()
            }
        );
        let fb_pu: Model = "FB+PU".parse().unwrap();
        assert_eq!(moved(fb_pu).inert_parameters(), ["gamma", "alpha"]);
    }

    #[test]
    fn step_sizes_above_one_are_refused() {
        for (alpha, beta) in [(5.0, 0.1), (0.1, 1.5), (-0.1, 0.1), (f64::NAN, 0.1)] {
            let message = Config {
                alpha,
                beta,
                ..Config::default()
            }
            .validate()
            .unwrap_err()
            .to_string();
            assert!(message.contains("step size"), "{message}");
        }
        let edge = Config {
            alpha: 1.0,
            beta: 0.0,
            ..Config::default()
        };
        assert!(edge.validate().is_ok());
    }

    #[test]
    fn stream_key_ignores_measures_but_not_learning() {
        let base = Config::default();
        let domain = base.build_domain().unwrap();
        let key = base.stream_key(&domain);
        let measures = Config {
            sessions: 7,
            episodes: 300,
            stable_episodes: 1,
            ..base.clone()
        };
        assert_eq!(measures.stream_key(&domain), key);
        let learning = Config {
            beta: 0.2,
            ..base.clone()
        };
        assert_ne!(learning.stream_key(&domain), key);
        let seeded = Config { seed: 1, ..base };
        assert_ne!(seeded.stream_key(&domain), key);
    }
}
