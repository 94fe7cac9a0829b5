//! Map files (SPEC §2.2) and task files (SPEC §10): the shell reads them, the core parses
//! their text ([`Config::build_domain`]).

use crate::config::{Config, DomainKind};
use crate::domain::Domain;
use crate::Error;

/// Builds `config`'s domain, reading its map file or task file if it has one.
///
/// A map given with a domain other than `maze` or `task` is not read: the core refuses the
/// combination, which is the message the user needs, whether the file exists or not.
pub fn load_domain(config: &Config) -> Result<Domain, Error> {
    let text = match (&config.map, config.domain) {
        (Some(path), DomainKind::Maze) => Some(super::input::read_text(path, "map file")?),
        (Some(path), DomainKind::Task) => Some(super::input::read_text(path, "task file")?),
        _ => None,
    };
    config.build_domain(text.as_deref())
}
