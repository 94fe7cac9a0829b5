//! The simulated teacher (SPEC §3).
//!
//! At a session's start the teacher draws, in this order: the signal for each action (a
//! random permutation, so no code can rely on signal id = action id), the instructable
//! states (each with probability `p_i`) and the evaluated state-action pairs (each with
//! probability `p_f`). Rates of exactly 0 or 1 draw nothing. During the session it
//! instructs by the transparency protocol and evaluates actions against its preferred
//! policy `π_T*`, with errors at rates `e_i` and `e_f`.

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
}

/// One session's teacher: its signal permutation and its sparse subsets. The rates are the
/// configuration's, passed in by the caller from its plan: the same for every session, they
/// stay in registers across a batch of sessions instead of being read from each one.
#[derive(Clone, Debug)]
pub struct Teacher {
    n_actions: usize,
    /// `signal_of[a]`: the signal that means action `a`.
    pub signal_of: Vec<u8>,
    /// Per state: the teacher may instruct here.
    pub instructable: Vec<bool>,
    /// Per state-action pair: the teacher evaluates this action here.
    pub evaluated: Vec<bool>,
}

fn subset(out: &mut [bool], rate: f64, stream: &mut Stream) {
    if rate <= 0.0 || rate >= 1.0 {
        out.fill(rate >= 1.0);
    } else {
        for slot in out {
            *slot = chance(stream.draw(), rate);
        }
    }
}

impl Teacher {
    pub fn new(domain: &Domain, rates: Rates) -> Teacher {
        Teacher {
            n_actions: domain.n_actions,
            signal_of: (0..domain.n_actions as u8).collect(),
            instructable: vec![false; if rates.instructs { domain.n_states } else { 0 }],
            evaluated: vec![
                false;
                if rates.evaluates {
                    domain.n_states * domain.n_actions
                } else {
                    0
                }
            ],
        }
    }

    /// Draws this session's permutation and subsets.
    pub fn begin_session(&mut self, rates: &Rates, stream: &mut Stream) {
        if rates.instructs {
            for (i, a) in (0..self.n_actions as u8).enumerate() {
                self.signal_of[i] = a;
            }
            for i in (1..self.n_actions).rev() {
                let j = below(stream.draw(), i as u32 + 1) as usize;
                self.signal_of.swap(i, j);
            }
            subset(&mut self.instructable, rates.instruction_rate, stream);
        }
        if rates.evaluates {
            subset(&mut self.evaluated, rates.feedback_rate, stream);
        }
    }

    /// The transparency protocol: given the signal the contingency model shows for `state`,
    /// the signal the learner perceives, or `None` when the teacher stays silent. Asked only
    /// of a teacher whose rates instruct (its instructable subset is sized for them).
    #[inline(always)]
    pub fn instruct(
        &self,
        rates: &Rates,
        state: u32,
        preferred: u8,
        shown: u8,
        stream: &mut Stream,
    ) -> Option<u8> {
        let right = self.signal_of[preferred as usize];
        if !self.instructable[state as usize] || shown == right {
            return None;
        }
        if rates.instruction_error > 0.0 {
            let draw = stream.draw();
            if chance(draw, rates.instruction_error) {
                let wrong = below(draw, self.n_actions as u32 - 1) as u8;
                return Some(if wrong >= right { wrong + 1 } else { wrong });
            }
        }
        Some(right)
    }

    /// The feedback on `action` in `state`: `+1` for the preferred action, `−1` otherwise,
    /// possibly flipped; `None` when the pair is not evaluated. Asked only of a teacher whose
    /// rates evaluate (its evaluated subset is sized for them).
    #[inline(always)]
    pub fn feedback(
        &self,
        rates: &Rates,
        state: u32,
        action: u8,
        preferred: u8,
        stream: &mut Stream,
    ) -> Option<f32> {
        if !self.evaluated[state as usize * self.n_actions + action as usize] {
            return None;
        }
        let mut f = if action == preferred { 1.0 } else { -1.0 };
        if rates.feedback_error > 0.0 && chance(stream.draw(), rates.feedback_error) {
            f = -f;
        }
        Some(f)
    }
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
        }
    }

    #[test]
    fn no_instruction_when_the_right_signal_is_shown() {
        let domain = sorting::build();
        let rates = rates(1.0, 0.0, 1.0, 0.0);
        let mut teacher = Teacher::new(&domain, rates);
        let mut stream = Stream::for_session(1, 0);
        teacher.begin_session(&rates, &mut stream);
        let right = teacher.signal_of[3];
        assert_eq!(teacher.instruct(&rates, 0, 3, right, &mut stream), None);
        assert_eq!(
            teacher.instruct(&rates, 0, 3, NO_SIGNAL, &mut stream),
            Some(right)
        );
        let other = (right + 1) % 8;
        assert_eq!(
            teacher.instruct(&rates, 0, 3, other, &mut stream),
            Some(right)
        );
    }

    #[test]
    fn signal_ids_are_permuted_per_session() {
        let domain = sorting::build();
        let rates = rates(1.0, 0.0, 1.0, 0.0);
        let mut teacher = Teacher::new(&domain, rates);
        let mut identity = 0;
        let mut perms = std::collections::HashSet::new();
        for index in 0..200 {
            teacher.begin_session(&rates, &mut Stream::for_session(9, index));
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
        let mut teacher = Teacher::new(&domain, rates);
        let mut stream = Stream::for_session(3, 5);
        teacher.begin_session(&rates, &mut stream);
        let (instructable, evaluated) = (teacher.instructable.clone(), teacher.evaluated.clone());
        // During the session the subsets never change, whatever is drawn.
        for step in 0..1000u32 {
            let s = step % 240;
            let said = teacher
                .instruct(&rates, s, 0, NO_SIGNAL, &mut stream)
                .is_some();
            assert_eq!(said, instructable[s as usize]);
            let evaluated_now = teacher.feedback(&rates, s, 1, 0, &mut stream).is_some();
            assert_eq!(evaluated_now, evaluated[s as usize * 8 + 1]);
        }
        // 240 states at 0.3: sd = √(240·0.21) ≈ 7.1; 1920 pairs at 0.7: sd ≈ 20.1; ±5 sd.
        let k = instructable.iter().filter(|&&x| x).count() as f64;
        assert!((k - 72.0).abs() < 36.0, "{k}");
        let k = evaluated.iter().filter(|&&x| x).count() as f64;
        assert!((k - 1344.0).abs() < 101.0, "{k}");
    }

    #[test]
    fn error_rates_match_their_probability() {
        let domain = sorting::build();
        let rates = rates(1.0, 0.3, 1.0, 0.2);
        let mut teacher = Teacher::new(&domain, rates);
        let mut stream = Stream::for_session(11, 0);
        teacher.begin_session(&rates, &mut stream);
        let right = teacher.signal_of[2];
        let n = 20_000;
        let mut wrong_signals = [0u32; 8];
        let mut flips = 0;
        for _ in 0..n {
            let signal = teacher
                .instruct(&rates, 0, 2, NO_SIGNAL, &mut stream)
                .unwrap();
            if signal != right {
                wrong_signals[signal as usize] += 1;
            }
            flips += u32::from(teacher.feedback(&rates, 0, 2, 2, &mut stream) == Some(-1.0));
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
}
