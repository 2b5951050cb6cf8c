// Header probe of OpenEXR files (exr_probe.hpp) through OpenEXRCore, the C library that ships
// with OpenEXR 3: it reads the header alone, refuses attributes larger than the file, and leaves
// the chunk offset table unread until pixels are asked for (never, here).
#include "relit/exr_probe.hpp"

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <openexr.h>

#include "relit/error.hpp"

namespace relit {

namespace {

// A positive integer from the environment, or `fallback` when unset or empty.
uint64_t env_limit(const char* name, uint64_t fallback, uint64_t most) {
    const char* v = std::getenv(name);
    if (!v || !*v) return fallback;
    char* end = nullptr;
    errno = 0;
    const unsigned long long n = std::strtoull(v, &end, 10);
    if (errno || *end != '\0' || v[0] == '-' || n == 0 || n > most)
        throw fail(ErrorKind::InvalidArgument, name, "='", shown(v), "' is not an integer in 1..", most);
    return n;
}

const char* compression_name(exr_compression_t c) {
    switch (c) {
        case EXR_COMPRESSION_NONE: return "none";
        case EXR_COMPRESSION_RLE: return "rle";
        case EXR_COMPRESSION_ZIPS: return "zips";
        case EXR_COMPRESSION_ZIP: return "zip";
        case EXR_COMPRESSION_PIZ: return "piz";
        case EXR_COMPRESSION_PXR24: return "pxr24";
        case EXR_COMPRESSION_B44: return "b44";
        case EXR_COMPRESSION_B44A: return "b44a";
        case EXR_COMPRESSION_DWAA: return "dwaa";
        case EXR_COMPRESSION_DWAB: return "dwab";
        default: return "unknown";
    }
}

// The most decoded bytes one stored byte can stand for, per compression: an upper bound, so
// that a file claiming more samples than ratio x its size cannot be telling the truth. OpenEXR
// stores a chunk raw whenever compressing would not make it smaller, so 1 is the floor.
//  - none: 1, exactly (chunks are the samples themselves).
//  - RLE: a run of at most 128 equal bytes takes 2 (ImfRle.cpp, MAX_RUN_LENGTH 127): 64.
//  - ZIPS, ZIP: deflate codes a 258-byte match in 2 bits at best: 1032 (zlib's technical
//    details, "Maximum compression factor"). PIZ: Huffman runs of at most 256 16-bit values in
//    10 bits (ImfHuf.cpp) give 410; zlib's 1032 covers it.
//  - PXR24: floats cut to 24 bits, then deflate: 4/3 x 1032 = 1376.
//  - B44, B44A: 32 bytes of half (a 4x4 block) in 14, or 3 for a flat block in B44A: 11 (other
//    channel types are stored raw).
//  - DWAA, DWAB: RLE then deflate on some channels: 64 x 1032 = 66048 (a weak bound, but the
//    absolute limits still hold; relit never writes DWA, which is lossy).
uint64_t max_ratio(exr_compression_t c) {
    switch (c) {
        case EXR_COMPRESSION_NONE: return 1;
        case EXR_COMPRESSION_RLE: return 64;
        case EXR_COMPRESSION_ZIPS:
        case EXR_COMPRESSION_ZIP:
        case EXR_COMPRESSION_PIZ: return 1032;
        case EXR_COMPRESSION_PXR24: return 1376;
        case EXR_COMPRESSION_B44:
        case EXR_COMPRESSION_B44A: return 11;
        default: return 66048;
    }
}

// OpenEXRCore reports through a callback; the last message of this thread's probe.
thread_local std::string t_core_message;

void core_error(exr_const_context_t, exr_result_t code, const char* msg) {
    t_core_message = msg ? msg : exr_get_default_error_message(code);
}

struct Context {
    exr_context_t ctx = nullptr;
    ~Context() {
        if (ctx) exr_finish(&ctx);
    }
};

}  // namespace

ImageLimits image_limits() {
    ImageLimits l;
    l.max_pixels = env_limit("RELIT_MAX_IMAGE_PIXELS", kMaxImagePixels, uint64_t(1) << 40);
    l.max_side = int(env_limit("RELIT_MAX_IMAGE_SIDE", uint64_t(kMaxImageSide), uint64_t(std::numeric_limits<int>::max())));
    return l;
}

void check_image_size(const std::string& what, int64_t width, int64_t height) {
    const ImageLimits l = image_limits();
    if (width > l.max_side || height > l.max_side || uint64_t(width) * uint64_t(height) > l.max_pixels)
        throw fail(ErrorKind::Format, what, " claims ", width, " x ", height, " pixels; the limit is ", l.max_side,
                   " per side and ", l.max_pixels, " pixels (RELIT_MAX_IMAGE_SIDE, RELIT_MAX_IMAGE_PIXELS)");
}

ExrProbe probe_exr(const std::string& path, DeepImages deep) {
    const ImageLimits limits = image_limits();
    ExrProbe probe;
    {
        // Regular files only: a FIFO would block the reader and /dev/zero never ends. O_NONBLOCK
        // so that opening a FIFO cannot hang before fstat says what it is.
        const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
        if (fd < 0) {
            if (errno == ENOENT) throw fail(ErrorKind::Io, path, ": no such file");
            throw fail(ErrorKind::Io, path, ": cannot open for reading (", std::strerror(errno), ")");
        }
        struct stat st {};
        const int r = ::fstat(fd, &st);
        const int stat_errno = errno;
        unsigned char magic[4] = {0, 0, 0, 0};
        const bool regular = r == 0 && S_ISREG(st.st_mode);
        const bool has_magic = regular && ::pread(fd, magic, 4, 0) == 4;
        ::close(fd);
        if (r != 0) throw fail(ErrorKind::Io, path, ": cannot stat (", std::strerror(stat_errno), ")");
        if (S_ISDIR(st.st_mode)) throw fail(ErrorKind::Io, path, ": is a directory, not an OpenEXR file");
        if (!regular) throw fail(ErrorKind::Io, path, ": not a regular file");
        // OpenEXR's magic number, 20000630 little-endian.
        if (!has_magic || magic[0] != 0x76 || magic[1] != 0x2f || magic[2] != 0x31 || magic[3] != 0x01)
            throw fail(ErrorKind::Format, path, ": not an OpenEXR file");
        probe.file_bytes = uint64_t(st.st_size);
    }

    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = core_error;
    Context c;
    t_core_message.clear();
    if (exr_start_read(&c.ctx, path.c_str(), &init) != EXR_ERR_SUCCESS) {
        // OpenEXRCore's messages name attributes and sizes (header structure), never pixel data.
        std::string m = t_core_message.empty() ? "unreadable header" : t_core_message;
        if (m.size() > 200) m = m.substr(0, 200) + "...";
        throw fail(ErrorKind::Format, path, ": not a readable OpenEXR header (", m, ")");
    }
    auto check = [&](exr_result_t r, const char* what) {
        if (r != EXR_ERR_SUCCESS)
            throw fail(ErrorKind::Format, path, ": cannot read the header's ", what, " (", exr_get_default_error_message(r), ")");
    };
    int parts = 0;
    check(exr_get_count(c.ctx, &parts), "part count");
    probe.parts = parts;

    // Over every part: chunks (each an 8-byte offset-table entry plus its own chunk header) and
    // sample bytes divided by the best ratio of the part's compression, in stored bytes.
    using u128 = unsigned __int128;
    u128 table_bytes = 0, least_stored = 0, sample_bytes = 0;
    uint64_t best_ratio = 1;
    exr_compression_t comp0 = EXR_COMPRESSION_NONE;
    for (int p = 0; p < parts; ++p) {
        const std::string part = parts > 1 ? " part " + std::to_string(p) : "";
        exr_storage_t storage;
        check(exr_get_storage(c.ctx, p, &storage), "storage type");
        const bool is_deep = storage == EXR_STORAGE_DEEP_SCANLINE || storage == EXR_STORAGE_DEEP_TILED;
        if (storage == EXR_STORAGE_DEEP_TILED || (is_deep && (deep == DeepImages::Refused || p > 0)))
            throw fail(ErrorKind::Format, path, part, ": deep ", storage == EXR_STORAGE_DEEP_TILED ? "tiled " : "",
                       "data is not supported here (",
                       deep == DeepImages::Refused ? "relit reads flat images but for caches" : "caches are deep scanline images, one part",
                       ")");
        exr_attr_box2i_t dw, dispw;
        check(exr_get_data_window(c.ctx, p, &dw), "dataWindow");
        check(exr_get_display_window(c.ctx, p, &dispw), "displayWindow");
        const int64_t w = int64_t(dw.max.x) - dw.min.x + 1, h = int64_t(dw.max.y) - dw.min.y + 1;
        if (w <= 0 || h <= 0) throw fail(ErrorKind::Format, path, part, ": empty data window (", w, " x ", h, ")");
        check_image_size(path + part + ": the data window", w, h);
        const exr_attr_chlist_t* chlist = nullptr;
        check(exr_get_channels(c.ctx, p, &chlist), "channels");
        if (!chlist || chlist->num_channels <= 0) throw fail(ErrorKind::Format, path, part, ": no channels");
        if (chlist->num_channels > limits.max_channels)
            throw fail(ErrorKind::Format, path, part, " claims ", chlist->num_channels, " channels; the limit is ",
                       limits.max_channels);
        uint64_t part_samples = 0;
        // A deep part's samples may be anything from none: its sample-count table, a 4-byte
        // count per pixel, is what it must hold at least.
        if (is_deep) part_samples = uint64_t(w) * uint64_t(h) * 4;
        for (int i = 0; i < chlist->num_channels && !is_deep; ++i) {
            const exr_attr_chlist_entry_t& e = chlist->entries[i];
            const int64_t xs = e.x_sampling > 0 ? e.x_sampling : 1, ys = e.y_sampling > 0 ? e.y_sampling : 1;
            const uint64_t bytes = e.pixel_type == EXR_PIXEL_HALF ? 2 : 4;
            // At least this many samples lie in the window (a lower bound, so never too strict).
            part_samples += uint64_t(w / xs) * uint64_t(h / ys) * bytes;
        }
        exr_compression_t comp;
        check(exr_get_compression(c.ctx, p, &comp), "compression");
        int32_t chunks = 0;
        check(exr_get_chunk_count(c.ctx, p, &chunks), "chunk count");
        if (chunks <= 0) throw fail(ErrorKind::Format, path, part, ": the header describes no chunks");
        const bool tiled = storage == EXR_STORAGE_TILED;
        // A chunk starts with its coordinates and size: y + size (8 bytes) for scanlines,
        // tile x, y, level x, y + size (20) for tiles, and a part number (4) in multi-part files.
        // A deep scanline chunk: y, then the packed count table's size, the packed and the
        // unpacked data's sizes (4 + 3 x 8).
        const uint64_t chunk_header = (is_deep ? 28 : tiled ? 20 : 8) + (parts > 1 ? 4 : 0);
        table_bytes += u128(chunks) * 8;
        const uint64_t ratio = max_ratio(comp);
        least_stored += u128(chunks) * chunk_header + (part_samples + ratio - 1) / ratio;
        sample_bytes += part_samples;
        if (ratio > best_ratio) best_ratio = ratio;
        if (p == 0) {
            comp0 = comp;
            probe.width = int(w);
            probe.height = int(h);
            probe.data_min_x = dw.min.x;
            probe.data_min_y = dw.min.y;
            probe.display_min_x = dispw.min.x;
            probe.display_min_y = dispw.min.y;
            probe.display_width = int(int64_t(dispw.max.x) - dispw.min.x + 1);
            probe.display_height = int(int64_t(dispw.max.y) - dispw.min.y + 1);
            probe.channels = chlist->num_channels;
            probe.compression = compression_name(comp);
            probe.deep = is_deep;
            uint64_t unpacked = 0;
            // (A deep chunk's size depends on its sample counts.)
            if (!is_deep) check(exr_get_chunk_unpacked_size(c.ctx, p, &unpacked), "chunk size");
            probe.chunk_unpacked = unpacked;
        }
        if (table_bytes > probe.file_bytes)
            throw fail(ErrorKind::Format, path, part, " claims ", w, " x ", h, " pixels in ", chunks,
                       " chunks, whose offset table alone needs ", uint64_t(table_bytes), " bytes, but the file has ",
                       probe.file_bytes, " (truncated, or a forged header)");
    }
    if (table_bytes + least_stored > probe.file_bytes) {
        const std::string how = parts > 1 ? std::string("its compressions") : compression_name(comp0);
        throw fail(ErrorKind::Format, path, " claims ", probe.width, " x ", probe.height, " pixels (",
                   uint64_t(sample_bytes), " bytes of samples), more than its ", probe.file_bytes,
                   " bytes can hold with ", how, " compression (at most ", best_ratio,
                   ":1, besides each chunk's offset and header): truncated, or a forged header");
    }
    return probe;
}

}  // namespace relit
