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

/// `out[a][b] = x_a · w_b` for `A` rows of `x` and `B` rows of `w` (length `n` each), every
/// product with eight lane accumulators over chunks of eight, folded like [`dot`] — so a value
/// is bit-identical whichever block computes it.
#[inline(always)]
fn dot_block<const A: usize, const B: usize>(
    xs: [&[f32]; A],
    ws: [&[f32]; B],
    n: usize,
) -> [[f32; B]; A] {
    let mut acc = [[[0.0f32; 8]; B]; A];
    let full = n / 8 * 8;
    let mut i = 0;
    while i < full {
        let mut wv = [[0.0f32; 8]; B];
        for b in 0..B {
            wv[b].copy_from_slice(&ws[b][i..i + 8]);
        }
        for a in 0..A {
            let mut xv = [0.0f32; 8];
            xv.copy_from_slice(&xs[a][i..i + 8]);
            for b in 0..B {
                for k in 0..8 {
                    acc[a][b][k] += xv[k] * wv[b][k];
                }
            }
        }
        i += 8;
    }
    let mut out = [[0.0f32; B]; A];
    for a in 0..A {
        for b in 0..B {
            let c = &acc[a][b];
            let mut tail = 0.0f32;
            for j in full..n {
                tail += xs[a][j] * ws[b][j];
            }
            out[a][b] = ((c[0] + c[4]) + (c[1] + c[5])) + ((c[2] + c[6]) + (c[3] + c[7])) + tail;
        }
    }
    out
}

/// Rows of `y = x Wᵀ + b` (`x` `[rows][inputs]`, `y` `[rows][outputs]`), in 2 × 4 blocks.
#[inline(always)]
fn forward_rows(
    x: &[f32],
    weight: &[f32],
    bias: &[f32],
    inputs: usize,
    outputs: usize,
    y: &mut [f32],
) {
    let rows = y.len() / outputs;
    let xr = |r: usize| &x[r * inputs..(r + 1) * inputs];
    let wr = |o: usize| &weight[o * inputs..(o + 1) * inputs];
    let mut r = 0;
    while r < rows {
        let pair = r + 2 <= rows;
        let mut o = 0;
        while o + 4 <= outputs {
            let ws = [wr(o), wr(o + 1), wr(o + 2), wr(o + 3)];
            if pair {
                let d = dot_block::<2, 4>([xr(r), xr(r + 1)], ws, inputs);
                for a in 0..2 {
                    for b in 0..4 {
                        y[(r + a) * outputs + o + b] = d[a][b] + bias[o + b];
                    }
                }
            } else {
                let d = dot_block::<1, 4>([xr(r)], ws, inputs);
                for b in 0..4 {
                    y[r * outputs + o + b] = d[0][b] + bias[o + b];
                }
            }
            o += 4;
        }
        while o < outputs {
            for a in 0..if pair { 2 } else { 1 } {
                let d = dot_block::<1, 1>([xr(r + a)], [wr(o)], inputs);
                y[(r + a) * outputs + o] = d[0][0] + bias[o];
            }
            o += 1;
        }
        r += if pair { 2 } else { 1 };
    }
}

/// `R` rows of `y = x Wᵀ + b` from the transposed weight `wt` (`[inputs][outputs]`): each
/// value is `(Σᵢ x[i]·W[o][i] in order of i) + b[o]`, whatever `R` is.
#[inline(always)]
fn forward_t_block<const R: usize>(
    x: &[f32],
    wt: &[f32],
    bias: &[f32],
    inputs: usize,
    outputs: usize,
    y: &mut [f32],
) {
    const COLS: usize = 16;
    let mut o = 0;
    while o < outputs {
        let width = COLS.min(outputs - o);
        let mut acc = [[0.0f32; COLS]; R];
        if width == COLS {
            for i in 0..inputs {
                let mut w = [0.0f32; COLS];
                w.copy_from_slice(&wt[i * outputs + o..i * outputs + o + COLS]);
                for r in 0..R {
                    let xv = x[r * inputs + i];
                    for k in 0..COLS {
                        acc[r][k] += xv * w[k];
                    }
                }
            }
        } else {
            for i in 0..inputs {
                let w = &wt[i * outputs + o..i * outputs + o + width];
                for r in 0..R {
                    let xv = x[r * inputs + i];
                    for k in 0..width {
                        acc[r][k] += xv * w[k];
                    }
                }
            }
        }
        for r in 0..R {
            for k in 0..width {
                y[r * outputs + o + k] = acc[r][k] + bias[o + k];
            }
        }
        o += width;
    }
}

/// Rows of `y = x Wᵀ + b` from `wt = Wᵀ`, four at a time.
#[inline(always)]
fn forward_t_rows(
    x: &[f32],
    wt: &[f32],
    bias: &[f32],
    inputs: usize,
    outputs: usize,
    y: &mut [f32],
) {
    let rows = y.len() / outputs;
    let mut r = 0;
    while r + 4 <= rows {
        forward_t_block::<4>(
            &x[r * inputs..(r + 4) * inputs],
            wt,
            bias,
            inputs,
            outputs,
            &mut y[r * outputs..(r + 4) * outputs],
        );
        r += 4;
    }
    while r < rows {
        forward_t_block::<1>(
            &x[r * inputs..(r + 1) * inputs],
            wt,
            bias,
            inputs,
            outputs,
            &mut y[r * outputs..(r + 1) * outputs],
        );
        r += 1;
    }
}

/// `R` rows of `dx = dy W` (`dx` overwritten); each value sums over outputs in order.
#[inline(always)]
fn backward_input_block<const R: usize>(
    dy: &[f32],
    weight: &[f32],
    inputs: usize,
    outputs: usize,
    dx: &mut [f32],
) {
    const COLS: usize = 16;
    let mut i = 0;
    while i < inputs {
        let width = COLS.min(inputs - i);
        let mut acc = [[0.0f32; COLS]; R];
        if width == COLS {
            for o in 0..outputs {
                let mut w = [0.0f32; COLS];
                w.copy_from_slice(&weight[o * inputs + i..o * inputs + i + COLS]);
                for r in 0..R {
                    let g = dy[r * outputs + o];
                    for k in 0..COLS {
                        acc[r][k] += g * w[k];
                    }
                }
            }
        } else {
            for o in 0..outputs {
                let w = &weight[o * inputs + i..o * inputs + i + width];
                for r in 0..R {
                    let g = dy[r * outputs + o];
                    for k in 0..width {
                        acc[r][k] += g * w[k];
                    }
                }
            }
        }
        for r in 0..R {
            dx[r * inputs + i..r * inputs + i + width].copy_from_slice(&acc[r][..width]);
        }
        i += width;
    }
}

/// Rows of `dx = dy W`, four at a time.
#[inline(always)]
fn backward_input_rows(dy: &[f32], weight: &[f32], inputs: usize, outputs: usize, dx: &mut [f32]) {
    let rows = dx.len() / inputs;
    let mut r = 0;
    while r + 4 <= rows {
        backward_input_block::<4>(
            &dy[r * outputs..(r + 4) * outputs],
            weight,
            inputs,
            outputs,
            &mut dx[r * inputs..(r + 4) * inputs],
        );
        r += 4;
    }
    while r < rows {
        backward_input_block::<1>(
            &dy[r * outputs..(r + 1) * outputs],
            weight,
            inputs,
            outputs,
            &mut dx[r * inputs..(r + 1) * inputs],
        );
        r += 1;
    }
}

/// `B` consecutive output rows starting at `o` (global index `o0 + o`) of the parameter
/// gradient; each value sums over rows in order.
#[inline(always)]
fn params_block<const B: usize>(
    dy: &[f32],
    x: &[f32],
    rows: usize,
    inputs: usize,
    outputs: usize,
    col: usize,
    o: usize,
    d_weight: &mut [f32],
    d_bias: &mut [f32],
) {
    const COLS: usize = 16;
    let mut i = 0;
    while i + COLS <= inputs {
        let mut acc = [[0.0f32; COLS]; B];
        for r in 0..rows {
            let mut xs = [0.0f32; COLS];
            xs.copy_from_slice(&x[r * inputs + i..r * inputs + i + COLS]);
            let mut g = [0.0f32; B];
            g.copy_from_slice(&dy[r * outputs + col..r * outputs + col + B]);
            for b in 0..B {
                for k in 0..COLS {
                    acc[b][k] += g[b] * xs[k];
                }
            }
        }
        for b in 0..B {
            let dw = &mut d_weight[(o + b) * inputs + i..(o + b) * inputs + i + COLS];
            for k in 0..COLS {
                dw[k] += acc[b][k];
            }
        }
        i += COLS;
    }
    if i < inputs {
        let rest = inputs - i;
        let mut acc = [[0.0f32; COLS]; B];
        for r in 0..rows {
            let xs = &x[r * inputs + i..(r + 1) * inputs];
            let mut g = [0.0f32; B];
            g.copy_from_slice(&dy[r * outputs + col..r * outputs + col + B]);
            for b in 0..B {
                for k in 0..rest {
                    acc[b][k] += g[b] * xs[k];
                }
            }
        }
        for b in 0..B {
            let dw = &mut d_weight[(o + b) * inputs + i..(o + b + 1) * inputs];
            for k in 0..rest {
                dw[k] += acc[b][k];
            }
        }
    }
    let mut acc = [0.0f32; B];
    for r in 0..rows {
        for b in 0..B {
            acc[b] += dy[r * outputs + col + b];
        }
    }
    for b in 0..B {
        d_bias[o + b] += acc[b];
    }
}

/// Output rows `o0..o0 + d_bias.len()` of `dW += dyᵀ x`, `db += Σ dy`.
#[inline(always)]
fn backward_params_outputs(
    dy: &[f32],
    x: &[f32],
    rows: usize,
    inputs: usize,
    outputs: usize,
    o0: usize,
    d_weight: &mut [f32],
    d_bias: &mut [f32],
) {
    let count = d_bias.len();
    let mut o = 0;
    while o + 4 <= count {
        params_block::<4>(dy, x, rows, inputs, outputs, o0 + o, o, d_weight, d_bias);
        o += 4;
    }
    while o < count {
        params_block::<1>(dy, x, rows, inputs, outputs, o0 + o, o, d_weight, d_bias);
        o += 1;
    }
}

/// Runs `$body` compiled for AVX2 when the CPU has it (same arithmetic, wider registers: the
/// explicit accumulation order makes both paths bit-identical), else for the baseline target.
macro_rules! dispatch {
    ($name:ident($($arg:ident: $ty:ty),*) => $inner:ident) => {
        fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                /// The body compiled for AVX2.
                ///
                /// # Safety
                /// The CPU must have AVX2.
                #[target_feature(enable = "avx,avx2")]
                unsafe fn wide($($arg: $ty),*) {
                    $inner($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU supports AVX2, checked just above.
                    unsafe { wide($($arg),*) };
                    return;
                }
            }
            $inner($($arg),*)
        }
    };
}

pub(super) use dispatch;

dispatch!(forward_rows_fast(x: &[f32], weight: &[f32], bias: &[f32], inputs: usize, outputs: usize, y: &mut [f32]) => forward_rows);
dispatch!(forward_t_fast(x: &[f32], wt: &[f32], bias: &[f32], inputs: usize, outputs: usize, y: &mut [f32]) => forward_t_rows);
dispatch!(backward_input_fast(dy: &[f32], weight: &[f32], inputs: usize, outputs: usize, dx: &mut [f32]) => backward_input_rows);
fn backward_params_fast(
    dy: &[f32],
    x: &[f32],
    rows: usize,
    inputs: usize,
    outputs: usize,
    o0: usize,
    d_weight: &mut [f32],
    d_bias: &mut [f32],
) {
    #[cfg(target_arch = "x86_64")]
    {
        /// The body compiled for AVX2.
        ///
        /// # Safety
        /// The CPU must have AVX2.
        #[target_feature(enable = "avx,avx2")]
        unsafe fn wide(
            dy: &[f32],
            x: &[f32],
            rows: usize,
            inputs: usize,
            outputs: usize,
            o0: usize,
            d_weight: &mut [f32],
            d_bias: &mut [f32],
        ) {
            backward_params_outputs(dy, x, rows, inputs, outputs, o0, d_weight, d_bias)
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            unsafe { wide(dy, x, rows, inputs, outputs, o0, d_weight, d_bias) };
            return;
        }
    }
    backward_params_outputs(dy, x, rows, inputs, outputs, o0, d_weight, d_bias)
}

/// Rows per parallel task for a product of `per_row` multiply-adds per row.
fn rows_per_task(per_row: usize, rows: usize) -> usize {
    (PARALLEL_WORK / per_row.max(1)).clamp(2, rows.max(2)) / 2 * 2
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
    let weight = &weight[..outputs * inputs];
    if rows * inputs * outputs < PARALLEL_WORK || rows < 4 {
        forward_rows_fast(x, weight, bias, inputs, outputs, y);
    } else {
        let chunk = rows_per_task(inputs * outputs, rows);
        y.par_chunks_mut(chunk * outputs)
            .zip(x.par_chunks(chunk * inputs))
            .for_each(|(yc, xc)| forward_rows_fast(xc, weight, bias, inputs, outputs, yc));
    }
}

/// `y = x Wᵀ + b` like [`linear_forward`] but from the transposed weight `wt`
/// (`[inputs][outputs]`), which vectorises over outputs. Each value is summed over inputs in
/// order, so one row alone and the same row inside a batch give identical bits.
pub fn linear_forward_t(
    x: &[f32],
    rows: usize,
    inputs: usize,
    wt: &[f32],
    bias: &[f32],
    outputs: usize,
    y: &mut [f32],
) {
    let x = &x[..rows * inputs];
    let y = &mut y[..rows * outputs];
    let wt = &wt[..outputs * inputs];
    if rows * inputs * outputs < PARALLEL_WORK || rows < 8 {
        forward_t_fast(x, wt, bias, inputs, outputs, y);
    } else {
        let chunk = (rows_per_task(inputs * outputs, rows) / 4 * 4).max(4);
        y.par_chunks_mut(chunk * outputs)
            .zip(x.par_chunks(chunk * inputs))
            .for_each(|(yc, xc)| forward_t_fast(xc, wt, bias, inputs, outputs, yc));
    }
}

/// Transpose `[rows][cols]` into `out` (`[cols][rows]`), in tiles of 8 × 8 so that both
/// sides stay in cache.
pub fn transpose(a: &[f32], rows: usize, cols: usize, out: &mut [f32]) {
    const TILE: usize = 8;
    let (a, out) = (&a[..rows * cols], &mut out[..rows * cols]);
    for r0 in (0..rows).step_by(TILE) {
        for c0 in (0..cols).step_by(TILE) {
            for r in r0..(r0 + TILE).min(rows) {
                for c in c0..(c0 + TILE).min(cols) {
                    out[c * rows + r] = a[r * cols + c];
                }
            }
        }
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
    let weight = &weight[..outputs * inputs];
    if rows * inputs * outputs < PARALLEL_WORK || rows < 4 {
        backward_input_fast(dy, weight, inputs, outputs, dx);
    } else {
        let chunk = rows_per_task(inputs * outputs, rows);
        dx.par_chunks_mut(chunk * inputs)
            .zip(dy.par_chunks(chunk * outputs))
            .for_each(|(dxc, dyc)| backward_input_fast(dyc, weight, inputs, outputs, dxc));
    }
}

/// Parameter gradients accumulated over `rows` rows: `dW += dyᵀ x`, `db += Σ dy`.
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
    let d_weight = &mut d_weight[..outputs * inputs];
    let d_bias = &mut d_bias[..outputs];
    if rows * inputs * outputs < PARALLEL_WORK || outputs < 8 {
        backward_params_fast(dy, x, rows, inputs, outputs, 0, d_weight, d_bias);
    } else {
        // Output rows in blocks of 4 per task group.
        let per_task = ((PARALLEL_WORK / (rows * inputs).max(1)).max(4) / 4 * 4).min(outputs);
        d_weight
            .par_chunks_mut(per_task * inputs)
            .zip(d_bias.par_chunks_mut(per_task))
            .enumerate()
            .for_each(|(k, (dw, db))| {
                backward_params_fast(dy, x, rows, inputs, outputs, k * per_task, dw, db)
            });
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
            let mut wt = vec![0.0; out * inp];
            transpose(&w, out, inp, &mut wt);
            let mut yt = vec![0.0; rows * out];
            linear_forward_t(&x, rows, inp, &wt, &b, out, &mut yt);
            for (a, e) in yt.iter().zip(&want) {
                assert!((a - e).abs() < 1e-3 * (1.0 + e.abs()), "{a} vs {e}");
            }
            // One row alone equals the same row in the batch, bit for bit.
            let last = rows - 1;
            let mut one = vec![0.0; out];
            linear_forward_t(&x[last * inp..], 1, inp, &wt, &b, out, &mut one);
            assert_eq!(&one[..], &yt[last * out..]);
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
