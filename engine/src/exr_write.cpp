#include "exr_write.hpp"

#include <filesystem>
#include <unistd.h>

#include <ImfOutputFile.h>

#include "relit/error.hpp"

namespace relit {

namespace fs = std::filesystem;

void write_exr_atomically(const std::string& path, const Imf::Header& header, const Imf::FrameBuffer& fb,
                          int height, const char* what) {
    const fs::path final_path = path;
    const fs::path tmp = final_path.parent_path() /
                         (".~" + final_path.filename().string() + "." + std::to_string(::getpid()) + ".tmp");
    try {
        Imf::OutputFile out(tmp.c_str(), header);
        out.setFrameBuffer(fb);
        out.writePixels(height);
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

}  // namespace relit
