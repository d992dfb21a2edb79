//! `launcher render`: each skill's deterministic rollout (the validation action: the component
//! mean the agent's critic values most) drawn by MuJoCo's own renderer, offscreen through EGL —
//! a GPU's driver or Mesa's software one, so it runs headless (`scripts/setup.sh` installs Mesa) —
//! to an animated GIF per rollout and a contact sheet PNG: one tile per skill, a few frames of
//! its episode side by side, the skill's number in the corner.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use common::config::Config;
use common::sim::env::{Env, EnvKind};
use common::sim::tasks::Task;
use learner::eval::{EvalSpec, evaluate_watched};
use mujoco_rs::renderer::MjRenderer;
use mujoco_rs::wrappers::mj_visualization::MjvCamera;
use serde_json::json;

/// What to draw and how.
#[derive(Clone, Debug)]
pub struct RenderSpec {
    /// Skills to roll out (none: every skill of the agent).
    pub skills: Vec<u32>,
    pub episodes: usize,
    /// Episode length (default: the run's validation length).
    pub steps: Option<u32>,
    pub width: u32,
    pub height: u32,
    /// Every how many env steps a GIF frame is drawn (0: no GIFs, the sheet only).
    pub gif_every: u32,
    /// Frames per contact-sheet tile, evenly spread over the episode.
    pub tile_frames: usize,
    /// Tiles per row of the sheet.
    pub sheet_columns: usize,
    /// Seed of the rollouts' reset noise.
    pub seed: u64,
}

impl Default for RenderSpec {
    fn default() -> Self {
        RenderSpec {
            skills: Vec::new(),
            episodes: 1,
            steps: None,
            width: 240,
            height: 180,
            gif_every: 4,
            tile_frames: 4,
            sheet_columns: 5,
            seed: 0,
        }
    }
}

/// Side of the shadow map, in texels.
const SHADOW_MAP_SIZE: i32 = 1024;

/// An offscreen renderer with a camera that follows the agent's torso from the side.
pub struct Painter {
    renderer: MjRenderer,
    /// The env's state, copied each frame into data on the render-only model: MuJoCo draws from
    /// the scene the renderer fills from the data's own model, so that model must be the one with
    /// the wide floor (the env's would put its 40 m plane into the scene).
    view: mujoco_rs::prelude::MjData<Box<mujoco_rs::prelude::MjModel>>,
}

impl Painter {
    pub fn new(env: &mut Env, kind: EnvKind, width: u32, height: u32) -> Result<Painter> {
        Self::with_floor(env, kind, width, height, true)
    }

    /// `wide`: the floor drawn `DRAWN_FLOOR` wide (false: as the model has it).
    fn with_floor(env: &mut Env, kind: EnvKind, width: u32, height: u32, wide: bool) -> Result<Painter> {
        let mut camera = MjvCamera::new_tracking(1);
        // As Gymnasium's v5 envs look: the cheetah from its side 4 m away, the ant from above-behind.
        (camera.distance, camera.azimuth, camera.elevation) = match kind {
            EnvKind::HalfCheetah => (4.0, 90.0, -15.0),
            EnvKind::Ant => (6.0, 135.0, -35.0),
            // Hopper-v5's DEFAULT_CAMERA_CONFIG: 3 m, 20° down, from the side.
            EnvKind::Hopper => (3.0, 90.0, -20.0),
        };
        // A copy of the model with a smaller shadow map: MuJoCo's default 4096² map, drawn in
        // software (Mesa's llvmpipe), took ~70 ms of the ~75 ms per 240×180 frame.
        let mut model: mujoco_rs::prelude::MjModel = env.mujoco_data_mut().model().clone();
        // SAFETY: a plain integer of the visual options, read only when the renderer's context is made.
        unsafe { model.ffi_mut().vis.quality.shadowsize = SHADOW_MAP_SIZE };
        if wide {
            wide_floor(&mut model);
        }
        let renderer = MjRenderer::builder().width(width).height(height).camera(camera).build(&model).map_err(|e| {
            anyhow::anyhow!(
                "cannot render offscreen: {e} ({}); it needs an EGL driver — Debian's libegl1, \
                     libegl-mesa0 and libgl1-mesa-dri, which scripts/setup.sh installs",
                std::error::Error::source(&e).map(|c| c.to_string()).unwrap_or_default()
            )
        })?;
        Ok(Painter { renderer, view: mujoco_rs::prelude::MjData::new(Box::new(model)) })
    }

    /// The env's current state as RGB bytes, row-major from the top.
    pub fn draw(&mut self, env: &mut Env) -> Result<Vec<u8>> {
        let state = env.mujoco_data_mut();
        self.view.qpos_mut().copy_from_slice(state.qpos());
        self.view.qvel_mut().copy_from_slice(state.qvel());
        self.view.forward();
        self.renderer.sync_data(&mut self.view).map_err(|e| anyhow::anyhow!("rendering: {e}"))?;
        self.renderer.render().map_err(|e| anyhow::anyhow!("rendering: {e}"))?;
        Ok(self.renderer.rgb_flat().context("rendering: no RGB buffer")?.to_vec())
    }
}

/// Half-size of the floor as drawn: a runner crosses the models' 40 m plane within an episode
/// (its later frames floated in grey); 2 km holds any run of 1000 steps.
const DRAWN_FLOOR: f64 = 2000.0;

/// The floor plane of this render-only copy of the model made `DRAWN_FLOOR` wide, its texture
/// repeated as often per metre as before (the same checker squares). The physics keeps its own
/// model. (A plane of size 0, which MuJoCo draws "infinite", still ends a few hundred metres out.)
fn wide_floor(model: &mut mujoco_rs::prelude::MjModel) {
    // SAFETY: `ngeom` entries of the type, size and material tables (three sizes each), `nmat`
    // of the texture repeats (two each); this copy is only drawn, never stepped.
    unsafe {
        let m = model.ffi_mut();
        for g in 0..m.ngeom as usize {
            if *m.geom_type.add(g) == mujoco_rs::mujoco_c::mjtGeom::mjGEOM_PLANE as i32 {
                for axis in 0..2 {
                    let mat = *m.geom_matid.add(g);
                    if mat >= 0 {
                        *m.mat_texrepeat.add(2 * mat as usize + axis) *=
                            (DRAWN_FLOOR / *m.geom_size.add(3 * g + axis)) as f32;
                    }
                    *m.geom_size.add(3 * g + axis) = DRAWN_FLOOR;
                }
            }
        }
    }
}

/// An animated GIF written frame by frame, in one palette: NeuQuant's 256 colours of the first
/// frame (the scene's colours change little), each later pixel mapped through a 15-bit colour
/// table filled as colours appear — ~50× faster than quantising every frame.
pub struct Gif {
    encoder: gif::Encoder<BufWriter<File>>,
    width: u16,
    height: u16,
    /// Hundredths of a second per frame.
    delay: u16,
    palette: Option<(color_quant::NeuQuant, Vec<u8>)>,
    /// 5-5-5 RGB → palette index + 1 (0: not looked up yet).
    table: Vec<u16>,
    frames: usize,
}

impl Gif {
    pub fn create(path: &Path, width: u32, height: u32, seconds_per_frame: f64) -> Result<Gif> {
        let file = common::files::create(path)?;
        let (w, h) = (width as u16, height as u16);
        let mut encoder = gif::Encoder::new(BufWriter::new(file), w, h, &[])
            .with_context(|| format!("{}: cannot write", path.display()))?;
        encoder.set_repeat(gif::Repeat::Infinite)?;
        let delay = (seconds_per_frame * 100.0).round().max(1.0) as u16;
        Ok(Gif { encoder, width: w, height: h, delay, palette: None, table: vec![0; 1 << 15], frames: 0 })
    }

    pub fn push(&mut self, rgb: &[u8]) -> Result<()> {
        let (quant, palette) = self.palette.get_or_insert_with(|| {
            let rgba: Vec<u8> = rgb.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect();
            let quant = color_quant::NeuQuant::new(10, 256, &rgba);
            let palette = quant.color_map_rgb();
            (quant, palette)
        });
        let table = &mut self.table;
        let indices: Vec<u8> = rgb
            .chunks_exact(3)
            .map(|p| {
                let key = ((p[0] as usize >> 3) << 10) | ((p[1] as usize >> 3) << 5) | (p[2] as usize >> 3);
                if table[key] == 0 {
                    table[key] = quant.index_of(&[p[0], p[1], p[2], 255]) as u16 + 1;
                }
                (table[key] - 1) as u8
            })
            .collect();
        let mut frame = gif::Frame::from_palette_pixels(self.width, self.height, indices, palette.as_slice(), None);
        frame.delay = self.delay;
        self.encoder.write_frame(&frame)?;
        self.frames += 1;
        Ok(())
    }
}

/// An RGB image.
#[derive(Clone)]
pub struct Image {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Image {
    pub fn new(width: usize, height: usize) -> Image {
        Image { width, height, rgb: vec![255; width * height * 3] }
    }

    fn blit(&mut self, src: &Image, x0: usize, y0: usize) {
        for y in 0..src.height.min(self.height.saturating_sub(y0)) {
            let n = src.width.min(self.width.saturating_sub(x0)) * 3;
            let from = &src.rgb[y * src.width * 3..][..n];
            self.rgb[((y0 + y) * self.width + x0) * 3..][..n].copy_from_slice(from);
        }
    }

    fn fill(&mut self, x0: usize, y0: usize, w: usize, h: usize, color: [u8; 3]) {
        for y in y0..(y0 + h).min(self.height) {
            for x in x0..(x0 + w).min(self.width) {
                self.rgb[(y * self.width + x) * 3..][..3].copy_from_slice(&color);
            }
        }
    }

    /// `text` (digits, '+', '-') in white 3×5 glyphs scaled by `scale` on a black box, top-left
    /// at (x0, y0).
    fn label(&mut self, text: &str, x0: usize, y0: usize, scale: usize) {
        let w = (text.len() * 4 + 1) * scale;
        self.fill(x0, y0, w, 7 * scale, [0, 0, 0]);
        for (k, c) in text.bytes().enumerate() {
            let glyph = match c {
                b'0'..=b'9' => DIGITS[(c - b'0') as usize],
                b'+' => [0b000, 0b010, 0b111, 0b010, 0b000],
                b'-' => [0b000, 0b000, 0b111, 0b000, 0b000],
                _ => [0; 5],
            };
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..3 {
                    if bits & (0b100 >> col) != 0 {
                        let (x, y) = (x0 + (1 + k * 4 + col) * scale, y0 + (1 + row) * scale);
                        self.fill(x, y, scale, scale, [255, 255, 255]);
                    }
                }
            }
        }
    }

    pub fn save_png(&self, path: &Path) -> Result<()> {
        let file = common::files::create(path)?;
        let mut encoder = png::Encoder::new(BufWriter::new(file), self.width as u32, self.height as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&self.rgb)?;
        writer.finish()?;
        Ok(())
    }
}

/// 3×5 bitmaps of 0-9, one row per byte, high bit left.
const DIGITS: [[u8; 5]; 10] = [
    [0b111, 0b101, 0b101, 0b101, 0b111],
    [0b010, 0b110, 0b010, 0b010, 0b111],
    [0b111, 0b001, 0b111, 0b100, 0b111],
    [0b111, 0b001, 0b111, 0b001, 0b111],
    [0b101, 0b101, 0b111, 0b001, 0b001],
    [0b111, 0b100, 0b111, 0b001, 0b111],
    [0b111, 0b100, 0b111, 0b101, 0b111],
    [0b111, 0b001, 0b001, 0b001, 0b001],
    [0b111, 0b101, 0b111, 0b101, 0b111],
    [0b111, 0b101, 0b111, 0b001, 0b111],
];

/// The states (0: after the reset, t: after step t) a tile's `n` frames show: the first to the last, evenly.
fn tile_steps(steps: u32, n: usize) -> Vec<u32> {
    match n {
        0 => Vec::new(),
        1 => vec![steps / 2],
        _ => (0..n).map(|k| (k as u64 * steps as u64 / (n as u64 - 1)) as u32).collect(),
    }
}

/// One skill's tile: its frames and how far it moved forward (m).
pub struct Tile {
    skill: u32,
    frames: Vec<Image>,
    forward: f64,
}

/// One tile per rollout, in the order given, `columns` per row with 4-px gaps: the skill's number
/// top-left, the metres it moved forward bottom-left (the camera follows the torso, so the frames
/// alone do not show a run).
pub fn contact_sheet(tiles: &[Tile], columns: usize) -> Image {
    let Some(first) = tiles.iter().find(|t| !t.frames.is_empty()) else { return Image::new(1, 1) };
    let (fw, fh) = (first.frames[0].width, first.frames[0].height);
    let per_tile = tiles.iter().map(|t| t.frames.len()).max().unwrap_or(1);
    let (tw, th, gap) = (fw * per_tile, fh, 4);
    let columns = columns.clamp(1, tiles.len());
    let rows = tiles.len().div_ceil(columns);
    let mut sheet = Image::new(columns * (tw + gap) + gap, rows * (th + gap) + gap);
    let scale = (fh / 60).max(2);
    for (k, tile) in tiles.iter().enumerate() {
        let (x0, y0) = (gap + (k % columns) * (tw + gap), gap + (k / columns) * (th + gap));
        for (f, frame) in tile.frames.iter().enumerate() {
            sheet.blit(frame, x0 + f * fw, y0);
        }
        sheet.label(&tile.skill.to_string(), x0 + 2, y0 + 2, scale);
        let metres = match tile.forward.round() as i64 {
            0 => "0".to_string(),
            m => format!("{m:+}"),
        };
        sheet.label(&metres, x0 + 2, (y0 + fh).saturating_sub(7 * scale + 2), scale);
    }
    sheet
}

/// What `render` drew.
pub struct Rendered {
    sheet: PathBuf,
    gifs: Vec<PathBuf>,
}

/// The checkpoint of a run directory (its newest) or a checkpoint file, and the run's config from
/// its header.
pub fn run_checkpoint(target: &Path) -> Result<RunCheckpoint> {
    let path = if target.is_dir() { target.join(learner::run_dir::CHECKPOINT_FILE) } else { target.to_path_buf() };
    if !path.exists() {
        bail!("{}: no checkpoint (a run directory holds {})", path.display(), learner::run_dir::CHECKPOINT_FILE);
    }
    // Read once: everything taken from it (header, agent, discriminator) is of the same file.
    let checkpoint = common::checkpoint::Checkpoint::read(&path)?;
    let header = learner::stored::header(&checkpoint, &path)?;
    Ok(RunCheckpoint { path, checkpoint, header })
}

/// A run's checkpoint, read, with its header.
pub struct RunCheckpoint {
    pub path: PathBuf,
    pub checkpoint: common::checkpoint::Checkpoint,
    pub header: learner::stored::Header,
}

impl RunCheckpoint {
    /// Its agent, shaped as its run's config says.
    pub fn agent(&self) -> Result<learner::sac::SacNets> {
        learner::stored::agent_of(&self.checkpoint, &self.path, &self.header.config)
    }
}

/// The run config and agent of a run directory (its newest checkpoint) or a checkpoint file.
pub fn load_agent(target: &Path) -> Result<(Config, learner::sac::SacNets)> {
    let run = run_checkpoint(target)?;
    let agent = run.agent()?;
    Ok((run.header.config, agent))
}

/// Rolls out the spec's skills of the agent at `target` and writes `out/sheet.png`,
/// `out/skill<Z>[_ep<E>].gif` and `out/render.json`.
pub fn render(target: &Path, spec: &RenderSpec, out: &Path) -> Result<Rendered> {
    let (mut config, agent) = load_agent(target)?;
    // A policy without skills (mode sac) rolls out as "skill 0", as its validation does.
    let num_skills = (config.num_skills() as u32).max(1);
    let skills: Vec<u32> = if spec.skills.is_empty() { (0..num_skills).collect() } else { spec.skills.clone() };
    if let Some(z) = skills.iter().enumerate().find_map(|(i, z)| skills[..i].contains(z).then_some(z)) {
        bail!("--skills lists skill {z} more than once (each skill's GIF and tile is drawn once)");
    }
    if let Some(z) = skills.iter().find(|&&z| z >= num_skills) {
        match config.num_skills() {
            0 => bail!(
                "skill {z} does not exist: the agent has no skills (mode {}); its one policy is skill 0",
                config.mode.name()
            ),
            n => bail!("skill {z} does not exist: the agent has {n} skills (0-{})", n - 1),
        }
    }
    if let Some(steps) = spec.steps {
        config.train.eval_max_steps = steps;
    }
    let steps = config.train.eval_max_steps;
    let mut probe = Env::new(&config.env)?;
    let mut painter = Painter::new(&mut probe, config.env.kind, spec.width, spec.height)?;
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let critic = Some(common::nets::policy::Critic { net: &agent.q, params: &agent.q_params });
    let at = tile_steps(steps, spec.tile_frames);
    let (mut tiles, mut gifs) = (Vec::new(), Vec::new());
    let tasks: [Task; 0] = [];
    for &z in &skills {
        crate::stop::check(|| format!("drawing {}", target.display()), || "nothing of it is kept".into())?;
        let mut clips: Vec<Option<Gif>> = Vec::new();
        for e in 0..spec.episodes {
            if spec.gif_every == 0 {
                clips.push(None);
                continue;
            }
            let name = if spec.episodes == 1 { format!("skill{z}.gif") } else { format!("skill{z}_ep{e}.gif") };
            let path = out.join(name);
            clips.push(Some(Gif::create(&path, spec.width, spec.height, probe.dt() * spec.gif_every as f64)?));
            gifs.push(path);
        }
        let mut counts = vec![0u32; spec.episodes];
        let mut frames: Vec<Image> = Vec::new();
        // The first episode's torso x at its reset and its last state.
        let (mut x_start, mut x_end) = (0.0, 0.0);
        let mut failure: Option<anyhow::Error> = None;
        let eval = EvalSpec { skills: &[z], tasks: &tasks, discs: &[], episodes: spec.episodes, record: false, critic };
        let mut watch = |i: usize, env: &mut Env| {
            let t = counts[i];
            counts[i] += 1;
            if i == 0 {
                x_end = env.qpos()[0];
                if t == 0 {
                    x_start = x_end;
                }
            }
            let want_gif = clips[i].is_some() && t.is_multiple_of(spec.gif_every.max(1));
            let want_tile = i == 0 && at.contains(&t);
            if failure.is_some() || !(want_gif || want_tile) {
                return;
            }
            let drawn = painter.draw(env).and_then(|rgb| {
                if let Some(g) = clips[i].as_mut().filter(|_| want_gif) {
                    g.push(&rgb)?;
                }
                if want_tile {
                    frames.push(Image { width: spec.width as usize, height: spec.height as usize, rgb });
                }
                Ok(())
            });
            failure = failure.take().or(drawn.err());
        };
        evaluate_watched(&config, &agent.policy, &agent.policy_params, &eval, spec.seed, &mut watch)?;
        if let Some(e) = failure {
            return Err(e);
        }
        // An episode that ended early (a fallen ant) repeats its last frame.
        while frames.len() < at.len() && !frames.is_empty() {
            frames.push(frames[frames.len() - 1].clone());
        }
        tiles.push(Tile { skill: z, frames, forward: x_end - x_start });
    }
    let sheet = out.join("sheet.png");
    contact_sheet(&tiles, spec.sheet_columns).save_png(&sheet)?;
    let doc = json!({
        // Where the run is as seen from here: a pipeline directory copied elsewhere still names it.
        "target": common::paths::relative_to(target, out).display().to_string(),
        "env": config.env.kind.name(),
        "skills": skills,
        "forward_m": tiles.iter().map(|t| t.forward).collect::<Vec<_>>(),
        "episodes": spec.episodes,
        "steps": steps,
        "size": [spec.width, spec.height],
        "gif_every": spec.gif_every,
        "tile_steps": at,
        "sheet_columns": spec.sheet_columns,
        "seed": spec.seed,
    });
    common::files::write_atomic(&out.join("render.json"), (serde_json::to_string_pretty(&doc)? + "\n").as_bytes())?;
    Ok(Rendered { sheet, gifs })
}

/// `launcher render`: each skill's deterministic rollout drawn offscreen (MuJoCo's renderer
/// through EGL): an animated GIF per rollout and a contact sheet PNG, one tile per skill.
#[derive(clap::Args)]
pub struct RenderArgs {
    /// A run directory (its newest checkpoint) or a learner checkpoint file.
    target: PathBuf,
    /// Skills to draw, e.g. --skills 0,7,12 (default: all).
    #[arg(long, value_delimiter = ',')]
    skills: Vec<u32>,
    /// Episodes per skill (a GIF each; the sheet shows the first), 1-100.
    #[arg(long, default_value_t = 1, value_parser = crate::args::count::<1, 100>)]
    episodes: usize,
    /// Episode length (default: the run's validation length).
    #[arg(long)]
    steps: Option<u32>,
    /// Frame size, WIDTHxHEIGHT.
    #[arg(long, default_value = "240x180", value_parser = crate::args::parse_size)]
    size: (u32, u32),
    /// A GIF frame every K env steps (0: the sheet only), up to 1000.
    #[arg(long, default_value_t = 4, value_parser = crate::args::count::<0, 1000>)]
    gif_every: usize,
    /// Frames per sheet tile, 1-64.
    #[arg(long, default_value_t = 4, value_parser = crate::args::count::<1, 64>)]
    tile_frames: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long)]
    out: PathBuf,
}

impl RenderArgs {
    pub fn run(self) -> Result<()> {
        let spec = RenderSpec {
            skills: self.skills,
            episodes: self.episodes,
            steps: self.steps,
            width: self.size.0,
            height: self.size.1,
            gif_every: self.gif_every as u32,
            tile_frames: self.tile_frames,
            seed: self.seed,
            ..Default::default()
        };
        let drawn = render(&self.target, &spec, &self.out)?;
        common::out!("{}: {} GIFs and {}", self.out.display(), drawn.gifs.len(), drawn.sheet.display())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    /// Mean RGB of the frame's bottom quarter (the floor under the agent).
    fn floor_colour(frame: &[u8], width: usize, height: usize) -> [f64; 3] {
        let rows = &frame[3 * width * (height * 3 / 4)..];
        let n = (rows.len() / 3) as f64;
        let mut sum = [0.0; 3];
        for px in rows.chunks_exact(3) {
            (0..3).for_each(|c| sum[c] += px[c] as f64);
        }
        sum.map(|s| s / n)
    }

    /// A 64×48 frame of the cheetah standing at `x` m, the floor wide (`Painter::new`) or as the
    /// model has it.
    fn cheetah_at(x: f64, wide: bool) -> Vec<u8> {
        use common::sim::env::{Env, EnvKind, EnvSpec};
        let mut env = Env::new(&EnvSpec::new(EnvKind::HalfCheetah)).unwrap();
        let mut obs = vec![0.0; 64];
        env.reset(&mut obs);
        let (nq, nv) = common::sim::env::state_dims(EnvKind::HalfCheetah);
        let mut qpos = vec![0.0; nq];
        qpos[0] = x;
        env.set_state(&qpos, &vec![0.0; nv]).unwrap();
        let mut painter = super::Painter::with_floor(&mut env, EnvKind::HalfCheetah, 64, 48, wide).unwrap();
        painter.draw(&mut env).unwrap()
    }

    #[test]
    fn the_floor_is_under_the_agent_far_beyond_the_models_plane() {
        let colours: Vec<[f64; 3]> = [0.0, 100.0, 1000.0].map(|x| floor_colour(&cheetah_at(x, true), 64, 48)).to_vec();
        // The checkered floor's mean colour wherever the runner is: the model's plane ends at 40 m,
        // beyond it the frame's lower part was the grey background (mean 68, 68, 68 here).
        for c in &colours[1..] {
            let diff: f64 = c.iter().zip(&colours[0]).map(|(a, b)| (a - b).abs()).sum();
            assert!(diff < 15.0, "{c:?} vs {:?}", colours[0]);
        }
    }

    #[test]
    fn the_wide_floor_has_the_models_checker_squares() {
        let frame = cheetah_at;
        // Mean absolute difference per byte of the frames' lower halves (the floor).
        let apart = |a: &[u8], b: &[u8]| {
            let half = a.len() / 2;
            a[half..].iter().zip(&b[half..]).map(|(x, y)| (*x as f64 - *y as f64).abs()).sum::<f64>() / half as f64
        };
        let own = frame(0.0, false);
        let (wide_0, wide_100) = (frame(0.0, true), frame(100.0, true));
        // 100 m is 75 whole checker periods (60 repeats over the model's 80 m): the same squares,
        // only the far floor beyond the model's 40 m differs. (Session 15's floor, its repeat
        // scaled in the model the scene is not drawn from, was 94 apart here: squares 50× too big.)
        let (at_0, at_100) = (apart(&own, &wide_0), apart(&own, &wide_100));
        assert!(at_0 < 1.0 && at_100 < 3.0, "{at_0} {at_100}");
        // Half a period on (one square, 0.667 m) the squares swap colours.
        let swapped = apart(&own, &frame(100.0 + 2.0 / 3.0, true));
        assert!(swapped > 30.0, "{swapped}");
    }

    use super::*;

    #[test]
    fn tiles_spread_their_frames_from_the_first_step_to_the_last() {
        assert_eq!(tile_steps(1000, 4), [0, 333, 666, 1000]);
        assert_eq!(tile_steps(1000, 1), [500]);
        assert!(tile_steps(999, 0).is_empty());
    }

    #[test]
    fn a_sheet_places_tiles_row_major_with_gaps() {
        let frame = |v: u8| Image { width: 2, height: 3, rgb: vec![v; 18] };
        let tiles: Vec<Tile> =
            (0..3).map(|z| Tile { skill: z, frames: vec![frame(10 * z as u8), frame(1)], forward: -1.0 }).collect();
        let sheet = contact_sheet(&tiles, 2);
        // 2 columns of 4-px tiles with 4-px gaps; 2 rows of 3-px tiles.
        assert_eq!((sheet.width, sheet.height), (2 * (4 + 4) + 4, 2 * (3 + 4) + 4));
    }
}
