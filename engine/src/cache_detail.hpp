// What the flat (cache.cpp) and the fragment (cache_deep.cpp) cache readers and writers share:
// header attributes, channel resolution through a mapping, and OpenEXR errors as relit errors.
#pragma once

#include <cstdint>
#include <functional>
#include <initializer_list>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Imath/ImathMatrix.h>
#include <ImfChannelList.h>
#include <ImfHeader.h>

#include "relit/cache.hpp"

namespace relit::detail {

// OpenEXR's own worker pool, sized once to the machine.
void ensure_exr_threads();

const char* type_name(Imf::PixelType t);
// "zip", "piz", ..., as `relit info` shows it.
std::string compression_label(Imf::Compression c);

// relit.cache, the camera matrices and names.
void write_attributes(Imf::Header& header, const CacheHeader& h);
// The version: `expected` (1 for a flat file, 2 for a deep one) when the file says so, or when it
// says nothing and a mapping reads it; anything else is refused naming the file.
int read_version(const Imf::Header& hdr, const std::string& path, const ChannelMapping* mapping, int expected);
// The camera and names; a native cache must have worldToCamera; non-finite ones are refused.
void read_camera(const Imf::Header& hdr, const std::string& path, const ChannelMapping* mapping, CacheHeader& h);

// The cache's size (the display window), compression and file channels (Cache::source); refuses
// a data window outside the display window and subsampled channels.
void read_layout(const Imf::Header& hdr, const std::string& path, Cache& cache);

// Which file channel feeds a relit channel (through the mapping, else by its own name).
class ChannelResolver {
public:
    ChannelResolver(const Imf::ChannelList& channels, const ChannelMapping* mapping)
        : channels_(channels), mapping_(mapping) {}
    // (file channel, constant); both empty when nothing feeds `target`.
    std::pair<std::string, std::optional<float>> resolve(const std::string& target) const;
    // Whether a relit channel must be fed: the table's rule for native caches, P, N, Kd when mapped.
    bool required(const ChannelSpec& spec) const;
    // The refusal for a required channel nothing feeds.
    [[noreturn]] void missing(const std::string& path, const std::string& target) const;

private:
    const Imf::ChannelList& channels_;
    const ChannelMapping* mapping_;
};

// Scanlines the deep reader reads at once (its pointer arrays: 8 bytes per pixel and channel).
constexpr int kDeepStripLines = 16;

// Cache v2 (cache_deep.cpp): the deep scanline writer and reader, and the reader's count of a
// deep file's fragments (checked against the limits in cache.hpp and the file's bytes).
void write_fragment_cache(const Cache& cache, const std::string& path);
// `file_bytes`: the file's size, from its probe (probe_exr), which the caller has run.
Cache read_fragment_cache(const std::string& path, const ChannelMapping* mapping, uint64_t file_bytes);
uint64_t count_fragments(const std::string& path, uint64_t file_bytes);

// Binds each relit channel to the file channel that feeds it (`bind(file channel, its plane's
// data, the type to read it as, the element size)`, recording it in `source`), or fills its
// plane with the mapping's constant; refuses a required channel nothing feeds. Planes and ids
// are per pixel or per fragment alike. Returns whether a file channel feeds Z.
using Bind = std::function<void(const std::string& file_channel, void* data, Imf::PixelType type, size_t elem)>;
bool bind_channels(const ChannelResolver& resolver, const std::string& path, std::vector<std::vector<float>>& planes,
                   std::vector<uint32_t>& ids, std::vector<SourceChannel>& source, const Bind& bind);

// Another renderer's normals need not be unit length or face the camera: renormalised and
// turned towards it (when the header has one); a missing Z computed from P. Per pixel or per
// fragment alike.
void fix_mapped_geometry(std::vector<std::vector<float>>& planes, const CacheHeader& h, bool have_z);

// Counts covered pixels (A > 0) where any of `names` is not finite; refuses naming the first
// (x, y from the display window's top left). `fragment_first`: each pixel's first fragment,
// when the values are fragments (null: values are pixels).
void check_finite(const std::vector<std::vector<float>>& planes, const std::string& path, int width, const char* group,
                  std::initializer_list<const char*> names, const std::vector<uint64_t>* fragment_first = nullptr);

// An OpenEXR exception (Iex derives from std::exception) as Error(Format) naming the file, cut
// to one line: OpenEXR's messages name the file, attributes and sizes.
[[noreturn]] void rethrow_exr_error(const std::exception& e, const std::string& path);

}  // namespace relit::detail
