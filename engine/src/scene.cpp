#include "relit/scene.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "relit/error.hpp"

namespace relit {

size_t Scene::triangle_count() const {
    size_t n = 0;
    for (const Mesh& m : meshes) n += m.indices.size() / 3;
    return n;
}

const Camera& Scene::camera(const std::string& name) const {
    if (cameras.empty()) throw fail(ErrorKind::InvalidArgument, source, ": the scene has no camera");
    if (name.empty()) return cameras.front();
    for (const Camera& c : cameras)
        if (c.name == name) return c;
    std::string names;
    for (const Camera& c : cameras) names += (names.empty() ? "" : ", ") + c.name;
    throw fail(ErrorKind::InvalidArgument, source, ": no camera named '", name, "' (cameras: ", names, ")");
}

void Scene::validate(const std::string& where) const {
    if (cameras.empty()) throw fail(ErrorKind::Format, where, ": the scene has no camera");
    for (const Camera& c : cameras) {
        if (!(c.yfov > 0.0f && c.yfov < 3.14159f))
            throw fail(ErrorKind::Format, where, ": camera '", c.name, "' has a vertical field of view of ",
                       c.yfov, " rad (must be in (0, pi))");
        if (!(c.znear >= 0.0f) || !std::isfinite(c.znear))
            throw fail(ErrorKind::Format, where, ": camera '", c.name, "' has znear ", c.znear);
    }
    for (size_t i = 0; i < meshes.size(); ++i) {
        const Mesh& m = meshes[i];
        const std::string what = where + ": mesh " + std::to_string(i) + " '" + m.name + "'";
        if (m.indices.size() % 3 != 0)
            throw fail(ErrorKind::Format, what, ": ", m.indices.size(), " indices is not a whole number of triangles");
        if (!m.normals.empty() && m.normals.size() != m.positions.size())
            throw fail(ErrorKind::Format, what, ": ", m.normals.size(), " normals for ", m.positions.size(), " positions");
        if (!m.uvs.empty() && m.uvs.size() != m.positions.size())
            throw fail(ErrorKind::Format, what, ": ", m.uvs.size(), " uvs for ", m.positions.size(), " positions");
        if (!m.alphas.empty() && m.alphas.size() != m.positions.size())
            throw fail(ErrorKind::Format, what, ": ", m.alphas.size(), " vertex alphas for ", m.positions.size(), " positions");
        for (uint32_t idx : m.indices)
            if (idx >= m.positions.size())
                throw fail(ErrorKind::Format, what, ": index ", idx, " out of range (", m.positions.size(), " vertices)");
        for (const glm::vec3& p : m.positions)
            if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
                throw fail(ErrorKind::Format, what, ": a vertex position is not finite");
        if (m.material >= materials.size())
            throw fail(ErrorKind::Format, what, ": material ", m.material, " out of range (", materials.size(), " materials)");
    }
    for (const Material& mat : materials) {
        if (!(mat.opacity >= 0.0f && mat.opacity <= 1.0f) || !(mat.alpha_cutoff >= 0.0f) || !std::isfinite(mat.alpha_cutoff))
            throw fail(ErrorKind::Format, where, ": material '", mat.name, "' has opacity ", mat.opacity, " and alpha cutoff ",
                       mat.alpha_cutoff, " (opacity in [0, 1], cutoff >= 0)");
        for (const Layer& l : mat.layers)
            if (!l.params) throw fail(ErrorKind::Internal, where, ": material '", mat.name, "' layer '", l.name, "' has no parameters");
    }
}

// The hash feeds raw float and index bytes; on a big-endian host they would differ.
static_assert(std::endian::native == std::endian::little, "ContentHasher assumes a little-endian host");
static_assert(sizeof(glm::vec3) == 12 && sizeof(glm::vec2) == 8, "mesh_content_hash hashes tightly packed vectors");

void ContentHasher::add(const void* data, size_t bytes) {
    constexpr uint64_t kPrime = 1099511628211ull;  // FNV-1a 64-bit prime
    const auto* p = static_cast<const unsigned char*>(data);
    uint64_t h = h_;
    for (size_t i = 0; i < bytes; ++i) {
        h ^= p[i];
        h *= kPrime;
    }
    h_ = h;
}

void ContentHasher::add_u64(uint64_t v) {
    unsigned char b[8];
    for (int i = 0; i < 8; ++i) b[i] = static_cast<unsigned char>(v >> (8 * i));
    add(b, sizeof b);
}

void ContentHasher::add_string(const std::string& s) {
    add_u64(s.size());
    add(s.data(), s.size());
}

std::string ContentHasher::hex() const {
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h_));
    return buf;
}

std::string mesh_content_hash(const std::vector<Mesh>& meshes) {
    ContentHasher h;
    h.add_u64(meshes.size());
    for (const Mesh& m : meshes) {
        h.add_string(m.name);
        h.add_u64(m.material);
        h.add_u64(m.positions.size());
        h.add(m.positions.data(), m.positions.size() * sizeof(glm::vec3));
        h.add_u64(m.normals.size());
        h.add(m.normals.data(), m.normals.size() * sizeof(glm::vec3));
        h.add_u64(m.uvs.size());
        h.add(m.uvs.data(), m.uvs.size() * sizeof(glm::vec2));
        h.add_u64(m.indices.size());
        h.add(m.indices.data(), m.indices.size() * sizeof(uint32_t));
    }
    return h.hex();
}

Scene load_scene(const std::string& spec, const std::string& allowed_dir) {
    if (spec == "demo") return make_demo_scene();
    auto ends_with = [&](const char* suffix) {
        std::string s = spec, x = suffix;
        std::transform(s.begin(), s.end(), s.begin(), ::tolower);
        return s.size() >= x.size() && s.compare(s.size() - x.size(), x.size(), x) == 0;
    };
    if (ends_with(".gltf") || ends_with(".glb")) return load_gltf(spec, allowed_dir);
    throw fail(ErrorKind::InvalidArgument, "scene '", shown(spec), "': expected 'demo' or a .gltf/.glb file");
}

}  // namespace relit
