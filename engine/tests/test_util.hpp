// Helpers shared by the engine's tests.
#pragma once

#include <atomic>
#include <cmath>
#include <filesystem>
#include <initializer_list>
#include <string>
#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <glm/glm.hpp>

#include "relit/error.hpp"
#include "relit/scene.hpp"

namespace relit::test {

// Expects `body` to throw relit::Error of `kind` whose message contains every piece.
template <typename F>
void expect_error(F&& body, ErrorKind kind, std::initializer_list<std::string> pieces) {
    try {
        body();
        ADD_FAILURE() << "no error thrown";
    } catch (const relit::Error& e) {
        EXPECT_EQ(int(e.kind()), int(kind)) << e.what();
        for (const auto& piece : pieces) EXPECT_THAT(e.what(), testing::HasSubstr(piece));
    }
}

// A fresh directory under the system temp dir, removed at scope exit. Unique per process and
// call, so parallel ctest runs never collide.
class TempDir {
public:
    TempDir() {
        static std::atomic<int> counter{0};
        path_ = std::filesystem::temp_directory_path() /
                ("relit-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
        std::filesystem::create_directories(path_);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path_, ec);
    }
    std::string file(const std::string& name) const { return (path_ / name).string(); }
    const std::filesystem::path& path() const { return path_; }

private:
    std::filesystem::path path_;
};

// A UV sphere whose vertices lie exactly on the sphere, with exact vertex normals and uvs:
// seg segments around, rings from pole to pole (chords sag at most r (1 - cos(pi / seg))).
inline Mesh sphere(glm::vec3 c, float r, int seg, int rings) {
    constexpr float kPi = 3.14159265358979f;
    Mesh m;
    m.name = "sphere";
    for (int j = 0; j <= rings; ++j) {
        const float th = kPi * float(j) / float(rings);
        for (int i = 0; i <= seg; ++i) {
            const float ph = 2.0f * kPi * float(i) / float(seg);
            const glm::vec3 n(std::sin(th) * std::cos(ph), std::cos(th), -std::sin(th) * std::sin(ph));
            m.positions.push_back(c + r * n);
            m.normals.push_back(n);
            m.uvs.emplace_back(float(i) / float(seg), float(j) / float(rings));
        }
    }
    for (int j = 0; j < rings; ++j)
        for (int i = 0; i < seg; ++i) {
            const uint32_t a = uint32_t(j * (seg + 1) + i), b = a + 1, d = a + uint32_t(seg + 1), e = d + 1;
            m.indices.insert(m.indices.end(), {a, d, b, b, d, e});
        }
    return m;
}

// A horizontal quad at height y over [lo.x, hi.x] x [lo.z, hi.z], facing +y.
inline Mesh quad(glm::vec3 lo, glm::vec3 hi, float y, uint32_t material) {
    Mesh m;
    m.name = "quad";
    m.positions = {{lo.x, y, lo.z}, {hi.x, y, lo.z}, {hi.x, y, hi.z}, {lo.x, y, hi.z}};
    m.indices = {0, 2, 1, 0, 3, 2};
    m.material = material;
    return m;
}

}  // namespace relit::test
