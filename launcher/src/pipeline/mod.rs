//! `launcher pipeline CONFIG`: the thesis's chain for every seed, one run directory per stage
//! under `DIR/seed<S>/`:
//!
//! ```text
//! diayn ─┬─ distill ─┬─ curriculum (students → original) ─┬─ finetune_<agent>, herf_<agent>
//!        │           ├─ distilled  (one student only)     │
//!        │           └─ profile    (reward profiles)      │
//!        └─ retrain  (original, fresh agent) ─────────────┘
//!                                          (agent random: no input, a fresh policy)
//! ```
//!
//! The config is an experiment config (the DIAYN stage's) plus a `[pipeline]` section; each stage
//! is that config with its mode and inputs set (typed edits of `Config`), then its kind's
//! `[pipeline.set]`. A stage whose directory holds `summary.json` and the same config is reused,
//! so a stopped pipeline resumes at the first missing stage; an
//! unfinished stage of the same config continues from its last checkpoint; an unfinished stage
//! of another config is moved aside (`<stage>.incomplete-<unix time>`), never deleted.

pub mod command;
pub mod cost;
pub mod herf_mean;
pub mod schedule;
pub mod slurm;
pub mod stages;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use common::config::{Alpha, Config, ConfigFile, CurriculumConfig, ModeName};
use common::files::write_atomic;
use learner::run_dir::CHECKPOINT_FILE;
use serde::Deserialize;

/// The `[pipeline]` section.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineConfig {
    pub seeds: Vec<u64>,
    /// Actor processes per run; 0 runs each stage inline (one process, bit-identical per seed).
    #[serde(default)]
    actors: u32,
    /// Student widths the curriculum climbs, in order, before the original discriminator
    /// (the thesis: [20]; a multi-level curriculum: [20, 80, 300]). Each must be a distilled width.
    #[serde(default = "default_curriculum_widths")]
    curriculum_widths: Vec<usize>,
    /// Epochs after which the curriculum moves to its next discriminator (one per student).
    switch_epochs: Vec<usize>,
    /// The student the `distilled` stage trains on alone (default: the first curriculum width).
    distilled_width: Option<usize>,
    /// The task of the `finetune_*` stages ("env" = the env's own reward, or a HERF task name).
    #[serde(default = "common::config::default_task")]
    pub finetune_task: String,
    /// Whose policies are fine-tuned: any of diayn, retrain, curriculum, distilled, and random
    /// (a randomly initialised agent, the baseline).
    #[serde(default = "default_finetune_agents")]
    pub finetune_agents: Vec<String>,
    /// Whose policies run the HERF benchmark (half_cheetah only; empty to skip).
    #[serde(default = "default_herf_agents")]
    pub herf_agents: Vec<String>,
    /// How HERF trains its 25 tasks: "together", in one network (the thesis, section 10.6, "to
    /// save time in benchmarking"), or "apart": each task a fine-tuning run of its own from the
    /// skill HERF's scoring gives it (CLAD-pytorch's `single_skill` HERF, `algos/diayn_herf.py`
    /// `on_sanity_check_start`), 25 times the compute. Apart, stage `herf_<agent>` is the mean of
    /// its stages `herf_<agent>/<task>`.
    #[serde(default)]
    pub herf_training: HerfTraining,
    /// α of the fresh agents (retrain, curriculum, distilled) (the thesis: 1.0).
    #[serde(default = "one")]
    retrain_alpha: f32,
    /// α of fine-tuning and HERF: the thesis's 1.0, or "auto" (learned toward
    /// `sac.target_entropy`, beyond the thesis: at 1.0 and reward scale 1 a fine-tuned policy
    /// stays near its largest entropy for the first hundreds of epochs, docs/evidence/finetune_ab).
    #[serde(default = "alpha_one")]
    finetune_alpha: Alpha,
    /// Epochs per stage kind (diayn, distill, retrain, curriculum, distilled, finetune, herf);
    /// a kind not listed keeps `train.epochs`.
    #[serde(default)]
    epochs: BTreeMap<String, usize>,
    /// Extra `key=value` overrides per stage kind, e.g. `herf = ["train.eval_every=50"]`.
    #[serde(default)]
    set: BTreeMap<String, Vec<String>>,
    #[serde(default)]
    pub profile: learner::profile::ProfileSpec,
    /// Printed at the top of the report: what this budget can and cannot show.
    pub note: Option<String>,
    /// `--executor slurm`: extra `sbatch` options for every stage's job, e.g. `["--mem=8G"]`.
    #[serde(default)]
    sbatch: Vec<String>,
}

fn default_curriculum_widths() -> Vec<usize> {
    vec![20]
}
fn default_finetune_agents() -> Vec<String> {
    ["diayn", "retrain", "curriculum", "random"].map(String::from).to_vec()
}
fn default_herf_agents() -> Vec<String> {
    ["diayn", "retrain", "curriculum", "random"].map(String::from).to_vec()
}
fn one() -> f32 {
    1.0
}
fn alpha_one() -> Alpha {
    Alpha::Fixed(1.0)
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HerfTraining {
    #[default]
    Together,
    Apart,
}

/// What a stage does. Its name (snake case) is the key of `[pipeline.epochs]` and `[pipeline.set]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, strum::EnumIter, strum::IntoStaticStr)]
#[strum(serialize_all = "snake_case")]
pub enum StageKind {
    Diayn,
    Distill,
    /// Reward profiles: no training run.
    Profile,
    Retrain,
    Curriculum,
    /// A curriculum of one stage: the student alone.
    Distilled,
    Finetune,
    /// HERF's tasks together (mode herf), or one task apart (mode finetune on it).
    Herf,
    /// The mean of HERF's tasks trained apart: no training run.
    HerfMean,
}

/// What running a stage is: a training run (`launcher run`), or one of the two stages that
/// compute from finished runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StageWork {
    Train,
    Profile,
    HerfMean,
}

impl StageKind {
    /// Every kind, in the order the enum lists them.
    pub fn all() -> impl Iterator<Item = StageKind> {
        <StageKind as strum::IntoEnumIterator>::iter()
    }

    pub fn name(self) -> &'static str {
        self.into()
    }

    /// The stage of this kind for pre-trained agent `agent` (`finetune_retrain`, `herf_random`).
    pub fn of_agent(self, agent: &str) -> String {
        format!("{}_{agent}", self.name())
    }

    pub fn work(self) -> StageWork {
        match self {
            StageKind::Profile => StageWork::Profile,
            StageKind::HerfMean => StageWork::HerfMean,
            StageKind::Diayn
            | StageKind::Distill
            | StageKind::Retrain
            | StageKind::Curriculum
            | StageKind::Distilled
            | StageKind::Finetune
            | StageKind::Herf => StageWork::Train,
        }
    }

    /// Kinds that are a training run (`launcher run`); the profile and HERF-mean stages are not.
    pub fn runs(self) -> bool {
        self.work() == StageWork::Train
    }

    /// The kinds that are training runs, by name.
    fn run_names() -> Vec<&'static str> {
        Self::all().filter(|k| k.runs()).map(Self::name).collect()
    }
}
const AGENTS: [&str; 5] = ["diayn", "retrain", "curriculum", "distilled", "random"];

/// A pipeline file: the base experiment config and its `[pipeline]` section.
pub struct Pipeline {
    pub path: PathBuf,
    /// The config without `[pipeline]`, as TOML text, with `mode = "diayn"`.
    base: String,
    /// The base config with every section it gives: the later stages' modes read theirs.
    pub base_config: ConfigFile,
    pub settings: PipelineConfig,
}

/// One stage of one seed.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage {
    /// Directory name under `seed<S>/`: `diayn`, `finetune_retrain`, ...
    pub name: String,
    /// `Finetune` for `finetune_retrain`.
    pub kind: StageKind,
    /// Stages whose outputs this one reads.
    needs: Vec<String>,
    /// A HERF task trained apart (`herf_<agent>/<task>`).
    pub task: Option<String>,
}

impl Stage {
    /// Whether `--only NAMES` selects this stage: by its name, or a HERF task trained apart by its
    /// HERF stage's name (`--only herf_diayn` runs its tasks and their mean).
    pub fn selected_by(&self, only: &[String]) -> bool {
        let parent = self.name.split_once('/').map(|(p, _)| p);
        only.is_empty() || only.iter().any(|o| *o == self.name || Some(o.as_str()) == parent)
    }
}

impl Pipeline {
    /// `runs/<config name>`: a pipeline's directory unless one is given (stable, so a rerun resumes).
    pub fn default_dir(config: &Path) -> PathBuf {
        let stem = config.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "pipeline".into());
        PathBuf::from("runs").join(stem)
    }

    pub fn load(path: &Path, seeds: Option<Vec<u64>>) -> Result<Self> {
        let name = path.display().to_string();
        let text = common::files::read_text(path).with_context(|| format!("{name}: cannot read"))?;
        let mut table: toml::Table =
            text.parse().map_err(|e: toml::de::Error| anyhow::anyhow!("{name}: not valid TOML: {}", e.message()))?;
        let Some(section) = table.remove("pipeline") else {
            bail!("{name}: no [pipeline] section (see configs/quickstart.toml)");
        };
        let mut settings: PipelineConfig = serde_path_to_error::deserialize(section).map_err(|e| {
            let key = match e.path().to_string() {
                root if root == "." => String::new(),
                key => format!(".{key}"),
            };
            anyhow::anyhow!("{name}: pipeline{key}: {}", e.into_inner().message())
        })?;
        if let Some(seeds) = seeds {
            crate::args::distinct("--seeds", &seeds)?;
            settings.seeds = seeds;
        }
        match table.get("mode").and_then(|m| m.as_str()) {
            None | Some("diayn") => {}
            Some(other) => {
                bail!("{name}: mode: a pipeline config describes the DIAYN stage (mode = \"diayn\"), not {other}")
            }
        }
        table.insert("mode".into(), "diayn".into());
        let base = toml::to_string(&table).expect("a TOML table serialises");
        let base_config = ConfigFile::parse(&base, &name, &[])?;
        let pipeline = Pipeline { path: path.to_path_buf(), base, base_config, settings };
        pipeline.validate().map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
        Ok(pipeline)
    }

    fn validate(&self) -> Result<(), String> {
        let s = &self.settings;
        let distilled = &self.distilled_widths();
        if s.seeds.is_empty() {
            return Err("pipeline.seeds must list at least one seed".into());
        }
        let lists = [
            crate::args::distinct("pipeline.seeds", &s.seeds),
            crate::args::distinct("pipeline.curriculum_widths", &s.curriculum_widths),
            crate::args::distinct("pipeline.finetune_agents", &s.finetune_agents),
            crate::args::distinct("pipeline.herf_agents", &s.herf_agents),
        ];
        if let Some(e) = lists.into_iter().find_map(Result::err) {
            return Err(e.to_string());
        }
        if let Some(w) = s.curriculum_widths.iter().chain(&s.distilled_width).find(|w| !distilled.contains(w)) {
            return Err(format!("pipeline: width {w} is not one of distill.widths {distilled:?}"));
        }
        if s.curriculum_widths.is_empty() {
            return Err("pipeline.curriculum_widths must list at least one student width".into());
        }
        if s.switch_epochs.len() != s.curriculum_widths.len() {
            return Err(format!(
                "pipeline.switch_epochs needs one entry per curriculum width ({}), not {}",
                s.curriculum_widths.len(),
                s.switch_epochs.len()
            ));
        }
        if let Some(a) = s.finetune_agents.iter().chain(&s.herf_agents).find(|a| !AGENTS.contains(&a.as_str())) {
            return Err(format!("pipeline: agent {a} is not one of {AGENTS:?}"));
        }
        let run_kinds = StageKind::run_names();
        if let Some(k) = s.epochs.keys().chain(s.set.keys()).find(|k| !run_kinds.contains(&k.as_str())) {
            return Err(format!("pipeline: stage kind {k} is not one of {run_kinds:?}"));
        }
        if s.actors > 16 {
            return Err("pipeline.actors must be at most 16".into());
        }
        for (kind, sets) in &s.set {
            let Some(kind) = StageKind::all().find(|k| k.name() == kind) else { continue };
            let taken = self.keys_set_for(kind);
            crate::args::sets_not_taken(sets, &taken).map_err(|e| format!("pipeline.set.{}: {e}", kind.name()))?;
        }
        // Every stage's config must be valid before anything runs.
        let root = Path::new("DIR");
        for stage in self.stages() {
            if stage.kind.runs() {
                self.stage_config(root, s.seeds[0], &stage).map_err(|e| format!("stage {}: {e:#}", stage.name))?;
            }
        }
        Ok(())
    }

    /// The config keys `stage_config` sets for a stage of `kind`, with the pipeline setting each
    /// comes from: a `[pipeline.set]` override of one would silently win over it. (`sac.alpha`
    /// is not one: a kind's own α in `[pipeline.set]` is how a config gives HERF another α than
    /// fine-tuning, configs/quickstart.toml.)
    fn keys_set_for(&self, kind: StageKind) -> Vec<(&'static str, &'static str)> {
        let mut keys = vec![("seed", "pipeline.seeds (or --seeds)"), ("mode", "the stage's kind")];
        if self.settings.epochs.contains_key(kind.name()) {
            keys.push(("train.epochs", "pipeline.epochs"));
        }
        let fresh = [("retrain.discriminator", "the pipeline (its DIAYN stage)")];
        let curriculum = [
            ("curriculum.discriminators", "pipeline.curriculum_widths"),
            ("curriculum.switch_epochs", "pipeline.switch_epochs"),
        ];
        match kind {
            StageKind::Diayn | StageKind::Profile | StageKind::HerfMean => {}
            StageKind::Distill => keys.push(("distill.teacher", "the pipeline (its DIAYN stage)")),
            StageKind::Retrain => keys.extend(fresh),
            StageKind::Curriculum | StageKind::Distilled => keys.extend(fresh.into_iter().chain(curriculum)),
            StageKind::Finetune | StageKind::Herf => {
                keys.push(("finetune.policy", "pipeline.finetune_agents / herf_agents"));
                if kind == StageKind::Finetune {
                    keys.push(("task", "pipeline.finetune_task"));
                }
            }
        }
        keys
    }

    /// Every stage of a seed, each after the stages it needs.
    pub fn stages(&self) -> Vec<Stage> {
        let s = &self.settings;
        let stage = |name: &str, kind, needs: &[&str]| Stage {
            name: name.to_string(),
            kind,
            needs: needs.iter().map(|n| n.to_string()).collect(),
            task: None,
        };
        let mut out = vec![
            stage("diayn", StageKind::Diayn, &[]),
            stage("distill", StageKind::Distill, &["diayn"]),
            stage("profile", StageKind::Profile, &["diayn", "distill"]),
            stage("retrain", StageKind::Retrain, &["diayn"]),
            stage("curriculum", StageKind::Curriculum, &["diayn", "distill"]),
            stage("distilled", StageKind::Distilled, &["diayn", "distill"]),
        ];
        for (kind, agents) in [(StageKind::Finetune, &s.finetune_agents), (StageKind::Herf, &s.herf_agents)] {
            if kind == StageKind::Herf && self.base_config.env.kind != common::sim::env::EnvKind::HalfCheetah {
                continue;
            }
            for a in agents {
                let needs: &[&str] = if a == "random" { &[] } else { &[a.as_str()] };
                let name = kind.of_agent(a);
                if kind == StageKind::Herf && s.herf_training == HerfTraining::Apart {
                    let tasks: Vec<Stage> = common::sim::tasks::HERF_TASKS
                        .iter()
                        .map(|t| Stage {
                            task: Some(t.name.to_string()),
                            ..stage(&format!("{name}/{}", t.name), kind, needs)
                        })
                        .collect();
                    let task_names: Vec<&str> = tasks.iter().map(|t| t.name.as_str()).collect();
                    let mean = stage(&name, StageKind::HerfMean, &task_names);
                    out.extend(tasks);
                    out.push(mean);
                } else {
                    out.push(stage(&name, kind, needs));
                }
            }
        }
        out
    }

    /// The experiment config of a run stage of `seed` with its outputs under `root`: the base
    /// config with the stage's mode and inputs set, then the stage kind's `[pipeline.set]`.
    pub fn stage_config(&self, root: &Path, seed: u64, stage: &Stage) -> Result<Config> {
        let s = &self.settings;
        let dir = seed_dir(root, seed);
        let path = |stage: &str, file: &str| dir.join(stage).join(file);
        let original = path("diayn", CHECKPOINT_FILE);
        let student = |w: usize| path("distill", &learner::objective::distill::student_file(w));
        let kind = stage.kind;
        if !kind.runs() {
            bail!("stage {} has no experiment config", stage.name);
        }
        let edit = |c: &mut ConfigFile| {
            c.seed = seed;
            if let Some(&e) = s.epochs.get(kind.name()) {
                c.train.epochs = e;
            }
            // A fresh agent on frozen discriminators, validated on the original.
            let fresh_agent = |c: &mut ConfigFile, mode: ModeName| {
                c.mode = mode;
                c.retrain.discriminator = Some(original.clone());
                c.sac.alpha = Alpha::Fixed(s.retrain_alpha);
            };
            // The pre-trained agent the stage needs (none: a random one), on tasks.
            let fine_tune = |c: &mut ConfigFile, mode: ModeName| {
                c.mode = mode;
                if let Some(agent) = stage.needs.first() {
                    c.finetune.get_or_insert_default().policy = Some(path(agent, CHECKPOINT_FILE));
                }
                c.sac.alpha = s.finetune_alpha;
            };
            match kind {
                StageKind::Diayn | StageKind::Profile | StageKind::HerfMean => {}
                StageKind::Distill => {
                    c.mode = ModeName::Distill;
                    c.distill.get_or_insert_default().teacher = Some(original.clone());
                }
                StageKind::Retrain => fresh_agent(c, ModeName::Retrain),
                StageKind::Curriculum => {
                    c.curriculum = Some(CurriculumConfig {
                        discriminators: s
                            .curriculum_widths
                            .iter()
                            .map(|&w| student(w))
                            .chain([original.clone()])
                            .collect(),
                        switch_epochs: s.switch_epochs.clone(),
                    });
                    fresh_agent(c, ModeName::Curriculum);
                }
                StageKind::Distilled => {
                    c.curriculum = Some(CurriculumConfig {
                        discriminators: vec![student(s.distilled_width.unwrap_or(s.curriculum_widths[0]))],
                        switch_epochs: Vec::new(),
                    });
                    fresh_agent(c, ModeName::Curriculum);
                }
                StageKind::Finetune => {
                    fine_tune(c, ModeName::Finetune);
                    c.task = s.finetune_task.clone();
                }
                // One HERF task apart: fine-tuning on it; scoring the skills on it alone picks
                // the skill HERF's scoring gives it (the same rollouts).
                StageKind::Herf => match &stage.task {
                    Some(task) => {
                        fine_tune(c, ModeName::Finetune);
                        c.task = task.clone();
                    }
                    None => fine_tune(c, ModeName::Herf),
                },
            }
        };
        let sets: Vec<String> = s.set.get(kind.name()).into_iter().flatten().cloned().collect();
        Ok(self.base_config.edited(&self.path.display().to_string(), edit, &sets)?)
    }

    /// Epochs of a run stage (its kind's `[pipeline.epochs]`, else `train.epochs`).
    pub fn stage_epochs(&self, stage: &Stage) -> usize {
        self.settings.epochs.get(stage.kind.name()).copied().unwrap_or(self.base_config.train.epochs)
    }

    /// This pipeline cut down to measure its rates (`--plan`): one seed; every stage 3 epochs
    /// (the curriculum one more per switch, each after one epoch), validated only in the last, so
    /// the epoch before it is a pure training epoch with updates; distillation starts its updates
    /// after 10 samples per skill.
    pub fn for_calibration(&self) -> Pipeline {
        let mut settings = self.settings.clone();
        settings.seeds.truncate(1);
        let n = settings.curriculum_widths.len();
        settings.switch_epochs = (1..=n).collect();
        settings.epochs = StageKind::run_names().into_iter().map(|k| (k.to_string(), 3)).collect();
        settings.epochs.insert("curriculum".into(), n + 2);
        // The calibration's settings take the place of the stage's own of the same key (a
        // thesis config validates fine-tuning every epoch: `train.eval_every=1`).
        let mut set = |kind: &str, arg: &str| {
            let sets = settings.set.entry(kind.to_string()).or_default();
            sets.retain(|s| common::config::override_key(s) != common::config::override_key(arg));
            sets.push(arg.to_string());
        };
        for kind in StageKind::run_names() {
            set(kind, "train.eval_every=1000");
            set(kind, "train.log_mcap=false");
        }
        set("distill", "distill.samples_per_skill=10");
        Pipeline { path: self.path.clone(), base: self.base.clone(), base_config: self.base_config.clone(), settings }
    }

    /// Stages at once by default: the cores over what one stage uses (its learner's threads and
    /// its actor processes).
    pub fn default_jobs(&self) -> usize {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let per_stage = self.base_config.train.threads + self.settings.actors as usize;
        (cores / per_stage.max(1)).max(1)
    }

    /// The widths of the distilled students (`distill.widths` of the base config).
    pub fn distilled_widths(&self) -> Vec<usize> {
        self.base_config.distill.clone().unwrap_or_default().widths
    }

    /// Checks `only` and creates `root` with a copy of the pipeline config.
    pub fn prepare(&self, root: &Path, only: &[String]) -> Result<()> {
        let stages = self.stages();
        if let Some(name) = only.iter().find(|n| !stages.iter().any(|s| &s.name == *n)) {
            // HERF's tasks trained apart are named once, not 25 times per agent.
            let mut names: Vec<&str> = stages.iter().filter(|s| s.task.is_none()).map(|s| s.name.as_str()).collect();
            if stages.iter().any(|s| s.task.is_some()) {
                names.push("herf_<agent>/<task> for each HERF task");
            }
            bail!("--only {name}: no such stage; stages are {}", names.join(", "));
        }
        std::fs::create_dir_all(root).with_context(|| format!("{}: cannot create", root.display()))?;
        let copy = common::files::read(&self.path)?;
        write_atomic(&root.join("pipeline.toml"), &copy)?;
        Ok(())
    }

    /// What the profile stage of `seed` reads.
    pub fn profile_input(&self, root: &Path, seed: u64) -> Result<learner::profile::ProfileInput> {
        let seed_dir = seed_dir(root, seed);
        let config = self.stage_config(root, seed, &self.stages()[0])?;
        let mut discs = vec![("original".to_string(), seed_dir.join("diayn").join(CHECKPOINT_FILE))];
        for w in self.distilled_widths() {
            discs.push((format!("w{w}"), seed_dir.join("distill").join(learner::objective::distill::student_file(w))));
        }
        Ok(learner::profile::ProfileInput {
            config,
            policy: seed_dir.join("diayn").join(CHECKPOINT_FILE),
            discriminators: discs,
            spec: self.settings.profile.clone(),
        })
    }

    /// Whether a stage's directory holds its finished result (of any config: `run_stage` refuses
    /// a finished stage of another config; a training stage's result has its config).
    pub fn stage_done(&self, root: &Path, seed: u64, stage: &Stage) -> Result<bool> {
        let dir = seed_dir(root, seed).join(&stage.name);
        match stage.kind.work() {
            StageWork::Profile => learner::profile::finished(&dir, &self.profile_input(root, seed)?),
            StageWork::HerfMean => Ok(crate::pipeline::herf_mean::done(&dir, &herf_tasks(stage))),
            StageWork::Train => {
                let target = self.stage_config(root, seed, stage)?.total_transitions();
                let finished = learner::run_dir::ended(&dir, Some(target)) == Some(learner::run_dir::Status::Finished);
                Ok(finished && dir.join(learner::run_dir::CONFIG_FILE).exists())
            }
        }
    }
}

impl Pipeline {
    /// Where a training stage's recorded config (its config.toml) differs from the one this
    /// pipeline gives it, a moved pipeline directory's input paths aside: (key, there, here).
    /// None where the stage has no recorded config yet.
    pub fn recorded_difference(&self, root: &Path, seed: u64, stage: &Stage) -> Option<(String, String, String)> {
        if !stage.kind.runs() {
            return None;
        }
        let dir = seed_dir(root, seed).join(&stage.name);
        let found = learner::run_dir::read_config(&dir).ok()?;
        let want = self.stage_config(root, seed, stage).ok()?;
        let difference = learner::run_dir::first_difference(&found, &want)?;
        relocated(&found, &want, root).is_none().then_some(difference)
    }

    /// Refuses a pipeline directory whose stages ran another config than this one gives them:
    /// what reads them (`report`) would set their numbers under this config's name.
    pub fn check_recorded(&self, root: &Path) -> Result<()> {
        for &seed in &self.settings.seeds {
            for stage in self.stages() {
                if let Some(difference) = self.recorded_difference(root, seed, &stage) {
                    let dir = seed_dir(root, seed).join(&stage.name);
                    return Err(crate::run::jobs::ran_another_config(&dir, &self.path, difference));
                }
            }
        }
        Ok(())
    }
}

/// Whether `run_stage` would reuse the stage as it stands — its directory holds its finished
/// result for the same config — checked without moving or writing anything.
pub fn reusable(p: &Pipeline, root: &Path, seed: u64, stage: &Stage) -> bool {
    if !p.stage_done(root, seed, stage).unwrap_or(false) {
        return false;
    }
    if !stage.kind.runs() {
        return true; // its finished check has matched its inputs already
    }
    let dir = seed_dir(root, seed).join(&stage.name);
    let (Ok(config), Ok(found)) = (p.stage_config(root, seed, stage), learner::run_dir::read_config(&dir)) else {
        return false;
    };
    learner::run_dir::first_difference(&found, &config).is_none() || relocated(&found, &config, root).is_some()
}

/// A stage copied with its pipeline directory (`cp -a D E`, then the pipeline on E) whose
/// config names its inputs by absolute paths (as recorded before configs named them relative to
/// their run directory, `run_dir::config_text`) names D's stages. If `found` differs from `want`
/// only in input paths (not the same files: `first_difference` compares them as such), and each
/// of its paths is `want`'s below `root` (E) placed under one same old root (D), the stage
/// is that one moved: returns `found` with `want`'s paths, and the old root.
pub fn relocated(found: &Config, want: &Config, root: &Path) -> Option<(Config, PathBuf)> {
    let (old, new) = (found.input_paths(), want.input_paths());
    if old.len() != new.len() || learner::run_dir::first_difference(found, want).is_none() {
        return None;
    }
    let mut moved = found.clone();
    moved.set_input_paths(&new);
    if learner::run_dir::first_difference(&moved, want).is_some() {
        return None;
    }
    let mut old_root = None;
    for (o, n) in old.iter().zip(&new).filter(|(o, n)| o != n) {
        let rest = n.strip_prefix(root).ok()?;
        let keep = o.components().count().checked_sub(rest.components().count())?;
        let base: PathBuf = o.components().take(keep).collect();
        if !o.ends_with(rest) || old_root.get_or_insert_with(|| base.clone()) != &base {
            return None;
        }
    }
    Some((moved, old_root?))
}

/// The task names of a HERF-mean stage (its needs are `herf_<agent>/<task>`).
pub fn herf_tasks(stage: &Stage) -> Vec<String> {
    stage.needs.iter().filter_map(|n| n.split_once('/')).map(|(_, t)| t.to_string()).collect()
}

pub fn seed_dir(root: &Path, seed: u64) -> PathBuf {
    root.join(format!("seed{seed}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::config::{Alpha, Mode};

    fn write(text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pipeline-unit-{}-{}", std::process::id(), text.len()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.toml");
        std::fs::write(&path, text).unwrap();
        path
    }

    const BASE: &str = "seed = 0\n[env]\nkind = \"half_cheetah\"\n[train]\nepochs = 10\n";

    #[test]
    fn stage_configs_chain_the_checkpoints() {
        let text = format!(
            "{BASE}[pipeline]\nseeds = [4]\ncurriculum_widths = [20, 300]\nswitch_epochs = [3, 6]\n\
             finetune_agents = [\"retrain\"]\nherf_agents = []\n[pipeline.epochs]\nfinetune = 2\n\
             [pipeline.set]\nretrain = [\"train.eval_every=5\"]\n"
        );
        let p = Pipeline::load(&write(&text), None).unwrap();
        let names: Vec<String> = p.stages().into_iter().map(|s| s.name).collect();
        assert_eq!(names, ["diayn", "distill", "profile", "retrain", "curriculum", "distilled", "finetune_retrain"]);
        let root = Path::new("out");
        let config = |name: &str| {
            let stage = p.stages().into_iter().find(|s| s.name == name).unwrap();
            p.stage_config(root, 4, &stage).unwrap()
        };
        let original = PathBuf::from("out/seed4/diayn/checkpoint.ckpt");
        let c = config("curriculum");
        assert_eq!(c.seed, 4);
        let students = ["out/seed4/distill/student_w20.ckpt", "out/seed4/distill/student_w300.ckpt"].map(PathBuf::from);
        let discriminators = [&students[..], std::slice::from_ref(&original)].concat();
        assert_eq!(c.mode, Mode::Curriculum(CurriculumConfig { discriminators, switch_epochs: vec![3, 6] }));
        assert_eq!((c.sac.alpha, c.train.epochs), (Alpha::Fixed(1.0), 10));
        let d = config("distilled");
        let discriminators = vec![students[0].clone()];
        assert_eq!(d.mode, Mode::Curriculum(CurriculumConfig { discriminators, switch_epochs: vec![] }));
        assert_eq!(d.retrain.discriminator.as_ref(), Some(&original));
        assert_eq!(config("retrain").train.eval_every, 5);
        let f = config("finetune_retrain");
        assert_eq!(f.mode.fine_tuning().unwrap().policy, Some(PathBuf::from("out/seed4/retrain/checkpoint.ckpt")));
        assert_eq!((f.train.epochs, f.task.as_str(), f.sac.alpha), (2, "env", Alpha::Fixed(1.0)));
        assert_eq!(config("diayn").sac.alpha, Alpha::Fixed(0.1));
    }

    /// The shipped thesis config for ant runs every stage as CLAD-pytorch does: Ant-v1's
    /// observation and reward, reward scale 3 in every Q target, the env's reward unscaled.
    #[test]
    fn thesis_ant_config_has_clad_pytorch_settings_in_every_stage() {
        use common::sim::env::{EnvKind, ObsLayout, RewardForm};
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/thesis/ant.toml");
        let p = Pipeline::load(&path, None).unwrap();
        let names: Vec<String> = p.stages().into_iter().map(|s| s.name).collect();
        assert_eq!(
            names,
            [
                "diayn",
                "distill",
                "profile",
                "retrain",
                "curriculum",
                "distilled",
                "finetune_diayn",
                "finetune_retrain",
                "finetune_curriculum",
                "finetune_random"
            ]
        );
        for stage in p.stages().iter().filter(|s| s.kind.runs()) {
            let c = p.stage_config(Path::new("out"), 0, stage).unwrap();
            let e = &c.env;
            assert_eq!((e.kind, e.obs_layout, e.reward_form), (EnvKind::Ant, ObsLayout::AntV1, RewardForm::AntV1));
            assert_eq!((c.sac.reward_scale, e.reward_scale, c.train.epochs), (3.0, 1.0, 1000), "{}", stage.name);
            let alpha = if stage.kind == StageKind::Diayn { 0.1 } else { 1.0 };
            if stage.kind != StageKind::Distill {
                assert_eq!(c.sac.alpha, Alpha::Fixed(alpha), "{}", stage.name);
            }
        }
    }

    #[test]
    fn finetune_alpha_may_be_learned_and_herf_set_apart() {
        let text = format!(
            "{BASE}[pipeline]\nseeds = [0]\nswitch_epochs = [3]\nfinetune_alpha = \"auto\"\n\
             finetune_agents = [\"diayn\"]\nherf_agents = [\"diayn\"]\n\
             [pipeline.set]\nherf = [\"sac.alpha=1.0\", \"finetune.load_critics=false\"]\n"
        );
        let p = Pipeline::load(&write(&text), None).unwrap();
        let config = |name: &str| {
            let stage = p.stages().into_iter().find(|s| s.name == name).unwrap();
            p.stage_config(Path::new("out"), 0, &stage).unwrap()
        };
        let (f, h) = (config("finetune_diayn"), config("herf_diayn"));
        assert_eq!((f.sac.alpha, f.mode.fine_tuning().unwrap().load_critics), (Alpha::Auto, true));
        assert_eq!((h.sac.alpha, h.mode.fine_tuning().unwrap().load_critics), (Alpha::Fixed(1.0), false));
        let bad = format!("{BASE}[pipeline]\nseeds = [0]\nswitch_epochs = [3]\nfinetune_alpha = \"high\"\n");
        let err = Pipeline::load(&write(&bad), None).err().unwrap().to_string();
        assert!(
            err.contains("pipeline.finetune_alpha: invalid value: string \"high\", expected a number or \"auto\""),
            "{err}"
        );
    }

    #[test]
    fn herf_apart_is_a_finetuning_stage_per_task_then_their_mean() {
        let text = format!(
            "{BASE}[pipeline]\nseeds = [0]\nswitch_epochs = [3]\nfinetune_agents = []\n\
             herf_agents = [\"diayn\", \"random\"]\nherf_training = \"apart\"\n[pipeline.epochs]\nherf = 7\n\
             [pipeline.set]\nherf = [\"train.eval_every=7\"]\n"
        );
        let p = Pipeline::load(&write(&text), None).unwrap();
        let stages = p.stages();
        let herf: Vec<&Stage> = stages.iter().filter(|s| s.name.starts_with("herf_diayn")).collect();
        assert_eq!(herf.len(), 26);
        let (run8, mean) = (herf[0], herf[25]);
        assert_eq!(
            (run8.name.as_str(), run8.kind, run8.task.as_deref()),
            ("herf_diayn/run+8", StageKind::Herf, Some("run+8"))
        );
        assert_eq!(run8.needs, ["diayn"]);
        assert_eq!((mean.name.as_str(), mean.kind, mean.task.as_deref()), ("herf_diayn", StageKind::HerfMean, None));
        let tasks: Vec<String> = common::sim::tasks::HERF_TASKS.iter().map(|t| t.name.to_string()).collect();
        assert_eq!(herf_tasks(mean), tasks);
        assert_eq!(mean.needs, tasks.iter().map(|t| format!("herf_diayn/{t}")).collect::<Vec<_>>());
        let c = p.stage_config(Path::new("out"), 0, herf[24]).unwrap();
        assert_eq!(
            (c.mode.tag(), c.task.as_str(), c.train.epochs, c.train.eval_every),
            (ModeName::Finetune, "hop-60", 7, 7)
        );
        assert_eq!(c.mode.fine_tuning().unwrap().policy, Some(PathBuf::from("out/seed0/diayn/checkpoint.ckpt")));
        assert!(p.stage_config(Path::new("out"), 0, mean).is_err(), "the mean is no training run");
        let random = stages.iter().find(|s| s.name == "herf_random/stand+90").unwrap();
        assert!(random.needs.is_empty());
        assert_eq!(p.stage_config(Path::new("out"), 0, random).unwrap().mode.fine_tuning().unwrap().policy, None);
        // `--only herf_diayn` selects its tasks and their mean; a task alone by its own name.
        let only = |names: &[&str]| -> Vec<String> {
            let only: Vec<String> = names.iter().map(|n| n.to_string()).collect();
            stages.iter().filter(|s| s.selected_by(&only)).map(|s| s.name.clone()).collect()
        };
        assert_eq!(only(&["herf_diayn"]).len(), 26);
        assert_eq!(only(&["herf_random/run+2", "diayn"]), ["diayn", "herf_random/run+2"]);
        assert_eq!(only(&[]).len(), stages.len());
    }

    #[test]
    fn every_shipped_config_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
        files.extend(std::fs::read_dir(dir.join("thesis")).unwrap().map(|e| e.unwrap().path()));
        let mut pipelines = 0;
        for path in files.iter().filter(|p| p.extension().is_some_and(|e| e == "toml")) {
            if std::fs::read_to_string(path).unwrap().contains("[pipeline]") {
                let p = Pipeline::load(path, None).unwrap_or_else(|e| panic!("{e:#}"));
                assert!(p.stages().len() >= 8, "{}", path.display());
                // Every stage's config, and its calibration's (`--plan`), is one that runs.
                let cal = p.for_calibration();
                for (p, what) in [(&p, "stage"), (&cal, "calibration")] {
                    for stage in p.stages().iter().filter(|s| s.kind.runs()) {
                        let c = p.stage_config(Path::new("out"), p.settings.seeds[0], stage);
                        let c = c.unwrap_or_else(|e| panic!("{}: {what} {}: {e:#}", path.display(), stage.name));
                        if what == "calibration" {
                            assert_eq!((c.train.eval_every, c.train.epochs), (1000, cal.stage_epochs(stage)));
                        }
                    }
                }
                pipelines += 1;
            } else {
                Config::load(path, &[]).unwrap_or_else(|e| panic!("{e}"));
            }
        }
        assert_eq!(pipelines, 6, "quickstart, evidence, hopper_quickstart and the three thesis configs");
    }

    #[test]
    fn bad_pipelines_are_one_line_errors() {
        let cases = [
            ("", "no [pipeline] section"),
            (
                "[pipeline]\nseeds = [0]\nswitch_epochs = []\n",
                "pipeline.switch_epochs needs one entry per curriculum width (1), not 0",
            ),
            (
                "[pipeline]\nseeds = [0]\nswitch_epochs = [2]\ncurriculum_widths = [30]\n",
                "width 30 is not one of distill.widths [20, 300]",
            ),
            ("[pipeline]\nseeds = [0]\nswitch_epochs = [2]\nherf_agents = [\"sac\"]\n", "agent sac is not one of"),
            ("[pipeline]\nseeds = [0]\nswitch_epochs = [2]\nswitch = 3\n", "pipeline.switch: unknown field `switch`"),
            ("[pipeline]\nseeds = [0]\nswitch_epochs = [20]\n", "stage curriculum: "),
        ];
        for (extra, want) in cases {
            let err = Pipeline::load(&write(&format!("{BASE}{extra}")), None).err().unwrap().to_string();
            assert!(err.contains(want), "{err}");
            assert!(!err.contains('\n'), "{err}");
        }
    }
}
