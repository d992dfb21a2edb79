//! Mode `retrain`: a fresh agent on one frozen discriminator (`retrain.discriminator`).

use std::path::PathBuf;

use super::{ModeFile, ModeRules, ObjectiveKind, ModeSections};
use crate::config::sections::{Common, RetrainConfig};

/// Mode `retrain` reads the common `[retrain]` section (the original discriminator, which
/// other modes are scored on too).
#[derive(Clone, Debug, PartialEq)]
pub struct Retrain;

impl ModeRules for Retrain {
    fn objective(&self) -> ObjectiveKind<'_> {
        ObjectiveKind::Frozen
    }

    fn validate(&self, config: Common<'_>) -> Result<(), String> {
        match config.retrain.discriminator {
            None => Err("mode retrain needs retrain.discriminator (a DIAYN run's checkpoint)".into()),
            Some(_) => Ok(()),
        }
    }

    fn inputs_mut<'a>(&'a mut self, retrain: &'a mut RetrainConfig) -> Vec<&'a mut PathBuf> {
        retrain.discriminator.iter_mut().collect()
    }

    fn frozen_schedule(&self, config: Common<'_>) -> Option<(Vec<PathBuf>, Vec<usize>)> {
        Some((config.retrain.discriminator.iter().cloned().collect(), Vec::new()))
    }
}

impl ModeFile for Retrain {
    fn from_sections(_: &mut ModeSections) -> Self {
        Retrain
    }

    fn to_sections(&self, _: &mut ModeSections) {}
}
