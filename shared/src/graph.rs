//! Communication graphs: construction, validation, Laplacian, mixing matrix.
//!
//! Agents are numbered `0..n`. Neighbour lists are sorted, so every
//! reduction over neighbours runs in the same order in every engine.

use crate::rng::{self, Purpose};
use nalgebra::DMatrix;
use std::fmt::Write as _;
use thiserror::Error;

/// Why a graph could not be built.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GraphError {
    /// Decentralized optimization needs at least two agents.
    #[error("a graph needs at least 2 agents, got {0}")]
    TooFewAgents(usize),
    /// Assumption 1 of the paper: the graph must be connected.
    #[error("graph is disconnected; its {} components are {}", .0.len(), fmt_components(.0))]
    Disconnected(Vec<Vec<usize>>),
    /// An edge from an agent to itself.
    #[error("{at}self-loop at agent {agent}")]
    SelfLoop { agent: usize, at: String },
    /// An edge naming an agent outside `0..n`.
    #[error("{at}edge {a}-{b} names an agent outside 0..{n}")]
    UnknownAgent {
        a: usize,
        b: usize,
        n: usize,
        at: String,
    },
    /// The same undirected edge twice.
    #[error("{at}duplicate edge {a}-{b}")]
    Duplicate { a: usize, b: usize, at: String },
    /// A line of an edge-list file that is not `i j`.
    #[error("{at}expected two agent numbers `i j`, got {line:?}")]
    Malformed { line: String, at: String },
    /// A parameter of a graph family out of range.
    #[error("{0}")]
    Parameter(String),
}

fn fmt_components(c: &[Vec<usize>]) -> String {
    let mut s = String::new();
    for (i, comp) in c.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        s.push('{');
        for (j, a) in comp.iter().enumerate() {
            if j > 0 {
                s.push(',');
            }
            let _ = write!(s, "{a}");
        }
        s.push('}');
    }
    s
}

/// An undirected, simple, connected graph.
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    neighbors: Vec<Vec<usize>>,
}

/// The paper's 6-agent graph (Fig. 1), edges 1-2, 1-4, 1-6, 2-3, 2-5, 3-4,
/// 4-5, 5-6 in its 1-based numbering.
pub const PAPER_EDGES: [(usize, usize); 8] = [
    (1, 2),
    (1, 4),
    (1, 6),
    (2, 3),
    (2, 5),
    (3, 4),
    (4, 5),
    (5, 6),
];

impl Graph {
    /// Builds a graph from 0-based edges, rejecting self-loops, unknown
    /// agents, duplicates and disconnected graphs.
    pub fn from_edges(n: usize, edges: &[(usize, usize)]) -> Result<Self, GraphError> {
        Self::from_located_edges(n, edges.iter().map(|&(a, b)| (a, b, String::new())))
    }

    fn from_located_edges(
        n: usize,
        edges: impl IntoIterator<Item = (usize, usize, String)>,
    ) -> Result<Self, GraphError> {
        if n < 2 {
            return Err(GraphError::TooFewAgents(n));
        }
        let mut neighbors = vec![Vec::new(); n];
        // a set, not a scan of the neighbour list: a dense graph of a few
        // thousand agents stays O(edges)
        let mut seen = std::collections::HashSet::new();
        for (a, b, at) in edges {
            if a >= n || b >= n {
                return Err(GraphError::UnknownAgent { a, b, n, at });
            }
            if a == b {
                return Err(GraphError::SelfLoop { agent: a, at });
            }
            if !seen.insert((a.min(b), a.max(b))) {
                return Err(GraphError::Duplicate { a, b, at });
            }
            neighbors[a].push(b);
            neighbors[b].push(a);
        }
        for list in &mut neighbors {
            list.sort_unstable();
        }
        let g = Self { neighbors };
        let comps = g.components();
        if comps.len() > 1 {
            return Err(GraphError::Disconnected(comps));
        }
        Ok(g)
    }

    /// Like [`Graph::from_edges`] but silently merges duplicate edges, for
    /// families (small tori) whose wrap-around repeats an edge.
    fn from_edges_dedup(n: usize, edges: &[(usize, usize)]) -> Result<Self, GraphError> {
        let mut e: Vec<(usize, usize)> = edges.iter().map(|&(a, b)| (a.min(b), a.max(b))).collect();
        e.sort_unstable();
        e.dedup();
        Self::from_edges(n, &e)
    }

    /// The paper's graph.
    pub fn paper() -> Self {
        let e: Vec<_> = PAPER_EDGES.iter().map(|&(a, b)| (a - 1, b - 1)).collect();
        Self::from_edges(6, &e).expect("the paper graph is valid")
    }

    /// Cycle `0-1-…-(n-1)-0`.
    pub fn ring(n: usize) -> Result<Self, GraphError> {
        if n == 2 {
            return Self::path(2);
        }
        let e: Vec<_> = (0..n).map(|i| (i, (i + 1) % n)).collect();
        Self::from_edges(n, &e)
    }

    /// Path `0-1-…-(n-1)`.
    pub fn path(n: usize) -> Result<Self, GraphError> {
        let e: Vec<_> = (1..n).map(|i| (i - 1, i)).collect();
        Self::from_edges(n, &e)
    }

    /// Star with centre 0.
    pub fn star(n: usize) -> Result<Self, GraphError> {
        let e: Vec<_> = (1..n).map(|i| (0, i)).collect();
        Self::from_edges(n, &e)
    }

    /// Every pair connected.
    pub fn complete(n: usize) -> Result<Self, GraphError> {
        let mut e = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                e.push((a, b));
            }
        }
        Self::from_edges(n, &e)
    }

    /// Hypercube of `n` agents, `n` a power of two: `i ~ i XOR 2^j`.
    pub fn hypercube(n: usize) -> Result<Self, GraphError> {
        if !n.is_power_of_two() || n < 2 {
            return Err(GraphError::Parameter(format!(
                "graph.agents of a hypercube must be a power of two, got {n}"
            )));
        }
        let mut e = Vec::new();
        for a in 0..n {
            for j in 0..n.trailing_zeros() {
                let b = a ^ (1 << j);
                if a < b {
                    e.push((a, b));
                }
            }
        }
        Self::from_edges(n, &e)
    }

    /// 2-D torus of `rows x cols` agents, agent `r * cols + c`.
    pub fn torus(rows: usize, cols: usize) -> Result<Self, GraphError> {
        if rows < 2 || cols < 2 {
            return Err(GraphError::Parameter(format!(
                "a torus needs at least 2 rows and 2 columns, got {rows} x {cols}"
            )));
        }
        let id = |r: usize, c: usize| r * cols + c;
        let mut e = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                e.push((id(r, c), id(r, (c + 1) % cols)));
                e.push((id(r, c), id((r + 1) % rows, c)));
            }
        }
        Self::from_edges_dedup(rows * cols, &e)
    }

    /// Erdős–Rényi `G(n, p)`, drawn from the graph stream of `seed`.
    pub fn erdos_renyi(n: usize, p: f64, seed: u64) -> Result<Self, GraphError> {
        if !(p > 0.0 && p <= 1.0) {
            return Err(GraphError::Parameter(format!(
                "graph.p must be in (0, 1], got {p}"
            )));
        }
        let mut r = rng::stream(seed, 0, Purpose::Graph);
        let mut e = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                if rng::uniform01(&mut r) < p {
                    e.push((a, b));
                }
            }
        }
        Self::from_edges(n, &e)
    }

    /// Random geometric graph: `n` points uniform in the unit square, an
    /// edge where two points are at most `radius` apart.
    pub fn geometric(n: usize, radius: f64, seed: u64) -> Result<Self, GraphError> {
        if !(radius > 0.0 && radius.is_finite()) {
            return Err(GraphError::Parameter(format!(
                "graph.radius must be positive, got {radius}"
            )));
        }
        let mut r = rng::stream(seed, 0, Purpose::Graph);
        let pts: Vec<(f64, f64)> = (0..n)
            .map(|_| (rng::uniform01(&mut r), rng::uniform01(&mut r)))
            .collect();
        let mut e = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                let (dx, dy) = (pts[a].0 - pts[b].0, pts[a].1 - pts[b].1);
                if dx * dx + dy * dy <= radius * radius {
                    e.push((a, b));
                }
            }
        }
        Self::from_edges(n, &e)
    }

    /// Parses an edge list: one edge `i j` per line, agents numbered from
    /// 0, `#` starts a comment. `name` prefixes every error.
    pub fn parse_edge_list(n: usize, text: &str, name: &str) -> Result<Self, GraphError> {
        let mut edges = Vec::new();
        for (lineno, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let at = format!("{name}:{}: ", lineno + 1);
            let mut it = line.split_whitespace();
            let parse = |s: Option<&str>| s.and_then(|s| s.parse::<usize>().ok());
            match (parse(it.next()), parse(it.next()), it.next()) {
                (Some(a), Some(b), None) => edges.push((a, b, at)),
                _ => {
                    return Err(GraphError::Malformed {
                        line: raw.to_string(),
                        at,
                    });
                }
            }
        }
        Self::from_located_edges(n, edges)
    }

    /// Number of agents.
    pub fn len(&self) -> usize {
        self.neighbors.len()
    }

    /// A graph always has at least two agents.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Sorted neighbours of `i`.
    pub fn neighbors(&self, i: usize) -> &[usize] {
        &self.neighbors[i]
    }

    /// Degree of `i`.
    pub fn degree(&self, i: usize) -> usize {
        self.neighbors[i].len()
    }

    /// Largest degree.
    pub fn max_degree(&self) -> usize {
        self.neighbors.iter().map(Vec::len).max().unwrap_or(0)
    }

    /// Number of undirected edges.
    pub fn edge_count(&self) -> usize {
        self.neighbors.iter().map(Vec::len).sum::<usize>() / 2
    }

    /// Undirected edges `(a, b)` with `a < b`, sorted.
    pub fn edges(&self) -> Vec<(usize, usize)> {
        let mut e = Vec::new();
        for (a, list) in self.neighbors.iter().enumerate() {
            for &b in list {
                if a < b {
                    e.push((a, b));
                }
            }
        }
        e
    }

    /// Connected components, each sorted, ordered by smallest member.
    pub fn components(&self) -> Vec<Vec<usize>> {
        let n = self.len();
        let mut seen = vec![false; n];
        let mut out = Vec::new();
        for s in 0..n {
            if seen[s] {
                continue;
            }
            let mut comp = vec![s];
            seen[s] = true;
            let mut head = 0;
            while head < comp.len() {
                let a = comp[head];
                head += 1;
                for &b in &self.neighbors[a] {
                    if !seen[b] {
                        seen[b] = true;
                        comp.push(b);
                    }
                }
            }
            comp.sort_unstable();
            out.push(comp);
        }
        out
    }

    /// Metropolis–Hastings weight `1 / (1 + max(d_i, d_j))` of edge `i-j`.
    pub fn metropolis_weight(&self, i: usize, j: usize) -> f64 {
        1.0 / (1.0 + self.degree(i).max(self.degree(j)) as f64)
    }

    /// Self weight `1 - sum_j w_ij` of the Metropolis matrix.
    pub fn metropolis_self_weight(&self, i: usize) -> f64 {
        1.0 - self.neighbors[i]
            .iter()
            .map(|&j| self.metropolis_weight(i, j))
            .sum::<f64>()
    }

    /// Laplacian `L = D - W` with unit edge weights.
    pub fn laplacian(&self) -> DMatrix<f64> {
        let n = self.len();
        let mut l = DMatrix::zeros(n, n);
        for i in 0..n {
            l[(i, i)] = self.degree(i) as f64;
            for &j in &self.neighbors[i] {
                l[(i, j)] = -1.0;
            }
        }
        l
    }

    /// The Metropolis mixing matrix: symmetric, doubly stochastic.
    pub fn metropolis(&self) -> DMatrix<f64> {
        let n = self.len();
        let mut w = DMatrix::zeros(n, n);
        for i in 0..n {
            for &j in &self.neighbors[i] {
                w[(i, j)] = self.metropolis_weight(i, j);
            }
            w[(i, i)] = self.metropolis_self_weight(i);
        }
        w
    }

    /// Spectral figures of the graph.
    pub fn spectrum(&self) -> Spectrum {
        let mut l: Vec<f64> = self
            .laplacian()
            .symmetric_eigenvalues()
            .iter()
            .copied()
            .collect();
        l.sort_by(f64::total_cmp);
        let mut w: Vec<f64> = self
            .metropolis()
            .symmetric_eigenvalues()
            .iter()
            .copied()
            .collect();
        w.sort_by(f64::total_cmp);
        let n = w.len();
        // second largest modulus of the mixing matrix
        let slem = w[n - 2].abs().max(w[0].abs());
        Spectrum {
            laplacian_lambda2: l[1],
            laplacian_lambda_max: l[l.len() - 1],
            mixing_spectral_gap: 1.0 - slem,
        }
    }
}

/// Spectral figures reported with every run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Spectrum {
    /// Algebraic connectivity λ₂(L).
    pub laplacian_lambda2: f64,
    /// Largest Laplacian eigenvalue.
    pub laplacian_lambda_max: f64,
    /// `1 - max(|λ₂(W)|, |λₙ(W)|)` of the Metropolis matrix.
    pub mixing_spectral_gap: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn paper_graph_matches_figure() {
        let g = Graph::paper();
        assert_eq!(g.len(), 6);
        assert_eq!(g.edge_count(), 8);
        assert_eq!(g.neighbors(0), &[1, 3, 5]);
        assert_eq!(g.neighbors(2), &[1, 3]);
        assert_eq!(g.neighbors(5), &[0, 4]);
    }

    #[test]
    fn disconnected_graph_names_components() {
        let err = Graph::from_edges(5, &[(0, 1), (2, 3)]).unwrap_err();
        assert_eq!(
            err,
            GraphError::Disconnected(vec![vec![0, 1], vec![2, 3], vec![4]])
        );
        assert!(err.to_string().contains("{0,1}, {2,3}, {4}"), "{err}");
    }

    #[test]
    fn bad_edges_are_rejected() {
        assert!(matches!(
            Graph::from_edges(3, &[(0, 0)]),
            Err(GraphError::SelfLoop { .. })
        ));
        assert!(matches!(
            Graph::from_edges(3, &[(0, 3)]),
            Err(GraphError::UnknownAgent { .. })
        ));
        assert!(matches!(
            Graph::from_edges(3, &[(0, 1), (1, 0), (1, 2)]),
            Err(GraphError::Duplicate { .. })
        ));
        assert!(matches!(
            Graph::from_edges(1, &[]),
            Err(GraphError::TooFewAgents(1))
        ));
    }

    #[test]
    fn edge_list_errors_name_the_line() {
        let err = Graph::parse_edge_list(3, "0 1\n# c\n1 1\n", "g.txt").unwrap_err();
        assert_eq!(err.to_string(), "g.txt:3: self-loop at agent 1");
        let err = Graph::parse_edge_list(3, "0 1\n1 x\n", "g.txt").unwrap_err();
        assert!(err.to_string().starts_with("g.txt:2: expected"), "{err}");
        let g = Graph::parse_edge_list(3, "0 1 # a\n1 2\n", "g.txt").unwrap();
        assert_eq!(g.edge_count(), 2);
    }

    #[test]
    fn families_have_expected_shape() {
        assert_eq!(Graph::ring(5).unwrap().edge_count(), 5);
        assert_eq!(Graph::ring(2).unwrap().edge_count(), 1);
        assert_eq!(Graph::path(5).unwrap().edge_count(), 4);
        assert_eq!(Graph::star(5).unwrap().degree(0), 4);
        assert_eq!(Graph::complete(5).unwrap().edge_count(), 10);
        let t = Graph::torus(3, 4).unwrap();
        assert!((0..12).all(|i| t.degree(i) == 4));
        assert_eq!(Graph::torus(2, 2).unwrap().edge_count(), 4);
        assert!(Graph::erdos_renyi(20, 0.5, 3).is_ok());
        assert!(matches!(
            Graph::erdos_renyi(20, 0.01, 3),
            Err(GraphError::Disconnected(_))
        ));
        assert!(Graph::geometric(30, 0.5, 1).is_ok());
    }

    #[test]
    fn spectrum_of_complete_graph() {
        // K_n: Laplacian eigenvalues 0, n, …, n
        let s = Graph::complete(5).unwrap().spectrum();
        assert!((s.laplacian_lambda2 - 5.0).abs() < 1e-12);
        assert!(s.mixing_spectral_gap > 0.0 && s.mixing_spectral_gap <= 1.0);
    }

    fn arb_connected() -> impl Strategy<Value = Graph> {
        (2usize..16, 0.05f64..1.0, any::<u64>())
            .prop_filter_map("connected", |(n, p, s)| Graph::erdos_renyi(n, p, s).ok())
    }

    proptest! {
        #[test]
        fn graph_invariants(g in arb_connected()) {
            let n = g.len();
            // symmetric, sorted, no self-loops
            for i in 0..n {
                let nb = g.neighbors(i);
                prop_assert!(nb.windows(2).all(|w| w[0] < w[1]));
                prop_assert!(!nb.contains(&i));
                for &j in nb { prop_assert!(g.neighbors(j).contains(&i)); }
            }
            // Laplacian rows sum to zero; Metropolis rows sum to one and are non-negative
            let l = g.laplacian();
            let w = g.metropolis();
            for i in 0..n {
                prop_assert!(l.row(i).sum().abs() < 1e-12);
                prop_assert!((w.row(i).sum() - 1.0).abs() < 1e-12);
                prop_assert!(w.row(i).iter().all(|&x| x >= 0.0));
            }
            prop_assert_eq!(&w, &w.transpose());
            // connected: λ₂ > 0 and a positive spectral gap
            let s = g.spectrum();
            prop_assert!(s.laplacian_lambda2 > 1e-9);
            prop_assert!(s.mixing_spectral_gap > 0.0);
        }
    }
}
