//! Classical fixed-step Runge–Kutta 4 over a fixed-size state.

/// One RK4 step of `dx/dt = f(x)` from `x` over `dt`.
pub fn rk4_step<const N: usize>(
    x: &[f64; N],
    dt: f64,
    f: impl Fn(&[f64; N]) -> [f64; N],
) -> [f64; N] {
    let add = |a: &[f64; N], k: &[f64; N], h: f64| {
        let mut out = *a;
        for (o, k) in out.iter_mut().zip(k) {
            *o += h * k;
        }
        out
    };
    let k1 = f(x);
    let k2 = f(&add(x, &k1, dt / 2.0));
    let k3 = f(&add(x, &k2, dt / 2.0));
    let k4 = f(&add(x, &k3, dt));
    let mut out = *x;
    for i in 0..N {
        out[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponential_decay_is_fourth_order_accurate() {
        // x' = -x from 1 over 1 s: error ~ dt^4.
        let run = |dt: f64| {
            let mut x = [1.0];
            for _ in 0..(1.0 / dt).round() as usize {
                x = rk4_step(&x, dt, |x| [-x[0]]);
            }
            (x[0] - (-1.0f64).exp()).abs()
        };
        let (e1, e2) = (run(0.1), run(0.05));
        assert!(e1 < 1e-6, "{e1}");
        let order = (e1 / e2).log2();
        assert!((3.7..4.3).contains(&order), "order {order}");
    }
}
