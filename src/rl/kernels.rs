//! Dense linear-algebra kernels over row-major slices.
//!
//! Every output element is computed by one task in a fixed order, so results are bit-identical
//! whatever the rayon thread count. Large products are split over rows with rayon.

use rayon::prelude::*;

/// Work (multiply-adds) below which a product runs on the calling thread.
const PARALLEL_WORK: usize = 1 << 17;

/// Dot product with eight partial sums (vectorises; the summation order is fixed).
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0f32;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// Four dot products of `x` with the rows `w0..w3` sharing the loads of `x`.
#[inline]
fn dot4(x: &[f32], w0: &[f32], w1: &[f32], w2: &[f32], w3: &[f32]) -> [f32; 4] {
    let n = x.len();
    let (w0, w1, w2, w3) = (&w0[..n], &w1[..n], &w2[..n], &w3[..n]);
    let mut a0 = [0.0f32; 8];
    let mut a1 = [0.0f32; 8];
    let mut a2 = [0.0f32; 8];
    let mut a3 = [0.0f32; 8];
    let full = n / 8 * 8;
    let mut i = 0;
    while i < full {
        let xs = &x[i..i + 8];
        let (r0, r1, r2, r3) = (&w0[i..i + 8], &w1[i..i + 8], &w2[i..i + 8], &w3[i..i + 8]);
        for k in 0..8 {
            a0[k] += xs[k] * r0[k];
            a1[k] += xs[k] * r1[k];
            a2[k] += xs[k] * r2[k];
            a3[k] += xs[k] * r3[k];
        }
        i += 8;
    }
    let fold = |acc: &[f32; 8], w: &[f32]| {
        let mut tail = 0.0f32;
        for j in full..n {
            tail += x[j] * w[j];
        }
        ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
    };
    [fold(&a0, w0), fold(&a1, w1), fold(&a2, w2), fold(&a3, w3)]
}

/// `y[r][o] += a * x[r][..]` style update: `y += alpha * x`.
#[inline]
pub fn axpy(alpha: f32, x: &[f32], y: &mut [f32]) {
    for (yv, xv) in y.iter_mut().zip(x) {
        *yv += alpha * xv;
    }
}

/// One row of `y = x Wᵀ + b`.
#[inline]
fn forward_row(x: &[f32], weight: &[f32], bias: &[f32], inputs: usize, y: &mut [f32]) {
    let outputs = y.len();
    let mut o = 0;
    while o + 4 <= outputs {
        let w = |k: usize| &weight[(o + k) * inputs..(o + k + 1) * inputs];
        let d = dot4(x, w(0), w(1), w(2), w(3));
        for k in 0..4 {
            y[o + k] = d[k] + bias[o + k];
        }
        o += 4;
    }
    while o < outputs {
        y[o] = dot(x, &weight[o * inputs..(o + 1) * inputs]) + bias[o];
        o += 1;
    }
}

/// `y = x Wᵀ + b` for `rows` rows: `x` is `[rows][inputs]`, `weight` `[outputs][inputs]`,
/// `bias` `[outputs]`, `y` `[rows][outputs]`.
pub fn linear_forward(
    x: &[f32],
    rows: usize,
    inputs: usize,
    weight: &[f32],
    bias: &[f32],
    outputs: usize,
    y: &mut [f32],
) {
    let x = &x[..rows * inputs];
    let y = &mut y[..rows * outputs];
    let work = rows * inputs * outputs;
    if work < PARALLEL_WORK || rows < 2 {
        for (xr, yr) in x.chunks_exact(inputs).zip(y.chunks_exact_mut(outputs)) {
            forward_row(xr, weight, bias, inputs, yr);
        }
    } else {
        let chunk = (PARALLEL_WORK / (inputs * outputs)).clamp(1, rows);
        y.par_chunks_mut(chunk * outputs)
            .zip(x.par_chunks(chunk * inputs))
            .for_each(|(yc, xc)| {
                for (xr, yr) in xc.chunks_exact(inputs).zip(yc.chunks_exact_mut(outputs)) {
                    forward_row(xr, weight, bias, inputs, yr);
                }
            });
    }
}

/// Input gradient `dx = dy W` for `rows` rows (`dx` is overwritten).
pub fn linear_backward_input(
    dy: &[f32],
    rows: usize,
    outputs: usize,
    weight: &[f32],
    inputs: usize,
    dx: &mut [f32],
) {
    let dy = &dy[..rows * outputs];
    let dx = &mut dx[..rows * inputs];
    let row = |dyr: &[f32], dxr: &mut [f32]| {
        dxr.fill(0.0);
        for (o, &g) in dyr.iter().enumerate() {
            axpy(g, &weight[o * inputs..(o + 1) * inputs], dxr);
        }
    };
    if rows * inputs * outputs < PARALLEL_WORK || rows < 2 {
        for (dyr, dxr) in dy.chunks_exact(outputs).zip(dx.chunks_exact_mut(inputs)) {
            row(dyr, dxr);
        }
    } else {
        let chunk = (PARALLEL_WORK / (inputs * outputs)).clamp(1, rows);
        dx.par_chunks_mut(chunk * inputs)
            .zip(dy.par_chunks(chunk * outputs))
            .for_each(|(dxc, dyc)| {
                for (dyr, dxr) in dyc.chunks_exact(outputs).zip(dxc.chunks_exact_mut(inputs)) {
                    row(dyr, dxr);
                }
            });
    }
}

/// Parameter gradients accumulated over `rows` rows: `dW += dyᵀ x`, `db += Σ dy`.
#[allow(clippy::too_many_arguments)]
pub fn linear_backward_params(
    dy: &[f32],
    x: &[f32],
    rows: usize,
    inputs: usize,
    outputs: usize,
    d_weight: &mut [f32],
    d_bias: &mut [f32],
) {
    let dy = &dy[..rows * outputs];
    let x = &x[..rows * inputs];
    // Rows in blocks so the block of `x` stays in cache while every output row uses it.
    const BLOCK: usize = 32;
    let out_row = |o: usize, dw: &mut [f32], db: &mut f32| {
        let mut r0 = 0;
        while r0 < rows {
            let r1 = (r0 + BLOCK).min(rows);
            for r in r0..r1 {
                let g = dy[r * outputs + o];
                if g != 0.0 {
                    axpy(g, &x[r * inputs..(r + 1) * inputs], dw);
                }
                *db += g;
            }
            r0 = r1;
        }
    };
    let d_weight = &mut d_weight[..outputs * inputs];
    let d_bias = &mut d_bias[..outputs];
    if rows * inputs * outputs < PARALLEL_WORK || outputs < 2 {
        for (o, (dw, db)) in d_weight
            .chunks_exact_mut(inputs)
            .zip(d_bias.iter_mut())
            .enumerate()
        {
            out_row(o, dw, db);
        }
    } else {
        d_weight
            .par_chunks_mut(inputs)
            .zip(d_bias.par_iter_mut())
            .enumerate()
            .for_each(|(o, (dw, db))| out_row(o, dw, db));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(x: &[f32], rows: usize, inp: usize, w: &[f32], b: &[f32], out: usize) -> Vec<f32> {
        let mut y = vec![0.0; rows * out];
        for r in 0..rows {
            for o in 0..out {
                let mut s = b[o] as f64;
                for i in 0..inp {
                    s += x[r * inp + i] as f64 * w[o * inp + i] as f64;
                }
                y[r * out + o] = s as f32;
            }
        }
        y
    }

    #[test]
    fn forward_matches_naive_serial_and_parallel() {
        for &(rows, inp, out) in &[(3, 5, 7), (300, 37, 65), (1, 133, 128)] {
            let x: Vec<f32> = (0..rows * inp)
                .map(|k| ((k * 7 % 13) as f32 - 6.0) / 5.0)
                .collect();
            let w: Vec<f32> = (0..out * inp)
                .map(|k| ((k * 5 % 11) as f32 - 5.0) / 7.0)
                .collect();
            let b: Vec<f32> = (0..out).map(|k| k as f32 * 0.1).collect();
            let mut y = vec![0.0; rows * out];
            linear_forward(&x, rows, inp, &w, &b, out, &mut y);
            let want = naive(&x, rows, inp, &w, &b, out);
            for (a, e) in y.iter().zip(&want) {
                assert!((a - e).abs() < 1e-3 * (1.0 + e.abs()), "{a} vs {e}");
            }
        }
    }

    #[test]
    fn backward_matches_naive() {
        let (rows, inp, out) = (9, 6, 5);
        let x: Vec<f32> = (0..rows * inp).map(|k| (k as f32).sin()).collect();
        let w: Vec<f32> = (0..out * inp).map(|k| (k as f32 * 0.3).cos()).collect();
        let dy: Vec<f32> = (0..rows * out).map(|k| (k as f32 * 0.7).sin()).collect();
        let mut dx = vec![0.0; rows * inp];
        linear_backward_input(&dy, rows, out, &w, inp, &mut dx);
        let mut dw = vec![0.0; out * inp];
        let mut db = vec![0.0; out];
        linear_backward_params(&dy, &x, rows, inp, out, &mut dw, &mut db);
        for r in 0..rows {
            for i in 0..inp {
                let e: f32 = (0..out).map(|o| dy[r * out + o] * w[o * inp + i]).sum();
                assert!((dx[r * inp + i] - e).abs() < 1e-4);
            }
        }
        for o in 0..out {
            for i in 0..inp {
                let e: f32 = (0..rows).map(|r| dy[r * out + o] * x[r * inp + i]).sum();
                assert!((dw[o * inp + i] - e).abs() < 1e-4);
            }
            let e: f32 = (0..rows).map(|r| dy[r * out + o]).sum();
            assert!((db[o] - e).abs() < 1e-4);
        }
    }
}
