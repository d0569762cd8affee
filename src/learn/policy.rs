//! Trained policies as they ship: the three actors (`leader`, `left`, `right`) as safetensors
//! files plus `metadata.toml` (the run's full config, training steps, wall time, device, seed) and
//! the training curve (`metrics.csv`, up to the exported step), so
//! `trainer eval` works from a clone with no training. [`load`] also reads a run directory (its
//! latest checkpoint and `config.toml`), so a run can be evaluated before it is exported.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::config::{ROLES, role_of};
use crate::error::InputError;
use crate::learn::td3::Mlp;
use crate::sim::env::obs_dim;

/// What `metadata.toml` records about a shipped policy.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PolicyMeta {
    /// Batched environment steps trained.
    pub steps: u64,
    /// Training wall time, s (0 when the run did not record it).
    pub wall_s: f64,
    /// Where it trained.
    pub device: String,
    /// Run seed.
    pub seed: u64,
    /// The run directory it was exported from.
    pub source: String,
    /// How it was trained: program version, git commit, command line, device (absent for
    /// policies exported before it was recorded). Before `config` in the file (a TOML table).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<crate::runlog::Provenance>,
    /// The run's full configuration (observation, approach, formation, rewards, learner).
    pub config: Config,
}

/// The three deterministic actors of one approach, ready to act.
pub struct Policy {
    /// Leader, left-follower and right-follower actors (no autodiff; from a run, the actor its
    /// `train.eval_actor` names).
    pub actors: Vec<Mlp>,
    /// How they were trained.
    pub meta: PolicyMeta,
    /// The folder they came from.
    pub dir: PathBuf,
}

impl Policy {
    /// Deterministic actions `tanh(μ(s))` of role `r` for a batch of its observations.
    pub fn act(&self, r: usize, obs: Tensor<2>) -> Tensor<2> {
        self.actors[r].forward(obs).tanh()
    }
}

/// The folder of the policy shipped for `approach` (`policies/approach<A>` beside the binary's
/// source tree, else under the working directory).
pub fn shipped_dir(approach: crate::config::Approach) -> PathBuf {
    let rel = PathBuf::from(format!("policies/approach{approach}"));
    let in_tree = Path::new(env!("CARGO_MANIFEST_DIR")).join(&rel);
    if in_tree.exists() { in_tree } else { rel }
}

/// The observation widths of the three roles under `cfg` (left and right share a width).
pub fn role_dims(cfg: &Config) -> [usize; 3] {
    let mut d = [obs_dim(cfg, 0), 0, 0];
    for v in 1..cfg.num_vehicles() {
        d[role_of(cfg, v)] = obs_dim(cfg, v);
    }
    for r in 1..3 {
        if d[r] == 0 {
            d[r] = d[3 - r].max(1);
        }
    }
    d
}

/// Loads a shipped policy folder (`metadata.toml` + `<role>.safetensors`), a run directory
/// (`config.toml` + `checkpoints/best` if it validated, else `checkpoints/latest`) or one of its
/// checkpoints (`checkpoints/step_<k>`).
pub fn load(dir: &Path, device: &Device) -> Result<Policy, InputError> {
    load_as(dir, device, "--policy")
}

/// [`load`], naming the folder by `flag` (`--policy`, `--run`) in errors.
pub fn load_as(dir: &Path, device: &Device, flag: &str) -> Result<Policy, InputError> {
    let (meta, files): (PolicyMeta, Vec<PathBuf>) = if dir.join("metadata.toml").exists() {
        let meta = read_meta(dir)?;
        let files = ROLES
            .iter()
            .map(|r| dir.join(format!("{r}.safetensors")))
            .collect();
        (meta, files)
    } else if dir.join("checkpoints").join("latest").exists()
        || dir.join(ROLES[0]).join("actor.bpk").exists()
    {
        // A run directory (its best checkpoint on validation, else its latest) or one checkpoint
        // `RUN/checkpoints/step_<k>`.
        let (run, ck) = if dir.join("checkpoints").join("latest").exists() {
            let ck = match crate::runlog::rundir::best_checkpoint(dir)? {
                Some(best) => best,
                None => crate::runlog::rundir::latest_checkpoint(dir)?,
            };
            (dir.to_path_buf(), ck)
        } else {
            let run = dir
                .parent()
                .and_then(Path::parent)
                .unwrap_or(dir)
                .to_path_buf();
            (run, dir.to_path_buf())
        };
        let dir = run.as_path();
        let cfg = Config::from_file(&dir.join("config.toml"))?;
        let steps = std::fs::read_to_string(ck.join("step"))
            .ok()
            .and_then(|s| s.trim().parse().ok())
            .unwrap_or(0);
        let summary = read_summary(dir);
        let meta = PolicyMeta {
            steps,
            wall_s: wall_until(dir, steps, &cfg)
                .or(summary.as_ref().map(|s| s.wall_s))
                .unwrap_or(0.0),
            device: summary
                .as_ref()
                .map_or_else(|| "unknown".into(), |s| s.device.clone()),
            seed: cfg.seed,
            source: ck.display().to_string(),
            provenance: summary.and_then(|s| s.provenance),
            config: cfg,
        };
        // The actor the run evaluates with (`train.eval_actor`: the target one by default).
        let actor = meta.config.train.eval_actor.file();
        let files = ROLES.iter().map(|r| ck.join(r).join(actor)).collect();
        (meta, files)
    } else {
        return Err(InputError::new(format!(
            "{flag} {}: not a policy folder (no metadata.toml), a run directory (no checkpoints/latest) or a checkpoint (no leader/actor.bpk)",
            dir.display()
        )));
    };
    let dims = role_dims(&meta.config);
    let mut actors = Vec::new();
    for (r, file) in files.iter().enumerate() {
        if !file.exists() {
            return Err(InputError::new(format!(
                "{}: missing (the {} actor)",
                file.display(),
                ROLES[r]
            )));
        }
        let net = Mlp::new(dims[r], 2, meta.config.train.td3.hidden, device);
        let net = if file.extension().is_some_and(|e| e == "bpk") {
            net.try_load_file(file)
                .map_err(|e| InputError::new(format!("{}: {e}", file.display())))?
        } else {
            let mut net = net;
            let mut store = SafetensorsStore::from_file(file.clone());
            let res = net
                .load_from(&mut store)
                .map_err(|e| InputError::new(format!("{}: {e}", file.display())))?;
            if !res.missing.is_empty() || !res.errors.is_empty() {
                return Err(InputError::new(format!(
                    "{}: does not match a {}→{:?}→2 actor (missing {:?}, errors {:?})",
                    file.display(),
                    dims[r],
                    meta.config.train.td3.hidden,
                    res.missing,
                    res.errors
                )));
            }
            net
        };
        // A checkpoint of a run with `train.td3.obs_norm`: its statistics, folded into the first
        // layer, so the actor takes the raw observation (as exported, ONNX and Python do).
        let norm = match file.parent() {
            Some(d) if file.extension().is_some_and(|e| e == "bpk") => {
                crate::learn::obs_norm::ObsNorm::read(d, dims[r]).map_err(InputError::new)?
            }
            _ => None,
        };
        let net = match norm {
            Some(n) => net.with_input_standardised(&n),
            None => net,
        };
        if !net.is_finite() {
            return Err(InputError::new(format!(
                "{}: non-finite parameters (the {} actor diverged in training; pick an earlier checkpoint)",
                file.display(),
                ROLES[r]
            )));
        }
        actors.push(net);
    }
    Ok(Policy {
        actors,
        meta,
        dir: dir.to_path_buf(),
    })
}

/// A policy folder's `metadata.toml` (without loading its networks).
pub fn read_meta(dir: &Path) -> Result<PolicyMeta, InputError> {
    let path = dir.join("metadata.toml");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| InputError::new(format!("{}: {e}", path.display())))?;
    let meta: PolicyMeta = toml::from_str(&text).map_err(|e| {
        InputError::new(format!(
            "{}: {}",
            path.display(),
            e.message().lines().next().unwrap_or("invalid TOML")
        ))
    })?;
    meta.config
        .validate()
        .map_err(|(k, m)| InputError::new(format!("{}: key `config.{k}`: {m}", path.display())))?;
    Ok(meta)
}

/// Training wall time up to batched step `step`, summed from `metrics.csv` (each row covers the
/// steps since the previous one at its `charts/SPS`).
fn wall_until(run: &Path, step: u64, cfg: &Config) -> Option<f64> {
    let (header, rows) = crate::runlog::metrics::read(&run.join("metrics.csv")).ok()?;
    let sps_col = header
        .iter()
        .position(|h| h == crate::runlog::metrics::SPS)?;
    let (mut wall, mut prev) = (0.0, 0.0);
    for r in rows.iter().take_while(|r| r[0] <= step as f64) {
        // A resumed run restarts its rows' step counter from the checkpoint: never count back.
        if r[0] > prev && r[sps_col] > 0.0 {
            wall += (r[0] - prev) * cfg.envs as f64 / r[sps_col];
        }
        prev = f64::max(prev, r[0]);
    }
    Some(wall)
}

/// `(wall_s, device)` from a run's `summary.json`, when training wrote one.
fn read_summary(run: &Path) -> Option<crate::runlog::RunSummary> {
    crate::runlog::RunSummary::read(run)
}

/// Writes `policy` into `out` (`<role>.safetensors` + `metadata.toml`), each file through a
/// temporary name; an existing folder's files are replaced only once all new ones are written.
pub fn export(policy: &Policy, out: &Path) -> Result<(), InputError> {
    let err = |p: &Path, e: String| InputError::new(format!("{}: cannot write: {e}", p.display()));
    std::fs::create_dir_all(out).map_err(|e| err(out, e.to_string()))?;
    let mut staged = Vec::new();
    for (r, actor) in policy.actors.iter().enumerate() {
        let fin = out.join(format!("{}.safetensors", ROLES[r]));
        let tmp = out.join(format!(".{}.safetensors.tmp", ROLES[r]));
        let mut store = SafetensorsStore::from_file(tmp.clone())
            .metadata("role", ROLES[r])
            .overwrite(true);
        actor
            .save_into(&mut store)
            .map_err(|e| err(&tmp, e.to_string()))?;
        staged.push((tmp, fin));
    }
    // The training curve up to the exported step, so `trainer plot --run <policy folder>` works.
    let source_run = Path::new(&policy.meta.source);
    let csv = [source_run.to_path_buf(), source_run.join("../..")]
        .iter()
        .map(|d| d.join("metrics.csv"))
        .find(|p| p.exists());
    if let Some(csv) = csv {
        let text = std::fs::read_to_string(&csv).map_err(|e| err(&csv, e.to_string()))?;
        let kept: Vec<&str> = text
            .lines()
            .enumerate()
            .filter(|(i, l)| {
                *i == 0
                    || l.split(',')
                        .next()
                        .and_then(|k| k.parse::<u64>().ok())
                        .is_some_and(|k| k <= policy.meta.steps)
            })
            .map(|(_, l)| l)
            .collect();
        let tmp = out.join(".metrics.csv.tmp");
        std::fs::write(&tmp, kept.join("\n") + "\n").map_err(|e| err(&tmp, e.to_string()))?;
        staged.push((tmp, out.join("metrics.csv")));
    }
    let meta_fin = out.join("metadata.toml");
    let meta_tmp = out.join(".metadata.toml.tmp");
    let text = format!(
        "# A trained shoal policy: `trainer eval --policy {}`.\n{}",
        out.display(),
        toml::to_string(&policy.meta).expect("metadata serialises")
    );
    std::fs::write(&meta_tmp, text).map_err(|e| err(&meta_tmp, e.to_string()))?;
    staged.push((meta_tmp, meta_fin));
    for (tmp, fin) in staged {
        std::fs::rename(&tmp, &fin).map_err(|e| err(&fin, e.to_string()))?;
    }
    Ok(())
}
