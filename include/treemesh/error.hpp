#pragma once
// treemesh::Error: the one exception type the library throws for bad input. Its message is
// a single line that says what is wrong and where (file, face, edge, byte offset); the CLI
// prints it after "treemesh: error: " and exits with status 1.
#include <stdexcept>
#include <string>

#include <fmt/format.h>

namespace treemesh {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

template <typename... Args>
[[noreturn]] inline void fail(fmt::format_string<Args...> f, Args&&... args) {
  throw Error(fmt::format(f, std::forward<Args>(args)...));
}

}  // namespace treemesh
