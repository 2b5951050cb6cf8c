// Cache v2: fragments, stored as an OpenEXR deep scanline image (docs/cache.md, "Version 2").
// Per pixel a list of surfaces front to back, each with every cache channel and its own alpha
// `A`, as renderers (RenderMan, Karma, Arnold) and Nuke store deep samples; relit's own header
// attributes as in version 1, `relit.cache` = 2. OpenEXR exceptions become relit::Error naming
// the file, as in cache.cpp.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numeric>
#include <sstream>
#include <thread>

#include <Imath/half.h>
#include <ImfChannelList.h>
#include <ImfDeepFrameBuffer.h>
#include <ImfDeepScanLineInputFile.h>
#include <ImfDeepScanLineOutputFile.h>
#include <ImfHeader.h>
#include <ImfPartType.h>

#include "relit/cache.hpp"
#include "relit/error.hpp"
#include "relit/exr_probe.hpp"
#include "cache_detail.hpp"
#include "exr_write.hpp"

namespace relit {

uint32_t max_fragments_per_pixel() {
    const char* env = std::getenv("RELIT_MAX_FRAGMENTS_PER_PIXEL");
    if (!env || !*env) return kMaxFragmentsPerPixel;
    char* end = nullptr;
    const unsigned long long v = std::strtoull(env, &end, 10);
    if (*end != '\0' || v == 0 || v > (1u << 20))
        throw fail(ErrorKind::InvalidArgument, "RELIT_MAX_FRAGMENTS_PER_PIXEL=", shown(env),
                   ": expected a whole number from 1 to 1048576");
    return uint32_t(v);
}

Fragments Fragments::blank(const std::vector<uint32_t>& counts) {
    Fragments f;
    f.counts = counts;
    f.first.resize(counts.size());
    uint64_t total = 0;
    for (size_t k = 0; k < counts.size(); ++k) {
        f.first[k] = total;
        total += counts[k];
    }
    for (const ChannelSpec& s : cache_channels()) f.planes.emplace_back(size_t(total), s.fallback);
    f.ids.assign(size_t(total), 0u);
    return f;
}

std::vector<float> Fragments::weights() const {
    const auto& a = planes[size_t(cache_channel_index("A"))];
    std::vector<float> w(a.size(), 0.0f);
    for (size_t k = 0; k < counts.size(); ++k) {
        float transmitted = 1.0f;
        for (uint64_t i = first[k]; i < first[k] + counts[k]; ++i) {
            const float alpha = std::clamp(a[i], 0.0f, 1.0f);
            w[i] = alpha * transmitted;
            transmitted *= 1.0f - alpha;
        }
    }
    return w;
}

void Cache::flatten() {
    const auto& table = cache_channels();
    const size_t n = pixel_count();
    RELIT_CHECK_EQ(fragments.counts.size(), n);
    planes.clear();
    for (const ChannelSpec& s : table) planes.emplace_back(n, s.fallback);
    ids.assign(n, 0u);
    const std::vector<float> w = fragments.weights();
    const size_t A = size_t(cache_channel_index("A"));
    const size_t NX = size_t(cache_channel_index("N.X"));
    for (size_t k = 0; k < n; ++k) {
        const uint64_t begin = fragments.first[k], count = fragments.counts[k];
        if (count == 0) continue;
        if (count == 1) {
            // One surface: its values as they are (no renormalised normal), so that a one-sample
            // fragment cache flattens to exactly the flat cache of the same bake.
            for (size_t c = 0; c < table.size(); ++c) planes[c][k] = fragments.planes[c][begin];
            planes[A][k] = w[begin];
            ids[k] = fragments.ids[begin];
            continue;
        }
        double total = 0.0;
        for (uint64_t i = begin; i < begin + count; ++i) total += w[i];
        if (!(total > 0.0)) continue;
        for (size_t c = 0; c < table.size(); ++c) {
            if (c == A) continue;
            double sum = 0.0;
            for (uint64_t i = begin; i < begin + count; ++i) sum += double(w[i]) * double(fragments.planes[c][i]);
            planes[c][k] = float(sum / total);
        }
        double nx = planes[NX][k], ny = planes[NX + 1][k], nz = planes[NX + 2][k];
        const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
        if (len > 0.0) {
            planes[NX][k] = float(nx / len);
            planes[NX + 1][k] = float(ny / len);
            planes[NX + 2][k] = float(nz / len);
        }
        planes[A][k] = float(std::min(total, 1.0));
        uint64_t best = begin;
        for (uint64_t i = begin + 1; i < begin + count; ++i)
            if (w[i] > w[best]) best = i;
        ids[k] = fragments.ids[best];
    }
    quantize();
}

Fragments fragments_of(const Cache& cache) {
    if (cache.has_fragments()) return cache.fragments;
    const auto& a = cache.plane("A");
    std::vector<uint32_t> counts(cache.pixel_count());
    for (size_t k = 0; k < counts.size(); ++k) counts[k] = a[k] > 0.0f ? 1u : 0u;
    Fragments f = Fragments::blank(counts);
    for (size_t k = 0; k < counts.size(); ++k) {
        if (!counts[k]) continue;
        const uint64_t i = f.first[k];
        for (size_t c = 0; c < f.planes.size(); ++c) f.planes[c][i] = cache.planes[c][k];
        f.ids[i] = cache.ids[k];
    }
    return f;
}

Slots slots_of(const Cache& cache) {
    Slots s;
    s.pixels = cache.pixel_count();
    if (!cache.has_fragments()) {
        s.planes = cache.planes;
        s.ids = cache.ids;
        return s;
    }
    const Fragments& f = cache.fragments;
    const size_t n = s.pixels;
    size_t extra = 0;
    for (uint32_t c : f.counts) extra += c > 1 ? c - 1 : 0;
    if (n + extra > size_t(UINT32_MAX))
        throw fail(ErrorKind::Format, "a cache of ", n, " pixels and ", n + extra,
                   " surfaces to shade is over the 2^32 that slot indices hold");
    const auto& table = cache_channels();
    const size_t A = size_t(cache_channel_index("A"));
    const std::vector<float> w = f.weights();
    s.planes.reserve(table.size());
    for (const ChannelSpec& spec : table) s.planes.emplace_back(n + extra, spec.fallback);
    s.planes[A].assign(n + extra, 0.0f);
    s.ids.assign(n + extra, 0u);
    s.next.assign(extra ? n + extra : 0, 0u);
    auto copy = [&](uint64_t from, size_t to) {
        for (size_t c = 0; c < table.size(); ++c) s.planes[c][to] = c == A ? w[from] : f.planes[c][from];
        s.ids[to] = f.ids[from];
    };
    size_t slot = n;
    for (size_t k = 0; k < n; ++k) {
        const uint64_t begin = f.first[k], count = f.counts[k];
        if (count == 0) continue;
        copy(begin, k);
        size_t previous = k;
        for (uint64_t i = begin + 1; i < begin + count; ++i, ++slot) {
            copy(i, slot);
            s.next[previous] = uint32_t(slot);
            previous = slot;
        }
    }
    return s;
}

namespace detail {

namespace {

constexpr int kStripLines = kDeepStripLines;

// The deep frame buffer wants, per channel, a pointer per pixel to that pixel's first sample.
std::vector<char*> sample_pointers(const Fragments& f, const void* plane, size_t elem) {
    std::vector<char*> ptrs(f.counts.size());
    char* base = (char*)plane;
    for (size_t k = 0; k < ptrs.size(); ++k) ptrs[k] = base + f.first[k] * elem;
    return ptrs;
}

// The data window's sample counts, checked: per pixel against max_fragments_per_pixel(), in all
// against the largest image's pixels, and against what the file's bytes can hold.
struct DeepCounts {
    std::vector<uint32_t> counts;  // data window, row 0 at its top
    uint64_t total = 0;
};

DeepCounts read_counts(Imf::DeepScanLineInputFile& file, const std::string& path) {
    const Imath::Box2i dataw = file.header().dataWindow();
    const int w = dataw.max.x - dataw.min.x + 1, h = dataw.max.y - dataw.min.y + 1;
    DeepCounts d;
    d.counts.assign(size_t(w) * size_t(h), 0u);
    const long origin = long(dataw.min.x) + long(dataw.min.y) * long(w);
    Imf::DeepFrameBuffer fb;
    fb.insertSampleCountSlice(Imf::Slice(Imf::UINT, (char*)(d.counts.data() - origin), sizeof(uint32_t),
                                         sizeof(uint32_t) * size_t(w)));
    file.setFrameBuffer(fb);
    if (!file.isComplete())
        throw fail(ErrorKind::Format, path, ": truncated (the file ends before all pixel data)");
    try {
        file.readPixelSampleCounts(dataw.min.y, dataw.max.y);
    } catch (const std::exception& e) {
        std::string what = e.what();
        if (what.size() > 200) what = what.substr(0, 200) + "...";
        throw fail(ErrorKind::Format, path, ": the sample-count table is truncated or corrupt (", what, ")");
    }
    const uint32_t most = max_fragments_per_pixel();
    size_t over = 0, first_over = 0;
    for (size_t k = 0; k < d.counts.size(); ++k) {
        d.total += d.counts[k];
        if (d.counts[k] > most && over++ == 0) first_over = k;
    }
    if (over)
        throw fail(ErrorKind::Format, path, ": ", over, " pixel", over == 1 ? " has" : "s have", " more than ", most,
                   " fragments (first at x=", long(first_over % size_t(w)) + dataw.min.x - file.header().displayWindow().min.x,
                   ", y=", long(first_over / size_t(w)) + dataw.min.y - file.header().displayWindow().min.y, ", ",
                   d.counts[first_over], " fragments); the limit is ", most, " (RELIT_MAX_FRAGMENTS_PER_PIXEL)");
    const uint64_t max_total = image_limits().max_pixels;
    if (d.total > max_total)
        throw fail(ErrorKind::Format, path, ": holds ", d.total, " fragments; a cache may hold at most ", max_total,
                   " (as many as the largest image has pixels: RELIT_MAX_IMAGE_PIXELS)");
    return d;
}

// Fewest bytes a deep file with `samples` samples of these channels can take: zlib packs at most
// 1032:1 (exr_probe.cpp), RLE 64:1.
uint64_t least_bytes(const Imf::Header& hdr, uint64_t samples) {
    uint64_t per_sample = 0;
    for (auto it = hdr.channels().begin(); it != hdr.channels().end(); ++it)
        per_sample += it.channel().type == Imf::HALF ? 2 : 4;
    const uint64_t ratio = hdr.compression() == Imf::NO_COMPRESSION ? 1 : hdr.compression() == Imf::RLE_COMPRESSION ? 64 : 1032;
    return samples * per_sample / ratio;
}

void check_counts_fit(const Imf::Header& hdr, const DeepCounts& d, const std::string& path, uint64_t file_bytes) {
    const uint64_t least = least_bytes(hdr, d.total);
    if (least > file_bytes)
        throw fail(ErrorKind::Format, path, ": its sample-count table claims ", d.total,
                   " fragments, more than its ", file_bytes, " bytes can hold (at least ", least,
                   " with its compression): truncated, or a forged table");
}

Imf::PixelType exr_type(ChannelType t) {
    return t == ChannelType::Float ? Imf::FLOAT : t == ChannelType::Half ? Imf::HALF : Imf::UINT;
}

}  // namespace

uint64_t count_fragments(const std::string& path, uint64_t file_bytes) {
    try {
        Imf::DeepScanLineInputFile file(path.c_str());
        const DeepCounts d = read_counts(file, path);
        check_counts_fit(file.header(), d, path, file_bytes);
        return d.total;
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        rethrow_exr_error(e, path);
    }
}

void write_fragment_cache(const Cache& cache, const std::string& path) {
    ensure_exr_threads();
    const auto& table = cache_channels();
    const Fragments& f = cache.fragments;
    RELIT_CHECK_EQ(f.counts.size(), cache.pixel_count());
    RELIT_CHECK_EQ(f.first.size(), cache.pixel_count());
    RELIT_CHECK_EQ(f.planes.size(), table.size());
    for (const auto& p : f.planes) RELIT_CHECK_EQ(p.size(), f.total());

    const int w = cache.width, h = cache.height;
    Imf::Header header(w, h);
    header.setType(Imf::DEEPSCANLINE);
    // ZIPS (one line per chunk): OpenEXR 3.1's deep scanlines take none, RLE or ZIPS; lossless.
    header.compression() = Imf::ZIPS_COMPRESSION;
    CacheHeader attrs = cache.header;
    attrs.version = kFragmentCacheVersion;
    write_attributes(header, attrs);

    Imf::DeepFrameBuffer fb;
    fb.insertSampleCountSlice(Imf::Slice(Imf::UINT, (char*)f.counts.data(), sizeof(uint32_t), sizeof(uint32_t) * size_t(w)));
    std::vector<std::vector<half>> halves;
    halves.reserve(table.size());
    std::vector<std::vector<char*>> pointers;
    pointers.reserve(table.size() + 1);
    auto insert = [&](const char* name, Imf::PixelType type, const void* plane, size_t elem) {
        header.channels().insert(name, Imf::Channel(type));
        const auto& ptrs = pointers.emplace_back(sample_pointers(f, plane, elem));
        fb.insert(name, Imf::DeepSlice(type, (char*)ptrs.data(), sizeof(char*), sizeof(char*) * size_t(w), elem));
    };
    for (size_t i = 0; i < table.size(); ++i) {
        if (table[i].type == ChannelType::Float) {
            insert(table[i].name, Imf::FLOAT, f.planes[i].data(), sizeof(float));
        } else {
            auto& hp = halves.emplace_back(f.total());
            for (size_t k = 0; k < hp.size(); ++k) hp[k] = half(f.planes[i][k]);
            insert(table[i].name, Imf::HALF, hp.data(), sizeof(half));
        }
    }
    insert(kIdChannel, Imf::UINT, f.ids.data(), sizeof(uint32_t));

    write_atomically(path, "cache", [&](const char* tmp) {
        Imf::DeepScanLineOutputFile out(tmp, header);
        out.setFrameBuffer(fb);
        out.writePixels(h);
    });
}

Cache read_fragment_cache(const std::string& path, const ChannelMapping* mapping, uint64_t file_bytes) {
    ensure_exr_threads();
    try {
        Imf::DeepScanLineInputFile file(path.c_str());
        const Imf::Header& hdr = file.header();
        Cache cache;
        cache.header.version = read_version(hdr, path, mapping, kFragmentCacheVersion);
        read_layout(hdr, path, cache);
        const Imath::Box2i dispw = hdr.displayWindow();
        const Imath::Box2i dataw = hdr.dataWindow();
        const auto& table = cache_channels();
        const Imf::ChannelList& channels = hdr.channels();
        // A native cache has exactly the types relit writes: another type means another writer
        // that took relit's names (and values that would not round-trip).
        if (!mapping) {
            for (const ChannelSpec& s : table)
                if (const Imf::Channel* ch = channels.findChannel(s.name); ch && ch->type != exr_type(s.type))
                    throw fail(ErrorKind::Format, path, ": channel ", s.name, " is ", type_name(ch->type), "; a relit cache stores it as ",
                               type_name(exr_type(s.type)));
            if (const Imf::Channel* ch = channels.findChannel(kIdChannel); ch && ch->type != Imf::UINT)
                throw fail(ErrorKind::Format, path, ": channel ", kIdChannel, " is ", type_name(ch->type),
                           "; a relit cache stores it as uint");
        }

        const DeepCounts d = read_counts(file, path);
        check_counts_fit(hdr, d, path, file_bytes);

        // Counts over the display window: pixels outside the data window have no fragments.
        const int dw = dataw.max.x - dataw.min.x + 1, dh = dataw.max.y - dataw.min.y + 1;
        std::vector<uint32_t> counts(cache.pixel_count(), 0u);
        for (int y = 0; y < dh; ++y)
            for (int x = 0; x < dw; ++x)
                counts[size_t(y + dataw.min.y - dispw.min.y) * size_t(cache.width) + size_t(x + dataw.min.x - dispw.min.x)] =
                    d.counts[size_t(y) * size_t(dw) + size_t(x)];
        Fragments& f = cache.fragments;
        f = Fragments::blank(counts);

        // Where each data-window pixel's first fragment goes.
        std::vector<uint64_t> data_first(d.counts.size());
        for (int y = 0; y < dh; ++y)
            for (int x = 0; x < dw; ++x)
                data_first[size_t(y) * size_t(dw) + size_t(x)] =
                    f.first[size_t(y + dataw.min.y - dispw.min.y) * size_t(cache.width) + size_t(x + dataw.min.x - dispw.min.x)];
        struct Binding {
            std::string file_channel;
            void* plane;
            Imf::PixelType type;
            size_t elem;
        };
        std::vector<Binding> bindings;
        const ChannelResolver resolver(channels, mapping);
        const bool have_z = bind_channels(resolver, path, f.planes, f.ids, cache.source,
                                          [&](const std::string& file_channel, void* plane, Imf::PixelType type, size_t elem) {
                                              bindings.push_back({file_channel, plane, type, elem});
                                          });

        // In strips of kStripLines: OpenEXR's deep frame buffer takes a pointer per pixel and
        // channel (192 bytes a pixel for a whole cache), so only a strip's are ever held.
        std::vector<uint32_t> strip_counts;
        std::vector<std::vector<char*>> pointers(bindings.size());
        for (int y0 = dataw.min.y; y0 <= dataw.max.y; y0 += kStripLines) {
            const int y1 = std::min(dataw.max.y, y0 + kStripLines - 1);
            const size_t row0 = size_t(y0 - dataw.min.y), pixels = size_t(y1 - y0 + 1) * size_t(dw);
            // Slices address file pixel (x, y) at base + x + y * dw: the strip's first pixel is
            // file pixel (dataw.min.x, y0).
            const long origin = long(dataw.min.x) + long(y0) * long(dw);
            strip_counts.assign(pixels, 0u);
            Imf::DeepFrameBuffer fb;
            fb.insertSampleCountSlice(Imf::Slice(Imf::UINT, (char*)(strip_counts.data() - origin), sizeof(uint32_t),
                                                 sizeof(uint32_t) * size_t(dw)));
            for (size_t b = 0; b < bindings.size(); ++b) {
                auto& ptrs = pointers[b];
                ptrs.resize(pixels);
                for (size_t k = 0; k < pixels; ++k)
                    ptrs[k] = (char*)bindings[b].plane + data_first[row0 * size_t(dw) + k] * bindings[b].elem;
                fb.insert(bindings[b].file_channel, Imf::DeepSlice(bindings[b].type, (char*)(ptrs.data() - origin), sizeof(char*),
                                                                   sizeof(char*) * size_t(dw), bindings[b].elem));
            }
            // The counts again, into this frame buffer (OpenEXR reads samples only after the
            // counts of the frame buffer it reads into); they must be the ones checked above.
            file.setFrameBuffer(fb);
            file.readPixelSampleCounts(y0, y1);
            if (!std::equal(strip_counts.begin(), strip_counts.end(), d.counts.begin() + long(row0 * size_t(dw))))
                throw fail(ErrorKind::Format, path, ": the sample counts changed while it was read");
            file.readPixels(y0, y1);
        }

        read_camera(hdr, path, mapping, cache.header);
        const CacheHeader& h = cache.header;
        if (mapping) fix_mapped_geometry(f.planes, h, have_z);
        check_finite(f.planes, path, cache.width, "P", {"P.X", "P.Y", "P.Z"}, &f.first);
        check_finite(f.planes, path, cache.width, "N", {"N.X", "N.Y", "N.Z"}, &f.first);
        check_finite(f.planes, path, cache.width, "Z", {"Z"}, &f.first);
        sort_fragments(f);
        if (mapping) cache.quantize();
        cache.flatten();
        return cache;
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        rethrow_exr_error(e, path);
    }
}

}  // namespace detail

void sort_fragments(Fragments& f) {
    const size_t Z = size_t(cache_channel_index("Z"));
    std::vector<uint32_t> order;
    std::vector<float> tmp;
    std::vector<uint32_t> tmp_ids;
    for (size_t k = 0; k < f.counts.size(); ++k) {
        const uint64_t begin = f.first[k], count = f.counts[k];
        if (count < 2) continue;
        const float* z = f.planes[Z].data() + begin;
        if (std::is_sorted(z, z + count)) continue;
        order.resize(count);
        std::iota(order.begin(), order.end(), 0u);
        std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return z[a] < z[b]; });
        for (auto& plane : f.planes) {
            tmp.assign(plane.begin() + long(begin), plane.begin() + long(begin + count));
            for (uint64_t i = 0; i < count; ++i) plane[begin + i] = tmp[order[i]];
        }
        tmp_ids.assign(f.ids.begin() + long(begin), f.ids.begin() + long(begin + count));
        for (uint64_t i = 0; i < count; ++i) f.ids[begin + i] = tmp_ids[order[i]];
    }
}

std::string describe_fragments(const Cache& cache) {
    std::ostringstream os;
    if (!cache.has_fragments()) {
        os << "fragments: one surface per covered pixel (flat cache)\n";
        return os.str();
    }
    const Fragments& f = cache.fragments;
    size_t covered = 0;
    uint32_t most = 0;
    std::vector<size_t> histogram(9, 0);  // 0, 1, ..., 7, 8 and more
    for (uint32_t c : f.counts) {
        covered += c > 0;
        most = std::max(most, c);
        ++histogram[std::min<size_t>(c, 8)];
    }
    os << "fragments: " << f.total() << " in all; per covered pixel mean "
       << (covered ? double(f.total()) / double(covered) : 0.0) << ", max " << most << "\n";
    os << "fragments per pixel:";
    for (size_t c = 0; c < histogram.size(); ++c)
        os << " " << c << (c == 8 ? "+" : "") << ":" << histogram[c];
    os << "\n";
    return os.str();
}

}  // namespace relit
