//! The flat parameter layout: every learnable tensor of a network as a named
//! slice of one `Vec<f32>`, in a stable order.
//!
//! All learners keep their parameters as one flat vector `theta` (the master
//! copy the optimizer updates) and describe it by a [`ParamLayout`]. Gradients
//! use the same layout, so "all gradients as one flat vector" is simply the
//! gradient of `theta`. The order is the order in which the network declared
//! its tensors (actor layers first, then the actor's `log_std` if any, then
//! the critic), and it never changes for a given config.

use serde::{Deserialize, Serialize};

/// Which network a tensor belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NetPart {
    /// The policy (actor), including its action-distribution parameters.
    Actor,
    /// The value function (critic).
    Critic,
}

/// What kind of tensor an entry is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamKind {
    /// A linear layer's weight matrix `[out, in]` (PyTorch's layout).
    Weight,
    /// A linear layer's bias `[out]`.
    Bias,
    /// The state-independent log standard deviation of a Gaussian policy.
    LogStd,
}

/// One named tensor inside the flat vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamEntry {
    /// Stable name, e.g. `actor.0.weight`, `actor.log_std`, `critic.2.bias`.
    pub name: String,
    /// Tensor shape.
    pub shape: Vec<usize>,
    /// Offset of the first element in the flat vector.
    pub offset: usize,
    /// Number of elements.
    pub len: usize,
    /// Which network it belongs to.
    pub part: NetPart,
    /// Kind of tensor.
    pub kind: ParamKind,
    /// Index of the linear layer within its network (0 for `log_std`).
    pub layer: usize,
}

impl ParamEntry {
    /// This entry's slice of a flat vector.
    pub fn slice<'a>(&self, flat: &'a [f32]) -> &'a [f32] {
        &flat[self.offset..self.offset + self.len]
    }

    /// This entry's mutable slice of a flat vector.
    pub fn slice_mut<'a>(&self, flat: &'a mut [f32]) -> &'a mut [f32] {
        &mut flat[self.offset..self.offset + self.len]
    }
}

/// The named tensors of a network, in their stable order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ParamLayout {
    /// The entries, contiguous and in order.
    pub entries: Vec<ParamEntry>,
}

impl ParamLayout {
    /// Appends an entry and returns its index.
    pub fn push(
        &mut self,
        name: String,
        shape: Vec<usize>,
        part: NetPart,
        kind: ParamKind,
        layer: usize,
    ) -> usize {
        let offset = self.len();
        let len = shape.iter().product();
        self.entries.push(ParamEntry {
            name,
            shape,
            offset,
            len,
            part,
            kind,
            layer,
        });
        self.entries.len() - 1
    }

    /// Total number of parameters.
    pub fn len(&self) -> usize {
        self.entries.last().map_or(0, |e| e.offset + e.len)
    }

    /// Whether the layout holds no parameters.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The entry with the given name.
    pub fn get(&self, name: &str) -> Option<&ParamEntry> {
        self.entries.iter().find(|e| e.name == name)
    }

    /// The entries of one network part.
    pub fn part(&self, part: NetPart) -> impl Iterator<Item = &ParamEntry> {
        self.entries.iter().filter(move |e| e.part == part)
    }

    /// The range of the flat vector holding one part (parts are contiguous).
    pub fn part_range(&self, part: NetPart) -> std::ops::Range<usize> {
        let mut it = self.part(part);
        match it.next() {
            None => 0..0,
            Some(first) => {
                let last = self.part(part).last().unwrap_or(first);
                first.offset..last.offset + last.len
            }
        }
    }

    /// Euclidean norm of every entry of `flat`, as `(name, norm)` pairs.
    pub fn norms(&self, flat: &[f32]) -> Vec<(String, f64)> {
        self.entries
            .iter()
            .map(|e| (e.name.clone(), l2(e.slice(flat))))
            .collect()
    }
}

/// Euclidean norm of a slice, accumulated in `f64`.
pub fn l2(x: &[f32]) -> f64 {
    x.iter()
        .map(|&v| (v as f64) * (v as f64))
        .sum::<f64>()
        .sqrt()
}

/// Euclidean norm of `a - b`, accumulated in `f64`.
pub fn l2_diff(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| {
            let d = x as f64 - y as f64;
            d * d
        })
        .sum::<f64>()
        .sqrt()
}

/// Dot product of two slices, accumulated in `f64`.
pub fn dot(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(&x, &y)| x as f64 * y as f64).sum()
}

/// The per-layer change of a network between two parameter vectors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayerDelta {
    /// Tensor name (from the layout).
    pub name: String,
    /// Network part.
    pub part: NetPart,
    /// Tensor kind.
    pub kind: ParamKind,
    /// `‖W_after − W_before‖₂`.
    pub delta_norm: f64,
    /// `‖W_before‖₂`.
    pub weight_norm: f64,
}

/// Per-tensor change between `before` and `after` (both laid out by `layout`).
pub fn layer_deltas(layout: &ParamLayout, before: &[f32], after: &[f32]) -> Vec<LayerDelta> {
    layout
        .entries
        .iter()
        .map(|e| LayerDelta {
            name: e.name.clone(),
            part: e.part,
            kind: e.kind,
            delta_norm: l2_diff(e.slice(after), e.slice(before)),
            weight_norm: l2(e.slice(before)),
        })
        .collect()
}

/// DARL's policy-change statistic (Eq. 3.5),
/// `d_c = Π_l (1 + ‖ΔW_l‖₂ / ‖W_l‖₂)`, over the actor's weight matrices
/// (biases and `log_std` excluded; a layer with `‖W_l‖ = 0` contributes 1).
pub fn policy_change(deltas: &[LayerDelta]) -> f64 {
    deltas
        .iter()
        .filter(|d| d.part == NetPart::Actor && d.kind == ParamKind::Weight)
        .map(|d| {
            if d.weight_norm > 0.0 {
                1.0 + d.delta_norm / d.weight_norm
            } else {
                1.0
            }
        })
        .product()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_offsets_are_contiguous_and_dc_matches_hand_value() {
        let mut l = ParamLayout::default();
        l.push(
            "actor.0.weight".into(),
            vec![2, 2],
            NetPart::Actor,
            ParamKind::Weight,
            0,
        );
        l.push(
            "actor.0.bias".into(),
            vec![2],
            NetPart::Actor,
            ParamKind::Bias,
            0,
        );
        l.push(
            "critic.0.weight".into(),
            vec![1, 2],
            NetPart::Critic,
            ParamKind::Weight,
            0,
        );
        assert_eq!(l.len(), 8);
        assert_eq!(l.entries[2].offset, 6);
        assert_eq!(l.part_range(NetPart::Actor), 0..6);
        assert_eq!(l.part_range(NetPart::Critic), 6..8);
        let before = [3.0, 0.0, 0.0, 4.0, 1.0, 1.0, 1.0, 1.0];
        let mut after = before;
        after[0] += 1.0; // ‖ΔW‖ = 1, ‖W‖ = 5 -> factor 1.2 (hand value)
        after[4] += 7.0; // bias: excluded from d_c
        after[6] += 9.0; // critic: excluded
        let d = layer_deltas(&l, &before, &after);
        assert!((policy_change(&d) - 1.2).abs() < 1e-12);
        assert!((d[1].delta_norm - 7.0).abs() < 1e-12);
    }
}
