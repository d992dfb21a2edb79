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

/// Checks an analytic gradient against central differences on ~60 coordinates (and the last):
/// relative error below 2 %, with differences under 1e-4 counted as equal. Nets are f32 and
/// ReLU has kinks, so each coordinate is tried with three step sizes: a step that crosses a kink,
/// or one so small that f32 rounding dominates, spoils one of them; a wrong gradient fails all.
pub fn check_grads(name: &str, analytic: &[f32], x: &mut [f32], f: &mut dyn FnMut(&[f32]) -> f64) {
    assert_eq!(analytic.len(), x.len(), "{name}: gradient length");
    let stride = (x.len() / 60).max(1);
    for i in (0..x.len()).step_by(stride).chain([x.len() - 1]) {
        let ana = analytic[i] as f64;
        let (err, num) = [1e-2, 3e-3, 1e-3]
            .into_iter()
            .map(|h| {
                let num = numeric_grad(x, i, h, f);
                ((num - ana).abs() / (num.abs() + ana.abs()).max(5e-3), num)
            })
            .fold((f64::INFINITY, 0.0), |best, e| if e.0 < best.0 { e } else { best });
        assert!(err < 2e-2, "{name}[{i}]: analytic {ana} vs numeric {num}");
    }
}
