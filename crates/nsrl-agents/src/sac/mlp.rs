//! A plain multilayer perceptron on a flat parameter slice, with a
//! hand-written backward pass (`gemm` matmuls, no autodiff graph).
//!
//! SAC's update needs, besides the usual weight gradients, the gradient of a
//! critic with respect to its *input* (the actor's loss reaches the actor
//! through `Q(s, a)`), and it runs eight forward passes per gradient step on
//! 256-sample batches. candle's autodiff spends most of such an update in
//! per-op dispatch (DESIGN.md: ≈ 60 graph ops cost 0.9 ms on a PPO
//! minibatch), so, as [`crate::fused`] does for PPO, the passes are written
//! out here; the tests in `tests.rs` check every gradient against finite
//! differences.
//!
//! Parameters of layer `l` are `W_l` (`[out, in]`, row-major, PyTorch's
//! `nn.Linear` layout) followed by `b_l` (`[out]`); layers follow each
//! other in one flat slice. Activations are row-major `[B, width]`. Hidden
//! layers are followed by the activation, the last layer is linear.

use rand::Rng;

use crate::fused::matmul;
use crate::policy::Activation;

/// The shape of an MLP: layer widths `dims[0] → dims[1] → … → dims[L]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    dims: Vec<usize>,
    act: Activation,
}

/// The activations of one forward pass: `acts[0]` is the input, `acts[l]`
/// the output of layer `l − 1` (after the activation for hidden layers).
pub type Acts = Vec<Vec<f32>>;

impl Mlp {
    /// An MLP with layer widths `dims` (input first, output last; at least
    /// two entries) and hidden activation `act`.
    pub fn new(dims: Vec<usize>, act: Activation) -> Self {
        assert!(dims.len() >= 2, "an MLP needs an input and an output width");
        Mlp { dims, act }
    }

    /// Input width.
    pub fn input_dim(&self) -> usize {
        self.dims[0]
    }

    /// Output width.
    pub fn output_dim(&self) -> usize {
        *self.dims.last().expect("dims is non-empty")
    }

    /// Number of linear layers.
    pub fn n_layers(&self) -> usize {
        self.dims.len() - 1
    }

    /// Offsets of `(W_l, b_l)` in the flat parameter slice.
    pub fn layer_offsets(&self, l: usize) -> (usize, usize) {
        let mut off = 0;
        for i in 0..l {
            off += self.dims[i + 1] * self.dims[i] + self.dims[i + 1];
        }
        (off, off + self.dims[l + 1] * self.dims[l])
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        (0..self.n_layers())
            .map(|l| self.dims[l + 1] * (self.dims[l] + 1))
            .sum()
    }

    /// PyTorch's default `nn.Linear` initialisation (SB3's SAC does not
    /// change it): weights and biases `U(−1/√in, 1/√in)`.
    pub fn init<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f32> {
        let mut p = Vec::with_capacity(self.n_params());
        for l in 0..self.n_layers() {
            let (inp, out) = (self.dims[l], self.dims[l + 1]);
            let bound = 1.0 / (inp as f32).sqrt();
            for _ in 0..out * inp + out {
                p.push(rng.random_range(-bound..bound));
            }
        }
        p
    }

    /// Forward pass of `b` inputs `x` (`[b, input_dim]`).
    pub fn forward(&self, p: &[f32], x: &[f32], b: usize) -> Acts {
        debug_assert_eq!(p.len(), self.n_params());
        debug_assert_eq!(x.len(), b * self.input_dim());
        let mut acts = Vec::with_capacity(self.dims.len());
        acts.push(x.to_vec());
        for l in 0..self.n_layers() {
            let (inp, out) = (self.dims[l], self.dims[l + 1]);
            let (wo, bo) = self.layer_offsets(l);
            let mut z = vec![0f32; b * out];
            matmul(
                &mut z,
                &acts[l],
                &p[wo..bo],
                b,
                out,
                inp,
                false,
                true,
                false,
            );
            let bias = &p[bo..bo + out];
            let last = l + 1 == self.n_layers();
            for row in z.chunks_exact_mut(out) {
                for (v, &bb) in row.iter_mut().zip(bias) {
                    *v += bb;
                    if !last {
                        *v = self.act.apply_f32(*v);
                    }
                }
            }
            acts.push(z);
        }
        acts
    }

    /// Backward pass from `dy` = dLoss/d(output) (`[b, output_dim]`):
    /// adds the parameter gradient into `grad` when given, and returns
    /// dLoss/d(input) (`[b, input_dim]`) when `want_dx`.
    pub fn backward(
        &self,
        p: &[f32],
        acts: &Acts,
        dy: Vec<f32>,
        b: usize,
        mut grad: Option<&mut [f32]>,
        want_dx: bool,
    ) -> Option<Vec<f32>> {
        let mut dz = dy;
        for l in (0..self.n_layers()).rev() {
            let (inp, out) = (self.dims[l], self.dims[l + 1]);
            let (wo, bo) = self.layer_offsets(l);
            if let Some(g) = grad.as_deref_mut() {
                // dW = dZᵀ · X_in (out × in); db = Σ_rows dZ.
                matmul(
                    &mut g[wo..bo],
                    &dz,
                    &acts[l],
                    out,
                    inp,
                    b,
                    true,
                    false,
                    true,
                );
                let db = &mut g[bo..bo + out];
                for row in dz.chunks_exact(out) {
                    for (gg, &d) in db.iter_mut().zip(row) {
                        *gg += d;
                    }
                }
            }
            if l == 0 && !want_dx {
                return None;
            }
            // dX_in = dZ · W (b × in), then through the previous activation.
            let mut dx = vec![0f32; b * inp];
            matmul(&mut dx, &dz, &p[wo..bo], b, inp, out, false, false, false);
            if l == 0 {
                return Some(dx);
            }
            for (d, &h) in dx.iter_mut().zip(&acts[l]) {
                *d *= self.act.deriv_from_output(h);
            }
            dz = dx;
        }
        None
    }
}
