// glTF 2.0 scene loader: .gltf (JSON; buffers as base64 `data:` URIs or files beside the .gltf)
// and .glb (binary container: 12-byte header, JSON chunk, optional BIN chunk). Every mesh
// primitive is flattened to world space into one relit::Mesh.
//
// Material mapping (glTF metallic-roughness to the cache's illumination model, docs/architecture.md
// "The cache", docs/textures.md; all values linear, each factor times its texture where given):
//
//   baseColor = baseColorFactor.rgb * baseColorTexture.rgb (sRGB decoded) * COLOR_0.rgb
//   alpha     = baseColorFactor.a * baseColorTexture.a * COLOR_0.a, used as alphaMode says:
//               OPAQUE ignores it, MASK keeps what has alpha >= alphaCutoff (default 0.5),
//               BLEND covers alpha of what lies behind (docs/baking.md, "Transparency")
//   metallic  = metallicFactor * metallicRoughnessTexture.b
//   rough     = roughnessFactor * metallicRoughnessTexture.g
//   F0        = 0.04, or ((ior - 1) / (ior + 1))^2 (KHR_materials_ior), times specularColorFactor *
//               specularColorTexture.rgb (capped at 1) and specularFactor * specularTexture.a
//               (KHR_materials_specular)
//   Kd    = baseColor * (1 - metallic)
//   Ks    = mix(F0, baseColor, metallic)
//   Kr    = Ks * (1 - rough)^2                                (mirror-like reflection fades with roughness)
//   Ke    = emissiveFactor * emissiveTexture.rgb (sRGB) * emissive_strength (KHR_materials_emissive_strength)
//   N     = the normalTexture's tangent-space normal (x, y times `scale`) in the frame of the
//           TANGENT attribute, or of tangents generated from the normal map's uv set (scene.hpp:
//           generate_tangents) when the file has none
//   ao    = baked ao * (1 + strength * (occlusionTexture.r - 1)); the occlusion alone when no
//           AO is baked (--ao-samples 0)
//   KHR_materials_clearcoat: an "add" layer (material.hpp) over the above, a dielectric coat
//           (Ks 0.04, Kd 0) of roughness clearcoatRoughnessFactor * clearcoatRoughnessTexture.g
//           covering clearcoatFactor * clearcoatTexture.r; clearcoatNormalTexture is not applied.
//
// Textures: PNG and JPEG images (engine/src/texture.cpp: libspng, TurboJPEG) from data: URIs, files
// beside the .gltf, or bufferViews (.glb); samplers' wrap modes and filters, mip-mapped
// minification over each sample's footprint (trilinear when the sampler gives no minFilter);
// texture coordinate sets 0 and 1; KHR_texture_transform (offset, rotation, scale, texCoord).
// A texture with texCoord > 1, or without a PNG/JPEG `source` (KTX2, WebP), is not applied
// (warned). Factors outside their spec range ([0,1], emissive >= 0) are clamped with a warning.
// A primitive without a material gets the glTF default material (spec, "Default Material":
// baseColor 1, metallic 1, roughness 1, no emission), built once and named "default".
// Each glTF material i becomes Scene::materials[i], named after the material or "material<i>".
//
// Supported:
//   - buffers: base64 data: URIs, relative file URIs (percent-decoded, relative to the .gltf's
//     folder), the GLB BIN chunk (buffer 0 without uri). Every file URI, of buffers and of
//     images, must resolve inside the allowed folder: the .gltf's folder, or the root the caller
//     gives (load_gltf's allowed_dir: the service's root), which must then hold the .gltf too.
//     Paths are resolved one component at a time, symlinks followed, looking at nothing outside
//     the folder; `..` above it, absolute paths and symlinks that lead out are refused
//     (ErrorKind::Io) naming the URI and nothing about its target;
//   - accessors: float POSITION / NORMAL / TANGENT / TEXCOORD_n / COLOR_0; unsigned byte/short
//     (normalized) for TEXCOORD_n and COLOR_0; with KHR_mesh_quantization also (signed or
//     unsigned, normalized or not) byte/short POSITION and TEXCOORD_n, normalized byte/short
//     NORMAL and TANGENT; unsigned byte/short/int for indices; byteOffset, bufferView byteStride;
//     sparse accessors (with or without a bufferView) for attributes. Every read is
//     bounds-checked against its bufferView and buffer before any byte is touched;
//   - primitives with mode 4 (triangles, the default), POSITION, optional NORMAL, TANGENT,
//     TEXCOORD_0, TEXCOORD_1, COLOR_0 and indices (non-indexed primitives get 0..n-1);
//   - the node hierarchy (matrix, or TRS with rotation as an xyzw quaternion) of the default
//     `scene`, else scene 0, else every root node when the file has no scenes. Normals go
//     through the inverse transpose and are renormalized, tangents through the matrix; a
//     transform with a negative determinant flips triangle winding so front faces stay
//     counter-clockwise (and the tangents' handedness);
//   - perspective cameras on nodes (camera_to_world = the node's world matrix with scale and
//     shear removed; yfov, znear; aspectRatio and zfar are not used by relit);
//   - KHR_lights_punctual: point, spot and directional lights on nodes become Scene::lights
//     (the baker does not use them; `relit rig from-gltf` and `relit bake --rig-out` turn them
//     into a rig: docs/gltf-lights.md);
//   - the extensions in kAppliedExtensions, which are the ones accepted in extensionsRequired.
//
// Skipped with a warning on stderr (the rest of the file still loads):
//   - primitives with another mode (points, lines, strips, fans) or without POSITION;
//   - primitives under a singular world transform (zero scale: no area, no normal);
//   - orthographic cameras (relit's Camera is a pinhole).
// Skipped with one warning naming them: extensions the file uses (extensionsUsed) but does not
// require, other than the applied ones.
// Ignored silently: skins, morph targets, animations, extras, COLOR_1 and TEXCOORD_2 and up,
// accessor min/max. UVs are kept as glTF stores them (origin top left).
//
// Refused with relit::Error (ErrorKind::Format, the message names the file and the accessor /
// buffer / image / mesh / node / camera): malformed JSON or GLB, missing or out-of-range
// references, reads outside a buffer, index values past the vertex count, sparse index
// accessors, accessors without a bufferView or sparse data, any other component type or
// normalization than listed above, node hierarchies that are not trees, extensionsRequired
// naming anything not applied, URIs with a scheme (http:, file:, ...), asset.version other
// than 2.x, and images that are not PNG or JPEG, are truncated or corrupt, or are larger than
// texture.hpp's limits. A file that cannot be opened or read, or is not a regular file, is
// ErrorKind::Io. Messages quote names and values from the JSON cut to 64 characters, and never
// the parser's excerpt of the input: a path named by someone else may not be glTF at all, and
// its content must not come back.
//
// Each primitive becomes an object named "<node path>/<mesh name>/<primitive index>": the names
// of the nodes from the scene's root down to the mesh's node joined by '/' (an unnamed node is
// "node<N>"), the mesh's name (else "mesh<N>"), the primitive's index: "Shelf/crate_01/Crate/0".
// Rigs link to them by glob (docs/lights.md, "linking").
//
// Cameras are named after the glTF camera, else its node, else "camera<N>" with N the glTF
// camera index; a repeated name gets "#2", "#3", ... appended. Cameras are listed in node
// traversal order (depth first, children in file order): the first is the default.
// If the file has no usable (perspective) camera, one named "auto" is synthesized: yfov 0.6,
// placed on +Z of the centre of the world-space bounding box of all meshes, looking down -Z at
// that centre, at the distance where the box's bounding sphere fits the vertical field of view
// (an empty scene gets a unit sphere at the origin).
#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string_view>
#include <string>
#include <utility>
#include <vector>

#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include "relit/error.hpp"
#include "relit/material.hpp"
#include "relit/scene.hpp"
#include "relit/texture.hpp"

namespace relit {

namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;

// glTF binary data is little-endian; the reader copies it straight into host values.
static_assert(std::endian::native == std::endian::little, "the glTF loader assumes a little-endian host");

constexpr uint32_t kGlbMagic = 0x46546C67;      // "glTF"
constexpr uint32_t kGlbChunkJson = 0x4E4F534A;  // "JSON"
constexpr uint32_t kGlbChunkBin = 0x004E4942;   // "BIN\0"

constexpr int kByte = 5120;
constexpr int kUnsignedByte = 5121;
constexpr int kShort = 5122;
constexpr int kUnsignedShort = 5123;
constexpr int kUnsignedInt = 5125;
constexpr int kFloat = 5126;

constexpr int kModeTriangles = 4;

const std::set<std::string> kAppliedExtensions = {
    "KHR_materials_emissive_strength", "KHR_lights_punctual", "KHR_texture_transform", "KHR_mesh_quantization",
    "KHR_materials_clearcoat",         "KHR_materials_specular", "KHR_materials_ior"};

// The glTF sampler enums.
constexpr int kNearest = 9728, kLinear = 9729;
constexpr int kNearestMipmapNearest = 9984, kLinearMipmapNearest = 9985, kNearestMipmapLinear = 9986,
              kLinearMipmapLinear = 9987;
constexpr int kClampToEdge = 33071, kMirroredRepeat = 33648, kRepeat = 10497;

uint32_t component_size(int type) {
    switch (type) {
        case kByte: case kUnsignedByte: return 1;
        case kShort: case kUnsignedShort: return 2;
        case kUnsignedInt: case kFloat: return 4;
        default: return 0;
    }
}

const char* component_name(int type) {
    switch (type) {
        case 5120: return "BYTE";
        case kUnsignedByte: return "UNSIGNED_BYTE";
        case 5122: return "SHORT";
        case kUnsignedShort: return "UNSIGNED_SHORT";
        case kUnsignedInt: return "UNSIGNED_INT";
        case kFloat: return "FLOAT";
        default: return "unknown";
    }
}

template <typename T>
T load_le(const uint8_t* p) {
    T v;
    std::memcpy(&v, p, sizeof v);
    return v;
}

std::string quoted_name(const json& obj) {
    auto it = obj.find("name");
    if (it == obj.end() || !it->is_string() || it->get_ref<const std::string&>().empty()) return "";
    return " '" + shown(it->get<std::string>()) + "'";
}

std::string name_of(const json& obj) {
    auto it = obj.find("name");
    return (it != obj.end() && it->is_string()) ? it->get<std::string>() : std::string();
}

// nlohmann's message without the bytes it quotes from the input ("; last read: '...'"): the
// input is a file that may not be glTF at all, and its content must not reach the message.
std::string json_message(const json::exception& e) {
    std::string m = e.what();
    if (const size_t cut = m.find("; last read:"); cut != std::string::npos) m.resize(cut);
    return m.size() > 200 ? m.substr(0, 200) + "..." : m;
}

// Reads a whole regular file. `label` is how the file is named in messages.
std::vector<uint8_t> read_file(const fs::path& file, const std::string& label) {
    std::error_code ec;
    if (fs::is_directory(file, ec)) throw fail(ErrorKind::Io, label, ": is a directory, not a file");
    // A FIFO would block and /dev/zero never ends: regular files only.
    if (fs::exists(file, ec) && !fs::is_regular_file(file, ec)) throw fail(ErrorKind::Io, label, ": not a regular file");
    std::ifstream in(file, std::ios::binary);
    if (!in) throw fail(ErrorKind::Io, label, ": cannot open (", std::strerror(errno), ")");
    in.seekg(0, std::ios::end);
    const std::streamoff size = in.tellg();
    if (size < 0) throw fail(ErrorKind::Io, label, ": cannot determine the file size");
    in.seekg(0, std::ios::beg);
    std::vector<uint8_t> data(static_cast<size_t>(size));
    if (size > 0 && !in.read(reinterpret_cast<char*>(data.data()), size))
        throw fail(ErrorKind::Io, label, ": read failed after ", in.gcount(), " of ", size, " bytes");
    return data;
}

// Whether `p` is `root` or lies inside it, comparing whole components (both lexically normal).
bool is_within(const fs::path& p, const fs::path& root) {
    auto q = p.begin();
    for (auto r = root.begin(); r != root.end(); ++r, ++q)
        if (q == p.end() || *q != *r) return false;
    return true;
}

// Resolves `rel` from the folder `from` (canonical, inside `allowed`, which is canonical too)
// the way the kernel would, one component at a time, and returns the path with every symlink
// replaced, or nullopt as soon as it would leave `allowed`: a `..` above it, an absolute path,
// a symlink whose target lies outside. Only paths inside `allowed` are ever looked at, so the
// answer says nothing about what exists outside it. Throws Io after 40 symlinks (a loop).
std::optional<fs::path> resolve_beneath(const fs::path& allowed, fs::path from, const fs::path& rel,
                                        const std::string& label) {
    if (rel.is_absolute() || rel.has_root_name() || rel.has_root_directory()) return std::nullopt;
    std::deque<fs::path> pending(rel.begin(), rel.end());
    int links = 0;
    fs::path cur = std::move(from);
    while (!pending.empty()) {
        const fs::path c = pending.front();
        pending.pop_front();
        if (c.empty() || c == ".") continue;
        if (c == "..") {
            if (cur == allowed) return std::nullopt;
            cur = cur.parent_path();
            continue;
        }
        const fs::path next = cur / c;
        std::error_code ec;
        if (!fs::is_symlink(fs::symlink_status(next, ec))) {
            cur = next;  // a file, a folder, or nothing (opening it will say so)
            continue;
        }
        if (++links > 40) throw fail(ErrorKind::Io, label, ": too many levels of symbolic links");
        fs::path target = fs::read_symlink(next, ec);
        if (ec) {
            cur = next;
            continue;
        }
        if (target.is_absolute()) {
            target = target.lexically_normal();
            if (!is_within(target, allowed)) return std::nullopt;
            cur = allowed;
            target = target.lexically_relative(allowed);
        }
        pending.insert(pending.begin(), target.begin(), target.end());
    }
    return cur;
}

// RFC 4648 base64, standard alphabet, optional '=' padding, no whitespace (glTF data URIs).
std::optional<std::vector<uint8_t>> decode_base64(std::string_view s) {
    while (!s.empty() && s.back() == '=') s.remove_suffix(1);
    auto value = [](char c) -> int {
        if (c >= 'A' && c <= 'Z') return c - 'A';
        if (c >= 'a' && c <= 'z') return c - 'a' + 26;
        if (c >= '0' && c <= '9') return c - '0' + 52;
        if (c == '+') return 62;
        if (c == '/') return 63;
        return -1;
    };
    if (s.size() % 4 == 1) return std::nullopt;
    std::vector<uint8_t> out;
    out.reserve(s.size() / 4 * 3 + 2);
    uint32_t acc = 0;
    int bits = 0;
    for (char c : s) {
        const int v = value(c);
        if (v < 0) return std::nullopt;
        acc = (acc << 6) | static_cast<uint32_t>(v);
        bits += 6;
        if (bits >= 8) {
            bits -= 8;
            out.push_back(static_cast<uint8_t>((acc >> bits) & 0xFF));
        }
    }
    return out;
}

std::optional<std::string> percent_decode(const std::string& s) {
    std::string out;
    out.reserve(s.size());
    auto hex = [](char c) -> int {
        if (c >= '0' && c <= '9') return c - '0';
        if (c >= 'a' && c <= 'f') return c - 'a' + 10;
        if (c >= 'A' && c <= 'F') return c - 'A' + 10;
        return -1;
    };
    for (size_t i = 0; i < s.size(); ++i) {
        if (s[i] != '%') {
            out += s[i];
            continue;
        }
        if (i + 2 >= s.size() || hex(s[i + 1]) < 0 || hex(s[i + 2]) < 0) return std::nullopt;
        out += static_cast<char>(hex(s[i + 1]) * 16 + hex(s[i + 2]));
        i += 2;
    }
    return out;
}

// A URI scheme is two or more letters/digits/+-. before ':' (one letter would be a drive).
bool has_scheme(const std::string& uri) {
    const size_t colon = uri.find(':');
    if (colon == std::string::npos || colon < 2) return false;
    if (!std::isalpha(static_cast<unsigned char>(uri[0]))) return false;
    for (size_t i = 0; i < colon; ++i) {
        const unsigned char c = static_cast<unsigned char>(uri[i]);
        if (!std::isalnum(c) && c != '+' && c != '-' && c != '.') return false;
    }
    return true;
}

// Where an accessor's elements lie, after every bound has been checked.
struct AccessorView {
    const uint8_t* data = nullptr;  // first element; null: every element is zero (a sparse accessor without a bufferView)
    uint64_t stride = 0;            // bytes between elements
    uint64_t count = 0;
    int component_type = 0;
    uint32_t components = 0;
    bool normalized = false;

    // Component c of element i as a float; normalized integers map to [0, 1] (unsigned) or
    // [-1, 1] (signed, max(c / MAX, -1): glTF spec, "Animations"/KHR_mesh_quantization).
    float get(uint64_t i, uint32_t c) const {
        if (!data) return 0.0f;
        return value(data + i * stride + c * component_size(component_type), component_type, normalized);
    }
    static float value(const uint8_t* p, int type, bool normalized) {
        switch (type) {
            case kFloat: return load_le<float>(p);
            case kUnsignedByte: return normalized ? load_le<uint8_t>(p) / 255.0f : load_le<uint8_t>(p);
            case kUnsignedShort: return normalized ? load_le<uint16_t>(p) / 65535.0f : load_le<uint16_t>(p);
            case kByte: return normalized ? std::max(load_le<int8_t>(p) / 127.0f, -1.0f) : load_le<int8_t>(p);
            case kShort: return normalized ? std::max(load_le<int16_t>(p) / 32767.0f, -1.0f) : load_le<int16_t>(p);
            default: return static_cast<float>(load_le<uint32_t>(p));
        }
    }
    uint32_t get_uint(uint64_t i) const {
        if (!data) return 0;
        return uint_value(data + i * stride, component_type);
    }
    static uint32_t uint_value(const uint8_t* p, int type) {
        switch (type) {
            case kUnsignedByte: return load_le<uint8_t>(p);
            case kUnsignedShort: return load_le<uint16_t>(p);
            default: return load_le<uint32_t>(p);
        }
    }
};

// What an accessor may be for one use (POSITION, NORMAL, ...): its types, and the
// (componentType, normalized) pairs allowed by the core spec and, when the file uses it, by
// KHR_mesh_quantization.
struct AccessorRule {
    std::vector<const char*> types;                // "SCALAR", "VEC2", "VEC3", "VEC4"
    std::vector<std::pair<int, bool>> components;  // allowed (componentType, normalized) pairs
    std::vector<std::pair<int, bool>> quantized;   // allowed in addition under KHR_mesh_quantization
};

const AccessorRule kRulePosition{{"VEC3"}, {{kFloat, false}},
                                 {{kByte, false}, {kByte, true}, {kUnsignedByte, false}, {kUnsignedByte, true},
                                  {kShort, false}, {kShort, true}, {kUnsignedShort, false}, {kUnsignedShort, true}}};
const AccessorRule kRuleNormal{{"VEC3"}, {{kFloat, false}}, {{kByte, true}, {kShort, true}}};
const AccessorRule kRuleTangent{{"VEC4"}, {{kFloat, false}}, {{kByte, true}, {kShort, true}}};
const AccessorRule kRuleTexcoord{{"VEC2"}, {{kFloat, false}, {kUnsignedByte, true}, {kUnsignedShort, true}},
                                 {{kByte, false}, {kByte, true}, {kUnsignedByte, false}, {kShort, false}, {kShort, true},
                                  {kUnsignedShort, false}}};
const AccessorRule kRuleIndices{{"SCALAR"}, {{kUnsignedByte, false}, {kUnsignedShort, false}, {kUnsignedInt, false}}, {}};
const AccessorRule kRuleColor{{"VEC3", "VEC4"}, {{kFloat, false}, {kUnsignedByte, true}, {kUnsignedShort, true}}, {}};

class Loader {
public:
    Loader(std::string path, const std::string& allowed_dir) : path_(std::move(path)) {
        std::error_code ec;
        if (allowed_dir.empty()) {
            // The scene file's own folder (as named: a symlinked scene reads beside the link).
            fs::path parent = fs::path(path_).parent_path();
            allowed_ = fs::canonical(parent.empty() ? fs::path(".") : parent, ec);
            if (ec) throw fail(ErrorKind::Io, path_, ": cannot open (", ec.message(), ")");
            dir_ = allowed_;
            file_ = path_;
            return;
        }
        allowed_ = fs::canonical(allowed_dir, ec);
        if (ec || !fs::is_directory(allowed_))
            throw fail(ErrorKind::InvalidArgument, "allowed folder ", allowed_dir, " is not a folder");
        // The scene itself must lie inside too (a path named by a client or by a cache header).
        const fs::path abs = fs::absolute(path_, ec).lexically_normal();
        std::optional<fs::path> resolved;
        if (!ec && is_within(abs, allowed_))
            resolved = resolve_beneath(allowed_, allowed_, abs.lexically_relative(allowed_), path_);
        if (!resolved) throw fail(ErrorKind::Io, path_, ": the scene file is outside the allowed folder");
        file_ = *resolved;
        dir_ = file_.parent_path();
    }

    Scene load() {
        {
            const std::vector<uint8_t> file = read_file(file_, path_);
            hasher_.add(file.data(), file.size());
            parse_container(file);  // the file's bytes are freed once parsed
        }
        if (!doc_.is_object()) throw bad("the top-level JSON value is not an object");
        check_asset();
        check_required_extensions();
        warn_unused_extensions();
        quantization_ = declares_extension("KHR_mesh_quantization");
        buffers_.resize(top_array("buffers").size());
        external_hashes_.resize(buffers_.size());
        check_image_uris();

        scene_.source = path_;
        load_materials();
        traverse_nodes();
        if (scene_.cameras.empty()) add_auto_camera();
        scene_.validate(path_);
        // The content hash: the file's bytes, then each external buffer file it loaded, in
        // buffer order (data: URIs and the GLB BIN chunk are part of the file already).
        for (size_t i = 0; i < external_hashes_.size(); ++i)
            if (external_hashes_[i]) {
                hasher_.add_u64(i);
                hasher_.add_u64(*external_hashes_[i]);
            }
        // Then each image file read, in the order read (materials in file order).
        for (const auto& [index, hash] : image_hashes_) {
            hasher_.add_string("image");
            hasher_.add_u64(index);
            hasher_.add_u64(hash);
        }
        scene_.content_hash = hasher_.hex();
        return std::move(scene_);
    }

private:
    std::string path_;  // as given, for messages
    fs::path allowed_;  // canonical: every file the scene names must lie inside
    fs::path file_;     // the scene file to open (resolved inside allowed_)
    fs::path dir_;      // the folder its relative URIs start from
    json doc_;
    bool is_glb_ = false;
    std::optional<std::vector<uint8_t>> glb_bin_;
    std::vector<std::optional<std::vector<uint8_t>>> buffers_;  // loaded on first use
    ContentHasher hasher_;                                     // over the .gltf/.glb bytes
    std::vector<std::optional<uint64_t>> external_hashes_;     // per buffer read from its own file
    Scene scene_;
    std::optional<uint32_t> default_material_;
    std::set<std::string> camera_names_;
    std::set<std::string> light_names_;
    bool quantization_ = false;  // KHR_mesh_quantization: more accessor component types
    std::map<size_t, int> normal_sets_;  // material index -> uv set its normal map reads (tangents are made for it)
    // Decoded images (by glTF image index) and textures made of them (by texture index, colour
    // space), each read once however many materials use it.
    std::vector<std::optional<Image8>> images_;
    std::map<std::pair<uint64_t, bool>, std::shared_ptr<const Texture>> textures_;
    std::vector<std::pair<uint64_t, uint64_t>> image_hashes_;  // (image index, hash) of image files read
    uint64_t image_bytes_ = 0;                                 // decoded so far

    template <typename... Args>
    Error bad(const Args&... args) const {
        return fail(ErrorKind::Format, path_, ": ", args...);
    }
    template <typename... Args>
    void warn(const Args&... args) const {
        std::ostringstream os;
        (os << ... << args);
        std::cerr << "relit: warning: " << path_ << ": " << os.str() << "\n";
    }

    // ---- the container --------------------------------------------------------------------

    void parse_container(const std::vector<uint8_t>& file) {
        std::string ext = fs::path(path_).extension().string();
        std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
        const bool glb_magic = file.size() >= 4 && load_le<uint32_t>(file.data()) == kGlbMagic;
        if (glb_magic) {
            parse_glb(file);
            return;
        }
        if (ext == ".glb")
            throw bad("not a GLB file (", file.size() < 4 ? "shorter than its 4-byte magic" : "the magic is not 'glTF'", ")");
        parse_json(file.data(), file.data() + file.size(), "");
    }

    void parse_json(const uint8_t* begin, const uint8_t* end, const char* where) {
        try {
            doc_ = json::parse(begin, end);
        } catch (const json::exception& e) {
            throw bad(where, "not valid glTF JSON (", json_message(e), ")");
        }
    }

    // GLB: header {magic, version, length}, then chunks {length, type, data}; the first is JSON,
    // an optional BIN chunk follows, unknown chunk types are skipped (glTF 2.0 spec, "GLB File Format").
    void parse_glb(const std::vector<uint8_t>& file) {
        is_glb_ = true;
        const uint64_t size = file.size();
        if (size < 12) throw bad("truncated GLB: ", size, " bytes is shorter than the 12-byte header");
        const uint32_t version = load_le<uint32_t>(file.data() + 4);
        const uint32_t length = load_le<uint32_t>(file.data() + 8);
        if (version != 2) throw bad("GLB container version ", version, " (only version 2 is supported)");
        if (length > size)
            throw bad("truncated GLB: the header says ", length, " bytes but the file has ", size);
        if (length < size)
            throw bad("GLB length mismatch: the header says ", length, " bytes but the file has ", size);
        uint64_t offset = 12;
        int index = 0;
        bool have_json = false;
        while (offset < length) {
            if (length - offset < 8)
                throw bad("truncated GLB: ", length - offset, " trailing bytes after chunk ", index - 1,
                          " are too few for a chunk header");
            const uint32_t chunk_length = load_le<uint32_t>(file.data() + offset);
            const uint32_t chunk_type = load_le<uint32_t>(file.data() + offset + 4);
            offset += 8;
            if (chunk_length > length - offset)
                throw bad("truncated GLB: chunk ", index, " of ", chunk_length, " bytes at offset ", offset,
                          " runs past the end of the file (", length, " bytes)");
            const uint8_t* data = file.data() + offset;
            if (index == 0) {
                if (chunk_type != kGlbChunkJson) throw bad("GLB chunk 0 is not a JSON chunk");
                parse_json(data, data + chunk_length, "GLB JSON chunk: ");
                have_json = true;
            } else if (chunk_type == kGlbChunkJson) {
                throw bad("GLB chunk ", index, " is a second JSON chunk");
            } else if (chunk_type == kGlbChunkBin) {
                if (index != 1) throw bad("GLB chunk ", index, ": the BIN chunk must directly follow the JSON chunk");
                glb_bin_.emplace(data, data + chunk_length);
            }
            offset += chunk_length;
            ++index;
        }
        if (!have_json) throw bad("GLB file has no JSON chunk");
    }

    // ---- JSON access with located messages -----------------------------------------------

    // doc_[key] as an array; an empty array when absent.
    const json& top_array(const char* key) const {
        static const json empty = json::array();
        auto it = doc_.find(key);
        if (it == doc_.end()) return empty;
        if (!it->is_array()) throw bad("'", key, "' is not an array");
        return *it;
    }

    // doc_[key][index] as an object; `who` says who referred to it.
    const json& element(const char* key, uint64_t index, const std::string& who) const {
        const json& arr = top_array(key);
        if (index >= arr.size())
            throw bad(who, " refers to ", key, " ", index, " but the file has ", arr.size());
        const json& e = arr[index];
        if (!e.is_object()) throw bad(key, " ", index, " is not an object");
        return e;
    }

    static const json* find(const json& obj, const char* key) {
        auto it = obj.find(key);
        return it == obj.end() ? nullptr : &*it;
    }

    uint64_t get_uint(const json& obj, const char* key, const std::string& where, std::optional<uint64_t> def = {}) const {
        const json* v = find(obj, key);
        if (!v) {
            if (def) return *def;
            throw bad(where, ": '", key, "' is missing");
        }
        if (v->is_number_unsigned()) return v->get<uint64_t>();
        if (v->is_number_integer() && v->get<int64_t>() >= 0) return static_cast<uint64_t>(v->get<int64_t>());
        throw bad(where, ": '", key, "' is not a non-negative integer (", shown(v->dump()), ")");
    }

    double get_number(const json& obj, const char* key, const std::string& where, std::optional<double> def = {}) const {
        const json* v = find(obj, key);
        if (!v) {
            if (def) return *def;
            throw bad(where, ": '", key, "' is missing");
        }
        if (!v->is_number()) throw bad(where, ": '", key, "' is not a number (", shown(v->dump()), ")");
        return v->get<double>();
    }

    std::string get_string(const json& obj, const char* key, const std::string& where, std::optional<std::string> def = {}) const {
        const json* v = find(obj, key);
        if (!v) {
            if (def) return *def;
            throw bad(where, ": '", key, "' is missing");
        }
        if (!v->is_string()) throw bad(where, ": '", key, "' is not a string (", shown(v->dump()), ")");
        return v->get<std::string>();
    }

    const json& get_object(const json& obj, const char* key, const std::string& where) const {
        static const json empty = json::object();
        const json* v = find(obj, key);
        if (!v) return empty;
        if (!v->is_object()) throw bad(where, ": '", key, "' is not an object");
        return *v;
    }

    // A fixed-size array of numbers, or nullopt when absent.
    std::optional<std::vector<double>> get_numbers(const json& obj, const char* key, size_t n, const std::string& where) const {
        const json* v = find(obj, key);
        if (!v) return std::nullopt;
        if (!v->is_array() || v->size() != n) throw bad(where, ": '", key, "' is not an array of ", n, " numbers");
        std::vector<double> out;
        for (const json& x : *v) {
            if (!x.is_number()) throw bad(where, ": '", key, "' is not an array of ", n, " numbers");
            out.push_back(x.get<double>());
        }
        return out;
    }

    // ---- header checks -----------------------------------------------------------------

    void check_asset() const {
        const json* asset = find(doc_, "asset");
        if (!asset || !asset->is_object()) throw bad("'asset' is missing (not a glTF 2.0 file?)");
        const std::string version = get_string(*asset, "version", "asset");
        if (version.rfind("2.", 0) != 0) throw bad("glTF version '", shown(version), "' (only 2.x is supported)");
        const std::string min_version = get_string(*asset, "minVersion", "asset", std::string("2.0"));
        if (min_version != "2.0") throw bad("asset.minVersion '", shown(min_version), "' (only 2.0 is supported)");
    }

    // The names in the file's `key` list ("extensionsRequired", "extensionsUsed") that relit
    // does not apply, quoted and joined; "" when none or no such list.
    std::string unapplied_extensions(const char* key) const {
        const json* list = find(doc_, key);
        if (!list) return "";
        if (!list->is_array()) throw bad("'", key, "' is not an array");
        std::string out;
        for (const json& e : *list) {
            if (!e.is_string()) throw bad("'", key, "' holds a non-string (", shown(e.dump()), ")");
            if (!kAppliedExtensions.count(e.get<std::string>())) out += (out.empty() ? "" : ", ") + shown(e.get<std::string>());
        }
        return out;
    }

    bool declares_extension(const char* name) const {
        for (const char* key : {"extensionsUsed", "extensionsRequired"}) {
            const json* list = find(doc_, key);
            if (list && list->is_array())
                for (const json& e : *list)
                    if (e.is_string() && e.get<std::string>() == name) return true;
        }
        return false;
    }

    void check_required_extensions() const {
        const std::string unknown = unapplied_extensions("extensionsRequired");
        if (!unknown.empty()) {
            std::string supported;
            for (const std::string& e : kAppliedExtensions) supported += (supported.empty() ? "" : ", ") + e;
            throw bad("requires unsupported glTF extension(s): ", unknown, " (relit supports: ", supported, ")");
        }
    }

    // Extensions the file uses but does not require, and relit does not apply, are named in
    // one warning: the file loads as if they were absent, which the glTF spec allows.
    void warn_unused_extensions() const {
        const std::string skipped = unapplied_extensions("extensionsUsed");
        if (!skipped.empty()) warn("uses glTF extension(s) relit does not apply: ", skipped, "; the file loads without them");
    }

    // ---- buffers and accessors ---------------------------------------------------------

    // What a buffer's or an image's `uri` holds: a base64 data: URI's bytes, or a file's inside
    // the allowed folder, with the FNV hash of every byte of it (the scene's content hash).
    // `label` is how messages name the file: "<scene>: <where> (URI '<uri>')".
    struct UriBytes {
        std::vector<uint8_t> bytes;
        std::optional<uint64_t> file_hash;  // none for a data: URI (part of the scene file)
        std::string label;
    };
    UriBytes uri_bytes(const json& uri, const std::string& where) const {
        if (!uri.is_string()) throw bad(where, ": 'uri' is not a string");
        const std::string& u = uri.get_ref<const std::string&>();
        UriBytes out;
        out.label = path_ + ": " + where;
        if (u.rfind("data:", 0) == 0) {
            out.bytes = data_uri_bytes(u, where);
            return out;
        }
        const fs::path file = file_uri(u, where);
        out.label += " (URI '" + shown(u) + "')";
        out.bytes = read_file(file, out.label);
        ContentHasher h;
        h.add_u64(out.bytes.size());
        h.add(out.bytes.data(), out.bytes.size());
        out.file_hash = h.value();
        return out;
    }

    // The bytes of buffer `index` (at least its byteLength), loaded on first use.
    const std::vector<uint8_t>& buffer(uint64_t index, const std::string& who) {
        const json& b = element("buffers", index, who);
        if (buffers_[index]) return *buffers_[index];
        const std::string where = "buffer " + std::to_string(index) + quoted_name(b);
        const uint64_t byte_length = get_uint(b, "byteLength", where);
        std::vector<uint8_t> data;
        const json* uri_json = find(b, "uri");
        if (!uri_json) {
            if (!is_glb_ || index != 0) throw bad(where, " has no uri (only buffer 0 of a .glb may use the BIN chunk)");
            if (!glb_bin_) throw bad(where, " refers to the GLB BIN chunk but the file has none");
            data = std::move(*glb_bin_);  // only buffer 0 uses it, and buffers_ caches the result
        } else {
            UriBytes got = uri_bytes(*uri_json, where);  // hashed whole, before it is cut to byteLength
            data = std::move(got.bytes);
            external_hashes_[index] = got.file_hash;
        }
        if (data.size() < byte_length)
            throw bad(where, ": byteLength is ", byte_length, " but its data has only ", data.size(), " bytes");
        data.resize(byte_length);  // reads are bounded by byteLength, not by padding after it
        buffers_[index] = std::move(data);
        return *buffers_[index];
    }

    // A file URI (relative, percent-encoded) as the file to open inside allowed_. The refusal
    // names the URI only: nothing about the file it leads to (its size, whether it exists).
    fs::path file_uri(const std::string& uri, const std::string& where) const {
        if (has_scheme(uri))
            throw bad(where, ": URI '", shown(uri), "' has a scheme (only data: URIs and relative file paths are supported)");
        auto decoded = percent_decode(uri);
        if (!decoded) throw bad(where, ": URI '", shown(uri), "' has an invalid percent escape");
        if (decoded->find('\0') != std::string::npos) throw bad(where, ": URI '", shown(uri), "' holds a NUL byte");
        const auto file = resolve_beneath(allowed_, dir_, fs::path(*decoded), path_ + ": " + where);
        if (!file)
            throw fail(ErrorKind::Io, path_, ": ", where, ": URI '", shown(uri),
                       "' is outside the allowed folder (the scene's folder, or the service's root)");
        return *file;
    }

    // Every image's file URI follows the buffers' rule, used by a material or not: a scene
    // naming a file outside its folder is refused however it is used.
    void check_image_uris() const {
        const json& images = top_array("images");
        for (size_t i = 0; i < images.size(); ++i) {
            if (!images[i].is_object()) throw bad("images ", i, " is not an object");
            const json* uri = find(images[i], "uri");
            if (!uri) continue;
            const std::string where = "image " + std::to_string(i) + quoted_name(images[i]);
            if (!uri->is_string()) throw bad(where, ": 'uri' is not a string");
            const std::string& u = uri->get_ref<const std::string&>();
            if (u.rfind("data:", 0) == 0) continue;
            file_uri(u, where);
        }
    }

    // Bytes [offset, offset + bytes) of bufferView `view_index`, checked against the view and
    // its buffer; `stride` is the view's byteStride (0 when absent, checked to be a multiple
    // of 4 in [4, 252]).
    struct ViewBytes {
        const uint8_t* data;
        uint64_t length;  // of the view, from `offset`
        uint64_t stride;
    };
    ViewBytes view_bytes(uint64_t view_index, uint64_t offset, const std::string& where) {
        const json& bv = element("bufferViews", view_index, where);
        const std::string view_where = "bufferView " + std::to_string(view_index) + quoted_name(bv) + " (used by " + where + ")";
        const uint64_t buffer_index = get_uint(bv, "buffer", view_where);
        const uint64_t view_offset = get_uint(bv, "byteOffset", view_where, 0);
        const uint64_t view_length = get_uint(bv, "byteLength", view_where);
        const std::vector<uint8_t>& buf = buffer(buffer_index, view_where);
        if (view_offset > buf.size() || view_length > buf.size() - view_offset)
            throw bad(view_where, ": bytes [", view_offset, ", ", view_offset + view_length, ") lie outside buffer ",
                      buffer_index, " (", buf.size(), " bytes)");
        if (offset > view_length)
            throw bad(where, ": byteOffset ", offset, " runs out of bounds of bufferView ", view_index, " (", view_length, " bytes)");
        uint64_t stride = 0;
        if (find(bv, "byteStride")) {
            stride = get_uint(bv, "byteStride", view_where);
            if (stride < 4 || stride > 252 || stride % 4 != 0)
                throw bad(view_where, ": byteStride ", stride, " is not a multiple of 4 in [4, 252]");
        }
        return {buf.data() + view_offset + offset, view_length - offset, stride};
    }

    // Whether `count` elements of `size` bytes, `stride` apart, fit in `length` bytes (no overflow).
    static bool elements_fit(uint64_t count, uint64_t size, uint64_t stride, uint64_t length) {
        return count == 0 || (size <= length && (count - 1) <= (length - size) / stride);
    }

    // Resolves and bounds-checks accessor `index` for one use. `who` names the use
    // ("mesh 0 'Quad' primitive 1 POSITION"). A sparse accessor is refused unless `sparse`
    // is given: then its substitution is returned there (the dense view reads zeros where
    // the accessor has no bufferView).
    struct Sparse {
        uint64_t count = 0;
        const uint8_t* indices = nullptr;
        int index_type = 0;
        const uint8_t* values = nullptr;  // tightly packed elements
    };
    AccessorView accessor(uint64_t index, const std::string& who, const AccessorRule& rule, Sparse* sparse = nullptr) {
        const json& a = element("accessors", index, who);
        const std::string where = "accessor " + std::to_string(index) + quoted_name(a) + " (" + who + ")";
        if (find(a, "sparse") && !sparse) throw bad(where, ": sparse accessors are not supported here");
        if (!find(a, "bufferView") && !find(a, "sparse"))
            throw bad(where, ": accessors without a bufferView (all zeros) are not supported here");

        AccessorView v;
        const uint64_t ct = get_uint(a, "componentType", where);
        v.component_type = ct <= 0xFFFF ? static_cast<int>(ct) : 0;
        const json* norm = find(a, "normalized");
        if (norm && !norm->is_boolean()) throw bad(where, ": 'normalized' is not a boolean");
        v.normalized = norm && norm->get<bool>();
        const std::string type = get_string(a, "type", where);
        if (std::none_of(rule.types.begin(), rule.types.end(), [&](const char* t) { return type == t; })) {
            std::string list;
            for (const char* t : rule.types) list += (list.empty() ? "" : " or ") + std::string(t);
            throw bad(where, ": type is ", shown(type), " but ", list, " is required");
        }
        v.components = type == "SCALAR" ? 1 : type == "VEC2" ? 2 : type == "VEC3" ? 3 : 4;
        auto listed = [&](const std::vector<std::pair<int, bool>>& pairs) {
            return std::any_of(pairs.begin(), pairs.end(),
                               [&](const auto& p) { return p.first == v.component_type && p.second == v.normalized; });
        };
        if (!listed(rule.components) && !(quantization_ && listed(rule.quantized))) {
            std::string list;
            auto add = [&](const std::vector<std::pair<int, bool>>& pairs) {
                for (const auto& [t, n] : pairs)
                    list += (list.empty() ? "" : ", ") + std::string(n ? "normalized " : "") + component_name(t);
            };
            add(rule.components);
            if (quantization_) add(rule.quantized);
            const bool needs_quantization = !quantization_ && listed(rule.quantized);
            throw bad(where, ": componentType ", ct, " (", component_name(v.component_type), v.normalized ? ", normalized" : "",
                      ") is not supported here (expected ", list, ")",
                      needs_quantization ? "; it is allowed by KHR_mesh_quantization, which the file does not use" : "");
        }
        v.count = get_uint(a, "count", where);
        // A bufferView bounds the count by its bytes; an accessor of sparse data only has none,
        // and its zeros are allocated: bound it (64 M elements, a 1 GiB VEC4 float attribute).
        constexpr uint64_t kMostSparseOnly = uint64_t(1) << 26;
        if (!find(a, "bufferView") && v.count > kMostSparseOnly)
            throw bad(where, ": count ", v.count, " of an accessor without a bufferView is more than ", kMostSparseOnly);
        const uint64_t element_size = uint64_t{component_size(v.component_type)} * v.components;
        v.stride = element_size;
        if (find(a, "bufferView")) {
            const uint64_t view_index = get_uint(a, "bufferView", where);
            const ViewBytes view = view_bytes(view_index, get_uint(a, "byteOffset", where, 0), where);
            if (view.stride) {
                if (view.stride < element_size)
                    throw bad(where, ": byteStride ", view.stride, " of bufferView ", view_index,
                              " is smaller than an element (", element_size, " bytes)");
                v.stride = view.stride;
            }
            if (!elements_fit(v.count, element_size, v.stride, view.length))
                throw bad(where, ": ", v.count, " elements of ", element_size, " bytes (stride ", v.stride,
                          ") run out of bounds of bufferView ", view_index, " (", view.length, " bytes after byteOffset)");
            v.data = view.data;
        }
        if (const json* sp = find(a, "sparse")) {
            const std::string sw = where + " sparse";
            if (!sp->is_object()) throw bad(sw, ": not an object");
            Sparse& out = *sparse;
            out.count = get_uint(*sp, "count", sw);
            if (out.count == 0 || out.count > v.count)
                throw bad(sw, ": count ", out.count, " is not in [1, ", v.count, "] (the accessor's count)");
            const json* idx = find(*sp, "indices");
            const json* val = find(*sp, "values");
            if (!idx || !idx->is_object() || !val || !val->is_object()) throw bad(sw, ": 'indices' or 'values' is missing");
            const uint64_t it = get_uint(*idx, "componentType", sw + " indices");
            if (it != kUnsignedByte && it != kUnsignedShort && it != kUnsignedInt)
                throw bad(sw, " indices: componentType ", it, " is not UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT");
            out.index_type = static_cast<int>(it);
            const ViewBytes iv = view_bytes(get_uint(*idx, "bufferView", sw + " indices"),
                                            get_uint(*idx, "byteOffset", sw + " indices", 0), sw + " indices");
            const ViewBytes vv = view_bytes(get_uint(*val, "bufferView", sw + " values"),
                                            get_uint(*val, "byteOffset", sw + " values", 0), sw + " values");
            const uint64_t isize = component_size(out.index_type);
            if (!elements_fit(out.count, isize, isize, iv.length))
                throw bad(sw, ": ", out.count, " indices run out of bounds of their bufferView");
            if (!elements_fit(out.count, element_size, element_size, vv.length))
                throw bad(sw, ": ", out.count, " values run out of bounds of their bufferView");
            out.indices = iv.data;
            out.values = vv.data;
            for (uint64_t k = 0; k < out.count; ++k) {
                const uint32_t target = AccessorView::uint_value(out.indices + k * isize, out.index_type);
                if (target >= v.count)
                    throw bad(sw, ": index ", target, " (element ", k, ") is out of range (", v.count, " elements)");
            }
        }
        return v;
    }

    // An attribute accessor as `components` floats per element, sparse substitutions applied.
    std::vector<float> read_floats(uint64_t index, const std::string& who, const AccessorRule& rule, uint32_t* components = nullptr) {
        Sparse sparse;
        const AccessorView v = accessor(index, who, rule, &sparse);
        std::vector<float> out(v.count * v.components);
        for (uint64_t i = 0; i < v.count; ++i)
            for (uint32_t c = 0; c < v.components; ++c) out[i * v.components + c] = v.get(i, c);
        const uint64_t isize = component_size(sparse.index_type);
        const uint64_t csize = component_size(v.component_type);
        for (uint64_t k = 0; k < sparse.count; ++k) {
            const uint64_t i = AccessorView::uint_value(sparse.indices + k * isize, sparse.index_type);
            for (uint32_t c = 0; c < v.components; ++c)
                out[i * v.components + c] =
                    AccessorView::value(sparse.values + (k * v.components + c) * csize, v.component_type, v.normalized);
        }
        if (components) *components = v.components;
        return out;
    }

    std::vector<glm::vec3> read_vec3(uint64_t index, const std::string& who, const AccessorRule& rule) {
        const std::vector<float> f = read_floats(index, who, rule);
        std::vector<glm::vec3> out(f.size() / 3);
        for (size_t i = 0; i < out.size(); ++i) out[i] = {f[3 * i], f[3 * i + 1], f[3 * i + 2]};
        return out;
    }

    std::vector<glm::vec4> read_vec4(uint64_t index, const std::string& who, const AccessorRule& rule) {
        const std::vector<float> f = read_floats(index, who, rule);
        std::vector<glm::vec4> out(f.size() / 4);
        for (size_t i = 0; i < out.size(); ++i) out[i] = {f[4 * i], f[4 * i + 1], f[4 * i + 2], f[4 * i + 3]};
        return out;
    }

    std::vector<glm::vec2> read_texcoord(uint64_t index, const std::string& who) {
        const std::vector<float> f = read_floats(index, who, kRuleTexcoord);
        std::vector<glm::vec2> out(f.size() / 2);
        for (size_t i = 0; i < out.size(); ++i) out[i] = {f[2 * i], f[2 * i + 1]};
        return out;
    }

    // COLOR_0 per vertex: its rgb, and its alpha (empty for a VEC3 colour: alpha 1). Each value
    // is checked to be in [0, 1] (normalized integers are; a float may not be).
    void read_vertex_colors(uint64_t index, const std::string& who, std::vector<glm::vec3>& rgb, std::vector<float>& alpha) {
        uint32_t n = 0;
        const std::vector<float> f = read_floats(index, who, kRuleColor, &n);
        const size_t count = n ? f.size() / n : 0;
        for (size_t k = 0; k < f.size(); ++k)
            if (!(f[k] >= 0.0f && f[k] <= 1.0f))
                throw bad("accessor ", index, " (", who, "): ", (k % n == 3 ? "alpha " : "colour component "), f[k],
                          " of element ", k / n, " is outside [0, 1]");
        rgb.resize(count);
        for (size_t i = 0; i < count; ++i) rgb[i] = {f[i * n], f[i * n + 1], f[i * n + 2]};
        alpha.clear();
        if (n == 4) {
            alpha.resize(count);
            for (size_t i = 0; i < count; ++i) alpha[i] = f[i * n + 3];
        }
    }

    std::vector<uint32_t> read_indices(uint64_t index, const std::string& who) {
        const AccessorView v = accessor(index, who, kRuleIndices);
        std::vector<uint32_t> out(v.count);
        for (uint64_t i = 0; i < v.count; ++i) out[i] = v.get_uint(i);
        return out;
    }

    // ---- materials ------------------------------------------------------------------------

    float factor01(double x, const std::string& where, const char* what) const {
        if (!(x >= 0.0 && x <= 1.0)) {
            warn(where, ": ", what, " ", x, " is outside [0, 1]; clamped");
            x = std::clamp(std::isnan(x) ? 0.0 : x, 0.0, 1.0);
        }
        return static_cast<float>(x);
    }

    // ---- images and textures ---------------------------------------------------------

    // The bytes of a base64 data: URI; `where` names its owner.
    std::vector<uint8_t> data_uri_bytes(const std::string& uri, const std::string& where) const {
        const size_t comma = uri.find(',');
        if (comma == std::string::npos || comma < 12 || uri.compare(comma - 7, 7, ";base64") != 0)
            throw bad(where, ": data URI is not base64 (expected 'data:<type>;base64,...')");
        auto decoded = decode_base64(std::string_view(uri).substr(comma + 1));
        if (!decoded) throw bad(where, ": data URI holds invalid base64");
        return std::move(*decoded);
    }

    // Image `index` decoded, from a data: URI, a file beside the scene (inside the allowed
    // folder, as buffers), or a bufferView (.glb). Messages name the image and its file.
    const Image8& image(uint64_t index, const std::string& who) {
        const json& im = element("images", index, who);
        images_.resize(top_array("images").size());
        if (images_[index]) return *images_[index];
        const std::string where = "image " + std::to_string(index) + quoted_name(im);
        std::string label = path_ + ": " + where;
        std::vector<uint8_t> bytes;
        if (const json* uri = find(im, "uri")) {
            UriBytes got = uri_bytes(*uri, where);
            bytes = std::move(got.bytes);
            label = std::move(got.label);
            if (got.file_hash) image_hashes_.emplace_back(index, *got.file_hash);
        } else if (find(im, "bufferView")) {
            const ViewBytes view = view_bytes(get_uint(im, "bufferView", where), 0, where);
            bytes.assign(view.data, view.data + view.length);
        } else {
            throw bad(where, ": has neither 'uri' nor 'bufferView'");
        }
        images_[index] = decode_image(bytes.data(), bytes.size(), label);
        // Each image is bounded by texture.hpp's limits; all of them together by 4 GiB decoded
        // (plus a third for mip levels): small files of huge blank images must not exhaust memory.
        constexpr uint64_t kMostImageBytes = uint64_t(4) << 30;
        image_bytes_ += images_[index]->rgba.size();
        if (image_bytes_ > kMostImageBytes)
            throw bad(where, ": the scene's images decode to more than ", kMostImageBytes >> 30, " GiB together (",
                      image_bytes_ >> 20, " MiB with this one)");
        return *images_[index];
    }

    static Wrap wrap_mode(uint64_t v, bool& ok) {
        ok = true;
        switch (v) {
            case kRepeat: return Wrap::Repeat;
            case kClampToEdge: return Wrap::Clamp;
            case kMirroredRepeat: return Wrap::Mirror;
            default: ok = false; return Wrap::Repeat;
        }
    }

    // A texture's sampler; without one (or without minFilter) minification is trilinear, the
    // glTF spec leaving the choice to the implementation.
    Sampler sampler_of(const json& texture, const std::string& where) const {
        Sampler s;
        if (!find(texture, "sampler")) return s;
        const uint64_t index = get_uint(texture, "sampler", where);
        const json& sm = element("samplers", index, where);
        const std::string sw = "sampler " + std::to_string(index) + quoted_name(sm) + " (" + where + ")";
        bool ok = true;
        const uint64_t ws = get_uint(sm, "wrapS", sw, kRepeat), wt = get_uint(sm, "wrapT", sw, kRepeat);
        s.wrap_s = wrap_mode(ws, ok);
        if (!ok) throw bad(sw, ": wrapS ", ws, " is not 33071, 33648 or 10497");
        s.wrap_t = wrap_mode(wt, ok);
        if (!ok) throw bad(sw, ": wrapT ", wt, " is not 33071, 33648 or 10497");
        if (find(sm, "magFilter")) {
            const uint64_t f = get_uint(sm, "magFilter", sw);
            if (f != kNearest && f != kLinear) throw bad(sw, ": magFilter ", f, " is not 9728 or 9729");
            s.mag = f == kNearest ? Filter::Nearest : Filter::Linear;
        }
        if (find(sm, "minFilter")) {
            const uint64_t f = get_uint(sm, "minFilter", sw);
            switch (f) {
                case kNearest: s.min = Filter::Nearest; s.mipmaps = false; break;
                case kLinear: s.min = Filter::Linear; s.mipmaps = false; break;
                case kNearestMipmapNearest: s.min = Filter::Nearest; s.mip = Filter::Nearest; break;
                case kLinearMipmapNearest: s.min = Filter::Linear; s.mip = Filter::Nearest; break;
                case kNearestMipmapLinear: s.min = Filter::Nearest; s.mip = Filter::Linear; break;
                case kLinearMipmapLinear: s.min = Filter::Linear; s.mip = Filter::Linear; break;
                default: throw bad(sw, ": minFilter ", f, " is not one of 9728, 9729, 9984-9987");
            }
        }
        return s;
    }

    // Texture `index` ready for lookups in one colour space; null (warned) when it has no
    // image relit can read.
    std::shared_ptr<const Texture> texture(uint64_t index, bool srgb, const std::string& who) {
        const auto key = std::make_pair(index, srgb);
        if (auto it = textures_.find(key); it != textures_.end()) return it->second;
        const json& t = element("textures", index, who);
        const std::string where = "texture " + std::to_string(index) + quoted_name(t) + " (" + who + ")";
        std::shared_ptr<const Texture> tex;
        if (!find(t, "source")) {
            // Its image is only in an extension (KTX2, WebP) relit does not read.
            warn(where, ": no PNG or JPEG 'source'; the texture is not applied");
        } else {
            const Image8& img = image(get_uint(t, "source", where), where);
            tex = std::make_shared<const Texture>(img, srgb, sampler_of(t, where));
        }
        textures_[key] = tex;
        return tex;
    }

    // A material's texture reference {index, texCoord, KHR_texture_transform}; an empty slot
    // when absent or unusable (warned).
    TextureSlot texture_info(const json& owner, const char* key, bool srgb, const std::string& where) {
        const json* info = find(owner, key);
        if (!info) return {};
        const std::string w = where + " " + key;
        if (!info->is_object()) throw bad(w, ": not an object");
        TextureSlot slot;
        uint64_t texcoord = get_uint(*info, "texCoord", w, 0);
        const json& ext = get_object(*info, "extensions", w);
        if (find(ext, "KHR_texture_transform")) {
            const json& tt = get_object(ext, "KHR_texture_transform", w + " extensions");
            const std::string tw = w + " KHR_texture_transform";
            glm::vec2 offset(0.0f), scale(1.0f);
            if (auto o = get_numbers(tt, "offset", 2, tw)) offset = {float((*o)[0]), float((*o)[1])};
            if (auto sc = get_numbers(tt, "scale", 2, tw)) scale = {float((*sc)[0]), float((*sc)[1])};
            const float rotation = float(get_number(tt, "rotation", tw, 0.0));
            if (!std::isfinite(offset.x + offset.y + scale.x + scale.y + rotation))
                throw bad(tw, ": offset, rotation and scale must be finite");
            slot.transform = texture_transform(offset, rotation, scale);
            texcoord = get_uint(tt, "texCoord", tw, texcoord);
        }
        if (texcoord > 1) {
            warn(w, ": texCoord ", texcoord, " (relit reads TEXCOORD_0 and TEXCOORD_1); the texture is not applied");
            return {};
        }
        slot.texcoord = int(texcoord);
        slot.texture = texture(get_uint(*info, "index", w), srgb, w);
        return slot;
    }

    // The mapping documented at the top of this file and in docs/textures.md. `f0` is the
    // dielectric reflectance at normal incidence (0.04: IOR 1.5).
    static SurfaceParams map_metallic_roughness(glm::vec3 base, float metallic, float rough, glm::vec3 emissive,
                                                glm::vec3 f0 = glm::vec3(0.04f)) {
        SurfaceParams p;
        p.Kd = base * (1.0f - metallic);
        p.Ks = glm::mix(f0, base, metallic);
        p.rough = rough;
        p.Kr = p.Ks * (1.0f - rough) * (1.0f - rough);
        p.Ke = emissive;
        return p;
    }

    // A glTF material's factors and textures, evaluated per shading point.
    struct Pbr {
        glm::vec3 base{1.0f};
        float metallic = 1.0f, rough = 1.0f;
        glm::vec3 emissive{0.0f};
        glm::vec3 f0{0.04f};  // dielectric F0: KHR_materials_ior, KHR_materials_specular
        TextureSlot base_tex, mr_tex, emissive_tex, specular_tex, specular_color_tex;

        SurfaceParams at(const ShadingPoint& sp) const {
            glm::vec3 b = base * sp.color;
            if (base_tex) b *= glm::vec3(sample(base_tex, sp));
            float m = metallic, r = rough;
            if (mr_tex) {
                const glm::vec4 t = sample(mr_tex, sp);
                r *= t.g;  // glTF: roughness in G, metalness in B
                m *= t.b;
            }
            glm::vec3 f = f0;
            if (specular_tex) f *= sample(specular_tex, sp).a;
            if (specular_color_tex) f = glm::min(f * glm::vec3(sample(specular_color_tex, sp)), glm::vec3(1.0f));
            glm::vec3 e = emissive;
            if (emissive_tex) e *= glm::vec3(sample(emissive_tex, sp));
            return map_metallic_roughness(b, m, r, e, f);
        }
    };

    void load_materials() {
        const json& mats = top_array("materials");
        for (size_t i = 0; i < mats.size(); ++i) {
            const json& m = element("materials", i, "materials");
            const std::string where = "material " + std::to_string(i) + quoted_name(m);
            const json& pbr = get_object(m, "pbrMetallicRoughness", where);
            const std::string pbr_where = where + " pbrMetallicRoughness";
            auto pattern = std::make_shared<Pbr>();
            float opacity = 1.0f;
            if (auto c = get_numbers(pbr, "baseColorFactor", 4, pbr_where)) {
                for (int k = 0; k < 3; ++k) pattern->base[k] = factor01((*c)[k], pbr_where, "baseColorFactor component");
                opacity = factor01((*c)[3], pbr_where, "baseColorFactor alpha");
            }
            pattern->metallic = factor01(get_number(pbr, "metallicFactor", pbr_where, 1.0), pbr_where, "metallicFactor");
            pattern->rough = factor01(get_number(pbr, "roughnessFactor", pbr_where, 1.0), pbr_where, "roughnessFactor");
            pattern->base_tex = texture_info(pbr, "baseColorTexture", true, pbr_where);
            pattern->mr_tex = texture_info(pbr, "metallicRoughnessTexture", false, pbr_where);
            glm::vec3 emissive(0.0f);
            if (auto e = get_numbers(m, "emissiveFactor", 3, where))
                for (int k = 0; k < 3; ++k) emissive[k] = factor01((*e)[k], where, "emissiveFactor component");
            const json& ext = get_object(m, "extensions", where);
            const json& strength_ext = get_object(ext, "KHR_materials_emissive_strength", where + " extensions");
            double strength = get_number(strength_ext, "emissiveStrength", where + " KHR_materials_emissive_strength", 1.0);
            if (!(strength >= 0.0) || !std::isfinite(strength)) {
                warn(where, ": emissiveStrength ", strength, " is not a finite value >= 0; using 1");
                strength = 1.0;
            }
            pattern->emissive = emissive * static_cast<float>(strength);
            pattern->emissive_tex = texture_info(m, "emissiveTexture", true, where);
            load_specular(*pattern, ext, where);

            std::string name = name_of(m);
            if (name.empty()) name = "material" + std::to_string(i);
            Material material;
            material.name = name;
            material.layers.push_back(Layer{name, LayerBlend::Over, [pattern](const ShadingPoint& sp) { return pattern->at(sp); }, {}});
            add_clearcoat(material, ext, where);
            add_normal_and_occlusion(material, m, where);
            material.opacity = opacity;
            if (find(m, "alphaMode")) {
                const std::string mode = get_string(m, "alphaMode", where);
                if (mode == "MASK") material.alpha_mode = AlphaMode::Mask;
                else if (mode == "BLEND") material.alpha_mode = AlphaMode::Blend;
                else if (mode != "OPAQUE") throw bad(where, ": alphaMode ", shown(mode), " is not OPAQUE, MASK or BLEND");
            }
            if (find(m, "alphaCutoff")) {
                const double cutoff = get_number(m, "alphaCutoff", where, 0.5);
                if (!(cutoff >= 0.0) || !std::isfinite(cutoff)) throw bad(where, ": alphaCutoff ", cutoff, " is not a finite value >= 0");
                material.alpha_cutoff = static_cast<float>(cutoff);
            }
            if (!material.opaque() && pattern->base_tex) {
                const TextureSlot slot = pattern->base_tex;
                material.alpha = [slot](const ShadingPoint& sp) { return sample(slot, sp).a; };
            }
            scene_.materials.push_back(std::move(material));
        }
    }

    // KHR_materials_ior and KHR_materials_specular set the dielectric F0:
    // ((ior - 1) / (ior + 1))^2 * specularColor * specular, capped at 1 (docs/textures.md).
    void load_specular(Pbr& p, const json& ext, const std::string& where) {
        if (find(ext, "KHR_materials_ior")) {
            const std::string w = where + " KHR_materials_ior";
            const double ior = get_number(get_object(ext, "KHR_materials_ior", where), "ior", w, 1.5);
            if (!(ior >= 1.0 || ior == 0.0) || !std::isfinite(ior)) throw bad(w, ": ior ", ior, " is not 0 or >= 1");
            const double r = ior == 0.0 ? 1.0 : (ior - 1.0) / (ior + 1.0);  // ior 0: the spec's "infinitely reflective"
            p.f0 = glm::vec3(float(r * r));
        }
        if (!find(ext, "KHR_materials_specular")) return;
        const json& sp = get_object(ext, "KHR_materials_specular", where);
        const std::string w = where + " KHR_materials_specular";
        const float specular = factor01(get_number(sp, "specularFactor", w, 1.0), w, "specularFactor");
        glm::vec3 color(1.0f);
        if (auto c = get_numbers(sp, "specularColorFactor", 3, w))
            for (int k = 0; k < 3; ++k) {
                if (!((*c)[k] >= 0.0) || !std::isfinite((*c)[k])) throw bad(w, ": specularColorFactor ", (*c)[k], " is not >= 0");
                color[k] = float((*c)[k]);
            }
        p.f0 = glm::min(p.f0 * color, glm::vec3(1.0f)) * specular;
        p.specular_tex = texture_info(sp, "specularTexture", false, w);
        p.specular_color_tex = texture_info(sp, "specularColorTexture", true, w);
    }

    // KHR_materials_clearcoat becomes an "add" layer (material.hpp): a dielectric coat (F0 0.04)
    // with its own roughness, covering clearcoatFactor * clearcoatTexture.r of the surface.
    // The coat's own normal map (clearcoatNormalTexture) is not applied.
    void add_clearcoat(Material& material, const json& ext, const std::string& where) {
        if (!find(ext, "KHR_materials_clearcoat")) return;
        const json& cc = get_object(ext, "KHR_materials_clearcoat", where);
        const std::string w = where + " KHR_materials_clearcoat";
        const float factor = factor01(get_number(cc, "clearcoatFactor", w, 0.0), w, "clearcoatFactor");
        const float rough = factor01(get_number(cc, "clearcoatRoughnessFactor", w, 0.0), w, "clearcoatRoughnessFactor");
        const TextureSlot factor_tex = texture_info(cc, "clearcoatTexture", false, w);
        const TextureSlot rough_tex = texture_info(cc, "clearcoatRoughnessTexture", false, w);
        if (find(cc, "clearcoatNormalTexture")) warn(w, ": clearcoatNormalTexture is not applied (the coat uses the base normal)");
        if (factor <= 0.0f) return;
        Layer coat;
        coat.name = material.name + "/clearcoat";
        coat.blend = LayerBlend::Add;
        coat.params = [rough, rough_tex](const ShadingPoint& sp) {
            const float r = rough_tex ? rough * sample(rough_tex, sp).g : rough;
            return map_metallic_roughness(glm::vec3(0.0f), 0.0f, r, glm::vec3(0.0f));  // Kd 0, Ks 0.04
        };
        coat.mask = [factor, factor_tex](const ShadingPoint& sp) { return factor_tex ? factor * sample(factor_tex, sp).r : factor; };
        material.layers.push_back(std::move(coat));
    }

    // normalTexture (tangent space, with `scale`) and occlusionTexture (with `strength`).
    void add_normal_and_occlusion(Material& material, const json& m, const std::string& where) {
        const TextureSlot normal = texture_info(m, "normalTexture", false, where);
        if (normal) {
            const float scale = float(get_number(get_object(m, "normalTexture", where), "scale", where + " normalTexture", 1.0));
            // A KHR_texture_transform turns the map's axes against the uvs': the map's +x is the
            // uv direction M^-1 (1, 0), its +y (up, -v') M^-1 (0, -1), on the surface
            // dP = T du - B dv (B points along -v).
            const glm::mat2 inv = glm::inverse(glm::mat2(normal.transform));
            const bool turned = glm::mat2(normal.transform) != glm::mat2(1.0f) && std::isfinite(inv[0][0] + inv[0][1] + inv[1][0] + inv[1][1]);
            const glm::vec2 ax = inv * glm::vec2(1.0f, 0.0f), ay = inv * glm::vec2(0.0f, -1.0f);
            material.normal = [normal, scale, turned, ax, ay](const ShadingPoint& sp) {
                if (sp.T == glm::vec3(0.0f)) return sp.N;  // no tangent frame
                glm::vec3 t = glm::vec3(sample(normal, sp)) * 2.0f - 1.0f;
                t.x *= scale;
                t.y *= scale;
                glm::vec3 T = sp.T, B = sp.B;
                if (turned) {
                    T = glm::normalize(sp.T * ax.x - sp.B * ax.y);
                    B = glm::normalize(sp.T * ay.x - sp.B * ay.y);
                }
                const glm::vec3 n = T * t.x + B * t.y + sp.N * t.z;
                const float len = glm::length(n);
                return len > 0.0f && std::isfinite(len) ? n / len : sp.N;
            };
            normal_sets_[scene_.materials.size()] = normal.texcoord;
        }
        const TextureSlot occlusion = texture_info(m, "occlusionTexture", false, where);
        if (occlusion) {
            const float strength = factor01(
                get_number(get_object(m, "occlusionTexture", where), "strength", where + " occlusionTexture", 1.0), where,
                "occlusionTexture strength");
            material.occlusion = [occlusion, strength](const ShadingPoint& sp) {
                return 1.0f + strength * (sample(occlusion, sp).r - 1.0f);
            };
        }
    }

    uint32_t default_material() {
        if (!default_material_) {
            default_material_ = static_cast<uint32_t>(scene_.materials.size());
            // The glTF default material (base 1, metallic 1, roughness 1), vertex colours applied.
            auto pattern = std::make_shared<const Pbr>();
            Material m;
            m.name = "default";
            m.layers.push_back(Layer{m.name, LayerBlend::Over, [pattern](const ShadingPoint& sp) { return pattern->at(sp); }, {}});
            scene_.materials.push_back(std::move(m));
        }
        return *default_material_;
    }

    // ---- nodes ----------------------------------------------------------------------------

    glm::dmat4 local_matrix(const json& node, const std::string& where) const {
        if (auto m = get_numbers(node, "matrix", 16, where)) {
            glm::dmat4 out;
            for (int c = 0; c < 4; ++c)
                for (int r = 0; r < 4; ++r) out[c][r] = (*m)[c * 4 + r];  // glTF stores column-major, like GLM
            return out;
        }
        glm::dmat4 t(1.0), r(1.0), s(1.0);
        if (auto v = get_numbers(node, "translation", 3, where)) t[3] = glm::dvec4((*v)[0], (*v)[1], (*v)[2], 1.0);
        if (auto q = get_numbers(node, "rotation", 4, where)) {
            double x = (*q)[0], y = (*q)[1], z = (*q)[2], w = (*q)[3];  // glTF order: x, y, z, w
            const double len = std::sqrt(x * x + y * y + z * z + w * w);
            if (!(len > 0.0) || !std::isfinite(len)) throw bad(where, ": rotation is not a unit quaternion");
            x /= len, y /= len, z /= len, w /= len;
            // Rotation matrix of a unit quaternion, written by columns (r[column][row]).
            r[0] = glm::dvec4(1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y), 0);
            r[1] = glm::dvec4(2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x), 0);
            r[2] = glm::dvec4(2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y), 0);
        }
        if (auto v = get_numbers(node, "scale", 3, where)) {
            s[0][0] = (*v)[0];
            s[1][1] = (*v)[1];
            s[2][2] = (*v)[2];
        }
        return t * r * s;
    }

    std::vector<uint64_t> root_nodes() const {
        const json& nodes = top_array("nodes");
        const json& scenes = top_array("scenes");
        if (!scenes.empty() || find(doc_, "scene")) {
            const uint64_t si = get_uint(doc_, "scene", "the file", 0);
            const json& sc = element("scenes", si, find(doc_, "scene") ? "'scene'" : "the default scene 0");
            const std::string where = "scene " + std::to_string(si) + quoted_name(sc);
            std::vector<uint64_t> roots;
            if (const json* list = find(sc, "nodes")) {
                if (!list->is_array()) throw bad(where, ": 'nodes' is not an array");
                for (const json& n : *list) {
                    if (!n.is_number_unsigned()) throw bad(where, ": 'nodes' holds a non-index (", shown(n.dump()), ")");
                    roots.push_back(n.get<uint64_t>());
                }
            }
            return roots;
        }
        // No scenes: every node that is nobody's child.
        std::vector<bool> is_child(nodes.size(), false);
        for (size_t i = 0; i < nodes.size(); ++i)
            for (uint64_t c : children(element("nodes", i, "nodes"), "node " + std::to_string(i)))
                if (c < nodes.size()) is_child[c] = true;
        std::vector<uint64_t> roots;
        for (size_t i = 0; i < nodes.size(); ++i)
            if (!is_child[i]) roots.push_back(i);
        return roots;
    }

    std::vector<uint64_t> children(const json& node, const std::string& where) const {
        std::vector<uint64_t> out;
        const json* list = find(node, "children");
        if (!list) return out;
        if (!list->is_array()) throw bad(where, ": 'children' is not an array");
        for (const json& c : *list) {
            if (!c.is_number_unsigned()) throw bad(where, ": 'children' holds a non-index (", shown(c.dump()), ")");
            out.push_back(c.get<uint64_t>());
        }
        return out;
    }

    // Depth first, children in file order, with an explicit stack (no recursion limit).
    void traverse_nodes() {
        const json& nodes = top_array("nodes");
        std::vector<bool> visited(nodes.size(), false);
        struct Item {
            uint64_t node;
            glm::dmat4 parent;
            std::string via;          // who refers to this node, for messages
            std::string parent_path;  // the names of the nodes above it, joined by '/'
        };
        std::vector<Item> stack;
        const std::vector<uint64_t> roots = root_nodes();
        for (auto it = roots.rbegin(); it != roots.rend(); ++it) stack.push_back({*it, glm::dmat4(1.0), "the scene", ""});
        while (!stack.empty()) {
            Item item = std::move(stack.back());
            stack.pop_back();
            const json& node = element("nodes", item.node, item.via);
            const std::string where = "node " + std::to_string(item.node) + quoted_name(node);
            if (visited[item.node]) throw bad(where, " is reached more than once (the node hierarchy must be a tree)");
            visited[item.node] = true;
            const glm::dmat4 world = item.parent * local_matrix(node, where);
            std::string name = name_of(node);
            if (name.empty()) name = "node" + std::to_string(item.node);
            const std::string path = item.parent_path.empty() ? name : item.parent_path + "/" + name;
            if (find(node, "mesh")) add_mesh(get_uint(node, "mesh", where), item.node, node, world, path);
            if (find(node, "camera")) add_camera(get_uint(node, "camera", where), item.node, node, world);
            const json& node_ext = get_object(node, "extensions", where);
            const json& node_lights = get_object(node_ext, "KHR_lights_punctual", where + " extensions");
            if (find(node_lights, "light")) add_light(get_uint(node_lights, "light", where + " KHR_lights_punctual"), item.node, node, world);
            const std::vector<uint64_t> kids = children(node, where);
            for (auto it = kids.rbegin(); it != kids.rend(); ++it) stack.push_back({*it, world, where, path});
        }
    }

    // ---- meshes ---------------------------------------------------------------------------

    // The primitives of mesh `mesh_index` on the node at `path` (its and its ancestors' names),
    // each named "<path>/<mesh name>/<primitive index>" (docs/cache.md, "Objects").
    void add_mesh(uint64_t mesh_index, uint64_t node_index, const json& node, const glm::dmat4& world, const std::string& path) {
        const std::string node_where = "node " + std::to_string(node_index) + quoted_name(node);
        const json& mesh = element("meshes", mesh_index, node_where);
        const std::string mesh_where = "mesh " + std::to_string(mesh_index) + quoted_name(mesh);
        const json* prims = find(mesh, "primitives");
        if (!prims || !prims->is_array()) throw bad(mesh_where, ": 'primitives' is missing or not an array");

        std::string mesh_name = name_of(mesh);
        if (mesh_name.empty()) mesh_name = "mesh" + std::to_string(mesh_index);
        const std::string base = path + "/" + mesh_name;

        const glm::dmat3 linear(world);
        const double det = glm::determinant(linear);
        const glm::dmat3 normal_matrix = det != 0.0 ? glm::transpose(glm::inverse(linear)) : glm::dmat3(0.0);

        for (size_t p = 0; p < prims->size(); ++p) {
            const json& prim = (*prims)[p];
            const std::string where = mesh_where + " primitive " + std::to_string(p) + " (" + node_where + ")";
            if (!prim.is_object()) throw bad(where, " is not an object");
            const uint64_t mode = get_uint(prim, "mode", where, kModeTriangles);
            if (mode != kModeTriangles) {
                // Skipped rather than refused: points and lines have no area to bake, and a file
                // mixing them with triangles should still load.
                warn(where, ": mode ", mode, " is not triangles (4); primitive skipped");
                continue;
            }
            if (det == 0.0 || !std::isfinite(det)) {
                warn(where, ": the node's world transform is singular or not finite; primitive skipped");
                continue;
            }
            const json& attrs = get_object(prim, "attributes", where);
            if (!find(attrs, "POSITION")) {
                warn(where, ": no POSITION attribute; primitive skipped");
                continue;
            }
            Mesh m;
            m.name = base + "/" + std::to_string(p);
            const std::string attr_where = mesh_where + " primitive " + std::to_string(p) + " ";
            m.positions = read_vec3(get_uint(attrs, "POSITION", where), attr_where + "POSITION", kRulePosition);
            const size_t n = m.positions.size();
            if (n > UINT32_MAX) throw bad(where, ": ", n, " vertices is more than 32-bit indices can address");
            if (find(attrs, "NORMAL")) {
                const uint64_t ai = get_uint(attrs, "NORMAL", where);
                m.normals = read_vec3(ai, attr_where + "NORMAL", kRuleNormal);
                if (m.normals.size() != n)
                    throw bad(where, ": NORMAL accessor ", ai, " has ", m.normals.size(), " elements but POSITION has ", n);
            }
            for (const char* set : {"TEXCOORD_0", "TEXCOORD_1"}) {
                if (!find(attrs, set)) continue;
                const uint64_t ai = get_uint(attrs, set, where);
                std::vector<glm::vec2>& uvs = set[9] == '0' ? m.uvs : m.uvs1;
                uvs = read_texcoord(ai, attr_where + set);
                if (uvs.size() != n) throw bad(where, ": ", set, " accessor ", ai, " has ", uvs.size(), " elements but POSITION has ", n);
            }
            if (find(attrs, "COLOR_0")) {
                const uint64_t ai = get_uint(attrs, "COLOR_0", where);
                read_vertex_colors(ai, attr_where + "COLOR_0", m.colors, m.alphas);
                if (m.colors.size() != n)
                    throw bad(where, ": COLOR_0 accessor ", ai, " has ", m.colors.size(), " elements but POSITION has ", n);
            }
            if (find(attrs, "TANGENT")) {
                const uint64_t ai = get_uint(attrs, "TANGENT", where);
                m.tangents = read_vec4(ai, attr_where + "TANGENT", kRuleTangent);
                if (m.tangents.size() != n)
                    throw bad(where, ": TANGENT accessor ", ai, " has ", m.tangents.size(), " elements but POSITION has ", n);
            }
            if (find(prim, "indices")) {
                const uint64_t ai = get_uint(prim, "indices", where);
                m.indices = read_indices(ai, mesh_where + " primitive " + std::to_string(p) + " indices");
                for (size_t k = 0; k < m.indices.size(); ++k)
                    if (m.indices[k] >= n)
                        throw bad(where, ": index ", m.indices[k], " (element ", k, " of accessor ", ai,
                                  ") is out of range (", n, " vertices)");
            } else {
                m.indices.resize(n);
                for (size_t k = 0; k < n; ++k) m.indices[k] = static_cast<uint32_t>(k);
            }
            if (m.indices.size() % 3 != 0)
                throw bad(where, ": ", m.indices.size(), " indices is not a whole number of triangles");
            if (m.indices.empty()) {
                warn(where, ": no triangles; primitive skipped");
                continue;
            }
            if (find(prim, "material")) {
                // glTF material i is Scene::materials[i] (load_materials); the default comes after them.
                const uint64_t mi = get_uint(prim, "material", where);
                const size_t file_materials = top_array("materials").size();
                if (mi >= file_materials) throw bad(where, " refers to material ", mi, " but the file has ", file_materials);
                m.material = static_cast<uint32_t>(mi);
            } else {
                m.material = default_material();
            }

            for (glm::vec3& pos : m.positions) pos = glm::vec3(world * glm::dvec4(pos, 1.0));
            bool normals_ok = true;
            for (glm::vec3& nrm : m.normals) {
                const glm::dvec3 t = normal_matrix * glm::dvec3(nrm);
                const double len = glm::length(t);
                if (!(len > 0.0) || !std::isfinite(len)) {
                    normals_ok = false;
                    break;
                }
                nrm = glm::vec3(t / len);
            }
            if (!normals_ok) {
                warn(where, ": a NORMAL is zero or not finite; the primitive uses geometric normals");
                m.normals.clear();
            }
            // Tangents go with the model matrix (they lie along the surface); a mirroring
            // transform flips the handedness, as it flips cross(normal, tangent).
            for (glm::vec4& t : m.tangents) {
                const glm::dvec3 d = linear * glm::dvec3(t);
                const double len = glm::length(d);
                const float w = (t.w < 0.0f ? -1.0f : 1.0f) * (det < 0.0 ? -1.0f : 1.0f);
                t = len > 0.0 && std::isfinite(len) ? glm::vec4(glm::vec3(d / len), w) : glm::vec4(0.0f, 0.0f, 0.0f, w);
            }
            // A mirroring transform turns counter-clockwise triangles clockwise: swap two corners.
            if (det < 0.0)
                for (size_t k = 0; k + 2 < m.indices.size(); k += 3) std::swap(m.indices[k + 1], m.indices[k + 2]);
            if (m.tangents.empty()) {
                auto set = normal_sets_.find(m.material);
                if (set != normal_sets_.end()) {
                    const std::vector<glm::vec2>& uvs = set->second == 1 ? m.uvs1 : m.uvs;
                    if (uvs.empty()) warn(where, ": its material's normal map reads TEXCOORD_", set->second, ", which the primitive lacks; not applied");
                    else m.tangents = generate_tangents(m.positions, m.normals, uvs, m.indices);
                }
            }
            scene_.meshes.push_back(std::move(m));
        }
    }

    // ---- cameras --------------------------------------------------------------------------

    std::string unique_camera_name(const std::string& name) {
        std::string out = name;
        for (int k = 2; camera_names_.count(out); ++k) out = name + "#" + std::to_string(k);
        camera_names_.insert(out);
        return out;
    }

    void add_camera(uint64_t camera_index, uint64_t node_index, const json& node, const glm::dmat4& world) {
        const std::string node_where = "node " + std::to_string(node_index) + quoted_name(node);
        const json& cam = element("cameras", camera_index, node_where);
        const std::string where = "camera " + std::to_string(camera_index) + quoted_name(cam) + " (" + node_where + ")";
        const std::string type = get_string(cam, "type", where);
        if (type == "orthographic") {
            // Skipped, not refused: relit's Camera is a pinhole; the scene still loads with its
            // other cameras (or the synthesized "auto" one).
            warn(where, ": orthographic cameras are not supported; camera skipped");
            return;
        }
        if (type != "perspective") throw bad(where, ": unknown camera type '", shown(type), "'");
        const json* persp = find(cam, "perspective");
        if (!persp || !persp->is_object()) throw bad(where, ": 'perspective' is missing");
        Camera c;
        c.yfov = static_cast<float>(get_number(*persp, "yfov", where + " perspective"));
        c.znear = static_cast<float>(get_number(*persp, "znear", where + " perspective"));

        // Remove scale (and shear): keep the view axis, then make up orthogonal to it.
        glm::dvec3 z(world[2]), y(world[1]);
        const double zl = glm::length(z);
        if (!(zl > 0.0) || !std::isfinite(zl)) throw bad(where, ": the node's world transform is singular");
        z /= zl;
        y -= glm::dot(y, z) * z;
        const double yl = glm::length(y);
        if (!(yl > 1e-12 * zl) || !std::isfinite(yl)) throw bad(where, ": the node's world transform is singular");
        y /= yl;
        const glm::dvec3 x = glm::cross(y, z);
        glm::dmat4 m(1.0);
        m[0] = glm::dvec4(x, 0.0);
        m[1] = glm::dvec4(y, 0.0);
        m[2] = glm::dvec4(z, 0.0);
        m[3] = glm::dvec4(glm::dvec3(world[3]), 1.0);
        c.camera_to_world = glm::mat4(m);

        std::string name = name_of(cam);
        if (name.empty()) name = name_of(node);
        if (name.empty()) name = "camera" + std::to_string(camera_index);
        c.name = unique_camera_name(name);
        scene_.cameras.push_back(std::move(c));
    }

    // A KHR_lights_punctual light on a node: its parameters checked as the extension's spec
    // says (type, colour, intensity >= 0, range > 0, 0 <= inner < outer <= pi/2), placed by the
    // node's world transform (position; -Z the direction, +Y up, scale removed).
    void add_light(uint64_t light_index, uint64_t node_index, const json& node, const glm::dmat4& world) {
        const std::string node_where = "node " + std::to_string(node_index) + quoted_name(node);
        const json& ext = get_object(doc_, "extensions", "the file");
        const json& punctual = get_object(ext, "KHR_lights_punctual", "extensions");
        const json* lights = find(punctual, "lights");
        if (!lights || !lights->is_array() || light_index >= lights->size())
            throw bad(node_where, " refers to KHR_lights_punctual light ", light_index, " but the file has ",
                      lights && lights->is_array() ? lights->size() : 0);
        const json& l = (*lights)[light_index];
        const std::string where = "KHR_lights_punctual light " + std::to_string(light_index) + quoted_name(l) + " (" + node_where + ")";
        if (!l.is_object()) throw bad(where, ": not an object");
        SceneLight out;
        const std::string type = get_string(l, "type", where);
        if (type == "point") out.kind = SceneLight::Kind::Point;
        else if (type == "spot") out.kind = SceneLight::Kind::Spot;
        else if (type == "directional") out.kind = SceneLight::Kind::Directional;
        else throw bad(where, ": type ", shown(type), " is not point, spot or directional");
        if (auto c = get_numbers(l, "color", 3, where))
            for (int k = 0; k < 3; ++k) {
                if (!((*c)[k] >= 0.0) || !std::isfinite((*c)[k])) throw bad(where, ": color component ", (*c)[k], " is not >= 0");
                out.color[k] = static_cast<float>((*c)[k]);
            }
        const double intensity = get_number(l, "intensity", where, 1.0);
        if (!(intensity >= 0.0) || !std::isfinite(intensity)) throw bad(where, ": intensity ", intensity, " is not a finite value >= 0");
        out.intensity = static_cast<float>(intensity);
        if (find(l, "range")) {
            const double range = get_number(l, "range", where);
            if (!(range > 0.0) || !std::isfinite(range)) throw bad(where, ": range ", range, " is not > 0");
            out.range = static_cast<float>(range);
        }
        if (out.kind == SceneLight::Kind::Spot) {
            const json& spot = get_object(l, "spot", where);
            const double inner = get_number(spot, "innerConeAngle", where + " spot", 0.0);
            const double outer = get_number(spot, "outerConeAngle", where + " spot", 0.78539816339744831);
            if (!(inner >= 0.0 && inner < outer && outer <= 1.5707963267948966))
                throw bad(where, ": spot cone angles ", inner, " and ", outer, " are not 0 <= inner < outer <= pi/2");
            out.inner_cone = static_cast<float>(inner);
            out.outer_cone = static_cast<float>(outer);
        }
        const glm::dvec3 z(world[2]), y(world[1]);
        const double zl = glm::length(z), yl = glm::length(y);
        if (!(zl > 0.0) || !(yl > 0.0) || !std::isfinite(zl) || !std::isfinite(yl))
            throw bad(where, ": the node's world transform is singular");
        out.position = glm::vec3(glm::dvec3(world[3]));
        out.direction = glm::vec3(-z / zl);
        out.up = glm::vec3(y / yl);
        std::string name = name_of(l);
        if (name.empty()) name = name_of(node);
        if (name.empty()) name = "light" + std::to_string(light_index);
        std::string unique = name;
        for (int k = 2; light_names_.count(unique); ++k) unique = name + "#" + std::to_string(k);
        light_names_.insert(unique);
        out.name = unique;
        scene_.lights.push_back(std::move(out));
    }

    // The synthesized camera documented at the top of this file.
    void add_auto_camera() {
        glm::dvec3 lo(std::numeric_limits<double>::infinity()), hi(-std::numeric_limits<double>::infinity());
        for (const Mesh& m : scene_.meshes)
            for (const glm::vec3& p : m.positions) {
                lo = glm::min(lo, glm::dvec3(p));
                hi = glm::max(hi, glm::dvec3(p));
            }
        glm::dvec3 centre(0.0);
        double radius = 1.0;
        if (lo.x <= hi.x) {
            centre = 0.5 * (lo + hi);
            radius = 0.5 * glm::length(hi - lo);
            if (!(radius > 0.0)) radius = 1.0;
        }
        Camera c;
        c.name = unique_camera_name("auto");
        c.yfov = 0.6f;
        const double distance = radius / std::sin(0.5 * c.yfov);
        c.camera_to_world = glm::mat4(1.0f);
        c.camera_to_world[3] = glm::vec4(glm::vec3(centre + glm::dvec3(0.0, 0.0, distance)), 1.0f);
        c.znear = static_cast<float>(std::min(0.01, 0.5 * (distance - radius)));
        warn("no perspective camera; using 'auto' at (", c.camera_to_world[3].x, ", ", c.camera_to_world[3].y, ", ",
             c.camera_to_world[3].z, ") looking down -Z");
        scene_.cameras.push_back(std::move(c));
    }
};

}  // namespace

Scene load_gltf(const std::string& path, const std::string& allowed_dir) {
    try {
        return Loader(path, allowed_dir).load();
    } catch (const json::exception& e) {
        // The accessors above check types first; this is a safety net for anything they missed.
        throw fail(ErrorKind::Format, path, ": malformed glTF JSON (", json_message(e), ")");
    }
}

}  // namespace relit
