//! Mode `retrain`: a fresh agent on one frozen discriminator (`retrain.discriminator`).

use std::path::PathBuf;

use super::{Input, ModeRules};
use crate::config::Config;

pub struct Retrain;

impl ModeRules for Retrain {
    fn validate(&self, config: &Config) -> Result<(), String> {
        match config.retrain.discriminator {
            None => Err("mode retrain needs retrain.discriminator (a DIAYN run's checkpoint)".into()),
            Some(_) => Ok(()),
        }
    }

    fn inputs(&self) -> &'static [Input] {
        &[Input::RetrainDiscriminator]
    }

    fn frozen_schedule(&self, config: &Config) -> Option<(Vec<PathBuf>, Vec<usize>)> {
        Some((config.retrain.discriminator.iter().cloned().collect(), Vec::new()))
    }
}
