//! `launcher pipeline CONFIG --jobs N`: every seed's stages as one dependency graph, up to N
//! stages at once, each a `launcher pipeline-stage` child process (the same code `--jobs 1` runs in
//! process). Ready stages start longest-remaining-path first; a failed stage skips only the stages
//! that need it; the rest finish, and the command then exits 1 naming what failed. A status block
//! every `STATUS_EVERY` shows each running stage and an ETA from the measured seconds per epoch.
//! Ctrl-C/SIGTERM stops every running stage (each keeps its checkpoint; the same command resumes).

use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use serde_json::Value;

use crate::pipeline::{Pipeline, Stage, StageWork, seed_dir};

const STATUS_EVERY: Duration = Duration::from_secs(10);

/// One stage of one seed in the graph.
struct Node {
    seed: u64,
    stage: Stage,
    /// Indices of the nodes this one needs.
    needs: Vec<usize>,
    /// Estimated env steps (the profile stage: a nominal small cost).
    cost: f64,
    /// Its cost plus the longest chain of stages that need it.
    priority: f64,
    epochs: usize,
    state: State,
    /// How its process ended, when it failed: its exit code or the signal that killed it.
    failure: Option<String>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum State {
    Waiting,
    Running,
    Done,
    Failed,
    /// Needs a stage that failed.
    Skipped,
}

impl Node {
    fn label(&self) -> String {
        format!("seed {} {}", self.seed, self.stage.name)
    }
}

/// The graph of every seed's stages (of `only`, if given), with critical-path priorities.
fn graph(p: &Pipeline, root: &Path, only: &[String]) -> Result<Vec<Node>> {
    let stages: Vec<Stage> = p.stages().into_iter().filter(|s| s.selected_by(only)).collect();
    let mut nodes = Vec::new();
    for &seed in &p.settings.seeds {
        let first = nodes.len();
        for stage in &stages {
            let (cost, epochs) = match stage.kind.work() {
                StageWork::Profile | StageWork::HerfMean => (1.0, 0),
                StageWork::Train => {
                    let c = p.stage_config(root, seed, stage)?;
                    (c.total_transitions() as f64, c.train.epochs)
                }
            };
            let needs = stage
                .needs
                .iter()
                .filter_map(|n| stages.iter().position(|s| &s.name == n).map(|i| first + i))
                .collect();
            nodes.push(Node {
                seed,
                stage: stage.clone(),
                needs,
                cost,
                priority: 0.0,
                epochs,
                state: State::Waiting,
                failure: None,
            });
        }
    }
    let needs: Vec<&[usize]> = nodes.iter().map(|n| n.needs.as_slice()).collect();
    let cost: Vec<f64> = nodes.iter().map(|n| n.cost).collect();
    let (chains, _) = longest_chains(&needs, &cost);
    for (n, c) in nodes.iter_mut().zip(chains) {
        n.priority = c;
    }
    Ok(nodes)
}

/// For stages listed after the stages they need (`needs[i]`: indices of earlier stages), each
/// stage's cost plus the costliest chain of stages that need it, and the next stage on that
/// chain. One backward pass: a stage's dependents all come after it.
pub fn longest_chains(needs: &[&[usize]], cost: &[f64]) -> (Vec<f64>, Vec<Option<usize>>) {
    let mut chain = vec![0.0f64; cost.len()];
    let mut next = vec![None; cost.len()];
    for i in (0..cost.len()).rev() {
        let down =
            (i + 1..cost.len()).filter(|&j| needs[j].contains(&i)).max_by(|&a, &b| chain[a].total_cmp(&chain[b]));
        chain[i] = cost[i] + down.map_or(0.0, |j| chain[j]);
        next[i] = down;
    }
    (chain, next)
}

/// Seconds per epoch of a stage directory so far, and the epochs it has done.
fn measured(dir: &Path) -> Option<(f64, usize)> {
    let text = common::files::read_text(dir.join(learner::run_dir::METRICS_FILE)).ok()?;
    let last: Value = serde_json::from_str(text.lines().last()?).ok()?;
    let epoch = last["epoch"].as_u64()? as usize;
    Some((last[common::metrics::WALL_S].as_f64()? / epoch.max(1) as f64, epoch))
}

/// Seconds still needed: each unfinished stage's remaining epochs at its measured rate (a stage not
/// started yet: the mean rate of its kind, else of all stages measured so far, per env step); the
/// makespan on `jobs` slots is at least the longest chain and the total over the slots.
fn eta(nodes: &[Node], root: &Path, jobs: usize) -> Option<f64> {
    let rates: Vec<(usize, Option<(f64, usize)>)> =
        nodes.iter().enumerate().map(|(i, n)| (i, measured(&seed_dir(root, n.seed).join(&n.stage.name)))).collect();
    let per_step: Vec<f64> = rates
        .iter()
        .filter_map(|(i, r)| r.map(|(s, _)| s / (nodes[*i].cost / nodes[*i].epochs.max(1) as f64)))
        .filter(|r| r.is_finite() && *r > 0.0)
        .collect();
    if per_step.is_empty() {
        return None;
    }
    let mean = per_step.iter().sum::<f64>() / per_step.len() as f64;
    let left: Vec<f64> = rates
        .iter()
        .map(|(i, r)| {
            let n = &nodes[*i];
            match (n.state, r) {
                (State::Done | State::Failed | State::Skipped, _) => 0.0,
                (_, Some((s, done))) => s * n.epochs.saturating_sub(*done) as f64,
                _ => mean * n.cost,
            }
        })
        .collect();
    let needs: Vec<&[usize]> = nodes.iter().map(|n| n.needs.as_slice()).collect();
    let (chain, _) = longest_chains(&needs, &left);
    let longest = chain.iter().copied().fold(0.0, f64::max);
    Some(longest.max(left.iter().sum::<f64>() / jobs as f64))
}

fn spawn(config: &Path, root: &Path, node: &Node) -> Result<Child> {
    use std::os::unix::process::CommandExt;
    let name = std::env::current_exe().context("cannot locate the launcher binary")?;
    let logs = root.join("logs");
    common::files::create_dir(&logs)?;
    // Stages run this process's own binary: after a rebuild replaced the file (current_exe()
    // then names a deleted path) /proc/self/exe still is the scheduler's code.
    let mut cmd = Command::new("/proc/self/exe");
    cmd.arg0(&name);
    // A stage gets SIGTERM if the scheduler dies (even by SIGKILL): it checkpoints and stops,
    // and the same command resumes it, instead of it running on, holding its directory's lock.
    crate::run::supervise::die_with_launcher(&mut cmd)
        .args(["pipeline-stage", &config.display().to_string(), "--run-dir", &root.display().to_string()])
        .args(["--seed", &node.seed.to_string(), "--stage", &node.stage.name])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("cannot start stage {} ({})", node.label(), name.display()))
}

/// Copies a stage's stderr to `DIR/logs/seed<S>-<stage>.log`, and its lines other than per-epoch
/// progress to our stderr, prefixed with the stage.
fn relay(child: &mut Child, log: PathBuf, label: String) -> std::thread::JoinHandle<()> {
    let err = child.stderr.take().expect("piped stderr");
    std::thread::spawn(move || {
        let mut file = common::files::append(&log).ok();
        for line in std::io::BufReader::new(err).lines().map_while(|l| l.ok()) {
            if let Some(f) = &mut file {
                let _ = writeln!(f, "{line}");
            }
            if !line.starts_with("epoch ") {
                common::say!("[{label}] {line}");
            }
        }
    })
}

/// Runs the graph with up to `jobs` stages at once, then writes the report.
pub fn run(p: &Pipeline, config: &Path, root: &Path, only: &[String], jobs: usize) -> Result<()> {
    let stop = crate::stop::flag()?;
    let mut nodes = graph(p, root, only)?;
    // Stages already finished for the same config are done before any starts: they take no slot
    // and hold back nothing that needs them.
    for i in 0..nodes.len() {
        let inputs_done = nodes[i].needs.iter().all(|&j| nodes[j].state == State::Done);
        if inputs_done && crate::pipeline::reusable(p, root, nodes[i].seed, &nodes[i].stage) {
            nodes[i].state = State::Done;
            common::say!("pipeline: {}: done, reused", nodes[i].label());
        }
    }
    let mut running: BTreeMap<usize, (Child, std::thread::JoinHandle<()>)> = BTreeMap::new();
    let mut last_status = Instant::now();
    let mut interrupted = None;
    loop {
        for (i, (child, _)) in running.iter_mut() {
            if let Some(status) = child.try_wait()? {
                (nodes[*i].state, nodes[*i].failure) = match status.success() {
                    true => (State::Done, None),
                    false => (State::Failed, Some(how_it_ended(status))),
                };
                if let Some(code) = status.code().filter(|c| *c == 130 || *c == 143) {
                    interrupted.get_or_insert(code - 128);
                }
            }
        }
        let ended: Vec<usize> = running.keys().copied().filter(|i| nodes[*i].state != State::Running).collect();
        for i in ended {
            let (_, relay) = running.remove(&i).expect("running");
            let _ = relay.join();
            if nodes[i].state == State::Failed {
                skip_dependents(&mut nodes, i);
            }
        }
        if let Some(signal) = crate::stop::requested().or(interrupted) {
            for (child, _) in running.values() {
                // SAFETY: kill(2) on our own child's pid.
                unsafe {
                    libc::kill(child.id() as i32, signal);
                }
            }
            for (_, (mut child, relay)) in std::mem::take(&mut running) {
                let _ = child.wait();
                let _ = relay.join();
            }
            let what = "the pipeline".to_string();
            let hint = "every stage kept its checkpoint; the same command resumes them".to_string();
            return Err(crate::stop::Interrupted { what, hint, signal }.into());
        }
        let ready = |n: &Node, nodes: &[Node]| {
            n.state == State::Waiting && n.needs.iter().all(|&j| nodes[j].state == State::Done)
        };
        while running.len() < jobs
            && !stop.load(std::sync::atomic::Ordering::Relaxed)
            && let Some(i) = (0..nodes.len())
                .filter(|&i| ready(&nodes[i], &nodes))
                .max_by(|&a, &b| nodes[a].priority.total_cmp(&nodes[b].priority).then(b.cmp(&a)))
        {
            let mut child = spawn(config, root, &nodes[i])?;
            let log = root.join("logs").join(format!("seed{}-{}.log", nodes[i].seed, nodes[i].stage.name));
            let relay = relay(&mut child, log, nodes[i].label());
            nodes[i].state = State::Running;
            running.insert(i, (child, relay));
        }
        if running.is_empty() {
            break;
        }
        if last_status.elapsed() >= STATUS_EVERY {
            last_status = Instant::now();
            print_status(&nodes, root, jobs);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let failed: Vec<String> = nodes
        .iter()
        .filter(|n| n.state == State::Failed)
        .map(|n| format!("{} ({})", n.label(), n.failure.as_deref().unwrap_or("failed")))
        .collect();
    let skipped: Vec<String> = nodes.iter().filter(|n| n.state == State::Skipped).map(Node::label).collect();
    let report = crate::report::write(root, p)?;
    common::say!("pipeline: report at {}", report.display());
    if !failed.is_empty() {
        bail!(
            "{} stage(s) failed: {}; logs in {}; not run, as they need a failed stage: {}",
            failed.len(),
            failed.join(", "),
            root.join("logs").display(),
            if skipped.is_empty() { "none".into() } else { skipped.join(", ") }
        );
    }
    Ok(())
}

/// A stage process's end in words: `exit code 1`, `killed by SIGKILL`.
fn how_it_ended(status: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit code {code}"),
        (None, Some(libc::SIGKILL)) => "killed by SIGKILL".into(),
        (None, Some(signal)) => format!("killed by signal {signal}"),
        (None, None) => status.to_string(),
    }
}

fn skip_dependents(nodes: &mut [Node], failed: usize) {
    for j in failed + 1..nodes.len() {
        if nodes[j].state == State::Waiting
            && nodes[j].needs.iter().any(|&k| k == failed || nodes[k].state == State::Skipped)
        {
            nodes[j].state = State::Skipped;
        }
    }
}

fn print_status(nodes: &[Node], root: &Path, jobs: usize) {
    let done = nodes.iter().filter(|n| n.state == State::Done).count();
    let eta = match eta(nodes, root, jobs) {
        Some(s) => format!("ETA {}h{:02}m", (s / 3600.0) as u64, ((s % 3600.0) / 60.0) as u64),
        None => "ETA unknown".into(),
    };
    common::say!("pipeline: {done}/{} stages done, {eta}", nodes.len());
    for n in nodes.iter().filter(|n| n.state == State::Running) {
        match measured(&seed_dir(root, n.seed).join(&n.stage.name)) {
            Some((s, epoch)) => common::say!("  {}: epoch {epoch}/{}, {s:.2} s/epoch", n.label(), n.epochs),
            None => common::say!("  {}: starting", n.label()),
        }
    }
}
