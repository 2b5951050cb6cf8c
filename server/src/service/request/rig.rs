//! The session's lights: SetRig (a whole rig), LightDelta (changed fields of one light),
//! AddLight, RemoveLight and LoadShader (a light shader file read and compiled again). What the client sent is parsed and validated on blocking threads,
//! within size limits, so a huge or hostile rig costs its own client time, nobody else's.
use std::sync::Arc;
use std::time::Instant;

use relit_compute::light::rig::{apply_delta, parse_rig, DeltaValue, RigError};
use relit_compute::light::Light;
use relit_compute::scheduler::Scheduler;
use relit_proto::pb;
use tracing::info;

use super::{blocking, Reply};
use crate::images::{loader_under, Files};
use crate::service::delta;
use crate::service::error::{Result, ServiceError};
use crate::service::handler::Handler;
use crate::service::render::Command;

/// Host and device bytes per light besides its buffer (its parameters, descriptor sets).
const LIGHT_OVERHEAD: u64 = 16 << 10;

pub async fn set_rig(h: &mut Handler, r: pb::SetRig) -> Result<Reply> {
    let limits = &h.config.limits;
    if r.rig_json.len() > limits.max_rig_bytes {
        return Err(ServiceError::bad_rig(format!(
            "SetRig: the rig is {} bytes, more than the {} this server reads (16 MiB, or 4 KiB a light for --max-lights {})",
            r.rig_json.len(),
            limits.max_rig_bytes,
            limits.max_lights
        )));
    }
    let max_lights = limits.max_lights;
    let s = h.session(r.session)?;
    let (w, hgt, slots) = (s.data.width, s.data.height, s.data.slots());
    let images = loader_under(h.config.root.clone());
    let too_many = move |n: usize| {
        ServiceError::bad_rig(format!("SetRig: the rig has {n} lights; this server takes at most {max_lights} in a session (--max-lights)"))
    };
    let rig = blocking("reading the rig", move || {
        // Counted first with a plain JSON reader (tens of ms for megabytes), so a rig of 100k
        // lights is refused before each of its lights is read and checked.
        if let Ok(doc) = serde_json::from_str::<serde_json::Value>(&r.rig_json) {
            match doc.get("lights").and_then(|l| l.as_array()) {
                Some(lights) if lights.len() > max_lights => return Err(too_many(lights.len())),
                _ => {}
            }
        }
        let rig = parse_rig(&r.rig_json, "SetRig", &*images).map_err(|e| ServiceError::bad_rig(e.to_string()))?;
        if rig.lights.len() > max_lights {
            return Err(too_many(rig.lights.len()));
        }
        Ok(rig)
    })
    .await?;
    let n = rig.lights.len();
    // The scheduler's buffers: what it needs whatever happens (its fixed buffers, one hot light,
    // the shadow masks) and what it would like (a buffer for every light).
    let shadowed = rig.lights.iter().filter(|l| l.shadow.is_some()).count() as u64;
    let light = Scheduler::light_bytes(w, hgt);
    let min = Scheduler::fixed_bytes(w, hgt, slots, &rig) + light + shadowed * 8 * slots as u64 + n as u64 * LIGHT_OVERHEAD;
    let want = min + (n as u64).saturating_sub(1) * light;
    let want = want.min(min + relit_compute::scheduler::default_buffer_budget());
    let memory = h.config.budget.reserve(min, want, &format!("a rig of {n} lights at {w}x{hgt}"))?;
    let granted = memory.bytes();
    let (lights, groups) = (rig.lights.clone(), rig.light_groups.clone());
    let s = h.session(r.session)?;
    s.ask(|tx| Command::SetRig(rig, memory, tx)).await?;
    s.lights = lights;
    s.light_groups = groups;
    s.rigged = true;
    info!(session = r.session, lights = n, memory = %crate::service::budget::bytes(granted), "rig set");
    Ok(Reply::Ack)
}

/// GetRig: the session's rig as the client's edits have left it, as a rig file.
pub fn get_rig(h: &mut Handler, g: pb::GetRig) -> Result<Reply> {
    let s = h.rigged(g.session)?;
    let rig = relit_compute::light::Rig { lights: s.lights.clone(), light_groups: s.light_groups.clone() };
    let rig_json = relit_compute::light::rig::rig_to_json(&rig);
    Ok(Reply::Body(pb::envelope::Body::Rig(pb::RigJson { session: g.session, rig_json })))
}

pub async fn delta(h: &mut Handler, d: pb::LightDelta, rid: u64) -> Result<Reply> {
    let max = h.config.limits.max_delta_fields;
    if d.fields.len() > max {
        return Err(ServiceError::bad_rig(format!(
            "light \"{}\": the delta has {} fields; a light has fewer than {max}, the most a delta may carry",
            d.light,
            d.fields.len()
        )));
    }
    let images = loader_under(h.config.root.clone());
    let s = h.rigged(d.session)?;
    let i = s.light_index(&d.light)?;
    let current = s.lights[i].clone();
    // The whole rig only for a change of shadow sharing (rare; a drag never touches it).
    let rig = delta::touches_sharing(&d.fields).then(|| s.lights.clone());
    let fields = d.fields;
    let light = blocking("applying the delta", move || {
        delta::apply(&current, &fields, rig.as_deref().map(|r| (r, i)), &*images).map_err(ServiceError::bad_rig)
    })
    .await?;
    let s = h.rigged(d.session)?;
    // Another shader file: kept only once the session has rendered with it (as LoadShader).
    let new_kernel = match (&light.shader, &s.lights[i].shader) {
        (Some(a), Some(b)) => !Arc::ptr_eq(&a.kernel, &b.kernel),
        (a, b) => a.is_some() != b.is_some(),
    };
    if new_kernel && light.shader.is_some() {
        s.ask(|tx| Command::Replace(vec![(i, light.clone())], d.edit_id, tx)).await?;
        s.lights[i] = light;
        return Ok(if rid != 0 { Reply::Ack } else { Reply::Nothing });
    }
    // The rig cannot have changed meanwhile: this connection serves one request at a time.
    s.queue_edit(i, light, d.edit_id);
    // Deltas stream: acknowledged only when the client asks (request id != 0).
    Ok(if rid != 0 { Reply::Ack } else { Reply::Nothing })
}

pub async fn add_light(h: &mut Handler, a: pb::AddLight) -> Result<Reply> {
    let max_lights = h.config.limits.max_lights;
    if a.light_json.len() > 64 << 10 {
        return Err(ServiceError::bad_rig(format!("AddLight: the light is {} bytes; a light object is under 64 KiB", a.light_json.len())));
    }
    let images = loader_under(h.config.root.clone());
    let s = h.rigged(a.session)?;
    if s.lights.len() >= max_lights {
        return Err(ServiceError::bad_rig(format!(
            "AddLight: the session has {} lights, the most this server takes (--max-lights {max_lights})",
            s.lights.len()
        )));
    }
    let json = a.light_json;
    let light = blocking("reading the light", move || delta::parse_light(&json, &*images).map_err(ServiceError::bad_rig)).await?;
    let s = h.rigged(a.session)?;
    if s.lights.iter().any(|l| l.name == light.name) {
        return Err(ServiceError::bad_rig(format!("light \"{}\": the rig already has a light of that name", light.name)));
    }
    let name = light.name.clone();
    s.ask(|tx| Command::AddLight(Box::new(light.clone()), a.edit_id, tx)).await?;
    s.lights.push(light);
    info!(session = a.session, light = %name, "light added");
    Ok(Reply::Ack)
}

pub async fn remove_light(h: &mut Handler, r: pb::RemoveLight) -> Result<Reply> {
    let s = h.rigged(r.session)?;
    let i = s.light_index(&r.light)?;
    s.ask(|tx| Command::RemoveLight(i, r.edit_id, tx)).await?;
    s.lights.remove(i);
    info!(session = r.session, light = %r.light, "light removed");
    Ok(Reply::Ack)
}

/// LoadShader: the shader file compiled again (on a blocking thread), every light that uses it
/// given the new kernel with its values and textures checked against the new declarations (the
/// delta `"shader": FILE`), and the frame rendered by the session's thread before the lights are
/// kept (Command::Replace): refused at any step, the session keeps its last working shader.
pub async fn load_shader(h: &mut Handler, m: pb::LoadShader) -> Result<Reply> {
    let s = h.rigged(m.session)?;
    let using: Vec<(usize, Light)> = s
        .lights
        .iter()
        .enumerate()
        .filter(|(_, l)| l.shader.as_ref().is_some_and(|sh| sh.source == m.shader))
        .map(|(i, l)| (i, l.clone()))
        .collect();
    if using.is_empty() {
        let used: std::collections::BTreeSet<&str> =
            s.lights.iter().filter_map(|l| l.shader.as_ref()).map(|sh| sh.source.as_str()).collect();
        let used = if used.is_empty() { "none".to_string() } else { used.into_iter().collect::<Vec<_>>().join(", ") };
        return Err(ServiceError::bad_rig(format!("LoadShader: no light of the session uses \"{}\" (its lights use: {used})", m.shader)));
    }
    // Each light takes the file as a delta naming it would: read and compiled again (once: the
    // compiled kernel is kept by name and text), its values and textures checked against the
    // new declarations.
    let files = Files::under(h.config.root.clone());
    let shader = m.shader.clone();
    let t = Instant::now();
    let lights = blocking("compiling the light shader", move || {
        let delta = [("shader".to_string(), DeltaValue::Text(shader))];
        using
            .into_iter()
            .map(|(i, light)| Ok((i, apply_delta(&light, &delta, "LoadShader", &files)?)))
            .collect::<std::result::Result<Vec<(usize, Light)>, RigError>>()
            .map_err(|e| ServiceError::bad_rig(format!("{e}; the lights keep their last working shader")))
    })
    .await?;
    let compile_ms = t.elapsed().as_secs_f64() * 1e3;
    let kernel = lights[0].1.shader.as_ref().expect("a light given a shader").kernel.clone();
    let s = h.rigged(m.session)?;
    let names: Vec<String> = lights.iter().map(|(_, l)| l.name.clone()).collect();
    s.ask(|tx| Command::Replace(lights.clone(), m.edit_id, tx)).await?;
    for (i, light) in lights {
        s.lights[i] = light;
    }
    info!(session = m.session, shader = %m.shader, lights = names.len(), ms = compile_ms, "light shader loaded");
    let params = kernel.decl.params.iter().map(shader_param).collect();
    Ok(Reply::Body(pb::envelope::Body::ShaderLoaded(pb::ShaderLoaded {
        session: m.session,
        shader: m.shader,
        lights: names,
        params,
        compile_ms,
    })))
}

/// A declaration as the protocol gives it to a user interface.
fn shader_param(p: &relit_compute::shader::Param) -> pb::ShaderParam {
    use relit_compute::shader::ParamValue;
    let default_value = match p.default {
        ParamValue::Float(v) => vec![f64::from(v)],
        ParamValue::Vec3(v) => v.iter().map(|&x| f64::from(x)).collect(),
        ParamValue::Int(i) => vec![f64::from(i)],
        ParamValue::Bool(b) => vec![if b { 1.0 } else { 0.0 }],
    };
    let (min, max) = p.range.unwrap_or((0.0, 0.0));
    pb::ShaderParam {
        name: p.name.clone(),
        r#type: p.kind.name().to_string(),
        default_value,
        has_range: p.range.is_some(),
        min,
        max,
        group: p.group.clone().unwrap_or_default(),
    }
}
