// The lighting cache (docs/architecture.md, "The cache"; docs/cache.md): one OpenEXR file per
// camera view holding, per pixel, everything the illumination model needs. Version 1 is flat (a
// scanline image, one surface per pixel); version 2 holds fragments (a deep scanline image: per
// pixel a short list of surfaces, front to back, each with its own alpha).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace relit {

// The flat format's version, and the fragment format's. A reader takes both; write_cache writes
// version 2 exactly when the cache has fragments.
constexpr int kCacheVersion = 1;
constexpr int kFragmentCacheVersion = 2;

// Most fragments one pixel of a cache read from a file may have: 1024. relit's baker keeps at
// most --max-fragments (8 by default); renderers' deep output of hair or smoke can hold hundreds
// of samples in a pixel, and every light shades every fragment, so more than this is refused
// (RELIT_MAX_FRAGMENTS_PER_PIXEL changes it). The whole file may hold at most as many fragments
// as the largest flat image has pixels (exr_probe.hpp: 2^26, RELIT_MAX_IMAGE_PIXELS).
constexpr uint32_t kMaxFragmentsPerPixel = 1024;
uint32_t max_fragments_per_pixel();

enum class ChannelType { Float, Half, Uint };

struct ChannelSpec {
    const char* name;
    ChannelType type;   // as written by relit
    bool required;      // a reader refuses a native cache without it
    float fallback;     // value used for an optional channel that is absent
};

// The v1 channel table, in the order of Cache::planes. `id` is not in it: it is the one
// uint channel and lives in Cache::ids.
const std::vector<ChannelSpec>& cache_channels();
// Index of a float channel in cache_channels(), or -1.
int cache_channel_index(const std::string& name);
constexpr const char* kIdChannel = "id";

struct CacheHeader {
    int version = kCacheVersion;
    bool has_camera = false;       // false for a mapped cache without camera matrices
    // Row-vector matrices, exactly as OpenEXR stores them (p_row * M); glm's column-major
    // storage of the column-vector matrix has the same memory layout, so these are the
    // column-vector matrices read with glm: p_cam = world_to_camera * p_world.
    // Camera space is OpenEXR's: +x right, +y up, +z the viewing direction (left-handed).
    // NDC is OpenEXR's: (0,0) the upper-left corner of the display window, (1,1) the
    // lower-right; after the homogeneous divide, x right, y down, z discarded.
    glm::mat4 world_to_camera{1.0f};
    glm::mat4 world_to_ndc{1.0f};
    glm::vec3 camera_position{0.0f};  // world space
    std::string camera;               // camera name in the source scene
    std::string scene;                // what it was baked from ("demo" or a path)
    // Scene::content_hash of what it was baked from (16 hex digits, attribute relit.sceneHash);
    // empty in caches that predate it or come from other renderers.
    std::string scene_hash;
    // The objects' names, object id i + 1 at index i (attribute relit.objects, a string vector):
    // the baker writes its meshes' names (a glTF primitive's node path, mesh name and index,
    // "Shelf/crate_01/Crate/0"; the demo's objects by what they are). Empty when the cache names none.
    std::vector<std::string> objects;
};

// One channel as it was found in the file (for `relit info`).
struct SourceChannel {
    std::string name;      // name in the file
    std::string type;      // "float" / "half" / "uint"
    std::string used_for;  // relit channel it feeds, or "" if unused
};

// Per pixel, the surfaces seen through it, front to back (a cache v2's deep samples). Every
// channel of cache_channels() has a value per fragment; there `A` is the fragment's alpha: its
// coverage of the pixel, times its opacity, as a deep image's samples carry it. A fragment's
// weight in the pixel is its alpha times the transmittance of the fragments in front of it,
// prod (1 - A_j) (docs/cache.md), so a pixel's weights sum to at most 1.
struct Fragments {
    std::vector<uint32_t> counts;             // per pixel, row 0 at the top
    std::vector<uint64_t> first;              // per pixel: index of its first fragment
    std::vector<std::vector<float>> planes;   // per cache_channels() entry, one value per fragment
    std::vector<uint32_t> ids;                // object id per fragment

    size_t total() const { return ids.size(); }
    bool empty() const { return counts.empty(); }
    // Allocates `counts` fragments for each pixel, every channel at its fallback value.
    static Fragments blank(const std::vector<uint32_t>& counts);
    // Each fragment's weight (alpha times the transmittance in front of it).
    std::vector<float> weights() const;
};

struct Cache {
    int width = 0;
    int height = 0;
    CacheHeader header;
    // One plane per entry of cache_channels(), width*height floats each, row 0 at the top.
    // Half channels hold values exactly representable as half (see quantize()), so that
    // write -> read is bit-exact.
    std::vector<std::vector<float>> planes;
    std::vector<uint32_t> ids;  // object id per pixel, 0 = no object
    std::vector<SourceChannel> source;  // filled by read_cache
    std::string compression = "zip";    // filled by read_cache
    // A version-2 cache's fragments; empty for a flat one. `planes` and `ids` then hold the
    // fragments flattened (flatten()), for whatever reads one surface per pixel.
    Fragments fragments;

    // Allocates every plane with each channel's fallback value.
    static Cache blank(int width, int height);
    std::vector<float>& plane(const std::string& name);
    const std::vector<float>& plane(const std::string& name) const;
    size_t pixel_count() const { return size_t(width) * size_t(height); }
    // Rounds every half channel through IEEE half, as writing would (fragments too).
    void quantize();
    bool has_fragments() const { return !fragments.empty(); }
    // Fills `planes` and `ids` from `fragments`: per pixel the weighted mean of each channel
    // (the normal renormalised), A the sum of the weights (coverage), the id of the fragment
    // with the largest weight (the first of equals); quantized. What a flat cache of the same
    // samples holds, so the flat readers of a v2 cache see what v1 gave them.
    void flatten();
};

// The cache's fragments, or for a flat cache one fragment (its planes' values) per covered pixel
// (A > 0).
Fragments fragments_of(const Cache& cache);
// The cache as the light kernels and the shadow passes see it: one "slot" per surface to
// shade. Slot i < pixels is pixel i's front fragment (or its flat surface); the other fragments
// follow, pixel by pixel, front to back, and `next` chains each pixel's slots. In every plane
// `A` is the slot's weight in its pixel (its alpha times the transmittance in front of it), so a
// pixel's colour is the weighted sum of its slots' shading. A flat cache is its planes as they
// are (A its coverage) with no chains; a pixel without fragments has a front slot of weight 0.
struct Slots {
    size_t pixels = 0;
    std::vector<std::vector<float>> planes;  // per cache_channels() entry, one value per slot
    std::vector<uint32_t> ids;
    // Per slot, the pixel's next slot (0: none; a next slot is always >= pixels). Empty when
    // every pixel has one slot.
    std::vector<uint32_t> next;

    size_t count() const { return ids.size(); }
};
// Refuses (Error Format) a cache whose slots would not fit 32-bit slot indices.
Slots slots_of(const Cache& cache);

// Orders each pixel's fragments front to back (by Z, the first of equals first).
void sort_fragments(Fragments& fragments);
// The lines `relit info` prints about fragments: how many, per covered pixel the mean and the
// most, and a histogram of fragments per pixel.
std::string describe_fragments(const Cache& cache);

// A channel-name mapping for caches written by other renderers (engine/mappings/*.map):
//   # comment
//   prefix ViewLayer.            (optional: prepended to every source name)
//   Kd.R   DiffCol.R|albedo.R    (relit channel, then alternatives tried in order)
//   A      A|=1                  (=VALUE is a constant)
// A relit channel the mapping does not name is read under its own name, else its fallback.
struct ChannelMapping {
    std::string name;  // the preset or file it came from
    std::string prefix;
    struct Source {
        std::string channel;  // empty when constant
        float constant = 0.0f;
    };
    std::vector<std::pair<std::string, std::vector<Source>>> entries;

    const std::vector<Source>* find(const std::string& target) const;
};

// Parses mapping text; `where` names it in errors.
ChannelMapping parse_channel_mapping(const std::string& text, const std::string& where);
// A preset name ("generic", "cycles": files in engine/mappings, or $RELIT_MAPPINGS_DIR) or a file path.
ChannelMapping load_channel_mapping(const std::string& preset_or_path);
std::vector<std::string> channel_mapping_presets();

// Writes the cache atomically (a temporary file in the same directory, then rename), ZIP
// compression (lossless for float and half; never DWA, which is lossy on *.R/G/B): version 2 (a
// deep scanline image of the fragments) when it has fragments, else version 1.
void write_cache(const Cache& cache, const std::string& path);

// What read_cache would take, from the file's header alone (probe_exr and the cache's own size
// checks), so that a caller with a memory budget can say no before reading.
struct CacheProbe {
    int width = 0;   // the display window: the cache's size
    int height = 0;
    int channels = 0;  // in the file
    std::string compression;
    uint64_t file_bytes = 0;
    // Host bytes read_cache holds at its peak, estimated: 92 per pixel for the planes and ids,
    // plus OpenEXR's line buffers (2 per worker thread, each a decoded chunk, with a compressor
    // that keeps about two more of its size).
    uint64_t read_bytes = 0;
    bool deep = false;       // a deep image: a cache v2 (or another renderer's deep output)
    uint64_t fragments = 0;  // a deep file's samples in all (its sample-count table, read and checked)
    int version = 0;         // its relit.cache attribute (1 flat, 2 fragments); 0: none (a rendered
                             // frame, or another renderer's cache that needs a channel mapping)
};

// Refuses (Error Io / Format naming the file, the claim and the limit) what read_cache would
// refuse from the header alone: see probe_exr, plus a display window over the size limits; of a
// deep file it reads the sample-count table too, and refuses counts over the limits.
CacheProbe probe_cache(const std::string& path);

// Reads a cache. Without a mapping the file must be a relit cache of a known version;
// with one it may come from any renderer. Refuses with Error(Io/Format) naming the file
// and the problem: missing file, not EXR, truncated, missing required channel, unknown
// version, subsampled (mismatched-size) channels, every refusal of probe_cache (before anything
// is allocated per pixel), and non-finite P, N or Z at a covered pixel (A > 0; docs/cache.md).
// A deep file (cache v2, or another renderer's deep output through a mapping) gives a cache with
// fragments, sorted front to back, and its flattened planes; it is refused besides for a
// truncated sample-count table, more fragments in a pixel or in all than the limits above, and
// (native caches) a channel whose type is not the one relit writes.
Cache read_cache(const std::string& path, const ChannelMapping* mapping = nullptr);

// The text `relit info` prints: resolution, channels, camera, value ranges.
std::string describe_cache(const Cache& cache, const std::string& path);

}  // namespace relit
