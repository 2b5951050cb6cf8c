// Scene content hashes: the same content hashes the same, one changed byte changes it, and a
// baked cache carries the hash of its scene through write and read (relit.sceneHash).
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>

#include "relit/bake.hpp"
#include "relit/cache.hpp"
#include "relit/error.hpp"
#include "relit/scene.hpp"
#include "test_util.hpp"

using namespace relit;

namespace {

bool is_hex16(const std::string& s) {
    if (s.size() != 16) return false;
    for (char c : s)
        if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
    return true;
}

std::string hash_of(const std::string& text) {
    ContentHasher h;
    h.add(text.data(), text.size());
    return h.hex();
}

void write_bytes(const std::string& path, const std::vector<uint8_t>& bytes) {
    std::ofstream f(path, std::ios::binary);
    f.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    ASSERT_TRUE(f.good()) << path;
}

void write_text(const std::string& path, const std::string& text) {
    write_bytes(path, std::vector<uint8_t>(text.begin(), text.end()));
}

// One triangle facing a camera 3 in front of it; its positions live in tri.bin beside the .gltf.
std::vector<uint8_t> triangle_bin() {
    const float p[9] = {-1, -1, 0, 1, -1, 0, 0, 1, 0};
    std::vector<uint8_t> b(sizeof p);
    std::memcpy(b.data(), p, sizeof p);
    return b;
}

const char* kTriangleGltf = R"({
  "asset": {"version": "2.0"},
  "buffers": [{"uri": "tri.bin", "byteLength": 36}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
  "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}}],
  "nodes": [{"mesh": 0}, {"camera": 0, "translation": [0, 0, 3]}],
  "scenes": [{"nodes": [0, 1]}]
})";

}  // namespace

TEST(SceneHash, HasherIsFnv1a64) {
    // Reference values of 64-bit FNV-1a (the IETF draft's test vectors).
    EXPECT_EQ(hash_of(""), "cbf29ce484222325");
    EXPECT_EQ(hash_of("a"), "af63dc4c8601ec8c");
    EXPECT_EQ(hash_of("foobar"), "85944171f73967e8");
    ContentHasher h;
    h.add_u64(0x0102030405060708ull);  // fed little-endian
    const uint8_t le[8] = {8, 7, 6, 5, 4, 3, 2, 1};
    ContentHasher g;
    g.add(le, 8);
    EXPECT_EQ(h.value(), g.value());
}

TEST(SceneHash, GltfHashIsStableAndFollowsEveryByteOfItsBuffers) {
    test::TempDir dir;
    const std::string gltf = dir.file("tri.gltf");
    write_text(gltf, kTriangleGltf);
    std::vector<uint8_t> bin = triangle_bin();
    write_bytes(dir.file("tri.bin"), bin);

    const std::string first = load_gltf(gltf).content_hash;
    EXPECT_TRUE(is_hex16(first)) << first;
    EXPECT_EQ(load_gltf(gltf).content_hash, first);
    EXPECT_EQ(load_scene(gltf).content_hash, first);

    bin[5] ^= 0x01;  // one bit of one vertex coordinate in the external buffer
    write_bytes(dir.file("tri.bin"), bin);
    const std::string edited = load_gltf(gltf).content_hash;
    EXPECT_TRUE(is_hex16(edited));
    EXPECT_NE(edited, first);
    bin[5] ^= 0x01;
    write_bytes(dir.file("tri.bin"), bin);
    EXPECT_EQ(load_gltf(gltf).content_hash, first) << "restoring the byte restores the hash";

    // The .gltf's own bytes count too (here one more space).
    std::string text = kTriangleGltf;
    text.insert(1, " ");
    write_text(gltf, text);
    EXPECT_NE(load_gltf(gltf).content_hash, first);
}

TEST(SceneHash, EmbeddedBufferIsPartOfTheFile) {
    test::TempDir dir;
    // "AACAvwAAgL8AAAAAAACAPwAAgL8AAAAAAAAAAAAAgD8AAAAA" is triangle_bin() in base64.
    std::string text = kTriangleGltf;
    const std::string uri = "\"uri\": \"tri.bin\"";
    const std::string data = "\"uri\": \"data:application/octet-stream;base64,AACAvwAAgL8AAAAAAACAPwAAgL8AAAAAAAAAAAAAgD8AAAAA\"";
    text.replace(text.find(uri), uri.size(), data);
    write_text(dir.file("a.gltf"), text);
    const Scene a = load_gltf(dir.file("a.gltf"));
    ASSERT_EQ(a.meshes.size(), 1u);
    EXPECT_EQ(a.meshes[0].positions[2], glm::vec3(0, 1, 0));
    const std::string h = a.content_hash;
    // The same file under another name hashes the same: the hash is of content, not the path.
    write_text(dir.file("b.gltf"), text);
    EXPECT_EQ(load_gltf(dir.file("b.gltf")).content_hash, h);
    text.replace(text.find("AACAvwAA"), 8, "AACAvwAB");
    write_text(dir.file("c.gltf"), text);
    EXPECT_NE(load_gltf(dir.file("c.gltf")).content_hash, h);
}

TEST(SceneHash, DemoHashIsStableAcrossBuilds) {
    const Scene a = make_demo_scene();
    const Scene b = make_demo_scene();
    EXPECT_TRUE(is_hex16(a.content_hash)) << a.content_hash;
    EXPECT_EQ(a.content_hash, b.content_hash);
    EXPECT_EQ(a.content_hash, mesh_content_hash(a.meshes));
    // Any change to the generated geometry shows.
    std::vector<Mesh> moved = a.meshes;
    moved.back().positions[0].x += 1e-3f;
    EXPECT_NE(mesh_content_hash(moved), a.content_hash);
}

TEST(SceneHash, BakedCacheCarriesTheSceneHashThroughWriteAndRead) {
    test::TempDir dir;
    write_text(dir.file("tri.gltf"), kTriangleGltf);
    write_bytes(dir.file("tri.bin"), triangle_bin());
    const Scene s = load_gltf(dir.file("tri.gltf"));
    BakeOptions o;
    o.width = 16;
    o.height = 12;
    o.ao_samples = 0;
    const Cache c = bake(s, o, nullptr);
    EXPECT_EQ(c.header.scene_hash, s.content_hash);
    write_cache(c, dir.file("tri.exr"));
    const Cache back = read_cache(dir.file("tri.exr"));
    EXPECT_EQ(back.header.scene_hash, s.content_hash);
    EXPECT_EQ(back.header.scene, s.source);
    EXPECT_NE(describe_cache(back, "tri.exr").find(s.content_hash), std::string::npos);

    // A scene built in code has no hash, and its cache says so by leaving the attribute out.
    Scene bare = s;
    bare.content_hash.clear();
    const Cache nc = bake(bare, o, nullptr);
    write_cache(nc, dir.file("bare.exr"));
    EXPECT_EQ(read_cache(dir.file("bare.exr")).header.scene_hash, "");
}

TEST(SceneHash, ForeignCacheWithoutTheAttributeReadsAnEmptyHash) {
    // Another renderer's EXR: P, N, albedo only, read through the generic mapping.
    test::TempDir dir;
    const std::string path = dir.file("foreign.exr");
    const int w = 4, h = 2;
    std::vector<float> plane(size_t(w * h), 0.5f);
    Imf::Header header(w, h);
    Imf::FrameBuffer fb;
    for (const char* name : {"P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "Kd.R", "Kd.G", "Kd.B"}) {
        header.channels().insert(name, Imf::Channel(Imf::FLOAT));
        fb.insert(name, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(plane.data()), sizeof(float), sizeof(float) * w));
    }
    {
        Imf::OutputFile out(path.c_str(), header);
        out.setFrameBuffer(fb);
        out.writePixels(h);
    }
    const ChannelMapping m = load_channel_mapping("generic");
    const Cache c = read_cache(path, &m);
    EXPECT_EQ(c.header.scene_hash, "");
    EXPECT_EQ(c.header.scene, "");
}
