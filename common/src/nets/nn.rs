//! Multi-layer perceptrons on faer (f32): ReLU hidden layers, a linear output, batched forward
//! and backward, Xavier-uniform (or PyTorch's default) init and Adam.
//!
//! Layout: a batch is a column-major matrix with one column per sample (features × batch). A
//! network's parameters live in one contiguous `[f32]` (layer by layer: W as out×in column-major,
//! then b), so a weight broadcast or a Polyak update is one pass over one slice.
//!
//! Inputs may end in a one-hot skill (DIAYN's obs ++ one-hot(z)). The one-hot part is never
//! materialised: the first layer adds W's column for the skill instead of multiplying 50 zeros.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// How a network's parameters start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// W ~ U(±√(6 / (in + out))), b = 0: the DIAYN reference's TensorFlow layers.
    #[default]
    Xavier,
    /// W, b ~ U(±1/√in): PyTorch's `nn.Linear` default (kaiming-uniform with a = √5), which
    /// CleanRL's networks use; an output layer of 256 inputs starts ~2.4× narrower than Xavier's.
    Torch,
}

/// Shape of an MLP: `dense_in` real inputs, then `skills` one-hot inputs, hidden widths, output.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mlp {
    pub dense_in: usize,
    pub(crate) skills: usize,
    pub hidden: Vec<usize>,
    pub out: usize,
}

/// One batch of input: dense features (dense_in × B) and, if the net takes skills, one per column.
#[derive(Clone, Copy)]
pub struct Input<'a> {
    pub dense: MatRef<'a, f32>,
    pub skills: &'a [u16],
}

/// Activations of one forward pass, kept for the backward pass, plus backward scratch.
#[derive(Clone, Debug, Default)]
pub struct Cache {
    batch: usize,
    /// acts[l]: output of layer l (ReLU applied for hidden layers), width_l × batch.
    acts: Vec<Vec<f32>>,
    delta: Vec<f32>,
    delta_prev: Vec<f32>,
}

impl Mlp {
    pub fn new(dense_in: usize, skills: usize, hidden: &[usize], out: usize) -> Self {
        Mlp { dense_in, skills, hidden: hidden.to_vec(), out }
    }

    fn widths(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let ins = std::iter::once(self.dense_in + self.skills).chain(self.hidden.iter().copied());
        let outs = self.hidden.iter().copied().chain(std::iter::once(self.out));
        ins.zip(outs)
    }

    pub fn num_params(&self) -> usize {
        self.widths().map(|(i, o)| i * o + o).sum()
    }

    /// (weight offset, bias offset, in, out) of every layer in the parameter buffer.
    fn layers(&self) -> Vec<(usize, usize, usize, usize)> {
        let mut off = 0;
        self.widths()
            .map(|(i, o)| {
                let l = (off, off + i * o, i, o);
                off += i * o + o;
                l
            })
            .collect()
    }

    /// Makes skill `to` act as skill `from`: copies the first-layer weight column of `from`'s
    /// one-hot input over `to`'s (the thesis's skill cloning for the HERF benchmark).
    pub fn copy_skill_column(&self, params: &mut [f32], from: usize, to: usize) {
        assert!(from < self.skills && to < self.skills, "skill out of range");
        let o = self.hidden.first().copied().unwrap_or(self.out);
        let col = |z: usize| (self.dense_in + z) * o;
        params.copy_within(col(from)..col(from) + o, col(to));
    }

    /// Xavier-uniform weights, zero biases.
    pub fn init(&self, params: &mut [f32], rng: &mut impl Rng) {
        self.init_as(Init::Xavier, params, rng)
    }

    /// Weights and biases drawn as `init` says (the one-hot skill inputs count in the fan-in).
    pub fn init_as(&self, init: Init, params: &mut [f32], rng: &mut impl Rng) {
        assert_eq!(params.len(), self.num_params());
        for (w, b, i, o) in self.layers() {
            let limit = match init {
                Init::Xavier => (6.0 / (i + o) as f64).sqrt() as f32,
                Init::Torch => (1.0 / i as f64).sqrt() as f32,
            };
            for p in &mut params[w..b] {
                *p = rng.random_range(-limit..limit);
            }
            match init {
                Init::Xavier => params[b..b + o].fill(0.0),
                Init::Torch => params[b..b + o].iter_mut().for_each(|p| *p = rng.random_range(-limit..limit)),
            }
        }
    }

    /// Runs the batch through the net; the output (out × B, column-major) is `cache.output()`.
    pub fn forward(&self, params: &[f32], input: Input, cache: &mut Cache) {
        let batch = input.dense.ncols();
        debug_assert_eq!(input.dense.nrows(), self.dense_in);
        debug_assert!(self.skills == 0 || input.skills.len() == batch);
        let layers = self.layers();
        cache.batch = batch;
        cache.acts.resize(layers.len(), Vec::new());
        for (l, &(w, b, i, o)) in layers.iter().enumerate() {
            let (done, rest) = cache.acts.split_at_mut(l);
            let out = &mut rest[0];
            out.resize(o * batch, 0.0);
            let mut y = MatMut::from_column_major_slice_mut(out, o, batch);
            let weights = MatRef::from_column_major_slice(&params[w..b], o, i);
            if l == 0 {
                matmul(&mut y, Accum::Replace, weights.subcols(0, self.dense_in), input.dense, 1.0, Par::Seq);
            } else {
                let x = MatRef::from_column_major_slice(&done[l - 1], i, batch);
                matmul(&mut y, Accum::Replace, weights, x, 1.0, Par::Seq);
            }
            let bias = &params[b..b + o];
            let hidden = l + 1 < layers.len();
            for (col, y) in out.chunks_exact_mut(o).enumerate() {
                let skill_col = (l == 0 && self.skills > 0)
                    .then(|| &params[w + (self.dense_in + input.skills[col] as usize) * o..][..o]);
                for (r, v) in y.iter_mut().enumerate() {
                    let mut s = *v + bias[r];
                    if let Some(sc) = skill_col {
                        s += sc[r];
                    }
                    *v = if hidden { s.max(0.0) } else { s };
                }
            }
        }
    }

    /// Backpropagates `d_out` (out × B, the loss gradient w.r.t. the output of the last
    /// `forward`) into `grads` (replaced, same layout as params) and, if given, into `d_input`
    /// (dense_in × B, the gradient w.r.t. the dense inputs).
    pub fn backward(
        &self,
        params: &[f32],
        input: Input,
        cache: &mut Cache,
        d_out: &[f32],
        grads: &mut [f32],
        mut d_input: Option<MatMut<f32>>,
    ) {
        let batch = cache.batch;
        let layers = self.layers();
        let Cache { acts, delta, delta_prev, .. } = cache;
        delta.clear();
        delta.extend_from_slice(d_out);
        for (l, &(w, b, i, o)) in layers.iter().enumerate().rev() {
            let d = MatRef::from_column_major_slice(delta, o, batch);
            let gw = MatMut::from_column_major_slice_mut(&mut grads[w..b], o, i);
            if l == 0 {
                let gw_dense = gw.subcols_mut(0, self.dense_in);
                matmul(gw_dense, Accum::Replace, d, input.dense.transpose(), 1.0, Par::Seq);
                if self.skills > 0 {
                    grads[w + self.dense_in * o..b].fill(0.0);
                    for (col, dcol) in delta.chunks_exact(o).enumerate() {
                        let g = &mut grads[w + (self.dense_in + input.skills[col] as usize) * o..][..o];
                        for (g, d) in g.iter_mut().zip(dcol) {
                            *g += d;
                        }
                    }
                }
            } else {
                let x = MatRef::from_column_major_slice(&acts[l - 1], i, batch);
                matmul(gw, Accum::Replace, d, x.transpose(), 1.0, Par::Seq);
            }
            let gb = &mut grads[b..b + o];
            gb.fill(0.0);
            for dcol in delta.chunks_exact(o) {
                for (g, d) in gb.iter_mut().zip(dcol) {
                    *g += d;
                }
            }
            let weights = MatRef::from_column_major_slice(&params[w..b], o, i);
            if l > 0 {
                // delta_{l-1} = W_lᵀ delta_l ⊙ relu'(a_{l-1})
                delta_prev.resize(i * batch, 0.0);
                let mut dp = MatMut::from_column_major_slice_mut(delta_prev, i, batch);
                matmul(&mut dp, Accum::Replace, weights.transpose(), d, 1.0, Par::Seq);
                for (dp, a) in delta_prev.iter_mut().zip(&acts[l - 1]) {
                    *dp = if *a > 0.0 { *dp } else { 0.0 };
                }
                std::mem::swap(delta, delta_prev);
            } else if let Some(d_input) = d_input.take() {
                let w_dense = weights.subcols(0, self.dense_in);
                matmul(d_input, Accum::Replace, w_dense.transpose(), d, 1.0, Par::Seq);
            }
        }
    }
}

impl Cache {
    /// Output of the last forward pass, out × batch column-major.
    pub fn output(&self) -> &[f32] {
        self.acts.last().map_or(&[], |a| a.as_slice())
    }
}

/// Adam (Kingma & Ba), as PyTorch implements it: bias-corrected moments, ε added to √v̂.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Adam {
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    pub step: u64,
    pub m: Vec<f32>,
    pub v: Vec<f32>,
}

impl Adam {
    pub fn new(num_params: usize, lr: f32) -> Self {
        Adam { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, step: 0, m: vec![0.0; num_params], v: vec![0.0; num_params] }
    }

    pub fn update(&mut self, params: &mut [f32], grads: &[f32]) {
        self.step += 1;
        let t = self.step as i32;
        let bc1 = 1.0 - self.beta1.powi(t);
        let bc2 = 1.0 - self.beta2.powi(t);
        let step_size = self.lr / bc1;
        let bc2_sqrt = bc2.sqrt();
        let (b1, b2, eps) = (self.beta1, self.beta2, self.eps);
        for (((p, g), m), v) in params.iter_mut().zip(grads).zip(&mut self.m).zip(&mut self.v) {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= step_size * *m / (v.sqrt() / bc2_sqrt + eps);
        }
    }
}

/// target ← (1 − τ)·target + τ·source.
pub fn polyak(target: &mut [f32], source: &[f32], tau: f32) {
    for (t, s) in target.iter_mut().zip(source) {
        *t += tau * (s - *t);
    }
}

/// Makes this thread flush denormal floats to zero (FTZ) and read denormal inputs as zero (DAZ).
/// A trained network's weights and Adam moments drift into the denormal range, where x86
/// arithmetic is many times slower: at epoch 260 of a thesis DIAYN run the updates ran at 151/s
/// instead of 273/s (BENCHMARKS.md). Called by every thread that runs the networks (the binaries'
/// main threads, the learner's and actor loop's constructors, the update's thread pool).
/// `CLAD_KEEP_DENORMALS=1` leaves the thread as it is (to measure the difference).
pub fn flush_denormals() {
    if std::env::var_os("CLAD_KEEP_DENORMALS").is_some() {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    #[allow(deprecated)]
    // SAFETY: sets this thread's SSE control bits FTZ (15) and DAZ (6) only.
    unsafe {
        use std::arch::x86_64::{_mm_getcsr, _mm_setcsr};
        _mm_setcsr(_mm_getcsr() | 0x8040);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::gradcheck::check_grads;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn loss_and_grad(
        net: &Mlp,
        params: &[f32],
        dense: &[f32],
        skills: &[u16],
        weights: &[f32],
    ) -> (f64, Vec<f32>, Vec<f32>) {
        let batch = skills.len();
        let input = Input { dense: MatRef::from_column_major_slice(dense, net.dense_in, batch), skills };
        let mut cache = Cache::default();
        net.forward(params, input, &mut cache);
        // Loss: Σ weights ⊙ output² / 2, so d_out = weights ⊙ output.
        let out = cache.output().to_vec();
        let loss: f64 = out.iter().zip(weights).map(|(y, w)| 0.5 * (*w as f64) * (*y as f64).powi(2)).sum();
        let d_out: Vec<f32> = out.iter().zip(weights).map(|(y, w)| w * y).collect();
        let mut grads = vec![0.0; params.len()];
        let mut d_in = vec![0.0; dense.len()];
        let d_in_mat = MatMut::from_column_major_slice_mut(&mut d_in, net.dense_in, batch);
        net.backward(params, input, &mut cache, &d_out, &mut grads, Some(d_in_mat));
        (loss, grads, d_in)
    }

    #[test]
    fn mlp_gradients_match_finite_differences() {
        let net = Mlp::new(5, 3, &[7, 6], 4);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut params = vec![0.0; net.num_params()];
        net.init(&mut params, &mut rng);
        // Non-zero biases so the test covers them.
        for p in params.iter_mut() {
            *p += rng.random_range(-0.1..0.1);
        }
        let batch = 6;
        let mut dense: Vec<f32> = (0..5 * batch).map(|_| rng.random_range(-1.0..1.0)).collect();
        let skills: Vec<u16> = (0..batch).map(|b| (b % 3) as u16).collect();
        let weights: Vec<f32> = (0..4 * batch).map(|_| rng.random_range(0.5..1.5)).collect();
        let (_, grads, d_in) = loss_and_grad(&net, &params, &dense, &skills, &weights);
        let d0 = dense.clone();
        check_grads("params", &grads, &mut params.clone(), &mut |p| loss_and_grad(&net, p, &d0, &skills, &weights).0);
        check_grads("input", &d_in, &mut dense, &mut |d| loss_and_grad(&net, &params, d, &skills, &weights).0);
    }

    #[test]
    fn one_hot_skills_equal_explicit_one_hot_inputs() {
        // A net fed skills must compute exactly what a net fed the explicit one-hot vector does.
        let with_skills = Mlp::new(4, 3, &[8], 2);
        let explicit = Mlp::new(7, 0, &[8], 2);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut params = vec![0.0; with_skills.num_params()];
        with_skills.init(&mut params, &mut rng);
        let skills = [2u16, 0, 1];
        let dense: Vec<f32> = (0..12).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut onehot = Vec::new();
        for (b, &z) in skills.iter().enumerate() {
            onehot.extend_from_slice(&dense[b * 4..b * 4 + 4]);
            onehot.extend((0..3).map(|k| if k == z as usize { 1.0 } else { 0.0 }));
        }
        let (mut c1, mut c2) = (Cache::default(), Cache::default());
        with_skills.forward(
            &params,
            Input { dense: MatRef::from_column_major_slice(&dense, 4, 3), skills: &skills },
            &mut c1,
        );
        explicit.forward(
            &params,
            Input { dense: MatRef::from_column_major_slice(&onehot, 7, 3), skills: &[] },
            &mut c2,
        );
        for (a, b) in c1.output().iter().zip(c2.output()) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
    }

    #[test]
    fn xavier_init_bounds_and_zero_bias() {
        let net = Mlp::new(67, 0, &[300], 52);
        let mut params = vec![1.0; net.num_params()];
        net.init(&mut params, &mut ChaCha8Rng::seed_from_u64(0));
        let limit = (6.0f32 / (67.0 + 300.0)).sqrt();
        assert!(params[..67 * 300].iter().all(|w| w.abs() < limit));
        assert!(params[67 * 300..67 * 300 + 300].iter().all(|b| *b == 0.0));
        assert_eq!(net.num_params(), 67 * 300 + 300 + 300 * 52 + 52);
    }

    #[test]
    fn torch_init_draws_weights_and_biases_within_one_over_root_fan_in() {
        // Fan-in 17 + 3 skills = 20 for the first layer, 256 for the output layer.
        let net = Mlp::new(17, 3, &[256], 6);
        let mut params = vec![9.0; net.num_params()];
        net.init_as(Init::Torch, &mut params, &mut ChaCha8Rng::seed_from_u64(0));
        let (first, out) = params.split_at(20 * 256 + 256);
        let (l1, l2) = (1.0 / 20f32.sqrt(), 1.0 / 256f32.sqrt());
        assert!(first.iter().all(|p| p.abs() < l1));
        assert!(out.iter().all(|p| p.abs() < l2));
        // Biases are drawn, not zero, and the bounds are reached to within a few percent.
        assert!(first[20 * 256..].iter().all(|b| *b != 0.0));
        assert!(out.iter().fold(0f32, |m, p| m.max(p.abs())) > 0.95 * l2);
    }

    #[test]
    fn adam_first_step_moves_by_lr() {
        // With bias correction, Adam's first step is lr·sign(g) (up to ε).
        let mut adam = Adam::new(3, 0.1);
        let mut p = vec![1.0, 1.0, 1.0];
        adam.update(&mut p, &[2.0, -0.5, 0.0]);
        assert!((p[0] - 0.9).abs() < 1e-6 && (p[1] - 1.1).abs() < 1e-6 && p[2] == 1.0, "{p:?}");
    }

    #[test]
    fn polyak_moves_target_by_tau() {
        let mut t = vec![0.0, 1.0];
        polyak(&mut t, &[1.0, 1.0], 0.01);
        assert_eq!(t, vec![0.01, 1.0]);
    }
}
