//! The learner side: replay, SAC, DIAYN, distillation, curriculum, fine-tuning, evaluation.
//! Nothing is built here yet (see the learner-core issue).
