// Textured glTF materials in the baker (docs/textures.md): every asset is written by the test
// (images encoded with the same libraries relit decodes with), baked, and the cache compared
// with values worked out here from the texels.
//
// The scene: a quad spanning x, y in [-1, 1] at z = 0, facing +Z, uv (0, 0) at its top-left
// corner (-1, 1) and (1, 1) at the bottom-right; a camera at z = 3 with tan(yfov / 2) = 1/3,
// so the quad fills a square image exactly and pixel (x, y) of a 64x64 bake sees
// uv = ((x + 0.5) / 64, (y + 0.5) / 64) (a plane parallel to the image maps affinely).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <Imath/half.h>
#include <glm/glm.hpp>

#include "gltf_builder.hpp"
#include "relit/bake.hpp"
#include "relit/cache.hpp"
#include "relit/error.hpp"
#include "relit/scene.hpp"
#include "relit/texture.hpp"
#include "test_util.hpp"

namespace {

using namespace relit::test::gltf;
using relit::Image8;

constexpr int kSize = 64;  // the bake's width and height

// Half channels (Kd, Ks, rough, Kr, Ke, ao, N) hold values rounded to 11 significant bits: a
// relative error up to 2^-11, so 1e-3 relative (plus 1e-6 absolute for zeros) is what a value
// computed exactly here may differ by.
void expect_half_near(float got, float want, const std::string& what) {
    EXPECT_NEAR(got, want, 1e-3f * std::abs(want) + 1e-6f) << what;
}

Image8 make_image(int w, int h, const std::function<std::array<uint8_t, 4>(int, int)>& texel) {
    Image8 img;
    img.width = w;
    img.height = h;
    img.rgba.resize(size_t(w) * size_t(h) * 4);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const auto t = texel(x, y);
            std::copy(t.begin(), t.end(), img.rgba.begin() + (ptrdiff_t(y) * w + x) * 4);
        }
    return img;
}

struct TexturedQuad {
    relit::test::TempDir dir;
    Builder b;

    TexturedQuad() {
        const std::vector<glm::vec3> pos = {{-1, 1, 0}, {1, 1, 0}, {1, -1, 0}, {-1, -1, 0}};
        const std::vector<glm::vec3> nrm(4, glm::vec3(0, 0, 1));
        const std::vector<glm::vec2> uv = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
        const std::vector<uint16_t> idx = {0, 3, 2, 0, 2, 1};
        json attrs = {{"POSITION", b.vec3(pos)}, {"NORMAL", b.vec3(nrm)}, {"TEXCOORD_0", b.vec2(uv)}};
        b.doc["meshes"] = {{{"name", "quad"},
                            {"primitives", {{{"attributes", attrs}, {"indices", b.scalars(idx, kUnsignedShort)}, {"material", 0}}}}}};
        b.doc["nodes"] = {{{"name", "quad"}, {"mesh", 0}}, {{"name", "cam"}, {"camera", 0}, {"translation", {0, 0, 3}}}};
        b.doc["scenes"] = {{{"nodes", {0, 1}}}};
        b.doc["cameras"] = {{{"type", "perspective"}, {"perspective", {{"yfov", 2.0 * std::atan(1.0 / 3.0)}, {"znear", 0.1}}}}};
        b.doc["materials"] = {{{"name", "m"}, {"pbrMetallicRoughness", {{"metallicFactor", 0.0}}}}};
        b.doc["images"] = json::array();
        b.doc["textures"] = json::array();
        b.doc["samplers"] = json::array();
    }
    json& material() { return b.doc["materials"][0]; }
    json& pbr() { return material()["pbrMetallicRoughness"]; }

    // An image written as a PNG file beside the .gltf; its index.
    int image_file(const std::string& name, const std::vector<uint8_t>& bytes) {
        write_bytes(dir.path() / name, bytes);
        b.doc["images"].push_back({{"uri", name}});
        return int(b.doc["images"].size()) - 1;
    }
    int png(const std::string& name, const Image8& img) { return image_file(name, relit::encode_png(img)); }
    // A texture of `image` with a sampler (none when `sampler` is null); its index.
    int texture(int image, const json& sampler = nullptr) {
        json t = {{"source", image}};
        if (!sampler.is_null()) {
            b.doc["samplers"].push_back(sampler);
            t["sampler"] = int(b.doc["samplers"].size()) - 1;
        }
        b.doc["textures"].push_back(t);
        return int(b.doc["textures"].size()) - 1;
    }
    std::string write(const std::string& name = "quad.gltf") {
        const std::string path = dir.file(name);
        write_text(path, b.gltf_embedded());
        return path;
    }
    relit::Cache bake(int spp = 1) {
        const relit::Scene scene = relit::load_scene(write());
        relit::BakeOptions o;
        o.width = kSize;
        o.height = kSize;
        o.spp = spp;
        o.ao_samples = 0;
        return relit::bake(scene, o, nullptr);
    }
};

float at(const relit::Cache& c, const char* ch, int x, int y) { return c.plane(ch)[size_t(y) * kSize + size_t(x)]; }

const json kNearest = {{"magFilter", 9728}, {"minFilter", 9728}};

// An 8x8 texture of distinct texels, read with NEAREST: each texel lands on its own 8x8 block
// of pixels, through the uv mapping, each wrap mode, and KHR_texture_transform.
TEST(GltfTexture, CheckerTexelsLandWhereTheUvMappingWrapAndTransformPutThem) {
    // Texel (i, j): R = 20 + 25 i, G = 20 + 25 j, B = 200, in sRGB.
    const Image8 img = make_image(8, 8, [](int i, int j) {
        return std::array<uint8_t, 4>{uint8_t(20 + 25 * i), uint8_t(20 + 25 * j), 200, 255};
    });
    auto wrap = [](int k, int n, int mode) {
        if (mode == 33071) return std::clamp(k, 0, n - 1);
        if (mode == 33648) {
            const int m = ((k % (2 * n)) + 2 * n) % (2 * n);
            return m < n ? m : 2 * n - 1 - m;
        }
        return ((k % n) + n) % n;
    };
    struct Case {
        const char* name;
        int wrap;                // both axes
        glm::vec2 offset, scale;
        float rotation;
    };
    const Case cases[] = {
        {"identity", 10497, {0, 0}, {1, 1}, 0.0f},
        {"repeat, scaled 2x and offset", 10497, {0.25f, 0.0f}, {2, 2}, 0.0f},
        {"mirrored repeat", 33648, {0.0f, 0.5f}, {2, 2}, 0.0f},
        {"clamp to edge", 33071, {-0.25f, 0.0f}, {2, 1.5f}, 0.0f},
        {"rotated 90 degrees", 10497, {0, 0}, {1, 1}, float(M_PI / 2)},
    };
    for (const Case& c : cases) {
        TexturedQuad q;
        json sampler = kNearest;
        sampler["wrapS"] = c.wrap;
        sampler["wrapT"] = c.wrap;
        json info = {{"index", q.texture(q.png("checker.png", img), sampler)}};
        if (c.name != std::string("identity"))
            info["extensions"] = {{"KHR_texture_transform",
                                   {{"offset", {c.offset.x, c.offset.y}}, {"scale", {c.scale.x, c.scale.y}}, {"rotation", c.rotation}}}};
        q.pbr()["baseColorTexture"] = info;
        const relit::Cache cache = q.bake();
        int checked = 0;
        for (int y = 0; y < kSize; y += 3)
            for (int x = 0; x < kSize; x += 3) {
                const float u = (x + 0.5f) / kSize, v = (y + 0.5f) / kSize;
                // KHR_texture_transform, written out: u' = cos sx u + sin sy v + ox, v' = -sin sx u + cos sy v + oy.
                const float cs = std::cos(c.rotation), sn = std::sin(c.rotation);
                const float tu = cs * c.scale.x * u + sn * c.scale.y * v + c.offset.x;
                const float tv = -sn * c.scale.x * u + cs * c.scale.y * v + c.offset.y;
                const float fi = std::floor(tu * 8.0f), fj = std::floor(tv * 8.0f);
                // Skip pixels whose transformed centre lies within float rounding of a texel edge.
                if (std::abs(tu * 8.0f - std::round(tu * 8.0f)) < 1e-3f || std::abs(tv * 8.0f - std::round(tv * 8.0f)) < 1e-3f)
                    continue;
                const int i = wrap(int(fi), 8, c.wrap), j = wrap(int(fj), 8, c.wrap);
                const std::string where = std::string(c.name) + " pixel " + std::to_string(x) + "," + std::to_string(y);
                expect_half_near(at(cache, "Kd.R", x, y), relit::srgb_to_linear(uint8_t(20 + 25 * i)), where + " R");
                expect_half_near(at(cache, "Kd.G", x, y), relit::srgb_to_linear(uint8_t(20 + 25 * j)), where + " G");
                ++checked;
            }
        EXPECT_GT(checked, 400) << c.name;
    }
}

// baseColorTexture is sRGB: a texel of 128 (50.2% of full scale) bakes to its linear value,
// 0.2158; metallicRoughnessTexture is linear: the same 128 in G is roughness 0.502.
TEST(GltfTexture, SrgbTexelsDecodeToLinearAndDataTexturesDoNot) {
    TexturedQuad q;
    const int grey = q.png("grey.png", make_image(4, 4, [](int, int) { return std::array<uint8_t, 4>{128, 128, 128, 255}; }));
    q.pbr()["baseColorTexture"] = {{"index", q.texture(grey)}};
    q.pbr()["metallicRoughnessTexture"] = {{"index", q.texture(grey)}};
    q.pbr()["metallicFactor"] = 0.0;
    const relit::Cache cache = q.bake();
    const double lin = std::pow((128.0 / 255.0 + 0.055) / 1.055, 2.4);  // IEC 61966-2-1
    EXPECT_NEAR(lin, 0.21586, 1e-5);
    for (int y : {5, 30, 60})
        for (int x : {3, 33, 62}) {
            expect_half_near(at(cache, "Kd.G", x, y), float(lin), "Kd");
            expect_half_near(at(cache, "rough", x, y), 128.0f / 255.0f, "rough");
        }
}

// metallicRoughnessTexture (G roughness, B metalness), emissiveTexture (sRGB) times
// emissiveFactor times KHR_materials_emissive_strength, and occlusionTexture (R, with strength)
// land in Ks / Kd / rough / Kr / Ke / ao as gltf.cpp's mapping says.
TEST(GltfTexture, MetallicRoughnessEmissiveAndOcclusionChannelsLandAsMapped) {
    TexturedQuad q;
    // Left texel: metal (B 255), roughness 64/255; right: dielectric (B 0), roughness 200/255.
    const int mr = q.png("mr.png", make_image(2, 1, [](int i, int) {
        return i == 0 ? std::array<uint8_t, 4>{0, 64, 255, 255} : std::array<uint8_t, 4>{0, 200, 0, 255};
    }));
    const int em = q.png("em.png", make_image(1, 1, [](int, int) { return std::array<uint8_t, 4>{255, 128, 0, 255}; }));
    const int occ = q.png("occ.png", make_image(1, 1, [](int, int) { return std::array<uint8_t, 4>{100, 0, 0, 255}; }));
    q.pbr() = {{"baseColorFactor", {0.8, 0.6, 0.4, 1.0}},
               {"metallicFactor", 1.0},
               {"roughnessFactor", 1.0},
               {"metallicRoughnessTexture", {{"index", q.texture(mr, kNearest)}}}};
    q.material()["emissiveFactor"] = {1.0, 0.5, 1.0};
    q.material()["emissiveTexture"] = {{"index", q.texture(em)}};
    q.material()["extensions"] = {{"KHR_materials_emissive_strength", {{"emissiveStrength", 2.0}}}};
    q.material()["occlusionTexture"] = {{"index", q.texture(occ)}, {"strength", 0.5}};
    q.b.doc["extensionsUsed"] = {"KHR_materials_emissive_strength"};
    const relit::Cache cache = q.bake();
    const glm::vec3 base(0.8f, 0.6f, 0.4f);
    const float e_g = relit::srgb_to_linear(128) * 0.5f * 2.0f;
    const float ao = 1.0f + 0.5f * (100.0f / 255.0f - 1.0f);
    for (int y : {4, 40}) {
        // Left half: a metal, Kd 0, Ks = base, Kr = Ks (1 - r)^2.
        const float r0 = 64.0f / 255.0f, r1 = 200.0f / 255.0f;
        expect_half_near(at(cache, "Kd.R", 10, y), 0.0f, "metal Kd");
        expect_half_near(at(cache, "Ks.G", 10, y), base.g, "metal Ks");
        expect_half_near(at(cache, "rough", 10, y), r0, "metal rough");
        expect_half_near(at(cache, "Kr.B", 10, y), base.b * (1 - r0) * (1 - r0), "metal Kr");
        // Right half: a dielectric, Kd = base, Ks 0.04.
        expect_half_near(at(cache, "Kd.R", 50, y), base.r, "dielectric Kd");
        expect_half_near(at(cache, "Ks.R", 50, y), 0.04f, "dielectric Ks");
        expect_half_near(at(cache, "rough", 50, y), r1, "dielectric rough");
        for (int x : {10, 50}) {
            expect_half_near(at(cache, "Ke.R", x, y), 2.0f, "Ke.R");
            expect_half_near(at(cache, "Ke.G", x, y), e_g, "Ke.G");
            expect_half_near(at(cache, "Ke.B", x, y), 0.0f, "Ke.B");
            expect_half_near(at(cache, "ao", x, y), ao, "ao");
        }
    }
}

// The angle between the baked N and the quad's +Z, and the azimuth it leans towards.
void expect_tilt(const relit::Cache& cache, glm::vec3 towards, float degrees, const std::string& what) {
    for (int y : {8, 40})
        for (int x : {8, 56}) {
            const glm::vec3 n(at(cache, "N.X", x, y), at(cache, "N.Y", x, y), at(cache, "N.Z", x, y));
            const float angle = std::acos(std::clamp(n.z / glm::length(n), -1.0f, 1.0f)) * float(180.0 / M_PI);
            // N is stored as half: each component within 2^-11 relative, about 0.06 degrees.
            EXPECT_NEAR(angle, degrees, 0.1f) << what;
            const glm::vec3 lean = glm::normalize(glm::vec3(n.x, n.y, 0.0f));
            EXPECT_GT(glm::dot(lean, towards), 0.999f) << what << ": leans towards " << lean.x << ", " << lean.y;
        }
}

// A uniform normal map of tangent-space normal (sin 30, 0, cos 30) tilts N by 30 degrees
// towards the tangent: +u, world +X, with tangents generated from the uvs; `scale` 0.5 halves
// the tangent-space x; the file's own TANGENT is used when given; +Y in the map leans towards
// -v, "up" in the image (world +Y here).
TEST(GltfTexture, NormalMapTiltsTheNormalByTheExpectedAngle) {
    auto encode = [](glm::vec3 n) {
        return std::array<uint8_t, 4>{uint8_t(std::lround((n.x * 0.5f + 0.5f) * 255.0f)),
                                      uint8_t(std::lround((n.y * 0.5f + 0.5f) * 255.0f)),
                                      uint8_t(std::lround((n.z * 0.5f + 0.5f) * 255.0f)), 255};
    };
    // The angle the 8-bit texel itself encodes (its rounding moves it by up to ~0.2 degrees).
    auto decoded_angle = [](std::array<uint8_t, 4> t, float scale) {
        glm::vec3 n = glm::vec3(t[0], t[1], t[2]) / 255.0f * 2.0f - 1.0f;
        n.x *= scale;
        n.y *= scale;
        return float(std::acos(glm::normalize(n).z) * 180.0 / M_PI);
    };
    const float s30 = 0.5f, c30 = std::sqrt(3.0f) / 2.0f;
    const auto along_t = encode({s30, 0, c30});
    const auto along_b = encode({0, s30, c30});
    struct Case {
        const char* name;
        std::array<uint8_t, 4> texel;
        float scale;
        bool file_tangents;
        glm::vec3 towards;
        float rotation = 0.0f;  // KHR_texture_transform on the normal map
    };
    const Case cases[] = {
        {"generated tangents", along_t, 1.0f, false, {1, 0, 0}},
        {"scale 0.5", along_t, 0.5f, false, {1, 0, 0}},
        {"bitangent is up in the image", along_b, 1.0f, false, {0, 1, 0}},
        {"the file's TANGENT (+Y)", along_t, 1.0f, true, {0, 1, 0}},
        // Rotated 90 degrees (u' = v, v' = -u): the map's +x runs along +v, down the quad.
        {"a map turned by KHR_texture_transform", along_t, 1.0f, false, {0, -1, 0}, float(M_PI / 2)},
    };
    for (const Case& c : cases) {
        TexturedQuad q;
        const int img = q.png("n.png", make_image(4, 4, [&](int, int) { return c.texel; }));
        q.material()["normalTexture"] = {{"index", q.texture(img)}, {"scale", c.scale}};
        if (c.rotation != 0.0f)
            q.material()["normalTexture"]["extensions"] = {{"KHR_texture_transform", {{"rotation", c.rotation}}}};
        if (c.file_tangents) {
            const std::vector<glm::vec4> tan(4, glm::vec4(0, 1, 0, 1));
            q.b.doc["meshes"][0]["primitives"][0]["attributes"]["TANGENT"] =
                q.b.add_accessor(q.b.add_view(tan.data(), tan.size() * sizeof(glm::vec4)), kFloat, 4, "VEC4");
        }
        const float want = decoded_angle(c.texel, c.scale);
        if (c.scale == 1.0f) EXPECT_NEAR(want, 30.0f, 0.3f);
        expect_tilt(q.bake(), c.towards, want, c.name);
    }
}

// A checker of single black and white texels, 512 across a 64-pixel image (8 texels per pixel):
// with the default (trilinear) sampler a 1-spp bake gives each pixel the checker's mean, 0.5
// linear, within 2%; 16 spp too (each sample reads its own, smaller footprint). Without mip
// maps (minFilter NEAREST) the same bake aliases to black and white pixels.
TEST(GltfTexture, MipmappedMinificationOfAFineCheckerGivesItsMean) {
    const Image8 checker = make_image(512, 512, [](int x, int y) {
        const uint8_t v = ((x + y) & 1) ? 255 : 0;
        return std::array<uint8_t, 4>{v, v, v, 255};
    });
    for (int spp : {1, 16}) {
        TexturedQuad q;
        q.pbr()["baseColorTexture"] = {{"index", q.texture(q.png("checker.png", checker))}};
        const relit::Cache cache = q.bake(spp);
        double sum = 0.0;
        for (int y = 0; y < kSize; ++y)
            for (int x = 0; x < kSize; ++x) {
                const float kd = at(cache, "Kd.R", x, y);
                EXPECT_NEAR(kd, 0.5f, 0.01f) << spp << " spp, pixel " << x << "," << y;
                sum += kd;
            }
        EXPECT_NEAR(sum / (kSize * kSize), 0.5, 0.01) << spp << " spp";
    }
    TexturedQuad q;
    q.pbr()["baseColorTexture"] = {{"index", q.texture(q.png("checker.png", checker), kNearest)}};
    const relit::Cache aliased = q.bake(1);
    int extreme = 0;
    for (int y = 0; y < kSize; ++y)
        for (int x = 0; x < kSize; ++x) extreme += (at(aliased, "Kd.R", x, y) < 0.01f || at(aliased, "Kd.R", x, y) > 0.99f);
    EXPECT_EQ(extreme, kSize * kSize) << "without mip maps every pixel reads one texel";
}

// TEXCOORD_1 feeds a texture whose texCoord is 1; COLOR_0's rgb multiplies the base colour.
TEST(GltfTexture, SecondUvSetAndVertexColours) {
    TexturedQuad q;
    // The second uv set is the first mirrored left to right.
    const std::vector<glm::vec2> uv1 = {{1, 0}, {0, 0}, {0, 1}, {1, 1}};
    const std::vector<glm::vec3> colour(4, glm::vec3(0.5f, 1.0f, 0.25f));
    json& attrs = q.b.doc["meshes"][0]["primitives"][0]["attributes"];
    attrs["TEXCOORD_1"] = q.b.vec2(uv1);
    attrs["COLOR_0"] = q.b.vec3(colour);
    const int halves = q.png("halves.png", make_image(2, 1, [](int i, int) {
        return i == 0 ? std::array<uint8_t, 4>{255, 255, 255, 255} : std::array<uint8_t, 4>{0, 0, 0, 255};
    }));
    q.pbr()["baseColorTexture"] = {{"index", q.texture(halves, kNearest)}, {"texCoord", 1}};
    const relit::Cache cache = q.bake();
    // Set 1 mirrors: the left of the image reads the texture's right (black) half.
    expect_half_near(at(cache, "Kd.R", 10, 30), 0.0f, "left");
    expect_half_near(at(cache, "Kd.R", 50, 30), 0.5f, "right R");
    expect_half_near(at(cache, "Kd.G", 50, 30), 1.0f, "right G");
    expect_half_near(at(cache, "Kd.B", 50, 30), 0.25f, "right B");
}

// A MASK material whose baseColorTexture alpha is 0 on the texture's left half: those pixels
// are cut out (no surface behind: A = 0), the right half is kept.
TEST(GltfTexture, TextureAlphaCutsOutAMaskedMaterial) {
    TexturedQuad q;
    const int img = q.png("alpha.png", make_image(2, 1, [](int i, int) {
        return std::array<uint8_t, 4>{200, 200, 200, uint8_t(i == 0 ? 0 : 255)};
    }));
    q.pbr()["baseColorTexture"] = {{"index", q.texture(img, kNearest)}};
    q.material()["alphaMode"] = "MASK";
    const relit::Cache cache = q.bake();
    EXPECT_EQ(at(cache, "A", 10, 30), 0.0f);
    EXPECT_EQ(at(cache, "A", 50, 30), 1.0f);
}

// KHR_materials_clearcoat adds a coat (F0 0.04) over the base's specular; KHR_materials_ior
// and KHR_materials_specular set the dielectric F0.
TEST(GltfTexture, ClearcoatIorAndSpecularMapOntoTheLayers) {
    TexturedQuad q;
    q.pbr() = {{"baseColorFactor", {0.5, 0.5, 0.5, 1.0}}, {"metallicFactor", 0.0}, {"roughnessFactor", 0.8}};
    q.material()["extensions"] = {{"KHR_materials_clearcoat", {{"clearcoatFactor", 0.5}, {"clearcoatRoughnessFactor", 0.1}}},
                                  {"KHR_materials_ior", {{"ior", 2.0}}},
                                  {"KHR_materials_specular", {{"specularFactor", 0.5}, {"specularColorFactor", {1.0, 0.5, 1.0}}}}};
    const relit::Cache cache = q.bake();
    const float f0 = (1.0f / 3.0f) * (1.0f / 3.0f);  // ((2 - 1) / (2 + 1))^2
    expect_half_near(at(cache, "Ks.R", 30, 30), f0 * 0.5f + 0.5f * 0.04f, "Ks.R: base F0 * specular + coat");
    expect_half_near(at(cache, "Ks.G", 30, 30), f0 * 0.5f * 0.5f + 0.5f * 0.04f, "Ks.G: the specular colour");
    expect_half_near(at(cache, "Kd.R", 30, 30), 0.5f, "Kd: the coat adds no diffuse");
}

// Images embedded in a .glb (bufferView + mimeType) and as data: URIs, PNG and JPEG.
TEST(GltfTexture, EmbeddedPngAndJpegImagesLoad) {
    const Image8 img = make_image(8, 8, [](int, int) { return std::array<uint8_t, 4>{40, 160, 220, 255}; });
    for (bool jpeg : {false, true}) {
        TexturedQuad q;
        const std::vector<uint8_t> bytes = jpeg ? relit::encode_jpeg(img, 95) : relit::encode_png(img);
        q.b.doc["images"].push_back({{"bufferView", q.b.add_view(bytes.data(), bytes.size())},
                                     {"mimeType", jpeg ? "image/jpeg" : "image/png"}});
        q.pbr()["baseColorTexture"] = {{"index", q.texture(0)}};
        const std::string glb = q.dir.file("quad.glb");
        write_bytes(glb, q.b.glb());
        relit::BakeOptions o;
        o.width = o.height = 16;
        o.ao_samples = 0;
        const relit::Cache cache = relit::bake(relit::load_scene(glb), o, nullptr);
        // JPEG of a flat colour at quality 95 is within 2 of 255 per channel.
        const float tol = jpeg ? 0.02f : 1e-3f;
        EXPECT_NEAR(cache.plane("Kd.G")[8 * 16 + 8], relit::srgb_to_linear(160), tol) << (jpeg ? "jpeg" : "png");

        TexturedQuad d;
        d.b.doc["images"].push_back({{"uri", std::string(jpeg ? "data:image/jpeg" : "data:image/png") + ";base64," + base64(bytes)}});
        d.pbr()["baseColorTexture"] = {{"index", d.texture(0)}};
        EXPECT_NEAR(d.bake().plane("Kd.B")[30 * kSize + 30], relit::srgb_to_linear(220), tol) << "data URI";
    }
}

std::string load_error(const std::string& path) {
    try {
        relit::load_scene(path);
    } catch (const relit::Error& e) {
        return e.what();
    }
    return "(loaded)";
}

// Truncated, oversized, unreadable, missing and outside-the-folder images are refused naming
// the scene, the image and its file.
TEST(GltfTexture, BadImagesAreRefusedNamingTheFile) {
    const Image8 small = make_image(16, 16, [](int x, int y) { return std::array<uint8_t, 4>{uint8_t(x * 9), uint8_t(y * 13), 7, 255}; });
    const std::vector<uint8_t> png = relit::encode_png(small);
    const std::vector<uint8_t> jpg = relit::encode_jpeg(small, 90);
    struct Case {
        const char* name;
        std::function<void(TexturedQuad&)> setup;
        std::vector<std::string> pieces;
    };
    const Case cases[] = {
        {"truncated PNG",
         [&](TexturedQuad& q) { q.image_file("cut.png", std::vector<uint8_t>(png.begin(), png.begin() + long(png.size() / 2))); },
         {"image 0", "cut.png", "PNG"}},
        {"truncated JPEG",
         [&](TexturedQuad& q) { q.image_file("cut.jpg", std::vector<uint8_t>(jpg.begin(), jpg.begin() + long(jpg.size() / 2))); },
         {"image 0", "cut.jpg", "JPEG"}},
        {"oversized PNG",
         [&](TexturedQuad& q) {
             q.png("wide.png", make_image(20000, 1, [](int, int) { return std::array<uint8_t, 4>{0, 0, 0, 255}; }));
         },
         {"wide.png", "20000", "larger than relit accepts"}},
        {"not an image",
         [&](TexturedQuad& q) { q.image_file("text.png", std::vector<uint8_t>{'h', 'e', 'l', 'l', 'o', ' ', 'w', 'o', 'r', 'l', 'd'}); },
         {"text.png", "not a PNG or JPEG"}},
        {"missing file", [&](TexturedQuad& q) { q.b.doc["images"].push_back({{"uri", "nothere.png"}}); }, {"nothere.png", "cannot open"}},
        {"outside the folder",
         [&](TexturedQuad& q) {
             write_bytes(q.dir.path().parent_path() / ("relit-outside-" + std::to_string(::getpid()) + ".png"), png);
             q.b.doc["images"].push_back({{"uri", "../relit-outside-" + std::to_string(::getpid()) + ".png"}});
         },
         {"../relit-outside-", "outside the allowed folder"}},
    };
    for (const Case& c : cases) {
        TexturedQuad q;
        c.setup(q);
        q.pbr()["baseColorTexture"] = {{"index", q.texture(0)}};
        const std::string path = q.write();
        const std::string err = load_error(path);
        EXPECT_NE(err.find(path), std::string::npos) << c.name << ": " << err;
        for (const std::string& piece : c.pieces) EXPECT_NE(err.find(piece), std::string::npos) << c.name << ": no '" << piece << "' in " << err;
    }
    std::filesystem::remove(std::filesystem::temp_directory_path() / ("relit-outside-" + std::to_string(::getpid()) + ".png"));
}

// A .glb with a PNG texture, damaged at random (seeded, so a failure reproduces) in the image
// bytes and anywhere else, and truncated at many points: each load either succeeds or throws
// relit::Error; nothing crashes, hangs or throws anything else. 600 cases keep it to seconds.
TEST(GltfTexture, FuzzedGlbWithTexturesNeverCrashes) {
    TexturedQuad q;
    const Image8 img = make_image(32, 32, [](int x, int y) { return std::array<uint8_t, 4>{uint8_t(x * 8), uint8_t(y * 8), 99, 255}; });
    const std::vector<uint8_t> png = relit::encode_png(img);
    const std::vector<uint8_t> jpg = relit::encode_jpeg(img, 80);
    const size_t png_at = q.b.bin.size() + (4 - q.b.bin.size() % 4) % 4;
    q.b.doc["images"].push_back({{"bufferView", q.b.add_view(png.data(), png.size())}, {"mimeType", "image/png"}});
    q.b.doc["images"].push_back({{"bufferView", q.b.add_view(jpg.data(), jpg.size())}, {"mimeType", "image/jpeg"}});
    q.pbr()["baseColorTexture"] = {{"index", q.texture(0)}};
    q.material()["emissiveTexture"] = {{"index", q.texture(1)}};
    const std::vector<uint8_t> glb = q.b.glb();
    const size_t bin_start = glb.size() - q.b.bin.size() - (4 - q.b.bin.size() % 4) % 4;
    const std::string path = q.dir.file("fuzz.glb");
    int loaded = 0, refused = 0;
    auto attempt = [&](const std::vector<uint8_t>& bytes, const std::string& what) {
        write_bytes(path, bytes);
        try {
            const relit::Scene s = relit::load_scene(path);
            ++loaded;
        } catch (const relit::Error&) {
            ++refused;
        } catch (const std::exception& e) {
            ADD_FAILURE() << what << ": non-relit exception: " << e.what();
        }
    };
    attempt(glb, "the undamaged file");
    ASSERT_EQ(loaded, 1) << "the undamaged file loads";
    std::mt19937 rng(20261221);
    testing::internal::CaptureStderr();  // warnings of damaged-but-loadable files
    for (int trial = 0; trial < 500; ++trial) {
        std::vector<uint8_t> bad = glb;
        const int hits = 1 + int(rng() % 8);
        for (int k = 0; k < hits; ++k) {
            // Half the damage goes into the images' bytes, the rest anywhere.
            const size_t pos = (rng() & 1) ? bin_start + png_at + rng() % (png.size() + jpg.size()) : rng() % bad.size();
            if (pos < bad.size()) bad[pos] = uint8_t(rng());
        }
        attempt(bad, "trial " + std::to_string(trial));
    }
    for (size_t n = 0; n < 100; ++n) {
        std::vector<uint8_t> cut(glb.begin(), glb.begin() + long(glb.size() * n / 100));
        attempt(cut, "cut at " + std::to_string(cut.size()));
    }
    testing::internal::GetCapturedStderr();
    EXPECT_GT(refused, 100) << "the damage is seen";
}

// The image decoders and the mip pyramid on their own: decoding round-trips what the encoder
// wrote; each level halves the size and keeps the mean (box filter, linear light for sRGB).
TEST(Texture, DecodeRoundTripsAndMipLevelsKeepTheMean) {
    const Image8 img = make_image(6, 5, [](int x, int y) { return std::array<uint8_t, 4>{uint8_t(x * 40), uint8_t(y * 50), 3, uint8_t(255 - x)}; });
    const Image8 back = relit::decode_image(relit::encode_png(img).data(), relit::encode_png(img).size(), "png");
    EXPECT_EQ(back.width, 6);
    EXPECT_EQ(back.height, 5);
    EXPECT_EQ(back.rgba, img.rgba);
    const relit::Texture tex(img, false, relit::Sampler{});
    ASSERT_EQ(tex.levels(), 3);  // 6x5, 3x2, 1x1
    double mean0 = 0.0;
    for (int y = 0; y < 5; ++y)
        for (int x = 0; x < 6; ++x) mean0 += tex.texel(0, x, y).r / 30.0;
    // Level 2 is the mean of all 30 texels, to 8-bit rounding.
    EXPECT_NEAR(tex.texel(2, 0, 0).r, mean0, 0.5 / 255.0 + 1e-6);
    // The 8-bit sRGB encoding is the nearest code in encoded space (what GPUs' sRGB formats do).
    for (int k = 0; k <= 100000; ++k) {
        const double v = k / 100000.0;
        const double enc = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
        if (std::abs(enc * 255.0 - std::floor(enc * 255.0) - 0.5) < 1e-4) continue;  // a tie, within float rounding
        ASSERT_EQ(int(relit::linear_to_srgb8(float(v))), int(std::lround(enc * 255.0))) << v;
    }
    relit::test::expect_error([] { relit::decode_image(nullptr, 0, "empty.png"); }, relit::ErrorKind::Format,
                              {"empty.png", "not a PNG or JPEG"});
}

}  // namespace
