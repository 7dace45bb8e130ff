//! Records the source revision the binary is built from (`git describe --always --dirty`), so
//! every run can say which build made its results; `unknown` outside a git checkout or without
//! git. Re-run when the checkout's HEAD, index or sources change, so `-dirty` stays true.
use std::path::Path;
use std::process::Command;

fn main() {
    for watched in [
        ".git/HEAD",
        ".git/index",
        ".git/refs",
        "src",
        "Cargo.toml",
        "Cargo.lock",
    ] {
        if Path::new(watched).exists() {
            println!("cargo:rerun-if-changed={watched}");
        }
    }
    println!("cargo:rerun-if-env-changed=PMSGP_REVISION");
    let revision = std::env::var("PMSGP_REVISION")
        .ok()
        .filter(|r| !r.trim().is_empty())
        .or_else(|| {
            let out = Command::new("git")
                .args(["describe", "--always", "--dirty", "--abbrev=12"])
                .output()
                .ok()?;
            let text = String::from_utf8(out.stdout).ok()?;
            (out.status.success() && !text.trim().is_empty()).then(|| text.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=PMSGP_REVISION={revision}");
}
