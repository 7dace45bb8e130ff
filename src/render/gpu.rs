//! The wgpu offscreen renderer (render-to-texture, padded read-back).
//!
//! Per pile ([`Renderer::prepare`]) it uploads every distinct visual mesh once into one vertex
//! buffer (flat-shaded, three vertices per triangle) and every part's appearance into a storage
//! buffer; per frame it writes only the parts' poses and the view, draws each part as one
//! instance, and reads back two targets: colour (Rgba8Unorm), and eye-space depth as f32 bits
//! with the instance id (Rg32Uint: R32Float is not renderable and Depth32Float cannot be copied
//! on GL; one two-channel target instead of two is cheaper on a software driver). Targets,
//! buffers and the pipelines are reused across frames; they are rebuilt only when the region
//! size changes. A region render rasterises only the region, through a projection that maps the
//! region to the whole viewport.
//!
//! A large frame is two passes (a small region one: `PRE_PASS_MIN_PIXELS`). A depth pre-pass
//! (`vs_depth`, no fragment stage) leaves each pixel's nearest depth; the colour pass then shades
//! only fragments at exactly that depth, so a software rasteriser's early depth test skips the
//! shading of every hidden surface (in a 100-object pile most of them). The result is the single
//! less-than pass's in part order, bit for bit, ties included: there the first fragment drawn
//! wins, so the colour pass draws every triangle in reverse order (parts last to first, from a
//! triangle-reversed copy of the vertex buffer) and the last fragment to pass the equal test is
//! that same first one.
//!
//! Backends: Vulkan (a real GPU, or Mesa's llvmpipe software driver where there is none), GL as
//! a fallback.

use super::texture::{seed32, TABLE_COLOUR};
use super::{Frame, Renderer, SceneGeometry};
use crate::camera::{Camera, Region};
use crate::catalog::{Pattern, Texture, VisualMesh};
use crate::error::{Error, Result};
use bytemuck::{Pod, Zeroable};
use nalgebra::{Isometry3, Matrix4};
use std::collections::HashMap;
use std::sync::Arc;
use wgpu::util::DeviceExt;

const WORDS_PER_PART: usize = 12;
/// The smallest region drawn with the depth pre-pass. On llvmpipe with a 100-object pile
/// (`render_100_objects`) the pre-pass takes the full frame from 62.7 to 49.0 ms, breaks even
/// at 512 x 512 (19.6 against 20.1 ms) and costs a 224 block 4.3 -> 7.2 ms (its second pass of
/// every vertex outweighs the shading it saves), so only frames larger than 512 x 512 take it.
/// Either way gives the same pixels.
const PRE_PASS_MIN_PIXELS: u64 = 512 * 512 + 1;
const POSITION: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![0 => Float32x3];
const POSITION_NORMAL: [wgpu::VertexAttribute; 2] = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
const NEAR: f32 = 0.01;
const FAR: f32 = 10.0;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Vertex {
    position: [f32; 3],
    normal: [f32; 3],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct ViewUniform {
    clip_from_world: [[f32; 4]; 4],
    eye: [f32; 4],
    axis: [f32; 4],
}

struct Targets {
    width: u32,
    height: u32,
    colour: wgpu::Texture,
    /// Depth bits and instance id in one two-channel target: one target fewer to rasterise
    /// and copy on a software driver.
    depth_and_id: wgpu::Texture,
    zbuffer: wgpu::Texture,
    readback: wgpu::Buffer,
    padded_row: u32,
    padded_row2: u32,
}

struct Prepared {
    vertices: wgpu::Buffer,
    /// The same triangles in reverse order, for the colour pass: a part's range
    /// `first..first + count` is `total - first - count..total - first` here.
    reversed: wgpu::Buffer,
    total: u32,
    /// Per part: first vertex and vertex count; the last entry is the table.
    draws: Vec<(u32, u32)>,
    poses: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// The GPU renderer.
pub struct GpuRenderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter_name: String,
    depth_pipeline: wgpu::RenderPipeline,
    colour_pipeline: wgpu::RenderPipeline,
    one_pass_pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    view_buffer: wgpu::Buffer,
    prepared: Option<Prepared>,
    targets: Option<Targets>,
}

fn no_adapter(detail: impl std::fmt::Display) -> Error {
    Error::NoAdapter(detail.to_string())
}

impl GpuRenderer {
    /// Opens the best adapter (a real GPU first, then a software one).
    pub fn new() -> Result<Self> {
        pollster::block_on(Self::open())
    }

    async fn open() -> Result<Self> {
        // Vulkan first, GL only where Vulkan has no adapter: probing GL needs a display
        // server and prints complaints on headless machines. WGPU_BACKEND overrides both.
        let mut adapter = None;
        for backends in [wgpu::Backends::VULKAN, wgpu::Backends::GL] {
            let instance = wgpu::Instance::new(
                wgpu::InstanceDescriptor {
                    backends,
                    flags: wgpu::InstanceFlags::empty(),
                    ..wgpu::InstanceDescriptor::new_without_display_handle()
                }
                .with_env(),
            );
            for fallback in [false, true] {
                let options = wgpu::RequestAdapterOptions {
                    force_fallback_adapter: fallback,
                    ..Default::default()
                };
                if let Ok(a) = instance.request_adapter(&options).await {
                    adapter = Some(a);
                    break;
                }
            }
            if adapter.is_some() {
                break;
            }
        }
        let adapter = adapter.ok_or_else(|| no_adapter("no GPU adapter found"))?;
        let info = adapter.get_info();
        let adapter_name = format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type);
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("pmsgp"),
                required_features: wgpu::Features::empty(),
                required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
                ..Default::default()
            })
            .await
            .map_err(|e| no_adapter(format!("the adapter {adapter_name} refused a device: {e}")))?;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("pmsgp render"),
            source: wgpu::ShaderSource::Wgsl(include_str!("gpu.wgsl").into()),
        });
        let storage = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("pmsgp view"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                storage(1),
                storage(2),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("pmsgp"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let target = |format| {
            Some(wgpu::ColorTargetState {
                format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })
        };
        let depth = |write, compare| {
            Some(wgpu::DepthStencilState {
                format: wgpu::TextureFormat::Depth32Float,
                depth_write_enabled: Some(write),
                depth_compare: Some(compare),
                stencil: Default::default(),
                bias: Default::default(),
            })
        };
        let primitive = wgpu::PrimitiveState {
            cull_mode: None,
            ..Default::default()
        };
        // One vertex buffer for both passes; the pre-pass reads only the positions.
        let vertex_layout = |attributes| {
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Vertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes,
            })
        };
        let positions = [vertex_layout(&POSITION)];
        let positions_normals = [vertex_layout(&POSITION_NORMAL)];
        let depth_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("pmsgp depth"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_depth"),
                compilation_options: Default::default(),
                buffers: &positions,
            },
            primitive,
            depth_stencil: depth(true, wgpu::CompareFunction::Less),
            multisample: Default::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        // The colour pass: after the pre-pass, shading only the fragments at its depth; in one
        // pass (a small region), the less-than test writing depth.
        let colour = |label, write, compare| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&pipeline_layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &positions_normals,
                },
                primitive,
                depth_stencil: depth(write, compare),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &[
                        target(wgpu::TextureFormat::Rgba8Unorm),
                        target(wgpu::TextureFormat::Rg32Uint),
                    ],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let colour_pipeline = colour("pmsgp colour", false, wgpu::CompareFunction::Equal);
        let one_pass_pipeline = colour("pmsgp one pass", true, wgpu::CompareFunction::Less);
        let view_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pmsgp view"),
            size: std::mem::size_of::<ViewUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(GpuRenderer {
            device,
            queue,
            adapter_name,
            depth_pipeline,
            colour_pipeline,
            one_pass_pipeline,
            layout,
            view_buffer,
            prepared: None,
            targets: None,
        })
    }

    fn targets(&mut self, width: u32, height: u32) -> &Targets {
        if self
            .targets
            .as_ref()
            .is_none_or(|t| t.width != width || t.height != height)
        {
            let size = wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            };
            let texture = |format, label| {
                self.device.create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size,
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                    view_formats: &[],
                })
            };
            // Rows padded to the 256-byte copy alignment: colour (4 bytes a pixel), then depth and
            // id (8 bytes a pixel), one plane after the other.
            let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
            let padded_row = (width * 4).div_ceil(align) * align;
            let padded_row2 = (width * 8).div_ceil(align) * align;
            let readback = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("pmsgp readback"),
                size: (padded_row + padded_row2) as u64 * height as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.targets = Some(Targets {
                width,
                height,
                colour: texture(wgpu::TextureFormat::Rgba8Unorm, "colour"),
                depth_and_id: texture(wgpu::TextureFormat::Rg32Uint, "depth and id"),
                zbuffer: texture(wgpu::TextureFormat::Depth32Float, "zbuffer"),
                readback,
                padded_row,
                padded_row2,
            });
        }
        self.targets.as_ref().expect("targets were just created")
    }
}

/// Flat-shaded, non-indexed vertices of a mesh.
fn flat_vertices(mesh: &VisualMesh, out: &mut Vec<Vertex>) {
    for t in &mesh.indices {
        let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
        let n = (b - a).cross(&(c - a));
        let n = if n.norm() > 0.0 { n.normalize() } else { n };
        for p in [a, b, c] {
            out.push(Vertex {
                position: [p.x, p.y, p.z],
                normal: [n.x, n.y, n.z],
            });
        }
    }
}

fn pack(c: [u8; 3]) -> u32 {
    (c[0] as u32) << 16 | (c[1] as u32) << 8 | c[2] as u32
}

/// The 12 appearance words of a part (see gpu.wgsl).
fn part_words(id: u32, appearance: &crate::catalog::Appearance) -> [u32; WORDS_PER_PART] {
    let mut w = [0u32; WORDS_PER_PART];
    w[0] = id;
    w[5] = pack(appearance.color);
    if let Texture::Busy {
        pattern,
        palette,
        feature_size,
        seed,
    } = &appearance.texture
    {
        w[1] = match pattern {
            Pattern::Stripes => 1,
            Pattern::Checker => 2,
            Pattern::Blobs => 3,
            Pattern::Patches => 4,
        };
        let n = palette.len().min(6);
        w[2] = n as u32;
        w[3] = seed32(*seed);
        w[4] = feature_size.to_bits();
        for (k, c) in palette.iter().take(n).enumerate() {
            w[6 + k] = pack(*c);
        }
    }
    w
}

/// Clip-from-camera for the pinhole intrinsics restricted to `region` (OpenCV camera frame:
/// x right, y down, z forward), depth mapped to [0, 1] between NEAR and FAR.
fn clip_from_camera(camera: &Camera, region: &Region) -> Matrix4<f32> {
    let k = &camera.intrinsics;
    let (rw, rh) = (region.width as f32, region.height as f32);
    let (rx, ry) = (region.x as f32, region.y as f32);
    let a = FAR / (FAR - NEAR);
    Matrix4::new(
        2.0 * k.fx / rw,
        0.0,
        2.0 * (k.cx - rx) / rw - 1.0,
        0.0,
        0.0,
        -2.0 * k.fy / rh,
        1.0 - 2.0 * (k.cy - ry) / rh,
        0.0,
        0.0,
        0.0,
        a,
        -a * NEAR,
        0.0,
        0.0,
        1.0,
        0.0,
    )
}

impl Renderer for GpuRenderer {
    fn name(&self) -> &'static str {
        "gpu"
    }

    fn device(&self) -> String {
        self.adapter_name.clone()
    }

    fn prepare(&mut self, geometry: &SceneGeometry) -> Result<()> {
        let mut vertices = Vec::new();
        let mut placed: HashMap<*const VisualMesh, (u32, u32)> = HashMap::new();
        let mut draws = Vec::with_capacity(geometry.parts.len() + 1);
        let mut words: Vec<u32> = Vec::with_capacity((geometry.parts.len() + 1) * WORDS_PER_PART);
        for p in &geometry.parts {
            let key = Arc::as_ptr(&p.mesh);
            let draw = *placed.entry(key).or_insert_with(|| {
                let first = vertices.len() as u32;
                flat_vertices(&p.mesh, &mut vertices);
                (first, vertices.len() as u32 - first)
            });
            draws.push(draw);
            words.extend_from_slice(&part_words(p.object, &p.appearance));
        }
        // The table top: a quad at z = 0, drawn last with the identity pose and id 0.
        let [tx, ty] = geometry.table.map(|s| s / 2.0);
        let table = VisualMesh {
            vertices: vec![
                nalgebra::Point3::new(-tx, -ty, 0.0),
                nalgebra::Point3::new(tx, -ty, 0.0),
                nalgebra::Point3::new(tx, ty, 0.0),
                nalgebra::Point3::new(-tx, ty, 0.0),
            ],
            indices: vec![[0, 1, 2], [0, 2, 3]],
        };
        let first = vertices.len() as u32;
        flat_vertices(&table, &mut vertices);
        draws.push((first, 6));
        words.extend_from_slice(&part_words(
            0,
            &crate::catalog::Appearance {
                color: TABLE_COLOUR,
                texture: Texture::Plain,
            },
        ));

        let total = vertices.len() as u32;
        let reversed: Vec<Vertex> = vertices.chunks_exact(3).rev().flatten().copied().collect();
        let [vertices, reversed] =
            [(&vertices, "pmsgp vertices"), (&reversed, "pmsgp vertices reversed")].map(|(contents, label)| {
                self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents: bytemuck::cast_slice(contents),
                    usage: wgpu::BufferUsages::VERTEX,
                })
            });
        let parts = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("pmsgp parts"),
            contents: bytemuck::cast_slice(&words),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let poses = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pmsgp poses"),
            size: (draws.len() * 64) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("pmsgp"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.view_buffer.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: poses.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: parts.as_entire_binding(),
                },
            ],
        });
        self.prepared = Some(Prepared {
            vertices,
            reversed,
            total,
            draws,
            poses,
            bind_group,
        });
        Ok(())
    }

    fn render(&mut self, camera: &Camera, poses: &[Option<Isometry3<f32>>], region: Region) -> Result<Frame> {
        let n_parts = self.prepared.as_ref().map_or(0, |p| p.draws.len() - 1);
        if poses.len() != n_parts {
            return Err(Error::Internal(format!(
                "{} poses for {} parts (prepare first)",
                poses.len(),
                n_parts
            )));
        }
        self.targets(region.width, region.height);
        let (Some(prep), Some(t)) = (&self.prepared, &self.targets) else {
            return Err(Error::Internal("renderer not prepared".into()));
        };
        // Poses: parts whose body is gone are drawn nowhere (a zero matrix collapses them).
        let mut mats: Vec<[[f32; 4]; 4]> = poses
            .iter()
            .map(|p| p.map_or([[0.0; 4]; 4], |p| p.to_homogeneous().into()))
            .collect();
        mats.push(Matrix4::identity().into());
        self.queue.write_buffer(&prep.poses, 0, bytemuck::cast_slice(&mats));
        let clip = clip_from_camera(camera, &region) * camera.world_from_camera.inverse().to_homogeneous();
        let eye = camera.position();
        let axis = camera.axis();
        let uniform = ViewUniform {
            clip_from_world: clip.into(),
            eye: [eye.x, eye.y, eye.z, 1.0],
            axis: [axis.x, axis.y, axis.z, 0.0],
        };
        self.queue
            .write_buffer(&self.view_buffer, 0, bytemuck::bytes_of(&uniform));

        let views = [&t.colour, &t.depth_and_id].map(|tex| tex.create_view(&Default::default()));
        let zview = t.zbuffer.create_view(&Default::default());
        let mut encoder = self.device.create_command_encoder(&Default::default());
        // The parts drawn, in part order: a part whose body is gone is drawn nowhere.
        let drawn = || {
            prep.draws
                .iter()
                .enumerate()
                .filter(|&(k, _)| k >= poses.len() || poses[k].is_some())
                .map(|(k, &(first, count))| (k as u32, first, count))
        };
        let pre_pass = region.width as u64 * region.height as u64 >= PRE_PASS_MIN_PIXELS;
        let zbuffer = |load, store| {
            Some(wgpu::RenderPassDepthStencilAttachment {
                view: &zview,
                depth_ops: Some(wgpu::Operations { load, store }),
                stencil_ops: None,
            })
        };
        if pre_pass {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("pmsgp depth"),
                color_attachments: &[],
                depth_stencil_attachment: zbuffer(wgpu::LoadOp::Clear(1.0), wgpu::StoreOp::Store),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.depth_pipeline);
            pass.set_bind_group(0, &prep.bind_group, &[]);
            pass.set_vertex_buffer(0, prep.vertices.slice(..));
            for (k, first, count) in drawn() {
                pass.draw(first..first + count, k..k + 1);
            }
        }
        {
            let attach = |view, clear| {
                Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(clear),
                        store: wgpu::StoreOp::Store,
                    },
                })
            };
            let black = wgpu::Color {
                r: 0.0,
                g: 0.0,
                b: 0.0,
                a: 1.0,
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("pmsgp colour"),
                color_attachments: &[attach(&views[0], black), attach(&views[1], wgpu::Color::TRANSPARENT)],
                // After the pre-pass its depths are read, not written; in one pass it starts clear.
                depth_stencil_attachment: zbuffer(
                    if pre_pass {
                        wgpu::LoadOp::Load
                    } else {
                        wgpu::LoadOp::Clear(1.0)
                    },
                    wgpu::StoreOp::Discard,
                ),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &prep.bind_group, &[]);
            if pre_pass {
                pass.set_pipeline(&self.colour_pipeline);
                pass.set_vertex_buffer(0, prep.reversed.slice(..));
                for (k, first, count) in drawn().rev() {
                    let first = prep.total - first - count;
                    pass.draw(first..first + count, k..k + 1);
                }
            } else {
                pass.set_pipeline(&self.one_pass_pipeline);
                pass.set_vertex_buffer(0, prep.vertices.slice(..));
                for (k, first, count) in drawn() {
                    pass.draw(first..first + count, k..k + 1);
                }
            }
        }
        let plane = t.padded_row as u64 * t.height as u64;
        for (tex, offset, row) in [(&t.colour, 0, t.padded_row), (&t.depth_and_id, plane, t.padded_row2)] {
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: tex,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: &t.readback,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset,
                        bytes_per_row: Some(row),
                        rows_per_image: Some(t.height),
                    },
                },
                wgpu::Extent3d {
                    width: t.width,
                    height: t.height,
                    depth_or_array_layers: 1,
                },
            );
        }
        self.queue.submit([encoder.finish()]);
        let slice = t.readback.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Internal(format!("GPU poll: {e}")))?;
        // Unpacked row by row into vectors built by extension: no zeroing first. A full frame's
        // unpacking is mostly the first touch of its 10 MB (the binary keeps freed memory for
        // it: bin/pmsgp `tune_allocator`).
        let (w, h) = (t.width as usize, t.height as usize);
        let mut frame = Frame {
            region,
            rgb: Vec::with_capacity(w * h),
            depth: Vec::with_capacity(w * h),
            ids: Vec::with_capacity(w * h),
        };
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| Error::Internal(format!("GPU read-back: {e}")))?;
            for row in 0..h {
                let c0 = row * t.padded_row as usize;
                let d0 = plane as usize + row * t.padded_row2 as usize;
                let colour = &data[c0..c0 + 4 * w];
                let depth_id: &[u32] = bytemuck::cast_slice(&data[d0..d0 + 8 * w]);
                frame.rgb.extend(colour.chunks_exact(4).map(|c| [c[0], c[1], c[2]]));
                frame
                    .depth
                    .extend(depth_id.chunks_exact(2).map(|p| f32::from_bits(p[0])));
                frame.ids.extend(depth_id.chunks_exact(2).map(|p| p[1]));
            }
        }
        t.readback.unmap();
        Ok(frame)
    }
}
