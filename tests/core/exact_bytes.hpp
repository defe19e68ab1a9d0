#pragma once
// A heap copy of some bytes with nothing after them: no terminating NUL, no spare
// capacity, so an over-read by one byte lands outside the allocation and AddressSanitizer
// reports it (scripts/test-sanitize.sh). Truncation and fuzz tests parse through it.
#include <cstring>
#include <memory>
#include <string_view>

namespace treemesh::test {

class ExactBytes {
 public:
  explicit ExactBytes(std::string_view bytes) : n_(bytes.size()), p_(new char[bytes.size()]) {
    if (n_) std::memcpy(p_.get(), bytes.data(), n_);
  }
  std::string_view view() const { return {p_.get(), n_}; }

 private:
  size_t n_;
  std::unique_ptr<char[]> p_;
};

}  // namespace treemesh::test
