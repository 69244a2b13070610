//! The `eval` output table: `x,y,z,bx,by,bz,jxx,jxy,jxz,jyx,jyy,jyz,jzx,jzy,jzz`.

use std::io::Write;

use glam::DVec3;

use crate::physics::FieldSample;

/// The header line, `jik = dB_i/dx_k` in T/m.
pub const FIELD_CSV_HEADER: &str = "x,y,z,bx,by,bz,jxx,jxy,jxz,jyx,jyy,jyz,jzx,jzy,jzz";

/// Writes the header and one row per point. Numbers use Rust's shortest representation that
/// round-trips an f64 exactly (`{:e}`); singular points print as `NaN`.
pub fn write_field_csv(
    w: &mut dyn Write,
    points: &[DVec3],
    samples: &[FieldSample],
) -> std::io::Result<()> {
    writeln!(w, "{FIELD_CSV_HEADER}")?;
    for (p, s) in points.iter().zip(samples) {
        let rows = s.jacobian_rows();
        let values = [
            p.x, p.y, p.z, s.b.x, s.b.y, s.b.z, rows[0][0], rows[0][1], rows[0][2], rows[1][0],
            rows[1][1], rows[1][2], rows[2][0], rows[2][1], rows[2][2],
        ];
        let mut line = String::with_capacity(15 * 24);
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            line.push_str(&format!("{v:e}"));
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}
