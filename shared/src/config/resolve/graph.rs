//! `[graph]`: the family's own keys, checked, and the graph built.

use crate::config::checks::{positive, read};
use crate::config::error::{ConfigError, invalid};
use crate::config::schema::{GraphConfig, GraphKind};
use crate::graph::{Graph, GraphError};

/// Most agents a graph may have.
const MAX_AGENTS: u64 = 4096;

pub(super) fn resolve_graph(g: &GraphConfig, seed: u64) -> Result<Graph, ConfigError> {
    use GraphKind as K;
    refuse_other_families_keys(g)?;
    let gseed = g.seed.unwrap_or(seed);
    let graph = match g.kind {
        K::Paper => paper(g)?,
        K::Ring => Graph::ring(agents(g)?)?,
        K::Path => Graph::path(agents(g)?)?,
        K::Star => Graph::star(agents(g)?)?,
        K::Complete => Graph::complete(agents(g)?)?,
        K::Torus => torus(g)?,
        K::ErdosRenyi => erdos_renyi(g, gseed)?,
        K::Geometric => {
            let r = g
                .radius
                .ok_or_else(|| invalid("graph.radius", "required by graph \"geometric\""))?;
            Graph::geometric(agents(g)?, positive("graph.radius", r)?, gseed)?
        }
        K::Hypercube => Graph::hypercube(agents(g)?).map_err(|e| match e {
            GraphError::Parameter(m) => invalid("graph.agents", m),
            other => other.into(),
        })?,
        K::Edges => edge_list(g)?,
    };
    Ok(graph)
}

/// A key of one family given to another.
fn refuse_other_families_keys(g: &GraphConfig) -> Result<(), ConfigError> {
    use GraphKind as K;
    let only = |key: &str, present: bool, kinds: &[GraphKind]| -> Result<(), ConfigError> {
        if present && !kinds.contains(&g.kind) {
            Err(invalid(
                format!("graph.{key}"),
                format!("not a parameter of graph {:?}", g.kind.name()),
            ))
        } else {
            Ok(())
        }
    };
    only("p", g.p.is_some(), &[K::ErdosRenyi])?;
    only("radius", g.radius.is_some(), &[K::Geometric])?;
    only("rows", g.rows.is_some(), &[K::Torus])?;
    only("cols", g.cols.is_some(), &[K::Torus])?;
    only("file", g.file.is_some(), &[K::Edges])?;
    only("seed", g.seed.is_some(), &[K::ErdosRenyi, K::Geometric])
}

/// `graph.agents`, required by the families that take it.
fn agents(g: &GraphConfig) -> Result<usize, ConfigError> {
    match g.agents {
        Some(n) if n < 2 => Err(invalid(
            "graph.agents",
            format!("decentralized optimization needs at least 2 agents, got {n}"),
        )),
        Some(n) if n > MAX_AGENTS => Err(invalid(
            "graph.agents",
            format!("at most {MAX_AGENTS} agents, got {n}"),
        )),
        Some(n) => Ok(n as usize),
        None => Err(invalid(
            "graph.agents",
            format!("required by graph {:?}", g.kind.name()),
        )),
    }
}

fn paper(g: &GraphConfig) -> Result<Graph, ConfigError> {
    match g.agents {
        Some(n) if n != 6 => Err(invalid(
            "graph.agents",
            format!("the paper graph has 6 agents, got {n}"),
        )),
        _ => Ok(Graph::paper()),
    }
}

fn torus(g: &GraphConfig) -> Result<Graph, ConfigError> {
    let rows = g
        .rows
        .ok_or_else(|| invalid("graph.rows", "required by graph \"torus\""))?;
    let cols = g
        .cols
        .ok_or_else(|| invalid("graph.cols", "required by graph \"torus\""))?;
    let count = rows.saturating_mul(cols);
    if let Some(n) = g.agents
        && n != count
    {
        return Err(invalid(
            "graph.agents",
            format!("torus {rows} x {cols} has {count} agents, got {n}"),
        ));
    }
    if count > MAX_AGENTS {
        return Err(invalid(
            "graph.rows",
            format!("at most {MAX_AGENTS} agents, got {rows} x {cols}"),
        ));
    }
    Ok(Graph::torus(rows as usize, cols as usize)?)
}

fn erdos_renyi(g: &GraphConfig, seed: u64) -> Result<Graph, ConfigError> {
    let p =
        g.p.ok_or_else(|| invalid("graph.p", "required by graph \"erdos-renyi\""))?;
    if !(p > 0.0 && p <= 1.0) {
        return Err(invalid("graph.p", format!("must be in (0, 1], got {p}")));
    }
    Ok(Graph::erdos_renyi(agents(g)?, p, seed)?)
}

fn edge_list(g: &GraphConfig) -> Result<Graph, ConfigError> {
    let f = g
        .file
        .as_deref()
        .ok_or_else(|| invalid("graph.file", "required by graph \"edges\""))?;
    let text = read(f)?;
    Ok(Graph::parse_edge_list(agents(g)?, &text, f)?)
}
