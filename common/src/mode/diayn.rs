//! Mode `diayn`: skills, a discriminator, and its pseudo-reward.

use super::{ModeRules, Scoring};
use crate::config::Config;

pub struct Diayn;

impl ModeRules for Diayn {
    fn trains_discriminator(&self) -> bool {
        true
    }

    fn validate(&self, _config: &Config) -> Result<(), String> {
        Ok(())
    }

    fn scoring(&self, _config: &Config) -> Scoring {
        Scoring::Own
    }
}
