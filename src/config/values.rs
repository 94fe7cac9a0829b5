//! The named values a parameter takes (SPEC §3, §4 and §9): the domain, the model and its
//! interpretation, the decision rule, the convergence rule, and the teacher's and learner's
//! variants, each with its name in sweep files, on the command line and in the dataset, and
//! a refusal that lists the names when a text is none of them.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::Relevance;
use crate::Error;

/// Which task the learner is taught.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DomainKind {
    /// Object sorting, 8 actions (SPEC §2.1).
    Sorting,
    /// The standard maze, or the map file given with `map` (SPEC §2.2).
    Maze,
    /// The simplified maze: one optimal action in every cell.
    MazeSimplified,
    /// The study's robot experiment: sorting with `TakePicture`, in presentations
    /// ([`crate::domain::robot`]).
    RobotSorting,
    /// The task file given with `task` (SPEC §10, [`crate::domain::task`]).
    Task,
}

impl DomainKind {
    /// The built-in domains, which need no file.
    pub const ALL: [DomainKind; 4] = [
        DomainKind::Sorting,
        DomainKind::Maze,
        DomainKind::MazeSimplified,
        DomainKind::RobotSorting,
    ];

    /// Every value `domain` takes: the built-in domains, then `task`.
    pub const CHOICES: [DomainKind; 5] = [
        DomainKind::Sorting,
        DomainKind::Maze,
        DomainKind::MazeSimplified,
        DomainKind::RobotSorting,
        DomainKind::Task,
    ];

    pub fn name(self) -> &'static str {
        match self {
            DomainKind::Sorting => "sorting",
            DomainKind::Maze => "maze",
            DomainKind::MazeSimplified => "maze-simplified",
            DomainKind::RobotSorting => "robot-sorting",
            DomainKind::Task => "task",
        }
    }
}

impl fmt::Display for DomainKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for DomainKind {
    type Err = Error;

    fn from_str(text: &str) -> Result<Self, Error> {
        one_of(&DomainKind::CHOICES, DomainKind::name, text, "domain")
    }
}

/// The value of `all` named `text`, or an error that lists the names.
fn one_of<T: Copy>(
    all: &[T],
    name: fn(T) -> &'static str,
    text: &str,
    parameter: &str,
) -> Result<T, Error> {
    all.iter()
        .copied()
        .find(|&t| name(t) == text)
        .ok_or_else(|| {
            let names: Vec<String> = all.iter().map(|&t| format!("`{}`", name(t))).collect();
            Error::param(
                parameter,
                format!("`{text}` is none of {}; give one of them", names.join(", ")),
            )
        })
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
            Relevance::Feedback | Relevance::TicsFeedback => self.fb,
            Relevance::Critic => self.has_critic(),
            // What the model needs; the configuration may rule them out (`Config::uses`).
            Relevance::Asking | Relevance::SeveralSignals => self.interprets(),
            Relevance::Teacher => self.fb || self.interprets(),
            Relevance::Tics | Relevance::Robot | Relevance::QRobot => true,
            Relevance::Arbitration | Relevance::QShaping => self.interprets(),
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
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Decision {
    /// The more confident of the task model and the instruction model acts.
    Arbitrate,
    /// The instruction model acts whenever a signal is shown.
    ImOnly,
}

impl Decision {
    pub const ALL: [Decision; 2] = [Decision::Arbitrate, Decision::ImOnly];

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

impl FromStr for Decision {
    type Err = Error;

    fn from_str(text: &str) -> Result<Self, Error> {
        one_of(&Decision::ALL, Decision::name, text, "decision")
    }
}

/// How a session's convergence episode `k*` is read from its episodes (SPEC §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ConvergenceRule {
    /// The first episode that starts a run of `stable-episodes` episodes all meeting the
    /// criterion: the study's reading, and the default.
    Window,
    /// The first episode at which the mean steps of the last `stable-episodes` episodes
    /// (fewer at the start) is at most the criterion's threshold.
    TrailingMean,
}

impl ConvergenceRule {
    pub const ALL: [ConvergenceRule; 2] = [ConvergenceRule::Window, ConvergenceRule::TrailingMean];

    pub fn name(self) -> &'static str {
        match self {
            ConvergenceRule::Window => "window",
            ConvergenceRule::TrailingMean => "trailing-mean",
        }
    }
}

impl fmt::Display for ConvergenceRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ConvergenceRule {
    type Err = Error;

    fn from_str(text: &str) -> Result<Self, Error> {
        one_of(
            &ConvergenceRule::ALL,
            ConvergenceRule::name,
            text,
            "convergence",
        )
    }
}

/// Declares a named enum of a parameter: its variants with their names, `ALL`, `name`,
/// `Display` and `FromStr` (whose error lists the names).
macro_rules! named_enum {
    ($(#[$doc:meta])* $ty:ident, $parameter:literal {
        $($(#[$vdoc:meta])* $variant:ident = $name:literal,)*
    }) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
        #[serde(rename_all = "kebab-case")]
        pub enum $ty {
            $($(#[$vdoc])* $variant,)*
        }

        impl $ty {
            pub const ALL: &'static [$ty] = &[$($ty::$variant),*];

            pub fn name(self) -> &'static str {
                match self {
                    $($ty::$variant => $name,)*
                }
            }
        }

        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }

        impl FromStr for $ty {
            type Err = Error;

            fn from_str(text: &str) -> Result<Self, Error> {
                one_of($ty::ALL, $ty::name, text, $parameter)
            }
        }
    };
}

named_enum! {
    /// When the teacher instructs (SPEC §3, extended by SPEC §9; see [`crate::teacher`]).
    Protocol, "protocol" {
        /// SPEC §3: only when the Contingency Model shows no signal, or one that does not
        /// mean the teacher's action.
        Transparent = "transparent",
        /// In every instructable state, whatever the Contingency Model shows.
        Opaque = "opaque",
        /// Only when the learner asks: its decision confidence is below `ask-below`.
        Ask = "ask",
    }
}

named_enum! {
    /// Which of an action's signals the teacher shows, when there are several (see
    /// [`crate::teacher`]).
    SignalChoice, "signal-choice" {
        /// One of the action's signals, drawn uniformly at each instruction.
        Uniform = "uniform",
        /// A favourite per state, drawn at the session's start and kept.
        Favourite = "favourite",
    }
}

named_enum! {
    /// Which optimal action the teacher teaches (SPEC §2.3, extended by SPEC §9).
    TeacherPolicy, "teacher-policy" {
        /// `π_T*`: the first optimal action in the domain's order (SPEC §2.3).
        Preferred = "preferred",
        /// Any optimal action: one drawn uniformly at each step for its instructions; its
        /// feedback approves every optimal action.
        AnyOptimal = "any-optimal",
    }
}

named_enum! {
    /// A setting that is on or off.
    Switch, "behaviour" {
        Off = "off",
        On = "on",
    }
}

named_enum! {
    /// How the Instruction Model reads the Contingency Model (SPEC §4.2–§4.4, extended by
    /// SPEC §9.2; see [`crate::learner`]).
    Contingency, "contingency" {
        /// SPEC §4.2: the shown signal `i*(s)` alone is interpreted and proposes.
        Counts = "counts",
        /// Every signal seen in the state, weighted by its share of the state's counts.
        Weighted = "weighted",
    }
}

named_enum! {
    /// What the learner sees of the robot's object (SPEC §8, [`crate::domain::robot`]).
    Representation, "representation" {
        /// The object's type: 72 learner states, each object presented twice.
        Small = "small",
        /// Its type, colour and size: 864 learner states, each object presented three times.
        Large = "large",
    }
}

named_enum! {
    /// The learner's architecture (see [`crate::learner`]).
    LearnerKind, "learner" {
        /// TICS (SPEC §4): actor-critic, contingency, interpretation, shaping.
        Tics = "tics",
        /// The study's robot variant (SPEC §8): Q-values with γ = 0, greedy.
        QRobot = "q-robot",
    }
}

named_enum! {
    /// How `q-robot` breaks ties between its greedy actions.
    Ties, "ties" {
        /// Uniformly among them, from the session's main stream (SPEC §4.4's greedy choice).
        Random = "random",
        /// The first in the domain's action order; no draw.
        First = "first",
    }
}

named_enum! {
    /// How feedback changes the actor (SPEC §4.1, extended by SPEC §9; see
    /// [`crate::learner::task_model`]).
    FeedbackUpdate, "feedback-update" {
        /// SPEC §4.1: `p(s_t,a_t) += β·f`.
        Direct = "direct",
        /// COACH: feedback × `∇ log π(a_t)` over the whole row of `s_t`.
        Coach = "coach",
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
}
