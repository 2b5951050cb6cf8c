// Writing an OpenEXR file atomically: shared by the cache writer and the image writer.
#pragma once

#include <functional>
#include <string>

#include <ImfFrameBuffer.h>
#include <ImfHeader.h>

namespace relit {

// Writes `header` + `fb` (`height` scanlines) to a temporary file beside `path`, then renames it
// over `path`, so a reader (or a crash) never sees half a file under the final name. Failures
// throw Error(Io) "<path>: cannot write <what>: <reason>" and leave no temporary file behind.
void write_exr_atomically(const std::string& path, const Imf::Header& header, const Imf::FrameBuffer& fb,
                          int height, const char* what);

// The same for any OpenEXR writer (a deep file): `write` writes the whole file at the temporary
// path it is given.
void write_atomically(const std::string& path, const char* what, const std::function<void(const char* tmp)>& write);

}  // namespace relit
