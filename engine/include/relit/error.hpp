// Errors raised by the engine. Input errors say what was wrong and where (file, channel,
// node, ...); the C ABI (relit.h) turns them into a status code plus that message, so no
// exception ever crosses into Rust.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace relit {

enum class ErrorKind {
    Io = 1,             // a file could not be opened, read or written
    Format = 2,         // a file exists but its content is wrong (not EXR, truncated, bad JSON, ...)
    InvalidArgument = 3,// a caller passed a bad value (resolution, spp, camera name, ...)
    Internal = 4,       // a bug or a third-party library failure we did not expect
};

class Error : public std::runtime_error {
public:
    Error(ErrorKind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
    ErrorKind kind() const { return kind_; }

private:
    ErrorKind kind_;
};

// Builds a message from stream pieces: throw fail(ErrorKind::Format, path, ": channel ", name, " missing").
template <typename... Args>
Error fail(ErrorKind kind, const Args&... args) {
    std::ostringstream os;
    (os << ... << args);
    return Error(kind, os.str());
}

// A name found in a file (an EXR channel, a glTF node) as messages may quote it: at most 64
// characters (long enough for any real name, short enough that a message never carries a
// file's content) with control bytes shown as '?'.
inline std::string shown(const std::string& s) {
    constexpr size_t kMax = 64;
    std::string out;
    for (size_t i = 0; i < s.size() && i < kMax; ++i) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        out += (c < 0x20 || c == 0x7f) ? '?' : s[i];
    }
    if (s.size() > kMax) out += "...";
    return out;
}

}  // namespace relit

// Programmer-error checks that print both values (pbrt-v4 CHECK_EQ style). They throw
// ErrorKind::Internal so the C ABI still reports instead of aborting the process.
#define RELIT_CHECK(cond)                                                                       \
    do {                                                                                        \
        if (!(cond))                                                                            \
            throw ::relit::fail(::relit::ErrorKind::Internal, __FILE__, ":", __LINE__,          \
                                ": check failed: " #cond);                                      \
    } while (0)
#define RELIT_CHECK_OP(a, op, b)                                                                \
    do {                                                                                        \
        if (!((a)op(b)))                                                                        \
            throw ::relit::fail(::relit::ErrorKind::Internal, __FILE__, ":", __LINE__,          \
                                ": check failed: " #a " " #op " " #b " (", (a), " vs ", (b), ")"); \
    } while (0)
#define RELIT_CHECK_EQ(a, b) RELIT_CHECK_OP(a, ==, b)
#define RELIT_CHECK_LT(a, b) RELIT_CHECK_OP(a, <, b)
#define RELIT_CHECK_LE(a, b) RELIT_CHECK_OP(a, <=, b)
