//! Progress bars on stderr: shown only on a terminal, and only once a run has lasted a
//! second, so short runs and scripts see nothing.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar counting session-steps towards `total`, or a hidden one off a terminal.
pub fn session_steps(total: u64) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {percent}% {msg} ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let shown = bar.clone();
    std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs(1));
        if !shown.is_finished() {
            shown.set_draw_target(ProgressDrawTarget::stderr());
        }
    });
    bar
}

/// A bar counting a sweep's configurations, or a hidden one off a terminal. The message
/// carries the simulation speed; the ETA is indicatif's, from configurations per second.
pub fn configurations(total: u64) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} configurations, {msg} ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar
}

/// Writes a line on stderr, like `eprintln!`, but never panics: a closed or full stderr (`tics
/// sweep … |& head -1`, `2>/dev/full`) must not stop the work or change the exit status, so
/// a line that cannot be written is dropped.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::shell::cli::progress::say_line(format_args!($($arg)*))
    };
}
pub(crate) use say;

/// [`say!`]'s writer.
pub fn say_line(line: std::fmt::Arguments) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr().lock(), "{line}");
}
