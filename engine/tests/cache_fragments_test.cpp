// Cache v2 (fragments, a deep scanline OpenEXR image): bit-exact round trips, flat caches as one
// fragment per pixel, front-to-back weights and flattening, a renderer's deep file through a
// mapping, and every refusal the deep reader adds.
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Imath/half.h>
#include <ImfChannelList.h>
#include <ImfDeepFrameBuffer.h>
#include <ImfDeepScanLineOutputFile.h>
#include <ImfHeader.h>
#include <ImfIntAttribute.h>
#include <ImfPartType.h>
#include <ImfStandardAttributes.h>

#include "relit/cache.hpp"
#include "relit/error.hpp"
#include "relit/exr_probe.hpp"
#include "test_util.hpp"

using relit::Cache;
using relit::ErrorKind;
using relit::Fragments;
using relit::test::expect_error;
using testing::HasSubstr;

namespace {


size_t channel(const char* name) { return size_t(relit::cache_channel_index(name)); }

// A cache whose pixels hold 0 to `most` fragments of random values, front to back (Z grows),
// alphas in (0, 1], quantized as a written file holds them.
Cache random_fragment_cache(int w, int h, uint32_t most, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-100.0f, 100.0f), unit(0.05f, 1.0f);
    std::vector<uint32_t> counts(size_t(w) * size_t(h));
    for (auto& c : counts) c = rng() % (most + 1);
    Cache c;
    c.width = w;
    c.height = h;
    c.fragments = Fragments::blank(counts);
    Fragments& f = c.fragments;
    for (auto& p : f.planes)
        for (float& v : p) v = u(rng);
    for (size_t k = 0; k < counts.size(); ++k)
        for (uint64_t i = f.first[k]; i < f.first[k] + counts[k]; ++i) {
            f.planes[channel("A")][i] = unit(rng);
            f.planes[channel("Z")][i] = 1.0f + float(i - f.first[k]) + unit(rng) * 0.5f;
        }
    for (auto& id : f.ids) id = rng();
    c.header.has_camera = true;
    c.header.camera_position = {1, 2, 3};
    c.header.world_to_camera[3] = glm::vec4(-1, -2, -3, 1);
    c.header.camera = "cam";
    c.header.scene = "test";
    c.quantize();
    c.flatten();
    return c;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// A deep file written with the OpenEXR API as a renderer writes one: `samples` per pixel of the
// named float channels (values from `value(channel, pixel, sample)`), optional relit.cache.
struct DeepFile {
    int w = 4, h = 3;
    std::vector<std::string> channels;
    std::vector<Imf::PixelType> types;  // per channel; FLOAT when empty
    std::function<uint32_t(int pixel)> samples = [](int) { return 1u; };
    std::function<float(const std::string&, int, uint32_t)> value = [](const std::string&, int, uint32_t) { return 0.5f; };
    std::optional<int> version;
    bool camera = true;

    void write(const std::string& path) const {
        Imf::Header header(w, h);
        header.setType(Imf::DEEPSCANLINE);
        header.compression() = Imf::ZIPS_COMPRESSION;
        if (version) header.insert("relit.cache", Imf::IntAttribute(*version));
        if (camera) {
            Imath::M44f m;  // identity: the camera at the origin looking down +z
            Imf::addWorldToCamera(header, m);
            Imf::addWorldToNDC(header, m);
        }
        const size_t n = size_t(w) * size_t(h);
        std::vector<uint32_t> counts(n);
        for (size_t k = 0; k < n; ++k) counts[k] = samples(int(k));
        Imf::DeepFrameBuffer fb;
        fb.insertSampleCountSlice(Imf::Slice(Imf::UINT, (char*)counts.data(), sizeof(uint32_t), sizeof(uint32_t) * size_t(w)));
        std::vector<std::vector<float>> floats(channels.size());
        std::vector<std::vector<half>> halves(channels.size());
        std::vector<std::vector<char*>> ptrs(channels.size(), std::vector<char*>(n));
        for (size_t c = 0; c < channels.size(); ++c) {
            const Imf::PixelType t = types.empty() ? Imf::FLOAT : types[c];
            header.channels().insert(channels[c], Imf::Channel(t));
            std::vector<size_t> first(n);
            size_t total = 0;
            for (size_t k = 0; k < n; ++k) {
                first[k] = total;
                total += counts[k];
            }
            floats[c].resize(total);
            halves[c].resize(total);
            for (size_t k = 0; k < n; ++k)
                for (uint32_t s = 0; s < counts[k]; ++s) {
                    floats[c][first[k] + s] = value(channels[c], int(k), s);
                    halves[c][first[k] + s] = half(floats[c][first[k] + s]);
                }
            const size_t elem = t == Imf::HALF ? sizeof(half) : sizeof(float);
            for (size_t k = 0; k < n; ++k)
                ptrs[c][k] = t == Imf::HALF ? (char*)(halves[c].data() + first[k]) : (char*)(floats[c].data() + first[k]);
            fb.insert(channels[c], Imf::DeepSlice(t, (char*)ptrs[c].data(), sizeof(char*), sizeof(char*) * size_t(w), elem));
        }
        Imf::DeepScanLineOutputFile out(path.c_str(), header);
        out.setFrameBuffer(fb);
        out.writePixels(h);
    }
};

std::vector<std::string> native_channels() {
    std::vector<std::string> names;
    for (const auto& s : relit::cache_channels()) names.push_back(s.name);
    return names;
}

// The native types, as relit writes them, for DeepFile::types (id excluded).
std::vector<Imf::PixelType> native_types() {
    std::vector<Imf::PixelType> t;
    for (const auto& s : relit::cache_channels()) t.push_back(s.type == relit::ChannelType::Float ? Imf::FLOAT : Imf::HALF);
    return t;
}

}  // namespace

TEST(FragmentCache, RoundTripIsBitExact) {
    relit::test::TempDir dir;
    const Cache a = random_fragment_cache(37, 23, 5, 7);
    ASSERT_GT(a.fragments.total(), 37u * 23u);  // most pixels have several
    relit::write_cache(a, dir.file("a.exr"));
    const Cache b = relit::read_cache(dir.file("a.exr"));
    EXPECT_EQ(b.header.version, relit::kFragmentCacheVersion);
    ASSERT_TRUE(b.has_fragments());
    EXPECT_EQ(b.fragments.counts, a.fragments.counts);
    EXPECT_EQ(b.fragments.first, a.fragments.first);
    for (size_t c = 0; c < a.fragments.planes.size(); ++c) {
        EXPECT_TRUE(same_bits(a.fragments.planes[c], b.fragments.planes[c])) << relit::cache_channels()[c].name;
        EXPECT_TRUE(same_bits(a.planes[c], b.planes[c])) << "flattened " << relit::cache_channels()[c].name;
    }
    EXPECT_EQ(b.fragments.ids, a.fragments.ids);
    EXPECT_EQ(b.ids, a.ids);
    EXPECT_EQ(b.header.camera, "cam");
    EXPECT_EQ(b.header.scene, "test");
    EXPECT_EQ(b.header.camera_position, a.header.camera_position);
    EXPECT_EQ(b.compression, "zips");
    // No temporary file is left beside it.
    size_t files = 0;
    for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++files;
    EXPECT_EQ(files, 1u);
}

TEST(FragmentCache, ATallCacheIsReadInStripsBitExactly) {
    relit::test::TempDir dir;
    // 150 lines: the reader's strips (cache_detail.hpp: 16 lines) end inside the image, the last short.
    const Cache a = random_fragment_cache(13, 150, 3, 21);
    relit::write_cache(a, dir.file("tall.exr"));
    const Cache b = relit::read_cache(dir.file("tall.exr"));
    EXPECT_EQ(b.fragments.counts, a.fragments.counts);
    for (size_t c = 0; c < a.fragments.planes.size(); ++c)
        EXPECT_TRUE(same_bits(a.fragments.planes[c], b.fragments.planes[c])) << relit::cache_channels()[c].name;
    EXPECT_EQ(b.fragments.ids, a.fragments.ids);
}

TEST(FragmentCache, ProbeCountsFragmentsBeforeTheRead) {
    relit::test::TempDir dir;
    const Cache a = random_fragment_cache(16, 9, 3, 3);
    relit::write_cache(a, dir.file("a.exr"));
    const relit::CacheProbe p = relit::probe_cache(dir.file("a.exr"));
    EXPECT_TRUE(p.deep);
    EXPECT_EQ(p.fragments, a.fragments.total());
    EXPECT_EQ(p.version, 2) << "a fragment cache says version 2";
    // Its estimate covers at least the fragments' planes and ids.
    EXPECT_GE(p.read_bytes, a.fragments.total() * (relit::cache_channels().size() * 4 + 4));
}

TEST(FragmentCache, AFlatCacheIsOneFragmentPerCoveredPixelAndFlattensToItself) {
    Cache flat = Cache::blank(8, 4);
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(-10.0f, 10.0f);
    for (size_t k = 0; k < flat.pixel_count(); ++k) {
        if (k % 3 == 0) continue;  // uncovered
        for (auto& p : flat.planes) p[k] = u(rng);
        flat.plane("A")[k] = k % 3 == 1 ? 1.0f : 0.375f;  // whole and partial coverage
        flat.ids[k] = uint32_t(k);
    }
    flat.quantize();
    const Fragments f = relit::fragments_of(flat);
    ASSERT_EQ(f.counts.size(), flat.pixel_count());
    for (size_t k = 0; k < flat.pixel_count(); ++k) EXPECT_EQ(f.counts[k], k % 3 == 0 ? 0u : 1u) << k;
    Cache again = flat;
    again.fragments = f;
    again.flatten();
    for (size_t c = 0; c < flat.planes.size(); ++c)
        for (size_t k = 0; k < flat.pixel_count(); ++k)
            if (k % 3 != 0)
                EXPECT_EQ(0, std::memcmp(&flat.planes[c][k], &again.planes[c][k], sizeof(float)))
                    << relit::cache_channels()[c].name << " at " << k;
    EXPECT_EQ(again.ids, flat.ids);
}

TEST(FragmentCache, WeightsAreAlphaTimesTheTransmittanceInFront) {
    // One pixel: a sphere's edge covering 60% in front of a wall (alpha 1) behind it.
    Cache c;
    c.width = c.height = 1;
    c.fragments = Fragments::blank({2});
    Fragments& f = c.fragments;
    f.planes[channel("A")] = {0.625f, 1.0f};  // exact in half
    f.planes[channel("Z")] = {2.0f, 5.0f};
    f.planes[channel("Kd.R")] = {1.0f, 0.0f};
    f.planes[channel("N.Z")] = {1.0f, 1.0f};
    f.ids = {7, 9};
    const std::vector<float> w = f.weights();
    EXPECT_FLOAT_EQ(w[0], 0.625f);
    EXPECT_FLOAT_EQ(w[1], 0.375f);
    c.flatten();
    EXPECT_FLOAT_EQ(c.plane("A")[0], 1.0f);
    EXPECT_FLOAT_EQ(c.plane("Kd.R")[0], 0.625f);  // exact in half: 0.625 * 1 + 0.375 * 0
    EXPECT_FLOAT_EQ(c.plane("Z")[0], 0.625f * 2.0f + 0.375f * 5.0f);
    EXPECT_EQ(c.ids[0], 7u);  // the larger weight
    // A 50% pane over a wall: half each.
    f.planes[channel("A")] = {0.5f, 1.0f};
    const std::vector<float> pane = f.weights();
    EXPECT_FLOAT_EQ(pane[0], 0.5f);
    EXPECT_FLOAT_EQ(pane[1], 0.5f);
}

TEST(FragmentCache, DescribeShowsFragmentsPerPixel) {
    Cache c;
    c.width = 4;
    c.height = 1;
    c.fragments = Fragments::blank({0, 1, 3, 10});
    for (float& a : c.fragments.planes[channel("A")]) a = 1.0f;
    c.flatten();
    const std::string text = relit::describe_cache(c, "x.exr");
    EXPECT_THAT(text, HasSubstr("fragments: 14 in all; per covered pixel mean 4.66667, max 10"));
    EXPECT_THAT(text, HasSubstr("0:1 1:1 2:0 3:1 4:0 5:0 6:0 7:0 8+:1"));
    EXPECT_THAT(relit::describe_cache(Cache::blank(2, 2), "f.exr"), HasSubstr("one surface per covered pixel (flat cache)"));
}

TEST(FragmentCache, ARenderersDeepFileLoadsThroughAMapping) {
    relit::test::TempDir dir;
    // Two samples per pixel, written back to front as some renderers do: a 50% pane (albedo 1)
    // at depth 2 in front of an opaque wall (albedo 0.25) at depth 6.
    DeepFile d;
    d.channels = {"A", "Z", "ZBack", "P.x", "P.y", "P.z", "N.x", "N.y", "N.z", "albedo.R", "albedo.G", "albedo.B"};
    d.samples = [](int) { return 2u; };
    d.value = [](const std::string& ch, int pixel, uint32_t s) {
        const bool pane = s == 1;
        if (ch == "A") return pane ? 0.5f : 1.0f;
        if (ch == "Z" || ch == "ZBack" || ch == "P.z") return pane ? 2.0f : 6.0f;
        if (ch == "P.x") return float(pixel % 4);
        if (ch == "P.y") return float(pixel / 4);
        if (ch == "N.z") return -3.0f;  // not unit length
        if (ch.rfind("albedo.", 0) == 0) return pane ? 1.0f : 0.25f;
        return 0.0f;
    };
    d.write(dir.file("deep.exr"));
    const relit::ChannelMapping m = relit::load_channel_mapping("generic");
    const Cache c = relit::read_cache(dir.file("deep.exr"), &m);
    ASSERT_TRUE(c.has_fragments());
    EXPECT_EQ(c.fragments.total(), 24u);
    const auto& f = c.fragments;
    // Sorted front to back; normals unit and facing the camera (at the origin, P.z > 0).
    EXPECT_FLOAT_EQ(f.planes[channel("Z")][0], 2.0f);
    EXPECT_FLOAT_EQ(f.planes[channel("Z")][1], 6.0f);
    EXPECT_FLOAT_EQ(f.planes[channel("N.Z")][0], -1.0f);
    EXPECT_FLOAT_EQ(f.planes[channel("Kd.R")][0], 1.0f);
    // Flattened: half pane, half wall.
    EXPECT_FLOAT_EQ(c.plane("Kd.R")[5], float(half(0.5f * 1.0f + 0.5f * 0.25f)));
    EXPECT_FLOAT_EQ(c.plane("A")[5], 1.0f);
    EXPECT_THAT(relit::describe_cache(c, "deep.exr"), HasSubstr("albedo.R(float->Kd.R)"));
}

TEST(FragmentCacheRefusal, ATruncatedSampleCountTableIsNamed) {
    relit::test::TempDir dir;
    const Cache a = random_fragment_cache(64, 48, 4, 5);
    relit::write_cache(a, dir.file("a.exr"));
    const auto size = std::filesystem::file_size(dir.file("a.exr"));
    // Cut the file in the middle of its chunks: the offset table survives, the counts of the
    // last lines do not.
    std::filesystem::resize_file(dir.file("a.exr"), size * 2 / 3);
    expect_error([&] { relit::read_cache(dir.file("a.exr")); }, ErrorKind::Format, {dir.file("a.exr"), "truncated"});
}

TEST(FragmentCacheRefusal, MoreFragmentsInAPixelThanTheLimit) {
    relit::test::TempDir dir;
    DeepFile d;
    d.channels = native_channels();
    d.types = native_types();
    d.version = 2;
    d.samples = [](int pixel) { return pixel == 6 ? 5u : 1u; };
    d.write(dir.file("many.exr"));
    ::setenv("RELIT_MAX_FRAGMENTS_PER_PIXEL", "4", 1);
    expect_error([&] { relit::read_cache(dir.file("many.exr")); }, ErrorKind::Format,
                 {dir.file("many.exr"), "1 pixel has more than 4 fragments", "x=2, y=1", "5 fragments",
                  "RELIT_MAX_FRAGMENTS_PER_PIXEL"});
    expect_error([&] { relit::probe_cache(dir.file("many.exr")); }, ErrorKind::Format, {"more than 4 fragments"});
    ::setenv("RELIT_MAX_FRAGMENTS_PER_PIXEL", "5", 1);
    EXPECT_EQ(relit::read_cache(dir.file("many.exr")).fragments.total(), 16u);
    ::unsetenv("RELIT_MAX_FRAGMENTS_PER_PIXEL");
}

TEST(FragmentCacheRefusal, ANativeCacheWithAnotherTypeIsRefusedNamingTheChannel) {
    relit::test::TempDir dir;
    DeepFile d;
    d.channels = native_channels();
    d.types = native_types();
    d.types[channel("P.Y")] = Imf::HALF;
    d.version = 2;
    d.write(dir.file("types.exr"));
    expect_error([&] { relit::read_cache(dir.file("types.exr")); }, ErrorKind::Format,
                 {dir.file("types.exr"), "channel P.Y is half; a relit cache stores it as float"});
}

TEST(FragmentCacheRefusal, VersionsMatchTheStorage) {
    relit::test::TempDir dir;
    DeepFile d;
    d.channels = native_channels();
    d.types = native_types();
    d.version = 1;
    d.write(dir.file("deep-v1.exr"));
    expect_error([&] { relit::read_cache(dir.file("deep-v1.exr")); }, ErrorKind::Format,
                 {dir.file("deep-v1.exr"), "says cache version 1 but is a deep image"});
    d.version = 3;
    d.write(dir.file("deep-v3.exr"));
    expect_error([&] { relit::read_cache(dir.file("deep-v3.exr")); }, ErrorKind::Format, {"unknown cache version 3"});
    d.version.reset();
    d.write(dir.file("deep-none.exr"));
    expect_error([&] { relit::read_cache(dir.file("deep-none.exr")); }, ErrorKind::Format, {"not a relit cache", "--mapping"});
    // And a flat file that says 2.
    Cache flat = Cache::blank(4, 4);
    flat.header.has_camera = true;
    flat.header.version = 2;
    relit::write_cache(flat, dir.file("flat.exr"));  // the writer says what it writes: 1
    EXPECT_EQ(relit::read_cache(dir.file("flat.exr")).header.version, 1);
}

TEST(FragmentCacheRefusal, NonFiniteGeometryInACoveredFragment) {
    relit::test::TempDir dir;
    Cache a = random_fragment_cache(8, 8, 3, 9);
    // A NaN under a fragment of alpha 0 is never read; one under a covered fragment is refused.
    Fragments& f = a.fragments;
    size_t pixel = 0;
    while (f.counts[pixel] < 2) ++pixel;
    f.planes[channel("P.Y")][f.first[pixel] + 1] = std::nanf("");
    relit::write_cache(a, dir.file("nan.exr"));
    expect_error([&] { relit::read_cache(dir.file("nan.exr")); }, ErrorKind::Format,
                 {dir.file("nan.exr"), "P is not finite at 1 covered fragment", "x=" + std::to_string(pixel % 8),
                  "y=" + std::to_string(pixel / 8), "channel P.Y"});
    f.planes[channel("A")][f.first[pixel] + 1] = 0.0f;
    relit::write_cache(a, dir.file("nan.exr"));
    EXPECT_NO_THROW(relit::read_cache(dir.file("nan.exr")));
}

TEST(FragmentCacheRefusal, DeepImagesAreRefusedWhereOnlyFlatOnesAreRead) {
    relit::test::TempDir dir;
    const Cache a = random_fragment_cache(4, 4, 2, 1);
    relit::write_cache(a, dir.file("a.exr"));
    expect_error([&] { relit::probe_exr(dir.file("a.exr")); }, ErrorKind::Format,
                 {dir.file("a.exr"), "deep data is not supported here"});
}
