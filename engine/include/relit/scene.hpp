// A scene ready for baking: triangle meshes flattened to world space, materials, cameras.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "relit/material.hpp"

namespace relit {

struct Mesh {
    std::string name;
    std::vector<glm::vec3> positions;  // world space
    std::vector<glm::vec3> normals;    // world space, per vertex; empty: use the geometric normal
    std::vector<glm::vec2> uvs;        // per vertex; empty: uv = (0,0)
    std::vector<glm::vec2> uvs1;       // per vertex, the second uv set (glTF TEXCOORD_1); empty: (0,0)
    std::vector<float> alphas;         // per vertex (glTF COLOR_0's alpha); empty: 1
    std::vector<glm::vec3> colors;     // per vertex (glTF COLOR_0's rgb, linear); empty: 1
    // Per vertex, world space: xyz a unit tangent along +u of the uv set the material's normal
    // map reads, w the handedness (+1 or -1: bitangent = w * cross(normal, tangent), pointing
    // along -v, "up" in the image, as glTF's tangent space has it). Empty: no tangent frame.
    std::vector<glm::vec4> tangents;
    std::vector<uint32_t> indices;     // three per triangle, counter-clockwise front faces
    uint32_t material = 0;             // index into Scene::materials
};

// A pinhole camera. World space is right-handed, y up (glTF). The camera looks down its
// local -Z with +Y up and +X right (glTF convention); camera_to_world maps that local frame
// to world space and has no scale.
struct Camera {
    std::string name;
    glm::mat4 camera_to_world{1.0f};
    float yfov = 0.6f;    // vertical field of view, radians
    float znear = 0.01f;  // rays start at this distance along the view axis
};

// A light the scene file carries (glTF KHR_lights_punctual), in the file's units: the starting
// point of a rig (docs/gltf-lights.md), not used by the baker.
struct SceneLight {
    enum class Kind { Point, Spot, Directional };
    Kind kind = Kind::Point;
    std::string name;                    // the light's, else its node's, else "light<N>"; unique
    glm::vec3 color{1.0f};               // linear
    float intensity = 1.0f;              // point, spot: candela; directional: lux
    float range = 0.0f;                  // 0: none given
    float inner_cone = 0.0f;             // spot: radians from the axis
    float outer_cone = 0.78539816339f;   // spot: radians (pi / 4 by default)
    glm::vec3 position{0.0f};            // world space
    glm::vec3 direction{0.0f, 0.0f, -1.0f};  // world space, unit: the node's -Z
    glm::vec3 up{0.0f, 1.0f, 0.0f};          // world space, unit: the node's +Y
};

struct Scene {
    std::string source;  // "demo" or the file path it was loaded from
    // What the scene was built from, as 16 lower-case hex digits of a 64-bit FNV-1a hash
    // (ContentHasher): for glTF the bytes of the file and of every external buffer it loaded;
    // for the demo its generated meshes (mesh_content_hash). Empty when unknown (a scene put
    // together in code). The baker records it in the cache header (relit.sceneHash), so a
    // cache can be matched to the scene it came from even when the path is reused.
    std::string content_hash;
    std::vector<Mesh> meshes;           // mesh i has object id i + 1 (0 means "no object")
    std::vector<Material> materials;
    std::vector<Camera> cameras;        // the first is the default camera
    std::vector<SceneLight> lights;     // in node order

    size_t triangle_count() const;
    // Finds a camera by name; an empty name picks the first. Throws InvalidArgument naming
    // the cameras that do exist.
    const Camera& camera(const std::string& name) const;
    // Throws Format if indices are out of range, attribute arrays have the wrong size, a
    // material index is missing, or there are no cameras. `where` prefixes the message.
    void validate(const std::string& where) const;
};

// 64-bit FNV-1a (Fowler, Noll, Vo; the IETF draft "The FNV Non-Cryptographic Hash
// Algorithm"): a stable, portable identity for scene content, not a cryptographic digest.
// Multi-byte values are fed as little-endian bytes, so the value is the same on every machine.
class ContentHasher {
public:
    void add(const void* data, size_t bytes);
    void add_u64(uint64_t v);
    void add_string(const std::string& s);  // its length, then its bytes
    uint64_t value() const { return h_; }
    // 16 lower-case hex digits.
    std::string hex() const;

private:
    uint64_t h_ = 14695981039346656037ull;  // FNV-1a 64-bit offset basis
};

// A hash of the meshes' generated data in order: per mesh its name, material index, and the
// bit patterns of positions, normals, uvs and indices (each array prefixed by its length).
// Deterministic wherever the meshes are (bit-for-bit the same floats give the same hash).
std::string mesh_content_hash(const std::vector<Mesh>& meshes);

// Per-vertex tangents for a mesh that has uvs but no TANGENT (glTF: "client implementations
// SHOULD calculate tangents using default MikkTSpace algorithms"): each triangle's dP/du and
// -dP/dv, weighted by the triangle's angle at the vertex as MikkTSpace weighs them, summed per
// vertex, made orthogonal to the vertex normal (the angle-weighted face normal where `normals`
// is empty); w is the handedness. Unlike the reference mikktspace.c (which no Debian package
// ships) vertices are not split where neighbouring triangles disagree in handedness or the
// tangent turns sharply; glTF exporters split vertices at uv seams already. A vertex whose
// triangles have degenerate uvs gets any unit tangent orthogonal to its normal.
std::vector<glm::vec4> generate_tangents(const std::vector<glm::vec3>& positions, const std::vector<glm::vec3>& normals,
                                         const std::vector<glm::vec2>& uvs, const std::vector<uint32_t>& indices);

// The built-in demo (engine/src/demo_scene.cpp): over a million triangles, layered materials.
Scene make_demo_scene();

// glTF 2.0 (.gltf with embedded or external buffers, .glb). See engine/src/gltf.cpp for
// what is supported and how metallic-roughness maps to Kd/Ks/rough/Kr.
// Every file the scene names (buffer and image URIs) must resolve, symlinks followed, inside
// `allowed_dir`: the scene file's own folder when empty (the CLI), the service's root
// otherwise, and then the scene file itself must lie inside it too. A URI that leads out is
// refused (Error Io) naming the URI and nothing about its target.
Scene load_gltf(const std::string& path, const std::string& allowed_dir = {});

// "demo" or a .gltf/.glb path (with load_gltf's `allowed_dir`).
Scene load_scene(const std::string& spec, const std::string& allowed_dir = {});

}  // namespace relit
