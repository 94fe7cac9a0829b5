//! Which part of a sweep's grid one `tics sweep` process runs: a shard of whole
//! configurations (`--shard K/N`), listed configurations and a range of their sessions
//! (`--configs`, `--session-range`), or a plan's units (`--plan`). A session's results depend
//! only on the seed, its configuration and its index (SPEC §6), never on which process ran
//! it, so any selection that covers the grid gives the same results as one run of the whole.

use std::fmt;
use std::str::FromStr;

use super::{Point, Sweep};
use crate::engine::SessionRange;
use crate::Error;

impl Sweep {
    /// The units of work `selection` asks for, in grid order (a plan's in its order);
    /// checked against the grid: an index beyond it or a session range beyond a
    /// configuration's sessions is an input error.
    pub fn units(&self, selection: &Selection) -> Result<Vec<Unit>, Error> {
        let whole = |p: &Point| Unit {
            config_index: p.config_index,
            part: None,
        };
        match selection {
            Selection::Shard(shard) => Ok(self.shard(*shard).map(whole).collect()),
            Selection::Configs { configs, range } => {
                let n = self.points.len() as u32;
                if let Some(beyond) = configs.largest().filter(|&i| i >= n) {
                    return Err(Error::param(
                        "configs",
                        format!(
                            "configuration {beyond} is beyond the sweep, which has {n} configurations (indices 0 to {})",
                            n.saturating_sub(1)
                        ),
                    ));
                }
                let mut units = Vec::new();
                for point in self
                    .points
                    .iter()
                    .filter(|p| configs.contains(p.config_index))
                {
                    if let Some(r) = range {
                        check_range(*r, point)?;
                    }
                    units.push(Unit {
                        config_index: point.config_index,
                        part: *range,
                    });
                }
                Ok(units)
            }
            Selection::Units(units) => {
                for unit in units {
                    let point = self.points.get(unit.config_index as usize).ok_or_else(|| {
                        Error::param(
                            "plan",
                            format!(
                                "unit of configuration {} is beyond the sweep's {} configurations; make a new plan with --plan-out",
                                unit.config_index,
                                self.points.len()
                            ),
                        )
                    })?;
                    if let Some(r) = unit.part {
                        check_range(r, point)?;
                    }
                }
                Ok(units.clone())
            }
        }
    }

    /// The points that belong to `shard`, in grid order.
    pub fn shard(&self, shard: Shard) -> impl Iterator<Item = &Point> + '_ {
        self.points
            .iter()
            .filter(move |p| shard.contains(p.config_index))
    }
}

/// `--shard K/N`: point `i` belongs to shard `K` (1-based) iff `i % N == K − 1`, so `N`
/// machines given `1/N` … `N/N` cover the grid exactly once, with each shard's work spread
/// over every experiment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// `K`, from 1 to `count`.
    pub index: u32,
    /// `N`, at least 1.
    pub count: u32,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    pub fn contains(self, config_index: u32) -> bool {
        config_index % self.count == self.index - 1
    }
}

impl FromStr for Shard {
    type Err = Error;

    fn from_str(text: &str) -> Result<Shard, Error> {
        let bad = || {
            Error::param(
                "shard",
                format!("`{text}` is not K/N with 1 ≤ K ≤ N, e.g. `--shard 2/4`"),
            )
        };
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let index: u32 = k.trim().parse().map_err(|_| bad())?;
        let count: u32 = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// `--configs LIST`: configuration indices (`config_index`) and inclusive ranges, comma
/// separated: `3,7-9` is 3, 7, 8 and 9, inclusive like Slurm's `--array`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigList {
    /// Inclusive `(first, last)` pairs, as written.
    ranges: Vec<(u32, u32)>,
}

impl ConfigList {
    pub fn contains(&self, config_index: u32) -> bool {
        self.ranges
            .iter()
            .any(|&(a, b)| (a..=b).contains(&config_index))
    }

    /// The largest index listed, found without walking the ranges.
    pub fn largest(&self) -> Option<u32> {
        self.ranges.iter().map(|&(_, b)| b).max()
    }
}

impl FromStr for ConfigList {
    type Err = Error;

    fn from_str(text: &str) -> Result<ConfigList, Error> {
        let bad = |what: &str| {
            Error::param(
                "configs",
                format!("`{what}` in `{text}` is not an index or a range A-B with A ≤ B; write e.g. `--configs 3,7-9`"),
            )
        };
        let mut ranges = Vec::new();
        for item in text.split(',') {
            let item = item.trim();
            let (a, b) = item.split_once('-').unwrap_or((item, item));
            let a: u32 = a.trim().parse().map_err(|_| bad(item))?;
            let b: u32 = b.trim().parse().map_err(|_| bad(item))?;
            if a > b {
                return Err(bad(item));
            }
            ranges.push((a, b));
        }
        Ok(ConfigList { ranges })
    }
}

/// `--session-range A..B`: sessions `A` to `B − 1` (0-based, half-open).
pub fn parse_session_range(text: &str) -> Result<SessionRange, Error> {
    let bad = || {
        Error::param(
            "session-range",
            format!("`{text}` is not A..B with A < B (0-based, B excluded); write e.g. `--session-range 0..250`"),
        )
    };
    let (a, b) = text.split_once("..").ok_or_else(bad)?;
    let range = SessionRange {
        start: a.trim().parse().map_err(|_| bad())?,
        end: b.trim().parse().map_err(|_| bad())?,
    };
    if range.is_empty() {
        return Err(bad());
    }
    Ok(range)
}

/// Refuses a range beyond `point`'s sessions.
fn check_range(range: SessionRange, point: &Point) -> Result<(), Error> {
    if range.end > point.config.sessions {
        return Err(Error::param(
            "session-range",
            format!(
                "{range} goes beyond configuration {}'s {} sessions; give B ≤ {}",
                point.config_index, point.config.sessions, point.config.sessions
            ),
        ));
    }
    Ok(())
}

/// What one `tics sweep` process runs of its sweep.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Selection {
    /// `--shard K/N` (the whole grid being `1/1`): whole configurations `i % N == K − 1`.
    Shard(Shard),
    /// `--configs LIST`, all sessions or `--session-range A..B` of each.
    Configs {
        configs: ConfigList,
        range: Option<SessionRange>,
    },
    /// The units a plan gives one worker (`--shard K/N --plan FILE`).
    Units(Vec<Unit>),
}

impl Selection {
    /// The whole grid.
    pub const ALL: Selection = Selection::Shard(Shard::ALL);

    /// Whether files named for `config_index` are this selection's to look after: a
    /// process moves aside only files of its own configurations, so processes sharing a
    /// directory never move each other's.
    pub fn covers(&self, config_index: u32) -> bool {
        match self {
            Selection::Shard(shard) => shard.contains(config_index),
            Selection::Configs { configs, .. } => configs.contains(config_index),
            Selection::Units(units) => units.iter().any(|u| u.config_index == config_index),
        }
    }
}

impl fmt::Display for Selection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Selection::Shard(shard) => write!(f, "shard {shard}"),
            Selection::Configs { configs, range } => {
                let list: Vec<String> = configs
                    .ranges
                    .iter()
                    .map(|&(a, b)| {
                        if a == b {
                            a.to_string()
                        } else {
                            format!("{a}-{b}")
                        }
                    })
                    .collect();
                write!(f, "configurations {}", list.join(","))?;
                match range {
                    Some(r) => write!(f, ", sessions {r}"),
                    None => Ok(()),
                }
            }
            Selection::Units(units) => write!(f, "{} units of the plan", units.len()),
        }
    }
}

/// One unit of work: a configuration, or a part of its sessions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Unit {
    pub config_index: u32,
    /// `None`: every session, published as whole files.
    pub part: Option<SessionRange>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse() {
        assert_eq!(
            "2/4".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 4 }
        );
        for bad in ["0/4", "5/4", "1", "a/b", "1/0", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn config_lists_take_indices_and_inclusive_ranges() {
        let list: ConfigList = "3,7-9, 12".parse().unwrap();
        let listed: Vec<u32> = (0..20).filter(|&i| list.contains(i)).collect();
        assert_eq!(listed, vec![3, 7, 8, 9, 12]);
        assert_eq!(list.largest(), Some(12));
        assert_eq!(
            "0-4294967295".parse::<ConfigList>().unwrap().largest(),
            Some(u32::MAX)
        );
        for bad in ["", "a", "3,", "9-7", "-2", "1-", "1..3", "4294967296"] {
            assert!(bad.parse::<ConfigList>().is_err(), "{bad}");
        }
    }

    #[test]
    fn session_ranges_are_half_open_and_not_empty() {
        assert_eq!(
            parse_session_range("250..500").unwrap(),
            SessionRange {
                start: 250,
                end: 500
            }
        );
        for bad in ["3..3", "5..2", "0-10", "..10", "a..b", "1..2..3"] {
            assert!(parse_session_range(bad).is_err(), "{bad}");
        }
    }
}
