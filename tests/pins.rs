//! Golden pins of the numbers: a digest of the results of one small configuration per model ×
//! domain × variant, recorded with the `RESULTS_VERSION` it belongs to.
//!
//! `tests/engines.rs` holds the batch engine to the reference engine, but both step sessions
//! through the same shared code (`src/engine/session.rs`, the learners, the teacher, the
//! measures): a change there moves both engines alike and passes that test. These pins catch
//! it. A pin belongs to a results version: a digest that changes while `RESULTS_VERSION`
//! (`src/shell/store.rs`) stays is a change of results nobody declared, and fails. When a
//! change of results is meant, bump `RESULTS_VERSION` (its doc says what changed) and refresh
//! the pins: every pin of an older version fails until it is, and the failure prints the
//! fresh table to paste over [`PINS`]. `TICS_PINS_PRINT=1 cargo test --profile ci --test pins
//! -- --nocapture` prints it whatever the outcome.
//!
//! The digest ([`digest`]) is FNV-1a over the little-endian bytes of every session's result,
//! in session order — the fields the sessions dataset holds — then the learning curve's
//! points, so it covers what a results file records, not how it is encoded.

use tics::config::{
    Config, Contingency, ConvergenceRule, Decision, DomainKind, FeedbackUpdate, LearnerKind,
    Protocol, Representation, SignalChoice, Switch, TeacherPolicy, Ties, PARAMETERS,
};
use tics::domain::Domain;
use tics::engine::{self, EngineKind, Experiment, RunOptions};
use tics::measure::SessionResult;
use tics::shell::store::RESULTS_VERSION;

// ---------------------------------------------------------------------------------------
// The pins: (configuration name, RESULTS_VERSION it was taken at, digest). Refresh them only
// together with a bump of RESULTS_VERSION; the test prints the table to paste.
// ---------------------------------------------------------------------------------------

#[rustfmt::skip]
const PINS: &[(&str, u32, u64)] = &[
    ("sorting RL", 5, 0xe9ac48cfd7930fbf),
    ("sorting FB", 5, 0x24cdad3e071ad3ad),
    ("sorting RL+FB", 5, 0x1a41e45fc5f33df7),
    ("sorting RL+PU", 5, 0xfd05ec9f8928ed85),
    ("sorting FB+PU", 5, 0xafcd8254b05399ca),
    ("sorting RL+FB+PU", 5, 0x00e17249726ffd1c),
    ("sorting RL+RU", 5, 0xb8e8e3c91836a756),
    ("sorting FB+RU", 5, 0x30437ae9f91319ad),
    ("sorting RL+FB+RU", 5, 0xc49c727577be66d8),
    ("maze RL", 5, 0xffc46f60fbdefe8d),
    ("maze FB", 5, 0x71457a286dee6e60),
    ("maze RL+FB", 5, 0x323ab1b4f9b21df6),
    ("maze RL+PU", 5, 0xb9aacd86ab4e262a),
    ("maze FB+PU", 5, 0x464ef40b6512b3b4),
    ("maze RL+FB+PU", 5, 0x5e0af65f2ff6775d),
    ("maze RL+RU", 5, 0x4ef0549ca5b502e3),
    ("maze FB+RU", 5, 0x6b2a8038759d5d88),
    ("maze RL+FB+RU", 5, 0x7808849bc5b536af),
    ("maze-simplified RL", 5, 0x56e4756828566d44),
    ("maze-simplified FB", 5, 0xc47898dca1836387),
    ("maze-simplified RL+FB", 5, 0x4071d4dcd3288d53),
    ("maze-simplified RL+PU", 5, 0x7f19fce0804bdd6f),
    ("maze-simplified FB+PU", 5, 0x7df79c36c12d29a7),
    ("maze-simplified RL+FB+PU", 5, 0x1ed632a799fd8a0f),
    ("maze-simplified RL+RU", 5, 0xc7c0266d61036fbb),
    ("maze-simplified FB+RU", 5, 0xc27ce79cdec83e10),
    ("maze-simplified RL+FB+RU", 5, 0xbaf6a369b29263ac),
    ("robot-sorting RL", 5, 0x092e3b883b93ca60),
    ("robot-sorting FB", 5, 0x1722dd8acebbe71b),
    ("robot-sorting RL+FB", 5, 0xe056340df2df0833),
    ("robot-sorting RL+PU", 5, 0x230902a6e420f8c5),
    ("robot-sorting FB+PU", 5, 0x5dff06cfeb3f8794),
    ("robot-sorting RL+FB+PU", 5, 0x5e35a75f5a2ab03a),
    ("robot-sorting RL+RU", 5, 0x82d735d0a57afd41),
    ("robot-sorting FB+RU", 5, 0x7965ae9dedb10341),
    ("robot-sorting RL+FB+RU", 5, 0xf352bdd3d20d7eca),
    ("robot-sorting small q-robot FB", 5, 0x872ac8042fb43f7b),
    ("robot-sorting small q-robot FB+RU", 5, 0x0e871f6615a2dd50),
    ("robot-sorting large q-robot FB", 5, 0xc27e6ea20d13d999),
    ("robot-sorting large q-robot FB+RU", 5, 0x1f57dd5222240099),
    ("im-only FB+PU", 5, 0x4939689a774ae7c5),
    ("im-only maze RL+RU", 5, 0x6cfaab405731637f),
    ("noisy teacher RL+FB+PU", 5, 0xd2cd79ee0a50e531),
    ("noisy teacher maze RL+FB+RU", 5, 0x9776c5290241f1b5),
    ("learning rates maze RL+FB+RU", 5, 0xf5bf0fc1b369a77f),
    ("max-steps maze RL", 5, 0x4f6d18be030e6d68),
    ("map FB+PU", 5, 0x7101acc3d15274db),
    ("readings maze-simplified RL+FB", 5, 0x55bb16c06e5bdfe8),
    ("behaviour FB+PU", 5, 0x1b645d6b9eff0d80),
    ("opaque RL+FB+RU", 5, 0x5185bf908a48adef),
    ("ask FB+PU", 5, 0xb18d85d1d9cd2670),
    ("3 uniform signals RL+FB+RU", 5, 0x50539a88936e3acf),
    ("2 favourite signals FB+PU", 5, 0x53fbf8486f9a7755),
    ("any-optimal maze FB+PU", 5, 0xf5d9dddf3c9bb661),
    ("weighted RL+FB+RU", 5, 0x85c30e6ab5862210),
    ("coach FB+PU", 5, 0xac586d375352590e),
    ("q-robot rates and first ties", 5, 0x684dd7eff7ff2836),
];

/// A maze map other than the shipped ones, for `map`: a map is its parsed grid (SPEC §6).
const MAP: &str = "\
#######
#.....#
#.###.#
#...#G#
#######
";

/// Small enough that the whole file runs in seconds, long enough that sessions converge
/// under some criteria and not others, and that some episodes are cut.
fn base() -> Config {
    Config {
        sessions: 16,
        episodes: 60,
        max_steps: 50,
        stable_episodes: 5,
        seed: 7,
        ..Config::default()
    }
}

/// One configuration per model × domain (SPEC §4.5, §2; q-robot's two models on the robot),
/// then each teacher and learner variant off its default, on a model it matters to.
fn configurations() -> Vec<(String, Config)> {
    let mut out = Vec::new();
    for domain in DomainKind::ALL {
        for model in tics::config::Model::ALL {
            out.push((
                format!("{domain} {model}"),
                Config {
                    domain,
                    model: model.parse().unwrap(),
                    ..base()
                },
            ));
        }
    }
    for representation in Representation::ALL.iter().copied() {
        for model in ["FB", "FB+RU"] {
            out.push((
                format!("robot-sorting {representation} q-robot {model}"),
                Config {
                    domain: DomainKind::RobotSorting,
                    representation,
                    learner: LearnerKind::QRobot,
                    model: model.parse().unwrap(),
                    ..base()
                },
            ));
        }
    }
    let fb_pu = || Config {
        model: "FB+PU".parse().unwrap(),
        ..base()
    };
    let rl_fb_ru = || Config {
        model: "RL+FB+RU".parse().unwrap(),
        ..base()
    };
    let maze = |model: &str| Config {
        domain: DomainKind::Maze,
        model: model.parse().unwrap(),
        ..base()
    };
    let q_robot = || Config {
        domain: DomainKind::RobotSorting,
        learner: LearnerKind::QRobot,
        model: "FB+RU".parse().unwrap(),
        ..base()
    };
    let variants: Vec<(&str, Config)> = vec![
        (
            "im-only FB+PU",
            Config {
                decision: Decision::ImOnly,
                ..fb_pu()
            },
        ),
        (
            "im-only maze RL+RU",
            Config {
                decision: Decision::ImOnly,
                ..maze("RL+RU")
            },
        ),
        (
            "noisy teacher RL+FB+PU",
            Config {
                model: "RL+FB+PU".parse().unwrap(),
                instruction_rate: 0.6,
                instruction_error: 0.2,
                feedback_rate: 0.7,
                feedback_error: 0.1,
                ..base()
            },
        ),
        (
            "noisy teacher maze RL+FB+RU",
            Config {
                instruction_rate: 0.5,
                instruction_error: 0.1,
                feedback_rate: 0.8,
                feedback_error: 0.2,
                ..maze("RL+FB+RU")
            },
        ),
        (
            "learning rates maze RL+FB+RU",
            Config {
                gamma: 0.5,
                alpha: 0.3,
                beta: 0.2,
                epsilon: 0.3,
                epsilon_decay: 0.01,
                ..maze("RL+FB+RU")
            },
        ),
        (
            "max-steps maze RL",
            Config {
                max_steps: 30,
                ..maze("RL")
            },
        ),
        (
            "map FB+PU",
            Config {
                map: Some("pinned.map".into()),
                ..maze("FB+PU")
            },
        ),
        (
            "readings maze-simplified RL+FB",
            Config {
                domain: DomainKind::MazeSimplified,
                model: "RL+FB".parse().unwrap(),
                stable_episodes: 2,
                horizon: Some(30),
                convergence: ConvergenceRule::TrailingMean,
                ..base()
            },
        ),
        (
            "behaviour FB+PU",
            Config {
                behaviour: Switch::On,
                ..fb_pu()
            },
        ),
        (
            "opaque RL+FB+RU",
            Config {
                protocol: Protocol::Opaque,
                ..rl_fb_ru()
            },
        ),
        (
            "ask FB+PU",
            Config {
                protocol: Protocol::Ask,
                ask_below: 0.2,
                ..fb_pu()
            },
        ),
        (
            "3 uniform signals RL+FB+RU",
            Config {
                signals_per_action: 3,
                ..rl_fb_ru()
            },
        ),
        (
            "2 favourite signals FB+PU",
            Config {
                signals_per_action: 2,
                signal_choice: SignalChoice::Favourite,
                ..fb_pu()
            },
        ),
        (
            "any-optimal maze FB+PU",
            Config {
                teacher_policy: TeacherPolicy::AnyOptimal,
                ..maze("FB+PU")
            },
        ),
        (
            "weighted RL+FB+RU",
            Config {
                contingency: Contingency::Weighted,
                ..rl_fb_ru()
            },
        ),
        (
            "coach FB+PU",
            Config {
                feedback_update: FeedbackUpdate::Coach,
                ..fb_pu()
            },
        ),
        (
            "q-robot rates and first ties",
            Config {
                q_rate: 0.5,
                shaping_rate: 0.1,
                ties: Ties::First,
                ..q_robot()
            },
        ),
    ];
    out.extend(variants.into_iter().map(|(name, c)| (name.to_string(), c)));
    for (_, config) in &mut out {
        if config.domain == DomainKind::RobotSorting {
            // The robot's sessions are its presentations: `episodes` at its default stands for
            // them (12 or 18), and no other count is accepted.
            config.episodes = Config::default().episodes;
        }
    }
    out
}

fn domain_of(config: &Config) -> Domain {
    config
        .build_domain(config.map.as_ref().map(|_| MAP))
        .unwrap()
}

fn run(config: &Config, domain: &Domain, engine: EngineKind, threads: usize) -> Experiment {
    let options = RunOptions {
        engine,
        threads,
        progress: None,
        cancel: None,
    };
    engine::run(config, domain, &options).unwrap()
}

/// FNV-1a, 64 bit, over the little-endian bytes of the values written in.
struct Fnv(u64);

impl Fnv {
    fn bytes(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.0 = (self.0 ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }

    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }

    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }

    /// A tag byte, 0 for none, then the value: `None` and `Some(0)` hash apart.
    fn option(&mut self, v: Option<u64>) {
        match v {
            None => self.bytes(&[0]),
            Some(v) => {
                self.bytes(&[1]);
                self.u64(v);
            }
        }
    }
}

fn hash_session(h: &mut Fnv, s: &SessionResult) {
    h.u32(s.session);
    for c in &s.convergence {
        match c {
            None => h.bytes(&[0]),
            Some(c) => {
                h.bytes(&[1]);
                h.u32(c.episode);
                h.u64(c.steps);
                h.u64(c.feedback);
            }
        }
    }
    h.u64(s.steps_total);
    h.u64(s.feedback_total);
    h.u64(s.instructions_total);
    h.u32(s.episodes_cut);
    h.bytes(&[u8::from(s.diverged)]);
    let b = &s.behaviour;
    h.option(b.negative_feedback_total);
    h.option(b.states_visited.map(u64::from));
    h.option(b.undesired_states_visited.map(u64::from));
    h.option(b.undesired_steps);
    h.option(b.values_learned.map(u64::from));
}

/// The digest of an experiment's results: every session's, then every curve point's.
fn digest(e: &Experiment) -> u64 {
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    h.u64(e.sessions.len() as u64);
    for s in &e.sessions {
        hash_session(&mut h, s);
    }
    for p in e.curves.curves() {
        h.u32(p.episode);
        h.u64(p.sessions);
        for v in [
            p.min,
            p.p10,
            p.median,
            p.p90,
            p.max,
            p.mean,
            p.mean_feedback,
            p.mean_instructions,
        ] {
            h.f64(v);
        }
    }
    h.u64(e.session_steps);
    h.0
}

/// Each configuration's digest, the same from the reference engine and from the batch engine
/// on one thread and on two.
fn fresh_digests() -> Vec<(String, u64)> {
    configurations()
        .into_iter()
        .map(|(name, config)| {
            assert!(config.validate().is_ok(), "{name}: {:?}", config.validate());
            let domain = domain_of(&config);
            let reference = digest(&run(&config, &domain, EngineKind::Reference, 1));
            for threads in [1, 2] {
                let batch = digest(&run(&config, &domain, EngineKind::Batch, threads));
                assert_eq!(
                    batch, reference,
                    "{name}: the batch engine on {threads} thread(s) differs from the reference"
                );
            }
            (name, reference)
        })
        .collect()
}

/// The table to paste over [`PINS`].
fn table(digests: &[(String, u64)]) -> String {
    let mut text = String::from("const PINS: &[(&str, u32, u64)] = &[\n");
    for (name, digest) in digests {
        text.push_str(&format!(
            "    ({name:?}, {RESULTS_VERSION}, 0x{digest:016x}),\n"
        ));
    }
    text.push_str("];\n");
    text
}

/// What is wrong with `pins` against the `fresh` digests under results version `version`,
/// each problem with its fix; empty when every configuration has its pin, of this version,
/// with its digest.
fn problems(pins: &[(&str, u32, u64)], fresh: &[(String, u64)], version: u32) -> Vec<String> {
    let mut changed = Vec::new();
    let mut stale = Vec::new();
    let mut missing = Vec::new();
    for (name, digest) in fresh {
        match pins.iter().find(|(n, _, _)| n == name) {
            None => missing.push(name.as_str()),
            Some(&(_, pinned_at, _)) if pinned_at != version => {
                stale.push(format!("{name} (pinned at version {pinned_at})"))
            }
            Some(&(_, _, pinned)) if pinned != *digest => changed.push(format!(
                "{name}: pinned 0x{pinned:016x}, now 0x{digest:016x}"
            )),
            Some(_) => {}
        }
    }
    let unknown: Vec<&str> = pins
        .iter()
        .map(|(n, _, _)| *n)
        .filter(|n| !fresh.iter().any(|(f, _)| f == n))
        .collect();
    let mut problems = Vec::new();
    if !changed.is_empty() {
        problems.push(format!(
            "the results of {} configuration(s) changed while RESULTS_VERSION stayed at \
             {version}:\n  {}\nIf the change is a mistake, undo it. If it is meant, bump \
             RESULTS_VERSION in src/shell/store.rs (its doc says what changed) and paste the \
             table below over PINS in tests/pins.rs.",
            changed.len(),
            changed.join("\n  ")
        ));
    }
    if !stale.is_empty() {
        problems.push(format!(
            "RESULTS_VERSION is {version}, and {} pin(s) belong to another version:\n  {}\n\
             Refresh them: paste the table below over PINS in tests/pins.rs.",
            stale.len(),
            stale.join("\n  ")
        ));
    }
    if !missing.is_empty() || !unknown.is_empty() {
        problems.push(format!(
            "PINS does not list the configurations of configurations(): without a pin \
             {missing:?}, pinned but gone {unknown:?}; paste the table below over PINS in \
             tests/pins.rs."
        ));
    }
    problems
}

#[test]
fn results_match_their_pins() {
    let fresh = fresh_digests();
    let fresh_table = table(&fresh);
    if std::env::var_os("TICS_PINS_PRINT").is_some_and(|v| v != "0") {
        println!("{fresh_table}");
    }
    let problems = problems(PINS, &fresh, RESULTS_VERSION);
    assert!(
        problems.is_empty(),
        "{}\n\n{fresh_table}",
        problems.join("\n\n")
    );
}

/// The rule of the pins, on a table of two: a changed digest fails unless the version moved,
/// and once it moved every pin of the old version fails until refreshed, changed or not.
#[test]
fn a_pin_belongs_to_its_version() {
    let fresh = vec![("a".to_string(), 1), ("b".to_string(), 2)];
    let pins = [("a", 5, 1), ("b", 5, 2)];
    assert!(problems(&pins, &fresh, 5).is_empty());
    let changed = [("a", 5, 1), ("b", 5, 3)];
    let found = problems(&changed, &fresh, 5);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(found[0].contains("b: pinned 0x0000000000000003, now 0x0000000000000002"));
    assert!(found[0].contains("bump RESULTS_VERSION"));
    // Bumped: the changed pin and the unchanged one are both stale.
    let found = problems(&changed, &fresh, 6);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(
        found[0].contains("2 pin(s) belong to another version"),
        "{found:?}"
    );
    assert!(found[0].contains("paste the table below"));
    // A configuration without a pin, and a pin without its configuration.
    let found = problems(&[("a", 5, 1), ("c", 5, 2)], &fresh, 5);
    assert!(
        found[0].contains(r#"without a pin ["b"], pinned but gone ["c"]"#),
        "{found:?}"
    );
}

/// The pinned configurations cover the models and every parameter: each one is off its
/// default, where it matters, in at least one of them — `normalized` puts back the ones a
/// configuration ignores (SPEC §6) — and the names are unique.
#[test]
fn the_pins_cover_every_model_and_parameter() {
    let configs = configurations();
    let default = Config::default();
    for p in PARAMETERS {
        assert!(
            configs
                .iter()
                .any(|(_, c)| p.get(&c.normalized()) != p.get(&default)),
            "no pinned configuration moves `{}` where it matters",
            p.name
        );
    }
    for domain in DomainKind::ALL {
        for model in tics::config::Model::ALL {
            assert!(
                configs.iter().any(|(_, c)| c.domain == domain
                    && c.model.to_string() == model
                    && c.learner == LearnerKind::Tics),
                "{domain} {model} has no pin"
            );
        }
    }
    let mut names: Vec<&str> = configs.iter().map(|(n, _)| n.as_str()).collect();
    names.sort_unstable();
    let before = names.len();
    names.dedup();
    assert_eq!(
        names.len(),
        before,
        "two pinned configurations share a name"
    );
}
