//! Scene key paths (`actuator.magnet[0].orientation.angle_deg`, `workspace.origin[2]`): the
//! same paths the scene's own errors name, read and written in a parsed scene document. A
//! design parameter sets the numbers at its paths before the scene is validated again, so a
//! designed scene obeys every rule a hand-written one does (docs/sweeps.md).

use toml::{Table, Value};

/// One step of a key path.
#[derive(Debug, Clone, PartialEq)]
enum Step {
    Key(String),
    Index(usize),
}

fn parse(path: &str) -> Result<Vec<Step>, String> {
    if path.is_empty() {
        return Err(
            "is empty; expected a scene key path such as `actuator.magnet[0].position[0]`".into(),
        );
    }
    let mut steps = Vec::new();
    for segment in path.split('.') {
        let (name, mut rest) = match segment.find('[') {
            Some(i) => (&segment[..i], &segment[i..]),
            None => (segment, ""),
        };
        let valid_name = !name.is_empty()
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !valid_name {
            return Err(format!(
                "`{segment}` is not a key; expected keys joined by `.`, each with optional `[index]`"
            ));
        }
        steps.push(Step::Key(name.to_string()));
        while !rest.is_empty() {
            let close = rest.find(']').filter(|_| rest.starts_with('['));
            let Some(close) = close else {
                return Err(format!("`{segment}`: expected `[index]` after `{name}`"));
            };
            let index: usize = rest[1..close].parse().map_err(|_| {
                format!(
                    "`{segment}`: `{}` is not an index (0, 1, 2, ...)",
                    &rest[1..close]
                )
            })?;
            steps.push(Step::Index(index));
            rest = &rest[close + 1..];
        }
    }
    Ok(steps)
}

fn render(steps: &[Step]) -> String {
    let mut s = String::new();
    for st in steps {
        match st {
            Step::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Step::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// The number at `path`, or why there is none ("the scene has no `actuator.magnet[4]`: it has
/// 4 entries").
pub fn number_at(doc: &Table, path: &str) -> Result<f64, String> {
    let steps = parse(path)?;
    let mut doc = doc.clone();
    let v = value_mut(&mut doc, &steps)?;
    match v {
        Value::Float(f) => Ok(*f),
        Value::Integer(i) => Ok(*i as f64),
        other => Err(format!(
            "the scene's `{path}` is {}, not a number",
            other.type_str()
        )),
    }
}

fn value_mut<'a>(doc: &'a mut Table, steps: &[Step]) -> Result<&'a mut Value, String> {
    let Some(Step::Key(first)) = steps.first() else {
        return Err("a key path starts with a key".into());
    };
    let mut cur = doc
        .get_mut(first.as_str())
        .ok_or_else(|| format!("the scene has no `{first}`"))?;
    for (k, step) in steps.iter().enumerate().skip(1) {
        let here = render(&steps[..k]);
        cur = match step {
            Step::Key(key) => match cur {
                Value::Table(t) => {
                    if !t.contains_key(key.as_str()) {
                        let keys: Vec<&str> = t.keys().map(String::as_str).collect();
                        return Err(format!(
                            "the scene has no `{}`; `{here}` has the keys: {}",
                            render(&steps[..=k]),
                            keys.join(", ")
                        ));
                    }
                    t.get_mut(key.as_str()).expect("checked above")
                }
                other => {
                    return Err(format!(
                        "the scene's `{here}` is {}, not a table with a key `{key}`",
                        other.type_str()
                    ))
                }
            },
            Step::Index(i) => match cur {
                Value::Array(a) => {
                    let n = a.len();
                    a.get_mut(*i).ok_or_else(|| {
                        format!(
                            "the scene has no `{}`: `{here}` has {n} entries (0-based)",
                            render(&steps[..=k])
                        )
                    })?
                }
                other => {
                    return Err(format!(
                        "the scene's `{here}` is {}, not an array",
                        other.type_str()
                    ))
                }
            },
        };
    }
    Ok(cur)
}

/// Sets the number at `path` (which must exist and be a number) to `value`; integer keys
/// (counts, seeds) take `value` rounded to the nearest integer.
pub fn set_number(doc: &mut Table, path: &str, value: f64) -> Result<(), String> {
    let steps = parse(path)?;
    let v = value_mut(doc, &steps)?;
    match v {
        Value::Float(_) => *v = Value::Float(value),
        Value::Integer(_) => *v = Value::Integer(value.round() as i64),
        other => {
            return Err(format!(
                "the scene's `{path}` is {}, not a number",
                other.type_str()
            ))
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc() -> Table {
        crate::scene::PAPER_SCENE_TOML.parse().unwrap()
    }

    #[test]
    fn reads_and_writes_the_paths_scene_errors_name() {
        let mut d = doc();
        assert_eq!(
            number_at(&d, "actuator.magnet[0].orientation.angle_deg").unwrap(),
            -74.8
        );
        assert_eq!(number_at(&d, "workspace.origin[2]").unwrap(), 0.059);
        set_number(&mut d, "actuator.magnet[3].position[0]", -0.05).unwrap();
        assert_eq!(
            number_at(&d, "actuator.magnet[3].position[0]").unwrap(),
            -0.05
        );
        // Integer keys stay integers.
        set_number(&mut d, "robots[0].count", 12.4).unwrap();
        assert_eq!(d["robots"][0]["count"].as_integer(), Some(12));
    }

    #[test]
    fn bad_paths_say_what_the_scene_has() {
        let d = doc();
        let e = number_at(&d, "actuator.magnet[4].position[0]").unwrap_err();
        assert!(
            e.contains("no `actuator.magnet[4]`") && e.contains("4 entries"),
            "{e}"
        );
        let e = number_at(&d, "actuator.magnet[0].postion[0]").unwrap_err();
        assert!(e.contains("postion") && e.contains("position"), "{e}");
        let e = number_at(&d, "workspace.confinement").unwrap_err();
        assert!(e.contains("not a number"), "{e}");
        let e = number_at(&d, "actuator.magnet[x]").unwrap_err();
        assert!(e.contains("not an index"), "{e}");
        assert!(number_at(&d, "").is_err());
        assert!(number_at(&d, "a..b").is_err());
        let e = number_at(&d, "nothing.here").unwrap_err();
        assert!(e.contains("no `nothing`"), "{e}");
    }
}
