// Lighting cache I/O through the OpenEXR C++ library. OpenEXR (Iex) exceptions are caught
// here and become relit::Error naming the file, so nothing of OpenEXR leaks past this file.
#include "relit/cache.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <sstream>
#include <thread>

#include <Iex.h>
#include <Imath/half.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfIntAttribute.h>
#include <ImfStandardAttributes.h>
#include <ImfStringAttribute.h>
#include <ImfTestFile.h>
#include <ImfThreading.h>
#include <ImfVecAttribute.h>

#include "relit/error.hpp"
#include "exr_write.hpp"

namespace relit {

namespace fs = std::filesystem;

namespace {

constexpr const char* kVersionAttr = "relit.cache";
constexpr const char* kCameraPositionAttr = "relit.cameraPosition";
constexpr const char* kCameraAttr = "relit.camera";
constexpr const char* kSceneAttr = "relit.scene";
constexpr const char* kSceneHashAttr = "relit.sceneHash";

// OpenEXR's own worker pool, sized once to the machine: reading a 22-channel file is ~40%
// faster with it (TOOLCHAIN.md).
void ensure_exr_threads() {
    static std::once_flag once;
    std::call_once(once, [] { Imf::setGlobalThreadCount(int(std::max(1u, std::thread::hardware_concurrency()))); });
}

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

const char* type_name(Imf::PixelType t) {
    switch (t) {
        case Imf::FLOAT: return "float";
        case Imf::HALF: return "half";
        case Imf::UINT: return "uint";
        default: return "unknown";
    }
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

std::string mappings_dir() {
    if (const char* env = std::getenv("RELIT_MAPPINGS_DIR"); env && *env) return env;
    return RELIT_MAPPINGS_DIR;
}

}  // namespace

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
        if (t[i].type == ChannelType::Half)
            for (float& v : planes[i]) v = float(half(v));
}

// ---------------------------------------------------------------------------------------
// Channel mappings

const std::vector<ChannelMapping::Source>* ChannelMapping::find(const std::string& target) const {
    for (const auto& [t, sources] : entries)
        if (t == target) return &sources;
    return nullptr;
}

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
        const std::string at = where + ":" + std::to_string(lineno);
        if (rest.empty()) throw fail(ErrorKind::Format, at, ": expected 'CHANNEL SOURCE[|SOURCE...]', got '", line, "'");
        if (words >> extra) throw fail(ErrorKind::Format, at, ": unexpected '", extra, "' after the sources");
        if (target == "prefix") {
            m.prefix = rest;
            continue;
        }
        if (cache_channel_index(target) < 0 && target != kIdChannel)
            throw fail(ErrorKind::Format, at, ": '", target, "' is not a relit cache channel");
        if (m.find(target)) throw fail(ErrorKind::Format, at, ": channel '", target, "' is mapped twice");
        std::vector<ChannelMapping::Source> sources;
        std::istringstream alts(rest);
        for (std::string alt; std::getline(alts, alt, '|');) {
            if (alt.empty()) throw fail(ErrorKind::Format, at, ": empty alternative in '", rest, "'");
            ChannelMapping::Source s;
            if (alt[0] == '=') {
                char* end = nullptr;
                const std::string num = alt.substr(1);
                s.constant = std::strtof(num.c_str(), &end);
                if (num.empty() || *end != '\0' || !std::isfinite(s.constant))
                    throw fail(ErrorKind::Format, at, ": '", alt, "' is not a finite constant");
            } else {
                s.channel = alt;
            }
            sources.push_back(s);
        }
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
    std::ifstream f(p);
    if (!f) {
        std::string presets;
        for (const auto& n : channel_mapping_presets()) presets += (presets.empty() ? "" : ", ") + n;
        throw fail(ErrorKind::Io, "channel mapping '", preset_or_path, "': cannot open ", p.string(),
                   " (presets: ", presets, ")");
    }
    std::stringstream ss;
    ss << f.rdbuf();
    ChannelMapping m = parse_channel_mapping(ss.str(), p.string());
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

    const int w = cache.width, h = cache.height;
    Imf::Header header(w, h);
    header.compression() = Imf::ZIP_COMPRESSION;
    header.insert(kVersionAttr, Imf::IntAttribute(cache.header.version));
    if (cache.header.has_camera) {
        Imf::addWorldToCamera(header, to_imath(cache.header.world_to_camera));
        Imf::addWorldToNDC(header, to_imath(cache.header.world_to_ndc));
        const glm::vec3& c = cache.header.camera_position;
        header.insert(kCameraPositionAttr, Imf::V3fAttribute(Imath::V3f(c.x, c.y, c.z)));
    }
    if (!cache.header.camera.empty()) header.insert(kCameraAttr, Imf::StringAttribute(cache.header.camera));
    if (!cache.header.scene.empty()) header.insert(kSceneAttr, Imf::StringAttribute(cache.header.scene));
    if (!cache.header.scene_hash.empty())
        header.insert(kSceneHashAttr, Imf::StringAttribute(cache.header.scene_hash));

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

Cache read_cache(const std::string& path, const ChannelMapping* mapping) {
    ensure_exr_threads();
    std::error_code ec;
    if (!fs::exists(path, ec)) throw fail(ErrorKind::Io, path, ": no such file");
    if (fs::is_directory(path, ec)) throw fail(ErrorKind::Io, path, ": is a directory, not a cache file");
    {
        std::ifstream probe(path, std::ios::binary);
        if (!probe) throw fail(ErrorKind::Io, path, ": cannot open for reading");
    }
    if (!Imf::isOpenExrFile(path.c_str())) throw fail(ErrorKind::Format, path, ": not an OpenEXR file");

    try {
        Imf::InputFile file(path.c_str());
        const Imf::Header& hdr = file.header();

        Cache cache;
        // Version: a native cache carries it; a mapped one (another renderer) need not.
        if (const auto* a = hdr.findTypedAttribute<Imf::IntAttribute>(kVersionAttr)) {
            cache.header.version = a->value();
            if (cache.header.version != kCacheVersion)
                throw fail(ErrorKind::Format, path, ": unknown cache version ", cache.header.version,
                           " (this build reads version ", kCacheVersion, ")");
        } else if (hdr.find(kVersionAttr) != hdr.end()) {
            throw fail(ErrorKind::Format, path, ": attribute ", kVersionAttr, " has type ",
                       hdr.find(kVersionAttr).attribute().typeName(), ", expected int");
        } else if (!mapping) {
            throw fail(ErrorKind::Format, path, ": not a relit cache (no ", kVersionAttr,
                       " attribute); caches from other renderers need a channel mapping (--mapping)");
        } else {
            cache.header.version = kCacheVersion;
        }

        const Imath::Box2i dispw = hdr.displayWindow();
        const Imath::Box2i dataw = hdr.dataWindow();
        cache.width = dispw.max.x - dispw.min.x + 1;
        cache.height = dispw.max.y - dispw.min.y + 1;
        if (dataw.min.x < dispw.min.x || dataw.min.y < dispw.min.y || dataw.max.x > dispw.max.x ||
            dataw.max.y > dispw.max.y)
            throw fail(ErrorKind::Format, path, ": data window extends beyond the display window");
        const auto& table = cache_channels();
        const size_t n = cache.pixel_count();
        for (const ChannelSpec& s : table) cache.planes.emplace_back(n, s.fallback);
        cache.ids.assign(n, 0u);
        cache.compression = hdr.compression() == Imf::ZIP_COMPRESSION ? "zip"
                          : hdr.compression() == Imf::PIZ_COMPRESSION ? "piz"
                          : hdr.compression() == Imf::NO_COMPRESSION  ? "none"
                          : hdr.compression() == Imf::ZIPS_COMPRESSION ? "zips"
                          : hdr.compression() == Imf::DWAA_COMPRESSION || hdr.compression() == Imf::DWAB_COMPRESSION
                              ? "dwa (lossy!)"
                              : "other";

        // Every channel must be full resolution: the cache is one sample per pixel per channel.
        const Imf::ChannelList& channels = hdr.channels();
        for (auto it = channels.begin(); it != channels.end(); ++it) {
            const Imf::Channel& ch = it.channel();
            if (ch.xSampling != 1 || ch.ySampling != 1)
                throw fail(ErrorKind::Format, path, ": channel ", it.name(), " is subsampled (", ch.xSampling, "x",
                           ch.ySampling, "); every cache channel must have one sample per pixel");
            cache.source.push_back({it.name(), type_name(ch.type), ""});
        }
        auto source_entry = [&](const std::string& name) -> SourceChannel* {
            for (auto& s : cache.source)
                if (s.name == name) return &s;
            return nullptr;
        };

        // Slices address the display window's pixel (0,0) at planes[..][0]; OpenEXR wants the
        // base pointer of pixel (0,0) in file coordinates.
        const long origin = long(dispw.min.x) + long(dispw.min.y) * long(cache.width);
        Imf::FrameBuffer fb;
        auto bind = [&](const std::string& file_channel, char* base, Imf::PixelType type, size_t elem) {
            fb.insert(file_channel, Imf::Slice(type, base - origin * long(elem), elem, elem * size_t(cache.width)));
        };
        auto resolve = [&](const std::string& target) -> std::pair<std::string, std::optional<float>> {
            // Returns (file channel, constant); both empty if unresolved.
            if (mapping) {
                if (const auto* sources = mapping->find(target)) {
                    for (const auto& s : *sources) {
                        if (s.channel.empty()) return {"", s.constant};
                        const std::string full = mapping->prefix + s.channel;
                        if (channels.findChannel(full)) return {full, std::nullopt};
                    }
                    return {"", std::nullopt};
                }
                if (channels.findChannel(mapping->prefix + target)) return {mapping->prefix + target, std::nullopt};
            }
            if (channels.findChannel(target)) return {target, std::nullopt};
            return {"", std::nullopt};
        };
        auto looked_for = [&](const std::string& target) {
            std::string s;
            if (mapping)
                if (const auto* sources = mapping->find(target))
                    for (const auto& src : *sources)
                        if (!src.channel.empty()) s += (s.empty() ? "" : ", ") + mapping->prefix + src.channel;
            return s.empty() ? target : s;
        };

        bool have_z = true;
        for (size_t i = 0; i < table.size(); ++i) {
            const std::string name = table[i].name;
            auto [file_channel, constant] = resolve(name);
            if (!file_channel.empty()) {
                bind(file_channel, (char*)cache.planes[i].data(), Imf::FLOAT, sizeof(float));
                if (auto* s = source_entry(file_channel)) s->used_for += (s->used_for.empty() ? "" : ",") + name;
            } else if (constant) {
                std::fill(cache.planes[i].begin(), cache.planes[i].end(), *constant);
            } else {
                const bool required = mapping ? required_when_mapped(name) : table[i].required;
                if (required) {
                    if (mapping)
                        throw fail(ErrorKind::Format, path, ": missing required channel ", name, " (mapping '",
                                   mapping->name, "' looked for ", looked_for(name), ")");
                    throw fail(ErrorKind::Format, path, ": missing required channel ", name);
                }
                if (name == "Z") have_z = false;
            }
        }
        if (auto [file_channel, constant] = resolve(kIdChannel); !file_channel.empty()) {
            bind(file_channel, (char*)cache.ids.data(), Imf::UINT, sizeof(uint32_t));
            if (auto* s = source_entry(file_channel)) s->used_for = kIdChannel;
        } else if (constant) {
            std::fill(cache.ids.begin(), cache.ids.end(), uint32_t(std::max(0.0f, *constant)));
        }

        // Pixels outside the data window have no surface.
        if (dataw != dispw) std::fill(cache.plane("A").begin(), cache.plane("A").end(), 0.0f);

        file.setFrameBuffer(fb);
        if (!file.isComplete())
            throw fail(ErrorKind::Format, path, ": truncated (the file ends before all pixel data)");
        file.readPixels(dataw.min.y, dataw.max.y);

        // Header: camera.
        CacheHeader& h = cache.header;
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

        if (mapping) {
            // Another renderer's normals need not be unit length or face the camera.
            auto& nx = cache.plane("N.X");
            auto& ny = cache.plane("N.Y");
            auto& nz = cache.plane("N.Z");
            const auto& px = cache.plane("P.X");
            const auto& py = cache.plane("P.Y");
            const auto& pz = cache.plane("P.Z");
            auto& z = cache.plane("Z");
            for (size_t k = 0; k < n; ++k) {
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
            cache.quantize();
        }
        return cache;
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        // Iex::BaseExc derives from std::exception; its messages name the cause (short read, ...).
        const std::string what = e.what();
        if (what.find("Unexpected end of file") != std::string::npos || what.find("read") != std::string::npos)
            throw fail(ErrorKind::Format, path, ": truncated or corrupt (", what, ")");
        throw fail(ErrorKind::Format, path, ": cannot read as a cache: ", what);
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
