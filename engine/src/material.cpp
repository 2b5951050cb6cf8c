#include "relit/material.hpp"

#include <algorithm>

namespace relit {

namespace {

float luminance(const glm::vec3& c) { return 0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b; }

}  // namespace

glm::vec4 sample(const TextureSlot& slot, const ShadingPoint& sp) {
    const int set = slot.texcoord == 1 ? 1 : 0;
    const glm::vec2 uv = set == 1 ? sp.uv1 : sp.uv;
    const glm::mat2 linear(slot.transform);
    const glm::vec2 at = glm::vec2(slot.transform * glm::vec3(uv, 1.0f));
    return slot.texture->sample(at, linear * sp.duv[set][0], linear * sp.duv[set][1]);
}

float Material::alpha_at(float vertex_alpha) const {
    const float a = std::clamp(opacity * vertex_alpha, 0.0f, 1.0f);
    switch (alpha_mode) {
        case AlphaMode::Opaque: return 1.0f;
        case AlphaMode::Mask: return a >= alpha_cutoff ? 1.0f : 0.0f;
        case AlphaMode::Blend: return a;
    }
    return 1.0f;
}

Material constant_material(const std::string& name, const SurfaceParams& params) {
    Material m;
    m.name = name;
    m.layers.push_back(Layer{name, LayerBlend::Over, [params](const ShadingPoint&) { return params; }, {}});
    return m;
}

SurfaceParams blend_layer(const SurfaceParams& below, const SurfaceParams& top, float a, LayerBlend blend) {
    a = std::clamp(a, 0.0f, 1.0f);
    SurfaceParams out;
    if (blend == LayerBlend::Over) {
        // Porter-Duff "over" with the layer's mask as its alpha, per parameter.
        out.Kd = glm::mix(below.Kd, top.Kd, a);
        out.Ks = glm::mix(below.Ks, top.Ks, a);
        out.rough = below.rough + (top.rough - below.rough) * a;
        out.Kr = glm::mix(below.Kr, top.Kr, a);
        out.Ke = glm::mix(below.Ke, top.Ke, a);
        return out;
    }
    out.Kd = below.Kd + a * top.Kd;
    out.Ks = below.Ks + a * top.Ks;
    out.Kr = below.Kr + a * top.Kr;
    out.Ke = below.Ke + a * top.Ke;
    const float wb = luminance(below.Ks);
    const float wt = a * luminance(top.Ks);
    out.rough = (wb + wt) > 0.0f ? (wb * below.rough + wt * top.rough) / (wb + wt) : below.rough;
    return out;
}

SurfaceParams combine_layers(const Material& material, const ShadingPoint& sp) {
    // The bottom layer goes over black with roughness 1 (a fully rough, non-reflective base).
    SurfaceParams acc;
    for (const Layer& layer : material.layers) {
        const float a = layer.mask ? layer.mask(sp) : 1.0f;
        if (a <= 0.0f) continue;  // skip evaluating patterns under a zero mask
        acc = blend_layer(acc, layer.params(sp), a, layer.blend);
    }
    return acc;
}

}  // namespace relit
