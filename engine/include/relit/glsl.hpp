// GLSL compute shaders compiled to SPIR-V at run time: glslang as a library (not a subprocess),
// then the SPIRV-Tools validator (what spirv-val runs), with the options the build uses for the
// built-in kernels (compute/compile_kernel.sh: glslangValidator -V --target-env vulkan1.2).
// Light shaders written by a studio go through here (issue 16, docs/light-shaders.md).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace relit {

// A shader source: its text and the name messages give it (a file path as the user wrote it).
struct GlslSource {
    std::string name;
    std::string text;
};

struct GlslOptions {
    // Files `#include "name"` (GL_GOOGLE_include_directive) resolves to, by name: the relit
    // library a light shader builds on. Nothing is read from disk: a shader can include only
    // these.
    std::map<std::string, std::string> includes;
    // When set: every loop of the module counts its iterations in this Private uint variable
    // (declared by the source, e.g. `uint relit_iterations = 0u;`) and leaves once it reaches
    // loop_limit, so no invocation runs forever; the source can read the variable afterwards to
    // say that it did (relit_shader.glsl). The rewrite is validated with the rest.
    std::string loop_counter;
    uint32_t loop_limit = 0;
};

// The loop rewrite of GlslOptions::loop_counter on a SPIR-V module (exposed for tests). Throws
// Error(Internal) when the module has no such Private uint variable.
std::vector<uint32_t> bound_loops(std::vector<uint32_t> words, const std::string& counter, uint32_t limit);

// Compiles `source` (a compute shader; the entry point is main) to validated SPIR-V 1.5 for
// Vulkan 1.2. Throws Error(Format) whose message is one line per problem, each
// "NAME:LINE: message" with the name of the file it is in (the source's or an include's), when
// glslang refuses the source or the validator the module; Error(Internal) if glslang fails.
// Thread-safe.
std::vector<uint32_t> compile_glsl(const GlslSource& source, const GlslOptions& options);

}  // namespace relit
