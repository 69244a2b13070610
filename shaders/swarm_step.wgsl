// One step of eq. 20 for one robot, and the fused kernel that runs many of them in one
// dispatch. Module-scope declarations (bindings, SwarmParams, Population, Design, Magnet) come
// from swarm.wgsl and cuboid.wgsl, which src/gpu/shaders.rs assembles with this file. CPU twins:
// step_robot (src/swarm/step.rs), batched_field (src/swarm/batch.rs), noise (src/swarm/noise.rs).

// The step's options a pipeline is compiled with (FLAG_* bits, docs/gpu.md, "Steps
// specialised to the run"): an option outside STEP_FLAGS is compiled out, one inside is still
// taken only where sp.flags has it. llvmpipe runs the body of every `if` for all lanes, masked,
// whatever the condition, so a step that carries the Brownian kicks, the posts, the magnet
// contacts and the perturbation magnets pays for them in a run that has none. The default,
// all of them, serves the per-step kernel step_main (any run); the fused and steering kernels
// are compiled for their run's options (SwarmRun::step_flags).
override STEP_FLAGS: u32 = 0xffffffffu;

// Whether the pipeline was compiled with option `bit` (the posts and the perturbation
// magnets, whose counts the kernels read at run time, are options of STEP_FLAGS alone).
fn compiled_with(bit: u32) -> bool {
    return (STEP_FLAGS & bit) != 0u;
}

// Whether the step takes option `bit`: compiled in, and the run's.
fn step_option(bit: u32) -> bool {
    return compiled_with(bit) && (sp.flags & bit) != 0u;
}

fn noise_hash(x_in: u32) -> u32 {
    var x = x_in;
    x = x ^ (x >> 16u);
    x = x * 0x7feb352du;
    x = x ^ (x >> 15u);
    x = x * 0x846ca68bu;
    x = x ^ (x >> 16u);
    return x;
}

// Twin of noise_u32 / normal_pair in src/swarm/noise.rs.
fn noise_unit(robot: u32, step: u32, k: u32) -> f32 {
    let a = noise_hash(step * 8u + k);
    let b = noise_hash(robot ^ a);
    let c = noise_hash(sp.seed_hi ^ b);
    let bits = noise_hash(sp.seed_lo ^ c);
    return (f32(bits >> 8u) + 0.5) * (1.0 / 16777216.0);
}

fn normal_pair(robot: u32, step: u32, pair: u32) -> vec2<f32> {
    let u1 = noise_unit(robot, step, 2u * pair);
    let u2 = noise_unit(robot, step, 2u * pair + 1u);
    let r = sqrt(-2.0 * ln_f32(u1));
    let a = 6.28318530717958647692 * u2;
    return r * vec2<f32>(cos(a), sin(a));
}

// The magnetisation M (A/m) of a robot of population `pop` in field b (force.rs).
fn magnetization(pop: Population, b: vec3<f32>) -> vec3<f32> {
    let model = u32(pop.moment.w);
    let mag = length(b);
    if (model == MODEL_FIXED_MOMENT) {
        return pop.moment.xyz / pop.mag.x;
    }
    if (model == MODEL_LINEAR_SOFT) {
        let lin = pop.mag.z * b;
        let ml = length(lin);
        return select(lin, lin * (pop.mag.y / ml), ml > pop.mag.y);
    }
    return select(vec3<f32>(0.0), b * (pop.mag.y / mag), mag > 0.0);
}

// POST_MARGIN (relative contact margin at posts), MAGNET_MARGIN (relative to the robot's
// radius) and MIN_IN_PLANE_NORMAL (smallest in-plane part of a magnet contact's normal) come
// from the prelude of src/gpu/shared.rs, which takes them from src/swarm/step.rs.

// Overlap of a robot of radius r at actuator-frame p with magnet mg's box, beyond the margin:
// x = depth (m, <= 0: none), yzw = outward unit normal in the actuator frame (magnet_overlap
// in src/swarm/step.rs).
fn magnet_overlap(mg: Magnet, p: vec3<f32>, r: f32) -> vec4<f32> {
    let rot = mat3x3<f32>(mg.rot_x.xyz, mg.rot_y.xyz, mg.rot_z.xyz);
    let l = transpose(rot) * (p - mg.center.xyz);
    let h = mg.half.xyz * mg.rot_x.w;
    let d = l - clamp(l, -h, h);
    let dist = length(d);
    if (dist > 0.0) {
        if (dist >= r * (1.0 - MAGNET_MARGIN)) {
            return vec4<f32>(0.0);
        }
        return vec4<f32>(r - dist, rot * (d / dist));
    }
    let depth = h - abs(l);
    var n = vec3<f32>(0.0);
    var k = 2u;
    if (depth.x <= depth.y && depth.x <= depth.z) {
        k = 0u;
    } else if (depth.y <= depth.z) {
        k = 1u;
    }
    n[k] = select(-1.0, 1.0, l[k] >= 0.0);
    return vec4<f32>(r + depth[k], rot * n);
}

// Posts (collide_posts in src/swarm/step.rs): moving from q0 towards q1 with in-plane
// velocity v, the first contact along the move, sliding along the post; then a push-out
// pass. The position (xy) and velocity (zw) after them.
fn slide_on_posts(q0: vec2<f32>, q1: vec2<f32>, v: vec2<f32>, r: f32) -> vec4<f32> {
    var start = q0;
    var p1 = q1;
    var v2 = v;
    for (var k = 0u; k < sp.n_obstacles; k = k + 1u) {
        let o = posts[k];
        let rr = o.z + r;
        let rel = start - o.xy;
        let d = p1 - start;
        let c0 = dot(rel, rel) - rr * rr;
        let a = dot(d, d);
        let bb = dot(rel, d);
        let disc = bb * bb - a * c0;
        if (c0 < 0.0 || a <= 0.0 || bb >= 0.0 || disc < 0.0) {
            continue;
        }
        let t = (-bb - sqrt(disc)) / a;
        if (t > 1.0) {
            continue;
        }
        let contact = start + t * d;
        let n = (contact - o.xy) / rr;
        var rest = (1.0 - t) * d;
        let rn = dot(rest, n);
        if (rn < 0.0) {
            rest = rest - rn * n;
        }
        p1 = contact + rest;
        let vn = dot(v2, n);
        if (vn < 0.0) {
            v2 = v2 - vn * n;
        }
        start = contact;
    }
    // A few push-out passes (PUSH_OUT_PASSES in src/swarm/step.rs): pushing out of one post
    // can push into a neighbour.
    for (var sweep = 0u; sweep < 4u; sweep = sweep + 1u) {
        var moved = false;
        for (var k = 0u; k < sp.n_obstacles; k = k + 1u) {
            let o = posts[k];
            let rr = o.z + r;
            let rel = p1 - o.xy;
            let dist = length(rel);
            if (dist < rr && dist > 0.0) {
                let n = rel / dist;
                p1 = o.xy + (rr * (1.0 + POST_MARGIN)) * n;
                let vn = dot(v2, n);
                if (vn < 0.0) {
                    v2 = v2 - vn * n;
                }
                moved = true;
            }
        }
        if (!moved) {
            break;
        }
    }
    return vec4<f32>(p1, v2);
}

// Whether a robot of radius r at p overlaps a post by more than the margin (inside_any_post
// in src/swarm/step.rs).
fn overlaps_post(p: vec2<f32>, r: f32) -> bool {
    var stuck = false;
    for (var k = 0u; k < sp.n_obstacles; k = k + 1u) {
        let o = posts[k];
        let rr = (o.z + r) * (1.0 - POST_MARGIN);
        let rel = p - o.xy;
        stuck = stuck || dot(rel, rel) < rr * rr;
    }
    return stuck;
}

// A robot's state after a step: (u, v, w, population) and (du, dv, dw, t_enter).
struct Advanced {
    q: vec4<f32>,
    vel: vec4<f32>,
};

// The actuator-frame point of plane coordinates q.
fn plane_point(q: vec3<f32>) -> vec3<f32> {
    return sp.origin.xyz + sp.eu.xyz * q.x + sp.ev.xyz * q.y + sp.en.xyz * q.z;
}

// One step of a robot of population `pop` (pops[q.w]) and design `dr` (design_of of its slot;
// its own index `robot` keys the noise with `step`) from state (q, vel) in the field whose sums
// are (fa, fc): B in fa.xyz, the Jacobian's independent entries in fa.w and fc (the layout of
// field.wgsl's sums). The callers read pop and dr once per robot, not once per step: a read
// indexed per lane is a gather on llvmpipe (docs/gpu.md, "Many steps per dispatch").
fn advance_robot(pop: Population, dr: Design, robot: u32, step: u32, q: vec4<f32>,
                 vel: vec4<f32>, fa: vec4<f32>, fc: vec4<f32>) -> Advanced {
    let b = fa.xyz;
    let jac = mat3x3<f32>(
        vec3<f32>(fa.w, fc.x, fc.y),
        vec3<f32>(fc.x, fc.z, fc.w),
        vec3<f32>(fc.y, fc.w, -(fa.w + fc.z)),
    );
    let r = pop.weight.w;
    let f = pop.mag.x * (jac * magnetization(pop, b)) + pop.weight.xyz;
    var fq = vec3<f32>(dot(f, sp.eu.xyz), dot(f, sp.ev.xyz), dot(f, sp.en.xyz));
    let slab = step_option(FLAG_SLAB);
    let w_hi = select(0.0, sp.bound.w - r, slab);
    let w_lo = -w_hi;
    var normal = 0.0;
    if (!slab) {
        normal = abs(fq.z);
        fq.z = 0.0;
    } else if (q.z <= w_lo && fq.z < 0.0) {
        normal = -fq.z;
        fq.z = 0.0;
    } else if (q.z >= w_hi && fq.z > 0.0) {
        normal = fq.z;
        fq.z = 0.0;
    }
    let mu = sp.bound.z;
    if (mu > 0.0 && normal > 0.0) {
        let ft = length(fq.xy);
        let keep = select(0.0, max(1.0 - mu * normal / ft, 0.0), ft > 0.0);
        fq = vec3<f32>(fq.xy * keep, fq.z);
    }
    let vt = fq * pop.mag.w;
    let h = sp.dt;
    let overdamped = step_option(FLAG_OVERDAMPED);
    var nq: vec3<f32>;
    var nv: vec3<f32>;
    if (overdamped) {
        nq = q.xyz + vt * h;
        nv = vt;
    } else {
        nq = q.xyz + vt * h + (vel.xyz - vt) * pop.motion.y;
        nv = vt + (vel.xyz - vt) * pop.motion.x;
    }
    if (step_option(FLAG_BROWNIAN)) {
        let p0 = normal_pair(robot, step, 0u);
        let p1 = normal_pair(robot, step, 1u);
        let p2 = normal_pair(robot, step, 2u);
        let xi1 = vec3<f32>(p0.x, p1.x, p2.x);
        let xi2 = vec3<f32>(p0.y, p1.y, p2.y);
        nq = nq + pop.motion.w * xi1 + pop.noise.x * xi2;
        if (!overdamped) {
            nv = nv + pop.motion.z * xi1;
        }
    }
    if (!slab) {
        nq.z = 0.0;
        nv.z = 0.0;
    } else if (nq.z < w_lo) {
        nq.z = w_lo;
        nv.z = max(nv.z, 0.0);
    } else if (nq.z > w_hi) {
        nq.z = w_hi;
        nv.z = min(nv.z, 0.0);
    }
    // Posts: the first contact along the move, then push-out passes.
    var p1 = nq.xy;
    var v2 = nv.xy;
    if (compiled_with(FLAG_POSTS)) {
        let slid = slide_on_posts(q.xy, nq.xy, nv.xy, r);
        p1 = slid.xy;
        v2 = slid.zw;
    }
    // Boundary.
    if (step_option(FLAG_CIRCLE)) {
        let m = sp.bound.x - r;
        let rho = length(p1);
        if (rho > m) {
            let n = p1 / rho;
            p1 = m * n;
            let vn = dot(v2, n);
            if (vn > 0.0) {
                v2 = v2 - vn * n;
            }
        }
    } else {
        // Each axis as clamp_boundary: the upper wall first, else the lower.
        let m = sp.bound.xy - vec2<f32>(r);
        let hi = p1 > m;
        let lo = p1 < -m;
        p1 = select(select(p1, -m, lo), m, hi);
        v2 = select(select(v2, max(v2, vec2<f32>(0.0)), lo), min(v2, vec2<f32>(0.0)), hi);
    }
    // Still overlapping a post (an unsettled notch, or a post at the boundary): stay where
    // it was, at rest; the previous position was valid.
    if (compiled_with(FLAG_POSTS)) {
        if (overlaps_post(p1, r)) {
            p1 = q.xy;
            v2 = vec2<f32>(0.0);
        }
    }
    // Magnets the workspace cuts are obstacles (flag bit 6; collide_magnets in
    // src/swarm/step.rs): pushed out within the plane, or back to the previous position.
    let m_end = dr.magnets.x + dr.magnets.y;
    if (step_option(FLAG_MAGNET_CONTACTS)) {
        var blocked = false;
        for (var m = dr.magnets.x; m < m_end; m = m + 1u) {
            let mg = magnets[m];
            let at = sp.origin.xyz + sp.eu.xyz * p1.x + sp.ev.xyz * p1.y + sp.en.xyz * nq.z;
            let o = magnet_overlap(mg, at, r);
            if (o.x <= 0.0) {
                continue;
            }
            let nn = vec2<f32>(dot(o.yzw, sp.eu.xyz), dot(o.yzw, sp.ev.xyz));
            let len = length(nn);
            if (len < MIN_IN_PLANE_NORMAL) {
                blocked = true;
                break;
            }
            let e = nn / len;
            p1 = p1 + ((o.x + MAGNET_MARGIN * r) / len) * e;
            let vn = dot(v2, e);
            if (vn < 0.0) {
                v2 = v2 - vn * e;
            }
        }
        for (var m = dr.magnets.x; m < m_end; m = m + 1u) {
            let at = sp.origin.xyz + sp.eu.xyz * p1.x + sp.ev.xyz * p1.y + sp.en.xyz * nq.z;
            blocked = blocked || magnet_overlap(magnets[m], at, r).x > 0.0;
        }
        if (blocked) {
            p1 = q.xy;
            v2 = vec2<f32>(0.0);
        }
    }
    let fq_new = vec3<f32>(p1, nq.z);
    let t_new = f32(step + 1u) * h;
    var t_enter = vel.w;
    let inside = dr.magnets.z != 0u && length(fq_new - dr.cp.xyz) < dr.cp.w;
    if (!inside) {
        t_enter = -1.0;
    } else if (t_enter < 0.0) {
        t_enter = t_new;
    }
    return Advanced(vec4<f32>(fq_new, q.w), vec4<f32>(v2, nv.z, t_enter));
}


// Field sums of one point, in the layout of the field buffer.
struct Sums2 {
    a: vec4<f32>,
    c: vec4<f32>,
};

fn direct_field(dr: Design, p: vec3<f32>) -> Sums2 {
    return design_field(dr, p, vec3<u32>(BATCH_NX, BATCH_NY, BATCH_NZ));
}

// The field of design dr's magnets at p: the closed form within NEAR_SWITCH sizes of a
// magnet, else its dipole sum of far orders `orders` (pipeline constants in direct_field, so
// that the node loops unroll; a design's own in batch_nodes_main).
fn design_field(dr: Design, p: vec3<f32>, orders: vec3<u32>) -> Sums2 {
    var a = vec4<f32>(0.0);
    var c = vec4<f32>(0.0);
    for (var m = dr.magnets.x; m < dr.magnets.x + dr.magnets.y; m = m + 1u) {
        let mg = magnets[m];
        let size = mg.rot_x.w;
        let d = length(p - mg.center.xyz);
        var mode = vec4<u32>(MODE_NEAR, 1u, 1u, 1u);
        if (d >= NEAR_SWITCH * size) {
            mode = vec4<u32>(MODE_FAR, orders);
        }
        let f = magnet_field(mg, p, mode);
        a = a + vec4<f32>(f.b, f.jd.x);
        c = c + vec4<f32>(f.jo.x, f.jo.y, f.jd.y, f.jo.z);
    }
    return Sums2(a, c);
}


// The states of the output frames of a fused dispatch: frame j of the dispatch (after
// (j + 1) clock[2] of its steps) at [2 (j n_robots + slot)] (position) and the next entry
// (velocity), so that a run reads its frames back once per dispatch instead of once per frame.
@group(1) @binding(0) var<storage, read_write> frame_states: array<vec4<f32>>;

// The field at plane point q of design dr's tiling, from the private copies (na, nc) of the
// nodes of tile *held, which are first replaced by q's tile's when q has left it.
fn tile_field(na: ptr<function, array<vec4<f32>, 144>>,
              nc: ptr<function, array<vec4<f32>, 144>>, held: ptr<function, u32>,
              q: vec3<f32>, dr: Design) -> Sums {
    let n = dr.tiles.xyz;
    let scale = dr.tile_scale.xyz;
    let cell = tile_cell_in(q, scale, n);
    let tile = (cell.z * n.y + cell.y) * n.x + cell.x;
    if (tile != *held) {
        load_tile(na, nc, sp.node_first + dr.tiles.w + tile * TILE_NODES * TILE_NODES * TILE_LAYERS);
        *held = tile;
    }
    return interpolate_tile(na, nc, q, vec3<f32>(cell), scale);
}

// A fused tile kernel's start, called by every lane of the group before any lane leaves (a
// lane beyond the robots passes a robot's q): the private copies (na, nc) of the nodes of the
// tile the lane's subgroup copies (copy_group_tile, generated for the device by src/gpu/tile_copy.rs:
// with subgroups the subgroup's first lane's tile, read once by the subgroup; else the lane's
// own), and *held set to that tile where the lane's field point q starts in it; otherwise
// *held stays unset and tile_field copies the lane's own tile at the first step.
fn start_tiles(na: ptr<function, array<vec4<f32>, 144>>,
               nc: ptr<function, array<vec4<f32>, 144>>, held: ptr<function, u32>,
               lane: Lane, q: vec3<f32>, dr: Design) {
    let n = dr.tiles.xyz;
    let cell = tile_cell_in(q, dr.tile_scale.xyz, n);
    let tile = (cell.z * n.y + cell.y) * n.x + cell.x;
    let base = sp.node_first + dr.tiles.w + tile * TILE_NODES * TILE_NODES * TILE_LAYERS;
    if (copy_group_tile(na, nc, base, lane) == base) {
        *held = tile;
    }
}

// A fused dispatch's frame: after step k (of the dispatch) when k + 1 is a multiple of `every`
// (0: none), the state into frame_states.
fn record_frame(idx: u32, k: u32, every: u32, q: vec4<f32>, vel: vec4<f32>) {
    if (every > 0u && (k + 1u) % every == 0u) {
        let at = 2u * (((k + 1u) / every - 1u) * sp.n_robots + idx);
        frame_states[at] = q;
        frame_states[at + 1u] = vel;
    }
}

// A fused dispatch's end: the robot's state and field point back to memory.
fn store_robot(idx: u32, robot: u32, q: vec4<f32>, vel: vec4<f32>) {
    qpos[idx] = q;
    qvel[idx] = vel;
    points[idx] = vec4<f32>(plane_point(q.xyz), f32(robot));
}

// A fused kernel's robot at its dispatch's start, read once before the steps: read inside a
// step, its population's and design's records are two more gathers a step on llvmpipe.
struct FusedRobot {
    robot: u32,
    dr: Design,
    pop: Population,
    q: vec4<f32>,
    vel: vec4<f32>,
};

fn fused_robot(slot: u32) -> FusedRobot {
    let q = qpos[slot];
    return FusedRobot(u32(points[slot].w), design_of(slot), pops[u32(q.w)], q, qvel[slot]);
}

// Many steps in one dispatch (docs/gpu.md, "Many steps per dispatch"): each invocation keeps
// its robot's state in registers for clock[1] steps from step clock[0], its field evaluated
// directly from its design's magnets each step (direct_field, the batched kernel's field), and
// writes the state back once, and every clock[2] steps (0: never) into frame_states. The robots
// do not interact, so nothing else is needed between steps; clock_main then advances the
// clock. Bit for bit the steps of batch_field_main and step_main, one dispatch each.
@compute @workgroup_size(WORKGROUP)
fn multi_step_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let idx = (wg.x + wg.y * sp.groups_x) * WORKGROUP + li;
    if (idx >= sp.n_robots) {
        return;
    }
    let first = clock[0];
    let count = clock[1];
    let every = clock[2];
    let r = fused_robot(idx);
    var q = r.q;
    var vel = r.vel;
    var p = points[idx].xyz;
    for (var k = 0u; k < count; k = k + 1u) {
        let f = direct_field(r.dr, p);
        let s = advance_robot(r.pop, r.dr, r.robot, first + k, q, vel, f.a, f.c);
        q = s.q;
        vel = s.vel;
        p = plane_point(q.xyz);
        record_frame(idx, k, every, q, vel);
    }
    store_robot(idx, r.robot, q, vel);
}

// As multi_step_main, the field interpolated from the workspace tiles' node sums (which the
// host had the field kernels evaluate for the actuator's pose: they sit after the robots in
// `field`). Each invocation keeps a private copy of the nodes of the tile its robot is in and
// reloads it only when the robot enters another tile: on llvmpipe a node read per robot and
// step is a gather, a private copy read with constant indices is not (tile_apply_main reads a
// tile once per group for the same reason). The first copy is start_tiles'. The
// interpolation is tile_apply_main's (interpolate_tile), so where the per-step path interpolates a group's robots the steps are
// its steps bit for bit; it also interpolates groups spread over many tiles, which the
// per-step path evaluates directly. CPU twin: CpuSwarm::interpolated (src/swarm/run.rs).
@compute @workgroup_size(WORKGROUP)
fn multi_step_tiles_main(@builtin(workgroup_id) wg: vec3<u32>,
                         lane: Lane) {
    let idx = (wg.x + wg.y * sp.groups_x) * WORKGROUP + lane.index;
    if (lane_leaves(idx, lane)) {
        return;
    }
    // A lane beyond the robots that copy_group_tile needs takes the last robot's state through
    // start_tiles, then leaves. The tiling is the robot's design's (of a run of one: the run's).
    let r = fused_robot(min(idx, sp.n_robots - 1u));
    var q = r.q;
    var vel = r.vel;
    var na: array<vec4<f32>, 144>;
    var nc: array<vec4<f32>, 144>;
    var held = 0xffffffffu;
    start_tiles(&na, &nc, &held, lane, q.xyz, r.dr);
    if (idx >= sp.n_robots) {
        return;
    }
    let first = clock[0];
    let count = clock[1];
    let every = clock[2];
    for (var k = 0u; k < count; k = k + 1u) {
        let f = tile_field(&na, &nc, &held, q.xyz, r.dr);
        let s = advance_robot(r.pop, r.dr, r.robot, first + k, q, vel, f.a, f.c);
        q = s.q;
        vel = s.vel;
        record_frame(idx, k, every, q, vel);
    }
    store_robot(idx, r.robot, q, vel);
}

// Batched runs with tiles: the field at every design's tile nodes (points after node_first,
// w = the design), from that design's magnets: the closed form within NEAR_SWITCH sizes, else
// the dipole sum of the design's own far orders (the orders of its run alone,
// swarm::batch::far_orders), so that a design's nodes, and with them its robots, do not depend
// on the designs batched with it. Runtime orders cost gathers on llvmpipe, but the nodes are
// evaluated once per run. CPU twin: the f64 field at the nodes (CpuSwarm::interpolated).
@compute @workgroup_size(WORKGROUP)
fn batch_nodes_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>,
                    @builtin(local_invocation_index) li: u32) {
    let idx = sp.node_first + (wg.x + wg.y * nw.x) * WORKGROUP + li;
    if (idx >= sp.n_points) {
        return;
    }
    let p = points[idx];
    let dr = designs[u32(p.w)];
    let f = design_field(dr, p.xyz, dr.orders.xyz);
    field[2u * idx] = f.a;
    field[2u * idx + 1u] = f.c;
}

// The clock after a fused dispatch: clock[1] more steps done.
@compute @workgroup_size(1)
fn clock_main() {
    clock[0] = clock[0] + clock[1];
}
