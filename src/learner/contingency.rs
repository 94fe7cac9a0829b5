//! The Contingency Model (SPEC §4.2): which signal was seen in which state.
//!
//! Counts `c(s,i)`; the signal shown for `s`, `i*(s)`, is the one with the largest count,
//! ties going to the signal that reached that count first. That rule needs no history:
//! `i*` changes only when a perceived signal's count passes the shown signal's count.
//!
//! Under `contingency = weighted` (SPEC §9) the Instruction Model also reads the weights
//! `w_i(s) = c(s,i) / Σ_j c(s,j)` of every signal seen in `s` ([`credit`]); `i*(s)` stays what
//! the model shows the teacher.

/// `i*(s)` of a state in which no signal has been perceived yet.
pub const NO_SIGNAL: u8 = u8::MAX;

/// Records signal `signal` perceived in a state whose counts row is `counts` and whose shown
/// signal is `shown`, and updates `shown`.
#[inline(always)]
pub fn perceive(counts: &mut [u32], shown: &mut u8, signal: u8) {
    let count = counts[signal as usize] + 1;
    counts[signal as usize] = count;
    if *shown == NO_SIGNAL || count > counts[*shown as usize] {
        *shown = signal;
    }
}

/// Whether signals other than the shown one were perceived in the state whose counts row is
/// `counts`, `total` being the row's sum: only then do the weighted rules differ from the
/// counts' — a state whose signals are all `i*(s)` gives it the weight 1, exactly.
#[inline(always)]
pub fn mixed(counts: &[u32], shown: u8, total: u32) -> bool {
    shown != NO_SIGNAL && counts[shown as usize] < total
}

/// The signals perceived in a state and their weights `w_i = c(s,i) / Σ_j c(s,j)`, in signal
/// order, into `out` (cleared first): `(i*(s), 1)` alone when no other signal was perceived
/// ([`mixed`]), nothing when none was.
pub fn credit(counts: &[u32], shown: u8, total: u32, out: &mut Vec<(u8, f32)>) {
    out.clear();
    if !mixed(counts, shown, total) {
        if shown != NO_SIGNAL {
            out.push((shown, 1.0));
        }
        return;
    }
    let total = total as f32;
    for (i, &count) in counts.iter().enumerate() {
        if count > 0 {
            out.push((i as u8, count as f32 / total));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_shares_of_the_counts_and_one_signal_weighs_one() {
        let mut out = Vec::new();
        credit(&[0, 3, 0, 1], 1, 4, &mut out);
        assert_eq!(out, [(1, 0.75), (3, 0.25)]);
        assert!(mixed(&[0, 3, 0, 1], 1, 4));
        credit(&[0, 0, 5, 0], 2, 5, &mut out);
        assert_eq!(out, [(2, 1.0)]);
        assert!(!mixed(&[0, 0, 5, 0], 2, 5));
        credit(&[0; 4], NO_SIGNAL, 0, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn the_first_to_reach_a_count_keeps_it() {
        let mut counts = [0u32; 4];
        let mut shown = NO_SIGNAL;
        perceive(&mut counts, &mut shown, 2);
        assert_eq!(shown, 2);
        perceive(&mut counts, &mut shown, 1);
        assert_eq!(shown, 2, "1 only ties 2, which got there first");
        perceive(&mut counts, &mut shown, 1);
        assert_eq!(shown, 1);
        perceive(&mut counts, &mut shown, 2);
        assert_eq!(shown, 1, "2 ties again, 1 reached 2 first");
        perceive(&mut counts, &mut shown, 2);
        assert_eq!((shown, counts), (2, [0, 2, 3, 0]));
    }
}
