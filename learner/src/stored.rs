//! What later stages load from earlier stages' files: a learner checkpoint's header (config, env,
//! counters) and its policy and critics, and a discriminator on its own (a distilled student's
//! file). Below the learner (`agent`) and its checkpoint (`checkpoint`), which build on it.

use std::path::Path;

use anyhow::{Context, Result, bail};
use common::checkpoint::Checkpoint;
use common::config::{Config, SacConfig, SacForm};
use common::nets::nn::{Adam, Mlp};
use common::sim::env::EnvSpec;
use serde_json::{Value, json};

use crate::discriminator::Discriminator;
use crate::sac::SacNets;

pub const KIND: &str = "clad-learner";
/// A discriminator on its own (a distilled student): env, skill count and widths in the header.
pub const DISC_KIND: &str = "clad-discriminator";

/// How far a learner had come: what a checkpoint's header counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Counters {
    pub(crate) env_steps: u64,
    pub(crate) updates: u64,
    pub epochs: u64,
}

pub struct Header {
    pub config: Config,
    pub(crate) env: EnvSpec,
    pub counters: Counters,
}

pub fn header(c: &Checkpoint, path: &Path) -> Result<Header> {
    let name = path.display();
    if c.meta.get("kind") != Some(&json!(KIND)) {
        bail!("{name}: not a learner checkpoint");
    }
    let field = |k: &str| c.meta.get(k).cloned().with_context(|| format!("{name}: header has no \"{k}\""));
    let config: Config = serde_json::from_value(field("config")?).with_context(|| format!("{name}: config"))?;
    // Its inputs as `checkpoint::to_checkpoint` records them: relative to the checkpoint's directory.
    let config = config.inputs_resolved_from(path.parent().unwrap_or(Path::new(".")));
    let env: EnvSpec = serde_json::from_value(field("env")?).with_context(|| format!("{name}: env"))?;
    let counters: Counters = serde_json::from_value(field("counters")?).with_context(|| format!("{name}: counters"))?;
    Ok(Header { config, env, counters })
}

/// Refuses a checkpoint made for another env or observation layout.
pub fn same_env(env: &EnvSpec, config: &Config, path: &Path, what: &str) -> Result<()> {
    if (env.kind, env.obs_layout) != (config.env.kind, config.env.obs_layout) {
        bail!(
            "{}: {what} is for env {} ({:?} observations), the config says {} ({:?})",
            path.display(),
            env.kind.name(),
            env.obs_layout,
            config.env.kind.name(),
            config.env.obs_layout
        );
    }
    Ok(())
}

/// Writes a discriminator on its own (mode `distill` writes one per student).
pub fn save_discriminator(disc: &Discriminator, env: &EnvSpec, path: &Path) -> Result<()> {
    let mut c = Checkpoint::new();
    c.push("disc", &disc.params);
    c.meta.insert("kind".into(), json!(DISC_KIND));
    c.meta.insert("env".into(), serde_json::to_value(env).expect("serialisable"));
    c.meta.insert("num_skills".into(), json!(disc.num_skills()));
    c.meta.insert("hidden".into(), json!(disc.net.hidden));
    c.write(path).with_context(|| format!("{}: cannot write discriminator", path.display()))
}

/// The discriminator of a DIAYN run's checkpoint, or a distilled student's file, with the env it
/// was trained on; its own widths and skill count. Loaded frozen (no optimiser state).
pub fn read_discriminator(path: &Path) -> Result<(EnvSpec, Discriminator)> {
    discriminator_of(&Checkpoint::read(path)?, path)
}

/// `read_discriminator` of a file already read (`path` names it in errors).
pub fn discriminator_of(c: &Checkpoint, path: &Path) -> Result<(EnvSpec, Discriminator)> {
    let name = path.display();
    let (env, num_skills, hidden): (EnvSpec, usize, Vec<usize>) = if c.meta.get("kind") == Some(&json!(DISC_KIND)) {
        let field = |k: &str| c.meta.get(k).cloned().with_context(|| format!("{name}: header has no \"{k}\""));
        (
            serde_json::from_value(field("env")?).with_context(|| format!("{name}: env"))?,
            serde_json::from_value(field("num_skills")?).with_context(|| format!("{name}: num_skills"))?,
            serde_json::from_value(field("hidden")?).with_context(|| format!("{name}: hidden"))?,
        )
    } else {
        let h = header(c, path)?;
        if !h.config.mode.rules().trains_discriminator() {
            bail!("{name}: checkpoint of a {} run has no trained discriminator", h.config.mode.name());
        }
        (h.env, h.config.diayn.num_skills, h.config.diayn.disc_hidden)
    };
    let net = Mlp::new(common::sim::env::obs_dim(&env), 0, &hidden, num_skills);
    let params = c.tensor_of_len(path, "disc", net.num_params())?;
    Ok((env, Discriminator::from_params(net, params, Adam::new(0, 0.0))))
}

/// `read_discriminator` for a run of `config`: the same env, observation layout and number of
/// skills.
pub fn load_discriminator(path: &Path, config: &Config) -> Result<Discriminator> {
    checked_discriminator(&Checkpoint::read(path)?, path, config)
}

/// `load_discriminator` of a file already read.
pub fn checked_discriminator(c: &Checkpoint, path: &Path, config: &Config) -> Result<Discriminator> {
    let (env, disc) = discriminator_of(c, path)?;
    same_env(&env, config, path, "discriminator")?;
    if disc.num_skills() != config.diayn.num_skills {
        bail!(
            "{}: discriminator has {} skills, the config {}",
            path.display(),
            disc.num_skills(),
            config.diayn.num_skills
        );
    }
    Ok(disc)
}

/// The policy parameters of a learner checkpoint with skills (modes `distill`, `finetune`,
/// `herf` start from one): same env and skill count, and the config's policy shape.
pub fn policy_of(c: &Checkpoint, path: &Path, config: &Config) -> Result<Vec<f32>> {
    let h = header(c, path)?;
    let name = path.display();
    same_env(&h.env, config, path, "policy")?;
    if h.config.num_skills() != config.num_skills() {
        bail!("{name}: policy has {} skills, the config {}", h.config.num_skills(), config.num_skills());
    }
    if (&h.config.sac.hidden, h.config.sac.components) != (&config.sac.hidden, config.sac.components) {
        bail!(
            "{name}: policy is {:?} wide with {} components, the config says {:?} with {}",
            h.config.sac.hidden,
            h.config.sac.components,
            config.sac.hidden,
            config.sac.components
        );
    }
    if h.config.sac.log_std != config.sac.log_std {
        bail!(
            "{name}: policy reads log σ by {:?}, the config says {:?} (sac.log_std)",
            h.config.sac.log_std,
            config.sac.log_std
        );
    }
    Ok(c.tensor_of_len(path, "policy", config.policy_shape().num_params())?)
}

/// The critics of a learner checkpoint (Q's; v1: V and its target; v2: the Q targets) into
/// `nets`, for a fine-tuning run of `config`: same env, skills, widths, SAC form and Q count.
pub fn critics_of(c: &Checkpoint, path: &Path, config: &Config, nets: &mut SacNets) -> Result<()> {
    let h = header(c, path)?;
    let name = path.display();
    same_env(&h.env, config, path, "critics")?;
    let (have, want) = (&h.config.sac, &config.sac);
    if h.config.num_skills() != config.num_skills()
        || (have.form, have.q_nets, &have.hidden) != (want.form, want.q_nets, &want.hidden)
    {
        bail!(
            "{name}: critics are {:?} with {} Q net(s) {:?} wide for {} skills, the config wants {:?} with {} {:?} for {}",
            have.form,
            have.q_nets,
            have.hidden,
            h.config.num_skills(),
            want.form,
            want.q_nets,
            want.hidden,
            config.num_skills()
        );
    }
    for (i, q) in nets.q_params.iter_mut().enumerate() {
        *q = c.tensor_of_len(path, &format!("q{i}"), nets.q.num_params())?;
    }
    match config.sac.form {
        SacForm::V1 => {
            nets.v_params = c.tensor_of_len(path, "v", nets.v.num_params())?;
            nets.v_target_params = c.tensor_of_len(path, "v_target", nets.v.num_params())?;
        }
        SacForm::V2 => {
            for (i, t) in nets.q_target_params.iter_mut().enumerate() {
                *t = c.tensor_of_len(path, &format!("q{i}_target"), nets.q.num_params())?;
            }
        }
    }
    Ok(())
}

/// The policy (shaped as `config` says) and the critics (shaped as the checkpoint's own run) of a
/// learner checkpoint: an agent to roll out deterministically.
pub fn load_agent(path: &Path, config: &Config) -> Result<SacNets> {
    agent_of(&Checkpoint::read(path)?, path, config)
}

/// `load_agent` of a checkpoint already read.
pub fn agent_of(c: &Checkpoint, path: &Path, config: &Config) -> Result<SacNets> {
    let policy_params = policy_of(c, path, config)?;
    let h = header(c, path)?;
    let (o, a) = (common::sim::env::obs_dim(&config.env), common::sim::env::act_dim(config.env.kind));
    let own = SacConfig {
        hidden: config.sac.hidden.clone(),
        components: config.sac.components,
        log_std: config.sac.log_std,
        ..h.config.sac.clone()
    };
    let mut nets = SacNets::new(&own, o, a, config.num_skills(), &mut common::seeds::stream_rng(0, 0));
    nets.policy_params = policy_params;
    let mut own_config = config.clone();
    own_config.sac = own;
    critics_of(c, path, &own_config, &mut nets)?;
    Ok(nets)
}

/// An Adam state's moments as tensors `adam/NAME/{m,v}`; its scalars, for the header.
pub fn push_adam(c: &mut Checkpoint, name: &str, adam: &Adam) -> Value {
    c.push(format!("adam/{name}/m"), &adam.m);
    c.push(format!("adam/{name}/v"), &adam.v);
    json!({ "lr": adam.lr, "beta1": adam.beta1, "beta2": adam.beta2, "eps": adam.eps, "step": adam.step })
}

/// The Adam state `push_adam` wrote for `name`, its moments `len` long.
pub fn load_adam(c: &Checkpoint, path: &Path, name: &str, len: usize) -> Result<Adam> {
    let meta = c
        .meta
        .get("adam")
        .and_then(|a| a.get(name))
        .with_context(|| format!("{}: no Adam state for {name}", path.display()))?;
    let scalar =
        |k: &str| meta.get(k).and_then(Value::as_f64).with_context(|| format!("{}: adam/{name}/{k}", path.display()));
    Ok(Adam {
        lr: scalar("lr")? as f32,
        beta1: scalar("beta1")? as f32,
        beta2: scalar("beta2")? as f32,
        eps: scalar("eps")? as f32,
        step: meta
            .get("step")
            .and_then(Value::as_u64)
            .with_context(|| format!("{}: adam/{name}/step", path.display()))?,
        m: c.tensor_of_len(path, &format!("adam/{name}/m"), len)?,
        v: c.tensor_of_len(path, &format!("adam/{name}/v"), len)?,
    })
}
