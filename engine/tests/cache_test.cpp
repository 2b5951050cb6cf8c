// Cache v1 I/O: bit-exact round trips, every refusal the reader makes, channel mappings.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>

#include <sys/stat.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Imath/half.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfIntAttribute.h>
#include <ImfOutputFile.h>
#include <ImfStandardAttributes.h>
#include <ImfStringAttribute.h>

#include "relit/cache.hpp"
#include "relit/error.hpp"
#include "test_util.hpp"

using relit::Cache;
using relit::ErrorKind;
using relit::test::expect_error;
using testing::HasSubstr;

namespace {

Cache random_cache(int w, int h, uint32_t seed) {
    Cache c = Cache::blank(w, h);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-100.0f, 100.0f);
    for (auto& p : c.planes)
        for (float& v : p) v = u(rng);
    for (auto& id : c.ids) id = rng();
    c.quantize();
    c.header.has_camera = true;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            c.header.world_to_camera[i][j] = u(rng);
            c.header.world_to_ndc[i][j] = u(rng);
        }
    c.header.camera_position = {u(rng), u(rng), u(rng)};
    c.header.camera = "cam";
    c.header.scene = "test";
    return c;
}


// Writes an EXR by hand: float channels filled with `value`, optional relit.cache version.
void write_raw_exr(const std::string& path, const std::vector<std::string>& channels, int w, int h,
                   std::optional<int> version, float value = 0.5f, int subsample_index = -1,
                   const std::string& objects_as_string = "") {
    Imf::Header header(w, h);
    header.compression() = Imf::ZIP_COMPRESSION;
    if (version) header.insert("relit.cache", Imf::IntAttribute(*version));
    if (!objects_as_string.empty()) header.insert("relit.objects", Imf::StringAttribute(objects_as_string));
    Imath::M44f m;  // identity
    Imf::addWorldToCamera(header, m);
    Imf::addWorldToNDC(header, m);
    std::vector<std::vector<float>> data(channels.size(), std::vector<float>(size_t(w) * size_t(h), value));
    Imf::FrameBuffer fb;
    for (size_t i = 0; i < channels.size(); ++i) {
        const int s = int(i) == subsample_index ? 2 : 1;
        header.channels().insert(channels[i], Imf::Channel(Imf::FLOAT, s, s));
        fb.insert(channels[i], Imf::Slice(Imf::FLOAT, (char*)data[i].data(), sizeof(float) * s,
                                          sizeof(float) * size_t(w) * s, s, s));
    }
    Imf::OutputFile out(path.c_str(), header);
    out.setFrameBuffer(fb);
    out.writePixels(h);
}

std::vector<std::string> all_channels() {
    std::vector<std::string> names;
    for (const auto& s : relit::cache_channels()) names.push_back(s.name);
    return names;
}

}  // namespace

TEST(Cache, RoundTripIsBitExact) {
    relit::test::TempDir dir;
    const Cache a = random_cache(37, 23, 1);
    relit::write_cache(a, dir.file("a.exr"));
    const Cache b = relit::read_cache(dir.file("a.exr"));
    ASSERT_EQ(b.width, a.width);
    ASSERT_EQ(b.height, a.height);
    ASSERT_EQ(b.planes.size(), a.planes.size());
    for (size_t i = 0; i < a.planes.size(); ++i)
        EXPECT_EQ(0, std::memcmp(a.planes[i].data(), b.planes[i].data(), a.planes[i].size() * sizeof(float)))
            << "channel " << relit::cache_channels()[i].name;
    EXPECT_EQ(a.ids, b.ids);
    EXPECT_EQ(0, std::memcmp(&a.header.world_to_camera, &b.header.world_to_camera, sizeof(glm::mat4)));
    EXPECT_EQ(0, std::memcmp(&a.header.world_to_ndc, &b.header.world_to_ndc, sizeof(glm::mat4)));
    EXPECT_EQ(a.header.camera_position, b.header.camera_position);
    EXPECT_EQ(b.header.camera, "cam");
    EXPECT_EQ(b.header.scene, "test");
    EXPECT_EQ(b.header.version, relit::kCacheVersion);
    EXPECT_EQ(b.compression, "zip");
}

// Other writers crop an image's data window to what is covered, and place the display window
// anywhere: a cache whose data window is part of its display window is read with each pixel at
// its place in the display window, and everything outside it empty (A = 0, id 0, every other
// channel its fallback).
TEST(Cache, ADataWindowInsideTheDisplayWindowIsReadInPlace) {
    relit::test::TempDir dir;
    const int w = 12, h = 8;
    relit::write_cache(random_cache(w, h, 5), dir.file("full.exr"));
    const Cache full = relit::read_cache(dir.file("full.exr"));
    // full.exr's channels and attributes, with the display window at (100, 50) and the data
    // window its columns 3-8, rows 2-6.
    Imf::InputFile in(dir.file("full.exr").c_str());
    Imf::Header header = in.header();
    const Imath::V2i at(100, 50);
    header.displayWindow() = Imath::Box2i(at, at + Imath::V2i(w - 1, h - 1));
    header.dataWindow() = Imath::Box2i(at + Imath::V2i(3, 2), at + Imath::V2i(8, 6));
    std::map<std::string, std::vector<char>> samples;
    Imf::FrameBuffer from, to;
    for (auto it = header.channels().begin(); it != header.channels().end(); ++it) {
        const Imf::PixelType type = it.channel().type;
        const size_t elem = type == Imf::HALF ? 2 : 4;
        std::vector<char>& v = samples[it.name()];
        v.resize(size_t(w) * h * elem);
        from.insert(it.name(), Imf::Slice(type, v.data(), elem, elem * w));
        // File pixel (x, y) is full's pixel (x - 100, y - 50).
        to.insert(it.name(), Imf::Slice(type, v.data() - (long(at.x) + long(at.y) * w) * long(elem), elem, elem * w));
    }
    in.setFrameBuffer(from);
    in.readPixels(0, h - 1);
    {
        Imf::OutputFile out(dir.file("part.exr").c_str(), header);
        out.setFrameBuffer(to);
        out.writePixels(5);
    }
    const Cache part = relit::read_cache(dir.file("part.exr"));
    ASSERT_EQ(part.width, w);
    ASSERT_EQ(part.height, h);
    const auto& channels = relit::cache_channels();
    int inside = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const size_t i = size_t(y) * w + x;
            const bool in_data = x >= 3 && x <= 8 && y >= 2 && y <= 6;
            inside += in_data;
            for (size_t k = 0; k < channels.size(); ++k) {
                const float want = in_data ? full.planes[k][i] : channels[k].name == "A" ? 0.0f : channels[k].fallback;
                EXPECT_EQ(std::memcmp(&part.planes[k][i], &want, sizeof want), 0)
                    << channels[k].name << " at (" << x << ", " << y << "): " << part.planes[k][i] << " vs " << want;
            }
            EXPECT_EQ(part.ids[i], in_data ? full.ids[i] : 0u) << "id at (" << x << ", " << y << ")";
        }
    EXPECT_EQ(inside, 6 * 5);
}

TEST(Cache, HalfChannelsAreStoredAsHalfAndFloatAsFloat) {
    relit::test::TempDir dir;
    Cache a = Cache::blank(4, 4);
    a.header.has_camera = true;
    a.plane("P.X")[0] = 1.0f + 1e-7f;   // not representable as half
    a.plane("Kd.R")[0] = 0.1f;          // rounds to half on quantize
    a.quantize();
    EXPECT_EQ(a.plane("P.X")[0], 1.0f + 1e-7f);
    EXPECT_EQ(a.plane("Kd.R")[0], float(half(0.1f)));
    EXPECT_NE(a.plane("Kd.R")[0], 0.1f);
    relit::write_cache(a, dir.file("t.exr"));
    const Cache b = relit::read_cache(dir.file("t.exr"));
    for (const auto& s : b.source) {
        const int i = relit::cache_channel_index(s.name);
        if (i < 0) {
            EXPECT_EQ(s.name, "id");
            EXPECT_EQ(s.type, "uint");
        } else {
            EXPECT_EQ(s.type, relit::cache_channels()[size_t(i)].type == relit::ChannelType::Float ? "float" : "half")
                << s.name;
        }
    }
    EXPECT_EQ(b.source.size(), relit::cache_channels().size() + 1);
}

TEST(Cache, WriteLeavesNoTemporaryFiles) {
    relit::test::TempDir dir;
    relit::write_cache(random_cache(8, 8, 2), dir.file("c.exr"));
    int files = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
        (void)e;
        ++files;
    }
    EXPECT_EQ(files, 1);
}

TEST(Cache, WriteToMissingDirectoryNamesThePath) {
    relit::test::TempDir dir;
    expect_error([&] { relit::write_cache(random_cache(4, 4, 3), dir.file("no/such/dir/c.exr")); }, ErrorKind::Io,
                 {dir.file("no/such/dir/c.exr"), "cannot write"});
}

TEST(CacheRefusal, MissingFile) {
    relit::test::TempDir dir;
    expect_error([&] { relit::read_cache(dir.file("nope.exr")); }, ErrorKind::Io, {dir.file("nope.exr"), "no such file"});
}

TEST(CacheRefusal, NotAnExrFile) {
    relit::test::TempDir dir;
    std::ofstream(dir.file("text.exr")) << "this is not an image\n";
    expect_error([&] { relit::read_cache(dir.file("text.exr")); }, ErrorKind::Format,
                 {dir.file("text.exr"), "not an OpenEXR file"});
}

TEST(CacheRefusal, TruncatedFile) {
    relit::test::TempDir dir;
    const std::string path = dir.file("cut.exr");
    relit::write_cache(random_cache(64, 48, 4), path);
    std::filesystem::resize_file(path, std::filesystem::file_size(path) / 2);
    expect_error([&] { relit::read_cache(path); }, ErrorKind::Format, {path, "truncated"});
}

TEST(CacheRefusal, MissingRequiredChannel) {
    relit::test::TempDir dir;
    auto names = all_channels();
    names.erase(std::find(names.begin(), names.end(), "N.Y"));
    write_raw_exr(dir.file("non.exr"), names, 8, 8, 1);
    expect_error([&] { relit::read_cache(dir.file("non.exr")); }, ErrorKind::Format,
                 {dir.file("non.exr"), "missing required channel N.Y"});
}

TEST(CacheRefusal, OptionalChannelsMayBeAbsent) {
    relit::test::TempDir dir;
    auto names = all_channels();
    names.erase(std::find(names.begin(), names.end(), "ao"));
    write_raw_exr(dir.file("noao.exr"), names, 8, 8, 1);
    const Cache c = relit::read_cache(dir.file("noao.exr"));
    EXPECT_EQ(c.plane("ao")[0], 1.0f);  // the documented fallback
    EXPECT_EQ(c.plane("Kd.G")[5], 0.5f);
}

// The objects' names (relit.objects, a string vector) round-trip in flat and fragment caches and
// show in `relit info`; a relit.objects of another type is refused naming it.
TEST(Cache, ObjectNamesRoundTripAndAreListed) {
    relit::test::TempDir dir;
    Cache a = random_cache(9, 7, 3);
    a.header.objects = {"crate/0", "floor", "lamp shade/1"};
    relit::write_cache(a, dir.file("flat.exr"));
    const Cache b = relit::read_cache(dir.file("flat.exr"));
    EXPECT_EQ(b.header.objects, a.header.objects);
    Cache c = a;
    c.fragments = relit::fragments_of(a);
    relit::write_cache(c, dir.file("deep.exr"));
    EXPECT_EQ(relit::read_cache(dir.file("deep.exr")).header.objects, a.header.objects);
    const std::string info = relit::describe_cache(b, "flat.exr");
    EXPECT_THAT(info, HasSubstr("objects:  3 (id name)"));
    EXPECT_THAT(info, HasSubstr("  3 lamp shade/1\n"));
    EXPECT_TRUE(relit::read_cache(dir.file("deep.exr")).header.objects.size() == 3);
    write_raw_exr(dir.file("odd.exr"), all_channels(), 8, 8, 1, 0.5f, -1, "crate");
    expect_error([&] { relit::read_cache(dir.file("odd.exr")); }, ErrorKind::Format,
                 {dir.file("odd.exr"), "relit.objects", "string vector"});
}

TEST(CacheRefusal, UnknownVersion) {
    relit::test::TempDir dir;
    write_raw_exr(dir.file("v7.exr"), all_channels(), 8, 8, 7);
    expect_error([&] { relit::read_cache(dir.file("v7.exr")); }, ErrorKind::Format,
                 {dir.file("v7.exr"), "unknown cache version 7"});
}

TEST(CacheRefusal, NoVersionWithoutMapping) {
    relit::test::TempDir dir;
    write_raw_exr(dir.file("foreign.exr"), all_channels(), 8, 8, std::nullopt);
    expect_error([&] { relit::read_cache(dir.file("foreign.exr")); }, ErrorKind::Format,
                 {dir.file("foreign.exr"), "not a relit cache", "--mapping"});
}

TEST(CacheRefusal, MismatchedChannelSizes) {
    relit::test::TempDir dir;
    const auto names = all_channels();
    const int kd_g = relit::cache_channel_index("Kd.G");
    write_raw_exr(dir.file("sub.exr"), names, 8, 8, 1, 0.5f, kd_g);
    expect_error([&] { relit::read_cache(dir.file("sub.exr")); }, ErrorKind::Format,
                 {dir.file("sub.exr"), "channel Kd.G is subsampled"});
}

TEST(CacheMapping, GenericPresetReadsAlbedoAovs) {
    relit::test::TempDir dir;
    // A renderer's AOVs: P, N (not unit length), albedo, Z; nothing else.
    write_raw_exr(dir.file("aov.exr"), {"P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "albedo.R", "albedo.G", "albedo.B", "Z"},
                  6, 4, std::nullopt, 0.5f);
    const relit::ChannelMapping m = relit::load_channel_mapping("generic");
    const Cache c = relit::read_cache(dir.file("aov.exr"), &m);
    EXPECT_EQ(c.plane("Kd.R")[3], 0.5f);
    EXPECT_EQ(c.plane("Ks.G")[3], float(half(0.04f)));  // the preset's constant
    EXPECT_EQ(c.plane("A")[3], 1.0f);
    // (0.5,0.5,0.5) normalised, then flipped to face the camera at the origin from P = (0.5,0.5,0.5).
    EXPECT_NEAR(c.plane("N.X")[3], -0.57735f, 1e-3f);  // 1e-3: half precision of a unit vector
    bool used = false;
    for (const auto& s : c.source)
        if (s.name == "albedo.G") used = s.used_for == "Kd.G";
    EXPECT_TRUE(used);
}

TEST(CacheMapping, CyclesPresetReadsViewLayerPasses) {
    relit::test::TempDir dir;
    write_raw_exr(dir.file("cycles.exr"),
                  {"ViewLayer.Position.X", "ViewLayer.Position.Y", "ViewLayer.Position.Z", "ViewLayer.Normal.X",
                   "ViewLayer.Normal.Y", "ViewLayer.Normal.Z", "ViewLayer.DiffCol.R", "ViewLayer.DiffCol.G",
                   "ViewLayer.DiffCol.B", "ViewLayer.GlossCol.R", "ViewLayer.GlossCol.G", "ViewLayer.GlossCol.B",
                   "ViewLayer.Depth.Z", "ViewLayer.Combined.A", "ViewLayer.IndexOB.X"},
                  5, 3, std::nullopt, 0.25f);
    const relit::ChannelMapping m = relit::load_channel_mapping("cycles");
    const Cache c = relit::read_cache(dir.file("cycles.exr"), &m);
    EXPECT_EQ(c.plane("P.Y")[7], 0.25f);
    EXPECT_EQ(c.plane("Kd.B")[7], 0.25f);
    EXPECT_EQ(c.plane("Ks.B")[7], 0.25f);
    EXPECT_EQ(c.plane("rough")[7], float(half(0.4f)));
    EXPECT_EQ(c.plane("A")[7], 0.25f);
    EXPECT_EQ(c.plane("Z")[7], 0.25f);
    EXPECT_EQ(c.ids[7], 0u);  // 0.25 read as uint
}

TEST(CacheMapping, MissingMappedChannelSaysWhatWasLookedFor) {
    relit::test::TempDir dir;
    write_raw_exr(dir.file("bad.exr"), {"P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z"}, 4, 4, std::nullopt);
    const relit::ChannelMapping m = relit::load_channel_mapping("cycles");
    expect_error([&] { relit::read_cache(dir.file("bad.exr"), &m); }, ErrorKind::Format,
                 {dir.file("bad.exr"), "missing required channel P.X", "ViewLayer.Position.X"});
}

// Errors name the line and what is wrong in general terms, never the text of the line (a
// mapping path can name any file; echoing it would read that file out through the message).
TEST(CacheMapping, ParseErrorsNameTheLineButNotItsText) {
    auto expect_no_echo = [](const std::string& text, std::initializer_list<std::string> pieces,
                             std::initializer_list<std::string> secrets) {
        try {
            relit::parse_channel_mapping(text, "m.map");
            ADD_FAILURE() << "no error for " << text;
        } catch (const relit::Error& e) {
            EXPECT_EQ(int(e.kind()), int(ErrorKind::Format)) << e.what();
            for (const auto& p : pieces) EXPECT_THAT(e.what(), HasSubstr(p));
            for (const auto& s : secrets) EXPECT_THAT(e.what(), testing::Not(HasSubstr(s)));
        }
    };
    expect_no_echo("P.X P.X\nFoo bar\n", {"m.map: line 2", "unknown relit channel name"}, {"Foo", "bar"});
    expect_no_echo("A =abc\n", {"m.map: line 1", "not a finite constant"}, {"abc"});
    expect_no_echo("A x\nA y\n", {"m.map: line 2", "channel A is mapped twice"}, {"'y'"});
    expect_no_echo("root:x:0:0:root:/root:/bin/bash\n", {"m.map: line 1", "expected 'CHANNEL SOURCE[|SOURCE...]'"},
                   {"root", "bash"});
    expect_no_echo("P.X a b secret\n", {"m.map: line 1", "unexpected text after the sources"}, {"secret"});
    expect_no_echo("P.X a||b\n", {"m.map: line 1", "source 2 of P.X is empty"}, {"a||b"});
    expect_no_echo("P.X a|\n", {"m.map: line 1", "source 2 of P.X is empty"}, {"a|"});
    expect_error([] { relit::load_channel_mapping("nosuchpreset"); }, ErrorKind::Io, {"nosuchpreset", "generic", "cycles"});
}

// A mapping is a few hundred bytes: the reader takes regular files of at most 64 KiB, so a
// mapping of /dev/zero or a FIFO is refused at once instead of growing memory without bound or
// blocking.
TEST(CacheMapping, OnlySmallRegularFilesAreRead) {
    expect_error([] { relit::load_channel_mapping("/dev/zero"); }, ErrorKind::Io, {"/dev/zero", "not a regular file"});
    relit::test::TempDir dir;
    const std::string fifo = dir.file("pipe.map");
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    expect_error([&] { relit::load_channel_mapping(fifo); }, ErrorKind::Io, {fifo, "not a regular file"});
    const std::string big = dir.file("big.map");
    {
        std::ofstream f(big);
        f << "P.X P.X\n";
        f << std::string(64 * 1024, '#') << "\n";  // one long comment: a valid mapping, too large
    }
    expect_error([&] { relit::load_channel_mapping(big); }, ErrorKind::Format, {big, "at most 65536"});
    // A directory is not a mapping either; presets by name still load.
    expect_error([&] { relit::load_channel_mapping(dir.path().string() + "/"); }, ErrorKind::Io, {"not a regular file"});
    EXPECT_NE(relit::load_channel_mapping("generic").find("P.X"), nullptr);
    EXPECT_NE(relit::load_channel_mapping("cycles").find("Kd.R"), nullptr);
}

TEST(Cache, DescribeNamesResolutionCameraAndRanges) {
    Cache c = random_cache(9, 7, 5);
    for (float& a : c.plane("A")) a = 1.0f;
    c.plane("P.X")[0] = -123.0f;
    const std::string text = relit::describe_cache(c, "x.exr");
    EXPECT_THAT(text, HasSubstr("9 x 7"));
    EXPECT_THAT(text, HasSubstr("camera:   cam"));
    EXPECT_THAT(text, HasSubstr("-123"));
    EXPECT_THAT(text, HasSubstr("Kd.R"));
}

// Geometry is read by every light at every pixel: a NaN position or an infinite normal where
// there is a surface would turn each frame of a session into NaN, so the reader refuses it,
// counting the bad pixels and naming the first. Where A = 0 nothing reads them.
TEST(CacheRefusal, NonFiniteGeometryAtCoveredPixels) {
    relit::test::TempDir dir;
    auto base = [] {
        Cache c = Cache::blank(64, 48);
        std::fill(c.plane("A").begin(), c.plane("A").end(), 1.0f);
        std::fill(c.plane("N.Z").begin(), c.plane("N.Z").end(), 1.0f);
        c.header.has_camera = true;
        return c;
    };
    const auto at = [](int x, int y) { return size_t(y) * 64 + size_t(x); };
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    {
        Cache c = base();
        c.plane("P.Y")[at(12, 40)] = nan;  // the first in reading order
        c.plane("P.X")[at(3, 41)] = inf;
        c.plane("P.Z")[at(63, 47)] = -inf;
        relit::write_cache(c, dir.file("p.exr"));
        expect_error([&] { relit::read_cache(dir.file("p.exr")); }, ErrorKind::Format,
                     {dir.file("p.exr"), "P is not finite at 3 covered pixels", "first at x=12, y=40", "channel P.Y"});
    }
    {
        Cache c = base();
        c.plane("N.X")[at(5, 6)] = inf;  // a half channel: written as half infinity
        relit::write_cache(c, dir.file("n.exr"));
        expect_error([&] { relit::read_cache(dir.file("n.exr")); }, ErrorKind::Format,
                     {dir.file("n.exr"), "N is not finite at 1 covered pixel ", "first at x=5, y=6", "channel N.X"});
    }
    {
        Cache c = base();
        c.plane("Z")[at(0, 0)] = nan;
        relit::write_cache(c, dir.file("z.exr"));
        expect_error([&] { relit::read_cache(dir.file("z.exr")); }, ErrorKind::Format,
                     {dir.file("z.exr"), "Z is not finite at 1 covered pixel", "first at x=0, y=0"});
    }
    {
        // The same values where A = 0 (no surface) are nobody's business.
        Cache c = base();
        c.plane("A")[at(12, 40)] = 0.0f;
        c.plane("P.Y")[at(12, 40)] = nan;
        c.plane("N.X")[at(12, 40)] = inf;
        relit::write_cache(c, dir.file("uncovered.exr"));
        EXPECT_TRUE(std::isnan(relit::read_cache(dir.file("uncovered.exr")).plane("P.Y")[at(12, 40)]));
    }
}

TEST(CacheRefusal, NonFiniteCamera) {
    relit::test::TempDir dir;
    Cache c = Cache::blank(8, 8);
    c.header.has_camera = true;
    c.header.camera_position = {0.0f, std::numeric_limits<float>::infinity(), 0.0f};
    relit::write_cache(c, dir.file("cam.exr"));
    expect_error([&] { relit::read_cache(dir.file("cam.exr")); }, ErrorKind::Format,
                 {dir.file("cam.exr"), "camera position is not finite"});
    c.header.camera_position = {0.0f, 0.0f, 0.0f};
    c.header.world_to_camera[2][1] = std::numeric_limits<float>::quiet_NaN();
    relit::write_cache(c, dir.file("w2c.exr"));
    expect_error([&] { relit::read_cache(dir.file("w2c.exr")); }, ErrorKind::Format,
                 {dir.file("w2c.exr"), "worldToCamera has a non-finite entry"});
}
