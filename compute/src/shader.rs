//! Light shaders written by a studio (issue 16, docs/light-shaders.md): a GLSL file that declares
//! its parameters in `#pragma relit param` lines and defines `vec3 light(Surface s, LightFrame f)`,
//! compiled at run time into a compute kernel over the lighting cache (the library around it:
//! `compute/kernels/relit_shader.glsl`).
//!
//! - [`ShaderDecl::parse`] reads the declarations (refusals name the file and line);
//! - [`ShaderDecl::source`] is the compute shader to compile (the library, the parameter block,
//!   then the file itself under its own name, so glslang's messages point into it);
//! - [`ShaderKernel`] is the compiled kernel and [`ShaderKernel::render`] one light's
//!   contribution into a buffer, as a built-in light's kernel writes it;
//! - [`ShaderDecl::values`] checks parameter values by name (type, range, NaN) and lays them out
//!   for the kernel.

use std::collections::BTreeMap;
use std::fmt;
use std::sync::Arc;

use crate::buffer::Buffer;
use crate::context::Context;
use crate::dispatch::Dispatch;
use crate::error::{Error, Result};
use crate::kernel::Kernel;
use crate::light::gpu::{self, GpuCache, LightSpec};
use crate::light::model::Image;
use crate::light::params::{LightPush, FLAG_FRAGMENTS, FLAG_SHADOW_MASK};
use crate::light::Light;
use crate::pipeline::Pipeline;
use crate::spirv::Spirv;

/// Most parameters a shader declares (each takes one vec4 of the kernel's uniform block).
pub const MAX_PARAMS: usize = 64;

/// A shader kernel's bindings are the light kernel's (relit_shader.glsl): the cache (0-6), the
/// shadow mask (10), the status word (11, a built-in light's cookie), the output (13), the fused
/// edit path's cold sum, frame and pixels (14-16), the slot links (17); then the parameter block
/// (uniform, 32, a batch's uniform buffer in light.comp).
const STORAGE_BUFFERS: u32 = gpu::STORAGE_BINDINGS as u32;

/// Most loop iterations one invocation of a shader kernel runs, all its loops together
/// (relit_shader.glsl `relit_iterations`): past it every loop is left and the render fails with
/// [`Error::ShaderLoopLimit`]. 2^16: a ring light's 64 samples over a pixel's fragments use a
/// few hundred.
pub const LOOP_LIMIT: u32 = 1 << 16;

/// The variable the loops count in (relit_shader.glsl).
pub const LOOP_COUNTER: &str = "relit_iterations";

/// A parameter's type as a shader declares it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamType {
    Float,
    Vec3,
    /// A vec3 a user interface shows as a colour.
    Colour,
    Int,
    Bool,
    /// An RGB image the shader samples with `texture_rgb(params.NAME, uv)`; its default is a
    /// constant colour, its value an image file.
    Texture,
}

impl ParamType {
    fn parse(word: &str) -> Option<ParamType> {
        Some(match word {
            "float" => ParamType::Float,
            "vec3" => ParamType::Vec3,
            "colour" | "color" => ParamType::Colour,
            "int" => ParamType::Int,
            "bool" => ParamType::Bool,
            "texture" => ParamType::Texture,
            _ => return None,
        })
    }

    /// The name a declaration uses.
    pub fn name(self) -> &'static str {
        match self {
            ParamType::Float => "float",
            ParamType::Vec3 => "vec3",
            ParamType::Colour => "colour",
            ParamType::Int => "int",
            ParamType::Bool => "bool",
            ParamType::Texture => "texture",
        }
    }

    fn glsl(self) -> &'static str {
        match self {
            ParamType::Float => "float",
            ParamType::Vec3 | ParamType::Colour => "vec3",
            ParamType::Int => "int",
            ParamType::Bool => "bool",
            ParamType::Texture => "RelitTexture",
        }
    }
}

/// A parameter's value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamValue {
    Float(f32),
    Vec3([f32; 3]),
    Int(i32),
    Bool(bool),
}

impl ParamValue {
    fn slot(self) -> [f32; 4] {
        match self {
            ParamValue::Float(v) => [v, 0.0, 0.0, 0.0],
            ParamValue::Vec3([x, y, z]) => [x, y, z, 0.0],
            ParamValue::Int(i) => [f32::from_bits(i as u32), 0.0, 0.0, 0.0],
            ParamValue::Bool(b) => [f32::from_bits(u32::from(b)), 0.0, 0.0, 0.0],
        }
    }

    fn numbers(self) -> Vec<f64> {
        match self {
            ParamValue::Float(v) => vec![f64::from(v)],
            ParamValue::Vec3(v) => v.iter().map(|&x| f64::from(x)).collect(),
            ParamValue::Int(i) => vec![f64::from(i)],
            ParamValue::Bool(_) => Vec::new(),
        }
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::Float(v) => write!(f, "{v}"),
            ParamValue::Vec3([x, y, z]) => write!(f, "({x}, {y}, {z})"),
            ParamValue::Int(i) => write!(f, "{i}"),
            ParamValue::Bool(b) => write!(f, "{b}"),
        }
    }
}

/// One declared parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub name: String,
    pub kind: ParamType,
    pub default: ParamValue,
    /// Inclusive; for a vec3 or colour, of each component.
    pub range: Option<(f64, f64)>,
    /// Where a user interface files it.
    pub group: Option<String>,
    /// 1-based line of its declaration.
    pub line: usize,
}

/// A refusal of a shader file: where and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ShaderError {
    pub file: String,
    pub line: usize,
    pub message: String,
}

impl fmt::Display for ShaderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.file, self.line, self.message)
    }
}

/// A light shader's declarations and text.
#[derive(Clone, Debug, PartialEq)]
pub struct ShaderDecl {
    /// The file as the user named it (messages use it).
    pub file: String,
    pub params: Vec<Param>,
    text: String,
}

/// Words GLSL or the library own, which a parameter may not be called.
const RESERVED: &[&str] = &["params", "light", "main", "s", "f", "Surface", "LightFrame", "Params"];

impl ShaderDecl {
    /// Reads `text`'s `#pragma relit param TYPE NAME = DEFAULT [range(MIN, MAX)] [group("G")]`
    /// lines. TYPE: float, vec3, colour, int or bool; a vec3 or colour default is `(x, y, z)`.
    /// The file must not have a `#version` line (the library's comes first).
    pub fn parse(file: &str, text: &str) -> std::result::Result<ShaderDecl, ShaderError> {
        let err = |line: usize, message: String| ShaderError { file: file.to_string(), line, message };
        let mut params: Vec<Param> = Vec::new();
        for (k, raw) in text.lines().enumerate() {
            let line = k + 1;
            let t = raw.trim_start();
            if t.starts_with("#version") {
                return Err(err(line, "a light shader has no #version line: relit's library gives the kernel its own".into()));
            }
            let Some(rest) = t.strip_prefix("#pragma").map(str::trim_start) else { continue };
            let Some(rest) = rest.strip_prefix("relit").filter(|r| r.is_empty() || r.starts_with(char::is_whitespace)) else {
                continue;
            };
            let rest = rest.trim();
            let Some(decl) = rest.strip_prefix("param").filter(|r| r.starts_with(char::is_whitespace)) else {
                return Err(err(line, format!("unknown relit pragma {:?}: expected `#pragma relit param TYPE NAME = DEFAULT`", rest)));
            };
            let p = parse_param(decl.trim(), line).map_err(|m| err(line, m))?;
            if let Some(first) = params.iter().find(|q| q.name == p.name) {
                return Err(err(line, format!("parameter {} is declared twice (first on line {})", p.name, first.line)));
            }
            params.push(p);
            if params.len() > MAX_PARAMS {
                return Err(err(line, format!("more than {MAX_PARAMS} parameters")));
            }
        }
        if !text.contains("light(") {
            return Err(err(1, "no `vec3 light(Surface s, LightFrame f)` function".into()));
        }
        Ok(ShaderDecl { file: file.to_string(), params, text: text.to_string() })
    }

    /// The compute shader to compile: the library, the parameters as `params.NAME`, then the file
    /// (its lines numbered as in the file, under its name).
    pub fn source(&self) -> String {
        let mut s = String::new();
        s.push_str("#version 450\n#extension GL_GOOGLE_include_directive : require\n");
        s.push_str("#extension GL_GOOGLE_cpp_style_line_directive : require\n");
        s.push_str(&format!("#define RELIT_PARAM_SLOTS {}\n#define RELIT_LOOP_LIMIT {LOOP_LIMIT}\n", self.params.len().max(1)));
        s.push_str("#include \"relit_shader.glsl\"\n");
        s.push_str("struct Params {\n");
        if self.params.is_empty() {
            s.push_str("    float unused_;\n");
        }
        for p in &self.params {
            s.push_str(&format!("    {} {};\n", p.kind.glsl(), p.name));
        }
        s.push_str("};\nParams params;\nvoid relit_load_params() {\n    params = Params(");
        let fields: Vec<String> = if self.params.is_empty() {
            vec!["0.0".into()]
        } else {
            self.params
                .iter()
                .enumerate()
                .map(|(k, p)| match p.kind {
                    ParamType::Float => format!("relit_p[{k}].x"),
                    ParamType::Vec3 | ParamType::Colour => format!("relit_p[{k}].xyz"),
                    ParamType::Int => format!("floatBitsToInt(relit_p[{k}].x)"),
                    ParamType::Bool => format!("floatBitsToUint(relit_p[{k}].x) != 0u"),
                    ParamType::Texture => format!(
                        "RelitTexture(floatBitsToUint(relit_p[{k}].x), floatBitsToUint(relit_p[{k}].y), floatBitsToUint(relit_p[{k}].z))"
                    ),
                })
                .collect()
        };
        s.push_str(&fields.join(", "));
        s.push_str(");\n}\n");
        s.push_str(&format!("#line 1 \"{}\"\n", self.file.replace(['"', '\\', '\n'], "_")));
        s.push_str(&self.text);
        s.push('\n');
        s
    }

    /// The kernel's parameter block for `given` values by name (the others at their
    /// defaults, textures their default colour), each checked by [`ShaderDecl::check`].
    pub fn values(&self, given: &BTreeMap<String, ParamValue>) -> std::result::Result<Vec<[f32; 4]>, String> {
        self.block(given, &BTreeMap::new())
    }

    /// The parameter block: `given` values as [`ShaderDecl::values`] takes them, and where each
    /// texture lies in [`ShaderDecl::texels`] of `textures` (images by texture parameter, checked
    /// by [`ShaderDecl::check_texture`]).
    pub fn block(
        &self,
        given: &BTreeMap<String, ParamValue>,
        textures: &BTreeMap<String, Arc<Image>>,
    ) -> std::result::Result<Vec<[f32; 4]>, String> {
        for (name, &v) in given {
            self.check(name, v)?;
        }
        for (name, image) in textures {
            self.check_texture(name, image)?;
        }
        let mut slots = Vec::with_capacity(self.params.len().max(1));
        let mut offset = 0u32;
        for p in &self.params {
            if p.kind == ParamType::Texture {
                let (w, h) = textures.get(&p.name).map_or((1, 1), |image| (image.width, image.height));
                slots.push([f32::from_bits(offset), f32::from_bits(w), f32::from_bits(h), 0.0]);
                offset += w * h;
                continue;
            }
            let v = match given.get(&p.name) {
                Some(&v) => self.check(&p.name, v)?,
                None => p.default,
            };
            slots.push(v.slot());
        }
        if slots.is_empty() {
            slots.push([0.0; 4]);
        }
        Ok(slots)
    }

    /// The texels of the texture parameters (RGBA, each texture's rows top to bottom, one texture
    /// after the other in declaration order; at least one texel): `textures`' images, and 1x1 of
    /// its default colour for a texture not given.
    pub fn texels(&self, textures: &BTreeMap<String, Arc<Image>>) -> Vec<[f32; 4]> {
        let mut texels: Vec<[f32; 4]> = Vec::new();
        for p in self.params.iter().filter(|p| p.kind == ParamType::Texture) {
            match (textures.get(&p.name), p.default) {
                (Some(image), _) => texels.extend(image.rgb.chunks_exact(3).map(|c| [c[0], c[1], c[2], 0.0])),
                (None, ParamValue::Vec3([r, g, b])) => texels.push([r, g, b, 0.0]),
                (None, _) => texels.push([1.0, 1.0, 1.0, 0.0]),
            }
        }
        if texels.is_empty() {
            texels.push([0.0; 4]);
        }
        texels
    }

    /// Texture parameter `name` given `image`: declared as a texture, and the image whole
    /// (width * height RGB values, at least one pixel, all finite).
    pub fn check_texture(&self, name: &str, image: &Image) -> std::result::Result<(), String> {
        let p = self.named(name)?;
        if p.kind != ParamType::Texture {
            return Err(format!("{}: parameter {name} is a {}, not an image (\"{}\")", self.file, p.kind.name(), image.source));
        }
        let texels = image.width as usize * image.height as usize;
        if texels == 0 || image.rgb.len() != 3 * texels {
            return Err(format!(
                "{}: parameter {name}: image \"{}\" is {}x{} with {} values (expected width * height * 3 > 0)",
                self.file,
                image.source,
                image.width,
                image.height,
                image.rgb.len()
            ));
        }
        if let Some(k) = image.rgb.iter().position(|v| !v.is_finite()) {
            return Err(format!("{}: parameter {name}: image \"{}\": value {k} is not finite", self.file, image.source));
        }
        Ok(())
    }

    /// [`ShaderDecl::param`], or a refusal that lists the declared names.
    fn named(&self, name: &str) -> std::result::Result<&Param, String> {
        self.param(name).ok_or_else(|| {
            let known: Vec<&str> = self.params.iter().map(|p| p.name.as_str()).collect();
            let known = if known.is_empty() { "none".to_string() } else { known.join(", ") };
            format!("{}: no parameter {name:?} (it has: {known})", self.file)
        })
    }

    /// Parameter `name` set to `v`: the name must be declared, the value of the declared type
    /// (an int is taken where a float is declared, and becomes a float), finite and within the
    /// declared range. Refusals name the file and the parameter; an unknown name lists the
    /// declared ones.
    pub fn check(&self, name: &str, v: ParamValue) -> std::result::Result<ParamValue, String> {
        let p = self.named(name)?;
        let name = format!("{}: parameter {}", self.file, p.name);
        let v = match (p.kind, v) {
            (ParamType::Texture, _) => return Err(format!("{name} is a texture: give it an image file (PNG or EXR), not {v}")),
            (ParamType::Float, ParamValue::Float(_)) | (ParamType::Int, ParamValue::Int(_)) | (ParamType::Bool, ParamValue::Bool(_)) => v,
            (ParamType::Vec3 | ParamType::Colour, ParamValue::Vec3(_)) => v,
            (ParamType::Float, ParamValue::Int(i)) => ParamValue::Float(i as f32),
            _ => return Err(format!("{name} is a {}, not {v}", p.kind.name())),
        };
        let numbers = v.numbers();
        if numbers.iter().any(|x| !x.is_finite()) {
            return Err(format!("{name} must be finite, got {v}"));
        }
        if let Some((lo, hi)) = p.range {
            if numbers.iter().any(|&x| x < lo || x > hi) {
                return Err(format!("{name} must lie in [{lo}, {hi}], got {v}"));
            }
        }
        Ok(v)
    }

    /// The declared parameter called `name`.
    pub fn param(&self, name: &str) -> Option<&Param> {
        self.params.iter().find(|p| p.name == name)
    }
}

/// One `TYPE NAME = DEFAULT [range(MIN, MAX)] [group("G")]`.
fn parse_param(decl: &str, line: usize) -> std::result::Result<Param, String> {
    let (kind_word, rest) = decl.split_once(char::is_whitespace).ok_or("expected `TYPE NAME = DEFAULT`")?;
    let kind = ParamType::parse(kind_word)
        .ok_or_else(|| format!("unknown parameter type {kind_word:?} (float, vec3, colour, int, bool or texture)"))?;
    let (name, rest) = rest.trim_start().split_once('=').ok_or("expected `= DEFAULT` after the name")?;
    let name = name.trim();
    let ident = !name.is_empty()
        && name.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !ident || name.starts_with("gl_") || name.starts_with("relit") || name.contains("__") {
        return Err(format!("{name:?} is not a parameter name (letters, digits and _, not gl_ or relit...)"));
    }
    if RESERVED.contains(&name) {
        return Err(format!("{name:?} is a name the library uses"));
    }
    let mut rest = rest.trim();
    let (default, after) = match kind {
        ParamType::Texture if rest.starts_with("white") || rest.starts_with("black") => {
            let v = if rest.starts_with("white") { 1.0 } else { 0.0 };
            (ParamValue::Vec3([v; 3]), &rest[5..])
        }
        ParamType::Texture if !rest.starts_with('(') => {
            return Err("a texture's default is a colour: white, black or (r, g, b); a rig gives it an image".into())
        }
        ParamType::Vec3 | ParamType::Colour | ParamType::Texture => {
            let close = rest.find(')').filter(|_| rest.starts_with('(')).ok_or("a vec3 default is (x, y, z)")?;
            let v = numbers(&rest[1..close], 3).ok_or("a vec3 default is (x, y, z)")?;
            (ParamValue::Vec3([v[0] as f32, v[1] as f32, v[2] as f32]), &rest[close + 1..])
        }
        _ => {
            let end = rest.find(char::is_whitespace).unwrap_or(rest.len());
            let word = &rest[..end];
            let v = match kind {
                ParamType::Float => word.parse::<f32>().ok().filter(|v| v.is_finite()).map(ParamValue::Float),
                ParamType::Int => word.parse::<i32>().ok().map(ParamValue::Int),
                _ => match word {
                    "true" => Some(ParamValue::Bool(true)),
                    "false" => Some(ParamValue::Bool(false)),
                    _ => None,
                },
            };
            (v.ok_or_else(|| format!("{word:?} is not a {} default", kind.name()))?, &rest[end..])
        }
    };
    rest = after.trim();
    let (mut range, mut group) = (None, None);
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("range(") {
            let close = r.find(')').ok_or("range(MIN, MAX) is not closed")?;
            let v = numbers(&r[..close], 2).ok_or("range takes two numbers: range(MIN, MAX)")?;
            if matches!(kind, ParamType::Bool | ParamType::Texture) {
                return Err(format!("a {} has no range", kind.name()));
            }
            if v[0] > v[1] {
                return Err(format!("range({}, {}): the minimum is above the maximum", v[0], v[1]));
            }
            range = Some((v[0], v[1]));
            rest = r[close + 1..].trim();
        } else if let Some(g) = rest.strip_prefix("group(\"") {
            let close = g.find("\")").ok_or("group(\"NAME\") is not closed")?;
            group = Some(g[..close].to_string());
            rest = g[close + 2..].trim();
        } else if rest.starts_with("//") {
            break; // a comment ends the declaration
        } else {
            return Err(format!("unexpected {rest:?} (range(MIN, MAX) or group(\"NAME\") may follow the default)"));
        }
    }
    let p = Param { name: name.to_string(), kind, default, range, group, line };
    if let Some((lo, hi)) = range {
        if default.numbers().iter().any(|&x| x < lo || x > hi) {
            return Err(format!("the default {default} lies outside range({lo}, {hi})"));
        }
    }
    Ok(p)
}

/// `n` comma-separated finite numbers.
fn numbers(s: &str, n: usize) -> Option<Vec<f64>> {
    let v: Vec<f64> = s.split(',').map(|x| x.trim().parse::<f64>().ok().filter(|v| v.is_finite())).collect::<Option<_>>()?;
    (v.len() == n).then_some(v)
}

/// A light shader compiled: its declarations and its kernel.
#[derive(Clone, Debug)]
pub struct ShaderKernel {
    pub decl: ShaderDecl,
    kernel: Kernel,
}

impl ShaderKernel {
    /// Compiles `decl` with `compile` (GLSL -> validated SPIR-V with its loops bounded:
    /// `relit_engine::compile_glsl_bounded`, given the file name, the source, the library's files
    /// and ([`LOOP_COUNTER`], [`LOOP_LIMIT`])). glslang's refusals come back as its message
    /// (FILE:LINE lines into the shader file).
    pub fn compile(
        decl: ShaderDecl,
        compile: impl FnOnce(&str, &str, &[(&str, &str)], (&str, u32)) -> std::result::Result<Vec<u32>, String>,
    ) -> std::result::Result<ShaderKernel, String> {
        let words = compile(&decl.file, &decl.source(), crate::kernels::source::LIBRARY, (LOOP_COUNTER, LOOP_LIMIT))?;
        let spirv = Spirv::runtime(&decl.file, &words).map_err(|e| e.to_string())?;
        let push = size_of::<LightPush>() as u32;
        Ok(ShaderKernel { decl, kernel: Kernel::new(spirv, STORAGE_BUFFERS, push).with_uniform_buffers(1) })
    }

    /// Renders `light`'s frame and colour (its position, aim, up, colour, intensity and exposure:
    /// what [`LightFrame`] holds) through this shader with parameter block `params`
    /// ([`ShaderDecl::values`]) over `cache` into `out` (3 planes of pixels, the premultiplied
    /// contribution as a built-in light's kernel writes it). `mask`: a shadow mask of one value
    /// per slot (`shadow(s)` in the shader), or none (1 everywhere). A shader whose loops ran to
    /// [`LOOP_LIMIT`] at some pixel is [`Error::ShaderLoopLimit`] (its output is not to be used).
    pub fn render(
        &self,
        ctx: &Context,
        cache: &GpuCache,
        light: &Light,
        params: &[[f32; 4]],
        mask: Option<&Buffer>,
        out: &Buffer,
    ) -> Result<Option<u64>> {
        // Over a fragment cache, the variant that shades every slot (light_main.glsl FRAGMENTS).
        let pipeline = self.pipeline(ctx, LightSpec { fragments: u32::from(cache.has_fragments()), ..LightSpec::of(light) })?;
        let block = Buffer::from_slice(ctx, params)?;
        // The light's textures (a shader light's), else each texture at its default colour.
        let texels = match &light.shader {
            Some(s) => s.texels(),
            None => self.decl.texels(&BTreeMap::new()),
        };
        let textures = Buffer::from_slice(ctx, &texels)?;
        let dummy = Buffer::zeroed::<f32>(ctx, 1)?;
        let mut status = Buffer::zeroed::<u32>(ctx, 1)?;
        let mut flags = if cache.has_fragments() { FLAG_FRAGMENTS } else { 0 };
        if mask.is_some_and(|m| m.len::<f32>() >= cache.slots()) {
            flags |= FLAG_SHADOW_MASK;
        }
        let push = LightPush {
            width: cache.width(),
            height: cache.height(),
            pixels: cache.pixels() as u32,
            slots: cache.slots() as u32,
            flags,
            ..LightPush::for_light(light, cache.camera_position())
        };
        let mut buffers = [&dummy; gpu::BINDINGS];
        for (k, b) in [cache.p(), cache.n(), cache.kd(), cache.ks(), cache.kr(), cache.misc(), cache.ids()].into_iter().enumerate() {
            buffers[k] = b;
        }
        buffers[10] = mask.unwrap_or(&dummy);
        buffers[11] = &status;
        buffers[12] = &textures;
        buffers[13] = out;
        buffers[17] = cache.next();
        buffers[32] = &block;
        let time = ctx.dispatch(&Dispatch::new(&pipeline, &buffers, cache.width(), cache.height()).push(&push))?;
        self.check_status(&mut status)?;
        Ok(time)
    }

    /// The kernel (the light kernel's interface: [`gpu::STORAGE_BINDINGS`] storage buffers and
    /// the parameter block, [`LightPush`]).
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    /// The cached pipeline for `spec` (of the light's [`LightSpec`], the shader reads only `fuse`
    /// and `fragments`).
    pub fn pipeline(&self, ctx: &Context, spec: LightSpec) -> Result<std::sync::Arc<Pipeline>> {
        ctx.pipeline(&self.kernel, &spec)
    }

    /// [`Error::ShaderLoopLimit`] when the status word `status` says the loops ran to
    /// [`LOOP_LIMIT`]; the word is cleared for the next render.
    pub fn check_status(&self, status: &mut Buffer) -> Result<()> {
        if status.read::<u32>()?[0] != 0 {
            status.write(&[0u32])?;
            return Err(Error::ShaderLoopLimit { shader: self.decl.file.clone(), limit: LOOP_LIMIT });
        }
        Ok(())
    }
}
