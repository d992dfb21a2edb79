//! Mode `diayn`: skills, a discriminator, and its pseudo-reward.

use super::{ModeFile, ModeRules, ObjectiveKind, Scoring, ModeSections};
use crate::config::sections::Common;

/// Mode `diayn`'s settings are the common `[diayn]` section (every skill-conditioned mode reads it).
#[derive(Clone, Debug, PartialEq)]
pub struct Diayn;

impl ModeRules for Diayn {
    fn trains_discriminator(&self) -> bool {
        true
    }

    fn objective(&self) -> ObjectiveKind<'_> {
        ObjectiveKind::Diayn
    }

    fn scoring(&self, _config: Common<'_>) -> Scoring {
        Scoring::Own
    }
}

impl ModeFile for Diayn {
    fn from_sections(_: &mut ModeSections) -> Self {
        Diayn
    }

    fn to_sections(&self, _: &mut ModeSections) {}
}
