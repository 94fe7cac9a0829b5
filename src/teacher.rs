//! The simulated teacher (SPEC §3), and its variants (SPEC §9).
//!
//! At a session's start the teacher draws, in this order: the signal for each action (a
//! random permutation, so no code can rely on signal id = action id), the instructable
//! states (each with probability `p_i`) and the evaluated state-action pairs (each with
//! probability `p_f`). Rates of exactly 0 or 1 draw nothing. During the session it
//! instructs by the transparency protocol and evaluates actions against its preferred
//! policy `π_T*`, with errors at rates `e_i` and `e_f`. Its subsets (and favourites) are of
//! the states the learner tells apart ([`Domain::learner_state`]): a state the learner cannot
//! see apart from another is instructable, or evaluated, with it; its policy is of the
//! environment's states, which it sees whole.
//!
//! # Variants
//!
//! Each extends a section of SPEC and is a parameter whose default is SPEC's, drawing
//! nothing: at the defaults every session is the one SPEC defines, bit for bit. Their random
//! draws come from the session's second stream ([`Stream::variants`]), in the order listed,
//! never from the first.
//!
//! * **`protocol`** (extends §3's *Instructions*). `transparent` is §3's. `opaque`: the
//!   teacher cannot see the Contingency Model and instructs at every step in an instructable
//!   state, even where the model already shows the right signal — the study's "no
//!   transparency", which predicts fewer savings in teaching signals and the same
//!   acceleration. `ask`: the learner asks when its *decision confidence* is below
//!   `ask-below`, and the teacher answers only then, in an instructable state, whatever the
//!   model shows (it was asked). The decision confidence is §4.4's `κ` of the policy the
//!   Shaping Component would act from in `s_t` with the signal the Contingency Model shows
//!   before this step's instruction: `κ_task(s_t)` without a signal; with one, under
//!   `arbitrate` the larger of `κ_task(s_t)` and `κ_IM(i*(s_t))` (the one that acts), under
//!   `im-only` `κ_IM(i*(s_t))`. It is computed in `f32` by the shaping component's own kernel
//!   ([`crate::learner::shaping::decision_confidence`]) and compared as `κ < ask-below`: 0
//!   never asks, and anything above 1 asks at every step (`κ ≤ 1`). `p_i` and `e_i` apply
//!   under every protocol.
//! * **`signals-per-action = C`** (extends §3's *Signals*): `|I| = C·|A|` signals, at most
//!   [`MAX_SIGNALS`](crate::config::MAX_SIGNALS). The permutation is one of all `|I|` ids,
//!   drawn as §3's (the same draws for `C = 1`); action `a`'s signals are
//!   `signal_of[a·C..(a+1)·C]`, in increasing order. Under transparency the teacher stays
//!   silent when the model shows any signal of its action. Which of the `C` it shows is
//!   `signal-choice`: `uniform`, one draw per instruction; `favourite`, one draw per state at
//!   the session's start (after the subsets), kept for the session. An erroneous instruction
//!   is drawn uniformly from the `|I| − C` signals of the other actions (§3's `|I| − 1` for
//!   `C = 1`), from the same draw as §3's.
//! * **`teacher-policy`** (extends §2.3). `preferred` is §2.3's `π_T*`. `any-optimal`: in a
//!   state with several optimal actions ([`Domain::optimal`]), the action the teacher
//!   instructs is drawn uniformly among them at each step in which it may instruct (an
//!   instructable state; under `ask`, one where the learner asked), before the protocol's
//!   test; its feedback is `+1` for every optimal action. On the simplified maze, with one
//!   optimal action everywhere, it is `preferred`.

use crate::config::{Protocol, SignalChoice};
use crate::domain::Domain;
use crate::rng::{below, chance, Stream};

/// What the teacher does in a configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rates {
    /// The model interprets instructions, so the teacher gives them.
    pub instructs: bool,
    /// The model learns from feedback, so the teacher gives it.
    pub evaluates: bool,
    pub instruction_rate: f64,
    pub instruction_error: f64,
    pub feedback_rate: f64,
    pub feedback_error: f64,
    /// `feedback_error > 0`: a feedback may be flipped.
    ///
    /// PERF: a flag the step tests, where the rate took a load, a zero and a comparison of
    /// doubles (`benches/instructions.sh`, maze FB).
    pub feedback_flips: bool,
    pub protocol: Protocol,
    /// Under [`Protocol::Ask`]: the decision confidence below which the learner asks.
    pub ask_below: f32,
    /// `C`: the signals that mean each action.
    pub signals_per_action: usize,
    pub signal_choice: SignalChoice,
    /// The teacher instructs and approves any optimal action, not only `π_T*`.
    pub any_optimal: bool,
}

/// One session's teacher: its signal permutation and its sparse subsets. The rates are the
/// configuration's, passed in by the caller from its plan: the same for every session, they
/// stay in registers across a batch of sessions instead of being read from each one.
#[derive(Clone, Debug)]
pub struct Teacher {
    n_actions: usize,
    /// `C`, the signals per action.
    per_action: usize,
    /// `signal_of[a·C + c]`: the `c`-th signal that means action `a` (increasing in `c`).
    pub signal_of: Vec<u8>,
    /// `action_of[i]`: the action signal `i` means; [`NO_ACTION`] for an id that is no
    /// signal, [`NO_SIGNAL`](crate::learner::contingency::NO_SIGNAL) among them.
    ///
    /// PERF: one entry per `u8`, so that looking up what the model shows needs neither a
    /// bounds check nor a test for `NO_SIGNAL` (`benches/instructions.sh`).
    pub action_of: [u8; 256],
    /// Per learner state: the teacher may instruct here.
    pub instructable: Vec<bool>,
    /// Per learner state, as bits (bit `a` for action `a`): the teacher evaluates action `a`
    /// here.
    pub evaluated: Vec<u16>,
    /// Per state, under `signal-choice = favourite` with `C > 1`: which of an action's
    /// signals the teacher shows there; empty otherwise.
    pub favourite: Vec<u8>,
}

/// What [`Teacher::action_of`] holds for an id that is no signal.
pub const NO_ACTION: u8 = u8::MAX;

fn subset(out: &mut [bool], rate: f64, stream: &mut Stream) {
    if rate <= 0.0 || rate >= 1.0 {
        out.fill(rate >= 1.0);
    } else {
        for slot in out {
            *slot = chance(stream.draw(), rate);
        }
    }
}

/// [`subset`] of the pairs of `out.len()` states with `n_actions` actions each, drawn in
/// pair order (`s·A + a`), each state's as bits.
fn subset_bits(out: &mut [u16], n_actions: usize, rate: f64, stream: &mut Stream) {
    if rate <= 0.0 || rate >= 1.0 {
        let all = ((1u32 << n_actions) - 1) as u16;
        out.fill(if rate >= 1.0 { all } else { 0 });
    } else {
        for slot in out {
            *slot = (0..n_actions).fold(0, |bits, a| {
                bits | u16::from(chance(stream.draw(), rate)) << a
            });
        }
    }
}

/// The actions the teacher approves of in a state, as bits: the preferred action `π_T*(s)`,
/// or under `any-optimal` every optimal one (`optimal`, the state's [`Domain::optimal`]).
pub fn approved(rates: &Rates, preferred: u8, optimal: u16) -> u16 {
    if rates.any_optimal {
        optimal
    } else {
        1 << preferred
    }
}

/// The index of the `k`-th set bit of `bits` (`k` below their number).
#[inline(always)]
fn nth_bit(bits: u16, k: u32) -> u8 {
    let mut rest = bits;
    for _ in 0..k {
        rest &= rest - 1;
    }
    rest.trailing_zeros() as u8
}

impl Teacher {
    pub fn new(domain: &Domain, rates: Rates) -> Teacher {
        let n_signals = if rates.instructs {
            rates.signals_per_action * domain.n_actions
        } else {
            domain.n_actions
        };
        let favourite = rates.instructs
            && rates.signals_per_action > 1
            && rates.signal_choice == SignalChoice::Favourite;
        Teacher {
            n_actions: domain.n_actions,
            per_action: n_signals / domain.n_actions,
            signal_of: (0..n_signals as u8).collect(),
            action_of: [NO_ACTION; 256],
            instructable: vec![
                false;
                if rates.instructs {
                    domain.n_learner_states
                } else {
                    0
                }
            ],
            evaluated: vec![
                0;
                if rates.evaluates {
                    domain.n_learner_states
                } else {
                    0
                }
            ],
            favourite: vec![
                0;
                if favourite {
                    domain.n_learner_states
                } else {
                    0
                }
            ],
        }
    }

    /// How many signals there are, `|I|`.
    pub fn n_signals(&self) -> usize {
        self.signal_of.len()
    }

    /// Draws this session's permutation and subsets from `stream`, and the variants' choices
    /// made at the start from `variants`.
    pub fn begin_session(&mut self, rates: &Rates, stream: &mut Stream, variants: &mut Stream) {
        if rates.instructs {
            let n_signals = self.signal_of.len();
            for (i, a) in (0..n_signals as u8).enumerate() {
                self.signal_of[i] = a;
            }
            for i in (1..n_signals).rev() {
                let j = below(stream.draw(), i as u32 + 1) as usize;
                self.signal_of.swap(i, j);
            }
            for (a, signals) in self.signal_of.chunks_mut(self.per_action).enumerate() {
                signals.sort_unstable();
                for &i in &*signals {
                    self.action_of[i as usize] = a as u8;
                }
            }
            subset(&mut self.instructable, rates.instruction_rate, stream);
            for slot in &mut self.favourite {
                *slot = below(variants.draw(), self.per_action as u32) as u8;
            }
        }
        if rates.evaluates {
            subset_bits(
                &mut self.evaluated,
                self.n_actions,
                rates.feedback_rate,
                stream,
            );
        }
    }

    /// The instruction in learner state `state`, given whether it is `instructable` (its entry
    /// of [`Teacher::instructable`], which the caller reads in the table whose bounds it
    /// knows), the signal `shown` the model shows for it, the preferred action and the
    /// state's optimal actions as bits: the signal the learner perceives, or `None` when the
    /// teacher stays silent. Asked only of a teacher whose rates instruct, and under protocol
    /// `ask` only when the learner asks.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn instruct(
        &self,
        rates: &Rates,
        state: u32,
        instructable: bool,
        preferred: u8,
        optimal: u16,
        shown: u8,
        stream: &mut Stream,
        variants: &mut Stream,
    ) -> Option<u8> {
        if !instructable {
            return None;
        }
        let target = if rates.any_optimal && optimal.count_ones() > 1 {
            nth_bit(optimal, below(variants.draw(), optimal.count_ones()))
        } else {
            preferred
        };
        // `action_of[NO_SIGNAL]` is no action: a state that shows nothing gets its signal.
        if rates.protocol == Protocol::Transparent && self.action_of[shown as usize] == target {
            return None;
        }
        let c = match rates.signal_choice {
            _ if self.per_action == 1 => 0,
            SignalChoice::Uniform => below(variants.draw(), self.per_action as u32) as usize,
            SignalChoice::Favourite => self.favourite[state as usize] as usize,
        };
        let first = target as usize * self.per_action;
        let right = self.signal_of[first + c];
        if rates.instruction_error > 0.0 {
            let draw = stream.draw();
            if chance(draw, rates.instruction_error) {
                let mut wrong = below(draw, (self.n_signals() - self.per_action) as u32) as u8;
                // The k-th signal not of the target: skip the target's, in increasing order.
                for &own in &self.signal_of[first..first + self.per_action] {
                    if wrong >= own {
                        wrong += 1;
                    }
                }
                return Some(wrong);
            }
        }
        Some(right)
    }
}

/// The feedback on `action` in a state whose evaluated actions are the bits `evaluated` (its
/// entry of [`Teacher::evaluated`]): `+1` for an action of `approved` (the state's
/// [`approved`] actions), `−1` otherwise, possibly flipped; `None` when the pair is not
/// evaluated.
///
/// PERF: bits and a select, not branches (`benches/instructions.sh`, maze FB); the caller
/// reads `evaluated`, in the table whose bounds it knows.
#[inline(always)]
pub fn feedback(
    rates: &Rates,
    evaluated: u16,
    action: u8,
    approved: u16,
    stream: &mut Stream,
) -> Option<f32> {
    if u32::from(evaluated) >> action & 1 == 0 {
        return None;
    }
    let mut f = if u32::from(approved) >> action & 1 == 1 {
        1.0
    } else {
        -1.0
    };
    if rates.feedback_flips && chance(stream.draw(), rates.feedback_error) {
        f = -f;
    }
    Some(f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::sorting;
    use crate::learner::contingency::NO_SIGNAL;

    fn rates(p_i: f64, e_i: f64, p_f: f64, e_f: f64) -> Rates {
        Rates {
            instructs: true,
            evaluates: true,
            instruction_rate: p_i,
            instruction_error: e_i,
            feedback_rate: p_f,
            feedback_error: e_f,
            feedback_flips: e_f > 0.0,
            protocol: Protocol::Transparent,
            ask_below: 0.5,
            signals_per_action: 1,
            signal_choice: SignalChoice::Uniform,
            any_optimal: false,
        }
    }

    /// A teacher for `rates` at the start of session `index` of stream key `key`, with the
    /// session's two streams.
    fn begun(domain: &Domain, rates: Rates, key: u64, index: u32) -> (Teacher, Stream, Stream) {
        let mut teacher = Teacher::new(domain, rates);
        let mut stream = Stream::for_session(key, index);
        let mut variants = stream.variants();
        teacher.begin_session(&rates, &mut stream, &mut variants);
        (teacher, stream, variants)
    }

    #[test]
    fn no_instruction_when_the_right_signal_is_shown() {
        let domain = sorting::build();
        let rates = rates(1.0, 0.0, 1.0, 0.0);
        let (teacher, mut stream, mut variants) = begun(&domain, rates, 1, 0);
        let right = teacher.signal_of[3];
        let mut say = |shown| {
            teacher.instruct(
                &rates,
                0,
                teacher.instructable[0],
                3,
                1 << 3,
                shown,
                &mut stream,
                &mut variants,
            )
        };
        assert_eq!(say(right), None);
        assert_eq!(say(NO_SIGNAL), Some(right));
        assert_eq!(say((right + 1) % 8), Some(right));
    }

    #[test]
    fn signal_ids_are_permuted_per_session() {
        let domain = sorting::build();
        let rates = rates(1.0, 0.0, 1.0, 0.0);
        let mut identity = 0;
        let mut perms = std::collections::HashSet::new();
        for index in 0..200 {
            let (teacher, _, _) = begun(&domain, rates, 9, index);
            let mut sorted = teacher.signal_of.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..8).collect::<Vec<u8>>());
            identity += usize::from(teacher.signal_of == sorted);
            perms.insert(teacher.signal_of.clone());
        }
        // 8! = 40320 permutations: 200 draws are almost surely distinct, and the identity
        // turns up with probability 200/40320 at most.
        assert!(perms.len() > 190, "{}", perms.len());
        assert!(identity <= 1);
    }

    #[test]
    fn sparse_subsets_are_fixed_for_a_session_and_match_the_rate() {
        let domain = sorting::build();
        let rates = rates(0.3, 0.0, 0.7, 0.0);
        let (teacher, mut stream, mut variants) = begun(&domain, rates, 3, 5);
        let (instructable, evaluated) = (teacher.instructable.clone(), teacher.evaluated.clone());
        // During the session the subsets never change, whatever is drawn.
        for step in 0..1000u32 {
            let s = step % 240;
            let said = teacher
                .instruct(
                    &rates,
                    s,
                    teacher.instructable[s as usize],
                    0,
                    1,
                    NO_SIGNAL,
                    &mut stream,
                    &mut variants,
                )
                .is_some();
            assert_eq!(said, instructable[s as usize]);
            let evaluated_now = feedback(
                &rates,
                teacher.evaluated[s as usize],
                1,
                approved(&rates, 0, 1),
                &mut stream,
            )
            .is_some();
            assert_eq!(evaluated_now, evaluated[s as usize] >> 1 & 1 == 1);
        }
        // 240 states at 0.3: sd = √(240·0.21) ≈ 7.1; 1920 pairs at 0.7: sd ≈ 20.1; ±5 sd.
        let k = instructable.iter().filter(|&&x| x).count() as f64;
        assert!((k - 72.0).abs() < 36.0, "{k}");
        let k = evaluated.iter().map(|bits| bits.count_ones()).sum::<u32>() as f64;
        assert!((k - 1344.0).abs() < 101.0, "{k}");
    }

    #[test]
    fn error_rates_match_their_probability() {
        let domain = sorting::build();
        let rates = rates(1.0, 0.3, 1.0, 0.2);
        let (teacher, mut stream, mut variants) = begun(&domain, rates, 11, 0);
        let right = teacher.signal_of[2];
        let n = 20_000;
        let mut wrong_signals = [0u32; 8];
        let mut flips = 0;
        for _ in 0..n {
            let signal = teacher
                .instruct(
                    &rates,
                    0,
                    teacher.instructable[0],
                    2,
                    1 << 2,
                    NO_SIGNAL,
                    &mut stream,
                    &mut variants,
                )
                .unwrap();
            if signal != right {
                wrong_signals[signal as usize] += 1;
            }
            flips += u32::from(
                feedback(
                    &rates,
                    teacher.evaluated[0],
                    2,
                    approved(&rates, 2, 1 << 2),
                    &mut stream,
                ) == Some(-1.0),
            );
        }
        // Binomial(20 000, 0.3): sd ≈ 64.8; (…, 0.2): sd ≈ 56.6; ±5 sd.
        let wrong: u32 = wrong_signals.iter().sum();
        assert!((wrong as f64 - 6000.0).abs() < 324.0, "{wrong}");
        assert!((flips as f64 - 4000.0).abs() < 283.0, "{flips}");
        // Wrong signals spread uniformly over the 7 others: each ≈ 857, sd ≈ 27.3.
        for (signal, &count) in wrong_signals.iter().enumerate() {
            if signal as u8 != right {
                assert!((count as f64 - 857.1).abs() < 137.0, "{wrong_signals:?}");
            }
        }
    }

    #[test]
    fn several_signals_per_action_partition_the_ids_and_errors_avoid_the_action() {
        let domain = sorting::build();
        let rates = Rates {
            signals_per_action: 3,
            ..rates(1.0, 0.5, 1.0, 0.0)
        };
        let (teacher, mut stream, mut variants) = begun(&domain, rates, 5, 2);
        let mut ids = teacher.signal_of.clone();
        ids.sort_unstable();
        assert_eq!(ids, (0..24).collect::<Vec<u8>>());
        for (k, &i) in teacher.signal_of.iter().enumerate() {
            assert_eq!(teacher.action_of[i as usize] as usize, k / 3);
        }
        let mut seen = [0u32; 24];
        for _ in 0..20_000 {
            let signal = teacher
                .instruct(
                    &rates,
                    7,
                    teacher.instructable[7],
                    4,
                    1 << 4,
                    NO_SIGNAL,
                    &mut stream,
                    &mut variants,
                )
                .unwrap();
            seen[signal as usize] += 1;
        }
        // Right: 10 000 over action 4's 3 signals, ≈ 3333 each (sd ≈ 47); wrong: 10 000
        // over the 21 others, ≈ 476 each (sd ≈ 21.3); ±6 sd.
        for (i, &count) in seen.iter().enumerate() {
            let want = if teacher.action_of[i] == 4 {
                3333.3
            } else {
                476.2
            };
            let sd = if teacher.action_of[i] == 4 {
                47.0
            } else {
                21.3
            };
            assert!((count as f64 - want).abs() < 6.0 * sd, "{seen:?}");
        }
        // Under transparency any signal of the action silences the teacher.
        for &i in &teacher.signal_of[12..15] {
            assert_eq!(
                teacher.instruct(
                    &rates,
                    7,
                    teacher.instructable[7],
                    4,
                    1 << 4,
                    i,
                    &mut stream,
                    &mut variants
                ),
                None
            );
        }
    }

    #[test]
    fn a_favourite_signal_is_one_per_state_and_uniform_uses_all() {
        let domain = sorting::build();
        let rates = |choice| Rates {
            signals_per_action: 4,
            signal_choice: choice,
            ..rates(1.0, 0.0, 1.0, 0.0)
        };
        let favourite = rates(SignalChoice::Favourite);
        let (teacher, mut stream, mut variants) = begun(&domain, favourite, 8, 1);
        let mut used = std::collections::HashSet::new();
        for s in 0..240u32 {
            let first = teacher
                .instruct(
                    &favourite,
                    s,
                    teacher.instructable[s as usize],
                    1,
                    2,
                    NO_SIGNAL,
                    &mut stream,
                    &mut variants,
                )
                .unwrap();
            for _ in 0..20 {
                let again = teacher.instruct(
                    &favourite,
                    s,
                    teacher.instructable[s as usize],
                    1,
                    2,
                    NO_SIGNAL,
                    &mut stream,
                    &mut variants,
                );
                assert_eq!(again, Some(first), "state {s}");
            }
            assert_eq!(teacher.action_of[first as usize], 1);
            used.insert(first);
        }
        assert_eq!(used.len(), 4, "240 states' favourites cover the 4 signals");
        let uniform = rates(SignalChoice::Uniform);
        let (teacher, mut stream, mut variants) = begun(&domain, uniform, 8, 1);
        let in_one_state: std::collections::HashSet<u8> = (0..200)
            .filter_map(|_| {
                teacher.instruct(
                    &uniform,
                    0,
                    teacher.instructable[0],
                    1,
                    2,
                    NO_SIGNAL,
                    &mut stream,
                    &mut variants,
                )
            })
            .collect();
        assert_eq!(in_one_state.len(), 4);
    }

    #[test]
    fn opaque_instructs_whatever_is_shown_and_any_optimal_alternates() {
        let domain = sorting::build();
        let rates = Rates {
            protocol: Protocol::Opaque,
            any_optimal: true,
            ..rates(1.0, 0.0, 1.0, 0.0)
        };
        let (teacher, mut stream, mut variants) = begun(&domain, rates, 2, 0);
        let optimal = 0b1010_0000;
        let mut targets = [0u32; 8];
        for _ in 0..4000 {
            let shown = teacher.signal_of[5];
            let signal = teacher
                .instruct(
                    &rates,
                    3,
                    teacher.instructable[3],
                    5,
                    optimal,
                    shown,
                    &mut stream,
                    &mut variants,
                )
                .expect("opaque instructs even when the right signal is shown");
            targets[teacher.action_of[signal as usize] as usize] += 1;
        }
        // Binomial(4000, 1/2): sd ≈ 31.6; ±6 sd.
        assert_eq!(targets[5] + targets[7], 4000, "{targets:?}");
        assert!((targets[5] as f64 - 2000.0).abs() < 190.0, "{targets:?}");
        for action in 0..8u8 {
            let f = feedback(
                &rates,
                teacher.evaluated[3],
                action,
                approved(&rates, 5, optimal),
                &mut stream,
            );
            assert_eq!(
                f,
                Some(if optimal >> action & 1 == 1 {
                    1.0
                } else {
                    -1.0
                })
            );
        }
    }

    #[test]
    fn the_defaults_draw_nothing_from_the_second_stream() {
        let domain = sorting::build();
        let rates = rates(0.5, 0.3, 0.5, 0.3);
        let (teacher, mut stream, mut variants) = begun(&domain, rates, 4, 0);
        let untouched = Stream::for_session(4, 0).variants().draw();
        for s in 0..240 {
            teacher.instruct(
                &rates,
                s,
                teacher.instructable[s as usize],
                0,
                0b11,
                NO_SIGNAL,
                &mut stream,
                &mut variants,
            );
            feedback(
                &rates,
                teacher.evaluated[s as usize],
                1,
                approved(&rates, 0, 0b11),
                &mut stream,
            );
        }
        assert_eq!(variants.draw(), untouched);
    }
}
