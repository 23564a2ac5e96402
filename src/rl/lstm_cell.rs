//! The elementwise part of an LSTM step for a block of rows: gate nonlinearities and the cell
//! update forward, the gate pre-activation gradients backward. Compiled for AVX2 when the CPU
//! has it; every value is the same expression in the same order on either path, so acting one
//! row at a time and the batched passes give identical bits.

use super::kernels::dispatch;
use super::mlp::{fast_sigmoid, fast_tanh};

/// Rows of one step forward. `gates` (`[row][4·hidden]`, blocks i, o, f, g) holds `W x + b`
/// and gets `recurrent` (`R h`, same layout) added, then its nonlinearities; `cell` holds the
/// cell state entering the step and is replaced by `c'`; `tanh_c` and `h` receive `tanh(c')`
/// and `h' = σ(o)·tanh(c')` (`[row][hidden]` each).
#[inline(always)]
fn forward_rows(
    gates: &mut [f32],
    recurrent: &[f32],
    cell: &mut [f32],
    tanh_c: &mut [f32],
    h: &mut [f32],
    hidden: usize,
) {
    for ((((g, z), c), tc), hr) in gates
        .chunks_exact_mut(4 * hidden)
        .zip(recurrent.chunks_exact(4 * hidden))
        .zip(cell.chunks_exact_mut(hidden))
        .zip(tanh_c.chunks_exact_mut(hidden))
        .zip(h.chunks_exact_mut(hidden))
    {
        for (a, b) in g.iter_mut().zip(z) {
            *a += b;
        }
        let (sig, cand) = g.split_at_mut(3 * hidden);
        for v in sig.iter_mut() {
            *v = fast_sigmoid(*v);
        }
        for v in cand.iter_mut() {
            *v = fast_tanh(*v);
        }
        let (i, rest) = sig.split_at(hidden);
        let (o, f) = rest.split_at(hidden);
        for j in 0..hidden {
            let next = f[j] * c[j] + i[j] * cand[j];
            c[j] = next;
            let t = fast_tanh(next);
            tc[j] = t;
            hr[j] = o[j] * t;
        }
    }
}

dispatch!(forward_fast(gates: &mut [f32], recurrent: &[f32], cell: &mut [f32], tanh_c: &mut [f32], h: &mut [f32], hidden: usize) => forward_rows);

/// Forward the rows of one step (see the module): `gates` `[rows][4·hidden]`, `recurrent`
/// the same, `cell`, `tanh_c`, `h` `[rows][hidden]`.
pub(super) fn forward(
    gates: &mut [f32],
    recurrent: &[f32],
    cell: &mut [f32],
    tanh_c: &mut [f32],
    h: &mut [f32],
    hidden: usize,
) {
    assert!(hidden > 0 && gates.len() == 4 * h.len() && recurrent.len() == gates.len());
    assert!(cell.len() == h.len() && tanh_c.len() == h.len() && h.len().is_multiple_of(hidden));
    forward_fast(gates, recurrent, cell, tanh_c, h, hidden)
}

/// What [`backward`] reads of one step's cached forward pass.
pub(super) struct StepCache<'a> {
    /// Gates after their nonlinearity, `[row][4·hidden]`.
    pub gates: &'a [f32],
    /// `tanh(c')`, `[row][hidden]`.
    pub tanh_c: &'a [f32],
    /// Cell state entering the step, `[row][hidden]`.
    pub c_prev: &'a [f32],
    /// Units of the layer.
    pub hidden: usize,
}

#[inline(always)]
fn backward_rows(s: &StepCache, d_out: &[f32], dh: &[f32], dc: &mut [f32], dz: &mut [f32]) {
    let hidden = s.hidden;
    for (((((g, tc), cp), dout), (dhr, dcr)), z) in s
        .gates
        .chunks_exact(4 * hidden)
        .zip(s.tanh_c.chunks_exact(hidden))
        .zip(s.c_prev.chunks_exact(hidden))
        .zip(d_out.chunks_exact(hidden))
        .zip(dh.chunks_exact(hidden).zip(dc.chunks_exact_mut(hidden)))
        .zip(dz.chunks_exact_mut(4 * hidden))
    {
        let (ig, rest) = g.split_at(hidden);
        let (og, rest) = rest.split_at(hidden);
        let (fg, gg) = rest.split_at(hidden);
        let (zi, rest) = z.split_at_mut(hidden);
        let (zo, rest) = rest.split_at_mut(hidden);
        let (zf, zg) = rest.split_at_mut(hidden);
        for j in 0..hidden {
            let t = tc[j];
            let dhj = dout[j] + dhr[j];
            let dcj = dcr[j] + dhj * og[j] * (1.0 - t * t);
            zi[j] = dcj * gg[j] * ig[j] * (1.0 - ig[j]);
            zo[j] = dhj * t * og[j] * (1.0 - og[j]);
            zf[j] = dcj * cp[j] * fg[j] * (1.0 - fg[j]);
            zg[j] = dcj * ig[j] * (1.0 - gg[j] * gg[j]);
            dcr[j] = dcj * fg[j];
        }
    }
}

/// Gate pre-activation gradients `dz` (`[row][4·hidden]`) of one step's rows, from the loss
/// gradient `d_out` with respect to their outputs `h'`, the gradient `dh` reaching `h'` from
/// the next step and `dc` reaching `c'` (replaced by the gradient reaching the cell state
/// entering the step, before any reset).
pub(super) fn backward(s: &StepCache, d_out: &[f32], dh: &[f32], dc: &mut [f32], dz: &mut [f32]) {
    assert!(s.hidden > 0 && s.gates.len() == 4 * dh.len() && dh.len().is_multiple_of(s.hidden));
    assert!(d_out.len() == dh.len() && dc.len() == dh.len() && dz.len() == s.gates.len());
    assert!(s.tanh_c.len() == dh.len() && s.c_prev.len() == dh.len());
    #[cfg(target_arch = "x86_64")]
    {
        /// The body compiled for AVX2.
        ///
        /// # Safety
        /// The CPU must have AVX2.
        #[target_feature(enable = "avx,avx2")]
        unsafe fn wide(s: &StepCache, d_out: &[f32], dh: &[f32], dc: &mut [f32], dz: &mut [f32]) {
            backward_rows(s, d_out, dh, dc, dz)
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            unsafe { wide(s, d_out, dh, dc, dz) };
            return;
        }
    }
    backward_rows(s, d_out, dh, dc, dz)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(n: usize, scale: f32, phase: f32) -> Vec<f32> {
        (0..n)
            .map(|k| (k as f32 * 0.37 + phase).sin() * scale)
            .collect()
    }

    /// The dispatched (AVX2 where the CPU has it) and the baseline code give the same bits.
    #[test]
    fn every_code_path_gives_the_same_bits() {
        let (rows, hidden) = (3, 13);
        let n = rows * hidden;
        let recurrent = values(4 * n, 2.0, 0.3);
        let cell0 = values(n, 1.5, 1.1);
        let mut fast = (
            values(4 * n, 3.0, 0.0),
            cell0.clone(),
            vec![0.0; n],
            vec![0.0; n],
        );
        let mut base = fast.clone();
        forward(
            &mut fast.0,
            &recurrent,
            &mut fast.1,
            &mut fast.2,
            &mut fast.3,
            hidden,
        );
        forward_rows(
            &mut base.0,
            &recurrent,
            &mut base.1,
            &mut base.2,
            &mut base.3,
            hidden,
        );
        assert_eq!(fast, base);
        let s = StepCache {
            gates: &fast.0,
            tanh_c: &fast.2,
            c_prev: &cell0,
            hidden,
        };
        let (d_out, dh) = (values(n, 0.8, 0.7), values(n, 0.5, 2.0));
        let mut a = (values(n, 0.4, 0.2), vec![0.0; 4 * n]);
        let mut b = a.clone();
        backward(&s, &d_out, &dh, &mut a.0, &mut a.1);
        backward_rows(&s, &d_out, &dh, &mut b.0, &mut b.1);
        assert_eq!(a, b);
        assert!(a.1.iter().all(|v| v.is_finite()) && a.1.iter().any(|&v| v != 0.0));
    }
}
