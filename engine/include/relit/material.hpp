// Layered materials and their combination into the single illumination model of the cache.
//
// A material is a stack of layers, bottom first. Each layer generates its own illumination
// parameters at a shading point (pattern generation: constants, procedural patterns, textures)
// and a mask (its coverage in [0,1]). The stack is folded bottom-up into one set of parameters,
// as Lpics' CombineLayerParameters does (Pellacini et al. 2005, section 4): "over" layers hide
// what is below in proportion to their mask, "add" layers (clear coats, emissive decals) add to it.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "relit/texture.hpp"

namespace relit {

// What a pattern may look at. All vectors are world space; uv is the mesh's first texture
// coordinate set, uv1 its second ((0,0) where the mesh has none).
struct ShadingPoint {
    glm::vec3 P{0.0f};   // world-space position of the hit
    glm::vec3 N{0.0f};   // world-space unit shading normal (interpolated, before any normal map), facing the camera
    glm::vec3 Ng{0.0f};  // world-space unit geometric normal, facing the camera
    glm::vec2 uv{0.0f};
    glm::vec2 uv1{0.0f};
    // How each uv set changes across the sample's extent on screen (the texel footprint a
    // lookup filters over, docs/textures.md): [set][0] along x, [set][1] along y. Zero: a point.
    glm::vec2 duv[2][2] = {{glm::vec2(0.0f), glm::vec2(0.0f)}, {glm::vec2(0.0f), glm::vec2(0.0f)}};
    glm::vec3 color{1.0f};  // vertex colour (glTF COLOR_0's rgb), 1 where the mesh has none
    // World-space unit tangent and bitangent of uv set 0 (glTF TANGENT, or generated), in the
    // plane of N; zero where the mesh has none.
    glm::vec3 T{0.0f};
    glm::vec3 B{0.0f};
    unsigned object = 0; // object id (1-based; see Scene)
};

// A texture lookup at a shading point: the slot's uv set and transform, over the footprint.
glm::vec4 sample(const TextureSlot& slot, const ShadingPoint& sp);

// The cache's illumination model (docs/architecture.md, "The cache"). Linear values, no units beyond
// reflectance in [0,1] for Kd/Ks/Kr; Ke is emitted radiance in the same linear units as lights.
struct SurfaceParams {
    glm::vec3 Kd{0.0f};
    glm::vec3 Ks{0.0f};
    float rough = 1.0f;  // specular roughness in [0,1]
    glm::vec3 Kr{0.0f};
    glm::vec3 Ke{0.0f};
};

enum class LayerBlend {
    // X = a * X_layer + (1 - a) * X_below for Kd, Ks, Kr, Ke and rough.
    Over,
    // Kd, Ks, Kr, Ke: X = X_below + a * X_layer. rough: the specular-weighted mean
    // (lum(Ks_below) * rough_below + a * lum(Ks_layer) * rough_layer) / (lum(Ks_below) + a * lum(Ks_layer)),
    // so a glossy coat over a matte base takes the coat's roughness.
    Add,
};

struct Layer {
    std::string name;
    LayerBlend blend = LayerBlend::Over;
    // Layer parameters at a point. Required.
    std::function<SurfaceParams(const ShadingPoint&)> params;
    // Coverage in [0,1] at a point. Empty means 1 everywhere.
    std::function<float(const ShadingPoint&)> mask;
};

// How a material covers what is behind it (glTF alphaMode; docs/baking.md, "Transparency").
enum class AlphaMode {
    Opaque,  // alpha ignored: covers everything behind it
    Mask,    // opaque where alpha >= the cutoff, absent (looked through) elsewhere
    Blend,   // covers alpha of what is behind it: a primary ray goes on, a shadow ray is attenuated
};

struct Material {
    std::string name;
    std::vector<Layer> layers;  // bottom first; the bottom layer is combined over black
    AlphaMode alpha_mode = AlphaMode::Opaque;
    float opacity = 1.0f;       // glTF baseColorFactor's alpha
    float alpha_cutoff = 0.5f;  // Mask only
    // A coverage pattern (glTF baseColorTexture's alpha) multiplying opacity; empty means 1.
    std::function<float(const ShadingPoint&)> alpha;
    // The shading normal (a normal map), world-space unit, on the side of sp.N; empty means sp.N.
    std::function<glm::vec3(const ShadingPoint&)> normal;
    // Occlusion the material carries (glTF occlusionTexture), multiplied into the baked ao;
    // empty means 1.
    std::function<float(const ShadingPoint&)> occlusion;

    bool opaque() const { return alpha_mode == AlphaMode::Opaque; }
    // The coverage of a point whose vertex alpha (glTF COLOR_0's) is `vertex_alpha`: 1 for an
    // opaque material, 0 or 1 for a mask (opacity * vertex alpha against the cutoff), opacity *
    // vertex alpha in [0, 1] for a blend.
    float alpha_at(float vertex_alpha) const;
    // The same with the alpha pattern at `sp` multiplied in.
    float coverage(const ShadingPoint& sp, float vertex_alpha) const {
        return alpha_at(alpha ? vertex_alpha * alpha(sp) : vertex_alpha);
    }
};

// A single opaque layer with constant parameters (what a glTF material becomes).
Material constant_material(const std::string& name, const SurfaceParams& params);

// Folds the layer stack at one point. Pure function of (material, point).
SurfaceParams combine_layers(const Material& material, const ShadingPoint& sp);

// Blends one layer's parameters `top` with coverage `a` onto `below` (exposed for tests).
SurfaceParams blend_layer(const SurfaceParams& below, const SurfaceParams& top, float a, LayerBlend blend);

}  // namespace relit
