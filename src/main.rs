//! The `hfta` binary; all of it lives in `cli`.

mod cli;

fn main() -> std::process::ExitCode {
    quiet_wayland();
    match cli::run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hfta: error: {}", hfta::io::error_message(e.as_ref()));
            std::process::ExitCode::FAILURE
        }
    }
}

/// Mesa's Vulkan drivers load libwayland, which prints "error: XDG_RUNTIME_DIR is invalid or
/// not set in the environment." twice when the variable is missing (containers, services,
/// ssh): noise on every normal run without a desktop. hfta opens no Wayland window, so where
/// the variable is unset it points at a private, empty runtime directory (mode 0700, as the
/// XDG spec asks), where libwayland finds no compositor and says nothing. Called first, before
/// any thread exists.
fn quiet_wayland() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    let uid = std::fs::metadata("/proc/self").map_or(0, |m| m.uid());
    let dir = std::env::temp_dir().join(format!("hfta-runtime-{uid}"));
    // Ours only: a directory someone else made there is left alone.
    let ok = std::fs::create_dir_all(&dir).is_ok()
        && std::fs::symlink_metadata(&dir).is_ok_and(|m| m.is_dir() && m.uid() == uid)
        && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok();
    if ok {
        // SAFETY: main's first call; no other thread exists to read the environment.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    }
}
