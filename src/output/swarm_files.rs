//! The files of a swarm run, in the actuator frame and SI units: `trajectories.bin` (every
//! robot at every frame: x, y, z, vx, vy, vz as float32 little endian, robot-major within a
//! frame), `final.csv` (every robot's last state, whether and when it converged) and
//! `trajectories.csv` (the frames of a subsample of robots).

use std::io::Write;

use crate::swarm::model::Workspace;
use crate::swarm::run::to_actuator;
use crate::swarm::step::RobotState;

/// One frame of `trajectories.bin`.
pub fn frame_record(ws: &Workspace, states: &[RobotState]) -> Vec<u8> {
    let mut buf = Vec::with_capacity(states.len() * 24);
    for s in states {
        let (p, v) = to_actuator(ws, s);
        for x in [p.x, p.y, p.z, v.x, v.y, v.z] {
            buf.extend_from_slice(&(x as f32).to_le_bytes());
        }
    }
    buf
}

/// `final.csv`: `robot,x,y,z,vx,vy,vz,converged,t_converge` (m, m/s, 0/1, s or nan).
pub fn write_final_csv(
    w: &mut dyn Write,
    ws: &Workspace,
    states: &[RobotState],
) -> std::io::Result<()> {
    writeln!(w, "robot,x,y,z,vx,vy,vz,converged,t_converge")?;
    for (i, s) in states.iter().enumerate() {
        let (p, v) = to_actuator(ws, s);
        let conv = s.t_enter >= 0.0;
        let t = if conv {
            format!("{:.6e}", s.t_enter)
        } else {
            "nan".into()
        };
        writeln!(
            w,
            "{i},{:.9e},{:.9e},{:.9e},{:.6e},{:.6e},{:.6e},{},{t}",
            p.x, p.y, p.z, v.x, v.y, v.z, conv as u8
        )?;
    }
    Ok(())
}

/// `trajectories.csv`: `robot,t,x,y,z,vx,vy,vz` for the robots `picks`, whose states are
/// `frames[f][k]` for robot `picks[k]` at time `times[f]` (s).
pub fn write_trajectories_csv(
    w: &mut dyn Write,
    ws: &Workspace,
    picks: &[usize],
    frames: &[Vec<RobotState>],
    times: &[f64],
) -> std::io::Result<()> {
    writeln!(w, "robot,t,x,y,z,vx,vy,vz")?;
    for (k, &i) in picks.iter().enumerate() {
        for (f, t) in frames.iter().zip(times) {
            let (p, v) = to_actuator(ws, &f[k]);
            writeln!(
                w,
                "{i},{t:.6e},{:.9e},{:.9e},{:.9e},{:.6e},{:.6e},{:.6e}",
                p.x, p.y, p.z, v.x, v.y, v.z
            )?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn rows_are_in_the_actuator_frame_with_the_documented_columns() {
        let scene = crate::scene::Scene::default_scene();
        let ws = &scene.swarm.as_ref().unwrap().workspace;
        let at = DVec3::new(0.001, -0.002, 0.0);
        let s = [
            RobotState {
                q: at,
                vel: DVec3::new(1e-3, 0.0, 0.0),
                t_enter: 0.25,
            },
            RobotState {
                q: DVec3::ZERO,
                vel: DVec3::ZERO,
                t_enter: -1.0,
            },
        ];
        let mut out = Vec::new();
        write_final_csv(&mut out, ws, &s).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "robot,x,y,z,vx,vy,vz,converged,t_converge");
        let p = ws.from_plane(at);
        let cols: Vec<f64> = lines[1].split(',').map(|c| c.parse().unwrap()).collect();
        assert_eq!(cols[0], 0.0);
        assert!((cols[1] - p.x).abs() < 1e-15 && (cols[3] - p.z).abs() < 1e-15);
        assert_eq!((cols[7], cols[8]), (1.0, 0.25));
        assert!(lines[2].ends_with(",0,nan"), "{}", lines[2]);
        let rec = frame_record(ws, &s);
        assert_eq!(rec.len(), 2 * 24);
        let x = f32::from_le_bytes([rec[0], rec[1], rec[2], rec[3]]);
        assert_eq!(x, p.x as f32);
        let mut out = Vec::new();
        write_trajectories_csv(&mut out, ws, &[1], &[s.to_vec(), s.to_vec()], &[0.0, 0.5]).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text.lines().count(), 3);
        assert!(text.lines().nth(2).unwrap().starts_with("1,5.000000e-1,"));
    }
}
