// Forged OpenEXR headers (engine/src/exr_probe.cpp): a few kilobytes that claim a huge image are
// refused, naming the file, the claim and the limit, before anything is allocated per pixel,
// by the cache reader and the image reader alike. Real files from OpenEXR, with their window
// attributes patched afterwards, as a hostile file would be made.
#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Imath/half.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>

#include "relit/cache.hpp"
#include "relit/error.hpp"
#include "relit/exr_probe.hpp"
#include "relit/image_io.hpp"
#include "test_util.hpp"

using relit::Cache;
using relit::ErrorKind;
using testing::HasSubstr;

namespace {

// A cache of random values (so ZIP cannot shrink it much): w x h pixels, about 56 bytes each.
Cache noisy_cache(int w, int h) {
    Cache c = Cache::blank(w, h);
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (auto& p : c.planes)
        for (float& v : p) v = u(rng);
    c.header.has_camera = true;
    return c;
}

std::vector<char> read_bytes(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// Sets the box2i attribute `name` (dataWindow, displayWindow) of the file's first header to
// (0, 0) - (w - 1, h - 1), in place: the attribute is "name\0box2i\0", a 4-byte size (16),
// then xMin, yMin, xMax, yMax as little-endian int32.
void patch_window(const std::string& path, const std::string& name, int w, int h) {
    std::vector<char> bytes = read_bytes(path);
    const std::string key = name + std::string(1, '\0') + "box2i" + std::string(1, '\0');
    auto it = std::search(bytes.begin(), bytes.end(), key.begin(), key.end());
    ASSERT_NE(it, bytes.end()) << name << " not found in " << path;
    char* box = &*it + key.size() + 4;
    const int32_t v[4] = {0, 0, w - 1, h - 1};
    std::memcpy(box, v, sizeof v);
    std::ofstream(path, std::ios::binary | std::ios::trunc).write(bytes.data(), std::streamsize(bytes.size()));
}

void claim_size(const std::string& path, int w, int h) {
    patch_window(path, "dataWindow", w, h);
    patch_window(path, "displayWindow", w, h);
}

std::string error_of(const std::function<void()>& body, ErrorKind kind = ErrorKind::Format) {
    try {
        body();
    } catch (const relit::Error& e) {
        EXPECT_EQ(int(e.kind()), int(kind)) << e.what();
        return e.what();
    }
    ADD_FAILURE() << "no error thrown";
    return "";
}

long status_kb(const char* field) {
    std::ifstream f("/proc/self/status");
    for (std::string line; std::getline(f, line);)
        if (line.rfind(field, 0) == 0) return std::atol(line.c_str() + std::strlen(field));
    return -1;
}

struct ChildRun {
    std::string message;  // "Error: ..." or "OK" or "exception: ..."
    long peak_growth_kb = -1;
};

// Runs `body` in a forked child and reports what it threw and how much its peak resident set
// grew (VmHWM after minus VmHWM before). The child's address space is capped at its size at the
// fork plus 1 GiB, so a reader that does allocate per pixel fails fast instead of taking the
// 5.9 GB an 8000 x 8000 claim costs from the machine.
ChildRun in_child(const std::function<void()>& body) {
    int fds[2];
    EXPECT_EQ(::pipe(fds), 0);
    const pid_t pid = ::fork();
    if (pid == 0) {
        ::close(fds[0]);
        const rlim_t cap = rlim_t(status_kb("VmSize:")) * 1024 + (rlim_t(1) << 30);
        const rlimit lim{cap, cap};
        ::setrlimit(RLIMIT_AS, &lim);
        const long before = status_kb("VmHWM:");
        std::string msg;
        try {
            body();
            msg = "OK";
        } catch (const relit::Error& e) {
            msg = std::string("Error: ") + e.what();
        } catch (const std::exception& e) {
            msg = std::string("exception: ") + e.what();
        }
        const std::string out = std::to_string(status_kb("VmHWM:") - before) + "\n" + msg;
        (void)!::write(fds[1], out.data(), out.size());
        ::_exit(0);
    }
    ::close(fds[1]);
    std::string out;
    char buf[4096];
    for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) out.append(buf, size_t(n));
    ::close(fds[0]);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ChildRun r;
    const size_t nl = out.find('\n');
    if (nl == std::string::npos) {
        ADD_FAILURE() << "the child reported nothing (status " << status << ")";
        return r;
    }
    r.peak_growth_kb = std::atol(out.substr(0, nl).c_str());
    r.message = out.substr(nl + 1);
    return r;
}

// A refusal reads the header alone (kilobytes); 32 MiB leaves room for OpenEXR starting its
// thread pool in the child and is still 1/180 of the 5.9 GB the unchecked read allocated.
constexpr long kRefusalPeakKb = 32 * 1024;

}  // namespace

// The issue's case: a 64 kB file whose header claims 8000 x 8000 pixels. 64 M pixels is under
// the absolute limit, but ZIP cannot pack 3.6 GB of samples into 64 kB (1032:1 at best).
TEST(ExrProbe, A64kFileClaiming8000x8000IsRefusedInBoundedMemory) {
    relit::test::TempDir dir;
    const std::string path = dir.file("forged.exr");
    relit::write_cache(noisy_cache(32, 32), path);
    const auto size = std::filesystem::file_size(path);
    ASSERT_GT(size, 40000u);  // about 64 kB: random samples barely compress
    ASSERT_LT(size, 80000u);
    claim_size(path, 8000, 8000);
    const ChildRun r = in_child([&] { relit::read_cache(path); });
    EXPECT_THAT(r.message, HasSubstr("Error: " + path));
    EXPECT_THAT(r.message, HasSubstr("claims 8000 x 8000 pixels"));
    EXPECT_THAT(r.message, HasSubstr("zip compression (at most 1032:1"));
    EXPECT_THAT(r.message, HasSubstr(std::to_string(size) + " bytes"));
    EXPECT_GE(r.peak_growth_kb, 0);
    EXPECT_LT(r.peak_growth_kb, kRefusalPeakKb) << r.message;
    // The image reader (cookies, environments) and the probe refuse the same way.
    EXPECT_THAT(error_of([&] { relit::read_exr_rgb(path); }), HasSubstr("claims 8000 x 8000 pixels"));
    EXPECT_THAT(error_of([&] { relit::probe_cache(path); }), HasSubstr("claims 8000 x 8000 pixels"));
}

// 100000 x 100000 (it threw std::bad_alloc): over the absolute limits, whatever the file size.
TEST(ExrProbe, A100000x100000ClaimBreaksTheAbsoluteLimitInBoundedMemory) {
    relit::test::TempDir dir;
    const std::string path = dir.file("huge.exr");
    relit::write_cache(noisy_cache(32, 32), path);
    claim_size(path, 100000, 100000);
    const ChildRun r = in_child([&] { relit::read_cache(path); });
    EXPECT_THAT(r.message, HasSubstr("Error: " + path + ": the data window claims 100000 x 100000 pixels"));
    EXPECT_THAT(r.message, HasSubstr("the limit is 65536 per side and 67108864 pixels"));
    EXPECT_LT(r.peak_growth_kb, kRefusalPeakKb) << r.message;
    const std::string m = error_of([&] { relit::read_exr_rgb(path); });
    EXPECT_THAT(m, HasSubstr("100000 x 100000"));
    EXPECT_THAT(m, HasSubstr("65536"));
}

// The display window is what the cache allocates; no data backs it, so only the absolute
// limits bound it: a small data window inside a huge display window is refused too.
TEST(ExrProbe, AHugeDisplayWindowIsRefusedByTheCacheReader) {
    relit::test::TempDir dir;
    const std::string path = dir.file("display.exr");
    relit::write_cache(noisy_cache(16, 16), path);
    patch_window(path, "displayWindow", 60000, 60000);
    const std::string m = error_of([&] { relit::read_cache(path); });
    EXPECT_THAT(m, HasSubstr(path + ": the display window claims 60000 x 60000 pixels"));
    EXPECT_THAT(m, HasSubstr("67108864 pixels"));
}

// Uncompressed samples are exact: every byte must be in the file.
TEST(ExrProbe, UncompressedClaimsMustFitExactly) {
    relit::test::TempDir dir;
    const std::string path = dir.file("raw.exr");
    {
        // 16 x 16 RGB float, uncompressed: 3072 bytes of samples.
        Imf::Header header(16, 16);
        header.compression() = Imf::NO_COMPRESSION;
        std::vector<float> v(16 * 16, 0.5f);
        Imf::FrameBuffer fb;
        for (const char* c : {"R", "G", "B"}) {
            header.channels().insert(c, Imf::Channel(Imf::FLOAT));
            fb.insert(c, Imf::Slice(Imf::FLOAT, (char*)v.data(), sizeof(float), sizeof(float) * 16));
        }
        Imf::OutputFile out(path.c_str(), header);
        out.setFrameBuffer(fb);
        out.writePixels(16);
    }
    EXPECT_EQ(relit::read_exr_rgb(path).width, 16);
    claim_size(path, 16, 24);  // 4608 bytes of samples: more than the whole file
    const std::string m = error_of([&] { relit::read_exr_rgb(path); });
    EXPECT_THAT(m, HasSubstr("claims 16 x 24 pixels (4608 bytes of samples)"));
    EXPECT_THAT(m, HasSubstr("none compression (at most 1:1"));
}

// One-line chunks (ZIPS): the offset table alone takes 8 bytes per chunk.
TEST(ExrProbe, TheOffsetTableMustFitTheFile) {
    relit::test::TempDir dir;
    const std::string path = dir.file("tall.exr");
    {
        Imf::Header header(1, 4);
        header.compression() = Imf::ZIPS_COMPRESSION;
        std::vector<half> v(4, half(0.5f));
        Imf::FrameBuffer fb;
        header.channels().insert("Y", Imf::Channel(Imf::HALF));
        fb.insert("Y", Imf::Slice(Imf::HALF, (char*)v.data(), sizeof(half), sizeof(half)));
        Imf::OutputFile out(path.c_str(), header);
        out.setFrameBuffer(fb);
        out.writePixels(4);
    }
    EXPECT_EQ(relit::read_exr_rgb(path).height, 4);
    claim_size(path, 1, 60000);
    const std::string m = error_of([&] { relit::read_exr_rgb(path); });
    EXPECT_THAT(m, HasSubstr("claims 1 x 60000 pixels in 60000 chunks, whose offset table alone needs 480000 bytes"));
}

// RELIT_MAX_IMAGE_PIXELS / RELIT_MAX_IMAGE_SIDE lower (or raise) the limits; a bad value is
// refused naming the variable.
TEST(ExrProbe, TheLimitsCanBeOverriddenFromTheEnvironment) {
    relit::test::TempDir dir;
    const std::string path = dir.file("c.exr");
    relit::write_cache(noisy_cache(16, 16), path);
    ::setenv("RELIT_MAX_IMAGE_PIXELS", "100", 1);
    const std::string m = error_of([&] { relit::read_cache(path); });
    ::setenv("RELIT_MAX_IMAGE_PIXELS", "zillions", 1);
    const std::string bad = error_of([&] { relit::read_cache(path); }, ErrorKind::InvalidArgument);
    ::unsetenv("RELIT_MAX_IMAGE_PIXELS");
    ::setenv("RELIT_MAX_IMAGE_SIDE", "8", 1);
    const std::string side = error_of([&] { relit::read_cache(path); });
    ::unsetenv("RELIT_MAX_IMAGE_SIDE");
    EXPECT_THAT(m, HasSubstr("claims 16 x 16 pixels; the limit is 65536 per side and 100 pixels"));
    EXPECT_THAT(bad, HasSubstr("RELIT_MAX_IMAGE_PIXELS='zillions'"));
    EXPECT_THAT(side, HasSubstr("the limit is 8 per side"));
    EXPECT_EQ(relit::read_cache(path).width, 16);
}

// The probe says what a read would take without reading: the size, the channels, and the
// host memory estimate (92 bytes per pixel for planes and ids, plus OpenEXR's buffers).
TEST(ExrProbe, TheCacheProbeDescribesAValidCache) {
    relit::test::TempDir dir;
    const std::string path = dir.file("c.exr");
    relit::write_cache(noisy_cache(40, 30), path);
    const relit::CacheProbe p = relit::probe_cache(path);
    EXPECT_EQ(p.width, 40);
    EXPECT_EQ(p.height, 30);
    EXPECT_EQ(p.channels, 23);
    EXPECT_EQ(p.compression, "zip");
    EXPECT_EQ(p.file_bytes, std::filesystem::file_size(path));
    EXPECT_GE(p.read_bytes, 40u * 30u * 92u);
    EXPECT_EQ(p.version, 1) << "a flat cache says version 1";
    // An EXR that is no relit cache (a rendered frame's channels, no relit.cache attribute)
    // probes with version 0: the cache browser says so without reading it.
    {
        Imf::Header header(8, 4);
        std::vector<float> v(8 * 4, 0.5f);
        Imf::FrameBuffer fb;
        for (const char* c : {"R", "G", "B"}) {
            header.channels().insert(c, Imf::Channel(Imf::FLOAT));
            fb.insert(c, Imf::Slice(Imf::FLOAT, (char*)v.data(), sizeof(float), sizeof(float) * 8));
        }
        Imf::OutputFile out(dir.file("frame.exr").c_str(), header);
        out.setFrameBuffer(fb);
        out.writePixels(4);
    }
    const relit::CacheProbe frame = relit::probe_cache(dir.file("frame.exr"));
    EXPECT_EQ(frame.width, 8);
    EXPECT_EQ(frame.version, 0);
    // Missing, non-regular and non-EXR files are refused as the reader refuses them.
    EXPECT_THAT(error_of([&] { relit::probe_cache(dir.file("nope.exr")); }, ErrorKind::Io), HasSubstr("no such file"));
    EXPECT_THAT(error_of([&] { relit::probe_cache("/dev/zero"); }, ErrorKind::Io), HasSubstr("not a regular file"));
    std::ofstream(dir.file("t.exr")) << "text";
    EXPECT_THAT(error_of([&] { relit::probe_cache(dir.file("t.exr")); }), HasSubstr("not an OpenEXR file"));
}
