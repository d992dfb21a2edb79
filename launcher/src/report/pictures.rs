//! The report's skill pictures, drawn by `render`.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::Value;

use crate::pipeline::{Pipeline, StageKind, seed_dir};
use crate::tools::render;

const RETRAINED: &str = "retrained agent (rewarded by the frozen DIAYN discriminator)";

/// Where the report's skill pictures go, under the pipeline's root.
const PICTURES_DIR: &str = "pictures";

/// The skills as pictures (thesis Fig. 12.1): a contact sheet of every skill of the first seed's
/// DIAYN, retrained and curriculum agents, and the fine-tuned agents' trained skill, each drawn
/// from its final checkpoint by `render` (kept until the checkpoint changes). A machine that
/// cannot render gets the reason instead of pictures; the report fails on them only when a stop
/// request cuts the drawing.
pub(super) fn skill_pictures(root: &Path, pipeline: &Pipeline) -> anyhow::Result<String> {
    let seed = pipeline.settings.seeds[0];
    let dir = seed_dir(root, seed);
    let mut md = format!(
        "## Skills (seed {seed})\n\nEach tile is one skill's deterministic validation episode (the action the agent's \
         critic values most), frames from its first to its last step left to right, the camera following the torso; \
         the skill's number in the corner.\n\n"
    );
    let mut drawn = 0;
    let mut sheets: Vec<(String, String, Vec<u32>)> = [
        (StageKind::Diayn, "DIAYN agent"),
        (StageKind::Retrain, RETRAINED),
        (StageKind::Curriculum, "curriculum agent"),
    ]
    .iter()
    .map(|(stage, label)| (stage.name().to_string(), format!("Skills of the {label}"), Vec::new()))
    .collect();
    for agent in &pipeline.settings.finetune_agents {
        let stage = StageKind::Finetune.of_agent(agent);
        // The trained skill is in the checkpoint's header: no networks needed for it.
        let skill = render::run_checkpoint(&dir.join(&stage))
            .ok()
            .and_then(|run| run.header.config.mode.fine_tuning()?.assignment.first().map(|a| a.skill));
        if let Some(z) = skill {
            let task = &pipeline.settings.finetune_task;
            sheets.push((stage, format!("The {agent} agent fine-tuned on task {task}: its skill {z}"), vec![z]));
        }
    }
    for (stage, caption, skills) in sheets {
        let run = dir.join(&stage);
        let summary = common::files::read_text(run.join(learner::run_dir::SUMMARY_FILE)).ok();
        let status = summary.and_then(|t| serde_json::from_str::<Value>(&t).ok()).map(|v| v["status"].clone());
        let finished = status.is_some_and(|s| s == "finished");
        if !finished {
            continue;
        }
        let file = format!("{PICTURES_DIR}/{stage}_seed{seed}/sheet.png");
        let (sheet, out) = (root.join(&file), root.join(PICTURES_DIR).join(format!("{stage}_seed{seed}")));
        let checkpoint = run.join(learner::run_dir::CHECKPOINT_FILE);
        let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
        if modified(&sheet).is_none() || modified(&sheet) < modified(&checkpoint) {
            let one = skills.len() == 1;
            let spec = render::RenderSpec {
                skills,
                width: if one { 240 } else { 160 },
                height: if one { 180 } else { 120 },
                gif_every: 0,
                tile_frames: if one { 6 } else { 3 },
                sheet_columns: 5,
                ..Default::default()
            };
            if let Err(e) = render::render(&run, &spec, &out) {
                if e.is::<crate::stop::Interrupted>() {
                    return Err(e);
                }
                let _ = writeln!(md, "Skill pictures not drawn: {e:#}\n");
                return Ok(md);
            }
        }
        let _ = writeln!(md, "### {caption}\n\n![{caption}]({file})\n");
        drawn += 1;
    }
    if drawn == 0 {
        md.push_str("No finished agent stage to draw yet.\n");
    }
    Ok(md)
}
