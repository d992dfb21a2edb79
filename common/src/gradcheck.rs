//! Finite-difference gradient checks, shared by the tests of every crate.

/// Central finite difference in f64 of `f` around `x[i]`.
pub fn numeric_grad(x: &mut [f32], i: usize, h: f32, f: &mut dyn FnMut(&[f32]) -> f64) -> f64 {
    let orig = x[i];
    x[i] = orig + h;
    let up = f(x);
    x[i] = orig - h;
    let down = f(x);
    x[i] = orig;
    (up - down) / (2.0 * h as f64)
}

/// Checks analytic vs numeric gradient on a sample of coordinates; relative error bound.
pub fn check_grads(name: &str, analytic: &[f32], x: &mut [f32], f: &mut dyn FnMut(&[f32]) -> f64) {
    let stride = (x.len() / 60).max(1);
    let mut worst = 0.0f64;
    for i in (0..x.len()).step_by(stride).chain([x.len() - 1]) {
        let num = numeric_grad(x, i, 1e-2, f);
        let ana = analytic[i] as f64;
        let err = (num - ana).abs() / (num.abs() + ana.abs()).max(1e-2);
        worst = worst.max(err);
        assert!(err < 2e-2, "{name}[{i}]: analytic {ana} vs numeric {num}");
    }
    assert!(worst.is_finite());
}
