//! Maze navigation (SPEC §2.2): grid maps compiled to tables.
//!
//! `#` is a wall, `.` a free cell, `G` the goal. States are the free cells in reading order
//! (the goal included, though no step starts there); actions are North, East, South, West;
//! moving into a wall or off the grid stays put. Each step costs −0.01, reaching the goal
//! gives +1 and ends the episode. Episodes start in a uniformly drawn free non-goal cell.
//!
//! A map is identified by its parsed grid, not its file's bytes (SPEC §6): line endings (LF or
//! CRLF), spaces and tabs at the end of a line, and blank lines at the end of the file make no
//! difference. Its canonical text, the rows joined by `\n`, is what enters the random stream
//! ([`Domain::fingerprint`]) and what [`Domain::map_text`] gives back.

use super::{Criterion, Domain, Outcome};
use crate::Error;

pub const ACTIONS: [&str; 4] = ["North", "East", "South", "West"];

/// The project's standard map: 43 free cells, largest distance 24, 9 cells with more than one
/// optimal action.
pub const STANDARD: &str = "\
##########
#.#.##...#
#....#...#
#.##.#...#
#..#....##
#...#....#
#..#.###.#
##....#G.#
###.#..###
##########
";

/// The standard map with four cells walled up: 39 free cells, largest distance 24, one
/// optimal action in every cell.
pub const SIMPLIFIED: &str = "\
##########
#.#.###..#
#....#.#.#
#.##.#...#
#..#..#.##
##..#....#
#..#.###.#
##....#G.#
###.#..###
##########
";

/// What a maze's fingerprint starts with; the canonical grid text follows.
pub(super) const FINGERPRINT_PREFIX: &str = "maze/v1\n";

pub fn standard() -> Result<Domain, Error> {
    compile("maze", STANDARD)
}

pub fn simplified() -> Result<Domain, Error> {
    compile("maze-simplified", SIMPLIFIED)
}

/// Parses a user's map; `source_name` (usually the file's path) names it in errors.
pub fn parse(source_name: &str, text: &str) -> Result<Domain, Error> {
    compile(source_name, text)
}

/// A parsed grid: `cells[row][col]`, `true` where free.
struct Grid {
    free: Vec<Vec<bool>>,
    goal: (usize, usize),
    /// The rows as read, without line endings or trailing whitespace, joined by `\n`.
    canonical: String,
}

fn map_error(
    source_name: &str,
    place: Option<(usize, usize)>,
    message: impl Into<String>,
) -> Error {
    Error::Map {
        source_name: source_name.to_string(),
        at: place
            .map(|(row, col)| format!(", line {}, column {}", row + 1, col + 1))
            .unwrap_or_default(),
        message: message.into(),
    }
}

fn read_grid(source_name: &str, text: &str) -> Result<Grid, Error> {
    // `lines` splits at `\n` and drops a `\r` before it; what is left at a line's end (a lone
    // `\r`, spaces, tabs) is invisible in an editor, so it is not part of the grid either.
    let lines: Vec<&str> = text
        .lines()
        .map(|l| l.trim_end_matches([' ', '\t', '\r']))
        .collect();
    let used = lines
        .iter()
        .rposition(|l| !l.is_empty())
        .map_or(0, |last| last + 1);
    if used == 0 {
        return Err(map_error(
            source_name,
            None,
            "the map is empty; draw it with `#`, `.` and one `G`",
        ));
    }
    let width = lines[0].chars().count();
    let mut free = Vec::with_capacity(used);
    let mut goal = None;
    for (row, line) in lines[..used].iter().enumerate() {
        if line.is_empty() {
            return Err(map_error(
                source_name,
                Some((row, 0)),
                "an empty line inside the map; remove it (blank lines may only end the file)",
            ));
        }
        let mut cells = Vec::with_capacity(width);
        for (col, ch) in line.chars().enumerate() {
            match ch {
                '#' => cells.push(false),
                '.' => cells.push(true),
                'G' => {
                    if let Some((r, c)) = goal {
                        return Err(map_error(
                            source_name,
                            Some((row, col)),
                            format!("a second goal `G` (the first is at line {}, column {}); keep exactly one", r + 1, c + 1),
                        ));
                    }
                    goal = Some((row, col));
                    cells.push(true);
                }
                ' ' | '\t' => {
                    return Err(map_error(
                        source_name,
                        Some((row, col)),
                        "spaces inside a row are not allowed; use `.` for a free cell",
                    ))
                }
                other => {
                    return Err(map_error(
                        source_name,
                        Some((row, col)),
                        format!("unknown character {other:?}; use `#` for a wall, `.` for a free cell, `G` for the goal"),
                    ))
                }
            }
        }
        if cells.len() != width {
            return Err(map_error(
                source_name,
                Some((row, cells.len().min(width))),
                format!("this row has {} cells but the first has {width}; every row must be as long as the first", cells.len()),
            ));
        }
        free.push(cells);
    }
    let goal =
        goal.ok_or_else(|| map_error(source_name, None, "no goal: mark one free cell with `G`"))?;
    Ok(Grid {
        free,
        goal,
        canonical: lines[..used].join("\n"),
    })
}

fn compile(source_name: &str, text: &str) -> Result<Domain, Error> {
    let grid = read_grid(source_name, text)?;
    let rows = grid.free.len();
    let cols = grid.free[0].len();
    let mut index = vec![vec![u32::MAX; cols]; rows];
    let mut cells = Vec::new();
    for (r, row) in grid.free.iter().enumerate() {
        for (c, &is_free) in row.iter().enumerate() {
            if is_free {
                index[r][c] = cells.len() as u32;
                cells.push((r, c));
            }
        }
    }
    let goal = index[grid.goal.0][grid.goal.1];
    let n_states = cells.len();
    let mut next = Vec::with_capacity(n_states * 4);
    let mut reward = Vec::with_capacity(n_states * 4);
    let mut outcome = Vec::with_capacity(n_states * 4);
    for &(r, c) in &cells {
        for (dr, dc) in [(-1i64, 0i64), (0, 1), (1, 0), (0, -1)] {
            let (nr, nc) = (r as i64 + dr, c as i64 + dc);
            let inside = nr >= 0 && nc >= 0 && (nr as usize) < rows && (nc as usize) < cols;
            let to = if inside && grid.free[nr as usize][nc as usize] {
                index[nr as usize][nc as usize]
            } else {
                index[r][c]
            };
            next.push(to);
            if to == goal {
                reward.push(1.0);
                outcome.push(Outcome::Goal);
            } else {
                reward.push(-0.01);
                outcome.push(Outcome::Continue);
            }
        }
    }
    let starts: Vec<u32> = (0..n_states as u32).filter(|&s| s != goal).collect();
    if starts.is_empty() {
        return Err(map_error(
            source_name,
            None,
            "the goal is the only free cell; add free cells `.`",
        ));
    }
    let domain = Domain::from_tables(
        source_name.to_string(),
        &ACTIONS,
        next,
        reward,
        outcome,
        starts,
        Outcome::Goal,
        |horizon| {
            vec![Criterion {
                name: "horizon".to_string(),
                outcome: Outcome::Goal,
                max_steps: horizon,
                per_start: false,
            }]
        },
        format!("{FINGERPRINT_PREFIX}{}", grid.canonical),
    );
    if let Some(s) = domain
        .starts
        .iter()
        .find(|&&s| domain.distance[s as usize] == u32::MAX)
    {
        return Err(map_error(
            source_name,
            Some(cells[*s as usize]),
            "this free cell cannot reach the goal; wall it up with `#` or open a path",
        ));
    }
    Ok(domain)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn several_optimal(domain: &Domain) -> usize {
        domain
            .starts
            .iter()
            .filter(|&&s| domain.optimal_actions(s).len() > 1)
            .count()
    }

    #[test]
    fn standard_map_matches_the_spec() {
        let maze = standard().unwrap();
        assert_eq!(maze.n_states, 43);
        assert_eq!(maze.horizon(), 24);
        assert_eq!(several_optimal(&maze), 9);
        assert_eq!(maze.criteria[0].max_steps, 24);
    }

    #[test]
    fn simplified_map_has_one_optimal_action_everywhere() {
        let maze = simplified().unwrap();
        assert_eq!(maze.n_states, 39);
        assert_eq!(maze.horizon(), 24);
        assert_eq!(several_optimal(&maze), 0);
    }

    #[test]
    fn teacher_walks_to_the_goal_by_the_shortest_path() {
        for maze in [standard().unwrap(), simplified().unwrap()] {
            for &start in &maze.starts {
                let (mut s, mut steps) = (start, 0);
                loop {
                    let sa = s as usize * 4 + maze.teacher[s as usize] as usize;
                    steps += 1;
                    if maze.outcome[sa] == Outcome::Goal {
                        break;
                    }
                    s = maze.next[sa];
                }
                assert_eq!(steps, maze.distance[start as usize]);
            }
        }
    }

    #[test]
    fn teacher_takes_the_first_optimal_action_in_order() {
        let maze = standard().unwrap();
        for &s in &maze.starts {
            assert_eq!(maze.teacher[s as usize], maze.optimal_actions(s)[0]);
        }
    }

    #[test]
    fn the_optimal_bits_are_the_optimal_actions() {
        for maze in [standard().unwrap(), simplified().unwrap()] {
            for s in 0..maze.n_states as u32 {
                let bits = (0..4u8)
                    .filter(|&a| maze.optimal[s as usize] >> a & 1 == 1)
                    .collect::<Vec<_>>();
                let want = match maze.optimal_actions(s) {
                    none if none.is_empty() => vec![maze.teacher[s as usize]],
                    some => some,
                };
                assert_eq!(bits, want, "{} cell {s}", maze.name);
            }
        }
        let maze = standard().unwrap();
        let several = maze
            .starts
            .iter()
            .filter(|&&s| maze.optimal[s as usize].count_ones() > 1)
            .count();
        assert_eq!(
            several, 9,
            "SPEC §2.2: 9 cells with more than one optimal action"
        );
    }

    #[test]
    fn walls_and_borders_stop_moves() {
        let maze = parse("t", "G.\n").unwrap();
        // State 1 is the free cell right of the goal; North, East and South bump.
        assert_eq!(&maze.next[4..8], &[1, 1, 1, 0]);
        assert_eq!(maze.outcome[7], Outcome::Goal);
        assert_eq!(maze.reward[4], -0.01);
    }

    fn message(text: &str) -> String {
        parse("m.txt", text).unwrap_err().to_string()
    }

    #[test]
    fn bad_maps_are_refused_with_their_place() {
        let m = message("###\n#.#\n###\n");
        assert!(m.contains("no goal"), "{m}");
        let m = message("#G#\n#.G\n");
        assert!(
            m.contains("line 2, column 3") && m.contains("second goal"),
            "{m}"
        );
        let m = message("#G.#\n#..\n");
        assert!(
            m.contains("line 2") && m.contains("as long as the first"),
            "{m}"
        );
        let m = message("#G.#\n#.x#\n");
        assert!(
            m.contains("line 2, column 3") && m.contains("unknown character"),
            "{m}"
        );
        let m = message("#G#.\n####\n");
        assert!(
            m.contains("line 1, column 4") && m.contains("cannot reach the goal"),
            "{m}"
        );
        let m = message("\n\n");
        assert!(m.contains("empty"), "{m}");
        assert!(m.starts_with("map m.txt"), "{m}");
    }

    #[test]
    fn spaces_and_blank_lines_inside_the_map_are_refused_with_their_place() {
        let m = message("#G.#\n#. #\n");
        assert!(
            m.contains("line 2, column 3") && m.contains("spaces inside a row are not allowed"),
            "{m}"
        );
        let m = message("\t#G.#\n");
        assert!(m.contains("line 1, column 1") && m.contains("`.`"), "{m}");
        let m = message("#G.#\n\n#..#\n");
        assert!(
            m.contains("line 2, column 1") && m.contains("empty line"),
            "{m}"
        );
    }

    #[test]
    fn line_endings_and_trailing_whitespace_do_not_change_the_map() {
        let plain = parse("plain", STANDARD).unwrap();
        let crlf = STANDARD.replace('\n', "\r\n");
        let spaced = STANDARD.replace('\n', " \t \n");
        let unterminated = STANDARD.trim_end().to_string();
        let padded = format!("{STANDARD}\n  \n\r\n");
        for text in [crlf, spaced, unterminated, padded] {
            let other = parse("other", &text).unwrap();
            assert_eq!(other.fingerprint(), plain.fingerprint(), "{text:?}");
            assert_eq!(other.next, plain.next);
            assert_eq!(other.starts, plain.starts);
            assert_eq!(other.teacher, plain.teacher);
        }
        let walled = parse("walled", &STANDARD.replacen("#.#.", "###.", 1)).unwrap();
        assert_ne!(walled.fingerprint(), plain.fingerprint());
    }

    #[test]
    fn the_shipped_maps_keep_their_fingerprint() {
        // The fingerprint was `maze/v1\n` and the file's text without its final newline; the
        // shipped maps are already canonical, so their random streams are unchanged.
        for (text, maze) in [(STANDARD, standard()), (SIMPLIFIED, simplified())] {
            let maze = maze.unwrap();
            assert_eq!(maze.fingerprint(), format!("maze/v1\n{}", text.trim_end()));
            assert_eq!(maze.map_text(), Some(text.trim_end()));
        }
        assert_eq!(crate::domain::sorting::build().map_text(), None);
    }
}
