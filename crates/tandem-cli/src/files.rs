//! Files and limits shared by the commands `learn`, `reproduce`, `run` and `experiment`: input size
//! limits that name the flag raising them, outputs written with `tandem_motion::io::write_file`
//! (no clobber without `--force`; atomic only for regular files; devices and FIFOs written in
//! place), the primitives cache moved aside when it is empty or truncated, checked stdout.
//!
//! Exit codes, the same for every command: 0 success; 1 the run's own verdict (an episode not
//! fitted, a failed experiment check); 2 bad input, a refused file, a write error or an input
//! above a limit; 3 a computation that did not reach its tolerance (EM at `--max-iter`, a planner
//! stopped by a limit: states, memory, seconds, trials, sweeps); 4 a planner iteration that
//! diverges (no finite value exists).

use anyhow::{Context as _, Result, bail};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use tandem_motion::MotionError;

/// Default of `--max-input-bytes`.
pub const DEFAULT_MAX_INPUT_BYTES: u64 = tandem_motion::io::DEFAULT_MAX_INPUT_BYTES;

/// Exit code: the run's own verdict was negative (see the module doc).
pub const EXIT_VERDICT: u8 = 1;
/// Exit code: bad input, a refused file, a write error, an input above a limit.
pub const EXIT_INPUT: u8 = 2;
/// Exit code of a result that did not reach its tolerance (see the module doc).
pub const EXIT_NOT_CONVERGED: u8 = 3;
/// Exit code: the iteration diverges (no finite value to report).
pub const EXIT_DIVERGED: u8 = 4;

/// Default of `--max-episodes` (`run`, `experiment`).
pub const DEFAULT_MAX_EPISODES: usize = 10_000;

/// Adds to an input-size error the flag that raises the limit.
pub fn hint_limit(e: MotionError) -> anyhow::Error {
    if matches!(e, MotionError::InputTooLarge { .. }) {
        anyhow::anyhow!("{e}; raise it with --max-input-bytes N")
    } else {
        anyhow::Error::new(e)
    }
}

/// Checks a file that another crate will read (`--models`): if it exists it must be a regular
/// file (or a link to one) of at most `limit` bytes, so that `/dev/zero` or a huge file is refused
/// before anything reads it.
pub fn check_input_file(path: &Path, limit: u64, flag: &str) -> Result<()> {
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("{flag} {}", path.display())),
    };
    if !meta.is_file() {
        bail!(
            "{flag} {}: not a regular file (a directory, device or FIFO); give a model file path",
            path.display()
        );
    }
    if meta.len() > limit {
        bail!(
            "{flag} {}: {} bytes, larger than the input size limit of {limit} bytes; raise it with --max-input-bytes N",
            path.display(),
            meta.len()
        );
    }
    Ok(())
}

/// Checks that `seed + episodes - 1` does not pass `u64::MAX` (episode i uses seed + i) and
/// that `episodes` is within `1..=max` (`--max-episodes`).
pub fn check_episodes(seed: u64, episodes: usize, max: usize) -> Result<()> {
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if episodes > max {
        bail!("--episodes {episodes} is above the limit of {max}; raise it with --max-episodes N");
    }
    if seed.checked_add(episodes as u64 - 1).is_none() {
        bail!(
            "--seed {seed} with --episodes {episodes}: episode i uses seed + i, which would pass \
             {} (the largest seed); choose a seed of at most {}",
            u64::MAX,
            u64::MAX - (episodes as u64 - 1)
        );
    }
    Ok(())
}

/// A fresh name next to `path` for moving it aside: `NAME.corrupt-N`.
fn aside_name(path: &Path) -> Option<PathBuf> {
    let name = path.file_name()?.to_string_lossy().into_owned();
    (1u32..10_000)
        .map(|n| path.with_file_name(format!("{name}.corrupt-{n}")))
        .find(|p| std::fs::symlink_metadata(p).is_err())
}

/// The primitives cache at `path` (the resolved `--models` path or `out/primitives.json`): checked
/// like [`check_input_file`], and when it is empty or truncated JSON that begins like a cache
/// (`{"format":`), moved aside to `NAME.corrupt-N` with a warning so that the primitives are
/// re-learned. Anything else (a file of the user's) is left where it is.
pub fn prepare_cache(path: Option<&Path>, limit: u64) -> Result<()> {
    let Some(path) = path else { return Ok(()) };
    check_input_file(path, limit, "--models")?;
    if !path.is_file() {
        return Ok(());
    }
    let bytes = tandem_motion::io::read_bytes_limited(path, limit).map_err(hint_limit)?;
    let text = String::from_utf8_lossy(&bytes);
    let trimmed = text.trim_start_matches('\u{feff}').trim();
    let why = if trimmed.is_empty() {
        Some("is empty".to_string())
    } else {
        match serde_json::from_str::<serde_json::Value>(trimmed) {
            Err(e)
                if e.classify() == serde_json::error::Category::Eof
                    && trimmed
                        .trim_start_matches('{')
                        .trim_start()
                        .starts_with("\"format\"") =>
            {
                Some(format!("is truncated ({e})"))
            }
            _ => None,
        }
    };
    if let Some(why) = why {
        let aside = aside_name(path)
            .with_context(|| format!("{} {why}, and no free name to move it to", path.display()))?;
        std::fs::rename(path, &aside).with_context(|| {
            format!(
                "{} {why}; moving it aside to {}",
                path.display(),
                aside.display()
            )
        })?;
        eprintln!(
            "warning: the primitives cache {} {why}: moved aside to {}; the primitives are re-learned",
            path.display(),
            aside.display()
        );
    }
    Ok(())
}

/// Writes an output file the user named: refused if it exists unless `force` (race-free: the new
/// file is linked into place); see `tandem_motion::io::write_file` for links and devices.
pub fn write_output(path: &Path, contents: &[u8], force: bool) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
        && !dir.exists()
    {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create directory {}", dir.display()))?;
    }
    tandem_motion::io::write_file(path, contents, force)?;
    Ok(())
}

/// Refuses early (before any work) an output that exists, unless `force`; a directory is refused
/// always. The write itself re-checks ([`write_output`]).
pub fn refuse_overwrite(path: &Path, force: bool) -> Result<()> {
    refuse_existing(path, force, "-o")
}

/// [`refuse_overwrite`] for the output named by `flag` (`--log`, `--bag`): checked before
/// anything is learned or created, so that a refusal leaves no other file behind (the creation
/// itself re-checks, race-free).
pub fn refuse_existing(path: &Path, force: bool, flag: &str) -> Result<()> {
    if path.is_dir() {
        bail!("{flag} {}: a directory, not a file", path.display());
    }
    if std::fs::symlink_metadata(path).is_ok() && !force {
        bail!(
            "{flag} {}: already exists; pass --force to overwrite it, or choose another {flag}",
            path.display()
        );
    }
    Ok(())
}

/// Writes to standard output, returning the error (a full disk, a closed pipe is handled by
/// SIGPIPE) instead of panicking as `print!` does.
pub fn out(text: &str) -> Result<()> {
    let mut o = std::io::stdout().lock();
    o.write_all(text.as_bytes())
        .and_then(|()| o.flush())
        .context("cannot write to standard output")
}

/// Warns on stderr about every primitive whose EM stopped short of its tolerance (the library is
/// used as learned: its EM runs a fixed number of iterations, `LibraryOptions::max_iter`).
pub fn warn_unconverged(lib: &tandem_exec::system::PrimitiveLibrary) {
    for (prim, em) in lib.unconverged() {
        eprintln!(
            "warning: the primitive {} did not converge: EM {em}; it is used as learned",
            lib.name(prim)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_and_seeds_never_wrap() {
        assert!(check_episodes(u64::MAX, 1, 10).is_ok());
        let e = check_episodes(u64::MAX, 2, 10).unwrap_err().to_string();
        assert!(e.contains("largest seed"), "{e}");
        let e = check_episodes(1, usize::MAX, 10).unwrap_err().to_string();
        assert!(e.contains("--max-episodes"), "{e}");
        assert!(check_episodes(1, 0, 10).is_err());
    }

    #[test]
    fn empty_or_truncated_cache_is_moved_aside_and_foreign_file_kept() {
        let dir = std::env::temp_dir().join(format!("tandem-cli-cache-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("primitives.json");
        std::fs::write(&p, "").unwrap();
        prepare_cache(Some(&p), 1 << 20).unwrap();
        assert!(!p.exists());
        assert!(dir.join("primitives.json.corrupt-1").exists());
        std::fs::write(&p, "{\"format\":2,\"hash\":\"ab").unwrap();
        prepare_cache(Some(&p), 1 << 20).unwrap();
        assert!(dir.join("primitives.json.corrupt-2").exists());
        std::fs::write(&p, "my notes, not JSON").unwrap();
        prepare_cache(Some(&p), 1 << 20).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "my notes, not JSON");
        let e = prepare_cache(Some(&p), 4).unwrap_err().to_string();
        assert!(e.contains("--max-input-bytes"), "{e}");
        let e = prepare_cache(Some(Path::new("/dev/zero")), 4)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a regular file"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
