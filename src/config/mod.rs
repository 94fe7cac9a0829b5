//! One experiment's configuration: the domain, the model, the teacher's rates and the
//! learner's hyper-parameters (SPEC §3, §4 and §5), all plain data.
//!
//! A [`Config`] is what `tics run` takes on its command line and what a sweep file's
//! experiment expands to. Its fields are declared once, in the table of [`parameters`], with
//! everything else about each of them, and the named values they take (domain, model,
//! decision rule, …) in [`values`]; the methods here walk that table.
//! [`Config::validate`] refuses bad values before any work starts, [`Config::normalized`]
//! puts back the parameters a model ignores, and [`Config::stream_key`] is the
//! "configuration" part of a session's random stream (SPEC §6).
//!
//! The core reads no files: [`Config::build_domain`] takes a map file's or a task file's text,
//! which the shell reads (`tics::shell::maps::load_domain`).
//!
//! **A task file rides on `map`.** [`Config::map`] is the domain's file: a map with domain
//! `maze`, a task file (SPEC §10) with domain `task`, where `tics run` and sweep files name it
//! `task` ([`TASK`]). One field keeps every configuration written before task files existed
//! the same configuration, with the same `tics.config` and dataset columns; a task's
//! configuration records the task's identity there ([`crate::domain::Domain::identity`]),
//! not its path.

pub mod parameters;
pub mod values;

use crate::domain::{maze, robot, sorting, task, Domain};
use crate::Error;

pub use parameters::{
    parameter, Check, Column, Config, Parameter, Stream, Value, ValueKind, PARAMETERS,
};
pub use values::{
    Contingency, ConvergenceRule, Decision, DomainKind, FeedbackUpdate, Interpretation,
    LearnerKind, Model, Protocol, Representation, SignalChoice, Switch, TeacherPolicy, Ties,
};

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
    /// Models with PU or RU under protocol `ask` (see [`Config::uses`]).
    Asking,
    /// Models with PU or RU taught with several signals per action (see [`Config::uses`]).
    SeveralSignals,
    /// Models the teacher teaches: with FB or with PU or RU.
    Teacher,
    /// The TICS learner's own (`β`, `ε`): not `q-robot`'s.
    Tics,
    /// TICS learners with PU or RU: the shaping component's decision rule, and how the
    /// Instruction Model reads the Contingency Model.
    Arbitration,
    /// TICS learners with FB: how feedback changes the actor.
    TicsFeedback,
    /// Only with domain `robot-sorting`.
    Robot,
    /// Only with learner `q-robot`.
    QRobot,
    /// `q-robot` with RU, whose Instruction Model shapes its Task Model.
    QShaping,
}

/// The most signals a session may have, `|I| = C·|A|`: a signal's id is a byte, and the
/// byte's largest value means "no signal" ([`crate::learner::contingency::NO_SIGNAL`]).
pub const MAX_SIGNALS: u32 = 254;

/// [`Config::domain_key`]: the domain, its map file, and the representation that matters.
pub type DomainKey = (DomainKind, Option<std::path::PathBuf>, Representation);

/// `episodes`' default, which on `robot-sorting` stands for the domain's own count.
pub(crate) const DEFAULT_EPISODES: u32 = 1000;

/// The flag and sweep key that name a task file: [`Config::map`] under the name it has with
/// domain `task`.
pub const TASK: &str = "task";

/// `stable-episodes`' default.
pub(crate) const DEFAULT_STABLE_EPISODES: u32 = 100;

/// The largest number of steps one session may take: the contingency counts and the
/// session's step counter are exact up to here.
pub const MAX_SESSION_STEPS: u64 = 1 << 31;

impl Config {
    /// Refuses values the simulator cannot honour, naming the parameter and its range: each
    /// parameter's [`Check`] in table order, then the combinations.
    pub fn validate(&self) -> Result<(), Error> {
        for p in PARAMETERS {
            if let Some(message) = p.get(self).and_then(|value| p.check.refuse(&value)) {
                return Err(Error::param(p.name, message));
            }
        }
        if let Some(fixed) = self.presented_episodes() {
            if self.episodes != fixed && self.episodes != DEFAULT_EPISODES {
                return Err(Error::param(
                    "episodes",
                    format!(
                        "domain `robot-sorting` presents each of its six objects {} times \
                         under representation {}, so a session has {fixed} episodes, not {}; \
                         remove --episodes (`episodes` in a sweep file) or give {fixed}",
                        fixed / 6,
                        self.representation,
                        self.episodes
                    ),
                ));
            }
        }
        if self.learner == LearnerKind::QRobot {
            let allowed = ["FB", "FB+RU"];
            if !allowed.contains(&self.model.to_string().as_str()) {
                return Err(Error::param(
                    "model",
                    format!(
                        "learner q-robot has models FB and FB+RU only, not {}; give one of \
                         them or choose learner tics",
                        self.model
                    ),
                ));
            }
            if self.protocol == Protocol::Ask {
                return Err(Error::param(
                    "protocol",
                    "learner q-robot does not ask for instructions (it has no decision \
                     confidence); choose protocol transparent or opaque, or learner tics",
                ));
            }
        }
        let settled = self.with_domain_defaults();
        if settled.stable_episodes > settled.episodes {
            return Err(Error::param(
                "stable-episodes",
                format!(
                    "{} is longer than the session ({} episodes), so no session could converge; lower it or raise --episodes",
                    settled.stable_episodes, settled.episodes
                ),
            ));
        }
        if u64::from(self.episodes) * u64::from(self.max_steps) > MAX_SESSION_STEPS {
            return Err(Error::param(
                "episodes",
                format!("episodes × max-steps must not exceed {MAX_SESSION_STEPS}"),
            ));
        }
        match (self.domain, &self.map) {
            (DomainKind::Maze, _) | (DomainKind::Task, Some(_)) => {}
            (DomainKind::Task, None) => {
                return Err(Error::param(
                    TASK,
                    "domain `task` needs its task file: give --task FILE (`task = \"FILE\"` in a sweep file)",
                ))
            }
            (kind, Some(_)) => return Err(map_without_maze(kind)),
            (_, None) => {}
        }
        let actions = match self.domain {
            DomainKind::Sorting => sorting::ACTIONS.len(),
            DomainKind::Maze | DomainKind::MazeSimplified => maze::ACTIONS.len(),
            DomainKind::RobotSorting => robot::ACTIONS.len(),
            // Known once the file is read: `Config::check_task`.
            DomainKind::Task => 0,
        };
        self.check_signals(actions, self.domain.name())?;
        if self.horizon.is_some() && self.domain == DomainKind::Task {
            return Err(Error::param(
                "horizon",
                "sets the maze criterion's threshold H, and a task file sets its own criteria \
                 (`criteria`, SPEC §10); remove it, or change the file",
            ));
        }
        if self.horizon.is_some()
            && matches!(self.domain, DomainKind::Sorting | DomainKind::RobotSorting)
        {
            return Err(Error::param(
                "horizon",
                format!(
                    "sets the maze criterion's threshold H, and {} has none; remove it or choose a maze domain",
                    self.domain
                ),
            ));
        }
        Ok(())
    }

    /// Refuses more signals than a session tells apart for a domain of `actions` actions.
    fn check_signals(&self, actions: usize, domain: &str) -> Result<(), Error> {
        let actions = actions as u64;
        if u64::from(self.signals_per_action) * actions > u64::from(MAX_SIGNALS) {
            return Err(Error::param(
                "signals-per-action",
                format!(
                    "{} signals for each of the {actions} actions of `{domain}` make more than \
                     {MAX_SIGNALS} signals, the most a session can tell apart; give at most {}",
                    self.signals_per_action,
                    u64::from(MAX_SIGNALS) / actions
                ),
            ));
        }
        Ok(())
    }

    /// The checks [`Config::validate`] cannot make before a task file is read: its actions
    /// against `signals-per-action`, its presentations against `episodes`, its per-start
    /// criteria against `convergence`. [`Config::build_domain`] makes them; a sweep, which
    /// builds each task once, makes them for every configuration on it.
    pub fn check_task(&self, task: &Domain) -> Result<(), Error> {
        if self.domain != DomainKind::Task {
            return Ok(());
        }
        self.check_signals(task.n_actions, &task.name)?;
        let presented = task.presentations as u64 * task.starts.len() as u64;
        if presented > 0 && u64::from(self.episodes) != presented {
            return Err(Error::param(
                "episodes",
                format!(
                    "task `{}` presents each of its {} starts {} times, so a session has \
                     {presented} episodes, not {}; give --episodes {presented} (`episodes` in \
                     a sweep file)",
                    task.name,
                    task.starts.len(),
                    task.presentations,
                    self.episodes
                ),
            ));
        }
        if self.convergence == ConvergenceRule::TrailingMean
            && task.criteria.iter().any(|c| c.per_start)
        {
            return Err(Error::param(
                "convergence",
                format!(
                    "trailing-mean compares a mean of steps with one threshold, and task `{}` \
                     has criteria with a threshold per start (`slack`); use the window rule, or \
                     give the criteria a `horizon`",
                    task.name
                ),
            ));
        }
        Ok(())
    }

    /// Whether a parameter of `relevance` can influence this configuration (SPEC §6): its
    /// model uses it, and — for the variants' own parameters — the variant is chosen
    /// (`ask-below` under protocol `ask`, `signal-choice` with several signals per action).
    pub fn uses(&self, relevance: Relevance) -> bool {
        self.model.uses(relevance)
            && match relevance {
                Relevance::Asking => self.protocol == Protocol::Ask,
                Relevance::SeveralSignals => self.signals_per_action > 1,
                Relevance::Critic
                | Relevance::Tics
                | Relevance::Arbitration
                | Relevance::TicsFeedback => self.learner == LearnerKind::Tics,
                Relevance::Robot => self.domain == DomainKind::RobotSorting,
                Relevance::QRobot | Relevance::QShaping => self.learner == LearnerKind::QRobot,
                _ => true,
            }
    }

    /// What identifies the tables [`Config::build_domain`] builds: the domain, its map and,
    /// on `robot-sorting`, the representation; configurations with equal keys share a
    /// domain.
    pub fn domain_key(&self) -> DomainKey {
        let representation = if self.domain == DomainKind::RobotSorting {
            self.representation
        } else {
            Representation::Small
        };
        (self.domain, self.map.clone(), representation)
    }

    /// The episodes a session of this configuration's domain has when the domain fixes them
    /// (`robot-sorting`'s presentations); `None` for the other domains.
    pub fn presented_episodes(&self) -> Option<u32> {
        (self.domain == DomainKind::RobotSorting).then(|| robot::episodes(self.representation))
    }

    /// The configuration with the defaults its domain sets: on `robot-sorting`, `episodes`
    /// at its default is the domain's (12 or 18 presentations, an explicit value must agree,
    /// [`Config::validate`]) and `stable-episodes` at its default is six, one presentation
    /// of each object on average, since the default 100 is longer than any such session;
    /// `behaviour` is on, the study's table being what the sessions did.
    fn with_domain_defaults(&self) -> Config {
        let mut config = self.clone();
        if let Some(fixed) = self.presented_episodes() {
            config.episodes = fixed;
            if config.stable_episodes == DEFAULT_STABLE_EPISODES {
                config.stable_episodes = robot::OBJECTS.len() as u32;
            }
            // The robot study's table is what the sessions did: always counted there.
            config.behaviour = Switch::On;
        }
        config
    }

    /// Why the parameter `name` has no effect on this configuration, completing "`name`
    /// has no effect …"; `None` when it has one (or there is no such parameter).
    pub fn ignored_because(&self, name: &str) -> Option<String> {
        let p = PARAMETERS.iter().find(|p| p.name == name)?;
        if self.uses(p.relevance) {
            return None;
        }
        Some(match p.relevance {
            r if !self.model.uses(r) => format!("on model {} (SPEC §6)", self.model),
            Relevance::Asking => format!("unless protocol = ask (it is {})", self.protocol),
            Relevance::SeveralSignals => "unless signals-per-action > 1".to_string(),
            Relevance::Critic
            | Relevance::Tics
            | Relevance::Arbitration
            | Relevance::TicsFeedback => format!("on learner {}", self.learner),
            Relevance::Robot => format!("unless domain = robot-sorting (it is {})", self.domain),
            Relevance::QRobot | Relevance::QShaping => {
                format!("unless learner = q-robot (it is {})", self.learner)
            }
            _ => format!("on model {} (SPEC §6)", self.model),
        })
    }

    /// The parameters this configuration's model ignores (SPEC §6), by their `tics run`
    /// names, in table order.
    pub fn inert_parameters(&self) -> Vec<&'static str> {
        PARAMETERS
            .iter()
            .filter(|p| !self.uses(p.relevance))
            .map(|p| p.name)
            .collect()
    }

    /// The configuration as its model sees it (SPEC §6): every parameter the model ignores
    /// is set to its default, so that two configurations that differ only in such
    /// parameters are equal, and run the same sessions; and the defaults its domain sets are
    /// in place (`robot-sorting`'s episodes).
    pub fn normalized(&self) -> Config {
        let default = Config::default();
        let mut config = self.with_domain_defaults();
        for p in PARAMETERS.iter().filter(|p| !self.uses(p.relevance)) {
            p.reset(&mut config, &default);
        }
        config
    }

    /// Builds the domain's tables; `map_text` is the text of the file [`Config::map`] names,
    /// which the shell reads (`tics::shell::maps::load_domain`), and `None` for the shipped
    /// domains.
    pub fn build_domain(&self, map_text: Option<&str>) -> Result<Domain, Error> {
        match (self.domain, &self.map, map_text) {
            (DomainKind::Sorting, None, None) => Ok(sorting::build()),
            (DomainKind::Maze, None, None) => maze::standard(),
            (DomainKind::MazeSimplified, None, None) => maze::simplified(),
            (DomainKind::RobotSorting, None, None) => Ok(robot::build(self.representation)),
            (DomainKind::Maze, Some(path), Some(text)) => {
                maze::parse(&path.display().to_string(), text)
            }
            (DomainKind::Task, Some(path), Some(text)) => {
                let task = task::parse(&path.display().to_string(), text)?;
                self.check_task(&task)?;
                Ok(task)
            }
            (DomainKind::Task, None, _) => Err(Error::param(
                TASK,
                "domain `task` needs its task file: give --task FILE",
            )),
            (DomainKind::Maze | DomainKind::Task, Some(path), None) => Err(Error::param(
                "map",
                format!(
                    "the map file {} was not read; read it with `shell::maps::load_domain`",
                    path.display()
                ),
            )),
            (_, None, Some(_)) => Err(Error::param(
                "map",
                "a map's text was given without a map file; set `map` too",
            )),
            (kind, Some(_), _) => Err(map_without_maze(kind)),
        }
    }

    /// The configuration's share of every session's random stream (SPEC §6).
    ///
    /// It covers everything that changes what a session does — the domain's tables, then every
    /// [`Stream::Value`] parameter in table order (the model, the teacher's rates, the
    /// hyper-parameters and the seed), with the [`Stream::Variant`] ones among them where they
    /// are off their defaults — and leaves out the [`Stream::No`] ones, `sessions`,
    /// `episodes` and `stable_episodes`. So session `k` of a 100-session run is session `k`
    /// of a 1000-session run, and a 300-episode session is the start of the 1000-episode one;
    /// only the measures differ. Parameters the model ignores are normalised away first
    /// ([`Config::normalized`]), so they never change a session.
    pub fn stream_key(&self, domain: &Domain) -> u64 {
        let this = self.normalized();
        let mut hash = Fnv::new();
        hash.write(domain.fingerprint().as_bytes());
        let default = Config::default();
        for p in PARAMETERS.iter().filter(|p| match p.stream {
            Stream::Value => true,
            Stream::Variant => p.get(&this) != p.get(&default),
            Stream::No | Stream::Domain => false,
        }) {
            match p.get(&this) {
                Some(Value::Text(text)) => hash.write(text.as_bytes()),
                Some(Value::Float(v)) => hash.write(&v.to_bits().to_le_bytes()),
                Some(Value::Int(v)) => hash.write(&v.to_le_bytes()),
                Some(Value::Seed(v)) => hash.write(&v.to_le_bytes()),
                None => {}
            }
        }
        hash.finish()
    }
}

fn map_without_maze(kind: DomainKind) -> Error {
    Error::param(
        "map",
        format!(
            "a map file only goes with domain `maze` (and a task file with domain `task`), not `{kind}`"
        ),
    )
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

    /// The tiny map a moved `map` names: any valid grid other than the shipped ones.
    const MAP: &str = "####\n#.G#\n####\n";

    /// The domain of `config`, with [`MAP`] as the text of its map file if it has one.
    fn domain_of(config: &Config) -> Domain {
        config
            .build_domain(config.map.as_ref().map(|_| MAP))
            .unwrap()
    }

    /// `base` with `p` moved off its default; a map goes with the maze.
    fn with_moved(base: &Config, p: &Parameter) -> Config {
        let mut config = base.clone();
        if p.optional {
            config.domain = DomainKind::Maze;
        }
        p.set(&mut config, p.moved()).unwrap();
        if config.learner == LearnerKind::QRobot && !config.model.fb {
            // q-robot learns from feedback (FB, FB+RU).
            config.model = "FB".parse().unwrap();
        } else if config.learner == LearnerKind::QRobot {
            config.model.interpretation = config.model.interpretation.map(|_| Interpretation::Ru);
            config.model.rl = false;
        }
        config
    }

    #[test]
    fn the_table_is_the_config() {
        let default = Config::default();
        let json = serde_json::to_value(&default).unwrap();
        let keys: Vec<&String> = json.as_object().unwrap().keys().collect();
        assert_eq!(keys.len(), PARAMETERS.len());
        for p in PARAMETERS {
            assert_eq!(parameter(p.name).map(|q| q.field), Some(p.field));
            assert!(
                !p.help().is_empty() && p.spec.starts_with('§'),
                "{}",
                p.name
            );
            // Moving the parameter moves the config, and nothing else in it.
            let moved = with_moved(&default, p);
            assert_ne!(moved, default, "{} has no effect on the config", p.name);
            assert_eq!(p.get(&moved), Some(p.moved()), "{}", p.name);
            let mut back = moved.clone();
            p.reset(&mut back, &default);
            assert_eq!(p.get(&back), p.default_value(), "{}", p.name);
            assert!(
                moved.validate().is_ok(),
                "{}: {:?}",
                p.name,
                moved.validate()
            );
            // Its serde key is its name.
            let value = match p.moved() {
                Value::Text(v) => serde_json::json!(v),
                Value::Float(v) => serde_json::json!(v),
                Value::Int(v) => serde_json::json!(v),
                Value::Seed(v) => serde_json::json!(v),
            };
            let read: Config =
                serde_json::from_value(serde_json::json!({ (p.name): value })).unwrap();
            assert_eq!(p.get(&read), Some(p.moved()), "{}", p.name);
            // Its text reads back as its value.
            assert_eq!(p.parse(&p.moved().to_string()).unwrap(), p.moved());
            if let Some(default) = p.default_value() {
                assert_eq!(p.parse(&default.to_string()).unwrap(), default);
            }
        }
    }

    #[test]
    fn every_range_check_refuses_naming_the_parameter() {
        for p in PARAMETERS {
            let Some(outside) = p.check.outside() else {
                continue;
            };
            let mut config = Config::default();
            // `set` refuses a value of another kind than the parameter's.
            p.set(&mut config, outside.clone()).unwrap();
            let wanted = p.check.refuse(&outside).unwrap();
            match config.validate() {
                Err(Error::Param { name, message }) => {
                    assert_eq!((name.as_str(), message), (p.name, wanted));
                }
                other => panic!("{}: {other:?}", p.name),
            }
            assert!(p.parse("x").unwrap_err().to_string().contains(p.name));
        }
    }

    #[test]
    fn a_parameter_enters_the_stream_exactly_when_the_table_and_the_model_say_so() {
        for name in Model::ALL {
            let model: Model = name.parse().unwrap();
            // The variants' own parameters matter only once their variant is chosen.
            let plain = Config {
                model,
                ..Config::default()
            };
            let asking = Config {
                protocol: Protocol::Ask,
                signals_per_action: 2,
                ..plain.clone()
            };
            for (base, p) in [plain, asking]
                .into_iter()
                .flat_map(|base| PARAMETERS.iter().map(move |p| (base.clone(), p)))
            {
                let inert = base.inert_parameters();
                let mut from = base.clone();
                if p.optional {
                    from.domain = DomainKind::Maze;
                }
                let moved = with_moved(&from, p);
                if moved == from {
                    // The base already holds the moved value: its model is the one moved to.
                    continue;
                }
                let enters =
                    moved.stream_key(&domain_of(&moved)) != from.stream_key(&domain_of(&from));
                let used = moved.uses(p.relevance) && from.uses(p.relevance);
                assert_eq!(enters, p.stream != Stream::No && used, "{name}: {}", p.name);
                assert_eq!(inert.contains(&p.name), !base.uses(p.relevance));
                assert_eq!(moved.normalized().normalized(), moved.normalized());
                assert_eq!(
                    moved.normalized().stream_key(&domain_of(&moved)),
                    moved.stream_key(&domain_of(&moved))
                );
            }
        }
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
        assert_eq!(
            moved(fb_pu).inert_parameters(),
            [
                "gamma",
                "alpha",
                "ask-below",
                "signal-choice",
                "representation",
                "q-rate",
                "shaping-rate",
                "ties"
            ]
        );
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
        let domain = base.build_domain(None).unwrap();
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
