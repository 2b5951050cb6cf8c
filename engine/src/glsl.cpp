// Run-time GLSL -> SPIR-V: glslang's C++ API with the options glslangValidator -V
// --target-env vulkan1.2 uses (so a built-in kernel compiled here gives the SPIR-V the build
// gives), then SPIRV-Tools' validator.
#include "relit/glsl.hpp"

#include <glslang/Public/ResourceLimits.h>
#include <glslang/Public/ShaderLang.h>
#include <glslang/SPIRV/GlslangToSpv.h>
#include <spirv-tools/libspirv.hpp>

#include <memory>
#include <mutex>
#include <sstream>

#include "relit/error.hpp"

namespace relit {
namespace {

// `#include "name"` resolved from the in-memory files only.
class MapIncluder : public glslang::TShader::Includer {
public:
    explicit MapIncluder(const std::map<std::string, std::string>& files) : files_(files) {}

    IncludeResult* includeLocal(const char* header, const char*, size_t) override { return find(header); }
    IncludeResult* includeSystem(const char* header, const char*, size_t) override { return find(header); }
    void releaseInclude(IncludeResult* result) override { delete result; }

private:
    IncludeResult* find(const char* header) {
        auto it = files_.find(header);
        if (it == files_.end()) return nullptr;  // glslang reports the missing file by name
        return new IncludeResult(it->first, it->second.data(), it->second.size(), nullptr);
    }

    const std::map<std::string, std::string>& files_;
};

// glslang's log as "NAME:LINE: message" lines: its "ERROR: " prefixes dropped, and the lines
// that only count or close ("2 compilation errors", "compilation terminated") left out. A
// message without a place (a link error) is put at the source's name.
std::string problems(const std::string& log, const std::string& name) {
    std::istringstream in(log);
    std::string line;
    std::ostringstream out;
    bool first = true;
    while (std::getline(in, line)) {
        const std::string error = "ERROR: ";
        if (line.rfind(error, 0) != 0) continue;
        line = line.substr(error.size());
        if (line.find("compilation errors.") != std::string::npos || line.find("compilation terminated") != std::string::npos)
            continue;
        while (!line.empty() && (line.back() == ' ' || line.back() == '\r')) line.pop_back();
        // "name:line: message" already; a link error ("Linking compute stage: ...") gets the name.
        const bool placed = line.find(':') != std::string::npos && line.find(": ") > line.find(':');
        out << (first ? "" : "\n") << (placed ? "" : name + ": ") << line;
        first = false;
    }
    std::string s = out.str();
    return s.empty() ? name + ": glslang refused the shader without a message" : s;
}

std::once_flag g_init;
// glslang's symbol tables are per process; one compile at a time keeps it simple (a light shader
// compiles in well under a second).
std::mutex g_compile;

}  // namespace

std::vector<uint32_t> compile_glsl(const GlslSource& source, const GlslOptions& options) {
    std::call_once(g_init, [] {
        if (!glslang::InitializeProcess()) throw fail(ErrorKind::Internal, "glslang: InitializeProcess failed");
    });
    std::lock_guard<std::mutex> lock(g_compile);

    glslang::TShader shader(EShLangCompute);
    const char* text = source.text.c_str();
    const int length = static_cast<int>(source.text.size());
    const char* name = source.name.c_str();
    shader.setStringsWithLengthsAndNames(&text, &length, &name, 1);
    shader.setEnvInput(glslang::EShSourceGlsl, EShLangCompute, glslang::EShClientVulkan, 100);
    shader.setEnvClient(glslang::EShClientVulkan, glslang::EShTargetVulkan_1_2);
    shader.setEnvTarget(glslang::EShTargetSpv, glslang::EShTargetSpv_1_5);
    const auto messages = static_cast<EShMessages>(EShMsgSpvRules | EShMsgVulkanRules);
    MapIncluder includer(options.includes);
    if (!shader.parse(GetDefaultResources(), 100, false, messages, includer))
        throw Error(ErrorKind::Format, problems(shader.getInfoLog(), source.name));

    glslang::TProgram program;
    program.addShader(&shader);
    if (!program.link(messages)) throw Error(ErrorKind::Format, problems(program.getInfoLog(), source.name));

    std::vector<uint32_t> words;
    spv::SpvBuildLogger logger;
    glslang::SpvOptions spv_options;
    // glslangValidator's defaults: no debug information, SPIRV-Tools' optimizer as it runs it.
    spv_options.disableOptimizer = false;
    glslang::GlslangToSpv(*program.getIntermediate(EShLangCompute), words, &logger, &spv_options);
    if (words.empty()) throw fail(ErrorKind::Internal, source.name, ": glslang produced no SPIR-V: ", logger.getAllMessages());

    spvtools::SpirvTools tools(SPV_ENV_VULKAN_1_2);
    std::ostringstream invalid;
    tools.SetMessageConsumer([&](spv_message_level_t, const char*, const spv_position_t& at, const char* message) {
        invalid << (invalid.tellp() > 0 ? "\n" : "") << source.name << ": invalid SPIR-V at word " << at.index << ": "
                << message;
    });
    if (!tools.Validate(words.data(), words.size()))
        throw Error(ErrorKind::Format, invalid.str().empty() ? source.name + ": invalid SPIR-V" : invalid.str());
    return words;
}

}  // namespace relit
