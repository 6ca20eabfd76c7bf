//! Records the git revision the processes were built from, for the handshake's build id.
use std::process::Command;

fn main() {
    let hash = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".to_string());
    // `--no-optional-locks`: a plain `git status` refreshes .git/index, which this script
    // watches, so every cargo invocation would rerun it and rebuild every crate above proto.
    let dirty = Command::new("git")
        .args([
            "--no-optional-locks",
            "status",
            "--porcelain",
            "--untracked-files=no",
        ])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| !o.stdout.is_empty())
        .unwrap_or(false);
    let id = if dirty { format!("{hash}-dirty") } else { hash };
    println!("cargo:rustc-env=CONTINUA_GIT_REVISION={id}");
    println!("cargo:rerun-if-changed=../.git/HEAD");
    println!("cargo:rerun-if-changed=../.git/index");
}
