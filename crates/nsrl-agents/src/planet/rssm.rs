//! PlaNet's recurrent state-space model (Hafner et al. 2019, §3; the
//! `TransitionModel` of Kaixhin/PlaNet): a deterministic belief `h_t`
//! carried by a GRU, a diagonal-Gaussian stochastic state `s_t` with a prior
//! `p(s_t | h_t)` and a posterior `q(s_t | h_t, e_t)` given the observation's
//! embedding `e_t`, all ReLU dense layers.
//!
//! One step: `h_t = GRU(relu(W [s_{t−1}, a_{t−1}]), h_{t−1})`, then the prior
//! `relu(W h_t) → (μ, softplus(σ̃) + min_std)`, and (when observed) the
//! posterior `relu(W [h_t, e_t]) → (μ, softplus(σ̃) + min_std)`, with
//! `s_t = μ + σ ε`. The noise `ε` is an input, so a caller (the trainer with
//! its seeded generator, or a test with PyTorch's draws) fixes it.
//!
//! Variables (PyTorch's names, so weights from Kaixhin/PlaNet map one to
//! one): `fc_embed_state_action`, `rnn.{weight_ih, weight_hh, bias_ih,
//! bias_hh}` (a `torch.nn.GRUCell`, gates r, z, n),
//! `fc_embed_belief_prior`, `fc_state_prior`, `fc_embed_belief_posterior`,
//! `fc_state_posterior`.

use candle_core::{Module, Result, Tensor, D};
use candle_nn::{linear, Init, Linear, VarBuilder};

/// `log(1 + eˣ)`, computed as `relu(x) + log(1 + e^{−|x|})` (no overflow).
pub(crate) fn softplus(x: &Tensor) -> Result<Tensor> {
    let tail = (x.abs()?.neg()?.exp()? + 1.0)?.log()?;
    x.relu()? + tail
}

/// A GRU cell with `torch.nn.GRUCell`'s equations and initialisation
/// (every weight and bias uniform in ±1/√hidden):
/// `r = σ(W_ir x + b_ir + W_hr h + b_hr)`, `z = σ(W_iz x + b_iz + W_hz h + b_hz)`,
/// `n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))`, `h′ = (1 − z) ⊙ n + z ⊙ h`.
#[derive(Clone, Debug)]
pub struct GruCell {
    weight_ih: Tensor,
    weight_hh: Tensor,
    bias_ih: Tensor,
    bias_hh: Tensor,
}

impl GruCell {
    /// A cell from `input` features to a `hidden`-sized state.
    pub fn new(vb: VarBuilder, input: usize, hidden: usize) -> Result<Self> {
        let k = 1.0 / (hidden as f64).sqrt();
        let init = Init::Uniform { lo: -k, up: k };
        Ok(GruCell {
            weight_ih: vb.get_with_hints((3 * hidden, input), "weight_ih", init)?,
            weight_hh: vb.get_with_hints((3 * hidden, hidden), "weight_hh", init)?,
            bias_ih: vb.get_with_hints(3 * hidden, "bias_ih", init)?,
            bias_hh: vb.get_with_hints(3 * hidden, "bias_hh", init)?,
        })
    }

    /// One step: `x (b, input)`, `h (b, hidden)` → `h′ (b, hidden)`.
    pub fn step(&self, x: &Tensor, h: &Tensor) -> Result<Tensor> {
        let gi = x
            .matmul(&self.weight_ih.t()?)?
            .broadcast_add(&self.bias_ih)?;
        let gh = h
            .matmul(&self.weight_hh.t()?)?
            .broadcast_add(&self.bias_hh)?;
        let gi = gi.chunk(3, 1)?;
        let gh = gh.chunk(3, 1)?;
        let r = candle_nn::ops::sigmoid(&(&gi[0] + &gh[0])?)?;
        let z = candle_nn::ops::sigmoid(&(&gi[1] + &gh[1])?)?;
        let n = (&gi[2] + (r * &gh[2])?)?.tanh()?;
        // h′ = n + z ⊙ (h − n)
        &n + (z * (h - &n)?)?
    }
}

/// A diagonal Gaussian's mean and standard deviation, `(b, state)` each.
#[derive(Clone, Debug)]
pub struct Gaussian {
    /// Mean.
    pub mean: Tensor,
    /// Standard deviation (≥ the model's `min_std`).
    pub std: Tensor,
}

impl Gaussian {
    /// `mean + std ⊙ noise`.
    pub fn sample(&self, noise: &Tensor) -> Result<Tensor> {
        &self.mean + (&self.std * noise)?
    }

    /// `KL(self ‖ other)` summed over the last dimension:
    /// `Σ log(σ₂/σ₁) + (σ₁² + (μ₁ − μ₂)²) / (2σ₂²) − ½`.
    pub fn kl_to(&self, other: &Gaussian) -> Result<Tensor> {
        let var1 = self.std.sqr()?;
        let var2 = other.std.sqr()?;
        let log_ratio = (other.std.log()? - self.std.log()?)?;
        let quad = ((var1 + (&self.mean - &other.mean)?.sqr()?)? / (var2 * 2.0)?)?;
        ((log_ratio + quad)? - 0.5)?.sum(D::Minus1)
    }
}

/// What [`Rssm::observe`] computed for `T` steps of a batch of `B`
/// sequences, each stacked along a leading time axis: `(T, B, ·)`.
#[derive(Clone, Debug)]
pub struct Observed {
    /// Beliefs `h_1..h_T`.
    pub beliefs: Tensor,
    /// Posterior samples `s_1..s_T`.
    pub states: Tensor,
    /// Posterior distributions.
    pub posterior: Gaussian,
    /// Prior distributions.
    pub prior: Gaussian,
}

/// PlaNet's recurrent state-space model (see the module docs).
#[derive(Clone, Debug)]
pub struct Rssm {
    fc_embed_state_action: Linear,
    rnn: GruCell,
    fc_embed_belief_prior: Linear,
    fc_state_prior: Linear,
    fc_embed_belief_posterior: Linear,
    fc_state_posterior: Linear,
    min_std: f64,
    belief_size: usize,
    state_size: usize,
}

impl Rssm {
    /// The model for `action` dimensions and observation embeddings of
    /// size `embedding`.
    pub fn new(
        vb: VarBuilder,
        belief_size: usize,
        state_size: usize,
        hidden_size: usize,
        action: usize,
        embedding: usize,
        min_std: f64,
    ) -> Result<Self> {
        Ok(Rssm {
            fc_embed_state_action: linear(
                state_size + action,
                belief_size,
                vb.pp("fc_embed_state_action"),
            )?,
            rnn: GruCell::new(vb.pp("rnn"), belief_size, belief_size)?,
            fc_embed_belief_prior: linear(
                belief_size,
                hidden_size,
                vb.pp("fc_embed_belief_prior"),
            )?,
            fc_state_prior: linear(hidden_size, 2 * state_size, vb.pp("fc_state_prior"))?,
            fc_embed_belief_posterior: linear(
                belief_size + embedding,
                hidden_size,
                vb.pp("fc_embed_belief_posterior"),
            )?,
            fc_state_posterior: linear(hidden_size, 2 * state_size, vb.pp("fc_state_posterior"))?,
            min_std,
            belief_size,
            state_size,
        })
    }

    /// Size of the belief `h`.
    pub fn belief_size(&self) -> usize {
        self.belief_size
    }

    /// Size of the stochastic state `s`.
    pub fn state_size(&self) -> usize {
        self.state_size
    }

    fn gaussian(&self, out: &Tensor) -> Result<Gaussian> {
        let parts = out.chunk(2, 1)?;
        Ok(Gaussian {
            mean: parts[0].clone(),
            std: (softplus(&parts[1])? + self.min_std)?,
        })
    }

    /// The deterministic transition `h_t` from `s_{t−1}`, `a_{t−1}`, `h_{t−1}`.
    pub fn transition(&self, state: &Tensor, action: &Tensor, belief: &Tensor) -> Result<Tensor> {
        let x = Tensor::cat(&[state, action], 1)?;
        let hidden = self.fc_embed_state_action.forward(&x)?.relu()?;
        self.rnn.step(&hidden, belief)
    }

    /// The prior `p(s_t | h_t)`.
    pub fn prior(&self, belief: &Tensor) -> Result<Gaussian> {
        let hidden = self.fc_embed_belief_prior.forward(belief)?.relu()?;
        self.gaussian(&self.fc_state_prior.forward(&hidden)?)
    }

    /// The posterior `q(s_t | h_t, e_t)`.
    pub fn posterior(&self, belief: &Tensor, embed: &Tensor) -> Result<Gaussian> {
        let x = Tensor::cat(&[belief, embed], 1)?;
        let hidden = self.fc_embed_belief_posterior.forward(&x)?.relu()?;
        self.gaussian(&self.fc_state_posterior.forward(&hidden)?)
    }

    /// Filters `T` observed steps from `(state, belief)` at time 0:
    /// `actions (T, B, A)` are `a_0..a_{T−1}`, `embeds (T, B, E)` the
    /// embeddings of `o_1..o_T`, `noise (T, B, S)` the posterior draws.
    /// (Kaixhin/PlaNet also masks `s_{t−1}` by a non-terminal flag; nsrl's
    /// replay samples sequences within one episode, so it never applies.)
    pub fn observe(
        &self,
        state: &Tensor,
        belief: &Tensor,
        actions: &Tensor,
        embeds: &Tensor,
        noise: &Tensor,
    ) -> Result<Observed> {
        let t_len = actions.dim(0)?;
        let (mut s, mut h) = (state.clone(), belief.clone());
        let mut beliefs = Vec::with_capacity(t_len);
        let mut states = Vec::with_capacity(t_len);
        let (mut post_m, mut post_s, mut prior_m, mut prior_s) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for t in 0..t_len {
            h = self.transition(&s, &actions.get(t)?, &h)?;
            let prior = self.prior(&h)?;
            let post = self.posterior(&h, &embeds.get(t)?)?;
            s = post.sample(&noise.get(t)?)?;
            beliefs.push(h.clone());
            states.push(s.clone());
            post_m.push(post.mean);
            post_s.push(post.std);
            prior_m.push(prior.mean);
            prior_s.push(prior.std);
        }
        Ok(Observed {
            beliefs: Tensor::stack(&beliefs, 0)?,
            states: Tensor::stack(&states, 0)?,
            posterior: Gaussian {
                mean: Tensor::stack(&post_m, 0)?,
                std: Tensor::stack(&post_s, 0)?,
            },
            prior: Gaussian {
                mean: Tensor::stack(&prior_m, 0)?,
                std: Tensor::stack(&prior_s, 0)?,
            },
        })
    }

    /// One imagined step: the belief after `action` and a prior sample
    /// `s_t = μ + σ ε` (PlaNet's planner rolls out the prior this way).
    pub fn imagine(
        &self,
        state: &Tensor,
        action: &Tensor,
        belief: &Tensor,
        noise: &Tensor,
    ) -> Result<(Tensor, Tensor)> {
        let h = self.transition(state, action, belief)?;
        let s = self.prior(&h)?.sample(noise)?;
        Ok((h, s))
    }
}
