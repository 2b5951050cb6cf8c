// A small glTF file, written by the test, bakes with the camera and colours it describes.
#include <cmath>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <Imath/half.h>

#include "relit/bake.hpp"
#include "relit/cache.hpp"
#include "relit/scene.hpp"
#include "test_util.hpp"

namespace {

std::string base64(const std::vector<unsigned char>& in) {
    static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    size_t i = 0;
    for (; i + 2 < in.size(); i += 3) {
        const unsigned v = (in[i] << 16) | (in[i + 1] << 8) | in[i + 2];
        out += {t[v >> 18], t[(v >> 12) & 63], t[(v >> 6) & 63], t[v & 63]};
    }
    if (i + 1 == in.size()) {
        const unsigned v = in[i] << 16;
        out += {t[v >> 18], t[(v >> 12) & 63], '=', '='};
    } else if (i + 2 == in.size()) {
        const unsigned v = (in[i] << 16) | (in[i + 1] << 8);
        out += {t[v >> 18], t[(v >> 12) & 63], t[(v >> 6) & 63], '='};
    }
    return out;
}

// Two quads in the plane z = 0, left half orange (dielectric), right half a grey metal;
// a camera on a node at z = 3 (translated) looking down -Z with yfov 0.5.
std::string write_two_quads(const relit::test::TempDir& dir) {
    const float pos[] = {-1, -1, 0, 0, -1, 0, 0, 1, 0, -1, 1, 0,   // left
                         0, -1, 0, 1, -1, 0, 1, 1, 0, 0, 1, 0};    // right
    const uint16_t idx[] = {0, 1, 2, 0, 2, 3};
    std::vector<unsigned char> bytes(sizeof pos + sizeof idx);
    std::memcpy(bytes.data(), pos, sizeof pos);
    std::memcpy(bytes.data() + sizeof pos, idx, sizeof idx);
    const std::string json = R"({
      "asset": {"version": "2.0"},
      "scene": 0,
      "scenes": [{"nodes": [0, 1, 2]}],
      "nodes": [
        {"mesh": 0, "name": "left"},
        {"mesh": 1, "name": "right"},
        {"camera": 0, "name": "shotcam", "translation": [0, 0, 3]}
      ],
      "cameras": [{"type": "perspective", "name": "shotcam", "perspective": {"yfov": 0.5, "znear": 0.1}}],
      "materials": [
        {"name": "orange", "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.4, 0.1, 1], "metallicFactor": 0, "roughnessFactor": 0.5}},
        {"name": "steel", "pbrMetallicRoughness": {"baseColorFactor": [0.6, 0.6, 0.6, 1], "metallicFactor": 1, "roughnessFactor": 0.2}}
      ],
      "meshes": [
        {"primitives": [{"attributes": {"POSITION": 0}, "indices": 2, "material": 0}]},
        {"primitives": [{"attributes": {"POSITION": 1}, "indices": 2, "material": 1}]}
      ],
      "buffers": [{"byteLength": )" + std::to_string(bytes.size()) + R"(, "uri": "data:application/octet-stream;base64,)" +
                             base64(bytes) + R"("}],
      "bufferViews": [
        {"buffer": 0, "byteOffset": 0, "byteLength": 96},
        {"buffer": 0, "byteOffset": 96, "byteLength": 12}
      ],
      "accessors": [
        {"bufferView": 0, "byteOffset": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
        {"bufferView": 0, "byteOffset": 48, "componentType": 5126, "count": 4, "type": "VEC3"},
        {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}
      ]
    })";
    const std::string path = dir.file("quads.gltf");
    std::ofstream(path) << json;
    return path;
}

}  // namespace

TEST(GltfBake, QuadsBakeWithTheFileCameraAndMappedColours) {
    relit::test::TempDir dir;
    const relit::Scene scene = relit::load_scene(write_two_quads(dir));
    relit::BakeOptions o;
    o.width = 64;
    o.height = 48;
    o.ao_samples = 0;
    const relit::Cache cache = relit::bake(scene, o, nullptr);
    EXPECT_EQ(cache.header.camera, "shotcam");
    EXPECT_EQ(cache.header.camera_position, glm::vec3(0, 0, 3));

    // The quads span x, y in [-1, 1] at depth 3; tan(0.25) * 3 = 0.766 < 1, so they fill the frame
    // vertically, and horizontally out to 0.766 * 64/48 = 1.02: only the outermost columns miss.
    auto at = [&](const char* ch, int x, int y) { return cache.plane(ch)[size_t(y) * 64 + size_t(x)]; };
    for (int y : {2, 24, 45}) {
        // Left: dielectric, Kd = base, Ks = 0.04 (half-rounded values: what the file holds).
        EXPECT_EQ(at("Kd.R", 10, y), float(half(0.9f)));
        EXPECT_EQ(at("Kd.G", 10, y), float(half(0.4f)));
        EXPECT_EQ(at("Kd.B", 10, y), float(half(0.1f)));
        EXPECT_EQ(at("Ks.G", 10, y), float(half(0.04f)));
        EXPECT_EQ(at("rough", 10, y), float(half(0.5f)));
        // Right: metal, Kd = 0, Ks = base, Kr = Ks (1 - 0.2)^2.
        EXPECT_EQ(at("Kd.R", 50, y), 0.0f);
        EXPECT_EQ(at("Ks.R", 50, y), float(half(0.6f)));
        EXPECT_EQ(at("Kr.R", 50, y), float(half(0.6f * 0.64f)));
        EXPECT_EQ(at("A", 10, y), 1.0f);
        EXPECT_NEAR(at("Z", 10, y), 3.0f, 1e-5f);  // float depth of a plane at z = 0
        EXPECT_EQ(at("N.Z", 10, y), 1.0f);        // facing the camera
    }
    EXPECT_EQ(cache.ids[24 * 64 + 10], 1u);
    EXPECT_EQ(cache.ids[24 * 64 + 50], 2u);
    // The vertical edge between the quads is at x = 0: the image's centre column boundary.
    EXPECT_NE(at("Kd.R", 31, 24), 0.0f);
    EXPECT_EQ(at("Kd.R", 32, 24), 0.0f);
}
