//! A thin, path-tracking reader over parsed TOML, so that every validation error names the
//! exact key (`actuator.magnet[1].orientation.axis`) and the offending value.

use glam::DVec3;
use toml::{Table, Value};

use super::SceneError;

/// A value at a known key path.
#[derive(Debug, Clone)]
pub struct Node<'a> {
    path: String,
    value: &'a Value,
}

/// A table at a known key path.
#[derive(Debug)]
pub struct TableNode<'a> {
    path: String,
    table: &'a Table,
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a float",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

impl<'a> TableNode<'a> {
    /// The document root.
    pub fn root(table: &'a Table) -> Self {
        Self {
            path: String::new(),
            table,
        }
    }

    /// This table's key path.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Fails on the first key not in `allowed`, listing the keys that are.
    pub fn deny_unknown(&self, allowed: &[&str]) -> Result<(), SceneError> {
        for key in self.table.keys() {
            if !allowed.contains(&key.as_str()) {
                return Err(SceneError::invalid(
                    join(&self.path, key),
                    format!("unknown key; expected one of: {}", allowed.join(", ")),
                ));
            }
        }
        Ok(())
    }

    /// Whether `key` is present.
    pub fn has(&self, key: &str) -> bool {
        self.table.contains_key(key)
    }

    /// The value at `key`, if present, with its path.
    pub fn get(&self, key: &str) -> Option<Node<'a>> {
        self.table
            .get(key)
            .map(|v| Node::new(join(&self.path, key), v))
    }

    /// The value at `key`, or a "missing" error that says what was expected.
    pub fn require(&self, key: &str, what: &str) -> Result<Node<'a>, SceneError> {
        self.get(key).ok_or_else(|| {
            SceneError::invalid(join(&self.path, key), format!("missing; expected {what}"))
        })
    }

    /// The sub-table at `key`, if present.
    pub fn subtable(&self, key: &str) -> Result<Option<TableNode<'a>>, SceneError> {
        match self.get(key) {
            None => Ok(None),
            Some(node) => node.table().map(Some),
        }
    }

    /// The sub-table at `key`; when it is missing, an error naming its path and `what` it
    /// should hold ("missing; expected {what}", as [`Self::require`] says of a value).
    pub fn require_table(&self, key: &str, what: &str) -> Result<TableNode<'a>, SceneError> {
        self.require(key, what)?.table()
    }
}

impl<'a> Node<'a> {
    /// A value at `path`.
    pub fn new(path: impl Into<String>, value: &'a Value) -> Self {
        Self {
            path: path.into(),
            value,
        }
    }

    /// This value's key path.
    pub fn path(&self) -> &str {
        &self.path
    }

    fn wrong_type(&self, expected: &str) -> SceneError {
        SceneError::invalid(
            &self.path,
            format!("expected {expected}, found {}", type_name(self.value)),
        )
    }

    /// The value as a table.
    pub fn table(&self) -> Result<TableNode<'a>, SceneError> {
        match self.value {
            Value::Table(t) => Ok(TableNode {
                path: self.path.clone(),
                table: t,
            }),
            _ => Err(self.wrong_type("a table")),
        }
    }

    /// The value as a finite number (integers are accepted).
    pub fn finite_f64(&self) -> Result<f64, SceneError> {
        let v = match self.value {
            Value::Float(f) => *f,
            Value::Integer(i) => *i as f64,
            _ => return Err(self.wrong_type("a number")),
        };
        if v.is_finite() {
            Ok(v)
        } else {
            Err(SceneError::invalid(
                &self.path,
                format!("is {v}; expected a finite number"),
            ))
        }
    }

    /// The value as a number that must be positive.
    pub fn positive_f64(&self, what: &str) -> Result<f64, SceneError> {
        self.finite_where(|v| v > 0.0, what, "must be positive")
    }

    /// The value as a number that must be zero or positive.
    pub fn non_negative_f64(&self, what: &str) -> Result<f64, SceneError> {
        self.finite_where(|v| v >= 0.0, what, "must not be negative")
    }

    /// The value as a finite number that passes `ok`; else "is {v}; {what} {rule}".
    fn finite_where(&self, ok: fn(f64) -> bool, what: &str, rule: &str) -> Result<f64, SceneError> {
        let v = self.finite_f64()?;
        if ok(v) {
            Ok(v)
        } else {
            Err(SceneError::invalid(
                &self.path,
                format!("is {v}; {what} {rule}"),
            ))
        }
    }

    /// The value as a boolean.
    pub fn boolean(&self) -> Result<bool, SceneError> {
        match self.value {
            Value::Boolean(b) => Ok(*b),
            _ => Err(self.wrong_type("true or false")),
        }
    }

    /// The value as a non-negative integer.
    pub fn count(&self) -> Result<u64, SceneError> {
        match self.value {
            Value::Integer(i) if *i >= 0 => Ok(*i as u64),
            Value::Integer(i) => Err(SceneError::invalid(
                &self.path,
                format!("is {i}; expected a non-negative integer"),
            )),
            _ => Err(self.wrong_type("an integer")),
        }
    }

    /// The value as a `[min, max]` pair with min < max.
    pub fn range(&self) -> Result<[f64; 2], SceneError> {
        let r = self.finite_array(2)?;
        if r[0] < r[1] {
            Ok([r[0], r[1]])
        } else {
            Err(SceneError::invalid(
                &self.path,
                format!("is {r:?}; expected [min, max] with min < max"),
            ))
        }
    }

    /// The value as an array (`what` names it in the error), each element read by `each` as
    /// the node `path[i]`.
    fn list<T>(
        &self,
        what: &str,
        each: impl Fn(Node<'a>) -> Result<T, SceneError>,
    ) -> Result<Vec<T>, SceneError> {
        let Value::Array(items) = self.value else {
            return Err(self.wrong_type(what));
        };
        items
            .iter()
            .enumerate()
            .map(|(i, v)| each(Node::new(format!("{}[{i}]", self.path), v)))
            .collect()
    }

    /// The value as an array of 3-vectors.
    pub fn vec3_list(&self) -> Result<Vec<DVec3>, SceneError> {
        self.list("an array of [x, y, z] positions", |n| n.vec3())
    }

    /// The value as an array of `[u, v]` pairs.
    pub fn vec2_list(&self) -> Result<Vec<[f64; 2]>, SceneError> {
        self.list("an array of [u, v] points", |n| {
            let a = n.finite_array(2)?;
            Ok([a[0], a[1]])
        })
    }

    /// The value as a string.
    pub fn string(&self) -> Result<&'a str, SceneError> {
        match self.value {
            Value::String(s) => Ok(s),
            _ => Err(self.wrong_type("a string")),
        }
    }

    /// The value as an array of strings.
    pub fn string_list(&self) -> Result<Vec<&'a str>, SceneError> {
        self.list("an array of strings", |n| n.string())
    }

    /// The value as an array of exactly `n` finite numbers.
    pub fn finite_array(&self, n: usize) -> Result<Vec<f64>, SceneError> {
        let Value::Array(items) = self.value else {
            return Err(self.wrong_type(&format!("an array of {n} numbers")));
        };
        if items.len() != n {
            return Err(SceneError::invalid(
                &self.path,
                format!("has {} elements; expected {n} numbers", items.len()),
            ));
        }
        self.finite_list()
    }

    /// The value as an array of finite numbers of any length.
    pub fn finite_list(&self) -> Result<Vec<f64>, SceneError> {
        let Value::Array(items) = self.value else {
            return Err(self.wrong_type("an array of numbers"));
        };
        items
            .iter()
            .enumerate()
            .map(|(i, v)| Node::new(format!("{}[{i}]", self.path), v).finite_f64())
            .collect()
    }

    /// The value as a 3-vector of finite numbers.
    pub fn vec3(&self) -> Result<DVec3, SceneError> {
        let v = self.finite_array(3)?;
        Ok(DVec3::new(v[0], v[1], v[2]))
    }

    /// The value as an array of tables (TOML's `[[key]]`), each with its indexed path.
    pub fn tables(&self) -> Result<Vec<TableNode<'a>>, SceneError> {
        let Value::Array(items) = self.value else {
            return Err(self.wrong_type("an array of tables (`[[...]]`)"));
        };
        items
            .iter()
            .enumerate()
            .map(|(i, v)| match v {
                Value::Table(t) => Ok(TableNode {
                    path: format!("{}[{i}]", self.path),
                    table: t,
                }),
                _ => Err(SceneError::invalid(
                    format!("{}[{i}]", self.path),
                    format!("expected a table, found {}", type_name(v)),
                )),
            })
            .collect()
    }
}
