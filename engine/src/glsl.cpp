// Run-time GLSL -> SPIR-V: glslang's C++ API with the options glslangValidator -V
// --target-env vulkan1.2 uses (so a built-in kernel compiled here gives the SPIR-V the build
// gives), then SPIRV-Tools' validator.
#include "relit/glsl.hpp"

#include <glslang/Public/ResourceLimits.h>
#include <glslang/Public/ShaderLang.h>
#include <glslang/SPIRV/GlslangToSpv.h>
#include <spirv-tools/libspirv.hpp>

#include <cstring>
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

// SPIR-V opcodes (SPIR-V 1.6 specification, section 3.52).
enum Op : uint32_t {
    kOpName = 5,
    kOpFunction = 54,
    kOpTypeBool = 20,
    kOpTypeInt = 21,
    kOpTypePointer = 32,
    kOpConstant = 43,
    kOpVariable = 59,
    kOpLoad = 61,
    kOpStore = 62,
    kOpIAdd = 128,
    kOpLogicalOr = 166,
    kOpLogicalAnd = 167,
    kOpLogicalNot = 168,
    kOpULessThan = 176,
    kOpLoopMerge = 246,
    kOpBranch = 249,
    kOpBranchConditional = 250,
};
constexpr uint32_t kStorageClassPrivate = 6;

uint32_t op(uint32_t count, Op code) { return (count << 16) | code; }

// The instruction at word `at`: its opcode and word count.
struct Inst {
    uint32_t code;
    uint32_t count;
};

Inst inst_at(const std::vector<uint32_t>& w, size_t at) {
    const uint32_t count = w[at] >> 16;
    if (count == 0 || at + count > w.size()) throw fail(ErrorKind::Internal, "SPIR-V: truncated instruction at word ", at);
    return {w[at] & 0xffff, count};
}

std::once_flag g_init;
// glslang's symbol tables are per process; one compile at a time keeps it simple (a light shader
// compiles in well under a second).
std::mutex g_compile;

}  // namespace

std::vector<uint32_t> bound_loops(std::vector<uint32_t> w, const std::string& counter, uint32_t limit) {
    constexpr size_t kHeader = 5;
    if (w.size() < kHeader) throw fail(ErrorKind::Internal, "SPIR-V: no header");
    // Find the counter (OpName), its pointer type, the uint and bool types, and where the
    // functions start.
    uint32_t var = 0, ptr_type = 0, uint_type = 0, bool_type = 0;
    size_t first_function = 0;
    std::map<uint32_t, std::pair<uint32_t, uint32_t>> pointers;  // id -> (storage class, pointee)
    std::map<uint32_t, uint32_t> var_types;
    for (size_t at = kHeader; at < w.size();) {
        const Inst in = inst_at(w, at);
        if (in.code == kOpName && in.count > 2) {
            const char* name = reinterpret_cast<const char*>(&w[at + 2]);
            const size_t max = (in.count - 2) * 4;
            if (std::string(name, strnlen(name, max)) == counter) var = w[at + 1];
        } else if (in.code == kOpTypeInt && in.count == 4 && w[at + 2] == 32 && w[at + 3] == 0) {
            uint_type = w[at + 1];
        } else if (in.code == kOpTypeBool && in.count == 2) {
            bool_type = w[at + 1];
        } else if (in.code == kOpTypePointer && in.count == 4) {
            pointers[w[at + 1]] = {w[at + 2], w[at + 3]};
        } else if (in.code == kOpVariable && in.count >= 4) {
            var_types[w[at + 2]] = w[at + 1];
        } else if (in.code == kOpFunction && first_function == 0) {
            first_function = at;
        }
        at += in.count;
    }
    if (var != 0 && var_types.count(var)) ptr_type = var_types[var];
    const auto pointee = pointers.find(ptr_type);
    if (var == 0 || pointee == pointers.end() || pointee->second.first != kStorageClassPrivate || pointee->second.second != uint_type ||
        uint_type == 0 || bool_type == 0 || first_function == 0)
        throw fail(ErrorKind::Internal, "SPIR-V: no Private uint variable ", counter, " to count loop iterations in");

    uint32_t bound = w[3];
    const uint32_t one = bound++, max = bound++;
    // The two constants go before the first function, with the other globals.
    std::vector<uint32_t> out(w.begin(), w.begin() + first_function);
    out.insert(out.end(), {op(4, kOpConstant), uint_type, one, 1u, op(4, kOpConstant), uint_type, max, limit});
    for (size_t at = first_function; at < w.size();) {
        const Inst in = inst_at(w, at);
        if (in.code != kOpLoopMerge) {
            out.insert(out.end(), w.begin() + at, w.begin() + at + in.count);
            at += in.count;
            continue;
        }
        // A loop header: OpLoopMerge %merge %continue ..., then its branch. Count, and leave for
        // the merge block once the count reaches the limit.
        const uint32_t merge = w[at + 1];
        const size_t next = at + in.count;
        const Inst br = inst_at(w, next);
        const uint32_t loaded = bound++, added = bound++, ok = bound++;
        out.insert(out.end(), {op(4, kOpLoad), uint_type, loaded, var, op(5, kOpIAdd), uint_type, added, loaded, one,
                               op(3, kOpStore), var, added, op(5, kOpULessThan), bool_type, ok, added, max});
        std::vector<uint32_t> branch;
        if (br.code == kOpBranch) {
            branch = {op(4, kOpBranchConditional), ok, w[next + 1], merge};
        } else if (br.code == kOpBranchConditional) {
            const uint32_t cond = w[next + 1], t = w[next + 2], f = w[next + 3];
            const uint32_t both = bound++;
            if (f == merge) {
                out.insert(out.end(), {op(5, kOpLogicalAnd), bool_type, both, cond, ok});
            } else if (t == merge) {
                const uint32_t stop = bound++;
                out.insert(out.end(), {op(4, kOpLogicalNot), bool_type, stop, ok, op(5, kOpLogicalOr), bool_type, both, cond, stop});
            } else {
                throw fail(ErrorKind::Internal, "SPIR-V: a loop header whose branch does not leave the loop");
            }
            branch = {op(4, kOpBranchConditional), both, t, f};
        } else {
            throw fail(ErrorKind::Internal, "SPIR-V: a loop header ends in opcode ", br.code);
        }
        out.insert(out.end(), w.begin() + at, w.begin() + next);  // the OpLoopMerge itself
        out.insert(out.end(), branch.begin(), branch.end());
        at = next + br.count;
    }
    out[3] = bound;
    return out;
}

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
    if (!options.loop_counter.empty()) words = bound_loops(std::move(words), options.loop_counter, options.loop_limit);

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
