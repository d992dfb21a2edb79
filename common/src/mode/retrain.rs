//! Mode `retrain`: a fresh agent on one frozen discriminator (`retrain.discriminator`).

use std::path::PathBuf;

use super::{ModeFile, ModeRules, ObjectiveKind};
use crate::config::{Config, ConfigFile, RetrainConfig};

/// Mode `retrain` reads the common `[retrain]` section (the original discriminator, which
/// other modes are scored on too).
#[derive(Clone, Debug, PartialEq)]
pub struct Retrain;

impl ModeRules for Retrain {
    fn objective(&self) -> ObjectiveKind<'_> {
        ObjectiveKind::Frozen
    }

    fn validate(&self, config: &Config) -> Result<(), String> {
        match config.retrain.discriminator {
            None => Err("mode retrain needs retrain.discriminator (a DIAYN run's checkpoint)".into()),
            Some(_) => Ok(()),
        }
    }

    fn inputs_mut<'a>(&'a mut self, retrain: &'a mut RetrainConfig) -> Vec<&'a mut PathBuf> {
        retrain.discriminator.iter_mut().collect()
    }

    fn frozen_schedule(&self, config: &Config) -> Option<(Vec<PathBuf>, Vec<usize>)> {
        Some((config.retrain.discriminator.iter().cloned().collect(), Vec::new()))
    }
}

impl ModeFile for Retrain {
    fn from_file(_: &mut ConfigFile) -> Self {
        Retrain
    }

    fn to_file(&self, _: &mut ConfigFile) {}
}
