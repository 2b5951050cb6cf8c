#include "exr_write.hpp"

#include <filesystem>
#include <unistd.h>

#include <ImfOutputFile.h>

#include "relit/error.hpp"

namespace relit {

namespace fs = std::filesystem;

void write_atomically(const std::string& path, const char* what, const std::function<void(const char* tmp)>& write) {
    const fs::path final_path = path;
    const fs::path tmp = final_path.parent_path() /
                         (".~" + final_path.filename().string() + "." + std::to_string(::getpid()) + ".tmp");
    try {
        write(tmp.c_str());
    } catch (const std::exception& e) {
        std::error_code ec;
        fs::remove(tmp, ec);
        throw fail(ErrorKind::Io, path, ": cannot write ", what, ": ", e.what());
    }
    std::error_code ec;
    fs::rename(tmp, final_path, ec);
    if (ec) {
        fs::remove(tmp, ec);
        throw fail(ErrorKind::Io, path, ": cannot write ", what, ": ", ec.message());
    }
}

void write_exr_atomically(const std::string& path, const Imf::Header& header, const Imf::FrameBuffer& fb,
                          int height, const char* what) {
    write_atomically(path, what, [&](const char* tmp) {
        Imf::OutputFile out(tmp, header);
        out.setFrameBuffer(fb);
        out.writePixels(height);
    });
}

}  // namespace relit
