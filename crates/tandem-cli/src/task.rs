//! `tandem task`: task packages (`new` writes a commented skeleton, `check` validates one and
//! prints what it resolved to). The format is `tandem_exec::task`'s (README, "Task packages").

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use tandem_exec::task::{ActionSpec, TaskPackage, profile_key};
use tandem_exec::user::UserModel;

/// Flags of `tandem task`.
#[derive(clap::Args)]
pub struct TaskArgs {
    #[command(subcommand)]
    command: TaskCommand,
}

#[derive(clap::Subcommand)]
enum TaskCommand {
    /// Write a commented skeleton package into the folder NAME (refused if it exists, unless
    /// --force).
    New {
        /// The package's folder (its last component is the task's name).
        name: PathBuf,
        /// Overwrite the skeleton's files if they exist.
        #[arg(long)]
        force: bool,
    },
    /// Validate a package and print what it resolved to (exit 0 valid, 2 not).
    Check {
        /// The package's folder (holding task.toml).
        dir: PathBuf,
        /// Also check that this model file has every primitive the package's motions run.
        #[arg(long)]
        models: Option<PathBuf>,
        /// Largest --models file read, in bytes.
        #[arg(long, default_value_t = crate::files::DEFAULT_MAX_INPUT_BYTES)]
        max_input_bytes: u64,
    },
}

const SKELETON_TOML: &str = include_str!("skeleton/task.toml");
const SKELETON_DOMAIN: &str = include_str!("skeleton/domain.ppddl");
const SKELETON_PROBLEM: &str = include_str!("skeleton/problem.ppddl");

/// The skeleton's files for the task `name`: (relative path, text).
pub fn skeleton(name: &str) -> Vec<(String, String)> {
    let mut files = vec![
        ("task.toml".to_string(), SKELETON_TOML.replace("NAME", name)),
        (
            "domain.ppddl".to_string(),
            SKELETON_DOMAIN.replace("NAME", name),
        ),
    ];
    for m in UserModel::all() {
        let key = profile_key(m);
        let text = SKELETON_PROBLEM
            .replace("SPEED-VERBOSITY", &key)
            .replace("NAME", name)
            .replace("SPEED", m.speed.name())
            .replace("VERBOSITY", m.verbosity_name())
            .replace(
                "INFORMATIVE",
                if m.informative {
                    "(user-informative)"
                } else {
                    ""
                },
            );
        files.push((format!("problems/{key}.ppddl"), text));
    }
    files
}

/// The package `spec` names: the folder if there is one, else the embedded package of that name
/// (`shoe`, `hat`), else the folder's error.
pub fn resolve(spec: &Path) -> Result<std::sync::Arc<TaskPackage>> {
    if !spec.is_dir()
        && let Some(name) = spec.to_str()
        && let Some(p) = TaskPackage::embedded_named(name)
    {
        return Ok(p);
    }
    Ok(std::sync::Arc::new(load(spec)?))
}

/// Loads a package folder with a context naming it.
pub fn load(dir: &Path) -> Result<TaskPackage> {
    let pkg = TaskPackage::load(dir)?;
    pkg.check_sim_frames()?;
    for m in UserModel::all() {
        let task = tandem_exec::planner::load_package_task(&pkg, m)
            .with_context(|| format!("task package {}", dir.display()))?;
        pkg.bind(&task)?;
    }
    Ok(pkg)
}

/// Checks that `lib` has every primitive the package's motions run.
pub fn check_models(pkg: &TaskPackage, lib: &tandem_exec::system::PrimitiveLibrary) -> Result<()> {
    for (name, a) in &pkg.actions {
        if let ActionSpec::Motion { steps, .. } = a {
            for (j, s) in steps.iter().enumerate() {
                if lib.model(s.primitive).is_err() {
                    anyhow::bail!(
                        "{}: actions.{name}.motion[{j}].primitive: the motion models have no primitive `{}`",
                        pkg.file,
                        s.name
                    );
                }
            }
        }
    }
    Ok(())
}

/// Entry point of `tandem task`.
pub fn main(args: TaskArgs) -> Result<ExitCode> {
    match args.command {
        TaskCommand::New { name, force } => {
            let task_name = name
                .file_name()
                .and_then(|n| n.to_str())
                .filter(|n| {
                    !n.is_empty()
                        && n.chars()
                            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
                })
                .with_context(|| {
                    format!(
                        "task new {}: the folder's name is the task's: letters, digits, '-' and '_'",
                        name.display()
                    )
                })?
                .to_string();
            let files = skeleton(&task_name);
            if !force {
                for (rel, _) in &files {
                    let p = name.join(rel);
                    if std::fs::symlink_metadata(&p).is_ok() {
                        anyhow::bail!(
                            "{} exists; refusing to overwrite it (give --force)",
                            p.display()
                        );
                    }
                }
            }
            std::fs::create_dir_all(name.join("problems"))
                .with_context(|| format!("creating {}", name.display()))?;
            for (rel, text) in &files {
                let p = name.join(rel);
                std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
            }
            crate::files::out(&format!(
                "wrote the task package {} ({} files); check it with `tandem task check {}`, run it with `tandem run --task {}`\n",
                name.display(),
                files.len(),
                name.display(),
                name.display()
            ))?;
            Ok(ExitCode::SUCCESS)
        }
        TaskCommand::Check {
            dir,
            models,
            max_input_bytes,
        } => {
            let pkg = resolve(&dir)?;
            let mut text = pkg.describe();
            if let Some(m) = models {
                let lib = crate::run::load_library(Some(m.clone()), max_input_bytes, &pkg)?;
                check_models(&pkg, &lib)?;
                text.push_str(&format!(
                    "models: {} has every primitive the motions run\n",
                    m.display()
                ));
            }
            let task = tandem_exec::planner::load_package_task(&pkg, UserModel::default())?;
            text.push_str(&format!(
                "ok: {} ground actions of {} bound for each of the {} user profiles\n",
                task.actions.len(),
                pkg.domain_file,
                pkg.problems.len()
            ));
            crate::files::out(&text)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
