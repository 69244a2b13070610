// Steering ensembles (docs/gpu.md, "Steering between exposures"): where each world's field
// acts moves with its arm and its workspace, by a shift per world and step that the host
// plans for the steps up to the next exposure (src/steer/world/segment.rs). Group 2 holds
// them: [k n_robots + slot] = the plane's origin shifted as at step k (xyz, actuator frame):
// the host adds origin and shift in f64, so the point is rounded to float32 once at the
// workspace's scale and again only when the robot's small in-plane offset is added.
@group(2) @binding(0) var<storage, read> shifts: array<vec4<f32>>;
// The perturbation magnets (Fig. 15, 16), clock[3] per robot: offsets[(k n_robots + slot)
// clock[3] + d] is magnet d's offset at step k (w = 1 while it is near, 0 while away) and
// disturbers[slot clock[3] + d] the magnet, centred (src/steer/world/disturbance.rs: its field
// at the robot is its field at the offset plus the robot's plane vector), the Gauss-Legendre
// orders of its dipole sum in center.w, half.w and pol.w: within NEAR_SWITCH sizes the closed
// form, beyond it the dipole sum, as for the actuator's magnets. CPU twin: disturbance_sum
// (the f64 closed form).
@group(2) @binding(1) var<storage, read> offsets: array<vec4<f32>>;
@group(2) @binding(2) var<storage, read> disturbers: array<Magnet>;

// The field sums of step k's perturbation magnets at plane point q of the robot in slot idx.
fn disturbance_sums(k: u32, idx: u32, q: vec3<f32>) -> Sums2 {
    var a = vec4<f32>(0.0);
    var c = vec4<f32>(0.0);
    let nd = clock[3];
    let pq = sp.eu.xyz * q.x + sp.ev.xyz * q.y + sp.en.xyz * q.z;
    for (var d = 0u; d < nd; d = d + 1u) {
        let o = offsets[(k * sp.n_robots + idx) * nd + d];
        if (o.w != 0.0) {
            let mg = disturbers[idx * nd + d];
            let p = o.xyz + pq;
            var mode = vec4<u32>(MODE_NEAR, 1u, 1u, 1u);
            if (length(p) >= NEAR_SWITCH * mg.rot_x.w) {
                mode = vec4<u32>(MODE_FAR, u32(mg.center.w), u32(mg.half.w), u32(mg.pol.w));
            }
            let g = magnet_field(mg, p, mode);
            a = a + vec4<f32>(g.b, g.jd.x);
            c = c + vec4<f32>(g.jo.x, g.jo.y, g.jd.y, g.jo.z);
        }
    }
    return Sums2(a, c);
}

// Step k of a steering dispatch from step `first` of the robot in slot idx, from its field
// sums `field` at its field point: the perturbation magnets' sums added, the robot advanced and
// its state recorded in frame_states.
fn steer_advance(r: FusedRobot, idx: u32, first: u32, k: u32, q: vec4<f32>, vel: vec4<f32>,
                 field: Sums2) -> Advanced {
    var f = field;
    if (compiled_with(FLAG_DISTURBERS) && clock[3] > 0u) {
        let g = disturbance_sums(k, idx, q.xyz);
        f.a = f.a + g.a;
        f.c = f.c + g.c;
    }
    let s = advance_robot(r.pop, r.dr, r.robot, first + k, q, vel, f.a, f.c);
    let at = 2u * (k * sp.n_robots + idx);
    frame_states[at] = s.q;
    frame_states[at + 1u] = s.vel;
    return s;
}

// Steps clock[1] steps from step clock[0] as multi_step_main, robot `slot`'s field taken at
// shifts[k n_robots + slot] + q's in-plane offset (the CPU twin's World::field_point), plus its
// clock[3] perturbation magnets' at their offsets (disturbance_sums).
// Every step's state goes to frame_states (the host's records need the robot at every step).
@compute @workgroup_size(WORKGROUP)
fn steer_steps_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let idx = (wg.x + wg.y * sp.groups_x) * WORKGROUP + li;
    if (idx >= sp.n_robots) {
        return;
    }
    let first = clock[0];
    let count = clock[1];
    let r = fused_robot(idx);
    var q = r.q;
    var vel = r.vel;
    for (var k = 0u; k < count; k = k + 1u) {
        let p = shifts[k * sp.n_robots + idx].xyz + (sp.eu.xyz * q.x + sp.ev.xyz * q.y + sp.en.xyz * q.z);
        let s = steer_advance(r, idx, first, k, q, vel, direct_field(r.dr, p));
        q = s.q;
        vel = s.vel;
    }
    qpos[idx] = q;
    qvel[idx] = vel;
}

// As steer_steps_main, the field interpolated over a tiling of the box the worlds' field points
// take (FieldTiles::in_box: the workspace widened by the arm's and the workspace's shifts,
// src/steer/gpu.rs): here shifts[k n_robots + slot].xyz is the shift in plane coordinates, and
// the field point is the plane point q + shift of that tiling. The host gives a segment to this
// kernel only when all its field points lie in the box. The tile copy and the interpolation
// are multi_step_tiles_main's; the perturbation magnets are evaluated as in steer_steps_main.
@compute @workgroup_size(WORKGROUP)
fn steer_steps_tiles_main(@builtin(workgroup_id) wg: vec3<u32>,
                          lane: Lane) {
    let idx = (wg.x + wg.y * sp.groups_x) * WORKGROUP + lane.index;
    if (lane_leaves(idx, lane)) {
        return;
    }
    let slot = min(idx, sp.n_robots - 1u);
    let r = fused_robot(slot);
    var q = r.q;
    var vel = r.vel;
    var na: array<vec4<f32>, 144>;
    var nc: array<vec4<f32>, 144>;
    var held = 0xffffffffu;
    start_tiles(&na, &nc, &held, lane, q.xyz + shifts[slot].xyz, r.dr);
    if (idx >= sp.n_robots) {
        return;
    }
    let first = clock[0];
    let count = clock[1];
    for (var k = 0u; k < count; k = k + 1u) {
        let at_q = q.xyz + shifts[k * sp.n_robots + idx].xyz;
        let f = tile_field(&na, &nc, &held, at_q, r.dr);
        let s = steer_advance(r, idx, first, k, q, vel, Sums2(f.a, f.c));
        q = s.q;
        vel = s.vel;
    }
    qpos[idx] = q;
    qvel[idx] = vel;
}
