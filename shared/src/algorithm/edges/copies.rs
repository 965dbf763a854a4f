//! An agent's own copies of a reference its neighbours track: the one
//! shared by every edge that has never missed a round, and, per edge that
//! has, the edge's own (see the module above). Every rule that sends
//! increments against such a reference keeps it here, and mixes over the
//! round's edges through [`Copies::mixing_row`].

use super::RoundView;

/// Which of an agent's copies a message or an update concerns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(in crate::algorithm) enum Side {
    /// The shared copy (every edge on a fixed graph).
    Shared,
    /// Split edge `slot`'s own copy.
    Edge(usize),
}

/// The agent's own copies of one reference.
#[derive(Debug)]
pub(in crate::algorithm) struct OwnCopies {
    shared: Vec<f64>,
    /// Per slot, once split (empty on a fixed graph).
    edge: Vec<Vec<f64>>,
}

impl OwnCopies {
    /// Zero copies of dimension `d`; per-edge ones only on a `changing`
    /// graph.
    pub(in crate::algorithm) fn new(d: usize, degree: usize, changing: bool) -> Self {
        Self {
            shared: vec![0.0; d],
            edge: super::super::vecs(if changing { degree } else { 0 }, d),
        }
    }

    /// The shared copy.
    pub(in crate::algorithm) fn shared(&self) -> &[f64] {
        &self.shared
    }

    /// Copy `side`.
    pub(in crate::algorithm) fn get(&self, side: Side) -> &[f64] {
        match side {
            Side::Shared => &self.shared,
            Side::Edge(s) => &self.edge[s],
        }
    }

    /// Copy `side`, to update.
    pub(in crate::algorithm) fn get_mut(&mut self, side: Side) -> &mut [f64] {
        match side {
            Side::Shared => &mut self.shared,
            Side::Edge(s) => &mut self.edge[s],
        }
    }

    /// Edge `slot` splits off: its copy starts as the shared one.
    pub(in crate::algorithm) fn split(&mut self, slot: usize) {
        self.edge[slot].copy_from_slice(&self.shared);
    }

    /// The copy edge `slot` uses in `round`.
    pub(in crate::algorithm) fn on(&self, round: &RoundView, slot: usize) -> &[f64] {
        self.get(match round.split[slot] {
            true => Side::Edge(slot),
            false => Side::Shared,
        })
    }
}

/// Whose copy a decoded message updates: the agent's own, sent on a
/// side, or its copy of neighbour `slot`'s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(in crate::algorithm) enum Whose {
    Own(Side),
    Neighbour(usize),
}

/// The size of an agent's copies: dimension `d`, `degree` neighbours,
/// and per-edge copies on a `changing` graph.
#[derive(Debug, Clone, Copy)]
pub(in crate::algorithm) struct Shape {
    pub(in crate::algorithm) d: usize,
    pub(in crate::algorithm) degree: usize,
    pub(in crate::algorithm) changing: bool,
}

/// One reference both ends of every edge track: the agent's own copies
/// and its copy of each neighbour's, updated alike from the messages.
#[derive(Debug)]
pub(in crate::algorithm) struct Copies {
    pub(in crate::algorithm) own: OwnCopies,
    /// Per slot: the neighbour's reference.
    pub(in crate::algorithm) nb: Vec<Vec<f64>>,
}

impl Copies {
    /// Zero copies (see [`OwnCopies::new`]).
    pub(in crate::algorithm) fn new(at: Shape) -> Self {
        Self {
            own: OwnCopies::new(at.d, at.degree, at.changing),
            nb: super::super::vecs(at.degree, at.d),
        }
    }

    /// The copy a message from `whose` updates.
    pub(in crate::algorithm) fn get_mut(&mut self, whose: Whose) -> &mut [f64] {
        match whose {
            Whose::Own(side) => self.own.get_mut(side),
            Whose::Neighbour(slot) => &mut self.nb[slot],
        }
    }

    /// Edge `slot` splits off (see [`OwnCopies::split`]).
    pub(in crate::algorithm) fn split(&mut self, slot: usize) {
        self.own.split(slot);
    }

    /// `copy += q`: an increment both ends add (Choco's `x̂`, BEER's `h`
    /// and `s`).
    pub(in crate::algorithm) fn add(&mut self, whose: Whose, q: &[f64]) {
        super::super::add(self.get_mut(whose), q);
    }

    /// `mix = Σ_slots w[slot] (nb[slot] − own)`, slots in order: row `i`
    /// of `(W − I) Z` with `W` the Metropolis matrix (`−mix` is
    /// `(I − W) Z`, exactly: IEEE negation is exact). On a changing graph
    /// the sum runs over the round's edges with each edge's own copy, so
    /// the term of an edge is antisymmetric over it (`w_ij` is symmetric
    /// and both ends hold the same copies): `Σ_i mix_i` stays zero. On a
    /// graph that does not change both sums are the same operations in the
    /// same order.
    pub(in crate::algorithm) fn mixing_row(&self, mix: &mut [f64], by: Mixing<'_>) {
        mix.fill(0.0);
        match by {
            Mixing::Fixed(w) => {
                for (y, &wj) in self.nb.iter().zip(w) {
                    accumulate(mix, wj, y, self.own.shared());
                }
            }
            Mixing::Round(r) => {
                for s in r.up_slots() {
                    accumulate(mix, r.weights[s], &self.nb[s], self.own.on(r, s));
                }
            }
        }
    }
}

/// A reference `h` tracked with a gain, and the vector `ĥ = h + q` each
/// message reconstructs (CP-SGD's `x^c` and `x̂`, LEAD's `h` and `ŷ`,
/// C-GT's): `ĥ` is written whole by every message, so only `h` splits.
#[derive(Debug)]
pub(in crate::algorithm) struct Tracked {
    pub(in crate::algorithm) h: Copies,
    pub(in crate::algorithm) hat: Copies,
}

impl Tracked {
    /// Zero copies (see [`OwnCopies::new`]).
    pub(in crate::algorithm) fn new(at: Shape) -> Self {
        Self {
            h: Copies::new(at),
            hat: Copies::new(at),
        }
    }

    /// Edge `slot` splits off: `h` (`ĥ` is written before it is read).
    pub(in crate::algorithm) fn split(&mut self, slot: usize) {
        self.h.split(slot);
    }

    /// `ĥ = h + q`, `h += α q` on the copies of `whose`.
    pub(in crate::algorithm) fn absorb(&mut self, whose: Whose, q: &[f64], alpha: f64) {
        let (hat, h) = (self.hat.get_mut(whose), self.h.get_mut(whose));
        reconstruct_and_track(hat, h, q, alpha);
    }
}

/// Who a round mixes with: every neighbour with the graph's Metropolis
/// weights and the shared copy, or the round's edges with its weights and
/// each edge's own copy.
#[derive(Debug, Clone, Copy)]
pub(in crate::algorithm) enum Mixing<'a> {
    Fixed(&'a [f64]),
    Round(&'a RoundView<'a>),
}

impl<'a> Mixing<'a> {
    /// The fixed graph's weights `w`, or `round`'s on a changing graph.
    pub(in crate::algorithm) fn of(w: &'a [f64], round: Option<&'a RoundView<'a>>) -> Self {
        round.map_or(Self::Fixed(w), Self::Round)
    }
}

/// `mix += w (y − own)`.
#[inline]
fn accumulate(mix: &mut [f64], w: f64, y: &[f64], own: &[f64]) {
    for ((m, v), o) in mix.iter_mut().zip(y).zip(own) {
        *m += w * (v - o);
    }
}

/// `hat = h + q`, `h += α q`: a reference `h` both ends track, and the
/// vector `hat` the message reconstructs (LEAD's `COMM`, C-GT's).
#[inline]
fn reconstruct_and_track(hat: &mut [f64], h: &mut [f64], q: &[f64], alpha: f64) {
    for ((r, c), qs) in hat.iter_mut().zip(h.iter_mut()).zip(q) {
        *r = *c + qs;
        *c += alpha * qs;
    }
}
