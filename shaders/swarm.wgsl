// Swarm kernels: per step, (1) `reset_main` clears the indirect dispatch arguments and advances
// the step clock, (2) `plan_main` chooses per group of 64 robots and per magnet the field mode
// (near closed form, far dipole sum or mixed, with Gauss-Legendre orders) and appends the group
// to that list, (3) the field kernel (field.wgsl) runs once per magnet and mode through
// dispatch_workgroups_indirect, (4) `step_main` turns the summed B and Jacobian into a force
// and advances every robot by one step of eq. 20. Nothing goes back to the host between steps.
// Prepended at load time by cuboid.wgsl (Magnet, ln_f32, NEAR_SWITCH; src/gpu/shaders.rs).
// CPU twins: plan_for_ball (src/physics/far_field.rs) and step_robot (src/swarm/step.rs).
// Driver: src/gpu/swarm.rs.

// keep in sync with SwarmParams in src/gpu/layout.rs
struct SwarmParams {
    origin: vec4<f32>,   // workspace plane origin, actuator frame, m
    eu: vec4<f32>,       // in-plane axes and normal (unit)
    ev: vec4<f32>,
    en: vec4<f32>,
    cp: vec4<f32>,       // convergence point in plane coordinates (u, v, w); w = tolerance, m
    bound: vec4<f32>,    // x: half size u or radius, y: half size v, z: friction mu, w: half gap
    n_robots: u32,
    n_obstacles: u32,
    n_magnets: u32,
    flags: u32,          // bit 0 slab, 1 circle, 2 overdamped, 3 brownian, 4 has cp
    seed_lo: u32,
    seed_hi: u32,
    groups_x: u32,
    list_stride: u32,    // items per work list
    dt: f32,
    n_lists: u32,        // work lists in all (near, mixed and far classes of every magnet)
    items_per_group: u32,// items per workgroup of the field pipelines; lists are padded to it
    dummy_group: u32,    // a group index beyond the last robot, for padding items
};

// keep in sync with GpuPopulation in src/gpu/layout.rs
struct Population {
    moment: vec4<f32>,   // fixed moment, A m^2 (model 1); w = model (0, 1, 2)
    weight: vec4<f32>,   // gravity + buoyancy, N; w = radius, m
    mag: vec4<f32>,      // volume m^3, ms A/m, chi_eff/mu0, inv_gamma m/(N s)
    motion: vec4<f32>,   // decay e, relax tau (1 - e) s, sigma_v m/s, noise_a m
    noise: vec4<f32>,    // noise_b m; yzw unused
};

// Relative contact margin at posts (POST_MARGIN in src/swarm/step.rs).
const POST_MARGIN: f32 = 4e-6;

@group(0) @binding(0) var<uniform> sp: SwarmParams;
@group(0) @binding(1) var<storage, read> magnets: array<Magnet>;
@group(0) @binding(2) var<storage, read_write> clock: array<u32>;      // [0] = steps started
// Per work list, dispatch arguments: x = items (atomic, during the plan), then workgroups
// (after finalize_main); y = z = 1.
@group(0) @binding(3) var<storage, read_write> args: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> items: array<vec4<u32>>;
@group(0) @binding(5) var<storage, read_write> points: array<vec4<f32>>;  // actuator frame; w = robot index
@group(0) @binding(6) var<storage, read_write> qpos: array<vec4<f32>>;    // (u, v, w, population)
@group(0) @binding(7) var<storage, read_write> qvel: array<vec4<f32>>;    // (du, dv, dw, t_enter)
@group(0) @binding(8) var<storage, read_write> field: array<vec4<f32>>;   // field.wgsl's sums
@group(0) @binding(9) var<storage, read> pops: array<Population>;
@group(0) @binding(10) var<storage, read> posts: array<vec4<f32>>;        // (u, v, radius, 0)
// Work lists: [m] = (near list, mixed list, first far class, far classes) of magnet m; then
// far classes [n_magnets + c] = (nx, ny, nz, list), each magnet's in ascending cost. A far
// group goes to the first class of its magnet whose orders all reach the ones it needs.
@group(0) @binding(11) var<storage, read> lists: array<vec4<u32>>;

@compute @workgroup_size(64)
fn reset_main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i < sp.n_lists) {
        atomicStore(&args[3u * i], 0u);
        atomicStore(&args[3u * i + 1u], 1u);
        atomicStore(&args[3u * i + 2u], 1u);
    }
    if (i == 0u) {
        clock[0] = clock[0] + 1u;
    }
}

// Relative truncation error estimate of an n-point Gauss-Legendre rule (far_field.rs).
fn gl_estimate(n: u32, ratio: f32) -> f32 {
    var c = array<f32, 6>(2.0, 1.333, 0.643, 0.258, 0.0974, 0.0323);
    var p = 1.0;
    for (var k = 0u; k < n; k = k + 1u) {
        p = p * ratio * ratio;
    }
    return c[n - 1u] * (2.0 * f32(n) + 3.0) / 3.0 * p;
}

fn gl_order(half: f32, distance: f32) -> u32 {
    let ratio = half / distance;
    for (var n = 1u; n < 6u; n = n + 1u) {
        if (gl_estimate(n, ratio) <= 1e-5) {
            return n;
        }
    }
    return 6u;
}

@compute @workgroup_size(64)
fn plan_main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let g = gid.x + gid.y * nw.x * 64u;
    let first = g * 64u;
    if (first >= sp.n_robots) {
        return;
    }
    let last = min(first + 64u, sp.n_robots);
    var lo = points[first].xyz;
    var hi = lo;
    for (var i = first + 1u; i < last; i = i + 1u) {
        let p = points[i].xyz;
        lo = min(lo, p);
        hi = max(hi, p);
    }
    let centre = 0.5 * (lo + hi);
    // Margin for float32 rounding here and in the per-point test.
    let radius = 0.5 * length(hi - lo) * (1.0 + 1e-5) + 1e-6 * length(centre);
    for (var m = 0u; m < sp.n_magnets; m = m + 1u) {
        let mg = magnets[m];
        let size = mg.rot_x.w;
        let sw = NEAR_SWITCH * size;
        let d = length(centre - mg.center.xyz);
        var mode = 2u;
        var dist = sw;
        if (d + radius < sw) {
            mode = 0u;
        } else if (d - radius > sw) {
            mode = 1u;
            dist = d - radius;
        }
        let head = lists[m];
        var list = select(head.y, head.x, mode == 0u);
        if (mode == 1u) {
            let h = mg.half.xyz * size;
            let need = vec3<u32>(gl_order(h.x, dist), gl_order(h.y, dist), gl_order(h.z, dist));
            // The last class (the orders at the switch) reaches every need beyond it.
            list = lists[sp.n_magnets + head.z + head.w - 1u].w;
            for (var c = 0u; c < head.w; c = c + 1u) {
                let cls = lists[sp.n_magnets + head.z + c];
                if (all(cls.xyz >= need)) {
                    list = cls.w;
                    break;
                }
            }
        }
        let slot = atomicAdd(&args[3u * list], 1u);
        items[list * sp.list_stride + slot] = vec4<u32>(g, 1u, 1u, 1u);
    }
}

// Pads every list to a whole number of workgroups with items of a group beyond the last
// robot (their points are skipped) and turns the item count into the workgroup count.
@compute @workgroup_size(64)
fn finalize_main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let l = gid.x;
    if (l >= sp.n_lists) {
        return;
    }
    let count = atomicLoad(&args[3u * l]);
    let k = sp.items_per_group;
    let groups = (count + k - 1u) / k;
    for (var i = count; i < groups * k; i = i + 1u) {
        items[l * sp.list_stride + i] = vec4<u32>(sp.dummy_group, 1u, 1u, 1u);
    }
    atomicStore(&args[3u * l], groups);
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
    if (model == 1u) {
        return pop.moment.xyz / pop.mag.x;
    }
    if (model == 2u) {
        let lin = pop.mag.z * b;
        let ml = length(lin);
        return select(lin, lin * (pop.mag.y / ml), ml > pop.mag.y);
    }
    return select(vec3<f32>(0.0), b * (pop.mag.y / mag), mag > 0.0);
}

@compute @workgroup_size(64)
fn step_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let idx = (wg.x + wg.y * sp.groups_x) * 64u + li;
    if (idx >= sp.n_robots) {
        return;
    }
    let step = clock[0] - 1u;
    let fa = field[2u * idx];
    let fc = field[2u * idx + 1u];
    field[2u * idx] = vec4<f32>(0.0);
    field[2u * idx + 1u] = vec4<f32>(0.0);
    let b = fa.xyz;
    let jac = mat3x3<f32>(
        vec3<f32>(fa.w, fc.x, fc.y),
        vec3<f32>(fc.x, fc.z, fc.w),
        vec3<f32>(fc.y, fc.w, -(fa.w + fc.z)),
    );
    var q = qpos[idx];
    var vel = qvel[idx];
    let robot = u32(points[idx].w); // the robot's own index: its noise does not depend on the slot
    let pop = pops[u32(q.w)];
    let r = pop.weight.w;
    let f = pop.mag.x * (jac * magnetization(pop, b)) + pop.weight.xyz;
    var fq = vec3<f32>(dot(f, sp.eu.xyz), dot(f, sp.ev.xyz), dot(f, sp.en.xyz));
    let slab = (sp.flags & 1u) != 0u;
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
    let overdamped = (sp.flags & 4u) != 0u;
    var nq: vec3<f32>;
    var nv: vec3<f32>;
    if (overdamped) {
        nq = q.xyz + vt * h;
        nv = vt;
    } else {
        nq = q.xyz + vt * h + (vel.xyz - vt) * pop.motion.y;
        nv = vt + (vel.xyz - vt) * pop.motion.x;
    }
    if ((sp.flags & 8u) != 0u) {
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
    // Posts: the first contact along the move, sliding along the post; then a push-out pass.
    var start = q.xy;
    var p1 = nq.xy;
    var v2 = nv.xy;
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
    // Boundary.
    if ((sp.flags & 2u) != 0u) {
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
        let m = sp.bound.xy - vec2<f32>(r);
        if (p1.x > m.x) {
            p1.x = m.x;
            v2.x = min(v2.x, 0.0);
        } else if (p1.x < -m.x) {
            p1.x = -m.x;
            v2.x = max(v2.x, 0.0);
        }
        if (p1.y > m.y) {
            p1.y = m.y;
            v2.y = min(v2.y, 0.0);
        } else if (p1.y < -m.y) {
            p1.y = -m.y;
            v2.y = max(v2.y, 0.0);
        }
    }
    // Still overlapping a post (an unsettled notch, or a post at the boundary): stay where
    // it was, at rest; the previous position was valid.
    var stuck = false;
    for (var k = 0u; k < sp.n_obstacles; k = k + 1u) {
        let o = posts[k];
        let rr = (o.z + r) * (1.0 - POST_MARGIN);
        let rel = p1 - o.xy;
        stuck = stuck || dot(rel, rel) < rr * rr;
    }
    if (stuck) {
        p1 = q.xy;
        v2 = vec2<f32>(0.0);
    }
    let fq_new = vec3<f32>(p1, nq.z);
    let t_new = f32(step + 1u) * h;
    var t_enter = vel.w;
    let inside = (sp.flags & 16u) != 0u && length(fq_new - sp.cp.xyz) < sp.cp.w;
    if (!inside) {
        t_enter = -1.0;
    } else if (t_enter < 0.0) {
        t_enter = t_new;
    }
    qpos[idx] = vec4<f32>(fq_new, q.w);
    qvel[idx] = vec4<f32>(v2, nv.z, t_enter);
    let p = sp.origin.xyz + sp.eu.xyz * fq_new.x + sp.ev.xyz * fq_new.y + sp.en.xyz * fq_new.z;
    points[idx] = vec4<f32>(p, f32(robot));
}
