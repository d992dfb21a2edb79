//! The Gaussian-mixture policy head of DIAYN's reference code (`sac/policies/gmm.py`): K diagonal
//! Gaussians over the pre-squash action x, actions a = tanh(x).
//!
//! Network output per sample, per component k: [log w_k, μ_k (A values), log σ_k (A values)].
//! log w is clipped below at −10; log σ is either clipped to [−5, 2] (the reference's head;
//! gradients do not pass a clip that is active) or squashed into it by tanh (CleanRL's, from
//! SpinUp: a raw 0 is log σ = −1.5, σ ≈ 0.22, where the clipped head starts at σ = 1).

use rand::{Rng, RngExt};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

pub const LOG_W_MIN: f32 = -10.0;
pub const LOG_STD_MIN: f32 = -5.0;
pub const LOG_STD_MAX: f32 = 2.0;
/// Keeps log(1 − tanh(x)² + ε) finite when |x| is large.
pub const SQUASH_EPS: f32 = 1e-6;
const HALF_LOG_2PI: f32 = 0.918_938_5;

/// How the network's raw output becomes log σ.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogStd {
    /// log σ = clip(raw, −5, 2): DIAYN's reference (`sac/policies/gmm.py`).
    #[default]
    Clip,
    /// log σ = −5 + 3.5·(tanh(raw) + 1): CleanRL's `sac_continuous_action.py` `Actor.forward`.
    Tanh,
}

impl LogStd {
    /// log σ of a raw output and d log σ / d raw (0 where the clip is active).
    pub fn of(self, raw: f32) -> (f32, f32) {
        match self {
            LogStd::Clip => {
                let active = raw > LOG_STD_MIN && raw < LOG_STD_MAX;
                (raw.clamp(LOG_STD_MIN, LOG_STD_MAX), if active { 1.0 } else { 0.0 })
            }
            LogStd::Tanh => {
                let t = raw.tanh();
                let half = 0.5 * (LOG_STD_MAX - LOG_STD_MIN);
                (LOG_STD_MIN + half * (t + 1.0), half * (1.0 - t * t))
            }
        }
    }
}

/// Shape of the head: `k` components over `act_dim` actions, and how log σ is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Gmm {
    pub k: usize,
    pub(crate) act_dim: usize,
    pub log_std: LogStd,
}

impl Gmm {
    /// The reference's head (log σ clipped).
    pub fn new(k: usize, act_dim: usize) -> Self {
        Gmm { k, act_dim, log_std: LogStd::Clip }
    }

    pub fn with_log_std(self, log_std: LogStd) -> Self {
        Gmm { log_std, ..self }
    }

    /// Network outputs per sample.
    pub fn out_dim(&self) -> usize {
        self.k * (2 * self.act_dim + 1)
    }

    fn stride(&self) -> usize {
        2 * self.act_dim + 1
    }

    fn log_w(&self, out: &[f32], k: usize) -> f32 {
        out[k * self.stride()].max(LOG_W_MIN)
    }

    /// Component k's mean (before the squash).
    pub fn mu<'a>(&self, out: &'a [f32], k: usize) -> &'a [f32] {
        &out[k * self.stride() + 1..][..self.act_dim]
    }

    fn raw_log_std<'a>(&self, out: &'a [f32], k: usize) -> &'a [f32] {
        &out[k * self.stride() + 1 + self.act_dim..][..self.act_dim]
    }

    /// Samples x ~ the mixture for one sample's output; writes x and returns the component.
    pub fn sample(&self, out: &[f32], rng: &mut impl Rng, x: &mut [f32]) -> usize {
        // Component ~ softmax(log w), by inverse CDF over the unnormalised weights.
        let max = (0..self.k).map(|k| self.log_w(out, k)).fold(f32::NEG_INFINITY, f32::max);
        let total: f32 = (0..self.k).map(|k| (self.log_w(out, k) - max).exp()).sum();
        let mut u = rng.random_range(0.0..total);
        let mut comp = self.k - 1;
        for k in 0..self.k {
            u -= (self.log_w(out, k) - max).exp();
            if u < 0.0 {
                comp = k;
                break;
            }
        }
        let mu = self.mu(out, comp);
        let log_std = self.raw_log_std(out, comp);
        for j in 0..self.act_dim {
            let eps: f32 = rng.sample(StandardNormal);
            x[j] = mu[j] + self.log_std.of(log_std[j]).0.exp() * eps;
        }
        comp
    }

    /// The evaluation action's pre-squash value: the mean of the heaviest component.
    pub fn mode(&self, out: &[f32], x: &mut [f32]) {
        let best = (0..self.k).fold(0, |b, k| if self.log_w(out, k) > self.log_w(out, b) { k } else { b });
        x.copy_from_slice(self.mu(out, best));
    }

    /// log p(x) under the mixture (x before the squash). If `grad` is given, writes
    /// d log p / d out into it (same layout as `out`, clip masks applied), x held fixed. If
    /// `grad_x` is given, writes d log p / d x.
    pub fn log_prob(&self, out: &[f32], x: &[f32], grad: Option<&mut [f32]>, grad_x: Option<&mut [f32]>) -> f32 {
        let mut joint = [0f32; 16];
        assert!(self.k <= joint.len(), "at most 16 mixture components");
        let mut w_max = f32::NEG_INFINITY;
        for (k, j) in joint.iter_mut().enumerate().take(self.k) {
            let mu = self.mu(out, k);
            let mut log_n = 0.0;
            for (i, &raw) in self.raw_log_std(out, k).iter().enumerate() {
                let ls = self.log_std.of(raw).0;
                let z = (x[i] - mu[i]) * (-ls).exp();
                log_n += -0.5 * z * z - ls - HALF_LOG_2PI;
            }
            let lw = self.log_w(out, k);
            w_max = w_max.max(lw);
            *j = lw + log_n;
        }
        let joint = &joint[..self.k];
        let j_max = joint.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let j_sum: f32 = joint.iter().map(|j| (j - j_max).exp()).sum();
        let w_sum: f32 = (0..self.k).map(|k| (self.log_w(out, k) - w_max).exp()).sum();
        let log_p = (j_max + j_sum.ln()) - (w_max + w_sum.ln());

        if grad.is_none() && grad_x.is_none() {
            return log_p;
        }
        let mut grad = grad;
        let mut grad_x = grad_x;
        if let Some(gx) = grad_x.as_deref_mut() {
            gx.fill(0.0);
        }
        let s = self.stride();
        for k in 0..self.k {
            let resp = (joint[k] - j_max).exp() / j_sum; // posterior of component k given x
            let prior = (self.log_w(out, k) - w_max).exp() / w_sum;
            let mu = self.mu(out, k);
            let raw_ls = self.raw_log_std(out, k);
            if let Some(g) = grad.as_deref_mut() {
                g[k * s] = if out[k * s] > LOG_W_MIN { resp - prior } else { 0.0 };
            }
            for i in 0..self.act_dim {
                let (ls, slope) = self.log_std.of(raw_ls[i]);
                let inv_std = (-ls).exp();
                let z = (x[i] - mu[i]) * inv_std;
                if let Some(g) = grad.as_deref_mut() {
                    g[k * s + 1 + i] = resp * z * inv_std;
                    g[k * s + 1 + self.act_dim + i] = resp * (z * z - 1.0) * slope;
                }
                if let Some(gx) = grad_x.as_deref_mut() {
                    gx[i] -= resp * z * inv_std;
                }
            }
        }
        log_p
    }

    /// The reference's regulariser for one sample, ½·(Σ log σ² + Σ μ²), unnormalised; adds
    /// `scale` times its gradient into `grad`. Callers divide by B·K·A for the mean.
    pub fn reg(&self, out: &[f32], scale: f32, grad: Option<&mut [f32]>) -> f32 {
        let mut total = 0.0;
        let s = self.stride();
        let mut grad = grad;
        for k in 0..self.k {
            for i in 0..self.act_dim {
                let mu = out[k * s + 1 + i];
                let raw = out[k * s + 1 + self.act_dim + i];
                let (ls, slope) = self.log_std.of(raw);
                total += 0.5 * (ls * ls + mu * mu);
                if let Some(g) = grad.as_deref_mut() {
                    g[k * s + 1 + i] += scale * mu;
                    g[k * s + 1 + self.act_dim + i] += scale * ls * slope;
                }
            }
        }
        total
    }
}

/// Writes a = tanh(x) and returns the log-prob correction Σ log(1 − a² + ε) to subtract.
pub fn squash(x: &[f32], a: &mut [f32]) -> f32 {
    let mut corr = 0.0;
    for (a, x) in a.iter_mut().zip(x) {
        *a = x.tanh();
        corr += (1.0 - *a * *a + SQUASH_EPS).ln();
    }
    corr
}

/// d/dx of −Σ log(1 − tanh(x)² + ε), added into `grad_x`, from a = tanh(x).
pub fn squash_correction_grad(a: &[f32], grad_x: &mut [f32]) {
    for (g, a) in grad_x.iter_mut().zip(a) {
        let one_minus = 1.0 - a * a;
        *g += 2.0 * a * one_minus / (one_minus + SQUASH_EPS);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::gradcheck::check_grads;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn random_out(gmm: &Gmm, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..gmm.out_dim()).map(|_| rng.random_range(-1.5..1.5)).collect()
    }

    #[test]
    fn log_prob_gradients_match_finite_differences() {
        let gmm = Gmm::new(4, 3);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut out = random_out(&gmm, &mut rng);
        let mut x = vec![0.0; 3];
        gmm.sample(&out, &mut rng, &mut x);
        let mut g = vec![0.0; out.len()];
        let mut gx = vec![0.0; 3];
        gmm.log_prob(&out, &x, Some(&mut g), Some(&mut gx));
        let x0 = x.clone();
        check_grads("out", &g, &mut out.clone(), &mut |o| gmm.log_prob(o, &x0, None, None) as f64);
        check_grads("x", &gx, &mut x, &mut |x| gmm.log_prob(&out, x, None, None) as f64);
        // The clips stop gradients: a log w below −10 and a log σ above 2 get none.
        out[0] = -12.0;
        out[1 + 3] = 3.0;
        gmm.log_prob(&out, &x0, Some(&mut g), None);
        assert_eq!((g[0], g[1 + 3]), (0.0, 0.0));
    }

    #[test]
    fn tanh_log_std_head_gradients_and_range() {
        let gmm = Gmm::new(3, 2).with_log_std(LogStd::Tanh);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut out = random_out(&gmm, &mut rng);
        let mut x = vec![0.0; 2];
        gmm.sample(&out, &mut rng, &mut x);
        let mut g = vec![0.0; out.len()];
        gmm.log_prob(&out, &x, Some(&mut g), None);
        check_grads("out", &g, &mut out.clone(), &mut |o| gmm.log_prob(o, &x, None, None) as f64);
        let mut g = vec![0.0; out.len()];
        gmm.reg(&out, 1.0, Some(&mut g));
        check_grads("reg", &g, &mut out, &mut |o| gmm.reg(o, 1.0, None) as f64);
        // CleanRL's map: raw 0 is log σ = −1.5; far outside, the bounds, with a gradient still.
        assert_eq!(LogStd::Tanh.of(0.0), (-1.5, 3.5));
        assert_eq!(LogStd::Tanh.of(-20.0).0, LOG_STD_MIN);
        assert_eq!(LogStd::Tanh.of(20.0).0, LOG_STD_MAX);
        assert_eq!(LogStd::Clip.of(0.0), (0.0, 1.0));
        assert_eq!(LogStd::Clip.of(3.0), (LOG_STD_MAX, 0.0));
    }

    #[test]
    fn single_component_log_prob_is_gaussian() {
        // K = 1, A = 1, μ = 0.5, σ = e^0.2, x = 1.0: log N(x) by hand.
        let gmm = Gmm::new(1, 1);
        let out = [3.0, 0.5, 0.2];
        let z = (1.0f32 - 0.5) / 0.2f32.exp();
        let want = -0.5 * z * z - 0.2 - 0.5 * (2.0 * std::f32::consts::PI).ln();
        assert!((gmm.log_prob(&out, &[1.0], None, None) - want).abs() < 1e-6);
    }

    #[test]
    fn regulariser_and_squash_gradients() {
        let gmm = Gmm::new(2, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut out = random_out(&gmm, &mut rng);
        let mut g = vec![0.0; out.len()];
        gmm.reg(&out, 1.0, Some(&mut g));
        check_grads("reg", &g, &mut out, &mut |o| gmm.reg(o, 1.0, None) as f64);

        let mut x = vec![0.3, -1.2, 2.0];
        let mut a = vec![0.0; 3];
        squash(&x, &mut a);
        let mut gx = vec![0.0; 3];
        squash_correction_grad(&a, &mut gx);
        let mut a2 = vec![0.0; 3];
        check_grads("squash", &gx, &mut x, &mut |x| -squash(x, &mut a2) as f64);
    }

    #[test]
    fn sampling_follows_the_weights_and_mode_is_the_heaviest_mean() {
        // Weights ∝ e^0 and e^ln3: the second component is picked 3/4 of the time.
        let gmm = Gmm::new(2, 1);
        let out = [0.0, -1.0, -5.0, 3f32.ln(), 1.0, -5.0];
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let mut x = [0.0];
        let n = 20_000;
        let second = (0..n).filter(|_| gmm.sample(&out, &mut rng, &mut x) == 1).count();
        let frac = second as f64 / n as f64;
        assert!((frac - 0.75).abs() < 0.015, "{frac}");
        gmm.mode(&out, &mut x);
        assert_eq!(x, [1.0]);
    }
}
