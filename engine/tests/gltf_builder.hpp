// Writing glTF files in tests: one binary buffer and the JSON describing it, saved as .gltf
// (buffer embedded as a data: URI) or .glb. Shared by the loader, texture and bake tests.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace relit::test::gltf {

using json = nlohmann::json;
namespace fs = std::filesystem;

constexpr int kByte = 5120;
constexpr int kUnsignedByte = 5121;
constexpr int kShort = 5122;
constexpr int kUnsignedShort = 5123;
constexpr int kUnsignedInt = 5125;
constexpr int kFloat = 5126;


inline std::string base64(const std::vector<uint8_t>& data) {
    static const char* abc = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    size_t i = 0;
    for (; i + 2 < data.size(); i += 3) {
        const uint32_t v = (data[i] << 16) | (data[i + 1] << 8) | data[i + 2];
        out += abc[(v >> 18) & 63], out += abc[(v >> 12) & 63], out += abc[(v >> 6) & 63], out += abc[v & 63];
    }
    if (i + 1 == data.size()) {
        const uint32_t v = data[i] << 16;
        out += abc[(v >> 18) & 63], out += abc[(v >> 12) & 63], out += "==";
    } else if (i + 2 == data.size()) {
        const uint32_t v = (data[i] << 16) | (data[i + 1] << 8);
        out += abc[(v >> 18) & 63], out += abc[(v >> 12) & 63], out += abc[(v >> 6) & 63], out += '=';
    }
    return out;
}

inline void write_bytes(const fs::path& p, const std::vector<uint8_t>& bytes) {
    std::ofstream out(p, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    ASSERT_TRUE(out.good()) << p;
}

inline void write_text(const fs::path& p, const std::string& text) {
    std::ofstream out(p, std::ios::binary);
    out << text;
    ASSERT_TRUE(out.good()) << p;
}

inline void put_u32(std::vector<uint8_t>& out, uint32_t v) {
    for (int k = 0; k < 4; ++k) out.push_back(static_cast<uint8_t>(v >> (8 * k)));
}

// Accumulates one binary buffer and the JSON that describes it.
struct Builder {
    std::vector<uint8_t> bin;
    json doc = {{"asset", {{"version", "2.0"}}}, {"bufferViews", json::array()}, {"accessors", json::array()}};

    int add_view(const void* data, size_t bytes, int stride = 0) {
        while (bin.size() % 4) bin.push_back(0);
        const size_t offset = bin.size();
        bin.insert(bin.end(), static_cast<const uint8_t*>(data), static_cast<const uint8_t*>(data) + bytes);
        json v = {{"buffer", 0}, {"byteOffset", offset}, {"byteLength", bytes}};
        if (stride) v["byteStride"] = stride;
        doc["bufferViews"].push_back(v);
        return static_cast<int>(doc["bufferViews"].size() - 1);
    }
    int add_accessor(int view, int component_type, size_t count, const char* type, size_t offset = 0, bool normalized = false) {
        json a = {{"bufferView", view}, {"componentType", component_type}, {"count", count}, {"type", type}};
        if (offset) a["byteOffset"] = offset;
        if (normalized) a["normalized"] = true;
        doc["accessors"].push_back(a);
        return static_cast<int>(doc["accessors"].size() - 1);
    }
    int vec3(const std::vector<glm::vec3>& v) {
        return add_accessor(add_view(v.data(), v.size() * sizeof(glm::vec3)), kFloat, v.size(), "VEC3");
    }
    int vec2(const std::vector<glm::vec2>& v) {
        return add_accessor(add_view(v.data(), v.size() * sizeof(glm::vec2)), kFloat, v.size(), "VEC2");
    }
    template <typename T>
    int scalars(const std::vector<T>& v, int component_type) {
        return add_accessor(add_view(v.data(), v.size() * sizeof(T)), component_type, v.size(), "SCALAR");
    }

    // The JSON with buffer 0 set to `buffer`.
    json with_buffer(json buffer) const {
        json d = doc;
        buffer["byteLength"] = bin.size();
        d["buffers"] = json::array({buffer});
        return d;
    }
    std::string gltf_embedded() const {
        return with_buffer({{"uri", "data:application/octet-stream;base64," + base64(bin)}}).dump(1);
    }
    std::vector<uint8_t> glb() const {
        std::string js = with_buffer(json::object()).dump();
        while (js.size() % 4) js += ' ';
        std::vector<uint8_t> b = bin;
        while (b.size() % 4) b.push_back(0);
        std::vector<uint8_t> out;
        put_u32(out, 0x46546C67);  // "glTF"
        put_u32(out, 2);
        put_u32(out, static_cast<uint32_t>(12 + 8 + js.size() + 8 + b.size()));
        put_u32(out, static_cast<uint32_t>(js.size()));
        put_u32(out, 0x4E4F534A);  // "JSON"
        out.insert(out.end(), js.begin(), js.end());
        put_u32(out, static_cast<uint32_t>(b.size()));
        put_u32(out, 0x004E4942);  // "BIN\0"
        out.insert(out.end(), b.begin(), b.end());
        return out;
    }
};

}  // namespace relit::test::gltf
