//! The files of a steering run: `path.csv` (recorded worlds' frames, base frame) and
//! `errors.csv` (each goal's outcome in every world). docs/steering.md.

use glam::DVec3;

use super::world::WorldRecord;

/// Header of `path.csv`.
pub const PATH_CSV_HEADER: &str =
    "robot,t,x,y,z,goal_x,goal_y,goal_z,act_x,act_y,act_z,cp_x,cp_y,cp_z,obs_x,obs_y,obs_z,\
     ref_x,ref_y,ref_z\n";

/// `path.csv`: one row per recorded frame of each world (robot index, time s, the robot, its
/// goal, the actuator's origin, the convergence point, the controller's last observation
/// of the robot and the tracking law's reference point, all in the base frame, m; `nan`
/// before any observation and for the laws without a reference).
pub fn path_csv(records: &[WorldRecord]) -> Vec<u8> {
    let mut s = String::from(PATH_CSV_HEADER);
    let v = |p: DVec3| format!("{:e},{:e},{:e}", p.x, p.y, p.z);
    for (i, r) in records.iter().enumerate() {
        for f in &r.frames {
            let obs = f.observed.map_or("nan,nan,nan".to_string(), v);
            let reference = f.reference.map_or("nan,nan,nan".to_string(), v);
            s += &format!(
                "{i},{:e},{},{},{},{},{obs},{reference}\n",
                f.t,
                v(f.robot),
                v(f.goal),
                v(f.actuator),
                v(f.cp)
            );
        }
    }
    s.into_bytes()
}

/// `errors.csv`: for each world and goal, when the controller left it, the distance from
/// the robot to it then (micro-workspace frame, m) and whether its rule was met.
pub fn errors_csv(records: &[WorldRecord]) -> Vec<u8> {
    let mut s = String::from("robot,goal,t_s,error_m,reached\n");
    for (i, r) in records.iter().enumerate() {
        for e in &r.goals {
            s += &format!(
                "{i},{},{:e},{:e},{}\n",
                e.goal, e.t, e.error, e.reached as u8
            );
        }
    }
    s.into_bytes()
}
