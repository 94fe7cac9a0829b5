//! The study's robot experiment (SPEC §8) compiled to tables: object sorting with the
//! robot's camera.
//!
//! # The task
//! SPEC §2.1's sorting task, with three differences.
//!
//! * **A ninth action, `TakePicture`** (index 8, after sorting's eight in SPEC order). The
//!   object on the table is hidden from the learner until the robot takes its picture: the
//!   action sets *pictured*, and does nothing else (it costs a step, −0.1, like any step).
//! * **Six objects**, three of each type, one of each colour per type:
//!   Plain-Red-Large, Plain-Green-Small, Plain-Blue-Large, Pattern-Red-Small,
//!   Pattern-Green-Large, Pattern-Blue-Small (SPEC §2.1's first three Plain and first three
//!   Pattern objects: every descriptor distinct, even in the large view).
//! * **Presentations, not draws.** A session presents each object twice (`small`) or three
//!   times (`large`) — 12 or 18 episodes — in an order drawn per session: a uniform shuffle
//!   of the multiset (Fisher–Yates, from the session's variants stream,
//!   [`crate::rng::Stream::variants`], after the teacher's draws), where the study used four
//!   fixed orders. Each presentation is one episode that starts with the left hand over
//!   `z3`, the right hand over `z1`, the object on `z2` and not pictured, and ends when the
//!   object is placed on `z1` or `z3` (success or failure as in sorting, ±1) or is cut at
//!   `max_steps`. The session ends after the last presentation, converged or not: the
//!   domain fixes `episodes` ([`Domain::presentations`], [`crate::config`]).
//!
//! # States
//! The environment state is `(left hand, right hand, object location, object, pictured)`,
//! indexed `(((left·2 + right)·6 + location)·6 + object)·2 + pictured`: 288 states. The sixth
//! location, after sorting's five, is **gone**: the object is off the table, where a placed
//! object is — the successor of a terminal placement. No action is taken there (the episode
//! has ended); in the tables every action leaves it as it is.
//!
//! The learner sees a projection ([`Domain::learner_state`]): the hands and the location as
//! they are, and a *view* of the object's descriptor, `Unknown` until pictured.
//! * `small`: the view is the type ∈ {Plain, Pattern, Unknown}; `(hands·6 + location)·3 +
//!   view`, 4 × 6 × 3 = 72 learner states.
//! * `large`: the view is type × colour ∈ {Red, Green, Blue, Unknown} × size ∈ {Large,
//!   Small, Unknown}, each with Unknown; `(hands·6 + location)·36 + (type·4 + colour)·3 +
//!   size`, 4 × 6 × 36 = 864 learner states.
//!
//! # The teacher
//! The study's teacher takes the picture first, then sorts in four steps. That is SPEC
//! §2.3's breadth-first search over the tables with one rule: in an unpictured state only
//! `TakePicture` is admitted ([`Domain::restrict_teacher`]). So in every unpictured state
//! `TakePicture` is the one optimal action, and an optimal presentation takes 5 steps.
//!
//! **Undesired states** ([`Domain::undesired`]): the object held in the wrong hand — Plain
//! in the left (which sorts onto `z3`, Pattern's zone), Pattern in the right — or held while
//! unpictured.
//!
//! **Criteria**: sorting's, shifted by the picture step: `robot5`, success in at most 5
//! steps (the optimal presentation), and `robot6`, in at most 6.
//!
//! ```
//! use tics_core::{config::Representation, domain::robot};
//! let small = robot::build(Representation::Small);
//! assert_eq!((small.n_states, small.n_learner_states, small.n_actions), (288, 72, 9));
//! assert_eq!(robot::build(Representation::Large).n_learner_states, 864);
//! assert_eq!(small.horizon(), 5);
//! ```

use super::sorting::{self, Location};
use super::{Criterion, Domain, Outcome};
use crate::config::Representation;

pub const ACTIONS: [&str; 9] = [
    "LeftMoveLeft",
    "LeftMoveRight",
    "LeftPick",
    "LeftPlace",
    "RightMoveLeft",
    "RightMoveRight",
    "RightPick",
    "RightPlace",
    "TakePicture",
];

/// The index of `TakePicture`.
pub const TAKE_PICTURE: usize = 8;

/// The six objects as `(pattern, colour, small)`, as [`sorting::OBJECTS`] writes them.
pub const OBJECTS: [(bool, u8, bool); 6] = [
    (false, 0, false),
    (false, 1, true),
    (false, 2, false),
    (true, 0, true),
    (true, 1, false),
    (true, 2, true),
];

/// Where the object is: sorting's five locations, then off the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    On(Location),
    Gone,
}

const PLACES: [Place; 6] = [
    Place::On(Location::Z1),
    Place::On(Location::Z2),
    Place::On(Location::Z3),
    Place::On(Location::InLeft),
    Place::On(Location::InRight),
    Place::Gone,
];

pub const N_STATES: usize = 4 * 6 * 6 * 2;

/// A decoded environment state. `left_at_z2 == false` means the left hand is over `z3`;
/// `right_at_z2 == false` means the right hand is over `z1`; `object` indexes [`OBJECTS`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct State {
    pub left_at_z2: bool,
    pub right_at_z2: bool,
    pub place: Place,
    pub object: u8,
    pub pictured: bool,
}

impl State {
    fn hands(self) -> usize {
        usize::from(self.left_at_z2) * 2 + usize::from(self.right_at_z2)
    }

    fn place_index(self) -> usize {
        PLACES.iter().position(|&p| p == self.place).unwrap_or(0)
    }

    pub fn index(self) -> u32 {
        let at = self.hands() * 6 + self.place_index();
        ((at * 6 + usize::from(self.object)) * 2 + usize::from(self.pictured)) as u32
    }

    pub fn from_index(index: u32) -> State {
        let index = index as usize;
        let hands = index / 72;
        State {
            left_at_z2: hands / 2 == 1,
            right_at_z2: hands % 2 == 1,
            place: PLACES[(index / 12) % 6],
            object: ((index / 2) % 6) as u8,
            pictured: index % 2 == 1,
        }
    }

    pub fn is_pattern(self) -> bool {
        OBJECTS[usize::from(self.object)].0
    }

    pub fn is_held(self) -> bool {
        matches!(
            self.place,
            Place::On(Location::InLeft) | Place::On(Location::InRight)
        )
    }

    /// The study's undesired states: held in the wrong hand, or held unpictured.
    pub fn is_undesired(self) -> bool {
        match self.place {
            Place::On(Location::InLeft) => !self.pictured || !self.is_pattern(),
            Place::On(Location::InRight) => !self.pictured || self.is_pattern(),
            _ => false,
        }
    }

    /// The learner's view of the object: `(type, colour, size)` with `None` for Unknown.
    pub fn view(self) -> (Option<bool>, Option<u8>, Option<bool>) {
        if !self.pictured {
            return (None, None, None);
        }
        let (pattern, colour, small) = OBJECTS[usize::from(self.object)];
        (Some(pattern), Some(colour), Some(small))
    }

    /// The learner state this state shows under `representation`.
    pub fn learner_state(self, representation: Representation) -> u32 {
        let (pattern, colour, small) = self.view();
        let kind = pattern.map_or(2, usize::from);
        let view = match representation {
            Representation::Small => kind,
            Representation::Large => {
                let colour = colour.map_or(3, usize::from);
                let size = small.map_or(2, usize::from);
                (kind * 4 + colour) * 3 + size
            }
        };
        let at = self.hands() * 6 + self.place_index();
        (at * views(representation) + view) as u32
    }

    /// The same hands and object as a sorting state (the object's descriptor in full); `None`
    /// when the object is gone.
    fn as_sorting(self) -> Option<sorting::State> {
        let Place::On(location) = self.place else {
            return None;
        };
        let (pattern, colour, small) = OBJECTS[usize::from(self.object)];
        Some(sorting::State {
            left_at_z2: self.left_at_z2,
            right_at_z2: self.right_at_z2,
            location,
            descriptor: sorting::descriptor(pattern, colour, small),
        })
    }
}

/// The descriptor views of a representation: 3 (small) or 36 (large).
fn views(representation: Representation) -> usize {
    match representation {
        Representation::Small => 3,
        Representation::Large => 3 * 4 * 3,
    }
}

/// Presentations of each object per session: 2 (small) or 3 (large), as in the study.
pub fn presentations(representation: Representation) -> u32 {
    match representation {
        Representation::Small => 2,
        Representation::Large => 3,
    }
}

/// The episodes of a session: each object presented [`presentations`] times.
pub fn episodes(representation: Representation) -> u32 {
    presentations(representation) * OBJECTS.len() as u32
}

/// The state a presentation of `object` starts in.
pub fn start_state(object: u8) -> State {
    State {
        left_at_z2: false,
        right_at_z2: false,
        place: Place::On(Location::Z2),
        object,
        pictured: false,
    }
}

/// One step of the task: the next state and how the step ended. A placement that ends the
/// episode leaves the object gone.
pub fn transition(state: State, action: usize) -> (State, Outcome) {
    let Some(on_table) = state.as_sorting() else {
        return (state, Outcome::Continue);
    };
    if action == TAKE_PICTURE {
        return (
            State {
                pictured: true,
                ..state
            },
            Outcome::Continue,
        );
    }
    let (to, outcome) = sorting::transition(on_table, action);
    let place = if outcome.is_terminal() {
        Place::Gone
    } else {
        Place::On(to.location)
    };
    let next = State {
        left_at_z2: to.left_at_z2,
        right_at_z2: to.right_at_z2,
        place,
        ..state
    };
    (next, outcome)
}

/// Compiles the robot task to tables for `representation`.
pub fn build(representation: Representation) -> Domain {
    let mut next = Vec::with_capacity(N_STATES * ACTIONS.len());
    let mut reward = Vec::with_capacity(N_STATES * ACTIONS.len());
    let mut outcome = Vec::with_capacity(N_STATES * ACTIONS.len());
    for s in 0..N_STATES as u32 {
        for a in 0..ACTIONS.len() {
            let (to, result) = transition(State::from_index(s), a);
            next.push(to.index());
            outcome.push(result);
            reward.push(match result {
                Outcome::Success => 1.0,
                Outcome::Failure => -1.0,
                _ => -0.1,
            });
        }
    }
    let starts = (0..OBJECTS.len() as u8)
        .map(|o| start_state(o).index())
        .collect();
    let mut domain = Domain::from_tables(
        "robot-sorting".to_string(),
        &ACTIONS,
        next,
        reward,
        outcome,
        starts,
        Outcome::Success,
        |_| {
            vec![
                Criterion {
                    name: "robot5".to_string(),
                    outcome: Outcome::Success,
                    max_steps: 5,
                    per_start: false,
                },
                Criterion {
                    name: "robot6".to_string(),
                    outcome: Outcome::Success,
                    max_steps: 6,
                    per_start: false,
                },
            ]
        },
        format!("robot-sorting/{representation}/v1"),
    );
    let n_actions = ACTIONS.len();
    domain.restrict_teacher(|sa| {
        State::from_index((sa / n_actions) as u32).pictured || sa % n_actions == TAKE_PICTURE
    });
    let states = (0..N_STATES as u32).map(State::from_index);
    domain.learner_state = states
        .clone()
        .map(|s| s.learner_state(representation))
        .collect();
    domain.n_learner_states = 4 * PLACES.len() * views(representation);
    domain.undesired = states.map(State::is_undesired).collect();
    domain.presentations = presentations(representation);
    domain
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indexing_round_trips() {
        for s in 0..N_STATES as u32 {
            assert_eq!(State::from_index(s).index(), s);
        }
    }

    #[test]
    fn a_terminal_placement_leaves_the_object_gone_and_gone_is_inert() {
        let held = State {
            place: Place::On(Location::InRight),
            pictured: true,
            ..start_state(0)
        };
        let (after, outcome) = transition(held, 7);
        assert_eq!((after.place, outcome), (Place::Gone, Outcome::Success));
        for a in 0..ACTIONS.len() {
            assert_eq!(transition(after, a), (after, Outcome::Continue));
        }
        // The picture changes nothing but `pictured`, even in a hand.
        let (pictured, _) = transition(
            State {
                pictured: false,
                ..held
            },
            TAKE_PICTURE,
        );
        assert_eq!(pictured, held);
    }

    #[test]
    fn undesired_states_are_the_wrong_hand_or_an_unpictured_hold() {
        let domain = build(Representation::Small);
        let undesired: Vec<State> = (0..N_STATES as u32)
            .filter(|&s| domain.undesired[s as usize])
            .map(State::from_index)
            .collect();
        // Per object and hand position: both hands unpictured, and the wrong hand pictured.
        assert_eq!(undesired.len(), 6 * 4 * 3);
        assert!(undesired.iter().all(|s| s.is_held()));
    }
}
