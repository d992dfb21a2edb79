//! Progress of a run from its per-epoch metrics: a progress bar on a terminal, one plain line per
//! epoch otherwise (logs, CI).

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{Map, Value};

pub enum Progress {
    Bar(ProgressBar),
    Lines,
}

impl Progress {
    pub fn new(epochs: usize) -> Self {
        if !std::io::stderr().is_terminal() {
            return Progress::Lines;
        }
        let bar = ProgressBar::new(epochs as u64);
        let style = ProgressStyle::with_template("{bar:30} {pos}/{len} epochs {msg}").expect("valid template");
        bar.set_style(style);
        Progress::Bar(bar)
    }

    pub fn epoch(&self, m: &Map<String, Value>, epochs: usize) {
        match self {
            Progress::Bar(bar) => {
                bar.set_position(num(m, "epoch").unwrap_or(0.0) as u64);
                // The line without its leading "epoch i/n", which the bar shows.
                let line = epoch_line(m, epochs);
                bar.set_message(line.splitn(3, ' ').nth(2).unwrap_or("").to_string());
            }
            Progress::Lines => common::say!("{}", epoch_line(m, epochs)),
        }
    }

    pub fn finish(&self) {
        if let Progress::Bar(bar) = self {
            bar.finish();
        }
    }
}

fn num(m: &Map<String, Value>, key: &str) -> Option<f64> {
    m.get(key).and_then(Value::as_f64)
}

/// `epoch 3/100 env_steps=3000 updates=2000 sps=250 ups=240 return=-12.3 eval=45.6 ... eta=5m10s`
pub fn epoch_line(m: &Map<String, Value>, epochs: usize) -> String {
    let epoch = num(m, "epoch").unwrap_or(0.0);
    let mut line = format!("epoch {}/{epochs}", epoch as u64);
    for (key, label, digits) in [
        ("env_steps", "env_steps", 0),
        ("updates", "updates", 0),
        (common::metrics::SPS, "sps", 0),
        (common::metrics::UPS, "ups", 0),
        (common::metrics::EPISODIC_RETURN, "return", 1),
        (common::metrics::EVAL_RETURN, "eval", 1),
        (common::metrics::DISC_ACCURACY, "disc_acc", 3),
        (common::metrics::PSEUDO_REWARD, "pseudo_r", 3),
    ] {
        if let Some(v) = num(m, key) {
            line += &format!(" {label}={v:.digits$}");
        }
    }
    if let Some(wall) = num(m, common::metrics::WALL_S).filter(|_| epoch > 0.0) {
        let eta = (wall / epoch * (epochs as f64 - epoch)).max(0.0) as u64;
        line += &format!(" eta={}m{:02}s", eta / 60, eta % 60);
    }
    line
}
