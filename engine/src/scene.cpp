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
        if (!m.uvs1.empty() && m.uvs1.size() != m.positions.size())
            throw fail(ErrorKind::Format, what, ": ", m.uvs1.size(), " second-set uvs for ", m.positions.size(), " positions");
        if (!m.colors.empty() && m.colors.size() != m.positions.size())
            throw fail(ErrorKind::Format, what, ": ", m.colors.size(), " vertex colours for ", m.positions.size(), " positions");
        if (!m.tangents.empty() && m.tangents.size() != m.positions.size())
            throw fail(ErrorKind::Format, what, ": ", m.tangents.size(), " tangents for ", m.positions.size(), " positions");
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

std::vector<glm::vec4> generate_tangents(const std::vector<glm::vec3>& positions, const std::vector<glm::vec3>& normals,
                                         const std::vector<glm::vec2>& uvs, const std::vector<uint32_t>& indices) {
    const size_t n = positions.size();
    std::vector<glm::dvec3> tan(n, glm::dvec3(0.0)), bit(n, glm::dvec3(0.0)), face_n(n, glm::dvec3(0.0));
    for (size_t k = 0; k + 2 < indices.size(); k += 3) {
        const uint32_t i[3] = {indices[k], indices[k + 1], indices[k + 2]};
        const glm::dvec3 p[3] = {positions[i[0]], positions[i[1]], positions[i[2]]};
        const glm::dvec2 t[3] = {uvs[i[0]], uvs[i[1]], uvs[i[2]]};
        const glm::dvec3 e1 = p[1] - p[0], e2 = p[2] - p[0];
        const glm::dvec2 d1 = t[1] - t[0], d2 = t[2] - t[0];
        const glm::dvec3 ng = glm::cross(e1, e2);
        const double area = glm::length(ng);
        if (!(area > 0.0)) continue;
        const double r = d1.x * d2.y - d2.x * d1.y;
        glm::dvec3 ft(0.0), fb(0.0);
        if (std::abs(r) > 0.0 && std::isfinite(1.0 / r)) {
            ft = (e1 * d2.y - e2 * d1.y) / r;   // dP/du
            fb = -(e2 * d1.x - e1 * d2.x) / r;  // -dP/dv: glTF's v grows down the image
            const double lt = glm::length(ft), lb = glm::length(fb);
            ft = lt > 0.0 ? ft / lt : glm::dvec3(0.0);
            fb = lb > 0.0 ? fb / lb : glm::dvec3(0.0);
        }
        for (int c = 0; c < 3; ++c) {
            const glm::dvec3 a = glm::normalize(p[(c + 1) % 3] - p[c]), b = glm::normalize(p[(c + 2) % 3] - p[c]);
            const double angle = std::acos(std::clamp(glm::dot(a, b), -1.0, 1.0));
            if (!std::isfinite(angle)) continue;
            tan[i[c]] += ft * angle;
            bit[i[c]] += fb * angle;
            face_n[i[c]] += ng / area * angle;
        }
    }
    std::vector<glm::vec4> out(n);
    for (size_t v = 0; v < n; ++v) {
        glm::dvec3 nv = normals.empty() ? face_n[v] : glm::dvec3(normals[v]);
        const double ln = glm::length(nv);
        nv = ln > 0.0 ? nv / ln : glm::dvec3(0.0, 0.0, 1.0);
        glm::dvec3 t = tan[v] - nv * glm::dot(nv, tan[v]);
        double lt = glm::length(t);
        if (!(lt > 1e-12) || !std::isfinite(lt)) {
            // Any direction orthogonal to the normal.
            t = std::abs(nv.x) < 0.9 ? glm::cross(nv, glm::dvec3(1.0, 0.0, 0.0)) : glm::cross(nv, glm::dvec3(0.0, 1.0, 0.0));
            lt = glm::length(t);
        }
        t /= lt;
        const double w = glm::dot(glm::cross(nv, t), bit[v]) < 0.0 ? -1.0 : 1.0;
        out[v] = glm::vec4(glm::vec3(t), float(w));
    }
    return out;
}

}  // namespace relit
