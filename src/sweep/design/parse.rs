//! Reading a design file: its parameters, constraints, metrics and objective, each error
//! naming the design file's key.

use toml::Table;

use super::*;

impl DesignSpace {
    pub(super) fn parse(doc: &Table, text: &str, origin: &str) -> Result<Self, SceneError> {
        let root = TableNode::root(doc);
        root.deny_unknown(&[
            "name",
            "description",
            "parameter",
            "constraints",
            "metrics",
            "objective",
        ])?;
        let name = root
            .get("name")
            .map(|n| n.string().map(str::to_string))
            .transpose()?;
        if let Some(d) = root.get("description") {
            d.string()?;
        }
        let parameters = parse_parameters(&root)?;
        check_parameters(&parameters)?;
        let constraints = match root.subtable("constraints")? {
            Some(t) => parse_constraints(&t)?,
            None => Constraints {
                no_overlap: true,
                envelope: None,
                clearance: None,
            },
        };
        let metrics = match root.subtable("metrics")? {
            Some(t) => parse_metrics(&t)?,
            None => MetricsSpec::default(),
        };
        let objective = match root.subtable("objective")? {
            Some(t) => parse_objective(&t)?,
            None => Objective {
                sense: Sense::Maximize,
                terms: Vec::new(),
            },
        };
        let space = Self {
            origin: origin.to_string(),
            text: text.to_string(),
            name,
            parameters,
            constraints,
            metrics,
            objective,
        };
        let columns = crate::sweep::metrics::value_columns(&space);
        for (k, t) in space.objective.terms.iter().enumerate() {
            if !columns.contains(&t.metric) {
                return Err(SceneError::invalid(
                    format!("objective.terms[{k}].metric"),
                    format!(
                        "\"{}\" is not a column of this sweep; expected one of: {}",
                        t.metric,
                        columns.join(", ")
                    ),
                ));
            }
        }
        Ok(space)
    }
}

/// The `[[parameter]]` entries, at least one.
fn parse_parameters(root: &TableNode) -> Result<Vec<Parameter>, SceneError> {
    let params_node = root.require("parameter", "`[[parameter]]` entries")?;
    let mut parameters = Vec::new();
    for t in params_node.tables()? {
        parameters.push(parse_parameter(&t)?);
    }
    if parameters.is_empty() {
        return Err(SceneError::invalid(
            "parameter",
            "is empty; a design space needs at least one `[[parameter]]`",
        ));
    }
    Ok(parameters)
}

/// Parameters' names are distinct columns, none a metric's, and no scene key is bound twice.
fn check_parameters(parameters: &[Parameter]) -> Result<(), SceneError> {
    for (i, p) in parameters.iter().enumerate() {
        if parameters[..i].iter().any(|q| q.name == p.name) {
            return Err(SceneError::invalid(
                format!("parameter[{i}].name"),
                format!(
                    "\"{}\" names two parameters; names are columns and must differ",
                    p.name
                ),
            ));
        }
        if crate::sweep::metrics::is_reserved_column(&p.name) {
            return Err(SceneError::invalid(
                format!("parameter[{i}].name"),
                format!(
                    "\"{}\" is the name of a metric column; choose another",
                    p.name
                ),
            ));
        }
        for (b, bind) in p.bindings.iter().enumerate() {
            for (j, q) in parameters[..=i].iter().enumerate() {
                let upto = if j == i { b } else { q.bindings.len() };
                if q.bindings[..upto].iter().any(|o| o.key == bind.key) {
                    return Err(SceneError::invalid(
                        format!("parameter[{i}].bind[{b}].key"),
                        format!(
                            "\"{}\" is bound twice (also by parameter \"{}\"); a scene key takes one value",
                            bind.key, q.name
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

fn parse_cells(node: &Node) -> Result<(usize, usize), SceneError> {
    let s = node.string()?;
    let bad = || {
        SceneError::invalid(
            node.path(),
            format!("is \"{s}\"; expected \"WxH\" cells, each 2 to 1024"),
        )
    };
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: usize = w.trim().parse().map_err(|_| bad())?;
    let h: usize = h.trim().parse().map_err(|_| bad())?;
    if !(2..=1024).contains(&w) || !(2..=1024).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

fn parse_parameter(t: &TableNode) -> Result<Parameter, SceneError> {
    t.deny_unknown(&["name", "range", "values", "steps", "bind"])?;
    let name = t.require("name", "a column name")?.string()?.to_string();
    let name_ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if !name_ok {
        return Err(SceneError::invalid(
            format!("{}.name", t.path()),
            format!("is \"{name}\"; expected letters, digits, `_` or `-` (it is a CSV column)"),
        ));
    }
    let domain = match (t.get("range"), t.get("values")) {
        (Some(r), None) => {
            let [min, max] = r.range()?;
            Domain::Range { min, max }
        }
        (None, Some(v)) => {
            let values = v.finite_list()?;
            if values.is_empty() {
                return Err(SceneError::invalid(
                    v.path(),
                    "is empty; a parameter needs at least one value",
                ));
            }
            Domain::Values(values)
        }
        (Some(_), Some(_)) => {
            return Err(SceneError::invalid(
                format!("{}.values", t.path()),
                "a parameter has `range` or `values`, not both",
            ))
        }
        (None, None) => {
            return Err(SceneError::invalid(
                format!("{}.range", t.path()),
                "missing; expected `range = [min, max]` or `values = [...]`",
            ))
        }
    };
    let steps = match t.get("steps") {
        Some(s) => {
            let n = s.count()?;
            if !(1..=100_000).contains(&n) {
                return Err(SceneError::invalid(
                    s.path(),
                    format!("is {n}; expected 1 to 100000 grid levels"),
                ));
            }
            if matches!(domain, Domain::Values(_)) {
                return Err(SceneError::invalid(
                    s.path(),
                    "a parameter with `values` takes each of them; `steps` is for ranges",
                ));
            }
            Some(n as usize)
        }
        None => None,
    };
    let bind_node = t.require("bind", "an array of `{ key = \"scene.key.path\" }`")?;
    let mut bindings = Vec::new();
    for b in bind_node.tables()? {
        b.deny_unknown(&["key", "scale", "offset"])?;
        let key = b.require("key", "a scene key path")?.string()?.to_string();
        let scale = b
            .get("scale")
            .map(|n| n.finite_f64())
            .transpose()?
            .unwrap_or(1.0);
        let offset = b
            .get("offset")
            .map(|n| n.finite_f64())
            .transpose()?
            .unwrap_or(0.0);
        if scale == 0.0 {
            return Err(SceneError::invalid(
                format!("{}.scale", b.path()),
                "is 0; the key would not depend on the parameter",
            ));
        }
        bindings.push(Binding { key, scale, offset });
    }
    if bindings.is_empty() {
        return Err(SceneError::invalid(
            bind_node.path(),
            "is empty; a parameter sets at least one scene key",
        ));
    }
    Ok(Parameter {
        name,
        domain,
        steps,
        bindings,
    })
}

fn parse_constraints(t: &TableNode) -> Result<Constraints, SceneError> {
    t.deny_unknown(&["no_overlap", "envelope", "clearance"])?;
    let no_overlap = t
        .get("no_overlap")
        .map(|n| n.boolean())
        .transpose()?
        .unwrap_or(true);
    let clearance = t
        .get("clearance")
        .map(|n| n.non_negative_f64("a clearance"))
        .transpose()?;
    let envelope = match t.subtable("envelope")? {
        Some(e) => {
            e.deny_unknown(&["min", "max"])?;
            let min = e.require("min", "[x, y, z], m")?.vec3()?;
            let max = e.require("max", "[x, y, z], m")?.vec3()?;
            if !(min.x < max.x && min.y < max.y && min.z < max.z) {
                return Err(SceneError::invalid(
                    format!("{}.max", e.path()),
                    format!(
                        "is {:?} against min {:?}; every component of max must exceed min's (no magnet fits otherwise)",
                        max.to_array(),
                        min.to_array()
                    ),
                ));
            }
            Some((min, max))
        }
        None => None,
    };
    Ok(Constraints {
        no_overlap,
        envelope,
        clearance,
    })
}

fn parse_metrics(t: &TableNode) -> Result<MetricsSpec, SceneError> {
    t.deny_unknown(&["force_offsets", "basin"])?;
    let force_offsets = match t.get("force_offsets") {
        Some(n) => n.vec2_list()?,
        None => Vec::new(),
    };
    if force_offsets.len() > 64 {
        return Err(SceneError::invalid(
            "metrics.force_offsets",
            format!("has {} offsets; at most 64", force_offsets.len()),
        ));
    }
    let basin = match t.subtable("basin")? {
        Some(b) => {
            b.deny_unknown(&["resolution", "duration", "tolerance", "population"])?;
            let cells = match b.get("resolution") {
                Some(r) => parse_cells(&r)?,
                None => (16, 11),
            };
            let duration = b
                .get("duration")
                .map(|n| n.positive_f64("a duration"))
                .transpose()?;
            let tolerance = b
                .get("tolerance")
                .map(|n| n.positive_f64("a tolerance"))
                .transpose()?;
            let population = b
                .get("population")
                .map(|n| n.count())
                .transpose()?
                .unwrap_or(0) as usize;
            Some(BasinSpec {
                cells,
                duration,
                tolerance,
                population,
            })
        }
        None => None,
    };
    Ok(MetricsSpec {
        force_offsets,
        basin,
    })
}

fn parse_objective(t: &TableNode) -> Result<Objective, SceneError> {
    t.deny_unknown(&["sense", "terms"])?;
    let sense = match t.get("sense") {
        None => Sense::Maximize,
        Some(s) => match s.string()? {
            "maximize" | "max" => Sense::Maximize,
            "minimize" | "min" => Sense::Minimize,
            other => {
                return Err(SceneError::invalid(
                    s.path(),
                    format!("is \"{other}\"; expected \"maximize\" or \"minimize\""),
                ))
            }
        },
    };
    let mut terms = Vec::new();
    if let Some(n) = t.get("terms") {
        for term in n.tables()? {
            term.deny_unknown(&["metric", "weight", "target", "at_most", "at_least"])?;
            let metric = term
                .require("metric", "a column name")?
                .string()?
                .to_string();
            let weight = term
                .get("weight")
                .map(|n| n.finite_f64())
                .transpose()?
                .unwrap_or(1.0);
            let mut kinds = Vec::new();
            for (key, make) in [
                ("target", TermKind::Target as fn(f64) -> TermKind),
                ("at_most", TermKind::AtMost),
                ("at_least", TermKind::AtLeast),
            ] {
                if let Some(n) = term.get(key) {
                    kinds.push((n.path().to_string(), make(n.finite_f64()?)));
                }
            }
            if kinds.len() > 1 {
                return Err(SceneError::invalid(
                    &kinds[1].0,
                    "a term has at most one of `target`, `at_most`, `at_least`",
                ));
            }
            let kind = kinds.pop().map_or(TermKind::Value, |k| k.1);
            terms.push(Term {
                metric,
                weight,
                kind,
            });
        }
    }
    Ok(Objective { sense, terms })
}
