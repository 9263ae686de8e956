//! Utterances: printed by the caller's narration, and spoken through `espeak-ng` when asked for and
//! installed.

use std::path::PathBuf;
use std::process::{Command, Stdio};

/// Speaks utterances with `espeak-ng` if enabled and found on `PATH`; otherwise warns once.
#[derive(Debug, Default)]
pub struct Speaker {
    program: Option<PathBuf>,
    enabled: bool,
    warned: bool,
}

/// Looks `name` up on `PATH`.
pub fn find_on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

impl Speaker {
    /// A speaker; `enabled` is the `--speak` flag.
    pub fn new(enabled: bool) -> Speaker {
        Speaker {
            program: if enabled {
                find_on_path("espeak-ng")
            } else {
                None
            },
            enabled,
            warned: false,
        }
    }

    /// A silent speaker (experiments).
    pub fn silent() -> Speaker {
        Speaker::new(false)
    }

    /// Speaks `text` (blocking until espeak-ng is done, so speech does not overlap). Returns whether
    /// it was spoken. When speaking was requested but espeak-ng is missing or fails, prints one
    /// warning to stderr and continues silently.
    pub fn say(&mut self, text: &str) -> bool {
        if !self.enabled {
            return false;
        }
        let Some(p) = &self.program else {
            if !self.warned {
                eprintln!(
                    "warning: --speak given but espeak-ng is not on PATH; utterances are printed only"
                );
                self.warned = true;
            }
            return false;
        };
        let ok = Command::new(p)
            .arg(text)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !ok && !self.warned {
            eprintln!("warning: espeak-ng failed; utterances are printed only");
            self.warned = true;
        }
        ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silent_speaker_never_speaks() {
        let mut s = Speaker::silent();
        assert!(!s.say("hello"));
        assert!(find_on_path("definitely-not-a-program-xyz").is_none());
    }
}
