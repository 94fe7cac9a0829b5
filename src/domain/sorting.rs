//! The object-sorting task (SPEC §2.1) compiled to tables.
//!
//! State `(left hand, right hand, object location, descriptor)` is indexed densely as
//! `((left·2 + right)·5 + location)·12 + descriptor`, 240 states, with
//! `descriptor = (type·3 + colour)·2 + size`. Plain objects belong on `z1` (right hand),
//! Pattern objects on `z3` (left hand).

use super::{Criterion, Domain, Outcome};

pub const ACTIONS: [&str; 8] = [
    "LeftMoveLeft",
    "LeftMoveRight",
    "LeftPick",
    "LeftPlace",
    "RightMoveLeft",
    "RightMoveRight",
    "RightPick",
    "RightPlace",
];

/// Where the object is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Location {
    Z1,
    Z2,
    Z3,
    InLeft,
    InRight,
}

const LOCATIONS: [Location; 5] = [
    Location::Z1,
    Location::Z2,
    Location::Z3,
    Location::InLeft,
    Location::InRight,
];

/// The study's eight objects as `(pattern, colour, small)`: colour 0 red, 1 green, 2 blue.
pub const OBJECTS: [(bool, u8, bool); 8] = [
    (false, 0, false),
    (false, 1, true),
    (false, 2, false),
    (false, 2, true),
    (true, 0, true),
    (true, 1, false),
    (true, 2, true),
    (true, 0, false),
];

pub const N_STATES: usize = 2 * 2 * 5 * 12;

/// A decoded sorting state. `left_at_z2 == false` means the left hand is over `z3`;
/// `right_at_z2 == false` means the right hand is over `z1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct State {
    pub left_at_z2: bool,
    pub right_at_z2: bool,
    pub location: Location,
    pub descriptor: u8,
}

impl State {
    pub fn index(self) -> u32 {
        let hands = usize::from(self.left_at_z2) * 2 + usize::from(self.right_at_z2);
        let location = LOCATIONS
            .iter()
            .position(|&l| l == self.location)
            .unwrap_or(0);
        ((hands * 5 + location) * 12 + usize::from(self.descriptor)) as u32
    }

    pub fn from_index(index: u32) -> State {
        let index = index as usize;
        let descriptor = (index % 12) as u8;
        let location = LOCATIONS[(index / 12) % 5];
        let hands = index / 60;
        State {
            left_at_z2: hands / 2 == 1,
            right_at_z2: hands % 2 == 1,
            location,
            descriptor,
        }
    }

    fn is_pattern(self) -> bool {
        self.descriptor >= 6
    }
}

/// The descriptor index of an object.
pub fn descriptor(pattern: bool, colour: u8, small: bool) -> u8 {
    (u8::from(pattern) * 3 + colour) * 2 + u8::from(small)
}

/// The state an episode starts in with this object on `z2`.
pub fn start_state(object: (bool, u8, bool)) -> State {
    State {
        left_at_z2: false,
        right_at_z2: false,
        location: Location::Z2,
        descriptor: descriptor(object.0, object.1, object.2),
    }
}

/// One step of the task: the next state and how the step ended.
pub fn transition(state: State, action: usize) -> (State, Outcome) {
    let mut next = state;
    let left_zone = if state.left_at_z2 {
        Location::Z2
    } else {
        Location::Z3
    };
    let right_zone = if state.right_at_z2 {
        Location::Z2
    } else {
        Location::Z1
    };
    let place = |zone: Location| -> (Location, Outcome) {
        match (zone, state.is_pattern()) {
            (Location::Z1, false) | (Location::Z3, true) => (zone, Outcome::Success),
            (Location::Z1, true) | (Location::Z3, false) => (zone, Outcome::Failure),
            _ => (zone, Outcome::Continue),
        }
    };
    let mut outcome = Outcome::Continue;
    match action {
        0 => next.left_at_z2 = true,
        1 => next.left_at_z2 = false,
        2 if state.location == left_zone => next.location = Location::InLeft,
        3 if state.location == Location::InLeft => {
            (next.location, outcome) = place(left_zone);
        }
        4 => next.right_at_z2 = false,
        5 => next.right_at_z2 = true,
        6 if state.location == right_zone => next.location = Location::InRight,
        7 if state.location == Location::InRight => {
            (next.location, outcome) = place(right_zone);
        }
        _ => {}
    }
    (next, outcome)
}

/// Compiles the sorting task to tables.
pub fn build() -> Domain {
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
    let starts = OBJECTS.iter().map(|&o| start_state(o).index()).collect();
    Domain::from_tables(
        "sorting".to_string(),
        &ACTIONS,
        next,
        reward,
        outcome,
        starts,
        Outcome::Success,
        |_| {
            vec![
                Criterion {
                    name: "sort4".to_string(),
                    outcome: Outcome::Success,
                    max_steps: 4,
                    per_start: false,
                },
                Criterion {
                    name: "sort5".to_string(),
                    outcome: Outcome::Success,
                    max_steps: 5,
                    per_start: false,
                },
            ]
        },
        "sorting/v1".to_string(),
    )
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
    fn teacher_sorts_every_object_in_four_steps() {
        let domain = build();
        for &object in &OBJECTS {
            let mut s = start_state(object).index();
            let mut steps = 0;
            loop {
                let a = domain.teacher[s as usize] as usize;
                let sa = s as usize * 8 + a;
                steps += 1;
                assert!(steps <= 4, "object {object:?} takes more than 4 steps");
                if domain.outcome[sa] != Outcome::Continue {
                    assert_eq!(domain.outcome[sa], Outcome::Success);
                    assert_eq!(domain.reward[sa], 1.0);
                    break;
                }
                assert_eq!(domain.reward[sa], -0.1);
                s = domain.next[sa];
            }
            assert_eq!(steps, 4);
            // Plain objects go right, Pattern objects go left.
            let first = domain.teacher[start_state(object).index() as usize];
            assert_eq!(first, if object.0 { 0 } else { 5 });
        }
    }

    #[test]
    fn every_wrong_placement_fails_with_minus_one() {
        let domain = build();
        for &object in &OBJECTS {
            let d = descriptor(object.0, object.1, object.2);
            // Left hand at z3 holding the object, right hand at z1 holding it.
            let left = State {
                left_at_z2: false,
                right_at_z2: false,
                location: Location::InLeft,
                descriptor: d,
            };
            let right = State {
                left_at_z2: false,
                right_at_z2: false,
                location: Location::InRight,
                descriptor: d,
            };
            let (on_z3, on_z1) = (
                left.index() as usize * 8 + 3,
                right.index() as usize * 8 + 7,
            );
            let (wrong, right_place) = if object.0 {
                (on_z1, on_z3)
            } else {
                (on_z3, on_z1)
            };
            assert_eq!(domain.outcome[wrong], Outcome::Failure);
            assert_eq!(domain.reward[wrong], -1.0);
            assert_eq!(domain.outcome[right_place], Outcome::Success);
        }
    }

    #[test]
    fn placing_on_z2_continues_and_idle_actions_do_nothing() {
        let d = descriptor(false, 0, false);
        let held = State {
            left_at_z2: true,
            right_at_z2: false,
            location: Location::InLeft,
            descriptor: d,
        };
        let (after, outcome) = transition(held, 3);
        assert_eq!((after.location, outcome), (Location::Z2, Outcome::Continue));
        let start = start_state(OBJECTS[0]);
        // Left hand over z3 cannot pick the object on z2; moving right is off its range.
        assert_eq!(transition(start, 2).0, start);
        assert_eq!(transition(start, 1).0, start);
        assert_eq!(transition(start, 3).0, start);
        // A hand carries the object it holds.
        let (carried, _) = transition(held, 1);
        assert_eq!(
            (carried.left_at_z2, carried.location),
            (false, Location::InLeft)
        );
    }
}
