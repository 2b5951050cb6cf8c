// Tests of the glTF 2.0 loader (engine/src/gltf.cpp). Every file is written by the test into its
// own fresh temporary folder, so the expected values are visible here beside the data.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include "relit/error.hpp"
#include "relit/material.hpp"
#include "relit/scene.hpp"
#include "gltf_builder.hpp"

namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;
using namespace relit::test::gltf;

// Values are stored as float32 and transformed in double: 1e-5 covers the float rounding of
// coordinates of magnitude ~10.
constexpr float kTol = 1e-5f;

json quat_y90() { return json::array({0.0, std::sqrt(0.5), 0.0, std::sqrt(0.5)}); }

// The reference scene:
//   node 0 "Root": translation (1,2,3), children 1 and 2
//   node 1 "Quad": rotation +90 deg about Y, scale 2, mesh 0
//       primitive 0: unit quad in z = 0, normals +Z, uvs, ushort indices, material 0 "Copper"
//       primitive 1: non-indexed triangle, no normals, no material
//   node 2 "CamNode": translation (5,1,0), rotation +90 deg about Y, scale 3, camera 0 "MainCam"
// The rotation maps (x,y,z) to (z,y,-x), so a quad vertex (x,y,0) lands at (1, 2+2y, 3-2x).
Builder reference_scene() {
    Builder b;
    const int pos = b.vec3({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}});
    const int nrm = b.vec3({{0, 0, 1}, {0, 0, 1}, {0, 0, 1}, {0, 0, 1}});
    const int uv = b.vec2({{0, 0}, {1, 0}, {1, 1}, {0, 1}});
    const int idx = b.scalars<uint16_t>({0, 1, 2, 0, 2, 3}, kUnsignedShort);
    const int tri = b.vec3({{0, 0, 0}, {0, 0, 1}, {0, 1, 0}});
    b.doc["meshes"] = json::array({{{"name", "QuadMesh"},
                                    {"primitives", json::array({
                                                       {{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}, {"TEXCOORD_0", uv}}},
                                                        {"indices", idx},
                                                        {"material", 0}},
                                                       {{"attributes", {{"POSITION", tri}}}},
                                                   })}}});
    b.doc["materials"] = json::array({{{"name", "Copper"},
                                       {"pbrMetallicRoughness",
                                        {{"baseColorFactor", {0.8, 0.4, 0.2, 0.5}}, {"metallicFactor", 0.25}, {"roughnessFactor", 0.5}}},
                                       {"emissiveFactor", {1.0, 0.5, 0.0}},
                                       {"extensions", {{"KHR_materials_emissive_strength", {{"emissiveStrength", 4.0}}}}}}});
    b.doc["cameras"] = json::array(
        {{{"name", "MainCam"}, {"type", "perspective"}, {"perspective", {{"yfov", 0.8}, {"znear", 0.05}, {"aspectRatio", 1.5}}}}});
    b.doc["nodes"] = json::array({
        {{"name", "Root"}, {"translation", {1, 2, 3}}, {"children", {1, 2}}},
        {{"name", "Quad"}, {"rotation", quat_y90()}, {"scale", {2, 2, 2}}, {"mesh", 0}},
        {{"name", "CamNode"}, {"translation", {5, 1, 0}}, {"rotation", quat_y90()}, {"scale", {3, 3, 3}}, {"camera", 0}},
    });
    b.doc["scenes"] = json::array({{{"nodes", {0}}}});
    b.doc["scene"] = 0;
    b.doc["extensionsUsed"] = {"KHR_materials_emissive_strength"};
    b.doc["extensionsRequired"] = {"KHR_materials_emissive_strength"};
    return b;
}

void expect_vec3(const glm::vec3& got, const glm::vec3& want, const std::string& what) {
    EXPECT_NEAR(got.x, want.x, kTol) << what;
    EXPECT_NEAR(got.y, want.y, kTol) << what;
    EXPECT_NEAR(got.z, want.z, kTol) << what;
}

void expect_reference_scene(const relit::Scene& s, const std::string& path) {
    EXPECT_EQ(s.source, path);
    ASSERT_EQ(s.meshes.size(), 2u);
    const relit::Mesh& quad = s.meshes[0];
    EXPECT_EQ(quad.name, "Root/Quad/QuadMesh/0");
    ASSERT_EQ(quad.positions.size(), 4u);
    expect_vec3(quad.positions[0], {1, 2, 3}, "quad vertex 0");
    expect_vec3(quad.positions[1], {1, 2, 1}, "quad vertex 1");
    expect_vec3(quad.positions[2], {1, 4, 1}, "quad vertex 2");
    expect_vec3(quad.positions[3], {1, 4, 3}, "quad vertex 3");
    ASSERT_EQ(quad.normals.size(), 4u);
    for (const glm::vec3& n : quad.normals) expect_vec3(n, {1, 0, 0}, "quad normal (rotated +Z, unit despite scale 2)");
    ASSERT_EQ(quad.uvs.size(), 4u);
    EXPECT_EQ(quad.uvs[2], glm::vec2(1, 1));
    EXPECT_EQ(quad.indices, (std::vector<uint32_t>{0, 1, 2, 0, 2, 3}));
    EXPECT_EQ(quad.material, 0u);

    const relit::Mesh& tri = s.meshes[1];
    EXPECT_EQ(tri.name, "Root/Quad/QuadMesh/1");
    ASSERT_EQ(tri.positions.size(), 3u);
    expect_vec3(tri.positions[0], {1, 2, 3}, "triangle vertex 0");
    expect_vec3(tri.positions[1], {3, 2, 3}, "triangle vertex 1");
    expect_vec3(tri.positions[2], {1, 4, 3}, "triangle vertex 2");
    EXPECT_TRUE(tri.normals.empty());
    EXPECT_TRUE(tri.uvs.empty());
    EXPECT_EQ(tri.indices, (std::vector<uint32_t>{0, 1, 2}));
    ASSERT_EQ(s.materials.size(), 2u);  // Copper, then the default built for primitive 1
    EXPECT_EQ(tri.material, 1u);
    EXPECT_EQ(s.materials[1].name, "default");

    ASSERT_EQ(s.cameras.size(), 1u);
    const relit::Camera& c = s.cameras[0];
    EXPECT_EQ(c.name, "MainCam");
    EXPECT_NEAR(c.yfov, 0.8f, 1e-6f);
    EXPECT_NEAR(c.znear, 0.05f, 1e-6f);
    // Root * CamNode: position (1,2,3) + (5,1,0); rotation columns x->(0,0,-1), y->(0,1,0),
    // z->(1,0,0); scale 3 removed.
    const glm::mat4 want{{0, 0, -1, 0}, {0, 1, 0, 0}, {1, 0, 0, 0}, {6, 3, 3, 1}};
    for (int col = 0; col < 4; ++col)
        for (int row = 0; row < 4; ++row)
            EXPECT_NEAR(c.camera_to_world[col][row], want[col][row], kTol) << "camera_to_world[" << col << "][" << row << "]";
}

class GltfTest : public ::testing::Test {
protected:
    fs::path dir;

    void SetUp() override {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        std::random_device rd;
        dir = fs::temp_directory_path() /
              ("relit-gltf-" + std::string(info->name()) + "-" + std::to_string(rd()) + std::to_string(rd()));
        ASSERT_TRUE(fs::create_directories(dir)) << dir;
    }
    void TearDown() override {
        std::error_code ec;
        fs::remove_all(dir, ec);
    }

    std::string file(const std::string& name) const { return (dir / name).string(); }

    std::string write_gltf(const std::string& name, const std::string& text) {
        write_text(dir / name, text);
        return file(name);
    }
    std::string write_glb(const std::string& name, const std::vector<uint8_t>& bytes) {
        write_bytes(dir / name, bytes);
        return file(name);
    }

    // Loads `path`, expects a relit::Error of `kind`, returns its message.
    static std::string load_error(const std::string& path, relit::ErrorKind kind = relit::ErrorKind::Format) {
        try {
            relit::load_gltf(path);
        } catch (const relit::Error& e) {
            EXPECT_EQ(static_cast<int>(e.kind()), static_cast<int>(kind)) << e.what();
            return e.what();
        }
        ADD_FAILURE() << path << " loaded but should have been refused";
        return "";
    }
};

// The message names the file and each of the given pieces.
#define EXPECT_MESSAGE(msg, path, ...)                                                   \
    do {                                                                                 \
        const std::string m_ = (msg);                                                    \
        EXPECT_NE(m_.find(path), std::string::npos) << "no file name in: " << m_;        \
        for (const char* piece : {__VA_ARGS__})                                          \
            EXPECT_NE(m_.find(piece), std::string::npos) << "no '" << piece << "' in: " << m_; \
    } while (0)

TEST_F(GltfTest, EmbeddedBuffersLoadInWorldSpace) {
    const std::string path = write_gltf("scene.gltf", reference_scene().gltf_embedded());
    expect_reference_scene(relit::load_gltf(path), path);
}

TEST_F(GltfTest, GlbLoadsTheSameScene) {
    const std::string path = write_glb("scene.glb", reference_scene().glb());
    expect_reference_scene(relit::load_gltf(path), path);
}

TEST_F(GltfTest, ExternalBufferRelativeToTheGltf) {
    const Builder b = reference_scene();
    fs::create_directories(dir / "bin files");
    write_bytes(dir / "bin files" / "scene data.bin", b.bin);
    const std::string path = write_gltf("scene.gltf", b.with_buffer({{"uri", "bin%20files/scene%20data.bin"}}).dump());
    expect_reference_scene(relit::load_gltf(path), path);
}

TEST_F(GltfTest, LoadSceneDispatchesOnExtension) {
    const std::string path = write_glb("scene.GLB", reference_scene().glb());
    expect_reference_scene(relit::load_scene(path), path);
}

TEST_F(GltfTest, MetallicRoughnessMapsToTheCacheModel) {
    const relit::Scene s = relit::load_gltf(write_gltf("scene.gltf", reference_scene().gltf_embedded()));
    ASSERT_EQ(s.materials.size(), 2u);
    EXPECT_EQ(s.materials[0].name, "Copper");
    // baseColor (0.8,0.4,0.2), metallic 0.25, rough 0.5, emissive (1,0.5,0) x strength 4.
    const relit::SurfaceParams p = relit::combine_layers(s.materials[0], relit::ShadingPoint{});
    expect_vec3(p.Kd, {0.6f, 0.3f, 0.15f}, "Kd = base * (1 - metallic)");
    expect_vec3(p.Ks, {0.23f, 0.13f, 0.08f}, "Ks = mix(0.04, base, metallic)");
    EXPECT_NEAR(p.rough, 0.5f, 1e-6f);
    expect_vec3(p.Kr, {0.0575f, 0.0325f, 0.02f}, "Kr = Ks * (1 - rough)^2");
    expect_vec3(p.Ke, {4.0f, 2.0f, 0.0f}, "Ke = emissive * strength");

    // glTF default material: baseColor 1, metallic 1, roughness 1.
    const relit::SurfaceParams d = relit::combine_layers(s.materials[1], relit::ShadingPoint{});
    expect_vec3(d.Kd, {0, 0, 0}, "default Kd");
    expect_vec3(d.Ks, {1, 1, 1}, "default Ks");
    EXPECT_NEAR(d.rough, 1.0f, 1e-6f);
    expect_vec3(d.Kr, {0, 0, 0}, "default Kr");
    expect_vec3(d.Ke, {0, 0, 0}, "default Ke");
}

// alphaMode, alphaCutoff and the baseColorFactor's alpha, with COLOR_0's alpha per vertex
// (docs/baking.md, "Transparency"); bad values are refused naming them.
TEST_F(GltfTest, AlphaModesAndVertexAlphaAreRead) {
    Builder b = reference_scene();
    // The reference quad's 4 vertices get RGBA colours whose alphas are 1, 0.5, 0, 0.25.
    const std::vector<float> rgba = {1, 1, 1, 1, 1, 1, 1, 0.5f, 1, 1, 1, 0, 1, 1, 1, 0.25f};
    const int colour = b.add_accessor(b.add_view(rgba.data(), rgba.size() * 4), kFloat, 4, "VEC4");
    b.doc["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] = colour;
    b.doc["materials"][0]["alphaMode"] = "MASK";
    b.doc["materials"][0]["alphaCutoff"] = 0.2;
    const relit::Scene s = relit::load_gltf(write_gltf("alpha.gltf", b.gltf_embedded()));
    const relit::Material& m = s.materials[0];
    EXPECT_EQ(static_cast<int>(m.alpha_mode), static_cast<int>(relit::AlphaMode::Mask));
    EXPECT_FLOAT_EQ(m.opacity, 0.5f);  // baseColorFactor's alpha
    EXPECT_FLOAT_EQ(m.alpha_cutoff, 0.2f);
    EXPECT_EQ(s.meshes[0].alphas, (std::vector<float>{1, 0.5f, 0, 0.25f}));
    EXPECT_EQ(m.alpha_at(1.0f), 1.0f);  // 0.5 >= 0.2: kept
    EXPECT_EQ(m.alpha_at(0.3f), 0.0f);  // 0.15 < 0.2: cut
    EXPECT_TRUE(s.materials[1].opaque());  // the default material
    relit::Material blend = m;
    blend.alpha_mode = relit::AlphaMode::Blend;
    EXPECT_FLOAT_EQ(blend.alpha_at(0.5f), 0.25f);
    blend.alpha_mode = relit::AlphaMode::Opaque;
    EXPECT_EQ(blend.alpha_at(0.0f), 1.0f);

    b.doc["materials"][0]["alphaMode"] = "GLASS";
    std::string path = write_gltf("bad_mode.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "material 0", "alphaMode", "GLASS");
    b.doc["materials"][0]["alphaMode"] = "BLEND";
    b.doc["materials"][0]["alphaCutoff"] = -1;
    path = write_gltf("bad_cutoff.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "alphaCutoff", "-1");
    b.doc["materials"][0].erase("alphaCutoff");
    const std::vector<float> wild = {1, 1, 1, 1, 1, 1, 1, 2, 1, 1, 1, 0, 1, 1, 1, 0};
    b.doc["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] =
        b.add_accessor(b.add_view(wild.data(), wild.size() * 4), kFloat, 4, "VEC4");
    path = write_gltf("bad_alpha.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "COLOR_0", "alpha 2", "element 1");
}

// An optional extension relit does not apply is named in a warning and the file loads; a
// required one is refused naming it.
TEST_F(GltfTest, OptionalExtensionsAreSkippedWithAWarningRequiredOnesRefused) {
    Builder b = reference_scene();
    b.doc["extensionsUsed"] = {"KHR_materials_emissive_strength", "KHR_materials_transmission", "EXT_fancy"};
    const std::string path = write_gltf("optional.gltf", b.gltf_embedded());
    testing::internal::CaptureStderr();
    const relit::Scene s = relit::load_gltf(path);
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(s.meshes.size(), 2u);
    EXPECT_MESSAGE(err, path, "does not apply", "KHR_materials_transmission", "EXT_fancy");
    EXPECT_EQ(err.find("emissive_strength"), std::string::npos) << err;
    b.doc["extensionsRequired"] = {"KHR_materials_emissive_strength", "EXT_fancy"};
    const std::string required = write_gltf("required.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(required), required, "requires unsupported", "EXT_fancy");
}

TEST_F(GltfTest, DefaultMaterialIsBuiltOnce) {
    Builder b = reference_scene();
    b.doc["nodes"].push_back({{"name", "Second"}, {"mesh", 0}});
    b.doc["nodes"][0]["children"].push_back(3);
    const relit::Scene s = relit::load_gltf(write_gltf("scene.gltf", b.gltf_embedded()));
    ASSERT_EQ(s.meshes.size(), 4u);
    EXPECT_EQ(s.materials.size(), 2u);
    EXPECT_EQ(s.meshes[1].material, 1u);
    EXPECT_EQ(s.meshes[3].material, 1u);
    EXPECT_EQ(s.meshes[3].name, "Root/Second/QuadMesh/1");
}

TEST_F(GltfTest, MirroringTransformFlipsWinding) {
    Builder b;
    const int pos = b.vec3({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
    const int nrm = b.vec3({{0, 0, 1}, {0, 0, 1}, {0, 0, 1}});
    b.doc["meshes"] = json::array({{{"primitives", {{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}}}}}}}});
    b.doc["nodes"] = json::array({{{"scale", {-1, 1, 1}}, {"mesh", 0}}});
    const relit::Scene s = relit::load_gltf(write_gltf("mirror.gltf", b.gltf_embedded()));
    ASSERT_EQ(s.meshes.size(), 1u);
    const relit::Mesh& m = s.meshes[0];
    EXPECT_EQ(m.name, "node0/mesh0/0");
    expect_vec3(m.positions[1], {-1, 0, 0}, "mirrored vertex");
    EXPECT_EQ(m.indices, (std::vector<uint32_t>{0, 2, 1}));
    expect_vec3(m.normals[0], {0, 0, 1}, "normal through the inverse transpose");
    // The winding's geometric normal agrees with the shading normal again.
    const glm::vec3 ng = glm::cross(m.positions[m.indices[1]] - m.positions[m.indices[0]],
                                    m.positions[m.indices[2]] - m.positions[m.indices[0]]);
    EXPECT_GT(glm::dot(ng, m.normals[0]), 0.0f);
}

TEST_F(GltfTest, NonUniformScaleUsesInverseTransposeForNormals) {
    Builder b;
    // A 45-degree slope in the xy plane, normal (1,1,0)/sqrt2; scaling x by 2 makes the
    // surface flatter, so its normal turns towards +y: inverse transpose gives (1/2, 1, 0).
    const int pos = b.vec3({{0, 0, 0}, {1, -1, 0}, {0, 0, 1}});
    const float r = std::sqrt(0.5f);
    const int nrm = b.vec3({{r, r, 0}, {r, r, 0}, {r, r, 0}});
    b.doc["meshes"] = json::array({{{"primitives", {{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}}}}}}}});
    b.doc["nodes"] = json::array({{{"name", "Squash"}, {"matrix", {2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}}, {"mesh", 0}}});
    const relit::Scene s = relit::load_gltf(write_gltf("scale.gltf", b.gltf_embedded()));
    ASSERT_EQ(s.meshes.size(), 1u);
    const glm::vec3 want = glm::normalize(glm::vec3(0.5f, 1.0f, 0.0f));
    expect_vec3(s.meshes[0].normals[0], want, "normal");
    expect_vec3(s.meshes[0].positions[1], {2, -1, 0}, "scaled vertex");
}

TEST_F(GltfTest, InterleavedStrideAndQuantizedTexcoords) {
    Builder b;
    // Interleaved position + normal, 24-byte stride.
    const std::vector<float> inter = {0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 0, 1};
    const int view = b.add_view(inter.data(), inter.size() * 4, 24);
    const int pos = b.add_accessor(view, kFloat, 3, "VEC3");
    const int nrm = b.add_accessor(view, kFloat, 3, "VEC3", 12);
    const std::vector<uint16_t> uv16 = {0, 0, 65535, 0, 0, 32768};
    const int uv = b.add_accessor(b.add_view(uv16.data(), uv16.size() * 2), kUnsignedShort, 3, "VEC2", 0, true);
    const std::vector<uint8_t> idx8 = {2, 1, 0};
    const int idx = b.scalars<uint8_t>(idx8, kUnsignedByte);
    b.doc["meshes"] = json::array({{{"name", "M"},
                                    {"primitives", {{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}, {"TEXCOORD_0", uv}}},
                                                     {"indices", idx}}}}}});
    b.doc["nodes"] = json::array({{{"mesh", 0}}});
    const relit::Scene s = relit::load_gltf(write_gltf("stride.gltf", b.gltf_embedded()));
    ASSERT_EQ(s.meshes.size(), 1u);
    const relit::Mesh& m = s.meshes[0];
    EXPECT_EQ(m.name, "node0/M/0");
    expect_vec3(m.positions[2], {0, 1, 0}, "third position");
    expect_vec3(m.normals[2], {0, 0, 1}, "third normal");
    EXPECT_NEAR(m.uvs[1].x, 1.0f, 1e-6f);
    EXPECT_NEAR(m.uvs[2].y, 32768.0f / 65535.0f, 1e-6f);
    EXPECT_EQ(m.indices, (std::vector<uint32_t>{2, 1, 0}));
}

// KHR_mesh_quantization: normalized SHORT positions (a node scale restores the size), BYTE
// normals and unnormalized BYTE uvs; without the extension declared those types are refused
// naming it.
TEST_F(GltfTest, MeshQuantizationReadsIntegerAttributes) {
    Builder b;
    const std::vector<int16_t> pos16 = {0, 0, 0, 0, 32767, 0, 0, 0, 0, -32767, 0, 0, -32768, 32767, 0, 0};  // VEC3 + 2 bytes of padding
    const int pos = b.add_accessor(b.add_view(pos16.data(), pos16.size() * 2, 8), kShort, 4, "VEC3", 0, true);
    const std::vector<int8_t> n8 = {0, 0, 127, 0, 0, 0, 127, 0, 0, 0, 127, 0, 0, 0, 127, 0};
    const int nrm = b.add_accessor(b.add_view(n8.data(), n8.size(), 4), kByte, 4, "VEC3", 0, true);
    const std::vector<int8_t> uv8 = {0, 0, 1, 0, 0, -1, 2, 2};
    const int uv = b.add_accessor(b.add_view(uv8.data(), uv8.size()), kByte, 4, "VEC2");
    const int idx = b.scalars<uint8_t>({0, 1, 2, 0, 2, 3}, kUnsignedByte);
    b.doc["meshes"] = json::array({{{"primitives", {{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}, {"TEXCOORD_0", uv}}},
                                                      {"indices", idx}}}}}});
    b.doc["nodes"] = json::array({{{"mesh", 0}, {"scale", {2, 2, 2}}}});
    const std::string plain = write_gltf("plain.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(plain), plain, "POSITION", "SHORT", "KHR_mesh_quantization");
    b.doc["extensionsUsed"] = {"KHR_mesh_quantization"};
    b.doc["extensionsRequired"] = {"KHR_mesh_quantization"};
    const relit::Scene s = relit::load_gltf(write_gltf("quantized.gltf", b.gltf_embedded()));
    ASSERT_EQ(s.meshes.size(), 1u);
    const relit::Mesh& m = s.meshes[0];
    expect_vec3(m.positions[1], {2, 0, 0}, "32767 normalized is 1, scaled by 2");
    expect_vec3(m.positions[2], {0, -2, 0}, "-32767 normalized is -1");
    expect_vec3(m.positions[3], {-2, 2, 0}, "-32768 normalized is clamped to -1");
    expect_vec3(m.normals[3], {0, 0, 1}, "BYTE normal");
    EXPECT_EQ(m.uvs[2], glm::vec2(0, -1));
    EXPECT_EQ(m.uvs[3], glm::vec2(2, 2));
}

// Sparse accessors: substitutions over a bufferView's values, and over zeros when the accessor
// has no bufferView; an index past the accessor's count is refused.
TEST_F(GltfTest, SparseAccessorsSubstituteTheirValues) {
    Builder b = reference_scene();
    const std::vector<uint8_t> which = {2};
    const std::vector<glm::vec3> moved = {{5, 5, 0}};
    json& pos_accessor = b.doc["accessors"][0];
    pos_accessor["sparse"] = {{"count", 1},
                              {"indices", {{"bufferView", b.add_view(which.data(), 1)}, {"componentType", kUnsignedByte}}},
                              {"values", {{"bufferView", b.add_view(moved.data(), sizeof(glm::vec3))}}}};
    // An accessor of sparse data only (zeros elsewhere) as the uv set: uvs 1 and 3 given.
    const std::vector<uint16_t> uv_at = {1, 3};
    const std::vector<glm::vec2> uv_val = {{0.25f, 0.5f}, {1, 1}};
    b.doc["accessors"].push_back({{"componentType", kFloat},
                                  {"count", 4},
                                  {"type", "VEC2"},
                                  {"sparse",
                                   {{"count", 2},
                                    {"indices", {{"bufferView", b.add_view(uv_at.data(), 4)}, {"componentType", kUnsignedShort}}},
                                    {"values", {{"bufferView", b.add_view(uv_val.data(), sizeof(glm::vec2) * 2)}}}}}});
    b.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = int(b.doc["accessors"].size()) - 1;
    const relit::Scene s = relit::load_gltf(write_gltf("sparse.gltf", b.gltf_embedded()));
    // The quad: rotated 90 degrees about y, scaled 2, translated (1, 2, 3): local (5, 5, 0) -> (1, 12, -7).
    expect_vec3(s.meshes[0].positions[2], {1, 12, -7}, "substituted position");
    expect_vec3(s.meshes[0].positions[1], {1, 2, 1}, "untouched position");
    EXPECT_EQ(s.meshes[0].uvs[0], glm::vec2(0, 0));
    EXPECT_EQ(s.meshes[0].uvs[1], glm::vec2(0.25f, 0.5f));
    EXPECT_EQ(s.meshes[0].uvs[3], glm::vec2(1, 1));
    const std::vector<uint16_t> past = {1, 9};
    b.doc["accessors"].back()["sparse"]["indices"]["bufferView"] = b.add_view(past.data(), 4);
    const std::string bad = write_gltf("sparse_bad.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(bad), bad, "sparse", "index 9", "out of range");
    // A sparse-only accessor claiming billions of zeros is refused before anything is allocated.
    b.doc["accessors"].back()["count"] = uint64_t{4000000000};
    const std::string huge = write_gltf("sparse_huge.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(huge), huge, "count 4000000000", "without a bufferView");
}

TEST_F(GltfTest, NoScenesUsesEveryRootNode) {
    Builder b = reference_scene();
    b.doc.erase("scenes");
    b.doc.erase("scene");
    // Node 3 is a second root with the mesh; nodes 1 and 2 are children of 0 and not roots.
    b.doc["nodes"].push_back({{"name", "Loose"}, {"translation", {0, 0, -10}}, {"mesh", 0}});
    const relit::Scene s = relit::load_gltf(write_gltf("roots.gltf", b.gltf_embedded()));
    ASSERT_EQ(s.meshes.size(), 4u);
    EXPECT_EQ(s.meshes[2].name, "Loose/QuadMesh/0");
    expect_vec3(s.meshes[2].positions[1], {1, 0, -10}, "untransformed quad vertex 1, moved");
}

TEST_F(GltfTest, DefaultSceneIsHonoured) {
    Builder b = reference_scene();
    b.doc["nodes"].push_back({{"name", "Other"}, {"mesh", 0}});
    b.doc["scenes"].push_back({{"nodes", {3}}});
    b.doc["scene"] = 1;
    const relit::Scene s = relit::load_gltf(write_gltf("scene1.gltf", b.gltf_embedded()));
    ASSERT_EQ(s.meshes.size(), 2u);
    EXPECT_EQ(s.meshes[0].name, "Other/QuadMesh/0");
    ASSERT_EQ(s.cameras.size(), 1u);
    EXPECT_EQ(s.cameras[0].name, "auto");  // scene 1 has no camera
}

TEST_F(GltfTest, NoCameraSynthesizesAutoFramingTheBounds) {
    Builder b = reference_scene();
    b.doc["nodes"][0]["children"] = {1};  // drop the camera node
    const relit::Scene s = relit::load_gltf(write_gltf("nocam.gltf", b.gltf_embedded()));
    ASSERT_EQ(s.cameras.size(), 1u);
    const relit::Camera& c = s.cameras[0];
    EXPECT_EQ(c.name, "auto");
    EXPECT_FLOAT_EQ(c.yfov, 0.6f);
    // World bounds of both primitives: x [1,3], y [2,4], z [1,3]; centre (2,3,2).
    expect_vec3(glm::vec3(c.camera_to_world[0]), {1, 0, 0}, "auto camera x axis");
    expect_vec3(glm::vec3(c.camera_to_world[1]), {0, 1, 0}, "auto camera y axis");
    expect_vec3(glm::vec3(c.camera_to_world[2]), {0, 0, 1}, "auto camera z axis (looks down -Z)");
    const glm::vec3 eye(c.camera_to_world[3]);
    EXPECT_NEAR(eye.x, 2.0f, kTol);
    EXPECT_NEAR(eye.y, 3.0f, kTol);
    EXPECT_GT(eye.z, 3.0f);
    // Every vertex is in front of the camera, past znear, and inside the vertical field of view.
    for (const relit::Mesh& m : s.meshes)
        for (const glm::vec3& p : m.positions) {
            const glm::vec3 d = p - eye;
            EXPECT_GT(-d.z, c.znear);
            EXPECT_LT(std::abs(d.y) / -d.z, std::tan(0.5f * c.yfov));
        }
}

TEST_F(GltfTest, OrthographicCameraIsSkipped) {
    Builder b = reference_scene();
    b.doc["cameras"][0] = {{"type", "orthographic"}, {"orthographic", {{"xmag", 1}, {"ymag", 1}, {"znear", 0.1}, {"zfar", 10}}}};
    const relit::Scene s = relit::load_gltf(write_gltf("ortho.gltf", b.gltf_embedded()));
    ASSERT_EQ(s.cameras.size(), 1u);
    EXPECT_EQ(s.cameras[0].name, "auto");
}

TEST_F(GltfTest, CameraNamesFallBackAndStayUnique) {
    Builder b = reference_scene();
    b.doc["cameras"][0].erase("name");  // node name "CamNode" is used
    b.doc["cameras"].push_back({{"type", "perspective"}, {"perspective", {{"yfov", 0.5}, {"znear", 0.1}}}});
    b.doc["nodes"].push_back({{"camera", 1}});
    b.doc["nodes"].push_back({{"name", "CamNode"}, {"camera", 1}});
    b.doc["nodes"][0]["children"].push_back(3);
    b.doc["nodes"][0]["children"].push_back(4);
    const relit::Scene s = relit::load_gltf(write_gltf("names.gltf", b.gltf_embedded()));
    ASSERT_EQ(s.cameras.size(), 3u);
    EXPECT_EQ(s.cameras[0].name, "CamNode");
    EXPECT_EQ(s.cameras[1].name, "camera1");
    EXPECT_EQ(s.cameras[2].name, "CamNode#2");
    EXPECT_EQ(&s.camera("camera1"), &s.cameras[1]);
}

TEST_F(GltfTest, NonTriangleModesAreSkipped) {
    Builder b = reference_scene();
    b.doc["meshes"][0]["primitives"][1]["mode"] = 1;  // lines
    const relit::Scene s = relit::load_gltf(write_gltf("lines.gltf", b.gltf_embedded()));
    ASSERT_EQ(s.meshes.size(), 1u);
    EXPECT_EQ(s.meshes[0].name, "Root/Quad/QuadMesh/0");
    EXPECT_EQ(s.materials.size(), 1u);  // no primitive needed the default
}

// ---- refusals ---------------------------------------------------------------------------

TEST_F(GltfTest, MissingFileIsAnIoError) {
    const std::string path = file("does-not-exist.gltf");
    EXPECT_MESSAGE(load_error(path, relit::ErrorKind::Io), path, "cannot open");
}

TEST_F(GltfTest, NotJsonIsRefused) {
    const std::string path = write_gltf("junk.gltf", "this is not { json");
    EXPECT_MESSAGE(load_error(path), path, "not valid glTF JSON");
}

TEST_F(GltfTest, NotGltfJsonIsRefused) {
    const std::string path = write_gltf("other.gltf", R"({"hello": "world"})");
    EXPECT_MESSAGE(load_error(path), path, "'asset' is missing");
    const std::string v1 = write_gltf("v1.gltf", R"({"asset": {"version": "1.0"}})");
    EXPECT_MESSAGE(load_error(v1), v1, "version '1.0'");
}

TEST_F(GltfTest, TruncatedGlbIsRefused) {
    std::vector<uint8_t> bytes = reference_scene().glb();
    ASSERT_GT(bytes.size(), 10u);
    bytes.erase(bytes.end() - 10, bytes.end());
    const std::string path = write_glb("cut.glb", bytes);
    EXPECT_MESSAGE(load_error(path), path, "truncated GLB", "header says");
}

TEST_F(GltfTest, GlbChunkPastTheEndIsRefused) {
    std::vector<uint8_t> bytes = reference_scene().glb();
    // Make the JSON chunk claim more bytes than the file has (header length stays consistent).
    const uint32_t huge = 0x7FFFFFF0;
    std::memcpy(bytes.data() + 12, &huge, 4);
    const std::string path = write_glb("chunk.glb", bytes);
    EXPECT_MESSAGE(load_error(path), path, "chunk 0", "runs past the end");
}

TEST_F(GltfTest, GlbWithWrongMagicIsRefused) {
    const std::string path = write_glb("fake.glb", {'n', 'o', 'p', 'e', 0, 0, 0, 0, 0, 0, 0, 0});
    EXPECT_MESSAGE(load_error(path), path, "not a GLB file");
}

TEST_F(GltfTest, AccessorOutOfBoundsIsRefused) {
    Builder b = reference_scene();
    b.doc["accessors"][0]["count"] = 5;  // POSITION: 5 x 12 bytes in a 48-byte view
    const std::string path = write_gltf("oob.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "accessor 0", "mesh 0 'QuadMesh' primitive 0 POSITION", "out of bounds");

    b = reference_scene();
    b.doc["accessors"][1]["byteOffset"] = uint64_t{1} << 62;  // overflow bait
    const std::string p2 = write_gltf("oob2.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(p2), p2, "accessor 1", "NORMAL", "out of bounds");

    b = reference_scene();
    b.doc["bufferViews"][2]["byteLength"] = 1000000;  // view past the end of the buffer
    const std::string p3 = write_gltf("oob3.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(p3), p3, "bufferView 2", "outside buffer 0");
}

TEST_F(GltfTest, IndexOutOfRangeIsRefused) {
    Builder b = reference_scene();
    const int idx = b.scalars<uint32_t>({0, 1, 7}, kUnsignedInt);
    b.doc["meshes"][0]["primitives"][0]["indices"] = idx;
    const std::string path = write_gltf("badindex.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "mesh 0 'QuadMesh' primitive 0", "node 1 'Quad'", "index 7", "out of range");

    // The boundary: index == vertex count (4) is already one past the end.
    b = reference_scene();
    b.doc["meshes"][0]["primitives"][0]["indices"] = b.scalars<uint8_t>({0, 1, 4}, kUnsignedByte);
    const std::string p2 = write_gltf("badindex4.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(p2), p2, "node 1 'Quad'", "index 4", "out of range (4 vertices)");
}

TEST_F(GltfTest, RequiredUnknownExtensionIsRefused) {
    Builder b = reference_scene();
    b.doc["extensionsRequired"] = {"KHR_materials_emissive_strength", "KHR_draco_mesh_compression", "EXT_meshopt_compression"};
    const std::string path = write_gltf("draco.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "KHR_draco_mesh_compression", "EXT_meshopt_compression", "unsupported");
}

TEST_F(GltfTest, UnsupportedAccessorsAreRefused) {
    Builder b = reference_scene();
    b.doc["accessors"][0]["sparse"] = {{"count", 1}};
    std::string path = write_gltf("sparse.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "accessor 0", "sparse");

    b = reference_scene();
    b.doc["accessors"][0]["componentType"] = kUnsignedShort;
    path = write_gltf("ushortpos.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "accessor 0", "POSITION", "componentType 5123");

    b = reference_scene();
    b.doc["accessors"][0]["type"] = "VEC4";
    path = write_gltf("vec4.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "accessor 0", "VEC4");
}

TEST_F(GltfTest, BadReferencesAreRefused) {
    Builder b = reference_scene();
    b.doc["nodes"][1]["mesh"] = 9;
    std::string path = write_gltf("mesh9.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "node 1 'Quad'", "meshes 9");

    b = reference_scene();
    b.doc["meshes"][0]["primitives"][0]["material"] = 3;
    path = write_gltf("mat3.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "primitive 0", "material 3");

    b = reference_scene();
    b.doc["nodes"][1]["children"] = {0};  // cycle 0 -> 1 -> 0
    path = write_gltf("cycle.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "node 0 'Root'", "more than once");

    b = reference_scene();
    b.doc["cameras"][0]["perspective"].erase("yfov");
    path = write_gltf("noyfov.gltf", b.gltf_embedded());
    EXPECT_MESSAGE(load_error(path), path, "camera 0 'MainCam'", "yfov", "missing");
}

TEST_F(GltfTest, BufferProblemsAreRefused) {
    const Builder b = reference_scene();
    std::string path = write_gltf("short.gltf", b.with_buffer({{"uri", "data:application/octet-stream;base64," + base64({1, 2, 3})}}).dump());
    EXPECT_MESSAGE(load_error(path), path, "buffer 0", "byteLength");

    path = write_gltf("b64.gltf", b.with_buffer({{"uri", "data:application/octet-stream;base64,@@@@"}}).dump());
    EXPECT_MESSAGE(load_error(path), path, "buffer 0", "invalid base64");

    path = write_gltf("http.gltf", b.with_buffer({{"uri", "https://example.com/scene.bin"}}).dump());
    EXPECT_MESSAGE(load_error(path), path, "buffer 0", "scheme");

    path = write_gltf("nobin.gltf", b.with_buffer({{"uri", "missing.bin"}}).dump());
    EXPECT_MESSAGE(load_error(path, relit::ErrorKind::Io), path, "buffer 0", "missing.bin", "cannot open");

    path = write_gltf("nouri.gltf", b.with_buffer(json::object()).dump());
    EXPECT_MESSAGE(load_error(path), path, "buffer 0", "no uri");
}

// Damaged files must end in relit::Error, never a crash, a hang or another exception type.
// (Run under AddressSanitizer this also checks that no read leaves the file's bytes.)
TEST_F(GltfTest, DamagedFilesOnlyEverThrowRelitErrors) {
    auto load_quietly = [&](const std::string& path) -> int {
        try {
            relit::load_gltf(path);
            return 0;
        } catch (const relit::Error&) {
            return 1;
        } catch (const std::exception& e) {
            ADD_FAILURE() << path << ": non-relit exception: " << e.what();
            return 2;
        }
    };
    const std::vector<uint8_t> glb = reference_scene().glb();
    // Every truncation point, and the GLB header length patched to match, so the chunk checks
    // (not only the file-size check) are exercised.
    for (size_t n = 0; n < glb.size(); n += 3) {
        std::vector<uint8_t> cut(glb.begin(), glb.begin() + static_cast<std::ptrdiff_t>(n));
        EXPECT_EQ(load_quietly(write_glb("cut.glb", cut)), 1) << "cut at " << n;
        if (n >= 12) {
            const uint32_t len = static_cast<uint32_t>(n);
            std::memcpy(cut.data() + 8, &len, 4);
            EXPECT_EQ(load_quietly(write_glb("cutlen.glb", cut)), 1) << "cut at " << n << " with patched length";
        }
    }
    // Random byte damage in the binary payload and header (seeded: reproducible).
    std::mt19937 rng(1234);
    for (int trial = 0; trial < 300; ++trial) {
        std::vector<uint8_t> bad = glb;
        for (int k = 0; k < 4; ++k) bad[rng() % bad.size()] = static_cast<uint8_t>(rng());
        load_quietly(write_glb("damaged.glb", bad));
    }
    // Hostile numbers in every integer field of accessors and buffer views.
    const Builder ref = reference_scene();
    for (const char* array : {"accessors", "bufferViews"})
        for (size_t i = 0; i < ref.doc[array].size(); ++i)
            for (const auto& [key, value] : ref.doc[array][i].items()) {
                if (!value.is_number()) continue;
                for (json hostile : {json(uint64_t{0xFFFFFFFFFFFFFFFF}), json(-1), json(0x7FFFFFFF), json(3), json(1.5)}) {
                    Builder b = ref;
                    b.doc[array][i][key] = hostile;
                    load_quietly(write_gltf("hostile.gltf", b.gltf_embedded()));
                }
            }
}

}  // namespace

// Every file URI resolves, symlinks followed, inside the allowed folder: the scene's own folder
// by default (the CLI), or a root given by the caller (the service). A URI that leads out is
// refused naming the URI only: the message is the same whether the target exists or not and
// never says its size (the old "byteLength is N but its data has only M bytes" told M).
TEST_F(GltfTest, FileUrisCannotLeaveTheAllowedFolder) {
    const Builder b = reference_scene();
    fs::create_directories(dir / "scene" / "sub");
    fs::create_directories(dir / "outside");
    fs::create_directories(dir / "shared");
    write_bytes(dir / "scene" / "sub" / "ok.bin", b.bin);
    write_bytes(dir / "shared" / "ok.bin", b.bin);
    write_text(dir / "outside" / "secret.txt", std::string(12345, 's'));
    fs::create_symlink("../outside/secret.txt", dir / "scene" / "link_out");
    fs::create_symlink(dir / "outside", dir / "scene" / "abs_dir_out");
    fs::create_symlink("sub/ok.bin", dir / "scene" / "link_in");
    fs::create_symlink(dir / "scene" / "sub", dir / "scene" / "abs_dir_in");
    auto scene_with = [&](const std::string& name, const std::string& uri) {
        write_text(dir / "scene" / name, b.with_buffer({{"uri", uri}}).dump());
        return (dir / "scene" / name).string();
    };
    auto refused = [&](const std::string& uri, const std::string& allowed = {}) {
        const std::string path = scene_with("escape.gltf", uri);
        try {
            relit::load_gltf(path, allowed);
            ADD_FAILURE() << uri << " was read";
            return std::string();
        } catch (const relit::Error& e) {
            const std::string m = e.what();
            EXPECT_EQ(static_cast<int>(e.kind()), static_cast<int>(relit::ErrorKind::Io)) << m;
            EXPECT_NE(m.find(path), std::string::npos) << m;
            EXPECT_NE(m.find("buffer 0"), std::string::npos) << m;
            EXPECT_NE(m.find("URI '" + uri.substr(0, 64)), std::string::npos) << m;  // quoted names are cut at 64
            EXPECT_NE(m.find("' is outside the allowed folder"), std::string::npos) << m;
            EXPECT_EQ(m.find("12345"), std::string::npos) << "the message tells the target's size: " << m;
            // Nothing past the URI that could differ with the target: the same text for all.
            const size_t at = m.find("' is outside");
            return at == std::string::npos ? m : m.substr(at);
        }
    };
    const std::string same = refused("../outside/secret.txt");
    EXPECT_EQ(refused("../outside/no-such-file.bin"), same) << "existence must not show";
    EXPECT_EQ(refused("%2E%2E/outside/secret.txt"), same);
    EXPECT_EQ(refused("sub/../../outside/secret.txt"), same);
    EXPECT_EQ(refused((dir / "outside" / "secret.txt").string()), same);  // absolute
    EXPECT_EQ(refused("link_out"), same);                                  // a symlink leading out
    EXPECT_EQ(refused("abs_dir_out/secret.txt"), same);                    // through an absolute one
    EXPECT_EQ(refused("../shared/ok.bin"), same);  // a sibling is outside the scene's folder too

    // Inside: plain, with a detour, through relative and absolute symlinks that stay inside.
    for (const char* uri : {"sub/ok.bin", "sub/../sub/ok.bin", "./sub//ok.bin", "link_in", "abs_dir_in/ok.bin"}) {
        const std::string path = scene_with("inside.gltf", uri);
        expect_reference_scene(relit::load_gltf(path), path);
    }
    // A wider allowed folder (a service's root) lets the scene read beside its folder, and
    // still not above the root.
    const std::string shared = scene_with("shared.gltf", "../shared/ok.bin");
    expect_reference_scene(relit::load_gltf(shared, dir.string()), shared);
    EXPECT_EQ(refused("../../outside-root.bin", dir.string()), same);
    // The scene file itself must lie inside that root.
    write_text(dir / "outside" / "s.gltf", b.with_buffer({{"uri", "x.bin"}}).dump());
    try {
        relit::load_gltf((dir / "outside" / "s.gltf").string(), (dir / "scene").string());
        ADD_FAILURE() << "a scene outside the root loaded";
    } catch (const relit::Error& e) {
        EXPECT_NE(std::string(e.what()).find("the scene file is outside the allowed folder"), std::string::npos) << e.what();
    }
}

// Images are not read yet, but their URIs follow the same rule.
TEST_F(GltfTest, ImageUrisCannotLeaveTheAllowedFolder) {
    json doc = json::parse(reference_scene().gltf_embedded());
    doc["images"] = json::array({{{"uri", "textures/wood.png"}}});
    const std::string ok = write_gltf("img.gltf", doc.dump());
    EXPECT_NO_THROW(relit::load_gltf(ok));  // inside (and missing: images are not opened)
    doc["images"].push_back({{"uri", "../../etc/passwd"}});
    const std::string path = write_gltf("img_out.gltf", doc.dump());
    EXPECT_MESSAGE(load_error(path, relit::ErrorKind::Io), path, "image 1", "URI '../../etc/passwd' is outside the allowed folder");
}

// Names and values quoted from the JSON are cut to 64 characters, and the JSON parser's
// "last read" excerpt of the input is dropped: a file that is not glTF is not echoed.
TEST_F(GltfTest, MessagesDoNotEchoTheFilesContent) {
    // A quote makes the parser read on to the line's end, which it used to quote back.
    const std::string path = write_gltf("text.gltf", "\"secret-password-line\n");
    const std::string m = load_error(path);
    EXPECT_MESSAGE(m, path, "not valid glTF JSON");
    EXPECT_EQ(m.find("secret"), std::string::npos) << m;
    json doc = json::parse(reference_scene().gltf_embedded());
    doc["asset"]["version"] = std::string(5000, 'v');
    const std::string v = write_gltf("longversion.gltf", doc.dump());
    const std::string mv = load_error(v);
    EXPECT_MESSAGE(mv, v, "glTF version");
    EXPECT_LT(mv.size(), v.size() + 200) << mv;
}
