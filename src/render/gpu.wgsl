// The offscreen renderer's shader: transforms parts by their poses, projects with the camera's
// pinhole intrinsics restricted to the rendered region, and writes colour, and eye-space depth
// (as the bits of an f32: R32Float is not renderable on GL) with the instance id in an Rg32Uint
// target.
// The busy-print functions mirror render/texture.rs.

struct View {
    // Clip from world, for this region of the image.
    clip_from_world: mat4x4<f32>,
    // Camera position (xyz) and optical axis (xyz) in the world.
    eye: vec4<f32>,
    axis: vec4<f32>,
};

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<storage, read> poses: array<mat4x4<f32>>;
// Per part, 12 words: id, pattern (0 plain, 1 stripes, 2 checker, 3 blobs, 4 patches),
// palette length, seed, feature size (f32 bits), base colour, six palette colours (0xRRGGBB).
@group(0) @binding(2) var<storage, read> parts: array<u32>;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

// Per-part constants travel as flat varyings, read once per vertex rather than once per
// fragment: on a software rasteriser, storage reads per fragment cost a third of the frame.
struct VertexOut {
    // Invariant: the depth pre-pass (vs_depth) must give these bits, or the colour pass's
    // depth-equal test would drop the fragment.
    @invariant @builtin(position) clip: vec4<f32>,
    @location(0) local: vec3<f32>,
    // Eye-space depth and the headlight factor: affine in the position, so interpolating them
    // from the vertices is exact for depth and close for shading, and spares per-fragment work.
    @location(1) depth: f32,
    @location(2) light: f32,
    @location(3) @interpolate(flat) part: u32,
    // id, pattern, palette length, seed
    @location(4) @interpolate(flat) words: vec4<u32>,
    // feature size bits, base colour
    @location(5) @interpolate(flat) look: vec2<u32>,
};

@vertex
fn vs_main(v: VertexIn, @builtin(instance_index) part: u32) -> VertexOut {
    let m = poses[part];
    let world = m * vec4<f32>(v.position, 1.0);
    var out: VertexOut;
    out.clip = view.clip_from_world * world;
    out.local = v.position;
    out.depth = dot(world.xyz - view.eye.xyz, view.axis.xyz);
    let normal = normalize((m * vec4<f32>(v.normal, 0.0)).xyz);
    let cos_v = abs(dot(normal, normalize(view.eye.xyz - world.xyz)));
    out.light = 0.35 + 0.65 * clamp(cos_v, 0.0, 1.0);
    out.part = part;
    let base = part * 12u;
    out.words = vec4<u32>(parts[base], parts[base + 1u], parts[base + 2u], parts[base + 3u]);
    out.look = vec2<u32>(parts[base + 4u], parts[base + 5u]);
    return out;
}

struct DepthOut {
    @invariant @builtin(position) clip: vec4<f32>,
};

// The depth pre-pass: the position alone, by vs_main's arithmetic, so that the colour pass
// shades only the fragments that end up seen.
@vertex
fn vs_depth(@location(0) position: vec3<f32>, @builtin(instance_index) part: u32) -> DepthOut {
    let world = poses[part] * vec4<f32>(position, 1.0);
    var out: DepthOut;
    out.clip = view.clip_from_world * world;
    return out;
}

struct FragmentOut {
    @location(0) colour: vec4<f32>,
    // x: eye-space depth as f32 bits, y: instance id.
    @location(1) depth_id: vec2<u32>,
};

fn hash32(x0: u32) -> u32 {
    var x = x0;
    x = x ^ (x >> 16u);
    x = x * 0x7feb352du;
    x = x ^ (x >> 15u);
    x = x * 0x846ca68bu;
    x = x ^ (x >> 16u);
    return x;
}

fn hash_cell(c: vec3<i32>, seed: u32) -> u32 {
    var h = hash32(seed);
    h = hash32(h ^ bitcast<u32>(c.x));
    h = hash32(h ^ bitcast<u32>(c.y));
    h = hash32(h ^ bitcast<u32>(c.z));
    return h;
}

fn rem_euclid(a: i32, n: i32) -> i32 {
    let r = a % n;
    return select(r, r + n, r < 0);
}

fn palette_index(pattern: u32, p: vec3<f32>, feature: f32, n: u32, seed: u32) -> u32 {
    let cell = vec3<i32>(floor(p / feature));
    if pattern == 1u {
        let a = f32(hash32(seed) % 360u) * 3.14159265 / 180.0;
        let t = (p.x * cos(a) + p.y * sin(a) + 0.5 * p.z) / feature;
        return u32(rem_euclid(i32(floor(t)), i32(n)));
    }
    if pattern == 2u {
        return u32(rem_euclid(cell.x + cell.y + cell.z, i32(n)));
    }
    if pattern == 3u {
        return hash_cell(cell, seed) % n;
    }
    let coarse = hash_cell(vec3<i32>(floor(p / (2.5 * feature))), seed);
    let fine = i32(floor(p.x / feature));
    return (coarse + bitcast<u32>(fine)) % n;
}

fn unpack(c: u32) -> vec3<f32> {
    return vec3<f32>(f32((c >> 16u) & 255u), f32((c >> 8u) & 255u), f32(c & 255u));
}

@fragment
fn fs_main(in: VertexOut) -> FragmentOut {
    let pattern = in.words.y;
    var colour = unpack(in.look.y);
    if pattern != 0u {
        let k = palette_index(pattern, in.local, bitcast<f32>(in.look.x), in.words.z, in.words.w);
        colour = unpack(parts[in.part * 12u + 6u + k]);
    }
    var out: FragmentOut;
    out.colour = vec4<f32>(round(colour * in.light) / 255.0, 1.0);
    out.depth_id = vec2<u32>(bitcast<u32>(in.depth), in.words.x);
    return out;
}
