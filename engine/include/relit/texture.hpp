// Textures for the baker: PNG / JPEG decoding (libspng, libjpeg-turbo's TurboJPEG), mip
// pyramids, and filtered lookups over a sample's texel footprint (docs/textures.md).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace relit {

// Decoded images larger than this on a side, or holding more pixels than kMaxTexturePixels, are
// refused before any pixel is decoded (a header can claim any size; a 16384^2 RGBA image is
// already 1 GiB).
constexpr uint32_t kMaxTextureSide = 16384;
constexpr uint64_t kMaxTexturePixels = uint64_t(1) << 28;

// 8 bits per channel, RGBA, row 0 at the top, as the file stores its values (no colour
// management: glTF says images' colour-space chunks and profiles are ignored).
struct Image8 {
    int width = 0;
    int height = 0;
    std::vector<uint8_t> rgba;
};

// Decodes a PNG (any bit depth and colour type; 16-bit channels reduced to 8 bits by libspng, grey
// spread over R, G, B, missing alpha 255) or a baseline/progressive JPEG, told apart by
// their signatures. Refused with relit::Error (ErrorKind::Format) naming `label` and what is
// wrong: neither format, truncated, corrupt, larger than the limits above. Never reads
// outside [data, data + size).
Image8 decode_image(const uint8_t* data, size_t size, const std::string& label);

// The encoders the tests and benchmarks use to write their own assets.
std::vector<uint8_t> encode_png(const Image8& image);
std::vector<uint8_t> encode_jpeg(const Image8& image, int quality);

// glTF sampler modes.
enum class Wrap { Repeat, Clamp, Mirror };
enum class Filter { Nearest, Linear };

struct Sampler {
    Wrap wrap_s = Wrap::Repeat;
    Wrap wrap_t = Wrap::Repeat;
    Filter mag = Filter::Linear;
    Filter min = Filter::Linear;   // within a level
    bool mipmaps = true;           // minification reads the mip pyramid
    Filter mip = Filter::Linear;   // between levels (trilinear when Linear)
};

// An image made ready for lookups: its values as linear floats (8-bit sRGB decoded when `srgb`;
// the sRGB transfer function, IEC 61966-2-1), and a mip pyramid of box-filtered levels
// computed in linear light (each level stored 8-bit, re-encoded as the image was).
class Texture {
public:
    Texture(const Image8& image, bool srgb, const Sampler& sampler);

    // The filtered value at `uv` (glTF convention: (0, 0) is the top-left corner of texel
    // (0, 0), (1, 1) the bottom-right of the last) for a footprint spanned by the uv vectors
    // `dx` and `dy` (how uv changes across the sample's extent on screen). The level of detail
    // comes from the footprint's minor axis; along its major axis up to 8 lookups are averaged
    // (anisotropic filtering). A zero footprint reads level 0 with the magnification filter.
    glm::vec4 sample(glm::vec2 uv, glm::vec2 dx, glm::vec2 dy) const;

    int width() const { return levels_.front().width; }
    int height() const { return levels_.front().height; }
    int levels() const { return int(levels_.size()); }
    // Texel (x, y) of `level` as linear values (for tests).
    glm::vec4 texel(int level, int x, int y) const;

private:
    struct Level {
        int width = 0, height = 0;
        std::vector<uint8_t> rgba;
    };
    std::vector<Level> levels_;
    bool srgb_ = false;
    Sampler sampler_;

    glm::vec4 lookup(int level, glm::vec2 uv, Filter filter) const;
    glm::vec4 lookup_lod(float lod, glm::vec2 uv) const;
};

// A material's use of a texture: which uv set it reads and the KHR_texture_transform that maps
// those uvs (and their footprint) into the texture.
struct TextureSlot {
    std::shared_ptr<const Texture> texture;
    int texcoord = 0;           // 0 or 1: TEXCOORD_0 / TEXCOORD_1
    glm::mat3 transform{1.0f};  // uv' = transform * (u, v, 1)

    explicit operator bool() const { return texture != nullptr; }
};

// KHR_texture_transform's matrix: translation * rotation * scale, rotation counter-clockwise in
// uv space (the extension's spec: [cos sin; -sin cos]).
glm::mat3 texture_transform(glm::vec2 offset, float rotation, glm::vec2 scale);

// The linear value of an sRGB-encoded 8-bit value, and the 8-bit encoding of a linear value.
float srgb_to_linear(uint8_t v);
uint8_t linear_to_srgb8(float v);

}  // namespace relit
