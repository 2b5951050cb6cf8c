// The cache baker: primary rays from the scene camera through Embree, layered materials
// evaluated at each hit and combined into the cache's single illumination model, the samples
// of each pixel kept apart as fragments where they see different surfaces.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include <glm/glm.hpp>

#include "relit/cache.hpp"
#include "relit/scene.hpp"

namespace relit {

struct BakeOptions {
    int width = 720;
    int height = 301;
    std::string camera;  // empty: the scene's first camera
    // Samples per pixel. 1 traces the pixel centre. N > 1 traces a Hammersley point set in
    // the pixel. The samples that hit the same surface (the same object, close normals and
    // depths: docs/baking.md) merge into one fragment, the mean of their parameters, whose
    // share of the pixel is theirs; a pixel inside a flat surface is one fragment, an edge
    // pixel two or three. The cache is version 2 (cache.hpp: Fragments).
    int spp = 1;
    // Most fragments a pixel keeps; over it the two closest in depth merge, those of one
    // object first (docs/baking.md). 1 .. 64.
    int max_fragments = 8;
    // A version-1 cache instead: the parameters averaged over all the samples that hit, A the
    // fraction that hit (one surface per pixel, lit as one: P may lie between two surfaces).
    bool flat = false;
    // Every sample its own fragment, none merged (max_fragments must be >= spp): a pixel's
    // fragments are then its samples, a reference to test the merge rule against. Not with flat.
    bool keep_samples = false;
    // Ambient occlusion: cosine-weighted rays over the hemisphere around N, up to
    // ao_distance (world units; <= 0: 10% of the scene's bounding-box diagonal). 0 samples:
    // ao = 1 everywhere.
    int ao_samples = 16;
    float ao_distance = 0.0f;
    // Called with (rows done, rows total) as rows finish, never concurrently.
    std::function<void(uint64_t, uint64_t)> progress;
};

struct BakeStats {
    double bvh_seconds = 0.0;
    double trace_seconds = 0.0;  // primary rays, shading and AO
    double total_seconds = 0.0;
    uint64_t primary_rays = 0;
    uint64_t ao_rays = 0;
    uint64_t triangles = 0;
    uint64_t fragments = 0;       // in all (0 for a flat cache)
    uint32_t most_fragments = 0;  // in one pixel
};

// Camera geometry for a bake: how pixels map to rays and the OpenEXR header matrices.
struct CameraFrame {
    glm::vec3 origin{0.0f};
    glm::mat3 basis{1.0f};  // columns: right, up, backward (camera local +X, +Y, +Z), world space
    float tan_half_y = 0.0f;
    float aspect = 1.0f;
    float znear = 0.0f;
    int width = 1, height = 1;
    glm::mat4 world_to_camera{1.0f};  // OpenEXR camera space (+z forward)
    glm::mat4 world_to_ndc{1.0f};

    CameraFrame(const Camera& camera, int width, int height);
    // Unnormalised direction through image point (x, y) in pixels (0,0 = top-left corner);
    // its component along the view axis is 1, so the ray parameter t is camera-space depth.
    glm::vec3 direction(float x, float y) const;
};

Cache bake(const Scene& scene, const BakeOptions& options, BakeStats* stats = nullptr);

}  // namespace relit
