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

struct Scene {
    std::string source;  // "demo" or the file path it was loaded from
    std::vector<Mesh> meshes;           // mesh i has object id i + 1 (0 means "no object")
    std::vector<Material> materials;
    std::vector<Camera> cameras;        // the first is the default camera

    size_t triangle_count() const;
    // Finds a camera by name; an empty name picks the first. Throws InvalidArgument naming
    // the cameras that do exist.
    const Camera& camera(const std::string& name) const;
    // Throws Format if indices are out of range, attribute arrays have the wrong size, a
    // material index is missing, or there are no cameras. `where` prefixes the message.
    void validate(const std::string& where) const;
};

// The built-in demo (engine/src/demo_scene.cpp): over a million triangles, layered materials.
Scene make_demo_scene();

// glTF 2.0 (.gltf with embedded or external buffers, .glb). See engine/src/gltf.cpp for
// what is supported and how metallic-roughness maps to Kd/Ks/rough/Kr.
Scene load_gltf(const std::string& path);

// "demo" or a .gltf/.glb path.
Scene load_scene(const std::string& spec);

}  // namespace relit
