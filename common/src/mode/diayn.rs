//! Mode `diayn`: skills, a discriminator, and its pseudo-reward.

use super::{ModeFile, ModeRules, ObjectiveKind, Scoring};
use crate::config::{Config, ConfigFile};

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

    fn scoring(&self, _config: &Config) -> Scoring {
        Scoring::Own
    }
}

impl ModeFile for Diayn {
    fn from_file(_: &mut ConfigFile) -> Self {
        Diayn
    }

    fn to_file(&self, _: &mut ConfigFile) {}
}
