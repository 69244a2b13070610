//! Point lists for `magswarm eval`: a CSV with the header `x,y,z`, metres, actuator frame.

use glam::DVec3;
use thiserror::Error;

/// Why a point file could not be read. Line numbers count from 1, the header included.
#[derive(Debug, Error)]
pub enum PointsError {
    /// The file could not be read.
    #[error("cannot read points file `{path}`: {source}")]
    Io {
        /// Path given.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The header is not `x,y,z`.
    #[error("{origin} line {line}: expected the header `x,y,z`, found `{found}`")]
    Header {
        /// File name.
        origin: String,
        /// Line number.
        line: usize,
        /// What was there.
        found: String,
    },
    /// A data row is malformed.
    #[error("{origin} line {line}: {message}")]
    Row {
        /// File name.
        origin: String,
        /// Line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// No data rows.
    #[error("{origin}: no points after the header `x,y,z`")]
    Empty {
        /// File name.
        origin: String,
    },
}

/// Parses point-list text; `origin` names it in messages. Blank lines are skipped.
pub fn parse_points(text: &str, origin: &str) -> Result<Vec<DVec3>, PointsError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    let Some((hline, header)) = lines.next() else {
        return Err(PointsError::Empty {
            origin: origin.into(),
        });
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols != ["x", "y", "z"] {
        return Err(PointsError::Header {
            origin: origin.into(),
            line: hline,
            found: header.into(),
        });
    }
    let mut points = Vec::new();
    for (line, row) in lines {
        let row_err = |message: String| PointsError::Row {
            origin: origin.into(),
            line,
            message,
        };
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != 3 {
            return Err(row_err(format!(
                "expected 3 values x,y,z, found {} in `{row}`",
                fields.len()
            )));
        }
        let mut xyz = [0.0; 3];
        for (k, (f, name)) in fields.iter().zip(["x", "y", "z"]).enumerate() {
            let v: f64 = f
                .parse()
                .map_err(|_| row_err(format!("{name} = `{f}` is not a number")))?;
            if !v.is_finite() {
                return Err(row_err(format!("{name} = {f} is not finite")));
            }
            xyz[k] = v;
        }
        points.push(DVec3::from_array(xyz));
    }
    if points.is_empty() {
        return Err(PointsError::Empty {
            origin: origin.into(),
        });
    }
    Ok(points)
}

/// Reads a point file.
pub fn read_points(path: &std::path::Path) -> Result<Vec<DVec3>, PointsError> {
    let text = std::fs::read_to_string(path).map_err(|source| PointsError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse_points(&text, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_header_rows_blank_lines_and_bom() {
        let p = parse_points("\u{feff}x, y ,z\n\n0,1e-3,-2.5\n 1 , 2 , 3 \n", "t.csv").unwrap();
        assert_eq!(
            p,
            vec![DVec3::new(0.0, 1e-3, -2.5), DVec3::new(1.0, 2.0, 3.0)]
        );
    }

    #[test]
    fn bad_header_names_line_one() {
        let e = parse_points("a,b,c\n1,2,3\n", "t.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("t.csv line 1") && e.contains("x,y,z") && e.contains("a,b,c"),
            "{e}"
        );
    }

    #[test]
    fn malformed_rows_name_their_line() {
        for (text, line, frag) in [
            ("x,y,z\n1,2,3\n1,2\n", 3, "expected 3 values"),
            ("x,y,z\n1,2,3\n\n1,2,3,4\n", 4, "found 4"),
            ("x,y,z\n1,two,3\n", 2, "y = `two`"),
            ("x,y,z\n1,2,NaN\n", 2, "not finite"),
            ("x,y,z\ninf,2,3\n", 2, "x = inf"),
        ] {
            let e = parse_points(text, "t.csv").unwrap_err().to_string();
            assert!(
                e.contains(&format!("t.csv line {line}:")) && e.contains(frag),
                "{e}"
            );
        }
    }

    #[test]
    fn empty_files_are_errors() {
        assert!(matches!(
            parse_points("", "t"),
            Err(PointsError::Empty { .. })
        ));
        assert!(matches!(
            parse_points("x,y,z\n\n", "t"),
            Err(PointsError::Empty { .. })
        ));
    }
}
