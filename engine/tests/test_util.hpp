// Helpers shared by the engine's tests.
#pragma once

#include <atomic>
#include <filesystem>
#include <string>
#include <unistd.h>

namespace relit::test {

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

}  // namespace relit::test
