//! A replayed actuator schedule (`magswarm steer --schedule F.csv`): the actuator translated by
//! (dx, dy, dz) from its scene pose, in the base frame, linear between rows, held before the
//! first row and after the last. Header `t,dx,dy,dz` (s, m). docs/steering.md.

use glam::DVec3;

/// Why a schedule file was refused. Each message names the line.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ScheduleError {
    /// The header is not `t,dx,dy,dz`.
    #[error("{origin}: line 1 must be the header `t,dx,dy,dz`, found `{found}`")]
    Header {
        /// The file.
        origin: String,
        /// The first line.
        found: String,
    },
    /// A row that is not four finite numbers, or whose time does not increase.
    #[error("{origin}: line {line}: {message}")]
    Row {
        /// The file.
        origin: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// No rows.
    #[error("{origin}: no rows after the header; give at least one `t,dx,dy,dz` row")]
    Empty {
        /// The file.
        origin: String,
    },
}

/// A piecewise-linear translation over time.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Times, s, strictly increasing, non-negative.
    pub t: Vec<f64>,
    /// Translations, m.
    pub d: Vec<DVec3>,
}

impl Schedule {
    /// Parses CSV text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ScheduleError> {
        let mut lines = text.lines().enumerate();
        let header = lines.next().map(|(_, l)| l.trim()).unwrap_or("");
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        if cols != ["t", "dx", "dy", "dz"] {
            return Err(ScheduleError::Header {
                origin: origin.into(),
                found: header.into(),
            });
        }
        let (mut t, mut d) = (Vec::new(), Vec::new());
        for (i, line) in lines {
            let line_no = i + 1;
            let row = line.trim();
            if row.is_empty() || row.starts_with('#') {
                continue;
            }
            let bad = |message: String| ScheduleError::Row {
                origin: origin.into(),
                line: line_no,
                message,
            };
            let vals: Vec<f64> = row
                .split(',')
                .map(|c| c.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| bad(format!("`{row}` is not four numbers t,dx,dy,dz")))?;
            if vals.len() != 4 {
                return Err(bad(format!(
                    "`{row}` has {} values; expected four, t,dx,dy,dz",
                    vals.len()
                )));
            }
            if let Some(k) = vals.iter().position(|v| !v.is_finite()) {
                return Err(bad(format!(
                    "{} is {}; every value must be finite",
                    ["t", "dx", "dy", "dz"][k],
                    vals[k]
                )));
            }
            if vals[0] < 0.0 {
                return Err(bad(format!("t = {} s; times start at 0", vals[0])));
            }
            if let Some(&prev) = t.last() {
                if vals[0] <= prev {
                    return Err(bad(format!(
                        "t = {} s does not increase (the row before has t = {prev} s)",
                        vals[0]
                    )));
                }
            }
            t.push(vals[0]);
            d.push(DVec3::new(vals[1], vals[2], vals[3]));
        }
        if t.is_empty() {
            return Err(ScheduleError::Empty {
                origin: origin.into(),
            });
        }
        Ok(Self { t, d })
    }

    /// The translation at time `time`.
    pub fn at(&self, time: f64) -> DVec3 {
        let n = self.t.len();
        if time <= self.t[0] {
            return self.d[0];
        }
        if time >= self.t[n - 1] {
            return self.d[n - 1];
        }
        // First row after `time`.
        let k = self.t.partition_point(|&x| x <= time);
        let (t0, t1) = (self.t[k - 1], self.t[k]);
        let s = (time - t0) / (t1 - t0);
        self.d[k - 1] + (self.d[k] - self.d[k - 1]) * s
    }

    /// The schedule as CSV in the format [`Self::parse`] reads (`t,dx,dy,dz`, s and m, every
    /// value with the digits that read back to the same f64).
    pub fn to_csv(&self) -> String {
        let mut s = String::from("t,dx,dy,dz\n");
        for (t, d) in self.t.iter().zip(&self.d) {
            s += &format!("{t:e},{:e},{:e},{:e}\n", d.x, d.y, d.z);
        }
        s
    }

    /// The last row's time, s.
    pub fn end(&self) -> f64 {
        self.t[self.t.len() - 1]
    }

    /// The largest speed between rows, m/s.
    pub fn max_speed(&self) -> f64 {
        (1..self.t.len())
            .map(|k| (self.d[k] - self.d[k - 1]).length() / (self.t[k] - self.t[k - 1]))
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_interpolate_linearly_and_hold_at_both_ends() {
        let s = Schedule::parse(
            "t,dx,dy,dz\n0.5,0,0,0\n1.5,0.002,0,-0.001\n# c\n\n2.5,0.002,0.004,0\n",
            "f",
        )
        .unwrap();
        assert_eq!(s.at(0.0), DVec3::ZERO);
        assert_eq!(s.at(1.0), DVec3::new(0.001, 0.0, -0.0005));
        assert_eq!(s.at(1.5), DVec3::new(0.002, 0.0, -0.001));
        assert!((s.at(2.0) - DVec3::new(0.002, 0.002, -0.0005)).length() < 1e-18);
        assert_eq!(s.at(9.0), DVec3::new(0.002, 0.004, 0.0));
        assert_eq!(s.end(), 2.5);
        assert!((s.max_speed() - 0.004f64.hypot(0.001)).abs() < 1e-12);
    }

    #[test]
    fn bad_files_name_the_line() {
        let e = |t: &str| Schedule::parse(t, "s.csv").unwrap_err().to_string();
        assert!(e("time,x,y,z\n0,0,0,0").contains("line 1 must be the header"));
        assert!(e("t,dx,dy,dz\n0,0,0,0\n0,1,0,0").contains("line 3: t = 0 s does not increase"));
        assert!(e("t,dx,dy,dz\n0,0,0,0\n1,NaN,0,0").contains("line 3: dx is NaN"));
        assert!(e("t,dx,dy,dz\n0,0,0").contains("line 2: `0,0,0` has 3 values"));
        assert!(e("t,dx,dy,dz\n0,a,0,0").contains("line 2: `0,a,0,0` is not four numbers"));
        assert!(e("t,dx,dy,dz\n-1,0,0,0").contains("times start at 0"));
        assert!(e("t,dx,dy,dz\n").contains("no rows"));
    }
}
