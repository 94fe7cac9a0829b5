//! Records the git commit the binary is built from as `TICS_COMMIT`, for the `tics.commit`
//! provenance of every Parquet file (`analysis/README.md`, the files' metadata). Outside a git
//! checkout, or without git, the variable is simply not set and the metadata key is left out.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8(out.stdout).ok()?;
    let text = text.trim();
    (!text.is_empty()).then(|| text.to_string())
}

fn main() {
    if let Some(commit) = git(&["rev-parse", "HEAD"]) {
        println!("cargo:rustc-env=TICS_COMMIT={commit}");
    }
    // Rerun when HEAD moves: HEAD itself (a checkout), the branch it points at (a commit) and
    // packed-refs. In a worktree, HEAD lives in the worktree's git dir and the branch in the
    // common one.
    if let Some(dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        println!("cargo:rerun-if-changed={dir}/HEAD");
    }
    if let Some(common) = git(&["rev-parse", "--path-format=absolute", "--git-common-dir"]) {
        println!("cargo:rerun-if-changed={common}/packed-refs");
        if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo:rerun-if-changed={common}/{branch}");
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
}
