//! `launcher replay`: re-simulates one logged episode from the MuJoCo state its step-0 message
//! holds (qpos/qvel after the reset) and its logged actions, and checks that the physics
//! reproduces what was logged — every observation, env reward and episode end, bit for bit (the
//! env is deterministic and the log keeps the f32 actions the env stepped with). With `--out`, it
//! also draws the episode to a GIF.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use common::ipc::wire::Transition;
use common::logs::mcap_log::{Entry, visit_path};
use common::sim::env::{Env, state_dims};

/// Which episode: actor, env of the actor, episode of the env.
#[derive(Clone, Copy, Debug)]
pub struct EpisodeKey {
    actor: u32,
    env_index: u32,
    episode: u64,
}

/// Where a replay first left the log.
#[derive(Debug, PartialEq)]
pub struct Mismatch {
    step: u32,
    what: String,
}

pub struct Replayed {
    steps: usize,
    mismatch: Option<Mismatch>,
}

/// Rendering of the replay: the GIF, its frame size and a frame every `every` steps.
pub struct Clip<'a> {
    path: &'a Path,
    width: u32,
    height: u32,
    every: u32,
}

fn first_difference(what: &str, logged: &[f32], replayed: &[f64]) -> Option<String> {
    let i = logged.iter().zip(replayed).position(|(l, r)| l.to_bits() != (*r as f32).to_bits())?;
    Some(format!("{what}[{i}] is {} in the log, {} replayed", logged[i], replayed[i] as f32))
}

pub fn replay(target: &Path, key: EpisodeKey, clip: Option<Clip>, model_path: Option<&Path>) -> Result<Replayed> {
    let (mut steps, mut episodes): (Vec<Transition>, Vec<u64>) = (Vec::new(), Vec::new());
    let summary = visit_path(target, &mut |e| {
        if let Entry::Transition(l) = e
            && (l.t.actor_id, l.t.env_index) == (key.actor, key.env_index)
        {
            if l.t.episode_id == key.episode {
                steps.push(l.t);
            } else if episodes.last() != Some(&l.t.episode_id) {
                episodes.push(l.t.episode_id);
            }
        }
    })?;
    let name = target.display();
    let which = format!("episode {} of actor {} env {}", key.episode, key.actor, key.env_index);
    if steps.is_empty() {
        episodes.sort_unstable();
        episodes.dedup();
        let held = match (episodes.first(), episodes.last()) {
            (Some(a), Some(b)) => format!("it holds episodes {a}-{b} of that env"),
            _ => "it holds no transitions of that actor and env".to_string(),
        };
        bail!("{name}: no {which}: {held}");
    }
    let Some(mut spec) = summary.env else {
        bail!("{name}: the log does not record its env (written before replay records were logged)");
    };
    // The log names its env; it does not choose a file to open: that takes --model-path.
    match (&spec.model_path, model_path) {
        (Some(logged), None) => bail!(
            "{name}: its env was simulated with the model file {}; pass --model-path {} to replay with it",
            logged.display(),
            logged.display()
        ),
        (_, Some(m)) => spec.model_path = Some(m.to_path_buf()),
        (None, None) => {}
    }
    steps.sort_by_key(|t| t.step);
    if steps[0].step != 0 {
        bail!("{name}: {which} starts at step {} in this log: pass the run directory for its start", steps[0].step);
    }
    if let Some(w) = steps.windows(2).find(|w| w[1].step != w[0].step + 1) {
        bail!("{name}: {which} has no step {} in the log", w[0].step + 1);
    }
    let (nq, nv) = state_dims(spec.kind);
    let start = &steps[0].reset_state;
    if start[..nq + nv].iter().all(|&v| v == 0.0) {
        bail!("{name}: {which} has no reset state (a log written before replay records were logged)");
    }
    let mut env = Env::new(&spec)?;
    env.set_state(&start[..nq], &start[nq..nq + nv]).with_context(|| format!("{name}: {which}: reset state"))?;
    let (o, a) = (env.obs_dim(), env.act_dim());
    let mut obs = vec![0.0f64; o];
    env.observe(&mut obs);
    // With a clip: the renderer, its GIF, and every how many steps a frame is drawn.
    let mut drawing = match &clip {
        Some(c) => {
            let every = c.every.max(1);
            let painter = crate::tools::render::Painter::new(&mut env, spec.kind, c.width, c.height)?;
            Some((
                painter,
                crate::tools::render::Gif::create(c.path, c.width, c.height, env.dt() * every as f64)?,
                every,
            ))
        }
        None => None,
    };
    let mut draw = |env: &mut Env, t: u32| -> Result<()> {
        if let Some((painter, gif, every)) = drawing.as_mut()
            && t.is_multiple_of(*every)
        {
            gif.push(&painter.draw(env)?)?;
        }
        Ok(())
    };
    draw(&mut env, 0)?;
    let mismatch =
        |step: u32, what: String| Ok(Replayed { steps: steps.len(), mismatch: Some(Mismatch { step, what }) });
    if let Some(d) = first_difference("obs", &steps[0].obs[..o], &obs) {
        return mismatch(0, d);
    }
    let mut action = vec![0.0f64; a];
    for t in &steps {
        for (d, s) in action.iter_mut().zip(&t.action[..a]) {
            *d = *s as f64;
        }
        let step = env.step(&action, &mut obs).with_context(|| format!("{name}: {which} step {}", t.step))?;
        draw(&mut env, t.step + 1)?;
        if let Some(d) = first_difference("next_obs", &t.next_obs[..o], &obs) {
            return mismatch(t.step, d);
        }
        if (step.reward as f32).to_bits() != t.env_reward.to_bits() {
            return mismatch(
                t.step,
                format!("env_reward is {} in the log, {} replayed", t.env_reward, step.reward as f32),
            );
        }
        let ends = (step.terminated, step.truncated);
        if ends != (t.terminated != 0, t.truncated != 0) {
            let logged = (t.terminated != 0, t.truncated != 0);
            return mismatch(t.step, format!("(terminated, truncated) is {logged:?} in the log, {ends:?} replayed"));
        }
    }
    Ok(Replayed { steps: steps.len(), mismatch: None })
}

/// `launcher replay`: re-simulate a logged episode from its logged reset state and actions and
/// check that it reproduces the logged observations, rewards and end exactly; --out draws it.
#[derive(clap::Args)]
pub struct ReplayArgs {
    /// A run directory (its MCAP files as one log) or an .mcap file.
    target: PathBuf,
    #[arg(long)]
    episode: u64,
    #[arg(long, default_value_t = 0)]
    actor: u32,
    /// Which of the actor's envs.
    #[arg(long, default_value_t = 0)]
    env_index: u32,
    /// Also draw the episode to this GIF.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Frame size of --out, WIDTHxHEIGHT.
    #[arg(long, default_value = "240x180", value_parser = crate::args::parse_size)]
    size: (u32, u32),
    /// A frame of --out every K env steps, 1-1000.
    #[arg(long, default_value_t = 4, value_parser = crate::args::count::<1, 1000>)]
    gif_every: usize,
    /// The MJCF model to re-simulate with, when the log's env names a model file (a log does
    /// not choose the files replay opens).
    #[arg(long)]
    model_path: Option<PathBuf>,
}

impl ReplayArgs {
    pub fn run(self) -> Result<()> {
        let ReplayArgs { target, episode, actor, env_index, out, size, gif_every, model_path } = self;
        let key = EpisodeKey { actor, env_index, episode };
        let clip = out.as_deref().map(|path| Clip { path, width: size.0, height: size.1, every: gif_every as u32 });
        let r = replay(&target, key, clip, model_path.as_deref())?;
        let which = format!("episode {episode} of actor {actor} env {env_index}");
        if let Some(m) = r.mismatch {
            bail!("{}: {which} is not reproduced: at step {}, {}", target.display(), m.step, m.what);
        }
        common::out!(
            "{}: {which}: {} steps re-simulated from its reset state; every observation, env reward and the \
             end flag reproduced exactly",
            target.display(),
            r.steps
        )?;
        if let Some(path) = out {
            common::out!("drawn to {}", path.display())?;
        }
        Ok(())
    }
}
