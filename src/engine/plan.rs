//! A configuration compiled for stepping, and the unchecked table reads that the plan's checks
//! make sound.

use crate::config::MAX_SESSION_STEPS;
use crate::config::{
    Config, Contingency, Decision, FeedbackUpdate, LearnerKind, Model, Protocol, Switch,
    TeacherPolicy, Ties,
};
use crate::domain::{Domain, Outcome, MAX_ACTIONS};
use crate::learner::shaping::epsilon_at;
use crate::learner::task_model::Params;
use crate::measure::Measure;
use crate::teacher::{approved, Rates};

/// A configuration compiled for stepping: everything the step reads, in the types it uses.
///
/// Made only by [`Plan::new`], which checks the domain's tables: the engines read them, and
/// the session tables sized from them, without bounds checks (see `at`).
#[derive(Clone, Debug)]
pub struct Plan<'a> {
    pub(crate) domain: &'a Domain,
    pub params: Params,
    /// The learner's components; the engines step it as its [`crate::learner::Learner`].
    pub model: Model,
    /// The learner's architecture, which with `model` picks the [`crate::learner::Learner`].
    pub learner: LearnerKind,
    /// q-robot's `α_q` and `η` ([`crate::learner::q_robot`]).
    pub q_rate: f32,
    pub shaping_rate: f32,
    /// q-robot breaks ties by action order, with no draw.
    pub ties_first: bool,
    /// The shaping component's decision rule is `im-only` (SPEC §4.4).
    pub im_only: bool,
    pub rates: Rates,
    /// The learner asks for its instructions (protocol `ask`).
    pub asks: bool,
    /// The Instruction Model reads every signal of a state by its weight (`contingency =
    /// weighted`, see [`crate::learner`]).
    pub weighted: bool,
    /// Feedback changes the actor as in COACH (`feedback-update = coach`, see
    /// [`crate::learner::task_model`]).
    pub coach: bool,
    /// The plan has a variant of SPEC §9 that the step tests: `contingency = weighted`,
    /// `feedback-update = coach`, a protocol other than `transparent` or `teacher-policy =
    /// any-optimal`. The batch engine steps the plans without one in a copy of their own, in
    /// which those tests fold away.
    pub variants: bool,
    pub epsilon: f64,
    pub epsilon_decay: f64,
    /// The first session step at which ε is 0 (it stays 0 from there on).
    pub explore_steps: u64,
    pub episodes: u32,
    pub max_steps: u32,
    /// The criteria, window and rule convergence is measured by (SPEC §5).
    pub measure: Measure,
    pub stream_key: u64,
    /// Keep every episode's row ([`super::Job::record_episodes`]); it changes no result.
    pub record_episodes: bool,
    /// Sessions count what they did on their way (parameter `behaviour`, or a domain with
    /// undesired states).
    pub behaviour: bool,
    /// Per learner state, whether it is undesired: the domain's undesired environment
    /// states, as the learner sees them; empty when the domain names none.
    pub(crate) undesired: Vec<bool>,
    /// Per state-action pair, what the step reads of the domain's response to it.
    pub(crate) transitions: Vec<Transition>,
    /// Whether a session may draw from its variants stream ([`crate::rng::Stream::variants`]):
    /// a domain that presents its starts in a drawn order, or a teacher that draws among
    /// optimal actions or among an action's signals (`crate::teacher`'s *Variants*, the
    /// only draws from that stream).
    ///
    /// PERF: the stream's jump costs some 3 700 instructions per session, 3 % of a sorting
    /// FB+PU step (`benches/instructions.sh`), so sessions that never draw from it skip it.
    pub(crate) variant_draws: bool,
    /// Per state, the actions the teacher approves of, as bits ([`crate::teacher::approved`]).
    pub(crate) approved: Vec<u16>,
    /// Per state, the teacher's preferred action `π_T*(s)`: the domain's `teacher` table.
    ///
    /// PERF: the plan's copy stays a load away in the step, where the domain's, behind one
    /// more reference, took two (`benches/instructions.sh`).
    pub(crate) preferred: Vec<u8>,
}

/// A state-action pair's entry of the domain's tables `next`, `reward` and `outcome`, with
/// the learner state the successor shows.
///
/// PERF: the step finds all four behind one table pointer, where the domain's three
/// tables cost it a load more each, for their pointers (`benches/instructions.sh`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Transition {
    pub(crate) next: u32,
    pub(crate) next_learner: u32,
    pub(crate) reward: f32,
    pub(crate) outcome: Outcome,
}

impl<'a> Plan<'a> {
    /// # Panics
    /// When `domain`'s tables name a state or an action out of range, which no domain built
    /// by [`crate::domain`] does.
    pub fn new(config: &Config, domain: &'a Domain) -> Self {
        check_tables(domain);
        let config = &config.normalized();
        assert!(
            domain.presentations == 0
                || config.episodes as usize == domain.presentations as usize * domain.starts.len(),
            "domain `{}` presents its starts {} times each, in {} episodes, not {}",
            domain.name,
            domain.presentations,
            domain.presentations as usize * domain.starts.len(),
            config.episodes
        );
        let rates = Rates {
            instructs: config.model.interprets(),
            evaluates: config.model.fb,
            instruction_rate: config.instruction_rate,
            instruction_error: config.instruction_error,
            feedback_rate: config.feedback_rate,
            feedback_error: config.feedback_error,
            feedback_flips: config.feedback_error > 0.0,
            protocol: config.protocol,
            ask_below: config.ask_below as f32,
            signals_per_action: config.signals_per_action as usize,
            signal_choice: config.signal_choice,
            any_optimal: config.teacher_policy == TeacherPolicy::AnyOptimal,
        };
        let weighted = config.model.interprets() && config.contingency == Contingency::Weighted;
        let coach = config.model.fb && config.feedback_update == FeedbackUpdate::Coach;
        Plan {
            domain,
            params: Params {
                gamma: config.gamma as f32,
                alpha: config.alpha as f32,
                beta: config.beta as f32,
            },
            model: config.model,
            learner: config.learner,
            q_rate: config.q_rate as f32,
            shaping_rate: config.shaping_rate as f32,
            ties_first: config.ties == Ties::First,
            im_only: config.decision == Decision::ImOnly,
            rates,
            asks: config.model.interprets() && config.protocol == Protocol::Ask,
            weighted,
            coach,
            variants: weighted
                || coach
                || rates.protocol != Protocol::Transparent
                || rates.any_optimal,
            epsilon: config.epsilon,
            epsilon_decay: config.epsilon_decay,
            explore_steps: explore_steps(config.epsilon, config.epsilon_decay),
            episodes: config.episodes,
            max_steps: config.max_steps,
            measure: Measure::new(config, domain),
            stream_key: config.stream_key(domain),
            record_episodes: false,
            behaviour: config.behaviour == Switch::On || !domain.undesired.is_empty(),
            undesired: undesired_learner_states(domain),
            variant_draws: domain.presentations > 0
                || (config.model.interprets()
                    && (config.teacher_policy == TeacherPolicy::AnyOptimal
                        || config.signals_per_action > 1)),
            preferred: domain.teacher.clone(),
            approved: domain
                .teacher
                .iter()
                .zip(&domain.optimal)
                .map(|(&preferred, &optimal)| approved(&rates, preferred, optimal))
                .collect(),
            transitions: (0..domain.next.len())
                .map(|sa| {
                    let next = domain.next[sa];
                    Transition {
                        next,
                        next_learner: domain.learner_state[next as usize],
                        reward: domain.reward[sa],
                        outcome: domain.outcome[sa],
                    }
                })
                .collect(),
        }
    }
}

/// The learner states the domain's undesired environment states show. Undesired is a
/// property of what the learner sees (the robot's: an object held in the wrong hand, or held
/// unpictured), so every environment state behind a learner state agrees.
fn undesired_learner_states(d: &Domain) -> Vec<bool> {
    let mut undesired = vec![
        false;
        if d.undesired.is_empty() {
            0
        } else {
            d.n_learner_states
        }
    ];
    for (s, &bad) in d.undesired.iter().enumerate() {
        undesired[d.learner_state[s] as usize] |= bad;
    }
    undesired
}

/// What the unchecked reads of the step rely on: every table has one entry per state or
/// state-action pair, and every state and action it names is in range.
fn check_tables(d: &Domain) {
    let pairs = d.n_states * d.n_actions;
    assert!(
        (2..=MAX_ACTIONS).contains(&d.n_actions)
            && d.next.len() == pairs
            && d.reward.len() == pairs
            && d.outcome.len() == pairs
            && d.teacher.len() == d.n_states
            && d.optimal.len() == d.n_states
            && d.learner_state.len() == d.n_states
            && (d.undesired.is_empty() || d.undesired.len() == d.n_states)
            && !d.starts.is_empty(),
        "domain `{}`: its tables do not have one entry per state-action pair",
        d.name
    );
    assert!(
        d.next
            .iter()
            .chain(&d.starts)
            .all(|&s| (s as usize) < d.n_states)
            && d.teacher.iter().all(|&a| (a as usize) < d.n_actions)
            && d.learner_state
                .iter()
                .all(|&o| (o as usize) < d.n_learner_states)
            && d.optimal
                .iter()
                .all(|&bits| bits != 0 && u32::from(bits) >> d.n_actions == 0),
        "domain `{}`: a table names a state or an action out of range",
        d.name
    );
}

/// The first session step `t` with `ε_t = 0`, or `u64::MAX` when ε never reaches 0.
/// `ε_t` does not increase with `t`, so a binary search finds it.
pub(crate) fn explore_steps(epsilon: f64, decay: f64) -> u64 {
    let (mut lo, mut hi) = (0u64, MAX_SESSION_STEPS + 1);
    if epsilon_at(epsilon, decay, hi) > 0.0 {
        return u64::MAX;
    }
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if epsilon_at(epsilon, decay, mid) > 0.0 {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo
}

/// `table[i]` without a bounds check.
///
/// # Safety
/// `i < table.len()`. The step only forms indices from states, actions and signals of the
/// plan's domain, and each is in range by construction:
/// * states come from the domain's `starts` and `next` tables, and learner states from its
///   `learner_state` table, which [`Plan::new`] checked;
/// * actions come from [`choose_action`], which returns an action below `|A|` whatever its
///   candidates — even none, as with NaN preferences (the engine test
///   `nan_preferences_act_uniformly_and_count_as_diverged` drives both engines there);
/// * signals are ids under the teacher's permutation of `0..|I|`, `|I| = C·|A|` (the
///   tables indexed by signal have `|I|` rows).
///
/// A [`Session`]'s tables are sized from the same domain when it is made, are never
/// resized, and a session is only stepped with the plan it was made from.
#[inline(always)]
pub(crate) unsafe fn at<T: Copy>(table: &[T], i: usize) -> T {
    debug_assert!(i < table.len());
    // SAFETY: the caller's.
    unsafe { *table.get_unchecked(i) }
}

/// `&mut table[i]` without a bounds check; see [`at`].
#[inline(always)]
pub(crate) unsafe fn at_mut<T>(table: &mut [T], i: usize) -> &mut T {
    debug_assert!(i < table.len());
    // SAFETY: the caller's.
    unsafe { table.get_unchecked_mut(i) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::sorting;

    #[test]
    fn exploration_ends_exactly_where_epsilon_reaches_zero() {
        for (epsilon, decay) in [
            (0.1, 0.001),
            (0.3, 1e-7),
            (0.0, 0.001),
            (1.0, 0.3),
            (0.1, 0.0),
        ] {
            let t = explore_steps(epsilon, decay);
            if t == u64::MAX {
                assert!(epsilon_at(epsilon, decay, MAX_SESSION_STEPS) > 0.0);
                continue;
            }
            assert_eq!(
                epsilon_at(epsilon, decay, t),
                0.0,
                "ε={epsilon} decay={decay}"
            );
            assert!(t == 0 || epsilon_at(epsilon, decay, t - 1) > 0.0);
        }
        assert!((100..=101).contains(&explore_steps(0.1, 0.001)));
        assert_eq!(explore_steps(0.1, 0.0), u64::MAX);
    }

    #[test]
    #[should_panic(expected = "out of range")]
    fn a_domain_that_names_a_state_out_of_range_is_refused() {
        let mut domain = sorting::build();
        domain.next[5] = domain.n_states as u32;
        Plan::new(&Config::default(), &domain);
    }
}
