// What an OpenEXR file claims, checked before anything is allocated per pixel.
//
// relit reads EXRs it did not write (caches from other renderers, cookies, environments, frames
// to diff), and the service reads them for every user of a shared machine. A header is a few
// hundred bytes that can claim any size, so every reader probes the header first (OpenEXRCore,
// which reads the header alone and checks each attribute's size against the file's) and refuses
// a claim that is too large in absolute terms or too large for the file's own bytes.
#pragma once

#include <cstdint>
#include <string>

namespace relit {

// Largest image, in pixels: 2^26 = 8192 x 8192. 8K DCI (8192 x 4320, 35.4 M pixels) fits with
// 1.9x room, so any production frame does. A cache in host memory holds 92 bytes per pixel
// (22 float planes and the ids), 5.75 GiB at this size, and the service holds a second copy for
// the kernels: 11.5 GiB, which a 32 GiB workstation still has room for, where 2^27 would not.
// (A service on a smaller machine says no sooner, from its own budget and the probe's estimate.)
// RELIT_MAX_IMAGE_PIXELS overrides it.
constexpr uint64_t kMaxImagePixels = uint64_t(1) << 26;
// Largest width or height: 65536, 8x the width of 8K (strips, lat-long environments). It also
// bounds what OpenEXR allocates from the header alone: the offset table (8 bytes per chunk,
// at most 512 KiB for 65536 one-line chunks). RELIT_MAX_IMAGE_SIDE overrides it.
constexpr int kMaxImageSide = 1 << 16;
// Most channels in one part: OpenEXR decodes every channel of a chunk into its line buffers
// (width x channels x lines per chunk, for each of its worker buffers), so their count must be
// bounded too. A relit cache has 23; a frame with per-light AOVs (`--light-aovs`) has 3 per
// light plus 4, so 1024 allows 340 light groups.
constexpr int kMaxImageChannels = 1024;

struct ImageLimits {
    uint64_t max_pixels = kMaxImagePixels;
    int max_side = kMaxImageSide;
    int max_channels = kMaxImageChannels;
};

// The limits in force: the constants above, or RELIT_MAX_IMAGE_PIXELS / RELIT_MAX_IMAGE_SIDE
// (positive integers) from the environment. A malformed value is Error(InvalidArgument) naming it.
ImageLimits image_limits();

// What a file's header claims, once it has passed the checks.
struct ExrProbe {
    uint64_t file_bytes = 0;
    int parts = 0;
    // Part 0 (what relit reads): data window size, display window, channels, compression.
    int width = 0;
    int height = 0;
    int display_min_x = 0, display_min_y = 0, display_width = 0, display_height = 0;
    int data_min_x = 0, data_min_y = 0;
    int channels = 0;
    std::string compression;     // "none", "rle", "zips", "zip", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab"
    uint64_t chunk_unpacked = 0; // part 0's largest chunk, decoded (OpenEXR's line-buffer size)
    bool deep = false;           // part 0 is a deep scanline image
};

enum class DeepImages { Refused, Allowed };

// Probes `path` and refuses with Error (Io for a missing / unreadable / non-regular file, Format
// for a bad header), naming the file, what it claims and the limit it breaks:
//  - deep parts, unless `deep` allows them (only caches may be deep), and deep tiled ones always;
//  - a data window wider, taller or larger than image_limits(), or more channels;
//  - more chunks than the file has bytes for (the offset table alone takes 8 bytes per chunk);
//  - more sample bytes than the file can hold at its compression's best ratio (exr_probe.cpp:
//    exact for uncompressed data, 1032:1 for zlib-based ones, ...).
// For a deep part the samples' count is not in the header: what is checked against the file's
// bytes is its sample-count table (4 bytes a pixel), and the reader checks the counts it reads.
// Nothing is allocated per pixel, chunk or channel beyond the header's own attributes.
ExrProbe probe_exr(const std::string& path, DeepImages deep = DeepImages::Refused);

// Checks a w x h size (a display window the caller will allocate) against image_limits();
// `what` names it in the message ("path: display window").
void check_image_size(const std::string& what, int64_t width, int64_t height);

}  // namespace relit
