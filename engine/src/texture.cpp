#include "relit/texture.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include <spng.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <turbojpeg.h>

#include "relit/error.hpp"

namespace relit {

namespace {

const std::array<float, 256>& srgb_table() {
    static const std::array<float, 256> table = [] {
        std::array<float, 256> t{};
        for (int i = 0; i < 256; ++i) {
            const double c = i / 255.0;
            t[size_t(i)] = float(c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4));
        }
        return t;
    }();
    return table;
}

bool is_png(const uint8_t* data, size_t size) {
    static const uint8_t sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    return size >= 8 && std::memcmp(data, sig, 8) == 0;
}

bool is_jpeg(const uint8_t* data, size_t size) { return size >= 3 && data[0] == 0xFF && data[1] == 0xD8 && data[2] == 0xFF; }

void check_size(uint64_t w, uint64_t h, const std::string& label, const char* format) {
    if (w == 0 || h == 0) throw fail(ErrorKind::Format, label, ": ", format, " image of size ", w, "x", h, " is empty");
    if (w > kMaxTextureSide || h > kMaxTextureSide || w * h > kMaxTexturePixels)
        throw fail(ErrorKind::Format, label, ": ", format, " image of ", w, "x", h, " is larger than relit accepts (",
                   kMaxTextureSide, " on a side, ", kMaxTexturePixels, " pixels)");
}

Image8 decode_png(const uint8_t* data, size_t size, const std::string& label) {
    std::unique_ptr<spng_ctx, void (*)(spng_ctx*)> ctx(spng_ctx_new(0), spng_ctx_free);
    if (!ctx) throw fail(ErrorKind::Io, label, ": out of memory for the PNG decoder");
    // Ancillary chunks (text, ICC profiles) are skipped past a few MiB each: they are not used.
    spng_set_chunk_limits(ctx.get(), size_t(4) << 20, size_t(16) << 20);
    spng_set_png_buffer(ctx.get(), data, size);
    auto check = [&](int r, const char* what) {
        if (r != 0) throw fail(ErrorKind::Format, label, ": not a readable PNG image (", what, ": ", spng_strerror(r), ")");
    };
    spng_ihdr ihdr{};
    check(spng_get_ihdr(ctx.get(), &ihdr), "header");
    // Checked before any pixel is decoded (the header alone can claim any size).
    check_size(ihdr.width, ihdr.height, label, "PNG");
    size_t bytes = 0;
    check(spng_decoded_image_size(ctx.get(), SPNG_FMT_RGBA8, &bytes), "size");
    Image8 out;
    out.width = int(ihdr.width);
    out.height = int(ihdr.height);
    if (bytes != size_t(out.width) * size_t(out.height) * 4)
        throw fail(ErrorKind::Format, label, ": PNG decoder reports ", bytes, " bytes for ", out.width, "x", out.height);
    out.rgba.resize(bytes);
    check(spng_decode_image(ctx.get(), out.rgba.data(), bytes, SPNG_FMT_RGBA8, SPNG_DECODE_TRNS), "pixels");
    return out;
}

Image8 decode_jpeg(const uint8_t* data, size_t size, const std::string& label) {
    std::unique_ptr<void, int (*)(tjhandle)> tj(tjInitDecompress(), tjDestroy);
    if (!tj) throw fail(ErrorKind::Io, label, ": cannot start the JPEG decoder");
    int w = 0, h = 0, subsamp = 0, colorspace = 0;
    if (tjDecompressHeader3(tj.get(), data, static_cast<unsigned long>(size), &w, &h, &subsamp, &colorspace) != 0)
        throw fail(ErrorKind::Format, label, ": not a readable JPEG image (", tjGetErrorStr2(tj.get()), ")");
    check_size(uint64_t(std::max(w, 0)), uint64_t(std::max(h, 0)), label, "JPEG");
    Image8 out;
    out.width = w;
    out.height = h;
    out.rgba.resize(size_t(w) * size_t(h) * 4);
    // A warning (a truncated file, a corrupt segment) stops the decode: the image would be
    // partly grey. LIMITSCANS refuses progressive files with absurd scan counts.
    const int flags = TJFLAG_STOPONWARNING | TJFLAG_LIMITSCANS | TJFLAG_ACCURATEDCT;
    if (tjDecompress2(tj.get(), data, static_cast<unsigned long>(size), out.rgba.data(), w, 0, h, TJPF_RGBA, flags) != 0)
        throw fail(ErrorKind::Format, label, ": not a readable JPEG image (", tjGetErrorStr2(tj.get()), ")");
    return out;
}

// Wraps texel index i into [0, n).
int wrap_index(int i, int n, Wrap mode) {
    switch (mode) {
        case Wrap::Clamp: return std::clamp(i, 0, n - 1);
        case Wrap::Mirror: {
            const int m = ((i % (2 * n)) + 2 * n) % (2 * n);
            return m < n ? m : 2 * n - 1 - m;
        }
        case Wrap::Repeat: break;
    }
    return ((i % n) + n) % n;
}

// A texture coordinate brought into a bounded range that wraps to the same texels, so that
// the texel index fits an int whatever the input (NaN reads as 0).
float bound_coordinate(float u, Wrap mode) {
    if (!std::isfinite(u)) return 0.0f;
    switch (mode) {
        case Wrap::Clamp: return std::clamp(u, -1.0f, 2.0f);
        case Wrap::Mirror: return u - 2.0f * std::floor(0.5f * u);  // [0, 2): the mirror period
        case Wrap::Repeat: break;
    }
    return u - std::floor(u);
}

}  // namespace

float srgb_to_linear(uint8_t v) { return srgb_table()[v]; }

uint8_t linear_to_srgb8(float v) {
    // Code k is the nearest 8-bit sRGB encoding of v when v lies between the linear values of
    // the encodings (k - 0.5) / 255 and (k + 0.5) / 255: 255 comparisons' worth of table,
    // searched in 8 steps instead of a pow per value (mip levels convert millions of them).
    static const std::array<float, 255> edges = [] {
        std::array<float, 255> e{};
        for (int k = 0; k < 255; ++k) {
            const double c = (k + 0.5) / 255.0;
            e[size_t(k)] = float(c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4));
        }
        return e;
    }();
    if (!(v > 0.0f)) return 0;  // NaN too
    return uint8_t(std::upper_bound(edges.begin(), edges.end(), v) - edges.begin());
}

Image8 decode_image(const uint8_t* data, size_t size, const std::string& label) {
    if (is_png(data, size)) return decode_png(data, size, label);
    if (is_jpeg(data, size)) return decode_jpeg(data, size, label);
    throw fail(ErrorKind::Format, label, ": not a PNG or JPEG image (", size < 8 ? "too short for a signature" : "unknown signature",
               ")");
}

std::vector<uint8_t> encode_png(const Image8& image) {
    std::unique_ptr<spng_ctx, void (*)(spng_ctx*)> ctx(spng_ctx_new(SPNG_CTX_ENCODER), spng_ctx_free);
    if (!ctx) throw fail(ErrorKind::Io, "PNG encoder: out of memory");
    spng_set_option(ctx.get(), SPNG_ENCODE_TO_BUFFER, 1);
    spng_ihdr ihdr{};
    ihdr.width = uint32_t(image.width);
    ihdr.height = uint32_t(image.height);
    ihdr.bit_depth = 8;
    ihdr.color_type = SPNG_COLOR_TYPE_TRUECOLOR_ALPHA;
    int r = spng_set_ihdr(ctx.get(), &ihdr);
    if (r == 0)
        r = spng_encode_image(ctx.get(), image.rgba.data(), image.rgba.size(), SPNG_FMT_PNG, SPNG_ENCODE_FINALIZE);
    if (r != 0) throw fail(ErrorKind::InvalidArgument, "PNG encoder: ", spng_strerror(r));
    size_t len = 0;
    void* buf = spng_get_png_buffer(ctx.get(), &len, &r);
    if (!buf) throw fail(ErrorKind::InvalidArgument, "PNG encoder: ", spng_strerror(r));
    std::vector<uint8_t> out(static_cast<uint8_t*>(buf), static_cast<uint8_t*>(buf) + len);
    std::free(buf);
    return out;
}

std::vector<uint8_t> encode_jpeg(const Image8& image, int quality) {
    std::unique_ptr<void, int (*)(tjhandle)> tj(tjInitCompress(), tjDestroy);
    if (!tj) throw fail(ErrorKind::Io, "JPEG encoder: cannot start");
    unsigned char* buf = nullptr;
    unsigned long len = 0;
    if (tjCompress2(tj.get(), image.rgba.data(), image.width, 0, image.height, TJPF_RGBA, &buf, &len, TJSAMP_444, quality,
                    TJFLAG_ACCURATEDCT) != 0)
        throw fail(ErrorKind::InvalidArgument, "JPEG encoder: ", tjGetErrorStr2(tj.get()));
    std::vector<uint8_t> out(buf, buf + len);
    tjFree(buf);
    return out;
}

glm::mat3 texture_transform(glm::vec2 offset, float rotation, glm::vec2 scale) {
    const float c = std::cos(rotation), s = std::sin(rotation);
    // GLM is column-major: m[column][row]. Rows of T * R * S: (c sx, s sy, ox), (-s sx, c sy, oy).
    glm::mat3 m(1.0f);
    m[0][0] = c * scale.x;
    m[0][1] = -s * scale.x;
    m[1][0] = s * scale.y;
    m[1][1] = c * scale.y;
    m[2][0] = offset.x;
    m[2][1] = offset.y;
    return m;
}

Texture::Texture(const Image8& image, bool srgb, const Sampler& sampler) : srgb_(srgb), sampler_(sampler) {
    if (image.width <= 0 || image.height <= 0 || image.rgba.size() != size_t(image.width) * size_t(image.height) * 4)
        throw fail(ErrorKind::InvalidArgument, "texture: image of ", image.width, "x", image.height, " holds ",
                   image.rgba.size(), " bytes");
    levels_.push_back({image.width, image.height, image.rgba});
    if (!sampler.mipmaps) return;
    // Each level box-filters the one above in linear light (2 or 3 source texels per axis when a
    // size is odd, so every texel counts once), kept as float between levels.
    // The first level reads the 8-bit image through the decoding table; later ones the float
    // level before them.
    const auto& table = srgb_table();
    std::array<float, 256> linear{};
    for (int i = 0; i < 256; ++i) linear[size_t(i)] = float(i) / 255.0f;
    std::vector<float> cur;
    int w = image.width, h = image.height;
    while (w > 1 || h > 1) {
        const int nw = std::max(1, w / 2), nh = std::max(1, h / 2);
        std::vector<float> next(size_t(nw) * size_t(nh) * 4);
        Level level{nw, nh, std::vector<uint8_t>(next.size())};
        auto box = [&](int x, int y) {
            const int x0 = int(int64_t(x) * w / nw), x1 = int(int64_t(x + 1) * w / nw);
            const int y0 = int(int64_t(y) * h / nh), y1 = int(int64_t(y + 1) * h / nh);
            float sum[4] = {0, 0, 0, 0};
            for (int sy = y0; sy < y1; ++sy)
                for (int sx = x0; sx < x1; ++sx) {
                    const size_t at = (size_t(sy) * size_t(w) + size_t(sx)) * 4;
                    if (cur.empty()) {
                        const uint8_t* p = &image.rgba[at];
                        const auto& rgb = srgb ? table : linear;
                        sum[0] += rgb[p[0]];
                        sum[1] += rgb[p[1]];
                        sum[2] += rgb[p[2]];
                        sum[3] += linear[p[3]];
                    } else {
                        for (int c = 0; c < 4; ++c) sum[c] += cur[at + size_t(c)];
                    }
                }
            const float inv = 1.0f / float((x1 - x0) * (y1 - y0));
            for (int c = 0; c < 4; ++c) {
                const size_t k = (size_t(y) * size_t(nw) + size_t(x)) * 4 + size_t(c);
                next[k] = sum[c] * inv;
                level.rgba[k] = (srgb && c != 3) ? linear_to_srgb8(next[k])
                                                 : uint8_t(std::lround(std::clamp(next[k], 0.0f, 1.0f) * 255.0f));
            }
        };
        tbb::parallel_for(tbb::blocked_range<int>(0, nh, 16), [&](const tbb::blocked_range<int>& rows) {
            for (int y = rows.begin(); y < rows.end(); ++y)
                for (int x = 0; x < nw; ++x) box(x, y);
        });
        levels_.push_back(std::move(level));
        cur = std::move(next);
        w = nw;
        h = nh;
    }
}

glm::vec4 Texture::texel(int level, int x, int y) const {
    const Level& l = levels_[size_t(std::clamp(level, 0, int(levels_.size()) - 1))];
    const uint8_t* p = &l.rgba[(size_t(y) * size_t(l.width) + size_t(x)) * 4];
    if (srgb_) {
        const auto& t = srgb_table();
        return {t[p[0]], t[p[1]], t[p[2]], float(p[3]) / 255.0f};
    }
    return glm::vec4(p[0], p[1], p[2], p[3]) / 255.0f;
}

glm::vec4 Texture::lookup(int level, glm::vec2 uv, Filter filter) const {
    const Level& l = levels_[size_t(level)];
    const float u = bound_coordinate(uv.x, sampler_.wrap_s) * float(l.width);
    const float v = bound_coordinate(uv.y, sampler_.wrap_t) * float(l.height);
    if (filter == Filter::Nearest)
        return texel(level, wrap_index(int(std::floor(u)), l.width, sampler_.wrap_s),
                     wrap_index(int(std::floor(v)), l.height, sampler_.wrap_t));
    // Bilinear between the four texel centres around (u, v).
    const float x = u - 0.5f, y = v - 0.5f;
    const float fx0 = std::floor(x), fy0 = std::floor(y);
    const float tx = x - fx0, ty = y - fy0;
    const int x0 = int(fx0), y0 = int(fy0);
    const int xa = wrap_index(x0, l.width, sampler_.wrap_s), xb = wrap_index(x0 + 1, l.width, sampler_.wrap_s);
    const int ya = wrap_index(y0, l.height, sampler_.wrap_t), yb = wrap_index(y0 + 1, l.height, sampler_.wrap_t);
    const glm::vec4 top = glm::mix(texel(level, xa, ya), texel(level, xb, ya), tx);
    const glm::vec4 bottom = glm::mix(texel(level, xa, yb), texel(level, xb, yb), tx);
    return glm::mix(top, bottom, ty);
}

glm::vec4 Texture::lookup_lod(float lod, glm::vec2 uv) const {
    if (lod <= 0.0f) return lookup(0, uv, sampler_.mag);
    if (levels_.size() == 1) return lookup(0, uv, sampler_.min);
    const float top = float(levels_.size() - 1);
    lod = std::min(lod, top);
    if (sampler_.mip == Filter::Nearest) return lookup(int(std::lround(lod)), uv, sampler_.min);
    const int l0 = int(std::floor(lod));
    const float t = lod - float(l0);
    const glm::vec4 a = lookup(l0, uv, sampler_.min);
    if (t <= 0.0f || l0 + 1 >= int(levels_.size())) return a;
    return glm::mix(a, lookup(l0 + 1, uv, sampler_.min), t);
}

glm::vec4 Texture::sample(glm::vec2 uv, glm::vec2 dx, glm::vec2 dy) const {
    const glm::vec2 size{float(width()), float(height())};
    const float lx = glm::length(dx * size), ly = glm::length(dy * size);
    const float longer = std::max(lx, ly), shorter = std::min(lx, ly);
    if (!(longer > 0.0f) || !std::isfinite(longer)) return lookup_lod(-1.0f, uv);
    // Lookups along the major axis, each over a footprint as long as the shorter axis (or as
    // long as 1/8 of the longer one when the footprint is thinner than that).
    // A ratio within 0.1% above a whole number takes that number: the differentials come from
    // ray hits, and a square quad facing the camera measured ratios up to 1 + 2e-5 on one
    // machine and exactly 1 on another (the same commit; Embree picks its code by CPU), so a
    // square footprint must not become two taps by a rounding (GltfTexture.MipmappedMinification
    // saw 12 aliased pixels turn grey).
    constexpr int kMostTaps = 8;
    constexpr float kTapSlack = 1e-3f;
    const int taps = std::clamp(int(std::ceil(longer / std::max(shorter, 1e-12f) - kTapSlack)), 1, kMostTaps);
    const float lod = std::log2(std::max(longer / float(taps), shorter));
    if (taps == 1) return lookup_lod(lod, uv);
    const glm::vec2 axis = lx >= ly ? dx : dy;
    glm::vec4 sum(0.0f);
    for (int k = 0; k < taps; ++k) sum += lookup_lod(lod, uv + axis * ((float(k) + 0.5f) / float(taps) - 0.5f));
    return sum / float(taps);
}

}  // namespace relit
