// Lighting cache I/O through the OpenEXR C++ library. OpenEXR (Iex) exceptions are caught
// here and become relit::Error naming the file, so nothing of OpenEXR leaks past this file.
#include "relit/cache.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <sstream>
#include <thread>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <Iex.h>
#include <Imath/half.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfIntAttribute.h>
#include <ImfMultiPartInputFile.h>
#include <ImfStandardAttributes.h>
#include <ImfStringAttribute.h>
#include <ImfStringVectorAttribute.h>
#include <ImfTestFile.h>
#include <ImfThreading.h>
#include <ImfVecAttribute.h>

#include "relit/error.hpp"
#include "relit/exr_probe.hpp"
#include "cache_detail.hpp"
#include "exr_write.hpp"

namespace relit {

namespace fs = std::filesystem;
using detail::ensure_exr_threads;

namespace {

constexpr const char* kVersionAttr = "relit.cache";
constexpr const char* kCameraPositionAttr = "relit.cameraPosition";
constexpr const char* kCameraAttr = "relit.camera";
constexpr const char* kSceneAttr = "relit.scene";
constexpr const char* kSceneHashAttr = "relit.sceneHash";
constexpr const char* kObjectsAttr = "relit.objects";


Imath::M44f to_imath(const glm::mat4& m) {
    // Same memory layout (see CacheHeader): x[i][j] = m[i][j].
    Imath::M44f r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) r[i][j] = m[i][j];
    return r;
}

glm::mat4 to_glm(const Imath::M44f& m) {
    glm::mat4 r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) r[i][j] = m[i][j];
    return r;
}


bool required_when_mapped(const std::string& name) {
    return name.rfind("P.", 0) == 0 || name.rfind("N.", 0) == 0 || name.rfind("Kd.", 0) == 0;
}

std::string trim(const std::string& s) {
    const auto b = s.find_first_not_of(" \t\r");
    if (b == std::string::npos) return "";
    const auto e = s.find_last_not_of(" \t\r");
    return s.substr(b, e - b + 1);
}

// Largest mapping file: 64 KiB. A mapping names each of relit's 23 channels at most once with a
// few alternatives, a few hundred bytes (the presets in engine/mappings are under 1 KiB); 64 KiB
// leaves room for any comments while bounding what a mapping path can make the reader hold.
constexpr uint64_t kMaxMappingBytes = 64 * 1024;

std::string mappings_dir() {
    if (const char* env = std::getenv("RELIT_MAPPINGS_DIR"); env && *env) return env;
    return RELIT_MAPPINGS_DIR;
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Shared with cache_deep.cpp (cache_detail.hpp)

namespace detail {

void ensure_exr_threads() {
    // Reading a 22-channel file is ~40% faster with OpenEXR's pool (TOOLCHAIN.md).
    static std::once_flag once;
    std::call_once(once, [] { Imf::setGlobalThreadCount(int(std::max(1u, std::thread::hardware_concurrency()))); });
}

const char* type_name(Imf::PixelType t) {
    switch (t) {
        case Imf::FLOAT: return "float";
        case Imf::HALF: return "half";
        case Imf::UINT: return "uint";
        default: return "unknown";
    }
}

std::string compression_label(Imf::Compression c) {
    switch (c) {
        case Imf::ZIP_COMPRESSION: return "zip";
        case Imf::PIZ_COMPRESSION: return "piz";
        case Imf::NO_COMPRESSION: return "none";
        case Imf::ZIPS_COMPRESSION: return "zips";
        case Imf::RLE_COMPRESSION: return "rle";
        case Imf::DWAA_COMPRESSION:
        case Imf::DWAB_COMPRESSION: return "dwa (lossy!)";
        default: return "other";
    }
}

void write_attributes(Imf::Header& header, const CacheHeader& h) {
    header.insert(kVersionAttr, Imf::IntAttribute(h.version));
    if (h.has_camera) {
        Imf::addWorldToCamera(header, to_imath(h.world_to_camera));
        Imf::addWorldToNDC(header, to_imath(h.world_to_ndc));
        const glm::vec3& c = h.camera_position;
        header.insert(kCameraPositionAttr, Imf::V3fAttribute(Imath::V3f(c.x, c.y, c.z)));
    }
    if (!h.camera.empty()) header.insert(kCameraAttr, Imf::StringAttribute(h.camera));
    if (!h.scene.empty()) header.insert(kSceneAttr, Imf::StringAttribute(h.scene));
    if (!h.scene_hash.empty()) header.insert(kSceneHashAttr, Imf::StringAttribute(h.scene_hash));
    if (!h.objects.empty()) header.insert(kObjectsAttr, Imf::StringVectorAttribute(h.objects));
}

int read_version(const Imf::Header& hdr, const std::string& path, const ChannelMapping* mapping, int expected) {
    const bool deep = expected == kFragmentCacheVersion;
    if (const auto* a = hdr.findTypedAttribute<Imf::IntAttribute>(kVersionAttr)) {
        const int v = a->value();
        if (v == expected) return v;
        if (v == kCacheVersion || v == kFragmentCacheVersion)
            throw fail(ErrorKind::Format, path, ": says cache version ", v, " but is a ", deep ? "deep" : "flat",
                       " image (version 1 caches are flat scanline images, version 2 deep scanline ones)");
        throw fail(ErrorKind::Format, path, ": unknown cache version ", v, " (this build reads versions ", kCacheVersion,
                   " and ", kFragmentCacheVersion, ")");
    }
    if (hdr.find(kVersionAttr) != hdr.end())
        throw fail(ErrorKind::Format, path, ": attribute ", kVersionAttr, " has type ",
                   shown(hdr.find(kVersionAttr).attribute().typeName()), ", expected int");
    if (!mapping)
        throw fail(ErrorKind::Format, path, ": not a relit cache (no ", kVersionAttr,
                   " attribute); caches from other renderers need a channel mapping (--mapping)");
    return expected;
}

void read_camera(const Imf::Header& hdr, const std::string& path, const ChannelMapping* mapping, CacheHeader& h) {
    if (Imf::hasWorldToCamera(hdr)) {
        h.has_camera = true;
        h.world_to_camera = to_glm(Imf::worldToCamera(hdr));
        h.world_to_ndc = Imf::hasWorldToNDC(hdr) ? to_glm(Imf::worldToNDC(hdr)) : glm::mat4(1.0f);
        if (const auto* a = hdr.findTypedAttribute<Imf::V3fAttribute>(kCameraPositionAttr)) {
            h.camera_position = glm::vec3(a->value().x, a->value().y, a->value().z);
        } else {
            h.camera_position = glm::vec3(glm::inverse(h.world_to_camera) * glm::vec4(0, 0, 0, 1));
        }
    } else if (!mapping) {
        throw fail(ErrorKind::Format, path, ": relit cache without a worldToCamera matrix");
    }
    if (const auto* a = hdr.findTypedAttribute<Imf::StringAttribute>(kCameraAttr)) h.camera = a->value();
    if (const auto* a = hdr.findTypedAttribute<Imf::StringAttribute>(kSceneAttr)) h.scene = a->value();
    if (const auto* a = hdr.findTypedAttribute<Imf::StringAttribute>(kSceneHashAttr)) h.scene_hash = a->value();
    if (const auto* a = hdr.findTypedAttribute<Imf::StringVectorAttribute>(kObjectsAttr)) {
        h.objects = a->value();
    } else if (hdr.find(kObjectsAttr) != hdr.end()) {
        throw fail(ErrorKind::Format, path, ": attribute ", kObjectsAttr, " is of type ", hdr[kObjectsAttr].typeName(),
                   ", not a string vector (the objects' names)");
    }
    if (h.has_camera) {
        const float* m = &h.world_to_camera[0][0];
        if (!std::all_of(m, m + 16, [](float v) { return std::isfinite(v); }))
            throw fail(ErrorKind::Format, path, ": worldToCamera has a non-finite entry");
        const glm::vec3& c = h.camera_position;
        if (!std::isfinite(c.x) || !std::isfinite(c.y) || !std::isfinite(c.z))
            throw fail(ErrorKind::Format, path, ": the camera position is not finite (",
                       hdr.findTypedAttribute<Imf::V3fAttribute>(kCameraPositionAttr) ? kCameraPositionAttr
                                                                                      : "worldToCamera is singular",
                       ")");
    }
}

std::pair<std::string, std::optional<float>> ChannelResolver::resolve(const std::string& target) const {
    if (mapping_) {
        if (const auto* sources = mapping_->find(target)) {
            for (const auto& src : *sources) {
                if (src.channel.empty()) return {"", src.constant};
                const std::string full = mapping_->prefix + src.channel;
                if (channels_.findChannel(full)) return {full, std::nullopt};
            }
            return {"", std::nullopt};
        }
        if (channels_.findChannel(mapping_->prefix + target)) return {mapping_->prefix + target, std::nullopt};
    }
    if (channels_.findChannel(target)) return {target, std::nullopt};
    return {"", std::nullopt};
}

bool ChannelResolver::required(const ChannelSpec& spec) const {
    return mapping_ ? required_when_mapped(spec.name) : spec.required;
}

void ChannelResolver::missing(const std::string& path, const std::string& target) const {
    if (!mapping_) throw fail(ErrorKind::Format, path, ": missing required channel ", target);
    std::string looked;
    if (const auto* sources = mapping_->find(target))
        for (const auto& src : *sources)
            if (!src.channel.empty()) looked += (looked.empty() ? "" : ", ") + shown(mapping_->prefix + src.channel);
    throw fail(ErrorKind::Format, path, ": missing required channel ", target, " (mapping '", mapping_->name,
               "' looked for ", looked.empty() ? target : looked, ")");
}

void rethrow_exr_error(const std::exception& e, const std::string& path) {
    std::string what = e.what();
    if (what.size() > 200) what = what.substr(0, 200) + "...";
    if (what.find("Unexpected end of file") != std::string::npos || what.find("read") != std::string::npos)
        throw fail(ErrorKind::Format, path, ": truncated or corrupt (", what, ")");
    throw fail(ErrorKind::Format, path, ": cannot read as a cache: ", what);
}

}  // namespace detail

const std::vector<ChannelSpec>& cache_channels() {
    static const std::vector<ChannelSpec> table = {
        {"P.X", ChannelType::Float, true, 0.0f},  {"P.Y", ChannelType::Float, true, 0.0f},
        {"P.Z", ChannelType::Float, true, 0.0f},  {"N.X", ChannelType::Half, true, 0.0f},
        {"N.Y", ChannelType::Half, true, 0.0f},   {"N.Z", ChannelType::Half, true, 0.0f},
        {"Kd.R", ChannelType::Half, true, 0.0f},  {"Kd.G", ChannelType::Half, true, 0.0f},
        {"Kd.B", ChannelType::Half, true, 0.0f},  {"Ks.R", ChannelType::Half, true, 0.0f},
        {"Ks.G", ChannelType::Half, true, 0.0f},  {"Ks.B", ChannelType::Half, true, 0.0f},
        {"rough", ChannelType::Half, true, 1.0f}, {"Kr.R", ChannelType::Half, false, 0.0f},
        {"Kr.G", ChannelType::Half, false, 0.0f}, {"Kr.B", ChannelType::Half, false, 0.0f},
        {"Ke.R", ChannelType::Half, false, 0.0f}, {"Ke.G", ChannelType::Half, false, 0.0f},
        {"Ke.B", ChannelType::Half, false, 0.0f}, {"ao", ChannelType::Half, false, 1.0f},
        {"A", ChannelType::Half, true, 0.0f},     {"Z", ChannelType::Float, true, 0.0f},
    };
    return table;
}

int cache_channel_index(const std::string& name) {
    const auto& t = cache_channels();
    for (size_t i = 0; i < t.size(); ++i)
        if (name == t[i].name) return int(i);
    return -1;
}

Cache Cache::blank(int width, int height) {
    if (width <= 0 || height <= 0)
        throw fail(ErrorKind::InvalidArgument, "cache size ", width, "x", height, " is not positive");
    Cache c;
    c.width = width;
    c.height = height;
    const size_t n = c.pixel_count();
    for (const ChannelSpec& s : cache_channels()) c.planes.emplace_back(n, s.fallback);
    c.ids.assign(n, 0u);
    return c;
}

std::vector<float>& Cache::plane(const std::string& name) {
    const int i = cache_channel_index(name);
    if (i < 0) throw fail(ErrorKind::InvalidArgument, "no cache channel named '", name, "'");
    return planes[size_t(i)];
}

const std::vector<float>& Cache::plane(const std::string& name) const {
    return const_cast<Cache*>(this)->plane(name);
}

void Cache::quantize() {
    const auto& t = cache_channels();
    for (size_t i = 0; i < t.size(); ++i)
        if (t[i].type == ChannelType::Half) {
            if (i < planes.size())
                for (float& v : planes[i]) v = float(half(v));
            if (i < fragments.planes.size())
                for (float& v : fragments.planes[i]) v = float(half(v));
        }
}

// ---------------------------------------------------------------------------------------
// Channel mappings

const std::vector<ChannelMapping::Source>* ChannelMapping::find(const std::string& target) const {
    for (const auto& [t, sources] : entries)
        if (t == target) return &sources;
    return nullptr;
}

// Messages name the line and what is wrong, never the line itself: a mapping path can name any
// file, and quoting it back would let anyone read it through the error.
ChannelMapping parse_channel_mapping(const std::string& text, const std::string& where) {
    ChannelMapping m;
    m.name = where;
    std::istringstream in(text);
    std::string line;
    for (int lineno = 1; std::getline(in, line); ++lineno) {
        if (auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
        line = trim(line);
        if (line.empty()) continue;
        std::istringstream words(line);
        std::string target, rest, extra;
        words >> target >> rest;
        const std::string at = where + ": line " + std::to_string(lineno);
        if (rest.empty()) throw fail(ErrorKind::Format, at, ": expected 'CHANNEL SOURCE[|SOURCE...]'");
        if (words >> extra) throw fail(ErrorKind::Format, at, ": unexpected text after the sources (expected 'CHANNEL SOURCE[|SOURCE...]')");
        if (target == "prefix") {
            m.prefix = rest;
            continue;
        }
        if (cache_channel_index(target) < 0 && target != kIdChannel)
            throw fail(ErrorKind::Format, at, ": unknown relit channel name (docs/cache.md lists them)");
        // `target` is one of relit's own channel names here, so naming it echoes nothing.
        if (m.find(target)) throw fail(ErrorKind::Format, at, ": channel ", target, " is mapped twice");
        std::vector<ChannelMapping::Source> sources;
        std::istringstream alts(rest);
        int alt_no = 0;
        for (std::string alt; std::getline(alts, alt, '|');) {
            ++alt_no;
            if (alt.empty()) throw fail(ErrorKind::Format, at, ": source ", alt_no, " of ", target, " is empty");
            ChannelMapping::Source src;
            if (alt[0] == '=') {
                char* end = nullptr;
                const std::string num = alt.substr(1);
                src.constant = std::strtof(num.c_str(), &end);
                if (num.empty() || *end != '\0' || !std::isfinite(src.constant))
                    throw fail(ErrorKind::Format, at, ": source ", alt_no, " of ", target, " is not a finite constant (=NUMBER)");
            } else {
                src.channel = alt;
            }
            sources.push_back(src);
        }
        if (rest.back() == '|') throw fail(ErrorKind::Format, at, ": source ", alt_no + 1, " of ", target, " is empty");
        m.entries.emplace_back(target, std::move(sources));
    }
    return m;
}

std::vector<std::string> channel_mapping_presets() {
    std::vector<std::string> names;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(mappings_dir(), ec))
        if (e.path().extension() == ".map") names.push_back(e.path().stem().string());
    std::sort(names.begin(), names.end());
    return names;
}

ChannelMapping load_channel_mapping(const std::string& preset_or_path) {
    fs::path p = preset_or_path;
    const bool looks_like_path = preset_or_path.find('/') != std::string::npos || p.extension() == ".map";
    if (!looks_like_path) p = fs::path(mappings_dir()) / (preset_or_path + ".map");
    auto presets = [] {
        std::string list;
        for (const auto& n : channel_mapping_presets()) list += (list.empty() ? "" : ", ") + n;
        return list;
    };
    // Regular files only (a FIFO would block, /dev/zero never ends), opened without blocking so
    // that even a FIFO cannot hang the open before fstat says what it is; then at most
    // kMaxMappingBytes are read.
    const int fd = ::open(p.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0)
        throw fail(ErrorKind::Io, "channel mapping '", preset_or_path, "': cannot open ", p.string(), " (",
                   std::strerror(errno), "; presets: ", presets(), ")");
    struct FdCloser {
        int fd;
        ~FdCloser() { ::close(fd); }
    } closer{fd};
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))
        throw fail(ErrorKind::Io, "channel mapping '", preset_or_path, "': ", p.string(), " is not a regular file");
    if (uint64_t(st.st_size) > kMaxMappingBytes)
        throw fail(ErrorKind::Format, "channel mapping '", preset_or_path, "': ", p.string(), " has ", st.st_size,
                   " bytes; a mapping file may have at most ", kMaxMappingBytes);
    std::string text(kMaxMappingBytes + 1, '\0');
    size_t got = 0;
    while (got < text.size()) {
        const ssize_t n = ::read(fd, text.data() + got, text.size() - got);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0)
            throw fail(ErrorKind::Io, "channel mapping '", preset_or_path, "': cannot read ", p.string(), " (",
                       std::strerror(errno), ")");
        if (n == 0) break;
        got += size_t(n);
    }
    if (got > kMaxMappingBytes)  // it grew since fstat
        throw fail(ErrorKind::Format, "channel mapping '", preset_or_path, "': ", p.string(),
                   " has more than ", kMaxMappingBytes, " bytes, the most a mapping file may have");
    text.resize(got);
    ChannelMapping m = parse_channel_mapping(text, p.string());
    m.name = looks_like_path ? p.string() : preset_or_path;
    return m;
}

// ---------------------------------------------------------------------------------------
// Writing

void write_cache(const Cache& cache, const std::string& path) {
    ensure_exr_threads();
    const auto& table = cache_channels();
    RELIT_CHECK_EQ(cache.planes.size(), table.size());
    RELIT_CHECK_EQ(cache.ids.size(), cache.pixel_count());
    for (const auto& p : cache.planes) RELIT_CHECK_EQ(p.size(), cache.pixel_count());

    if (cache.has_fragments()) return detail::write_fragment_cache(cache, path);

    const int w = cache.width, h = cache.height;
    Imf::Header header(w, h);
    header.compression() = Imf::ZIP_COMPRESSION;
    CacheHeader attrs = cache.header;
    attrs.version = kCacheVersion;
    detail::write_attributes(header, attrs);

    const size_t n = cache.pixel_count();
    std::vector<std::vector<half>> halves;  // keeps converted half planes alive until writePixels
    halves.reserve(table.size());
    Imf::FrameBuffer fb;
    for (size_t i = 0; i < table.size(); ++i) {
        const char* name = table[i].name;
        if (table[i].type == ChannelType::Float) {
            header.channels().insert(name, Imf::Channel(Imf::FLOAT));
            fb.insert(name, Imf::Slice(Imf::FLOAT, (char*)cache.planes[i].data(), sizeof(float), sizeof(float) * w));
        } else {
            header.channels().insert(name, Imf::Channel(Imf::HALF));
            auto& hp = halves.emplace_back(n);
            for (size_t k = 0; k < n; ++k) hp[k] = half(cache.planes[i][k]);
            fb.insert(name, Imf::Slice(Imf::HALF, (char*)hp.data(), sizeof(half), sizeof(half) * w));
        }
    }
    header.channels().insert(kIdChannel, Imf::Channel(Imf::UINT));
    fb.insert(kIdChannel, Imf::Slice(Imf::UINT, (char*)cache.ids.data(), sizeof(uint32_t), sizeof(uint32_t) * w));

    write_exr_atomically(path, header, fb, h, "cache");
}

// ---------------------------------------------------------------------------------------
// Reading

namespace {

// The header's checks (probe_exr, deep allowed) and the display window's size.
ExrProbe probe_header(const std::string& path) {
    const ExrProbe e = probe_exr(path, DeepImages::Allowed);
    // The planes cover the display window, which no data need back: only the absolute limits
    // bound it.
    check_image_size(path + ": the display window", e.display_width, e.display_height);
    return e;
}

}  // namespace

CacheProbe probe_cache(const std::string& path) {
    const ExrProbe e = probe_header(path);
    CacheProbe p;
    p.width = e.display_width;
    p.height = e.display_height;
    p.channels = e.channels;
    p.compression = e.compression;
    p.file_bytes = e.file_bytes;
    p.deep = e.deep;
    const uint64_t pixels = uint64_t(p.width) * uint64_t(p.height);
    const uint64_t planes = pixels * (cache_channels().size() * sizeof(float) + sizeof(uint32_t));
    const uint64_t threads = std::max(1u, std::thread::hardware_concurrency());
    if (e.deep) {
        // The sample counts are read (and checked) to say what the fragments take: their planes
        // and ids; the per-pixel counts and offsets (12 bytes a pixel) and the reader's copies
        // of them (16); and OpenEXR's pointer per pixel and channel for a strip of lines.
        p.fragments = detail::count_fragments(path, e.file_bytes);
        const uint64_t per_fragment = cache_channels().size() * sizeof(float) + sizeof(uint32_t);
        const uint64_t strip = uint64_t(detail::kDeepStripLines) * uint64_t(e.width) * 8 * uint64_t(e.channels + 1);
        p.read_bytes = planes + p.fragments * per_fragment + pixels * (12 + 16) + strip;
    } else {
        p.fragments = 0;
        p.read_bytes = planes + 2 * threads * 3 * e.chunk_unpacked;
    }
    // The header alone (the probe above has checked what OpenEXR will allocate for it).
    const Imf::MultiPartInputFile file(path.c_str());
    if (const auto* a = file.header(0).findTypedAttribute<Imf::IntAttribute>(kVersionAttr)) p.version = a->value();
    return p;
}

// Geometry is what every light reads at every pixel, so one NaN there would poison each frame
// of a session; other channels only darken or brighten their own pixel.
void detail::read_layout(const Imf::Header& hdr, const std::string& path, Cache& cache) {
    const Imath::Box2i dispw = hdr.displayWindow();
    const Imath::Box2i dataw = hdr.dataWindow();
    cache.width = dispw.max.x - dispw.min.x + 1;
    cache.height = dispw.max.y - dispw.min.y + 1;
    if (dataw.min.x < dispw.min.x || dataw.min.y < dispw.min.y || dataw.max.x > dispw.max.x || dataw.max.y > dispw.max.y)
        throw fail(ErrorKind::Format, path, ": data window extends beyond the display window");
    cache.compression = compression_label(hdr.compression());
    // Every channel must be full resolution: the cache is one sample per pixel per channel.
    const Imf::ChannelList& channels = hdr.channels();
    for (auto it = channels.begin(); it != channels.end(); ++it) {
        const Imf::Channel& ch = it.channel();
        if (ch.xSampling != 1 || ch.ySampling != 1)
            throw fail(ErrorKind::Format, path, ": channel ", shown(it.name()), " is subsampled (", ch.xSampling, "x",
                       ch.ySampling, "); every cache channel must have one sample per pixel");
        cache.source.push_back({it.name(), type_name(ch.type), ""});
    }
}

bool detail::bind_channels(const ChannelResolver& resolver, const std::string& path, std::vector<std::vector<float>>& planes,
                           std::vector<uint32_t>& ids, std::vector<SourceChannel>& source, const Bind& bind) {
    auto source_entry = [&](const std::string& name) -> SourceChannel* {
        for (auto& s : source)
            if (s.name == name) return &s;
        return nullptr;
    };
    const auto& table = cache_channels();
    bool have_z = true;
    for (size_t i = 0; i < table.size(); ++i) {
        const std::string name = table[i].name;
        auto [file_channel, constant] = resolver.resolve(name);
        if (!file_channel.empty()) {
            bind(file_channel, planes[i].data(), Imf::FLOAT, sizeof(float));
            if (auto* s = source_entry(file_channel)) s->used_for += (s->used_for.empty() ? "" : ",") + name;
        } else if (constant) {
            std::fill(planes[i].begin(), planes[i].end(), *constant);
        } else {
            if (resolver.required(table[i])) resolver.missing(path, name);
            if (name == "Z") have_z = false;
        }
    }
    if (auto [file_channel, constant] = resolver.resolve(kIdChannel); !file_channel.empty()) {
        bind(file_channel, ids.data(), Imf::UINT, sizeof(uint32_t));
        if (auto* s = source_entry(file_channel)) s->used_for = kIdChannel;
    } else if (constant) {
        std::fill(ids.begin(), ids.end(), uint32_t(std::max(0.0f, *constant)));
    }
    return have_z;
}

void detail::fix_mapped_geometry(std::vector<std::vector<float>>& planes, const CacheHeader& h, bool have_z) {
    auto plane = [&](const char* name) -> std::vector<float>& { return planes[size_t(cache_channel_index(name))]; };
    auto& nx = plane("N.X");
    auto& ny = plane("N.Y");
    auto& nz = plane("N.Z");
    const auto& px = plane("P.X");
    const auto& py = plane("P.Y");
    const auto& pz = plane("P.Z");
    auto& z = plane("Z");
    for (size_t k = 0; k < nx.size(); ++k) {
        glm::vec3 nn(nx[k], ny[k], nz[k]);
        const float len = glm::length(nn);
        if (!(len > 0.0f) || !std::isfinite(len)) continue;
        nn /= len;
        const glm::vec3 p(px[k], py[k], pz[k]);
        if (h.has_camera && glm::dot(nn, h.camera_position - p) < 0.0f) nn = -nn;
        nx[k] = nn.x;
        ny[k] = nn.y;
        nz[k] = nn.z;
        if (!have_z && h.has_camera) z[k] = (h.world_to_camera * glm::vec4(p, 1.0f)).z;
    }
}

void detail::check_finite(const std::vector<std::vector<float>>& planes, const std::string& path, int width,
                          const char* group, std::initializer_list<const char*> names,
                          const std::vector<uint64_t>* fragment_first) {
    const auto& a = planes[size_t(cache_channel_index("A"))];
    std::vector<const std::vector<float>*> checked;
    for (const char* n : names) checked.push_back(&planes[size_t(cache_channel_index(n))]);
    size_t bad = 0, first = 0;
    const char* first_channel = nullptr;
    float first_value = 0.0f;
    for (size_t k = 0; k < a.size(); ++k) {
        if (!(a[k] > 0.0f)) continue;
        size_t c = 0;
        while (c < checked.size() && std::isfinite((*checked[c])[k])) ++c;
        if (c == checked.size()) continue;
        if (bad++ == 0) {
            first = k;
            first_channel = names.begin()[c];
            first_value = (*checked[c])[k];
        }
    }
    if (!bad) return;
    // A fragment's pixel: the last whose first fragment is at or before it (pixels without
    // fragments share their successor's `first`).
    const size_t pixel =
        fragment_first
            ? size_t(std::upper_bound(fragment_first->begin(), fragment_first->end(), uint64_t(first)) - fragment_first->begin() - 1)
            : first;
    const char* what = fragment_first ? " covered fragment" : " covered pixel";
    throw fail(ErrorKind::Format, path, ": ", group, " is not finite at ", bad, what, bad == 1 ? "" : "s",
               " (first at x=", pixel % size_t(width), ", y=", pixel / size_t(width), ", channel ", first_channel,
               " = ", first_value, "); a cache needs finite P, N and Z wherever A > 0");
}


Cache read_cache(const std::string& path, const ChannelMapping* mapping) {
    ensure_exr_threads();
    // Every size is checked before anything is allocated per pixel (a deep file's counts by
    // its reader, before it allocates a fragment).
    const ExrProbe e = probe_header(path);
    if (e.deep) return detail::read_fragment_cache(path, mapping, e.file_bytes);

    try {
        Imf::InputFile file(path.c_str());
        const Imf::Header& hdr = file.header();

        Cache cache;
        cache.header.version = detail::read_version(hdr, path, mapping, kCacheVersion);

        detail::read_layout(hdr, path, cache);
        const Imath::Box2i dispw = hdr.displayWindow();
        const Imath::Box2i dataw = hdr.dataWindow();
        const size_t n = cache.pixel_count();
        for (const ChannelSpec& s : cache_channels()) cache.planes.emplace_back(n, s.fallback);
        cache.ids.assign(n, 0u);
        const Imf::ChannelList& channels = hdr.channels();
        // Slices address the display window's pixel (0,0) at planes[..][0]; OpenEXR wants the
        // base pointer of pixel (0,0) in file coordinates.
        const long origin = long(dispw.min.x) + long(dispw.min.y) * long(cache.width);
        Imf::FrameBuffer fb;
        const detail::ChannelResolver resolver(channels, mapping);
        const bool have_z = detail::bind_channels(resolver, path, cache.planes, cache.ids, cache.source,
                                                  [&](const std::string& file_channel, void* base, Imf::PixelType type, size_t elem) {
                                                      fb.insert(file_channel, Imf::Slice(type, (char*)base - origin * long(elem), elem,
                                                                                         elem * size_t(cache.width)));
                                                  });

        // Pixels outside the data window have no surface.
        if (dataw != dispw) std::fill(cache.plane("A").begin(), cache.plane("A").end(), 0.0f);

        file.setFrameBuffer(fb);
        if (!file.isComplete())
            throw fail(ErrorKind::Format, path, ": truncated (the file ends before all pixel data)");
        file.readPixels(dataw.min.y, dataw.max.y);

        CacheHeader& h = cache.header;
        detail::read_camera(hdr, path, mapping, h);
        if (mapping) {
            detail::fix_mapped_geometry(cache.planes, h, have_z);
            cache.quantize();
        }
        detail::check_finite(cache.planes, path, cache.width, "P", {"P.X", "P.Y", "P.Z"});
        detail::check_finite(cache.planes, path, cache.width, "N", {"N.X", "N.Y", "N.Z"});
        detail::check_finite(cache.planes, path, cache.width, "Z", {"Z"});
        return cache;
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        detail::rethrow_exr_error(e, path);
    }
}

// ---------------------------------------------------------------------------------------
// Description

std::string describe_cache(const Cache& cache, const std::string& path) {
    std::ostringstream os;
    const auto& table = cache_channels();
    const auto& a = cache.plane("A");
    size_t covered = 0;
    for (float v : a) covered += v > 0.0f;
    os << path << ": " << cache.width << " x " << cache.height << ", relit cache v" << cache.header.version << ", "
       << cache.compression << "\n";
    if (!cache.header.scene.empty()) os << "scene:    " << cache.header.scene << "\n";
    if (!cache.header.scene_hash.empty()) os << "hash:     " << cache.header.scene_hash << " (scene content)\n";
    if (cache.header.has_camera) {
        const glm::vec3& c = cache.header.camera_position;
        os << "camera:   " << (cache.header.camera.empty() ? "(unnamed)" : cache.header.camera) << " at (" << c.x
           << ", " << c.y << ", " << c.z << ")\n";
        const glm::mat4& m = cache.header.world_to_camera;
        os << "worldToCamera (row-vector, as stored):\n";
        for (int i = 0; i < 4; ++i)
            os << "          " << m[i][0] << " " << m[i][1] << " " << m[i][2] << " " << m[i][3] << "\n";
    } else {
        os << "camera:   none (mapped cache without camera matrices)\n";
    }
    os << "coverage: " << covered << " of " << cache.pixel_count() << " pixels ("
       << (cache.pixel_count() ? 100.0 * double(covered) / double(cache.pixel_count()) : 0.0) << "%) have A > 0\n";
    os << describe_fragments(cache);
    if (!cache.header.objects.empty()) {
        // Every object, up to a screenful; ids are 1-based, as in the id channel and in rigs.
        constexpr size_t kShown = 64;
        const auto& names = cache.header.objects;
        os << "objects:  " << names.size() << " (id name)\n";
        for (size_t i = 0; i < std::min(names.size(), kShown); ++i) os << "  " << i + 1 << " " << names[i] << "\n";
        if (names.size() > kShown) os << "  ... and " << names.size() - kShown << " more\n";
    }
    if (!cache.source.empty()) {
        os << "file channels:";
        for (const auto& s : cache.source)
            os << " " << s.name << "(" << s.type << (s.used_for.empty() || s.used_for == s.name ? "" : "->" + s.used_for)
               << ")";
        os << "\n";
    }
    os << "value ranges over covered pixels:\n";
    char line[160];
    for (size_t i = 0; i < table.size(); ++i) {
        float lo = std::numeric_limits<float>::infinity(), hi = -lo;
        for (size_t k = 0; k < cache.pixel_count(); ++k)
            if (a[k] > 0.0f || table[i].name == std::string("A")) {
                lo = std::min(lo, cache.planes[i][k]);
                hi = std::max(hi, cache.planes[i][k]);
            }
        if (lo > hi) lo = hi = 0.0f;
        std::snprintf(line, sizeof line, "  %-6s %-5s %12.5g %12.5g\n", table[i].name,
                      table[i].type == ChannelType::Float ? "float" : "half", lo, hi);
        os << line;
    }
    uint32_t max_id = 0;
    for (uint32_t v : cache.ids) max_id = std::max(max_id, v);
    std::snprintf(line, sizeof line, "  %-6s %-5s %12u %12u\n", "id", "uint", 0u, max_id);
    os << line;
    return os.str();
}

}  // namespace relit
