//! The `tics` binary: all of it is [`tics::shell::cli`].

fn main() -> std::process::ExitCode {
    tics::shell::cli::main()
}
