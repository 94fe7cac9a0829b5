//! The table of parameters: every setting of an experiment declared once (SPEC §1–§6), and
//! what the rest of the crate derives from it.
//!
//! Each entry of the table below gives a parameter's [`Config`] field, type and default, its
//! `tics run` flag and sweep key (`name`), its SPEC section, its range [`Check`], how it enters
//! a session's random stream ([`Stream`]), which learner components it matters to
//! ([`Relevance`]: a model without them ignores it, SPEC §6), where its dataset column goes
//! ([`Column`]; the column is named as the field), whether the report may take it for an
//! experiment's swept parameter, and — in its doc comment — its help text. From it come:
//!
//! * [`Config`] itself, its `Default` and its serde keys (the fields in kebab-case, which a
//!   test holds equal to the names);
//! * [`PARAMETERS`], one [`Parameter`] per entry in declaration order, which
//!   [`Config::validate`], [`Config::normalized`], [`Config::inert_parameters`] and
//!   [`Config::stream_key`] walk, and which the shell walks for the `tics run` flags, the sweep
//!   keys and their values, the dataset's configuration columns and the report's reading of
//!   them.
//!
//! **Why a macro that writes descriptors.** Only a `macro_rules!` can declare the struct and its
//! default in the same place as everything else about a field; only a table of values can be
//! walked by code that does not know the fields (the shell's flags, keys and columns). So the
//! macro writes both: the struct, and per field a [`Parameter`] whose `get`/`set`/`reset`
//! function pointers convert between the field's own type and a small [`Value`] enum (text,
//! float, count, seed). The shell sees only [`Value`]s and [`ValueKind`]s: a new parameter is one
//! entry here, and a new *type* of parameter one [`Field`] impl. The macro also checks, at
//! compile time, that each entry's [`Check`] fits its type.
//!
//! **Order is meaning.** Declaration order is the struct's, so serde's and every Parquet
//! file's `tics.config`; and the stream key hashes the [`Stream::Value`] parameters in this
//! order, so moving an entry changes every stream key (`src/engine/scenarios.rs` catches it).
//! The dataset groups its configuration columns by [`ValueKind`] (texts, floats, counts, seed), and
//! the report tries the floats before the counts, each in table order.

use std::fmt;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{
    Contingency, ConvergenceRule, Decision, DomainKind, FeedbackUpdate, Interpretation,
    LearnerKind, Model, Protocol, Relevance, Representation, SignalChoice, Switch, TeacherPolicy,
    Ties, DEFAULT_EPISODES, DEFAULT_STABLE_EPISODES,
};
use crate::Error;

parameters! {
    /// The task the learner is taught.
    domain: DomainKind = DomainKind::Sorting => {
        name: "domain", spec: "§2", check: None,
        stream: Domain, matters: Always, column: Config, swept: false,
    },
    /// The domain's file: with domain `maze`, a map file (`#` wall, `.` free, `G` goal)
    /// replacing the shipped map; with domain `task`, the task file (SPEC §10), which
    /// `--task` names (`task` in a sweep file).
    map: Option<PathBuf> = None => {
        name: "map", spec: "§2.2", check: None,
        stream: Domain, matters: Always, column: Config, swept: false,
    },
    /// The learner: its evaluation sources (RL, FB) and its interpretation method, if any (PU,
    /// RU), joined with `+`.
    model: Model = Model {
        rl: false,
        fb: true,
        interpretation: Some(Interpretation::Pu),
    } => {
        name: "model", spec: "§4.5", check: None,
        stream: Value, matters: Always, column: Config, swept: false,
    },
    /// How the Shaping Component picks the policy that acts.
    decision: Decision = Decision::Arbitrate => {
        name: "decision", spec: "§4.4", check: None,
        stream: Value, matters: Arbitration, column: Config, swept: false,
    },
    /// Independent sessions of the configuration.
    sessions: u32 = 1000 => {
        name: "sessions", spec: "§1", check: AtLeastOne,
        stream: No, matters: Always, column: Config, swept: false,
    },
    /// Episodes per session (on robot-sorting, the domain's presentations: 12 or 18).
    episodes: u32 = DEFAULT_EPISODES => {
        name: "episodes", spec: "§1", check: AtLeastOne,
        stream: No, matters: Always, column: Config, swept: true,
    },
    /// Steps after which an episode is cut.
    max_steps: u32 = 1000 => {
        name: "max-steps", spec: "§1", check: AtLeastOne,
        stream: Value, matters: Always, column: Config, swept: true,
    },
    /// `p_i`: probability that a state is in the teacher's instructable subset.
    instruction_rate: f64 = 1.0 => {
        name: "instruction-rate", spec: "§3", check: Probability,
        stream: Value, matters: Interpretation, column: Config, swept: true,
    },
    /// `e_i`: probability that an instruction is perceived as a wrong signal.
    instruction_error: f64 = 0.0 => {
        name: "instruction-error", spec: "§3", check: Probability,
        stream: Value, matters: Interpretation, column: Config, swept: true,
    },
    /// `p_f`: probability that a state-action pair is in the evaluated subset.
    feedback_rate: f64 = 1.0 => {
        name: "feedback-rate", spec: "§3", check: Probability,
        stream: Value, matters: Feedback, column: Config, swept: true,
    },
    /// `e_f`: probability that a given feedback is flipped.
    feedback_error: f64 = 0.0 => {
        name: "feedback-error", spec: "§3", check: Probability,
        stream: Value, matters: Feedback, column: Config, swept: true,
    },
    /// `γ`: the critics' discount factor.
    gamma: f64 = 0.9 => {
        name: "gamma", spec: "§4.1", check: Probability,
        stream: Value, matters: Critic, column: Config, swept: true,
    },
    /// `α`: the critics' step size.
    alpha: f64 = 0.1 => {
        name: "alpha", spec: "§4.1", check: StepSize,
        stream: Value, matters: Critic, column: Config, swept: true,
    },
    /// `β`: the actors' step size.
    beta: f64 = 0.1 => {
        name: "beta", spec: "§4.1", check: StepSize,
        stream: Value, matters: Tics, column: Config, swept: true,
    },
    /// `ε0`, the exploration rate at the session's first step.
    epsilon: f64 = 0.1 => {
        name: "epsilon", spec: "§4.4", check: Probability,
        stream: Value, matters: Tics, column: Config, swept: true,
    },
    /// Subtracted from ε after every step of the session.
    epsilon_decay: f64 = 0.001 => {
        name: "epsilon-decay", spec: "§4", check: NonNegative,
        stream: Value, matters: Tics, column: Config, swept: true,
    },
    /// Length of the run of good episodes that marks convergence (on robot-sorting, 6 by
    /// default).
    stable_episodes: u32 = DEFAULT_STABLE_EPISODES => {
        name: "stable-episodes", spec: "§5", check: AtLeastOne,
        stream: No, matters: Always, column: Measures, swept: true,
    },
    /// `H`, the maze criterion's threshold in steps, replacing the map's largest distance to
    /// the goal; only with a maze domain.
    horizon: Option<u32> = None => {
        name: "horizon", spec: "§5", check: AtLeastOne,
        stream: No, matters: Always, column: Measures, swept: true,
    },
    /// How the convergence episode is read: `window`, the first run of `stable-episodes`
    /// episodes all meeting the criterion, or `trailing-mean`, the first episode where the
    /// mean steps of the last `stable-episodes` episodes is within the criterion's threshold.
    convergence: ConvergenceRule = ConvergenceRule::Window => {
        name: "convergence", spec: "§5", check: None,
        stream: No, matters: Always, column: Measures, swept: true,
    },
    /// Whether sessions count what they did on their way — negative feedback, states
    /// visited, steps in undesired states (`on`), or leave those columns null (`off`, which
    /// spares a count per step); the robot domain always counts them.
    behaviour: Switch = Switch::Off => {
        name: "behaviour", spec: "§5", check: None,
        stream: No, matters: Always, column: Measures, swept: false,
    },
    /// How the teacher decides to instruct: `transparent`, when the Contingency Model shows
    /// no signal or a wrong one for the state (SPEC §3); `opaque`, in every instructable
    /// state, blind to what the model shows; `ask`, only when the learner asks, its decision
    /// confidence being below `ask-below`.
    protocol: Protocol = Protocol::Transparent => {
        name: "protocol", spec: "§3", check: None,
        stream: Variant, matters: Interpretation, column: Config, swept: true,
    },
    /// Under protocol `ask`: the learner asks for an instruction when its decision
    /// confidence `κ` (the acting policy's top-1 minus top-2 probability) is below this; 0
    /// never asks, above 1 asks at every step.
    ask_below: f64 = 0.5 => {
        name: "ask-below", spec: "§4.4", check: NonNegative,
        stream: Variant, matters: Asking, column: Config, swept: true,
    },
    /// `C`, the signals that mean each action: `|I| = C·|A|`.
    signals_per_action: u32 = 1 => {
        name: "signals-per-action", spec: "§3", check: AtLeastOne,
        stream: Variant, matters: Interpretation, column: Config, swept: true,
    },
    /// Which of an action's `C` signals the teacher shows: `uniform`, drawn at each
    /// instruction, or `favourite`, one fixed per state for the session.
    signal_choice: SignalChoice = SignalChoice::Uniform => {
        name: "signal-choice", spec: "§3", check: None,
        stream: Variant, matters: SeveralSignals, column: Config, swept: true,
    },
    /// The teacher's policy: `preferred`, the first optimal action in the domain's order
    /// (SPEC §2.3), or `any-optimal`, an optimal action drawn uniformly at each step for its
    /// instructions, and approval of every optimal action in its feedback.
    teacher_policy: TeacherPolicy = TeacherPolicy::Preferred => {
        name: "teacher-policy", spec: "§2.3", check: None,
        stream: Variant, matters: Teacher, column: Config, swept: true,
    },
    /// How the Instruction Model reads the Contingency Model: `counts`, the shown signal
    /// `i*(s)` alone (SPEC §4.2); `weighted`, every signal seen in the state weighted by its
    /// share of the state's counts, both for interpretation and for the shaping component's
    /// proposal and confidence.
    contingency: Contingency = Contingency::Counts => {
        name: "contingency", spec: "§4.2", check: None,
        stream: Variant, matters: Arbitration, column: Config, swept: true,
    },
    /// How feedback changes the actor: `direct`, `p(s_t,a_t) += β·f` (SPEC §4.1); `coach`,
    /// feedback scaled by `∇ log π` as in COACH, `p(s_t,b) += β·f·(1[b=a_t] − π(s_t,b))` for
    /// every action `b`, mirrored onto the signal's row under PU.
    feedback_update: FeedbackUpdate = FeedbackUpdate::Direct => {
        name: "feedback-update", spec: "§4.1", check: None,
        stream: Variant, matters: TicsFeedback, column: Config, swept: true,
    },
    /// What the learner sees of the robot's object: `small`, its type (72 states, each object
    /// presented twice), or `large`, type, colour and size (864 states, three times each);
    /// only with domain robot-sorting.
    representation: Representation = Representation::Small => {
        name: "representation", spec: "§2", check: None,
        stream: Domain, matters: Robot, column: Config, swept: true,
    },
    /// The learner: `tics` (SPEC §4), or `q-robot`, the study's robot learner (Q-values with
    /// γ = 0 learned from feedback, RU in Q form, shaping, greedy), with models FB and FB+RU.
    learner: LearnerKind = LearnerKind::Tics => {
        name: "learner", spec: "§4", check: None,
        stream: Variant, matters: Always, column: Config, swept: true,
    },
    /// `α_q`: q-robot's step size towards the feedback, for its Task and Instruction Models.
    q_rate: f64 = 0.3 => {
        name: "q-rate", spec: "§4.1", check: StepSize,
        stream: Variant, matters: QRobot, column: Config, swept: true,
    },
    /// `η`: q-robot's step of its Task Model's Q-values towards the Instruction Model's for
    /// the signal shown, before it acts.
    shaping_rate: f64 = 0.3 => {
        name: "shaping-rate", spec: "§4.4", check: StepSize,
        stream: Variant, matters: QShaping, column: Config, swept: true,
    },
    /// How q-robot breaks ties between greedy actions: `random`, uniformly from the session's
    /// stream, or `first`, the first in action order.
    ties: Ties = Ties::Random => {
        name: "ties", spec: "§4.4", check: None,
        stream: Variant, matters: QRobot, column: Config, swept: true,
    },
    /// The seed every session's random stream derives from.
    seed: u64 = 0 => {
        name: "seed", spec: "§6", check: None,
        stream: Value, matters: Always, column: Config, swept: false,
    },
}

/// Writes [`Config`], its `Default` and [`PARAMETERS`] from the table above (see the module
/// docs for why both).
macro_rules! parameters {
    ($(
        $(#[doc = $doc:literal])*
        $field:ident: $ty:ty = $default:expr => {
            name: $name:literal, spec: $spec:literal, check: $check:ident,
            stream: $stream:ident, matters: $relevance:ident, column: $column:ident,
            swept: $swept:literal $(,)?
        }
    ),* $(,)?) => {
        /// Everything that defines one experiment, one field per entry of the table in
        /// [`crate::config::parameters`]. Defaults are SPEC's.
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
        pub struct Config {
            $( $(#[doc = $doc])* pub $field: $ty, )*
        }

        impl Default for Config {
            fn default() -> Self {
                Config { $( $field: $default, )* }
            }
        }

        /// The table, in declaration order.
        pub const PARAMETERS: &[Parameter] = &[$(
            Parameter {
                name: $name,
                field: stringify!($field),
                kind: <$ty as Field>::KIND,
                optional: <$ty as Field>::OPTIONAL,
                doc: &[$($doc),*],
                spec: $spec,
                check: Check::$check,
                stream: Stream::$stream,
                relevance: Relevance::$relevance,
                column: Column::$column,
                swept: $swept,
                get: |config| Field::to_value(&config.$field),
                set: |config, value| {
                    config.$field = <$ty as Field>::from_value($name, value)?;
                    Ok(())
                },
                reset: |config, from| config.$field = Clone::clone(&from.$field),
                choices: <$ty as Field>::choices,
            },
        )*];

        $(
            const _: () = assert!(
                Check::$check.fits(<$ty as Field>::KIND),
                concat!("the check of `", $name, "` does not fit its type"),
            );
        )*
    };
}
use parameters;

/// One parameter of the table: what it is, and how to read and write it in a [`Config`].
pub struct Parameter {
    /// The `tics run` flag without its `--`, and the sweep key: `max-steps`.
    pub name: &'static str,
    /// The [`Config`] field, also the dataset column: `max_steps`.
    pub field: &'static str,
    /// The type of its [`Value`]s.
    pub kind: ValueKind,
    /// Whether a configuration may leave it unset ([`Parameter::get`] gives `None`): `map`.
    pub optional: bool,
    /// The doc comment's lines, the help text.
    doc: &'static [&'static str],
    /// The SPEC section that defines it.
    pub spec: &'static str,
    pub check: Check,
    pub stream: Stream,
    /// What the model needs for the parameter to matter (SPEC §6).
    pub relevance: Relevance,
    pub column: Column,
    /// Whether the report may take it for an experiment's swept parameter.
    pub swept: bool,
    get: fn(&Config) -> Option<Value>,
    set: fn(&mut Config, Value) -> Result<(), Error>,
    reset: fn(&mut Config, &Config),
    choices: fn() -> Vec<&'static str>,
}

impl Parameter {
    /// The value in `config`; `None` when an optional parameter is unset.
    pub fn get(&self, config: &Config) -> Option<Value> {
        (self.get)(config)
    }

    /// Sets the parameter in `config`; refuses a value of another kind, or a text that does not
    /// name one of the type's values (a model, a domain), naming the parameter.
    pub fn set(&self, config: &mut Config, value: Value) -> Result<(), Error> {
        (self.set)(config, value)
    }

    /// Copies the parameter from `from` into `config`.
    pub fn reset(&self, config: &mut Config, from: &Config) {
        (self.reset)(config, from);
    }

    /// The default value; `None` for an optional parameter, unset by default.
    pub fn default_value(&self) -> Option<Value> {
        self.get(&Config::default())
    }

    /// The values a text parameter is limited to (`domain`, `model`, `decision`), in their
    /// canonical spelling; empty when any value of its kind may do.
    pub fn choices(&self) -> Vec<&'static str> {
        (self.choices)()
    }

    /// The help text: the doc comment on one line, with the range when there is one.
    pub fn help(&self) -> String {
        let lines: Vec<&str> = self.doc.iter().map(|line| line.trim()).collect();
        let joined = lines.join(" ");
        let text = joined.strip_suffix('.').unwrap_or(&joined);
        match self.check.range() {
            Some(range) => format!("{text} ({range}; SPEC {})", self.spec),
            None => format!("{text} (SPEC {})", self.spec),
        }
    }

    /// What the parameter takes, for messages: its kind narrowed by its range, "a whole
    /// number from 1 to 4294967295", "a number from 0 to 1".
    pub fn takes(&self) -> String {
        match (self.kind, self.check) {
            (ValueKind::Int, Check::AtLeastOne) => format!("a whole number from 1 to {}", u32::MAX),
            (ValueKind::Float, Check::Probability | Check::StepSize) => {
                "a number from 0 to 1".to_string()
            }
            (ValueKind::Float, Check::NonNegative) => "a number ≥ 0".to_string(),
            (kind, _) => kind.describe().to_string(),
        }
    }

    /// The parameter's value written as text, as a flag's argument: checked for its kind and,
    /// for a text, for naming one of the type's values.
    pub fn parse(&self, text: &str) -> Result<Value, Error> {
        let bad = || Error::param(self.name, format!("`{text}` is not {}", self.takes()));
        let value = match self.kind {
            ValueKind::Text => Value::Text(text.to_string()),
            ValueKind::Float => Value::Float(text.parse().map_err(|_| bad())?),
            ValueKind::Int => Value::Int(text.parse().map_err(|_| bad())?),
            ValueKind::Seed => Value::Seed(text.parse().map_err(|_| bad())?),
        };
        self.set(&mut Config::default(), value.clone())?;
        Ok(value)
    }

    /// A value other than the default that passes the parameter's check (for a map, a path):
    /// what the tests of code that walks the table (here and in the shell) set each parameter to.
    pub fn moved(&self) -> Value {
        match self.default_value() {
            Some(Value::Float(v)) => Value::Float(if v == 0.5 { 0.25 } else { 0.5 }),
            Some(Value::Int(v)) => Value::Int(v + 1),
            Some(Value::Seed(v)) => Value::Seed(v + 1),
            Some(Value::Text(v)) => {
                let other = self.choices().into_iter().find(|&c| c != v);
                Value::Text(
                    other
                        .expect("a text with a default has choices")
                        .to_string(),
                )
            }
            None if self.kind == ValueKind::Int => Value::Int(30),
            None => Value::Text("moved.map".to_string()),
        }
    }
}

/// The parameter whose flag and sweep key is `name`.
pub fn parameter(name: &str) -> Option<&'static Parameter> {
    PARAMETERS.iter().find(|p| p.name == name)
}

/// The type of a parameter's values, which decides its flag's parser, its sweep values and
/// its dataset column's type; in the order the dataset groups its configuration columns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum ValueKind {
    /// A name (`maze`, `FB+PU`, `im-only`) or a path: Utf8.
    Text,
    /// Float64.
    Float,
    /// UInt32.
    Int,
    /// UInt64.
    Seed,
}

impl ValueKind {
    /// What a value of the kind is, for messages: "`x` is not a number from …".
    pub fn describe(self) -> &'static str {
        match self {
            ValueKind::Text => "a text",
            ValueKind::Float => "a number",
            ValueKind::Int => "a whole number from 0 to 4294967295",
            ValueKind::Seed => "a whole number from 0 to 18446744073709551615",
        }
    }
}

/// A parameter's value, as the shell passes it around: one variant per [`ValueKind`].
#[derive(Clone, Debug)]
pub enum Value {
    Text(String),
    Float(f64),
    Int(u32),
    Seed(u64),
}

/// Floats compare by their bits, so that values read back from a file compare as written.
impl PartialEq for Value {
    fn eq(&self, other: &Value) -> bool {
        match (self, other) {
            (Value::Text(a), Value::Text(b)) => a == b,
            (Value::Float(a), Value::Float(b)) => a.to_bits() == b.to_bits(),
            (Value::Int(a), Value::Int(b)) => a == b,
            (Value::Seed(a), Value::Seed(b)) => a == b,
            _ => false,
        }
    }
}

/// As `tics.config` writes it and a flag takes it: `FB+PU`, `0.5`, `1` (Rust's `{}`, the
/// shortest text that reads back to the same float).
impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Text(v) => f.write_str(v),
            Value::Float(v) => write!(f, "{v}"),
            Value::Int(v) => write!(f, "{v}"),
            Value::Seed(v) => write!(f, "{v}"),
        }
    }
}

/// A parameter's range. Out-of-range values are refused even where the model ignores the
/// parameter: a value that cannot be right is a mistake whatever the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Check {
    /// Every value of the type.
    None,
    /// From 0 to 1.
    Probability,
    /// From 0 to 1: above 1 every update overshoots and drives the tables to infinity (SPEC
    /// §4 reads step sizes as fractions of the error).
    StepSize,
    /// A finite number ≥ 0.
    NonNegative,
    /// A count of at least 1.
    AtLeastOne,
}

impl Check {
    /// Whether the check applies to values of `kind` (the table is checked at compile time).
    pub const fn fits(self, kind: ValueKind) -> bool {
        match self {
            Check::None => true,
            Check::Probability | Check::StepSize | Check::NonNegative => {
                matches!(kind, ValueKind::Float)
            }
            Check::AtLeastOne => matches!(kind, ValueKind::Int),
        }
    }

    /// Why `value` is outside the range, for [`Error::Param`]; `None` when it is inside.
    pub fn refuse(self, value: &Value) -> Option<String> {
        match (self, value) {
            (Check::Probability, &Value::Float(v)) if !(0.0..=1.0).contains(&v) => Some(format!(
                "{v} is not a probability; give a value from 0 to 1"
            )),
            (Check::StepSize, &Value::Float(v)) if !(0.0..=1.0).contains(&v) => {
                Some(format!("{v} is not a step size; give a value from 0 to 1"))
            }
            (Check::NonNegative, &Value::Float(v)) if !(v.is_finite() && v >= 0.0) => {
                Some(format!("{v} must be a finite number ≥ 0"))
            }
            (Check::AtLeastOne, Value::Int(0)) => Some("must be at least 1".to_string()),
            _ => None,
        }
    }

    /// The range in words, for the help text.
    pub fn range(self) -> Option<&'static str> {
        match self {
            Check::None => None,
            Check::Probability => Some("a probability, from 0 to 1"),
            Check::StepSize => Some("a step size, from 0 to 1"),
            Check::NonNegative => Some("≥ 0"),
            Check::AtLeastOne => Some("at least 1"),
        }
    }

    /// A value the check refuses, of the kind it fits; `None` for [`Check::None`].
    #[cfg(test)]
    pub(crate) fn outside(self) -> Option<Value> {
        match self {
            Check::None => None,
            Check::Probability | Check::StepSize => Some(Value::Float(1.5)),
            Check::NonNegative => Some(Value::Float(-1.0)),
            Check::AtLeastOne => Some(Value::Int(0)),
        }
    }
}

/// How a parameter enters a session's random stream ([`Config::stream_key`], SPEC §6).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// Not at all: it changes what is measured, not what a session does, so session `k` of a
    /// short run is the start of session `k` of a long one.
    No,
    /// Through the domain's tables ([`crate::domain::Domain::fingerprint`]), hashed first: a
    /// map is its parsed grid, not its path.
    Domain,
    /// By its value, in table order.
    Value,
    /// Like [`Stream::Value`], but only when off its default: a variant added after results
    /// were published (SPEC §9), whose default must leave every earlier stream as it was.
    Variant,
}

/// Where a parameter's column goes in the dataset (`analysis/README.md`, "The dataset").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Column {
    /// Among the configuration columns both datasets start with.
    Config,
    /// Beside the measures it defines, where each dataset places it (`stable_episodes`).
    Measures,
}

/// A type a parameter may have: how its values become [`Value`]s and back.
trait Field: Sized {
    const KIND: ValueKind;
    const OPTIONAL: bool = false;

    fn to_value(&self) -> Option<Value>;

    fn from_value(name: &str, value: Value) -> Result<Self, Error>;

    /// The texts the type is limited to, when it checks them against a fixed list.
    fn choices() -> Vec<&'static str> {
        Vec::new()
    }
}

/// The error for a value of the wrong kind: a shell that converted its input for another
/// parameter.
fn wrong_kind(name: &str, value: &Value, kind: ValueKind) -> Error {
    Error::param(name, format!("`{value}` is not {}", kind.describe()))
}

/// The numeric fields: each is one [`Value`] variant of its own type.
macro_rules! numeric_field {
    ($($ty:ty => $variant:ident),* $(,)?) => {$(
        impl Field for $ty {
            const KIND: ValueKind = ValueKind::$variant;

            fn to_value(&self) -> Option<Value> {
                Some(Value::$variant(*self))
            }

            fn from_value(name: &str, value: Value) -> Result<Self, Error> {
                match value {
                    Value::$variant(v) => Ok(v),
                    other => Err(wrong_kind(name, &other, Self::KIND)),
                }
            }
        }
    )*};
}

numeric_field!(f64 => Float, u32 => Int, u64 => Seed);

/// The text of a text value, or the error for another kind.
fn text(name: &str, value: Value) -> Result<String, Error> {
    match value {
        Value::Text(text) => Ok(text),
        other => Err(wrong_kind(name, &other, ValueKind::Text)),
    }
}

impl Field for Model {
    const KIND: ValueKind = ValueKind::Text;

    fn to_value(&self) -> Option<Value> {
        Some(Value::Text(self.to_string()))
    }

    fn from_value(name: &str, value: Value) -> Result<Self, Error> {
        text(name, value)?.parse()
    }

    fn choices() -> Vec<&'static str> {
        Model::ALL.to_vec()
    }
}

/// The named enums: each is a text from its fixed list of names, `ALL` unless another list
/// is given (`DomainKind`'s `CHOICES`: the built-in domains and `task`).
macro_rules! named_field {
    (@list $ty:ty, $list:ident) => {
        impl Field for $ty {
            const KIND: ValueKind = ValueKind::Text;

            fn to_value(&self) -> Option<Value> {
                Some(Value::Text(self.name().to_string()))
            }

            fn from_value(name: &str, value: Value) -> Result<Self, Error> {
                text(name, value)?.parse()
            }

            fn choices() -> Vec<&'static str> {
                <$ty>::$list.iter().map(|d| d.name()).collect()
            }
        }
    };
    ($($ty:ty),* $(,)?) => {$(
        named_field!(@list $ty, ALL);
    )*};
}

named_field!(@list DomainKind, CHOICES);
named_field!(
    Decision,
    ConvergenceRule,
    Switch,
    Protocol,
    SignalChoice,
    TeacherPolicy,
    Representation,
    LearnerKind,
    Ties,
    Contingency,
    FeedbackUpdate
);

impl Field for Option<u32> {
    const KIND: ValueKind = ValueKind::Int;
    const OPTIONAL: bool = true;

    fn to_value(&self) -> Option<Value> {
        self.map(Value::Int)
    }

    fn from_value(name: &str, value: Value) -> Result<Self, Error> {
        u32::from_value(name, value).map(Some)
    }
}

impl Field for Option<PathBuf> {
    const KIND: ValueKind = ValueKind::Text;
    const OPTIONAL: bool = true;

    fn to_value(&self) -> Option<Value> {
        self.as_ref()
            .map(|path| Value::Text(path.display().to_string()))
    }

    fn from_value(name: &str, value: Value) -> Result<Self, Error> {
        Ok(Some(PathBuf::from(text(name, value)?)))
    }
}
