// Shadow maps, the second shadow mode (docs/architecture.md, "Shadows"): depth rendered from the light
// with Embree primary rays, then per cache pixel a filtered lookup that gives the same kind of
// visibility mask as the ray tracer (shadows.hpp): 1 = lit, 0 = in shadow.
//
// Filtering is percentage-closer filtering (Reeves, Salesin and Cook, "Rendering Antialiased
// Shadows with Depth Maps", SIGGRAPH 1987): the depth *comparisons*, not the depths, are
// averaged. Each tap is a bilinear PCF of the four nearest texels (so even blur = 0 has a
// one-texel anti-aliased edge instead of stair steps), and with blur > 0 `samples` taps cover a
// disk of radius blur (a fraction of the map's width) on a Vogel (golden-angle) spiral, a
// stratified pattern with Poisson-disk-like spacing for any tap count, rotated per pixel by a
// hash of the pixel index so that few taps give fine noise rather than banding. Lpics had to
// make do with a few taps per pixel on 2005 GPUs; here 32 taps over 720x301 pixels take about
// 0.1 s on 2 CPU cores, a quarter of what 32 soft shadow rays per pixel take (bench figures in
// the issue notes, never asserted).
//
// Depth bias, the two parts:
//  - Receiver-plane depth (after Isidoro, "Shadow Mapping: GPU-based Tips and Techniques",
//    GDC 2006, done exactly on the CPU): each texel is compared not with the point's own depth
//    but with the depth at which that texel's ray from the light crosses the plane through the
//    cached P with normal N. A flat receiver therefore agrees with the map at every tap however
//    wide the filter and however grazing the light, which a single constant bias cannot do. The
//    plane is extrapolated with a slope of at most 16 (86 degrees; the lateral distance between
//    the texel's ray and P measured as |dx| + |dy| in the map's axes) so that a plane almost
//    containing the ray cannot push the reference depth arbitrarily far.
//  - ShadowMapLight::bias (world units, along the light ray) absorbs what the plane does not
//    model: curvature and tessellation (the cache's N is the smooth shading normal, the map
//    sees the facets) over the filter's footprint. A further 1e-5 of the depth absorbs float
//    rounding between Embree's hit distance and the plane intersection.
// A texel is "lit" when its stored depth >= reference depth - bias - 1e-5 * reference depth.
// All of this is a handful of multiply-adds and one division per texel, because along a
// texel's ray the plane's depth is a ratio of two functions linear in the map coordinates.
//
// Outside the map (behind a spot light or beyond its frustum, beyond a distant map's extent)
// nothing is known to occlude: the lookup says lit, as RenderMan's shadow() does; the light's
// own cone (uberlight shape) darkens those points anyway.
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "relit/scene.hpp"
#include "relit/shadows.hpp"

namespace relit {

class EmbreeScene;

struct ShadowMapLight {
    enum class Kind {
        Spot,     // perspective frustum from `position` along `direction`, half-angle tangents tan_half
        Distant,  // orthographic along `direction`, covering the receivers' bounding box
        Omni,     // a cube map (6 faces of 90 degrees, world axes) around `position`
    };
    Kind kind = Kind::Spot;
    glm::vec3 position{0.0f};                 // spot, omni: world space
    glm::vec3 direction{0.0f, -1.0f, 0.0f};   // spot, distant: the way light travels (any length)
    // Spot: the map's +y (the uberlight's light-space y); must not be parallel to direction.
    // Distant: the same, or any vector when parallel (a perpendicular is chosen). Omni: unused.
    glm::vec3 up{0.0f, 0.0f, -1.0f};
    // Spot: tangents of the frustum's half-angles along light-space x and y, e.g. the uberlight's
    // outer edge (width + wedge, height + hedge); in (0, 100].
    glm::vec2 tan_half{1.0f, 1.0f};
    int resolution = 1024;  // texels along each side of the map (of each cube face), 1 .. 8192
    float bias = 1e-3f;     // world units along the light ray, >= 0 (see above)
    // Filter radius as a fraction of the map's width (uberlight `shadowblur`), 0 .. 0.5. For the
    // cube map, a fraction of a face. 0: one bilinear tap.
    float blur = 0.0f;
    int samples = 32;  // filter taps when blur > 0, 1 .. 1024
    // Object ids (1-based, as in the cache) left out of the map: they cast no shadow.
    std::vector<uint32_t> non_casters;

    // Throws Error(InvalidArgument) naming the first bad field ("shadow map resolution ...").
    void validate() const;
};

// An axis-aligned world-space box (the receivers a distant map must cover).
struct ShadowMapBounds {
    glm::vec3 lower{0.0f}, upper{0.0f};
    bool empty = true;
};
// The bounds of the covered (A > 0), finite points.
ShadowMapBounds bounds_of(const ShadowPoints& points);

struct AlphaSet;

class ShadowMap {
public:
    // Renders the depth map: one Embree ray per texel centre from the light, +inf where nothing
    // is hit. The depth stored is the ray parameter along texel_ray's direction, whose component
    // along the map's (face's) view axis is 1: the depth along that axis from the light (spot,
    // omni) or from the map plane (distant), which lies before every caster. `receivers` sizes
    // the distant map and is unused otherwise. Runs on all cores (TBB). Throws
    // Error(InvalidArgument) for a bad light (validate()).
    // With `alpha` (the scene's partly transparent meshes, engine/src/ray_util.hpp), a surface
    // casts where its coverage is at least one half: a mask's cut-outs let the light through,
    // a pane of alpha 0.3 does not cast (a depth map holds one surface per texel). Without it
    // every surface casts.
    static ShadowMap render(const EmbreeScene& scene, const ShadowMapLight& light, const ShadowMapBounds& receivers,
                            const AlphaSet* alpha = nullptr);
    // The same with a BVH (and alpha set) built for this one map (prefer the EmbreeScene overload for many maps).
    static ShadowMap render(const Scene& scene, const ShadowMapLight& light, const ShadowMapBounds& receivers);

    // mask[i] = filtered visibility of point i in [0, 1] (see the top of this file); exactly 1
    // where every comparison passes, exactly 0 where none does; 1 where A = 0. `mask` must
    // hold points.count values. Runs on all cores (TBB).
    void lookup(const ShadowPoints& points, std::vector<float>& mask) const;

    // Changes the filter without rendering again (shadowblur is a lookup-time parameter). A
    // distant map keeps the extent it was rendered with: taps beyond it read as lit. Throws
    // Error(InvalidArgument) as validate() does.
    void set_filter(float blur, int samples);

    const ShadowMapLight& light() const { return light_; }
    int resolution() const { return light_.resolution; }
    int faces() const { return int(depth_.size()); }  // 1, or 6 for omni (+x, -x, +y, -y, +z, -z)
    // resolution^2 depths of a face, row-major, row 0 at the map's -y edge.
    const std::vector<float>& depth(int face) const { return depth_.at(size_t(face)); }
    // Rays traced to render the map.
    uint64_t rays() const { return rays_; }

    // The world-space ray through texel (i, j) of `face` (i, j may lie outside the face, as a
    // cube map's neighbours do): dir has component 1 along the face's view axis (not unit).
    void texel_ray(int face, float i, float j, glm::vec3& org, glm::vec3& dir) const;

private:
    struct Frame {
        glm::vec3 forward, right, up;
    };
    ShadowMapLight light_;
    std::vector<Frame> frames_;        // one per face
    glm::vec3 ortho_origin_{0.0f};     // distant: the map plane's centre
    glm::vec2 ortho_half_{1.0f};       // distant: half extents along right, up (world units)
    std::vector<std::vector<float>> depth_;
    uint64_t rays_ = 0;

    struct Receiver;
    // Where world point p falls on `face`: map coordinates x, y (-1 .. 1 across the map) and its
    // depth. For a spot or omni face, false when p is not in front of it.
    bool project_on(const glm::vec3& p, int face, float& x, float& y, float& depth) const;
    // The face p falls on (omni: its major axis), and project_on that face.
    bool project(const glm::vec3& p, int& face, float& x, float& y, float& depth) const;
    bool receiver(const glm::vec3& P, const glm::vec3& N, int face, Receiver& r) const;
    float tap(const glm::vec3& P, const glm::vec3& N, Receiver* per_face, int face, float s, float t) const;
    bool texel_lit(const glm::vec3& P, const glm::vec3& N, Receiver* per_face, int face, int i, int j) const;
};

}  // namespace relit
